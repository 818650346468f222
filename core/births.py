"""Tests a motion detection must pass to start a track (multi-target mode).

A running-average background leaves a "ghost" where an object stood while the background
was learned, and it splits flat-coloured objects into fragments. These pure functions tell a
real, moving object from uncovered background. Boxes are `xywh` in frame pixels; masks are
0/255 uint8 frames.
"""

from __future__ import annotations

import numpy as np

from .appearance import BinScheme, bhattacharyya, bin_image, histogram, normalise


def _pixel_box(box_xywh: np.ndarray) -> tuple[int, int, int, int]:
    x, y, w, h = (int(v) for v in box_xywh)
    return max(0, x), max(0, y), max(0, w), max(0, h)


def share_set(mask: np.ndarray, box_xywh: np.ndarray) -> float:
    """Share of a box's pixels that are set in `mask` (0 for an empty box)."""
    x, y, w, h = _pixel_box(box_xywh)
    region = mask[y : y + h, x : x + w]
    return float(np.count_nonzero(region)) / region.size if region.size else 0.0


def _surround(
    box_xywh: np.ndarray, surround_pct: float, frame_shape: tuple[int, ...]
) -> tuple[int, int, int, int]:
    """The box grown by `surround_pct` of its sides on every side, clipped to the frame: xyxy."""
    x, y, w, h = _pixel_box(box_xywh)
    mx, my = int(w * surround_pct / 100.0) + 1, int(h * surround_pct / 100.0) + 1
    return (
        max(0, x - mx),
        max(0, y - my),
        min(frame_shape[1], x + w + mx),
        min(frame_shape[0], y + h + my),
    )


def surround_similarity(
    frame_bgr: np.ndarray, box_xywh: np.ndarray, scheme: BinScheme, *, surround_pct: float
) -> float:
    """BC between the colours inside a box and those of the ring around it: near 1 for a patch
    of background (an uncovered ghost), low for an object unlike its surroundings."""
    x1, y1, x2, y2 = _surround(box_xywh, surround_pct, frame_bgr.shape)
    x, y, w, h = _pixel_box(box_xywh)
    bins = bin_image(frame_bgr[y1:y2, x1:x2], scheme)
    inside = np.zeros(bins.shape, np.uint8)
    inside[y - y1 : y - y1 + h, x - x1 : x - x1 + w] = 1
    inner = normalise(histogram(bins, scheme.n_bins, inside))
    ring = normalise(histogram(bins, scheme.n_bins, 1 - inside))
    return float(bhattacharyya(inner, ring))


def distinct_part(
    frame_bgr: np.ndarray,
    box_xywh: np.ndarray,
    foreground: np.ndarray,
    scheme: BinScheme,
    *,
    surround_pct: float,
    rare_share: float,
    min_pixels: int,
) -> tuple[np.ndarray, np.ndarray] | None:
    """A detection's moving pixels whose colour bin is rarer than `rare_share` in the ring
    around it: their bounding box (xywh) and a frame-sized 0/255 mask of them; None when
    fewer than `min_pixels` are.

    The ghost has the background's colours, the object its own, so this cuts the ghost off
    a detection that holds both."""
    x1, y1, x2, y2 = _surround(box_xywh, surround_pct, frame_bgr.shape)
    x, y, w, h = _pixel_box(box_xywh)
    bins = bin_image(frame_bgr[y1:y2, x1:x2], scheme)
    inside = np.zeros(bins.shape, bool)
    inside[y - y1 : y - y1 + h, x - x1 : x - x1 + w] = True
    moving = inside & (foreground[y1:y2, x1:x2] > 0)
    ring = normalise(histogram(bins, scheme.n_bins, (~inside).view(np.uint8)))
    rare = np.append(
        ring < rare_share, False
    )  # the EXCLUDED bin value maps past the end: never rare
    keep = moving & rare[np.minimum(bins, scheme.n_bins)]
    if np.count_nonzero(keep) < max(min_pixels, 1):
        return None
    ys, xs = np.nonzero(keep)
    box = np.array(
        [xs.min() + x1, ys.min() + y1, xs.max() - xs.min() + 1, ys.max() - ys.min() + 1],
        dtype=np.float64,
    )
    mask = np.zeros(foreground.shape, np.uint8)
    mask[y1:y2, x1:x2][keep] = 255
    return box, mask
