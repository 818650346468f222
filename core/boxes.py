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


def iou_xywh(a_xywh: np.ndarray, b_xywh: np.ndarray) -> np.ndarray:
    """Element-wise IoU of boxes (..., 4) in broadcastable shapes; 0 where a box is empty."""
    a = np.asarray(a_xywh, dtype=np.float64)
    b = np.asarray(b_xywh, dtype=np.float64)
    ax2, ay2 = a[..., 0] + a[..., 2], a[..., 1] + a[..., 3]
    bx2, by2 = b[..., 0] + b[..., 2], b[..., 1] + b[..., 3]
    iw = np.maximum(np.minimum(ax2, bx2) - np.maximum(a[..., 0], b[..., 0]), 0.0)
    ih = np.maximum(np.minimum(ay2, by2) - np.maximum(a[..., 1], b[..., 1]), 0.0)
    inter = iw * ih
    union = (
        np.maximum(a[..., 2], 0) * np.maximum(a[..., 3], 0)
        + np.maximum(b[..., 2], 0) * np.maximum(b[..., 3], 0)
        - inter
    )
    out = np.zeros(np.broadcast(ax2, bx2).shape)
    np.divide(inter, union, out=out, where=union > 0)
    return out


def iou_matrix_xywh(a_xywh: np.ndarray, b_xywh: np.ndarray) -> np.ndarray:
    """IoU of every box of `a` (M, 4) with every box of `b` (K, 4): (M, K)."""
    a = np.asarray(a_xywh, dtype=np.float64).reshape(-1, 4)
    b = np.asarray(b_xywh, dtype=np.float64).reshape(-1, 4)
    return iou_xywh(a[:, None, :], b[None, :, :])


def clip_xywh(box_xywh: np.ndarray, width: int, height: int) -> np.ndarray:
    """The part of a box inside a width x height image (zero size if none)."""
    x1 = np.clip(box_xywh[0], 0, width)
    y1 = np.clip(box_xywh[1], 0, height)
    x2 = np.clip(box_xywh[0] + box_xywh[2], 0, width)
    y2 = np.clip(box_xywh[1] + box_xywh[3], 0, height)
    return np.array([x1, y1, x2 - x1, y2 - y1], dtype=np.float64)
