"""A discriminative target model for the `default` preset: what tells the target from what
surrounds it, scored for any window in O(1) through integral images.

Three cues, each built from the target's box in one frame and compared per window:
- colour: an object-versus-surround likelihood over joint RGB bins (DAT, Possegger et al.,
  CVPR 2015): P(object | c) = (H_O(c) + 1) / (H_S(c) + 2), H_S taken over a surround that
  holds the object. Hue alone is noise on dark, unsaturated targets; joint bins keep brightness.
- gradient: orientation histograms of a grid of cells, L2-normalised: shadows and asphalt
  have few edges, people have many (integral orientation histograms, Porikli 2005).
- template: normalised cross-correlation of a small grey template, one `cv2.matchTemplate`
  over the search region for every position at once.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import cv2
import numpy as np

from .appearance import corner_matrix
from .boxes import xywh_to_cxcywh


@dataclass(frozen=True)
class ModelSettings:
    """How a target model is built and scored (from TrackerParams; see params.py)."""

    rgb_bins: int
    likelihood_surround: float
    surround_pct: float
    surround_weight: float
    gradient_bins: int
    gradient_cells: int
    gradient_weight: float
    template_px: int
    template_weight: float
    object_likelihood: float = 0.6
    region_px_max: int = 0  # colour and gradient cues on the region shrunk to this many pixels
    colour_full_resolution: bool = False  # region_px_max shrinks the gradient cue alone
    gradient_target_px: float = 0.0  # the gradient cue where the target is this size sqrt(w*h)
    change_weight: float = 0.0  # weight of the changed-pixel cue, when a scorer is given one


@dataclass(frozen=True)
class TargetModel:
    """colour_likelihood: (rgb_bins^3,) float32 P(object | bin); gradient: (cells^2 * bins,)
    unit vector; template: (th, tw) float32 grey patch."""

    colour_likelihood: np.ndarray
    gradient: np.ndarray
    template: np.ndarray


def colour_bin_image(bgr: np.ndarray, rgb_bins: int) -> np.ndarray:
    """Per-pixel joint colour bin of a BGR image: (H, W) uint16 in [0, rgb_bins^3)."""
    # 16 bits hold every step for rgb_bins <= 32 (255 * 32 and 32^3 - 1 < 2^16): the same
    # integers as in int32, at half the memory traffic.
    if rgb_bins & (rgb_bins - 1) == 0:
        # A power of two: (v * rgb_bins) >> 8 is v >> shift, and the joint bin the channels'
        # bits side by side; the same integers in fewer passes.
        shift = 9 - rgb_bins.bit_length()
        q = bgr >> shift
        joint = q[..., 0].astype(np.uint16)
        joint <<= 8 - shift
        joint |= q[..., 1]
        joint <<= 8 - shift
        joint |= q[..., 2]
        return joint
    q = (bgr.astype(np.uint16) * rgb_bins) >> 8
    return (q[..., 0] * rgb_bins + q[..., 1]) * rgb_bins + q[..., 2]


def _box_xyxy(
    box_cxcywh: np.ndarray, grow: float, width: int, height: int
) -> tuple[int, int, int, int]:
    cx, cy, w, h = box_cxcywh
    # Python's min and max on scalars: np.clip's result at a small share of its overhead.
    x1 = int(min(max(round(cx - w * grow / 2), 0), width - 1))
    y1 = int(min(max(round(cy - h * grow / 2), 0), height - 1))
    x2 = int(min(max(round(cx + w * grow / 2), x1 + 1), width))
    y2 = int(min(max(round(cy + h * grow / 2), y1 + 1), height))
    return x1, y1, x2, y2


def colour_likelihood(
    frame_bgr: np.ndarray,
    box_cxcywh: np.ndarray,
    settings: ModelSettings,
    *,
    colour_bins: np.ndarray | None = None,
) -> np.ndarray:
    """P(object | joint colour bin) of the target in `box_cxcywh` against its surround.
    colour_bins: the whole frame's colour_bin_image, when the caller made it (a crop of it is
    the surround's own bins)."""
    height, width = frame_bgr.shape[:2]
    n_bins = settings.rgb_bins**3
    sx1, sy1, sx2, sy2 = _box_xyxy(box_cxcywh, settings.likelihood_surround, width, height)
    ox1, oy1, ox2, oy2 = _box_xyxy(box_cxcywh, 1.0, width, height)
    bins = (
        colour_bin_image(frame_bgr[sy1:sy2, sx1:sx2], settings.rgb_bins)
        if colour_bins is None
        else colour_bins[sy1:sy2, sx1:sx2]
    )
    surround = np.bincount(bins.ravel(), minlength=n_bins).astype(np.float32)
    inner = bins[oy1 - sy1 : oy2 - sy1, ox1 - sx1 : ox2 - sx1]
    obj = np.bincount(inner.ravel(), minlength=n_bins).astype(np.float32)
    return (obj + 1.0) / (surround + 2.0)


