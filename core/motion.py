"""Motion detection (paper 4.2): background subtraction on a stationary camera.

The paper's model: the first frames build the background, which then follows a running
average of every new frame; moving objects are where a frame differs from it.
"""

from __future__ import annotations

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


class MotionDetector:
    """Foreground mask and detection boxes per frame, from a running-average background
    (the paper's) or OpenCV's MOG2."""

    def __init__(self, params: TrackerParams) -> None:
        self.params = params
        self._background: np.ndarray | None = None
        self._mog2: cv2.BackgroundSubtractorMOG2 | None = None
        self.frames_seen = 0
        self.foreground_mask: np.ndarray | None = None
        # Pixels that changed over the last two frames: a moving object changes at its edges,
        # the background it uncovered (a ghost in the running average) does not.
        self.changed_mask: np.ndarray | None = None
        self._recent_frames: list[np.ndarray] = []  # the last two blurred colour frames

    def set_params(self, params: TrackerParams) -> None:
        if params.detector != self.params.detector:
            self._background, self._mog2 = None, None
        self.params = params

    def _raw_mask_running_average(self, frame_bgr: np.ndarray, hold_xywh: np.ndarray | None) -> np.ndarray:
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
        if p.colour_difference:
            blurred = grey  # already the blurred colour frame
        else:
            blurred = cv2.GaussianBlur(frame_bgr, (p.blur_px | 1,) * 2, 0) if p.blur_px > 1 else frame_bgr
        self._recent_frames = [*self._recent_frames[-1:], blurred]
        changed = _channel_max(cv2.absdiff(blurred, self._recent_frames[0]))
        difference = cv2.absdiff(grey, cv2.convertScaleAbs(self._background))
        if grey.ndim == 3:
            difference = _channel_max(difference)
        self.changed_mask = np.where(changed > p.fg_threshold, 255, 0).astype(np.uint8)
        mask = np.where(difference > p.fg_threshold, 255, 0).astype(np.uint8)
        # While the background is being built, average the first frames equally.
        rate = max(p.bg_learning_rate, 1.0 / (self.frames_seen + 1)) \
            if self.frames_seen < p.bg_init_frames else p.bg_learning_rate
        learn = None
        if hold_xywh is not None and len(hold_xywh) and self.frames_seen >= p.bg_init_frames:
            learn = np.full(grey.shape[:2], 255, np.uint8)
            for x, y, w, h in np.asarray(hold_xywh, dtype=np.int64):
                learn[max(0, y):max(0, y + h), max(0, x):max(0, x + w)] = 0
        cv2.accumulateWeighted(grey, self._background, rate, learn)
        return mask

    def _raw_mask_mog2(self, frame_bgr: np.ndarray) -> np.ndarray:
        if self._mog2 is None:
            self._mog2 = cv2.createBackgroundSubtractorMOG2(detectShadows=True)
        mask = self._mog2.apply(frame_bgr, learningRate=self.params.bg_learning_rate)
        return np.where(mask == 255, 255, 0).astype(np.uint8)  # 127 marks shadows

    def apply(self, frame_bgr: np.ndarray, hold_xywh: np.ndarray | None = None) -> Detections:
        """Update the background with this frame and return its detections.

        hold_xywh: (K, 4) boxes where the running average is not updated (tracked objects).
        """
        p = self.params
        if p.detector == "mog2":
            raw = self._raw_mask_mog2(frame_bgr)
            self.changed_mask = raw
        else:
            raw = self._raw_mask_running_average(frame_bgr, hold_xywh)
        self.frames_seen += 1
        mask = clean_mask(raw, open_px=p.open_px, close_px=p.close_px)
        if self.frames_seen <= p.bg_init_frames:
            mask[:] = 0
        self.foreground_mask = mask
        return mask_to_detections(mask, min_area_px=p.min_area_px)
