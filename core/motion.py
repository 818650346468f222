"""Motion detection (paper 4.2): background subtraction on a stationary camera.

The paper's model: the first frames build the background, which then follows a running
average of every new frame; moving objects are where a frame differs from it. OpenCV's MOG2
and KNN are the alternative models. On any of them three optional steps apply:
- the first frames can build the background as their per-pixel median (`bg_init='median'`),
  so an object present from frame 1 that moves during them is not baked in;
- moving cast shadows are removed by Cucchiara's HSV test paired with a gradient-texture
  test (`shadow_removal`), so a dark but textured object survives;
- with grey-level differencing, a colour change apart from the brightness counts as motion
  too (`chroma_difference`), so a colour of its background's grey level is seen;
- blobs that show no frame-to-frame change for `ghost_frames` (background uncovered by an
  object that was in the first frames) are masked out until the model learns them.
"""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np

from .params import TrackerParams
from .types import Detections


def clean_mask(mask: np.ndarray, *, open_px: int, close_px: int) -> np.ndarray:
    """Opening removes specks, closing fills holes; kernel sides in pixels (0 = skip)."""
    if open_px > 1:
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((open_px, open_px), np.uint8))
    if close_px > 1:
        mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, np.ones((close_px, close_px), np.uint8))
    return mask


def mask_to_detections(mask: np.ndarray, *, min_area_px: int) -> Detections:
    """Connected components of a 0/255 mask with at least `min_area_px` pixels."""
    count, _, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    keep = [i for i in range(1, count) if stats[i, cv2.CC_STAT_AREA] >= min_area_px]
    if not keep:
        return Detections.empty()
    rows = stats[keep]
    boxes = rows[:, [cv2.CC_STAT_LEFT, cv2.CC_STAT_TOP, cv2.CC_STAT_WIDTH, cv2.CC_STAT_HEIGHT]]
    return Detections(boxes.astype(np.float64), rows[:, cv2.CC_STAT_AREA].astype(np.float64))


def _channel_max(image: np.ndarray) -> np.ndarray:
    b, g, r = cv2.split(image)
    return cv2.max(cv2.max(b, g), r)


def gradient_correlation(
    frame_grey: np.ndarray, background_grey: np.ndarray, *, window_px: int, flat_grad: float
) -> np.ndarray:
    """Normalised correlation of the two images' gradient vectors over a window, per pixel.

    frame_grey, background_grey: (H, W) grey images. Returns (H, W) float32 in [-1, 1]:
    about 1 where the frame keeps the background's texture (a shadow scales gradients, it
    does not turn them), low where an object replaced it. Where both windows are flat (RMS
    gradient below `flat_grad`) there is no texture to compare and the result is 1.
    """
    f = frame_grey.astype(np.float32)
    b = background_grey.astype(np.float32)
    fx, fy = cv2.Sobel(f, cv2.CV_32F, 1, 0), cv2.Sobel(f, cv2.CV_32F, 0, 1)
    bx, by = cv2.Sobel(b, cv2.CV_32F, 1, 0), cv2.Sobel(b, cv2.CV_32F, 0, 1)
    side = (window_px, window_px)
    cross = cv2.blur(fx * bx + fy * by, side)
    energy_f = cv2.blur(fx * fx + fy * fy, side)
    energy_b = cv2.blur(bx * bx + by * by, side)
    # Sobel's 3x3 kernel gains 4x on a unit step, hence the 16 on the squared floor.
    floor = 16.0 * flat_grad * flat_grad
    ncc = cross / np.sqrt((energy_f + 1.0) * (energy_b + 1.0))
    return np.where(np.maximum(energy_f, energy_b) < floor, np.float32(1.0), ncc)