def edge_likelihood(
    frame_bgr: np.ndarray,
    box_xywh: np.ndarray,
    colour_likelihood: np.ndarray,
    rgb_bins: int,
    step: float,
) -> float:
    """Mean P(object | colour) on the box's edge: over the ring between the box shrunk and grown
    by `step` (a share of its size; at least a pixel each side): the level above which this box
    holds the most likelihood among its slightly grown and shrunk windows. 0 if the ring holds
    no pixel."""
    height, width = frame_bgr.shape[:2]
    x, y, w, h = (float(v) for v in box_xywh)
    dx, dy = max(1.0, w * step / 2), max(1.0, h * step / 2)
    ox1, oy1 = int(max(0, round(x - dx))), int(max(0, round(y - dy)))
    ox2, oy2 = int(min(width, round(x + w + dx))), int(min(height, round(y + h + dy)))
    if ox2 <= ox1 or oy2 <= oy1:
        return 0.0
    likelihood = np.take(colour_likelihood, colour_bin_image(frame_bgr[oy1:oy2, ox1:ox2], rgb_bins))
    ring = np.ones(likelihood.shape, bool)
    ix1, iy1 = int(round(x + dx)) - ox1, int(round(y + dy)) - oy1
    ix2, iy2 = int(round(x + w - dx)) - ox1, int(round(y + h - dy)) - oy1
    if ix2 > ix1 and iy2 > iy1:
        ring[max(0, iy1) : iy2, max(0, ix1) : ix2] = False
    return float(likelihood[ring].mean()) if ring.any() else 0.0


