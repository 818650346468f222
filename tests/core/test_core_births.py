"""The birth tests on hand-made frames: a ghost is cut off, background does not stand out, a
sliver of motion grows to its whole object."""

import numpy as np

from core.appearance import BinScheme
from core.births import (
    changed_extent,
    colour_extent,
    distinct_part,
    share_set,
    surround_similarity,
)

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


def _two_tone(frame: np.ndarray) -> np.ndarray:
    frame[30:70, 60:100] = (0, 0, 220)  # a red body at x 60..99, y 30..69
    frame[40:60, 70:90] = (220, 60, 0)  # a blue patch inside it
    return frame


def test_colour_extent_grows_a_sliver_of_motion_to_its_whole_object() -> None:
    frame = _two_tone(_textured())
    part = np.zeros(frame.shape[:2], np.uint8)
    part[30:70, 60:64] = 255  # only the leading edge moved: the rest is in the background model
    found = colour_extent(
        frame, part, SCHEME, reach=1.0, rare_share=0.1, min_share=0.05, close_px=7
    )
    assert found is not None
    box, mask = found
    assert box.tolist() == [60, 30, 40, 40]
    # The red body, holes and all: the blue patch is not among the moving part's colours.
    assert np.count_nonzero(mask[30:70, 60:100]) == 1600 - 400 and np.count_nonzero(mask) == 1200


def test_colour_extent_stops_at_its_reach_and_needs_a_part() -> None:
    frame = _two_tone(_textured())
    part = np.zeros(frame.shape[:2], np.uint8)
    part[30:70, 60:64] = 255
    box, _ = colour_extent(
        frame, part, SCHEME, reach=0.25, rare_share=0.1, min_share=0.05, close_px=7
    ) or (None, None)
    assert box is not None and box.tolist() == [60, 30, 14, 40]  # 4 px + 0.25 x 40
    empty = np.zeros(frame.shape[:2], np.uint8)
    assert (
        colour_extent(frame, empty, SCHEME, reach=1.0, rare_share=0.1, min_share=0.05, close_px=7)
        is None
    )


def _changed_edges() -> np.ndarray:
    """The changed mask of an object at x 50..79, y 40..69 moving right 4 px a frame: its
    leading edge (x 76..79) and the background just behind it (x 46..49); its flat inside,
    and the ghost at x 20..49 when its detection holds one, do not change."""
    changed = np.zeros((120, 160), np.uint8)
    changed[40:70, 76:80] = 255
    changed[40:70, 46:50] = 255
    changed[100:110, 100:120] = 255  # change far from the detection does not count
    return changed


def test_changed_extent_cuts_a_merged_ghost_off_by_change_not_colour() -> None:
    box = changed_extent(_changed_edges(), np.array([20.0, 40, 60, 30]), margin_px=7, min_pixels=20)
    assert box is not None and box.tolist() == [46, 40, 34, 30]


def test_changed_extent_keeps_a_detection_of_the_object_alone() -> None:
    # The trailing edge is just outside the object's own detection: in the margin.
    box = changed_extent(_changed_edges(), np.array([50.0, 40, 30, 30]), margin_px=7, min_pixels=20)
    assert box is not None and box.tolist() == [50, 40, 30, 30]
    # Without the margin only the leading edge is inside: the box is cut to it.
    box = changed_extent(_changed_edges(), np.array([50.0, 40, 30, 30]), margin_px=0, min_pixels=20)
    assert box is not None and box.tolist() == [76, 40, 4, 30]


def test_changed_extent_needs_min_pixels_of_change_around_the_detection() -> None:
    box = np.array([20.0, 40, 60, 30])
    assert changed_extent(_changed_edges(), box, margin_px=7, min_pixels=240) is not None
    assert changed_extent(_changed_edges(), box, margin_px=7, min_pixels=241) is None
