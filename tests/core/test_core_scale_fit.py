"""The scale fit of the discriminative search against counted pixels: a one-colour target on a
one-colour background, whose likelihoods are known from the counts alone."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from support import SMALL_MODEL as SETTINGS

from core.params import make_params
from core.search import fitted_scale
from core.target_model import RegionScorer, build_model, edge_likelihood
from core.tracker import Tracker

BOX_XYWH = np.array([60.0, 40.0, 20.0, 40.0])
CENTRE = np.array([70.0, 60.0])


def _frame() -> np.ndarray:
    """A 20x40 red target at (60, 40) on a plain blue 160x120 frame."""
    frame = np.full((120, 160, 3), (200, 60, 30), np.uint8)
    frame[40:80, 60:80] = (30, 30, 200)
    return frame


def test_edge_likelihood_is_the_mean_over_a_pixel_inside_and_outside_the_edge() -> None:
    frame = _frame()
    model = build_model(frame, BOX_XYWH, SETTINGS)
    # Surround 40x80 around the box: 800 red pixels, 2400 blue. P(red) = 801/802, P(blue) =
    # 1/2402. 3 % of 20 and 40 px is under a pixel, so the ring is a pixel each side of the
    # edge: 800 - 18*38 = 116 red pixels inside, 22*42 - 800 = 124 blue ones outside.
    expected = (116 * 801 / 802 + 124 * 1 / 2402) / 240
    level = edge_likelihood(frame, BOX_XYWH, model.colour_likelihood, 4, 0.03)
    assert level == pytest.approx(expected, rel=1e-6)


@pytest.mark.parametrize(("size_share", "scale"), [(1.0, 1.0), (1.1, 0.97), (0.9, 1.03)])
def test_fitted_scale_moves_a_window_towards_the_target_and_keeps_a_fitting_one(
    size_share: float, scale: float
) -> None:
    frame = _frame()
    model = build_model(frame, BOX_XYWH, SETTINGS)
    level = edge_likelihood(frame, BOX_XYWH, model.colour_likelihood, 4, 0.03)
    grey = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
    size = BOX_XYWH[2:] * size_share
    scorer = RegionScorer(frame, grey, (0, 0, 160, 120), model, SETTINGS, size)
    fitted = fitted_scale(scorer, CENTRE, size, scale_step=0.03, steps=3, level=level)
    assert fitted == pytest.approx(scale)


def test_the_fit_follows_a_target_growing_faster_than_the_smoothed_swarm() -> None:
    """A red target growing 1 % a frame for 40 frames (to 1.49x)."""
    rng = np.random.default_rng(0)
    frames = []
    for k in range(41):
        # +-3 grey levels of noise (every pixel stays in its colour bin) for the template's NCC.
        noise = rng.integers(-3, 4, size=(120, 160, 1))
        frame = (np.full((120, 160, 3), (200, 60, 30)) + noise).astype(np.uint8)
        w, h = 20 * 1.01**k, 40 * 1.01**k
        x1, y1 = int(round(80 - w / 2)), int(round(60 - h / 2))
        frame[y1 : y1 + int(round(h)), x1 : x1 + int(round(w))] = (30, 30, 200)
        frames.append(frame)
    heights = {}
    for rate in (0.0, 0.5):
        params = make_params({"scale_fit_rate": rate}, preset="default")
        tracker = Tracker(params, frame_size=(160, 120), init_xywh=(70.0, 40.0, 20.0, 40.0))
        for frame in frames:
            update = tracker.update(frame)
        heights[rate] = update.tracks[0].box_xywh[3]
    true_height = 40 * 1.01**40
    # Half of each fitted step (1 % apart) is applied, so the fit settles a little behind; the
    # swarm's scale, 0.2 of a step biased to the target's core, falls far behind.
    assert 0.88 < heights[0.5] / true_height < 1.0
    assert heights[0.0] / true_height < 0.8
