"""The centre fit of the discriminative search against drawn targets whose centres are known:
a round two-colour ball on a plain background, and a ball thrown up that stops and falls back."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from support import SMALL_MODEL as SETTINGS

from core.params import make_params
from core.search import fitted_centre
from core.target_model import RegionScorer, build_model
from core.tracker import Tracker

BALL_RADIUS = 14
BACKGROUND_BGR = (200, 160, 120)


def _ball_frame(centre_xy: tuple[float, float], rng: np.random.Generator) -> np.ndarray:
    """A 160x200 frame: a red ball with a dark band across its upper half at `centre_xy`, on a
    plain background with +-3 grey levels of noise (every pixel stays in its colour bin)."""
    noise = rng.integers(-3, 4, size=(200, 160, 1))
    frame = (np.full((200, 160, 3), BACKGROUND_BGR) + noise).astype(np.uint8)
    cx, cy = (int(round(v)) for v in centre_xy)
    cv2.circle(frame, (cx, cy), BALL_RADIUS, (40, 40, 210), -1)
    cv2.ellipse(frame, (cx, cy - 5), (BALL_RADIUS - 4, 3), 0, 0, 360, (30, 30, 90), -1)
    return frame


def _box_of(centre_xy: tuple[float, float]) -> np.ndarray:
    side = 2 * BALL_RADIUS + 1
    return np.array([centre_xy[0] - side / 2, centre_xy[1] - side / 2, side, side])


@pytest.mark.parametrize("offset", [(6.0, -4.0), (-5.0, 7.0), (0.0, 0.0)])
def test_fitted_centre_lands_on_the_ball(offset: tuple[float, float]) -> None:
    rng = np.random.default_rng(0)
    model = build_model(_ball_frame((80, 80), rng), _box_of((80, 80)), SETTINGS)
    truth = (80.0 + offset[0], 80.0 + offset[1])
    frame = _ball_frame(truth, rng)
    size = _box_of(truth)[2:]
    scorer = RegionScorer(frame, None, (0, 0, 160, 200), model, SETTINGS, size)
    # A 1-px grid within +-10 px of where the swarm left the window (the old position).
    fitted = fitted_centre(scorer, np.array([80.0, 80.0]), size, reach_px=10.0, steps=10)
    assert np.abs(fitted - truth).max() <= 1.0


def test_fitted_centre_keeps_the_centre_on_a_flat_map() -> None:
    rng = np.random.default_rng(0)
    model = build_model(_ball_frame((80, 80), rng), _box_of((80, 80)), SETTINGS)
    plain = np.full((200, 160, 3), BACKGROUND_BGR, np.uint8)
    size = _box_of((80, 80))[2:]
    scorer = RegionScorer(plain, None, (0, 0, 160, 200), model, SETTINGS, size)
    fitted = fitted_centre(scorer, np.array([70.0, 90.0]), size, reach_px=8.0, steps=4)
    assert fitted == pytest.approx([70.0, 90.0])


def test_the_fit_keeps_the_box_on_a_ball_where_the_motion_prior_decides() -> None:
    """Thrown up at 8 px a frame and slowing by 1 px a frame: it stops at frame 8 and falls
    back. Under a motion prior strong enough to decide the centre (as the real ball's flat
    appearance lets the default one), the box lags the start, then runs ahead of the fall."""
    heights = [180.0 - (8 * k - k * k / 2) for k in range(17)]
    frames = [_ball_frame((80.0, y), np.random.default_rng(k)) for k, y in enumerate(heights)]
    errors = {}
    for reach in (0.0, 0.25):
        params = make_params(
            {
                "centre_fit_reach": reach,
                "motion_penalty": 20.0,
                "motion_penalty_max": 20.0,
            }
        )
        tracker = Tracker(params, frame_size=(160, 200), init_xywh=tuple(_box_of((80, 180.0))))
        worst = 0.0
        for k, frame in enumerate(frames):
            x, y, w, h = tracker.update(frame).tracks[0].box_xywh
            worst = max(worst, abs(y + h / 2 - heights[k]))
        errors[reach] = worst
    # The grid step is 0.25 * 29 / 5 = 1.45 px here: the fit is within about a step.
    assert errors[0.25] <= 2.0
    assert errors[0.0] >= 3.5
