"""Box conventions: `xywh` is top-left corner, width, height; `cxcywh` is centre, width,
height; `xyxy` is two corners. All in pixels."""

from __future__ import annotations

import numpy as np


def xywh_to_cxcywh(boxes_xywh: np.ndarray) -> np.ndarray:
    boxes = np.asarray(boxes_xywh, dtype=np.float64)
    return np.concatenate([boxes[..., :2] + boxes[..., 2:] / 2, boxes[..., 2:]], axis=-1)


def cxcywh_to_xywh(boxes_cxcywh: np.ndarray) -> np.ndarray:
    boxes = np.asarray(boxes_cxcywh, dtype=np.float64)
    return np.concatenate([boxes[..., :2] - boxes[..., 2:] / 2, boxes[..., 2:]], axis=-1)


def iou_matrix_xywh(a_xywh: np.ndarray, b_xywh: np.ndarray) -> np.ndarray:
    """Intersection over union of every box of `a` (M, 4) with every box of `b` (K, 4): (M, K).
    Degenerate boxes (zero area) have IoU 0 with everything."""
    a = np.asarray(a_xywh, dtype=np.float64).reshape(-1, 4)
    b = np.asarray(b_xywh, dtype=np.float64).reshape(-1, 4)
    ax2, ay2 = a[:, 0] + a[:, 2], a[:, 1] + a[:, 3]
    bx2, by2 = b[:, 0] + b[:, 2], b[:, 1] + b[:, 3]
    iw = np.clip(np.minimum(ax2[:, None], bx2[None]) - np.maximum(a[:, 0, None], b[None, :, 0]), 0, None)
    ih = np.clip(np.minimum(ay2[:, None], by2[None]) - np.maximum(a[:, 1, None], b[None, :, 1]), 0, None)
    inter = iw * ih
    union = (a[:, 2] * a[:, 3])[:, None] + (b[:, 2] * b[:, 3])[None] - inter
    return np.divide(inter, union, out=np.zeros_like(inter), where=union > 0)


def iou_xywh(a_xywh: np.ndarray, b_xywh: np.ndarray) -> float:
    """IoU of two boxes."""
    return float(iou_matrix_xywh(a_xywh, b_xywh)[0, 0])


def clip_xywh(box_xywh: np.ndarray, width: int, height: int) -> np.ndarray:
    """The part of a box inside a width x height image (zero size if none)."""
    x1 = np.clip(box_xywh[0], 0, width)
    y1 = np.clip(box_xywh[1], 0, height)
    x2 = np.clip(box_xywh[0] + box_xywh[2], 0, width)
    y2 = np.clip(box_xywh[1] + box_xywh[3], 0, height)
    return np.array([x1, y1, x2 - x1, y2 - y1], dtype=np.float64)