def orientation_integrals(grey: np.ndarray, n_bins: int) -> np.ndarray:
    """Integral images of gradient magnitude per unsigned orientation bin: (n_bins, H+1, W+1)."""
    gx = cv2.Sobel(grey, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(grey, cv2.CV_32F, 0, 1, ksize=3)
    magnitude, angle = cv2.cartToPolar(gx, gy)  # angle in [0, 2 pi)
    # The angle mod pi, then its bin: one subtraction where needed (exact, Sterbenz), as
    # np.mod gives it but a seventh of its cost; a bin of n_bins (rounding) wraps to 0. In
    # place on cartToPolar's own array: the same float32 values as np.where's copies, at half
    # the cost.
    half_turn = np.float32(np.pi)
    np.subtract(angle, half_turn, out=angle, where=angle >= half_turn)
    angle *= n_bins / np.pi
    index = angle.astype(np.uint8)
    index[index >= n_bins] -= n_bins
    # Each pixel's magnitude into its bin's channel: one flat assignment (np.put_along_axis
    # writes the same values at three times the cost).
    per_bin = np.zeros((*grey.shape, n_bins), np.float32)
    slots = np.arange(0, per_bin.size, n_bins)
    slots += index.ravel()
    per_bin.reshape(-1)[slots] = magnitude.ravel()
    # One multi-channel integral for all bins; channels last in, bins first out.
    integral = cv2.integral(per_bin, sdepth=cv2.CV_32F)
    return np.moveaxis(integral.reshape(grey.shape[0] + 1, grey.shape[1] + 1, n_bins), 2, 0)


def clipped_corners(
    boxes_xyxy: np.ndarray, width: int, height: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Integer windows (N, 4) clipped to a width x height image, x2 >= x1 and y2 >= y1."""
    # np.minimum/np.maximum: np.clip's overhead dominates on arrays this small.
    x1 = np.minimum(np.maximum(boxes_xyxy[:, 0], 0), width)
    y1 = np.minimum(np.maximum(boxes_xyxy[:, 1], 0), height)
    x2 = np.minimum(np.maximum(boxes_xyxy[:, 2], x1), width)
    y2 = np.minimum(np.maximum(boxes_xyxy[:, 3], y1), height)
    return x1, y1, x2, y2


def window_sums(integral: np.ndarray, boxes_xyxy: np.ndarray) -> np.ndarray:
    """Sums of an integral image (..., H+1, W+1) over integer windows (N, 4) given in the
    integral's own pixels, clipped to it: (..., N)."""
    h, w = integral.shape[-2] - 1, integral.shape[-1] - 1
    x1, y1, x2, y2 = clipped_corners(boxes_xyxy, w, h)
    return (
        integral[..., y2, x2]
        - integral[..., y1, x2]
        - integral[..., y2, x1]
        + integral[..., y1, x1]
    )


@functools.cache
def cell_edges(cells: int) -> np.ndarray:
    """np.linspace(0, 1, cells + 1), made once per grid (linspace costs more than its use)."""
    edges = np.linspace(0.0, 1.0, cells + 1)
    edges.flags.writeable = False
    return edges


def cell_boxes(windows_xyxy: np.ndarray, cells: int, edges: np.ndarray | None = None) -> np.ndarray:
    """The cells x cells grid of each window: (N * cells^2, 4) integer xyxy, window-major.
    `edges`: cell_edges(cells), when the caller keeps it."""
    x1, y1, x2, y2 = (windows_xyxy[:, i : i + 1].astype(np.float64) for i in range(4))
    if edges is None:
        edges = cell_edges(cells)
    xs = np.rint(x1 + (x2 - x1) * edges).astype(np.int64)  # (N, cells+1)
    ys = np.rint(y1 + (y2 - y1) * edges).astype(np.int64)
    out = np.empty((len(windows_xyxy), cells, cells, 4), np.int64)
    out[..., 0] = xs[:, None, :-1]
    out[..., 2] = xs[:, None, 1:]
    out[..., 1] = ys[:, :-1, None]
    out[..., 3] = ys[:, 1:, None]
    return out.reshape(-1, 4)


def gradient_descriptors(integrals: np.ndarray, windows_xyxy: np.ndarray, cells: int) -> np.ndarray:
    """Unit-length cell orientation histograms of windows (N, 4) in the integrals' pixels:
    (N, cells^2 * n_bins)."""
    sums = window_sums(integrals, cell_boxes(windows_xyxy, cells))  # (n_bins, N * cells^2)
    n_bins = integrals.shape[0]
    desc = sums.T.reshape(len(windows_xyxy), cells * cells * n_bins)
    norm = np.linalg.norm(desc, axis=1, keepdims=True)
    return np.divide(desc, norm, out=np.zeros_like(desc), where=norm > 1e-9)


def template_size(box_wh: np.ndarray, template_px: int) -> tuple[int, int]:
    """(tw, th): the template's side along the target's width is `template_px`."""
    w, h = float(box_wh[0]), float(box_wh[1])
    return template_px, max(4, int(round(template_px * h / max(w, 1e-6))))


def shrunk_wh(shape: tuple[int, ...], scale: float) -> tuple[int, int]:
    """(w, h) of an image of `shape` (rows, columns, ...) scaled by `scale`, at least 1 px
    each: the size cv2.resize is given."""
    return max(1, int(round(shape[1] * scale))), max(1, int(round(shape[0] * scale)))


def gradient_scale(target_wh: np.ndarray, settings: ModelSettings) -> float:
    """The scale the gradient cue is computed at for a target of size `target_wh`: where its
    size sqrt(w * h) is at most `gradient_target_px` (1: at full resolution)."""
    if settings.gradient_target_px <= 0:
        return 1.0
    size = float(np.sqrt(max(float(target_wh[0]) * float(target_wh[1]), 1e-12)))
    return min(1.0, settings.gradient_target_px / size)


def build_model(
    frame_bgr: np.ndarray,
    box_xywh: np.ndarray,
    settings: ModelSettings,
    *,
    grey: np.ndarray | None = None,
    colour_bins: np.ndarray | None = None,
) -> TargetModel:
    """The target model of the object in `box_xywh` of this frame (only the box is converted
    to grey levels). grey / colour_bins: the whole frame's grey levels / colour_bin_image when
    the caller made them (crops of them are the box's own values)."""
    box = xywh_to_cxcywh(np.asarray(box_xywh, dtype=np.float64))
    height, width = frame_bgr.shape[:2]
    x1, y1, x2, y2 = _box_xyxy(box, 1.0, width, height)
    patch = (
        cv2.cvtColor(frame_bgr[y1:y2, x1:x2], cv2.COLOR_BGR2GRAY)
        if grey is None
        else grey[y1:y2, x1:x2]
    )
    scale = gradient_scale(box[2:], settings)
    if scale >= 1.0:
        integrals = orientation_integrals(patch, settings.gradient_bins)
        window = np.array([[0, 0, x2 - x1, y2 - y1]])
    else:
        # The gradient at the scale the search scores it at (gradient_target_px), from the box
        # and two coarse pixels around it, shrunk as the search region is: the box's edges
        # keep their neighbours, as in the region, not a reflected border.
        margin = int(np.ceil(2.0 / scale))
        cx1, cy1 = max(0, x1 - margin), max(0, y1 - margin)
        cx2, cy2 = min(width, x2 + margin), min(height, y2 + margin)
        around = (
            cv2.cvtColor(frame_bgr[cy1:cy2, cx1:cx2], cv2.COLOR_BGR2GRAY)
            if grey is None
            else grey[cy1:cy2, cx1:cx2]
        )
        small_wh = shrunk_wh(around.shape, scale)
        small = cv2.resize(around, small_wh, interpolation=cv2.INTER_AREA)
        fx, fy = small_wh[0] / (cx2 - cx1), small_wh[1] / (cy2 - cy1)
        integrals = orientation_integrals(small, settings.gradient_bins)
        window = np.rint(
            np.array([[(x1 - cx1) * fx, (y1 - cy1) * fy, (x2 - cx1) * fx, (y2 - cy1) * fy]])
        ).astype(np.int64)
    gradient = gradient_descriptors(integrals, window, settings.gradient_cells)[0]
    tw, th = template_size(box[2:], settings.template_px)
    template = cv2.resize(patch, (tw, th), interpolation=cv2.INTER_AREA).astype(np.float32)
    return TargetModel(
        colour_likelihood(frame_bgr, box, settings, colour_bins=colour_bins), gradient, template
    )


def blend_models(old: TargetModel, new: TargetModel, rate: float) -> TargetModel:
    """Exponential forgetting: (1 - rate) of the old model and `rate` of the new one."""
    if rate <= 0:
        return old
    gradient = (1 - rate) * old.gradient + rate * new.gradient
    norm = float(np.linalg.norm(gradient))
    fresh = (
        new.template
        if new.template.shape == old.template.shape
        else cv2.resize(new.template, old.template.shape[::-1], interpolation=cv2.INTER_AREA)
    )
    template = (1 - rate) * old.template + rate * fresh
    return TargetModel(
        (1 - rate) * old.colour_likelihood + rate * new.colour_likelihood,
        gradient / norm if norm > 0 else old.gradient,
        template.astype(np.float32),
    )


class RegionScorer:
    """Every cue of one model over one search region of one frame, built once per frame.

    `appearance(windows_cxcywh)` scores windows (N, 4) in frame pixels:
    colour = mean likelihood in the window - surround_weight * mean in its ring;
    + gradient_weight * cosine of cell orientation histograms;
    + template_weight * NCC of the grey template (at the region's template scale);
    + change_weight * (share of changed pixels in the window - that in its ring), when a
      changed-pixel map is given (a boxed target's first frames: what moves is the target).
    """

    def __init__(
        self,
        frame_bgr: np.ndarray,
        grey: np.ndarray | None,
        region_xyxy: tuple[int, int, int, int],
        model: TargetModel,
        settings: ModelSettings,
        window_wh: np.ndarray,
        *,
        colour_bins: np.ndarray | None = None,
        changed: np.ndarray | None = None,
    ) -> None:
        """grey / colour_bins: the whole frame's grey levels / colour_bin_image when the caller
        made them once for several regions (crops of them are the region's own values).
        changed: the whole frame's (H, W) float32 changed-pixel map (motion.changed_pixels) for
        the change cue; None leaves it out."""
        x1, y1, x2, y2 = region_xyxy
        self.origin = np.array([x1, y1, x1, y1])
        self.settings = settings
        self.model = model
        self._ring_grow = 1.0 + 2.0 * settings.surround_pct / 100.0
        self._edges = cell_edges(settings.gradient_cells)
        patch = frame_bgr[y1:y2, x1:x2]
        # Grey levels of the region only (a per-pixel conversion: the same values as a crop of
        # the whole frame's).
        grey_patch = cv2.cvtColor(patch, cv2.COLOR_BGR2GRAY) if grey is None else grey[y1:y2, x1:x2]
        # A region larger than region_px_max (a lost track's wide search) is scored shrunk to
        # that many pixels, so its cost stays that of a tracked target's region. The colour
        # likelihood is shrunk after the lookup (averaging it keeps window means; averaging
        # colours first would make colours neither object nor background have).
        bins = (
            colour_bin_image(patch, settings.rgb_bins)
            if colour_bins is None
            else colour_bins[y1:y2, x1:x2]
        )
        likelihood: np.ndarray = np.take(model.colour_likelihood, bins).astype(
            np.float32, copy=False
        )
        pixels = patch.shape[0] * patch.shape[1]
        self._factor: np.ndarray | None = None
        work_grey = grey_patch
        region_shrink = (
            float(np.sqrt(settings.region_px_max / pixels))
            if 0 < settings.region_px_max < pixels
            else 1.0
        )
        # colour_full_resolution: the colour cue's integral over every pixel costs less than
        # shrinking the likelihood (cv2.resize's INTER_AREA at a fractional scale).
        shrink = 1.0 if settings.colour_full_resolution else region_shrink
        if shrink < 1.0:
            small_wh = shrunk_wh(patch.shape, shrink)
            self._factor = np.array(
                [small_wh[0] / patch.shape[1], small_wh[1] / patch.shape[0]] * 2
            )
            likelihood = cv2.resize(likelihood, small_wh, interpolation=cv2.INTER_AREA)
        self._height, self._width = likelihood.shape[:2]
        self._stride = self._width + 1
        self._limits = np.array([self._width, self._height] * 2)
        self._corners = corner_matrix(self._stride)
        # The gradient cue on fewer pixels than the colour (colour_full_resolution,
        # gradient_target_px): Sobel, orientations and the nine-channel integral cost per
        # pixel, and a cell's orientation histogram keeps its shape on a coarser grid. None: on
        # the colour cue's pixels.
        self._gradient_factor: np.ndarray | None = None
        gradient_shrink = shrink
        if settings.gradient_weight > 0:
            gradient_shrink = min(region_shrink, gradient_scale(window_wh, settings))
        if gradient_shrink < shrink:
            gradient_wh = shrunk_wh(patch.shape, gradient_shrink)
            self._gradient_factor = np.array(
                [gradient_wh[0] / patch.shape[1], gradient_wh[1] / patch.shape[0]] * 2
            )
            work_grey = cv2.resize(grey_patch, gradient_wh, interpolation=cv2.INTER_AREA)
        elif self._factor is not None:
            work_grey = cv2.resize(
                grey_patch, (self._width, self._height), interpolation=cv2.INTER_AREA
            )
        self._gradient_stride = work_grey.shape[1] + 1
        self._line_limits = np.array([[work_grey.shape[1]], [work_grey.shape[0]]])
        self._colour = cv2.integral(likelihood, sdepth=cv2.CV_64F)
        self._colour_flat = self._colour.reshape(-1)
        self._object_pixels = cv2.integral(
            (likelihood > settings.object_likelihood).view(np.uint8), sdepth=cv2.CV_32S
        )
        self._gradient = (
            orientation_integrals(work_grey, settings.gradient_bins)
            if settings.gradient_weight > 0
            else None
        )
        # The same integrals, bins last as cv2.integral laid them out: (pixels, n_bins) rows.
        self._gradient_rows = (
            None
            if self._gradient is None
            else np.moveaxis(self._gradient, 0, 2).reshape(-1, settings.gradient_bins)
        )
        self._changed_flat: np.ndarray | None = None
        if changed is not None and settings.change_weight > 0:
            region_changed = changed[y1:y2, x1:x2]
            if self._factor is not None:
                region_changed = cv2.resize(
                    region_changed, (self._width, self._height), interpolation=cv2.INTER_AREA
                )
            self._changed_flat = cv2.integral(region_changed, sdepth=cv2.CV_64F).reshape(-1)
        self._ncc: np.ndarray | None = None
        if settings.template_weight > 0:
            th, tw = model.template.shape
            self._scale = tw / max(float(window_wh[0]), 1e-6)
            small_w, small_h = (
                int(round(grey_patch.shape[1] * self._scale)),
                int(round(grey_patch.shape[0] * self._scale)),
            )
            if small_w >= tw and small_h >= th:
                small = cv2.resize(
                    grey_patch, (small_w, small_h), interpolation=cv2.INTER_AREA
                ).astype(np.float32)
                # float64 once here, not per lookup (the same values).
                ncc = cv2.matchTemplate(small, model.template, cv2.TM_CCOEFF_NORMED)
                self._ncc = ncc.astype(np.float64)
                th, tw = model.template.shape
                self._ncc_half = np.array([tw / 2, th / 2])
                self._ncc_last = np.array([self._ncc.shape[1] - 1, self._ncc.shape[0] - 1])

    def _local(self, windows_cxcywh: np.ndarray, grow: float = 1.0) -> np.ndarray:
        half = windows_cxcywh[:, 2:] * (grow / 2)
        corners = np.concatenate(
            [windows_cxcywh[:, :2] - half, windows_cxcywh[:, :2] + half], axis=1
        )
        return self._to_work(corners)

    def _to_work(self, corners_xyxy: np.ndarray) -> np.ndarray:
        """Float windows (N, 4) in frame pixels as integer windows in the scored region's."""
        if self._factor is None:
            return np.rint(corners_xyxy).astype(np.int64) - self.origin
        return np.rint((corners_xyxy - self.origin) * self._factor).astype(np.int64)

    def _gradient_windows(self, corners_xyxy: np.ndarray, work: np.ndarray) -> np.ndarray:
        """The windows (N, 4) in the gradient cue's pixels: `work` (their _to_work) unless the
        gradient is on a coarser grid than the colour."""
        if self._gradient_factor is None:
            return work
        return np.rint((corners_xyxy - self.origin) * self._gradient_factor).astype(np.int64)

    def _window_and_ring(self, windows_cxcywh: np.ndarray) -> np.ndarray:
        """(2N, 4) region pixels of the windows, then of the windows grown by their ring."""
        return self._to_work(self._window_and_ring_corners(windows_cxcywh))

    def _window_and_ring_corners(self, windows_cxcywh: np.ndarray) -> np.ndarray:
        """(2N, 4) frame pixels (float) of the windows, then of the windows grown by their ring."""
        n = len(windows_cxcywh)
        centre, size = windows_cxcywh[:, :2], windows_cxcywh[:, 2:]
        half = size * 0.5
        ring_half = size * (self._ring_grow / 2)
        corners = np.empty((2 * n, 4))
        np.subtract(centre, half, out=corners[:n, :2])
        np.add(centre, half, out=corners[:n, 2:])
        np.subtract(centre, ring_half, out=corners[n:, :2])
        np.add(centre, ring_half, out=corners[n:, 2:])
        return corners

    def _centre_surround(
        self, integral_flat: np.ndarray, local: np.ndarray, surround_weight: float
    ) -> np.ndarray:
        """Mean of an integral image's values in each window less `surround_weight` times their
        mean in its ring; `local`: _window_and_ring's (2N, 4)."""
        n = len(local) // 2
        # Windows have x2 >= x1 and y2 >= y1, so clipping each coordinate to the region is
        # clipped_corners' result (a new array: the gradient still needs the windows unclipped).
        box = np.maximum(local, 0)
        np.minimum(box, self._limits, out=box)
        wh = box[:, 2:] - box[:, :2]
        area = (wh[:, 0] * wh[:, 1]).astype(np.float64)
        v = np.take(integral_flat, box @ self._corners)
        sums = v[:, 0] - v[:, 1] - v[:, 2] + v[:, 3]  # D - B - C + A
        # The ring: the grown window's sum and area less the window's.
        sums[n:] -= sums[:n]
        area[n:] -= area[:n]
        means = np.divide(sums, area, out=np.zeros(2 * n), where=area > 0)
        return means[:n] - surround_weight * means[n:]

    def _colour_of(self, local: np.ndarray) -> np.ndarray:
        return self._centre_surround(self._colour_flat, local, self.settings.surround_weight)

    def _gradient_of(self, inner_local: np.ndarray) -> np.ndarray:
        rows = self._gradient_rows
        if rows is None:
            return np.zeros(len(inner_local))
        n, cells = len(inner_local), self.settings.gradient_cells
        # The grid lines of every window's cells, as cell_boxes draws them (x and y at once).
        # A window's lines are in order, so clipping them to the region clips every cell as
        # clipped_corners does; each of the (cells + 1)^2 grid points is gathered once.
        # start + (end - start) * edges in float64 (integer differences are exact).
        start = inner_local[:, :2, None]
        lines = (inner_local[:, 2:, None] - start) * self._edges
        lines += start
        lines = np.rint(lines, out=lines).astype(np.int64)  # (N, 2, cells+1)
        np.minimum(np.maximum(lines, 0, out=lines), self._line_limits, out=lines)
        points = (lines[:, 1] * self._gradient_stride)[:, :, None] + lines[:, 0, None, :]
        p = np.take(rows, points.ravel(), axis=0).reshape(n, cells + 1, cells + 1, -1)
        # D - B - C + A per cell, (y2, x2) (y1, x2) (y2, x1) (y1, x1), cells row-major.
        sums = p[:, 1:, 1:] - p[:, :-1, 1:] - p[:, 1:, :-1] + p[:, :-1, :-1]
        desc = sums.reshape(n, -1)
        # np.linalg.norm's own sum for one axis, without its dispatch.
        norm = np.sqrt(np.add.reduce(desc * desc, axis=1, keepdims=True))
        # A window without edges scores 0: its norm made infinite, its row divides to zeros
        # (the other rows' quotients as np.divide's where= gives them, at a third of its cost).
        norm[norm <= 1e-9] = np.inf
        return (desc / norm) @ self.model.gradient

    def colour(self, windows_cxcywh: np.ndarray) -> np.ndarray:
        return self._colour_of(self._window_and_ring(windows_cxcywh))

    def object_share(self, windows_cxcywh: np.ndarray) -> np.ndarray:
        """Share of each window's pixels whose colour likelihood is above `object_likelihood`:
        how much of the target a window still shows (a plate or wall in front of it does not
        count: its colours are unseen, likelihood 0.5)."""
        local = self._local(windows_cxcywh)
        h, w = self._object_pixels.shape[0] - 1, self._object_pixels.shape[1] - 1
        area = _clipped_area(local, w, h)
        return np.divide(
            window_sums(self._object_pixels, local).astype(np.float64),
            area,
            out=np.zeros(len(local)),
            where=area > 0,
        )

    def gradient(self, windows_cxcywh: np.ndarray) -> np.ndarray:
        half = windows_cxcywh[:, 2:] / 2
        corners = np.concatenate([windows_cxcywh[:, :2] - half, windows_cxcywh[:, :2] + half], 1)
        return self._gradient_of(self._gradient_windows(corners, self._to_work(corners)))

    def likelihood_excess(self, windows_cxcywh: np.ndarray, level: float) -> np.ndarray:
        """Sum over each window (N, 4) of P(object | colour) - `level`, in the scored region's
        pixels: largest for the window holding the pixels above `level` and few below it."""
        local = self._local(windows_cxcywh)
        area = _clipped_area(local, self._width, self._height)
        return window_sums(self._colour, local) - level * area

    def template(self, windows_cxcywh: np.ndarray) -> np.ndarray:
        if self._ncc is None:
            return np.zeros(len(windows_cxcywh))
        local = windows_cxcywh[:, :2] - self.origin[:2]
        local *= self._scale
        local -= self._ncc_half
        # (col, row) of each window's template corner, clipped to the NCC map.
        at = np.minimum(np.maximum(np.rint(local), 0), self._ncc_last).astype(np.int64)
        return np.take(self._ncc, at[:, 1] * self._ncc.shape[1] + at[:, 0])

    def template_peaks(self, count: int) -> np.ndarray:
        """Centres (K, 2), K <= count, in frame pixels of the template's best matches in the
        region, at least a template apart: where a dense search would look first."""
        if self._ncc is None or count <= 0:
            return np.zeros((0, 2))
        th, tw = self.model.template.shape
        ncc = self._ncc.copy()
        peaks = []
        for _ in range(count):
            row, col = np.unravel_index(int(np.argmax(ncc)), ncc.shape)
            if not np.isfinite(ncc[row, col]) or ncc[row, col] <= -1:
                break
            peaks.append(
                (
                    (col + tw / 2) / self._scale + self.origin[0],
                    (row + th / 2) / self._scale + self.origin[1],
                )
            )
            ncc[
                max(0, row - th // 2) : row + th // 2 + 1, max(0, col - tw // 2) : col + tw // 2 + 1
            ] = -np.inf
        return np.array(peaks).reshape(-1, 2)

    def appearance(self, windows_cxcywh: np.ndarray) -> np.ndarray:
        """The fused score of windows (N, 4): every cue from one set of corners."""
        s = self.settings
        n = len(windows_cxcywh)
        corners = self._window_and_ring_corners(windows_cxcywh)
        local = self._to_work(corners)
        score = self._colour_of(local)
        if s.gradient_weight > 0:
            inner = self._gradient_windows(corners[:n], local[:n])
            score = score + s.gradient_weight * self._gradient_of(inner)
        if s.template_weight > 0:
            score = score + s.template_weight * self.template(windows_cxcywh)
        if self._changed_flat is not None:
            score = score + s.change_weight * self._centre_surround(self._changed_flat, local, 1.0)
        return score


def _clipped_area(boxes_xyxy: np.ndarray, width: int, height: int) -> np.ndarray:
    x1 = np.minimum(np.maximum(boxes_xyxy[:, 0], 0), width)
    y1 = np.minimum(np.maximum(boxes_xyxy[:, 1], 0), height)
    x2 = np.minimum(np.maximum(boxes_xyxy[:, 2], x1), width)
    y2 = np.minimum(np.maximum(boxes_xyxy[:, 3], y1), height)
    return ((x2 - x1) * (y2 - y1)).astype(np.float64)