def shadow_mask(
    frame_bgr: np.ndarray,
    background_bgr: np.ndarray,
    candidates: np.ndarray,
    *,
    alpha: float,
    beta: float,
    sat: int,
    hue: int,
    texture: float,
    flat_grad: float,
    window_px: int,
) -> np.ndarray:
    """Which candidate pixels are moving cast shadow, as a (H, W) bool array.

    frame_bgr, background_bgr: (H, W, 3) uint8; candidates: (H, W) foreground, nonzero = test.
    A pixel is shadow if alpha <= V/V_bg <= beta, |S - S_bg| <= sat and the circular hue
    difference <= hue (Cucchiara et al., PAMI 2003, eq. 1), and the gradient correlation with
    the background over the window is at least `texture` (a dark unsaturated object passes
    the colour test too; its texture does not match).
    """
    fg = candidates > 0
    if not fg.any():
        return np.zeros(fg.shape, bool)
    hsv = cv2.cvtColor(frame_bgr, cv2.COLOR_BGR2HSV)
    hsv_bg = cv2.cvtColor(background_bgr, cv2.COLOR_BGR2HSV)
    h, s, v = (hsv[:, :, i].astype(np.int16) for i in range(3))
    h_bg, s_bg, v_bg = (hsv_bg[:, :, i].astype(np.int16) for i in range(3))
    ratio = v / np.maximum(v_bg, 1).astype(np.float32)
    hue_diff = np.abs(h - h_bg)
    hue_diff = np.minimum(hue_diff, 180 - hue_diff)
    colour = (ratio >= alpha) & (ratio <= beta) & (np.abs(s - s_bg) <= sat) & (hue_diff <= hue)
    shadow = fg & colour
    if not shadow.any():
        return shadow
    grey = cv2.cvtColor(frame_bgr, cv2.COLOR_BGR2GRAY)
    grey_bg = cv2.cvtColor(background_bgr, cv2.COLOR_BGR2GRAY)
    ncc = gradient_correlation(grey, grey_bg, window_px=window_px, flat_grad=flat_grad)
    return shadow & (ncc >= texture)


_LESS_MEAN = (np.eye(3) - 1.0 / 3.0).astype(np.float32)  # each channel less the mean of three


def chroma(image_bgr: np.ndarray) -> np.ndarray:
    """Each channel less the mean of the three, (H, W, 3) float32: what is left of a colour
    apart from its brightness. Linear, so a running average of it is its running average's."""
    return cv2.transform(image_bgr.astype(np.float32), _LESS_MEAN)


def chroma_moving(
    image_chroma: np.ndarray, background_chroma: np.ndarray, threshold: float
) -> np.ndarray:
    """Pixels whose colour changed apart from their brightness (`chroma` of frame and of
    background) by more than `threshold` in some channel, (H, W) uint8 0/255.

    Not a pixel that only brightened or darkened evenly (a person in grey clothes, a lamp);
    a colour that replaced another of the same grey level (magenta on a mid-grey road), which
    a grey-level difference does not see."""
    # One inRange for "every channel within the threshold": numpy's reductions over the
    # channel axis, or cv2.split, cost several times as much at 640x480.
    bound = (float(threshold),) * 3
    inside = cv2.inRange(
        cv2.subtract(image_chroma, background_chroma), tuple(-b for b in bound), bound
    )
    return cv2.bitwise_not(inside)


def changed_pixels(grey: np.ndarray, earlier_grey: np.ndarray, level: int) -> np.ndarray:
    """(H, W) float32: 1 where the grey level differs from `earlier_grey` by more than `level`,
    else 0 (a frame difference: no background model, so nothing to learn first)."""
    return (cv2.absdiff(grey, earlier_grey) > level).astype(np.float32)


def global_gain(image: np.ndarray, background: np.ndarray, *, step_px: int = 4) -> float:
    """The scene's brightness change from `background` to `image` (same shape, grey or
    colour): the median of their pixel ratios on a grid every `step_px` pixels, over
    background pixels brighter than 16. Movers cover a minority of the pixels, so the median
    is the light's change (a cloud, a lamp, dusk), not theirs; 1.0 with nothing to measure."""
    b = background[::step_px, ::step_px].astype(np.float32)
    f = image[::step_px, ::step_px].astype(np.float32)
    lit = b > 16.0
    if not lit.any():
        return 1.0
    return median_of(f[lit] / b[lit])


def median_of(values: np.ndarray) -> float:
    """np.median of a 1-D float array that holds no NaN (ratios of finite pixels): the middle
    element, or the mean of the middle two in the array's type as np.mean takes it, by one
    partition (np.median partitions for its NaN check too and averages through np.mean: about
    3x the cost on the light check's 19 000 ratios)."""
    half = len(values) // 2
    if len(values) % 2:
        return float(np.partition(values, half)[half])
    low, high = np.partition(values, (half - 1, half))[half - 1 : half + 1]
    return float((low + high) / 2)


