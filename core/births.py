"""Tests a motion detection must pass to start a track (multi-target mode).

A running-average background leaves a "ghost" where an object stood while the background
was learned, and it splits flat-coloured objects into fragments. These pure functions tell a
real, moving object from uncovered background. Boxes are `xywh` in frame pixels; masks are
0/255 uint8 frames.
"""

from __future__ import annotations

import cv2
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
    return _box_and_mask(keep, (x1, y1), foreground.shape)


def changed_extent(
    changed: np.ndarray, box_xywh: np.ndarray, *, margin_px: int, min_pixels: int
) -> np.ndarray | None:
    """A detection's box cut to the extent of the pixels that changed over the last two
    frames (`changed` frame-sized, nonzero = changed) within it grown by `margin_px` on every
    side, as xywh inside the box; None when fewer than `min_pixels` changed there.

    A moving object changes at its leading edge and just behind its trailing one, which
    bracket all of it (the margin holds the trailing edge of a detection that is the object
    alone); the background it uncovered (a ghost merged into its detection) does not change,
    so the side it is on is cut off. Where colours cannot tell the object from the ghost (an
    object in its surroundings' colours), the change still can."""
    x, y, w, h = _pixel_box(box_xywh)
    height, width = changed.shape[:2]
    x0, y0 = max(0, x - margin_px), max(0, y - margin_px)
    x1, y1 = min(width, x + w + margin_px), min(height, y + h + margin_px)
    ys, xs = np.nonzero(changed[y0:y1, x0:x1])
    if len(xs) < max(min_pixels, 1):
        return None
    left, top = max(x, x0 + int(xs.min())), max(y, y0 + int(ys.min()))
    right, bottom = min(x + w, x0 + int(xs.max()) + 1), min(y + h, y0 + int(ys.max()) + 1)
    if right <= left or bottom <= top:
        return None
    return np.array([left, top, right - left, bottom - top], dtype=np.float64)


def colour_extent(
    frame_bgr: np.ndarray,
    part_mask: np.ndarray,
    scheme: BinScheme,
    *,
    reach: float,
    rare_share: float,
    min_share: float,
    close_px: int,
) -> tuple[np.ndarray, np.ndarray] | None:
    """The whole object a detection's distinct pixels are part of, found by colour, not by
    motion: its bounding box (xywh) and a frame-sized 0/255 mask; None without pixels in
    `part_mask` (frame-sized, nonzero = the part).

    Within the part's box grown by `reach` times its longer side on every side, a pixel
    belongs to the object if its colour bin holds at least `min_share` of the part's pixels
    and less than `rare_share` of a ring around that region (the background there); the
    object is those pixels' 8-connected components (after a closing of `close_px`) that
    touch the part. An object present since the first frames is in the background model:
    only slivers of it move, while its colours still show all of it.
    """
    ys, xs = np.nonzero(part_mask)
    if not len(xs):
        return None
    x0, y0, x1, y1 = int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1
    side = max(x1 - x0, y1 - y0)
    grow = int(np.ceil(reach * side))
    height, width = part_mask.shape
    rx0, ry0 = max(0, x0 - grow), max(0, y0 - grow)
    rx1, ry1 = min(width, x1 + grow), min(height, y1 + grow)
    # The ring: a quarter of the region's size around it.
    margin = max(2, (max(rx1 - rx0, ry1 - ry0) + 3) // 4)
    ox0, oy0 = max(0, rx0 - margin), max(0, ry0 - margin)
    ox1, oy1 = min(width, rx1 + margin), min(height, ry1 + margin)
    bins = bin_image(frame_bgr[oy0:oy1, ox0:ox1], scheme)
    region = np.zeros(bins.shape, bool)
    region[ry0 - oy0 : ry1 - oy0, rx0 - ox0 : rx1 - ox0] = True
    part = part_mask[oy0:oy1, ox0:ox1] > 0
    if region.all():  # the region is the whole frame: no background to compare
        return None
    ring = normalise(histogram(bins, scheme.n_bins, (~region).view(np.uint8)))
    own = normalise(histogram(bins, scheme.n_bins, part.view(np.uint8)))
    # The EXCLUDED bin value maps past the end: never the object's.
    colours = np.append((own >= min_share) & (ring < rare_share), False)
    member = (colours[np.minimum(bins, scheme.n_bins)] & region) | part
    member_u8 = member.astype(np.uint8) * 255
    if close_px > 1:
        kernel = np.ones((close_px, close_px), np.uint8)
        member_u8 = cv2.morphologyEx(member_u8, cv2.MORPH_CLOSE, kernel) & np.where(
            region, 255, 0
        ).astype(np.uint8)
        member_u8[part] = 255
    _, labels = cv2.connectedComponents(member_u8, connectivity=8)
    touching = np.unique(labels[part])
    touching = touching[touching > 0]
    keep = np.isin(labels, touching) & (member_u8 > 0)
    return _box_and_mask(keep, (ox0, oy0), part_mask.shape)


def _box_and_mask(
    keep: np.ndarray, origin_xy: tuple[int, int], shape: tuple[int, ...]
) -> tuple[np.ndarray, np.ndarray]:
    """The xywh box of the True pixels of `keep` (a crop at `origin_xy`, not empty), and a
    full-frame uint8 mask of `shape` with them at 255."""
    x0, y0 = origin_xy
    ys, xs = np.nonzero(keep)
    box = np.array(
        [xs.min() + x0, ys.min() + y0, xs.max() - xs.min() + 1, ys.max() - ys.min() + 1],
        dtype=np.float64,
    )
    mask = np.zeros(shape[:2], np.uint8)
    mask[y0 : y0 + keep.shape[0], x0 : x0 + keep.shape[1]][keep] = 255
    return box, mask
