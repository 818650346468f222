"""The birth tests on hand-made frames: a ghost is cut off, background does not stand out."""

import numpy as np

from core.appearance import BinScheme
from core.births import distinct_part, share_set, surround_similarity

SCHEME = BinScheme(hue_bins=16, sat_min=60, val_min=40, grey_bins=4)


def _textured(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    grey = rng.integers(70, 150, (120, 160, 1), dtype=np.uint8)
    return np.repeat(grey, 3, axis=2)


def test_distinct_part_cuts_the_ghost_off_a_detection() -> None:
    frame = _textured()
    frame[40:70, 90:120] = (0, 0, 220)  # a red object at x 90..119, y 40..69
    foreground = np.zeros(frame.shape[:2], np.uint8)
    foreground[40:70, 50:120] = 255  # the detection also holds the ghost it left at x 50..89
    part = distinct_part(
        frame,
        np.array([50.0, 40, 70, 30]),
        foreground,
        SCHEME,
        surround_pct=50,
        rare_share=0.1,
        min_pixels=20,
    )
    assert part is not None
    box, mask = part
    assert box.tolist() == [90, 40, 30, 30]
    assert np.count_nonzero(mask) == 900 and mask[40:70, 90:120].all()


def test_distinct_part_refuses_a_detection_of_background_only() -> None:
    frame = _textured()
    foreground = np.zeros(frame.shape[:2], np.uint8)
    foreground[40:70, 50:90] = 255
    assert (
        distinct_part(
            frame,
            np.array([50.0, 40, 40, 30]),
            foreground,
            SCHEME,
            surround_pct=50,
            rare_share=0.1,
            min_pixels=20,
        )
        is None
    )


def test_background_looks_like_its_surroundings_and_an_object_does_not() -> None:
    frame = _textured()
    assert surround_similarity(frame, np.array([60.0, 40, 30, 30]), SCHEME, surround_pct=50) > 0.9
    frame[40:70, 60:90] = (220, 60, 0)
    assert surround_similarity(frame, np.array([60.0, 40, 30, 30]), SCHEME, surround_pct=50) < 0.2


def test_share_set_counts_the_box_only() -> None:
    mask = np.zeros((10, 10), np.uint8)
    mask[0:5, 0:5] = 255
    assert share_set(mask, np.array([0.0, 0, 10, 10])) == 0.25
    assert share_set(mask, np.array([0.0, 0, 5, 5])) == 1.0
    assert share_set(mask, np.array([20.0, 20, 5, 5])) == 0.0