def still_blobs(mask: np.ndarray, changed: np.ndarray, *, min_share: float) -> np.ndarray:
    """Pixels of `mask`'s blobs whose share of `changed` pixels is below `min_share` (bool)."""
    count, labels = cv2.connectedComponents(mask, connectivity=8)
    if count <= 1:
        return np.zeros(mask.shape, bool)
    area = np.bincount(labels.ravel(), minlength=count)
    moved = np.bincount(labels.ravel(), weights=(changed > 0).ravel(), minlength=count)
    still = moved < min_share * np.maximum(area, 1)
    still[0] = False
    return still[labels]


class MotionDetector:
    """Foreground mask and detection boxes per frame, from a running-average background
    (the paper's) or OpenCV's MOG2 or KNN."""

    def __init__(self, params: TrackerParams) -> None:
        self.params = params
        self._background: np.ndarray | None = None
        self._colour_background: np.ndarray | None = None  # for the shadow test (float32 BGR)
        self._chroma_background: np.ndarray | None = None  # chroma() of it: chroma_difference
        self._mog2: cv2.BackgroundSubtractorMOG2 | None = None
        self._knn: cv2.BackgroundSubtractorKNN | None = None
        self._init_frames: list[np.ndarray] = []  # buffered for bg_init='median'
        self.frames_seen = 0
        self.foreground_mask: np.ndarray | None = None
        # Pixels that changed over the last two frames: a moving object changes at its edges,
        # the background it uncovered (a ghost in the running average) does not.
        self.changed_mask: np.ndarray | None = None
        self._recent_frames: list[np.ndarray] = []  # the last two blurred colour frames
        self._reset_ghosts()

    def _reset_ghosts(self) -> None:
        self._still_frames: np.ndarray | None = None  # per pixel: frames in a still blob
        self._ghost_image: np.ndarray | None = None  # what a ghost pixel looked like
        self._ghost: np.ndarray | None = None  # pixels masked out as ghosts (bool)

    def set_params(self, params: TrackerParams) -> None:
        if (
            params.detector != self.params.detector
            or params.knn_history != self.params.knn_history
            or params.knn_dist2_threshold != self.params.knn_dist2_threshold
        ):
            self._background, self._colour_background, self._mog2, self._knn = (
                None,
                None,
                None,
                None,
            )
            self._chroma_background = None
            self._reset_ghosts()
        self.params = params

    # -- frame-to-frame change ----------------------------------------------------------------

    def _blurred(self, frame_bgr: np.ndarray) -> np.ndarray:
        p = self.params
        return cv2.GaussianBlur(frame_bgr, (p.blur_px | 1,) * 2, 0) if p.blur_px > 1 else frame_bgr

    def _update_changed(self, blurred_bgr: np.ndarray) -> None:
        if self._recent_frames and self._recent_frames[-1].shape != blurred_bgr.shape:
            self._recent_frames = []
        self._recent_frames = [*self._recent_frames[-1:], blurred_bgr]
        changed = _channel_max(cv2.absdiff(blurred_bgr, self._recent_frames[0]))
        self.changed_mask = np.where(changed > self.params.fg_threshold, 255, 0).astype(np.uint8)

    # -- background models --------------------------------------------------------------------

    def _raw_mask_running_average(
        self, frame_bgr: np.ndarray, hold_xywh: np.ndarray | None
    ) -> np.ndarray:
        p = self.params
        # A coloured object can match the background's grey level; its largest channel
        # difference still shows it.
        grey = frame_bgr if p.colour_difference else cv2.cvtColor(frame_bgr, cv2.COLOR_BGR2GRAY)
        if p.blur_px > 1:
            side = p.blur_px | 1
            grey = cv2.GaussianBlur(grey, (side, side), 0)
        # Differences in uint8: float32 colour frames cost several ms per operation at 640x480.
        if self._background is None or self._background.shape != grey.shape:
            self._background = grey.astype(np.float32)
            self._recent_frames = []
        # Frame-to-frame change is taken in colour whatever the background uses: an object
        # can match its background's grey level and still change every pixel's colour.
        blurred = grey if p.colour_difference else self._blurred(frame_bgr)
        self._update_changed(blurred)
        frame_chroma = chroma(blurred) if p.chroma_difference and not p.colour_difference else None
        if frame_chroma is not None and (
            self._chroma_background is None or self._chroma_background.shape != frame_chroma.shape
        ):
            self._chroma_background = frame_chroma.copy()
        if p.light_compensation and self.frames_seen >= p.bg_init_frames:
            # The whole scene brightened or darkened: so does the model, at once, or every
            # lit surface would be read as motion while the running average caught up.
            gain = np.float32(global_gain(grey, self._background))
            self._background *= gain
            if frame_chroma is not None and self._chroma_background is not None:
                self._chroma_background *= gain
        difference = cv2.absdiff(grey, cv2.convertScaleAbs(self._background))
        if grey.ndim == 3:
            difference = _channel_max(difference)
        mask = np.where(difference > p.fg_threshold, 255, 0).astype(np.uint8)
        if frame_chroma is not None and self._chroma_background is not None:
            mask |= chroma_moving(frame_chroma, self._chroma_background, p.fg_threshold)
        # While the background is being built, average the first frames equally.
        rate = (
            max(p.bg_learning_rate, 1.0 / (self.frames_seen + 1))
            if self.frames_seen < p.bg_init_frames
            else p.bg_learning_rate
        )
        learn = None
        if hold_xywh is not None and len(hold_xywh) and self.frames_seen >= p.bg_init_frames:
            learn = np.full(grey.shape[:2], 255, np.uint8)
            for x, y, w, h in np.asarray(hold_xywh, dtype=np.int64):
                learn[max(0, y) : max(0, y + h), max(0, x) : max(0, x + w)] = 0
        cv2.accumulateWeighted(grey, self._background, rate, learn)
        if frame_chroma is not None and self._chroma_background is not None:
            cv2.accumulateWeighted(frame_chroma, self._chroma_background, rate, learn)
        if p.shadow_removal and not p.colour_difference:
            if self._colour_background is None or self._colour_background.shape != frame_bgr.shape:
                self._colour_background = frame_bgr.astype(np.float32)
            cv2.accumulateWeighted(frame_bgr, self._colour_background, rate, learn)
        return mask

    def _running_average_background(self) -> np.ndarray | None:
        p = self.params
        model = self._background if p.colour_difference else self._colour_background
        return None if model is None else cv2.convertScaleAbs(model)

    def _raw_mask_mog2(self, frame_bgr: np.ndarray) -> np.ndarray:
        if self._mog2 is None:
            self._mog2 = cv2.createBackgroundSubtractorMOG2(detectShadows=True)
        mask = self._mog2.apply(frame_bgr, learningRate=self.params.bg_learning_rate)
        return np.where(mask == 255, 255, 0).astype(np.uint8)  # 127 marks shadows

    def _new_knn(self) -> cv2.BackgroundSubtractorKNN:
        p = self.params
        # With our own shadow test on, OpenCV's (colour only, no texture) is off.
        return cv2.createBackgroundSubtractorKNN(
            history=p.knn_history,
            dist2Threshold=p.knn_dist2_threshold,
            detectShadows=not p.shadow_removal,
        )

    def _raw_mask_knn(self, frame_bgr: np.ndarray) -> np.ndarray:
        if self._knn is None:
            self._knn = self._new_knn()
        self._update_changed(self._blurred(frame_bgr))
        mask = self._knn.apply(frame_bgr)
        return np.where(mask == 255, 255, 0).astype(np.uint8)  # 127 marks shadows

    def _seed(self, background_bgr: np.ndarray) -> None:
        """Start the model from a background image (bg_init='median')."""
        p = self.params
        if p.detector == "knn":
            self._knn = self._new_knn()
            # KNN keeps 3 x 7 samples per pixel; a few looks at the image fill them.
            for _ in range(p.bg_init_frames):
                self._knn.apply(background_bgr)
        elif p.detector == "mog2":
            self._mog2 = cv2.createBackgroundSubtractorMOG2(detectShadows=True)
            for _ in range(p.bg_init_frames):
                self._mog2.apply(background_bgr)
        else:
            grey = (
                background_bgr
                if p.colour_difference
                else cv2.cvtColor(background_bgr, cv2.COLOR_BGR2GRAY)
            )
            if p.blur_px > 1:
                grey = cv2.GaussianBlur(grey, (p.blur_px | 1,) * 2, 0)
            self._background = grey.astype(np.float32)
            if p.shadow_removal and not p.colour_difference:
                self._colour_background = background_bgr.astype(np.float32)
        self._update_changed(self._blurred(background_bgr))

    # -- per frame ----------------------------------------------------------------------------

    def _suppress_ghosts(
        self, frame_bgr: np.ndarray, model_mask: np.ndarray, mask: np.ndarray
    ) -> np.ndarray:
        """Mask out blobs that stayed still for ghost_frames; keep them out while the frame
        there still looks as it did and the model has not learned it."""
        p = self.params
        shape = mask.shape
        if self._ghost is None or self._ghost.shape != shape:
            self._still_frames = np.zeros(shape, np.int32)
            self._ghost = np.zeros(shape, bool)
            self._ghost_image = frame_bgr.copy()
        assert self._still_frames is not None and self._ghost_image is not None
        self._ghost &= model_mask > 0  # learned by the model: no longer ours to mask
        if self._ghost.any():
            same = _channel_max(cv2.absdiff(frame_bgr, self._ghost_image)) <= p.fg_threshold
            mask = mask.copy()
            mask[self._ghost & same] = 0
        changed = self.changed_mask if self.changed_mask is not None else mask
        still = still_blobs(mask, changed, min_share=p.ghost_change_share)
        self._still_frames = np.where(still, self._still_frames + 1, 0).astype(np.int32)
        new = self._still_frames >= p.ghost_frames
        if new.any():
            self._ghost |= new
            self._ghost_image[new] = frame_bgr[new]
            self._still_frames[new] = 0
            mask = mask.copy()
            mask[new] = 0
        return mask

    def apply(self, frame_bgr: np.ndarray, hold_xywh: np.ndarray | None = None) -> Detections:
        """Update the background with this frame and return its detections, which carry the
        foreground and changed masks (also kept as attributes until the next frame).

        hold_xywh: (K, 4) boxes where the running average is not updated (tracked objects).
        """
        p = self.params
        if p.bg_init == "median" and self.frames_seen < p.bg_init_frames:
            self.frames_seen += 1
            self._init_frames.append(frame_bgr)
            self._update_changed(self._blurred(frame_bgr))
            if self.frames_seen == p.bg_init_frames:
                self._seed(np.median(np.stack(self._init_frames), axis=0).astype(np.uint8))
                self._init_frames = []
            self.foreground_mask = np.zeros(frame_bgr.shape[:2], np.uint8)
            return self._with_masks(Detections.empty())
        if p.detector == "mog2":
            raw = self._raw_mask_mog2(frame_bgr)
            self.changed_mask = raw
        elif p.detector == "knn":
            raw = self._raw_mask_knn(frame_bgr)
        else:
            raw = self._raw_mask_running_average(frame_bgr, hold_xywh)
        self.frames_seen += 1
        model_mask = raw
        if p.shadow_removal:
            background = (
                self._knn.getBackgroundImage()
                if self._knn is not None and p.detector == "knn"
                else self._mog2.getBackgroundImage()
                if self._mog2 is not None and p.detector == "mog2"
                else self._running_average_background()
            )
            if background is not None and background.shape == frame_bgr.shape:
                shadow = shadow_mask(
                    frame_bgr,
                    background,
                    raw,
                    alpha=p.shadow_alpha,
                    beta=p.shadow_beta,
                    sat=p.shadow_sat,
                    hue=p.shadow_hue,
                    texture=p.shadow_texture,
                    flat_grad=p.shadow_flat_grad,
                    window_px=p.shadow_window_px,
                )
                raw = np.where(shadow, 0, raw).astype(np.uint8)
        mask = clean_mask(raw, open_px=p.open_px, close_px=p.close_px)
        if self.frames_seen <= p.bg_init_frames:
            mask[:] = 0
        if p.ghost_frames > 0:
            mask = self._suppress_ghosts(frame_bgr, model_mask, mask)
        self.foreground_mask = mask
        return self._with_masks(mask_to_detections(mask, min_area_px=p.min_area_px))

    def _with_masks(self, detections: Detections) -> Detections:
        """The detections carrying this frame's masks (the attributes stay for older readers)."""
        return dataclasses.replace(
            detections, foreground_mask=self.foreground_mask, changed_mask=self.changed_mask
        )
