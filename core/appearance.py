"""Appearance (paper 4.4): hue histograms, the Bhattacharyya fitness, and fast histograms of
many windows at once from an integral histogram of the search region.

Bin images hold, per pixel, its histogram bin: hue quantised to `hue_bins`; pixels whose hue
is unreliable (dark or unsaturated) either go to extra bins by brightness or are left out
(`EXCLUDED`), as the parameters say.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import cv2
import numpy as np

EXCLUDED = 255  # bin value of a pixel that no histogram counts


@dataclass(frozen=True)
class BinScheme:
    """How pixels map to histogram bins."""

    hue_bins: int
    sat_min: int
    val_min: int
    grey_bins: int  # brightness levels for pixels without reliable hue; 0 = leave them out

    @property
    def n_bins(self) -> int:
        return self.hue_bins + self.grey_bins


def bin_image(bgr: np.ndarray, scheme: BinScheme) -> np.ndarray:
    """Per-pixel histogram bin of a BGR image: (H, W) uint8, EXCLUDED where not counted.

    Hue is OpenCV's full-range hue 0..255 (the paper's domain X of 256 values).
    """
    hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV_FULL)
    lut = (np.arange(256) * scheme.hue_bins // 256).astype(np.uint8)
    bins = cv2.LUT(hsv[..., 0], lut)
    if scheme.sat_min > 0 or scheme.val_min > 0:
        unreliable = (hsv[..., 1] < scheme.sat_min) | (hsv[..., 2] < scheme.val_min)
        if scheme.grey_bins:
            # Without hue, brightness still tells a dark coat from grey asphalt.
            levels = (np.arange(256) * scheme.grey_bins // 256 + scheme.hue_bins).astype(np.uint8)
            bins[unreliable] = cv2.LUT(hsv[..., 2], levels)[unreliable]
        else:
            bins[unreliable] = EXCLUDED
    return bins


def histogram(bins: np.ndarray, n_bins: int, mask: np.ndarray | None = None) -> np.ndarray:
    """Pixel counts per bin of a bin image (optionally only where `mask` is non-zero): (n_bins,)."""
    values = bins if mask is None else bins[mask > 0]
    values = values[values != EXCLUDED]
    return np.bincount(values.ravel(), minlength=n_bins)[:n_bins].astype(np.float64)


def normalise(counts: np.ndarray) -> np.ndarray:
    """Histograms scaled to sum 1 along the last axis; an empty histogram stays all zero."""
    total = counts.sum(axis=-1, keepdims=True)
    return np.divide(counts, total, out=np.zeros_like(counts, dtype=np.float64), where=total > 0)


def bhattacharyya(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Bhattacharyya coefficient of normalised histograms along the last axis (eq. 4)."""
    return np.sqrt(p * q).sum(axis=-1)


def bhattacharyya_distance(coefficient: np.ndarray | float) -> np.ndarray:
    """D = sqrt(1 - BC) (eq. 5), with rounding that pushes BC past 1 taken as D = 0."""
    # np.maximum, not np.clip: the same values (NaN stays NaN) at a fraction of the overhead.
    return np.sqrt(np.maximum(1.0 - np.asarray(coefficient, dtype=np.float64), 0.0))


def fitness_from_similarity(similarity: np.ndarray, eps: float) -> np.ndarray:
    """F = 1 / D (eq. 6) of a similarity in the role of BC, with D guarded by `eps`."""
    return 1.0 / np.maximum(bhattacharyya_distance(similarity), eps)


# Flat indices of a window's corners D (y2, x2), B (y1, x2), C (y2, x1), A (y1, x1) in an
# integral raveled with `stride` columns: (x1, y1, x2, y2) @ corner_matrix(stride), one integer
# product (exact) for all four.
@functools.lru_cache(maxsize=1024)
def corner_matrix(stride: int) -> np.ndarray:
    """(4, 4) int64: row i the weight of coordinate i in each corner's flat index."""
    m = np.zeros((4, 4), np.int64)
    m[2, [0, 1]] = 1  # x2 in D, B
    m[0, [2, 3]] = 1  # x1 in C, A
    m[3, [0, 2]] = stride  # y2 in D, C
    m[1, [1, 3]] = stride  # y1 in B, A
    m.flags.writeable = False
    return m


_CORNER_SIGNS = np.array([1.0, -1.0, -1.0, 1.0])  # D - B - C + A of corners gathered as D, B, C, A
_CORNER_SIGNS.flags.writeable = False


