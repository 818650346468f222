"""Track lifecycle from an object detector's boxes (births='detector' or 'both'): which
detection belongs to which track, and which unmatched detections have persisted long
enough to start a track. Pure functions of boxes; the tracker holds the state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .boxes import iou_matrix_xywh


@dataclass(frozen=True)
class Assignment:
    """pairs: (M, 2) int rows of (track index, detection index), each IoU >= the minimum;
    unmatched: indices of detections that belong to no track."""

    pairs: np.ndarray
    unmatched: np.ndarray


def assign_detections(track_boxes_xywh: np.ndarray, detection_boxes_xywh: np.ndarray, *,
                      min_iou: float) -> Assignment:
    """One-to-one assignment of detections (K, 4) to tracks (T, 4) maximising total IoU
    (Hungarian method); a pair below `min_iou` is no match."""
    tracks = np.asarray(track_boxes_xywh, dtype=np.float64).reshape(-1, 4)
    dets = np.asarray(detection_boxes_xywh, dtype=np.float64).reshape(-1, 4)
    if len(tracks) == 0 or len(dets) == 0:
        return Assignment(np.zeros((0, 2), np.int64), np.arange(len(dets)))
    # Imported here: scipy.optimize costs half a second at start-up, and only detector
    # births need it.
    from scipy.optimize import linear_sum_assignment

    iou = iou_matrix_xywh(tracks, dets)
    rows, cols = linear_sum_assignment(-iou)
    keep = iou[rows, cols] >= min_iou
    pairs = np.stack([rows[keep], cols[keep]], axis=1).astype(np.int64)
    unmatched = np.setdiff1d(np.arange(len(dets)), pairs[:, 1])
    return Assignment(pairs, unmatched)


@dataclass(frozen=True)
class PendingBirth:
    """An unmatched detection seen on `hits` detector runs in a row, not yet a track."""

    box_xywh: np.ndarray
    hits: int


def confirm_births(pending: list[PendingBirth], detections_xywh: np.ndarray, *, min_iou: float,
                   birth_hits: int) -> tuple[list[PendingBirth], np.ndarray]:
    """Carry pending births over one detector run.

    Each unmatched detection (K, 4) continues the pending birth it overlaps best (IoU >=
    `min_iou`) or starts a new one; those reaching `birth_hits` are returned as boxes (B, 4)
    to start tracks from, the rest stay pending. A pending birth not seen again is dropped.
    """
    dets = np.asarray(detections_xywh, dtype=np.float64).reshape(-1, 4)
    previous = np.array([p.box_xywh for p in pending]).reshape(-1, 4)
    link = assign_detections(previous, dets, min_iou=min_iou)
    hits = np.ones(len(dets), np.int64)
    for old, new in link.pairs:
        hits[new] = pending[old].hits + 1
    born = hits >= birth_hits
    still = [PendingBirth(dets[i], int(hits[i])) for i in np.flatnonzero(~born)]
    return still, dets[born]
