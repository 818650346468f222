"""People detection with OpenCV's Dalal-Triggs HOG + linear SVM (Dalal & Triggs, CVPR 2005).

A pure function of one frame; nothing here keeps state between frames. The detector's window
is 64x128 px with the person about 96 px tall inside it, so people much shorter than
~100 px are missed unless the frame is upscaled first (`upscale`). Boxes are shrunk from the
padded window to the person as OpenCV's `samples/python/peopledetect.py` draws them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

HOG_WINDOW_PX = (64, 128)  # (width, height) of the default people detector's window
# peopledetect.py: the window pads the person; its drawn box is x + 0.15w, y + 0.05h, 0.7w x 0.9h.
SHRINK_X_FRAC = 0.15
SHRINK_Y_FRAC = 0.05
SHRINK_W_FRAC = 0.7
SHRINK_H_FRAC = 0.9


@dataclass(frozen=True)
class PeopleDetections:
    """People found in one frame.

    boxes_xywh: (K, 4) float64 person boxes in the frame's pixels (top-left, width, height).
    scores: (K,) float64 SVM margins of the grouped windows (higher = surer; 0 is the
        SVM's own boundary).
    """

    boxes_xywh: np.ndarray
    scores: np.ndarray

    @staticmethod
    def empty() -> PeopleDetections:
        return PeopleDetections(np.zeros((0, 4)), np.zeros(0))

    def __len__(self) -> int:
        return len(self.boxes_xywh)


def people_hog() -> cv2.HOGDescriptor:
    """OpenCV's default HOG descriptor with its built-in people SVM (about 1 ms to build)."""
    hog = cv2.HOGDescriptor()
    hog.setSVMDetector(np.asarray(cv2.HOGDescriptor.getDefaultPeopleDetector(), np.float32))
    return hog


def shrink_window_xywh(windows_xywh: np.ndarray) -> np.ndarray:
    """Person boxes inside (K, 4) HOG windows: x += 0.15w, y += 0.05h, w *= 0.7, h *= 0.9."""
    windows = np.asarray(windows_xywh, dtype=np.float64).reshape(-1, 4)
    x, y, w, h = windows.T
    return np.stack(
        [x + SHRINK_X_FRAC * w, y + SHRINK_Y_FRAC * h, SHRINK_W_FRAC * w, SHRINK_H_FRAC * h], axis=1
    )


def keep_centre_xywh(
    windows_xywh: np.ndarray, *, width_share: float, height_share: float
) -> np.ndarray:
    """The centred part (K, 4) of (K, 4) windows keeping `width_share` of each window's width
    and `height_share` of its height (a tighter box than peopledetect.py's drawing)."""
    windows = np.asarray(windows_xywh, dtype=np.float64).reshape(-1, 4)
    x, y, w, h = windows.T
    return np.stack(
        [
            x + (1 - width_share) / 2 * w,
            y + (1 - height_share) / 2 * h,
            width_share * w,
            height_share * h,
        ],
        axis=1,
    )


def detect_people(
    frame_bgr: np.ndarray,
    *,
    upscale: float = 1.0,
    win_stride_px: tuple[int, int] = (8, 8),
    padding_px: tuple[int, int] = (8, 8),
    scale_step: float = 1.05,
    min_score: float = 0.0,
    hog: cv2.HOGDescriptor | None = None,
    box_share: tuple[float, float] | None = None,
) -> PeopleDetections:
    """Person boxes in one BGR frame by HOG `detectMultiScale`, in the frame's own pixels.

    frame_bgr: (H, W, 3) uint8. upscale: the frame is resized by this factor before
        detection (> 1 finds people shorter than ~100 px; boxes are mapped back).
    win_stride_px, padding_px, scale_step: `detectMultiScale`'s winStride, padding, scale.
    min_score: windows with a lower SVM score are dropped.
    hog: a descriptor from `people_hog()` to reuse across frames (built here if None).
    box_share: (width, height) share of the window kept, centred (`keep_centre_xywh`); None
        shrinks as peopledetect.py draws (`shrink_window_xywh`).
    """
    if frame_bgr.ndim != 3 or frame_bgr.shape[2] != 3 or frame_bgr.dtype != np.uint8:
        raise ValueError(
            f"frame_bgr must be uint8 (H, W, 3), got {frame_bgr.dtype} {frame_bgr.shape}"
        )
    if not 0.1 <= upscale <= 8.0:
        raise ValueError(f"upscale must be in [0.1, 8], got {upscale}")
    if not scale_step > 1.0:
        raise ValueError(f"scale_step must be > 1, got {scale_step}")
    image = frame_bgr
    if upscale != 1.0:
        height, width = frame_bgr.shape[:2]
        size = (max(1, round(width * upscale)), max(1, round(height * upscale)))
        image = cv2.resize(frame_bgr, size, interpolation=cv2.INTER_LINEAR)
    if image.shape[1] < HOG_WINDOW_PX[0] or image.shape[0] < HOG_WINDOW_PX[1]:
        return PeopleDetections.empty()  # smaller than one window: nothing can be found
    windows, weights = (hog or people_hog()).detectMultiScale(
        image, winStride=win_stride_px, padding=padding_px, scale=scale_step
    )
    if len(windows) == 0:
        return PeopleDetections.empty()
    scores = np.asarray(weights, dtype=np.float64).reshape(-1)
    keep = scores >= min_score
    kept = np.asarray(windows, dtype=np.float64)[keep]
    boxes = (
        shrink_window_xywh(kept)
        if box_share is None
        else keep_centre_xywh(kept, width_share=box_share[0], height_share=box_share[1])
    ) / upscale
    return PeopleDetections(boxes, scores[keep])


def crop_around_xywh(
    box_xywh: np.ndarray,
    *,
    margin: float,
    box_share: tuple[float, float],
    frame_wh: tuple[int, int],
) -> tuple[int, int, int, int]:
    """The frame region (xyxy, whole pixels, clipped) that holds the detector window of a person
    box (the box divided by `box_share`, centred) grown by `margin` of its size on every side."""
    x, y, w, h = np.asarray(box_xywh, dtype=np.float64)
    win_w, win_h = w / box_share[0], h / box_share[1]
    cx, cy = x + w / 2, y + h / 2
    half_w, half_h = win_w * (0.5 + margin), win_h * (0.5 + margin)
    width, height = frame_wh
    return (
        max(0, int(np.floor(cx - half_w))),
        max(0, int(np.floor(cy - half_h))),
        min(width, int(np.ceil(cx + half_w))),
        min(height, int(np.ceil(cy + half_h))),
    )


def detect_people_near(
    frame_bgr: np.ndarray,
    boxes_xywh: np.ndarray,
    *,
    margin: float,
    smallest: float,
    box_share: tuple[float, float],
    **detect: Any,
) -> PeopleDetections:
    """People about the size of (K, 4) person boxes found around them: `detect_people` on
    each box's region (`crop_around_xywh`), scaled so that a person `smallest` times the box's
    height fills the detector's window; the crop's pyramid then holds only the sizes from
    there up to the crop, so a crop costs a few small images instead of the frame's pyramid.
    Boxes are in frame pixels. `detect`: `detect_people`'s other options (not `upscale`)."""
    height, width = frame_bgr.shape[:2]
    found_boxes, found_scores = [], []
    for box in np.asarray(boxes_xywh, dtype=np.float64).reshape(-1, 4):
        x1, y1, x2, y2 = crop_around_xywh(
            box, margin=margin, box_share=box_share, frame_wh=(width, height)
        )
        window_h = box[3] / box_share[1]
        scale = float(np.clip(HOG_WINDOW_PX[1] / (smallest * window_h), 0.1, 8.0))
        found = detect_people(frame_bgr[y1:y2, x1:x2], upscale=scale, box_share=box_share, **detect)
        found_boxes.append(found.boxes_xywh + np.array([x1, y1, 0, 0], dtype=np.float64))
        found_scores.append(found.scores)
    if not found_boxes:
        return PeopleDetections.empty()
    return PeopleDetections(np.concatenate(found_boxes), np.concatenate(found_scores))