class IntegralHistogram:
    """Histogram counts of any axis-aligned window of one region in O(n_bins) per window.

    Built once per frame over the search region only (Porikli, CVPR 2005): one
    `cv2.integral` per bin. `integral[b, y, x]` counts pixels of bin b above and left of (x, y),
    in float64 (every count is an integer, so exact; the window sums then need no conversion).
    """

    def __init__(self, bins: np.ndarray, n_bins: int, origin_xy: tuple[int, int] = (0, 0)) -> None:
        self.origin_xy = origin_xy
        self.height, self.width = bins.shape
        self.n_bins = n_bins
        self.integral = np.empty((n_bins, self.height + 1, self.width + 1), dtype=np.float64)
        is_bin = np.empty(bins.shape, bool)
        for b in range(n_bins):
            # Integer counts, written in place: the same values in any summation order.
            np.equal(bins, b, out=is_bin)
            cv2.integral(is_bin.view(np.uint8), self.integral[b], sdepth=cv2.CV_64F)
        self._flat = self.integral.reshape(n_bins, -1)
        self._origin = np.array([origin_xy[0], origin_xy[1]] * 2)
        self._limits = np.array([self.width, self.height] * 2)
        self._corners = corner_matrix(self.width + 1).astype(np.float64)

    def window_counts(self, boxes_xyxy: np.ndarray) -> np.ndarray:
        """Counts per bin of windows given in frame pixels as integer (x1, y1, x2, y2) (in an
        integer or a float array), x2/y2 exclusive, clipped to the region: (n_bins, N) float64,
        bins first as gathered."""
        local = boxes_xyxy - self._origin
        # x1, y1 into [0, size]; x2, y2 into [x1, size], y1 likewise (maximum after minimum:
        # the same integers as clipping each to [start, size]).
        np.minimum(np.maximum(local, 0, out=local), self._limits, out=local)
        np.maximum(local[:, 2:], local[:, :2], out=local[:, 2:])
        # One gather of the four corners of every window, (y2,x2) (y1,x2) (y2,x1) (y1,x1), and
        # D - B - C + A as one product with (1, -1, -1, 1): integers in float64, exact in any
        # order, as the flat indices are.
        at = (local @ self._corners).astype(np.intp)
        corners = np.take(self._flat, at, axis=1).reshape(-1, 4)
        return (corners @ _CORNER_SIGNS).reshape(self.n_bins, len(at))

    def counts(self, boxes_xyxy: np.ndarray) -> np.ndarray:
        """`window_counts` as (N, n_bins): windows first, bins second."""
        return self.window_counts(boxes_xyxy).T


# (cx, cy, w, h) @ _HALF_SIZE = (cx - w/2, cy - h/2, cx + w/2, cy + h/2): every product is
# exact (by 0, 1 or 0.5) and each sum has one term besides exact zeros, so one rounding, as
# the subtraction and addition written out have.
_HALF_SIZE = np.array(
    [[1.0, 0.0, 1.0, 0.0], [0.0, 1.0, 0.0, 1.0], [-0.5, 0.0, 0.5, 0.0], [0.0, -0.5, 0.0, 0.5]]
)
_HALF_SIZE.flags.writeable = False


def windows_to_xyxy(windows_cxcywh: np.ndarray) -> np.ndarray:
    """Float (cx, cy, w, h) windows as integer pixel rectangles (x1, y1, x2, y2).

    x2 and y2 are exclusive."""
    return rounded_corners(windows_cxcywh).astype(np.int64)


def rounded_corners(windows_cxcywh: np.ndarray) -> np.ndarray:
    """`windows_to_xyxy` left in float64 (integers, exact) for `window_counts`."""
    corners = windows_cxcywh @ _HALF_SIZE
    return np.rint(corners, out=corners)


def window_similarity(
    integral: IntegralHistogram,
    windows_cxcywh: np.ndarray,
    model: np.ndarray,
    *,
    surround_weight: float = 0.0,
    surround_pct: float = 50.0,
) -> np.ndarray:
    """Similarity of each window to the normalised `model` histogram: (N,).

    With `surround_weight` 0 this is the paper's BC (eq. 4). Otherwise it is
    BC(window) - surround_weight * BC(ring around the window): a window that shrinks inside
    the target leaves target colour in its ring and loses, so the score is scale-aware.
    """
    root_model = np.sqrt(model)
    if surround_weight <= 0:
        counts = integral.window_counts(rounded_corners(windows_cxcywh))
        return _coefficient_of_counts(counts, root_model)
    grow = 1.0 + 2.0 * surround_pct / 100.0
    both = np.concatenate([windows_cxcywh, windows_cxcywh * np.array([1.0, 1.0, grow, grow])])
    counts = integral.window_counts(rounded_corners(both))
    inner, outer = counts[:, : len(windows_cxcywh)], counts[:, len(windows_cxcywh) :]
    return _coefficient_of_counts(inner, root_model) - surround_weight * _coefficient_of_counts(
        outer - inner, root_model
    )


def _coefficient_of_counts(counts: np.ndarray, root_model: np.ndarray) -> np.ndarray:
    """BC (eq. 4) of raw counts (B, N), bins first, against a model given as its square root:
    sum_x sqrt(c_x / T * q_x) = (sqrt(c) . sqrt(q)) / sqrt(T), without normalising c."""
    total = np.add.reduce(counts, axis=0)
    # An empty window scores 0: its root total made infinite, its product (0) divides to 0
    # (the other quotients as np.divide's where= gives them, at a fraction of its cost).
    root_total = np.sqrt(total)
    root_total[total <= 0] = np.inf
    # The windows-first view (column-major), the layout the product was measured with (its
    # rounding depends on it).
    return (np.sqrt(counts.T) @ root_model) / root_total
