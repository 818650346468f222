"""The uncertain-match gate (`uncertain_reach`) of the discriminative search on drawn frames:
kept while the predicted box still shows the target, open once the target has left it."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from test_core_stages import _track

from core.params import make_params
from core.search import discriminative_search, model_settings, uncertain_gate
from core.target_model import RegionScorer, build_model

BACKGROUND_BGR = (200, 160, 120)
SIDE = 21
WINDOW = np.array([[50.0, 60.0, SIDE, SIDE]])


def _frame(target: bool) -> np.ndarray:
    """160x120, plain, with (or without) a red square with a dark band centred at (50, 60)."""
    frame = np.full((120, 160, 3), BACKGROUND_BGR, np.uint8)
    if target:
        cv2.rectangle(frame, (40, 50), (60, 70), (40, 40, 210), -1)
        cv2.rectangle(frame, (43, 53), (57, 58), (30, 30, 90), -1)
    return frame


@pytest.mark.parametrize("shown", [True, False])
def test_the_gate_holds_only_while_the_predicted_box_shows_the_target(shown: bool) -> None:
    p = make_params(
        {
            "uncertain_reach": 0.3,
            "coasting_uncertain_reach": 0.05,
            "uncertain_speed_reach": 5.0,
            "hidden_share": 0.15,
        }
    )
    settings = model_settings(p)
    model = build_model(_frame(True), np.array([39.5, 49.5, SIDE, SIDE]), settings)
    scorer = RegionScorer(_frame(True), None, (0, 0, 160, 120), model, settings, WINDOW[0, 2:])
    typical_share = float(scorer.object_share(WINDOW)[0])
    assert typical_share > 0.5  # the red and dark pixels are object-coloured
    track = _track(1, 50.0, 60.0, SIDE, SIDE, typical_fitness=2.0, velocity=np.array([3.0, 4.0]))
    gate = uncertain_gate(track, p, typical_share)  # type: ignore[arg-type]
    # 0.3 sizes plus 5 times the speed (5 px a frame).
    assert gate is not None and gate.reach_px == pytest.approx(0.3 * SIDE + 25.0)
    assert gate.sure_appearance == pytest.approx(0.95 * 2.0)
    # Coasting as partly hidden last frame: the size term is coasting_uncertain_reach's.
    coasting = uncertain_gate(track, p, typical_share, coasting=True)  # type: ignore[arg-type]
    assert coasting is not None and coasting.reach_px == pytest.approx(0.05 * SIDE + 25.0)
    # The prediction moves on the velocity: a track last at (47, 56) is predicted at (50, 60).
    track.centre = np.array([47.0, 56.0])
    outcome = discriminative_search(
        _frame(shown), None, track, model, p, np.random.default_rng(0), typical_share=typical_share
    )
    np.testing.assert_allclose(outcome.predicted_xy, [50.0, 60.0])
    assert (outcome.gate is not None) == shown
