"""Scores: OTB one-pass (success, precision), multi-target CLEAR-MOT / IDF1 / HOTA, CDnet masks.

Conventions (followed so the numbers compare with published ones):
- OTB (Wu, Lim & Yang 2013): success(t) = share of scored frames with IoU > t (strict) for
  t = 0, 0.05, ..., 1 (21 thresholds); its AUC is the mean of the curve. precision(d) = share
  with centre error <= d px for d = 0..50; the headline is d = 20. A frame where the tracker
  gives no box has IoU 0 and infinite centre error; frames whose gt is ignored are left out.
- MOT: a gt box and a tracker box can match only at IoU >= 0.5; distances are 1 - IoU.
  CLEAR-MOT and IDF1 come from py-motmetrics with a distance matrix built here
  (motmetrics 1.4.0's own `iou_matrix` calls `np.asfarray`, which NumPy 2 removed).
  Tracker boxes that an ignored gt box claims in a joint matching (IoU >= 0.5) are removed
  before scoring, as TrackEval does for MOTChallenge distractors. MOTP is reported as the mean
  IoU of matches (higher is better), i.e. 1 - motmetrics' motp.
  HOTA follows Luiten et al. (IJCV 2021) and TrackEval's `hota.py`: mean over
  alpha = 0.05..0.95 of sqrt(DetA * AssA).
- CDnet (changedetection.net comparator): only pixels inside the spatial ROI (ROI.bmp
  nonzero) whose label is 0, 50 or 255 are evaluated; 85 (outside ROI) and 170 (unknown)
  are not. 255 is positive; 0 and 50 (shadow) are negative, so a detection on a shadow is
  a false positive (and is also counted in `shadow_fp`). Only frames in the temporal ROI
  count. A result pixel is foreground when its value is > 127.
"""

from __future__ import annotations

from collections.abc import Sequence as Seq
from dataclasses import asdict, dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from ..boxes import iou_matrix_xywh, iou_xywh  # noqa: F401  (re-exported for the evaluation)
from .datasets import CDNET_MOTION, CDNET_OUTSIDE_ROI, CDNET_UNKNOWN, FrameTruth

SUCCESS_THRESHOLDS = np.linspace(0.0, 1.0, 21)
PRECISION_THRESHOLDS_PX = np.arange(0, 51, dtype=np.float64)
PRECISION_AT_PX = 20.0
LOCK_IOU = 0.5
MOT_MATCH_IOU = 0.5
HOTA_ALPHAS = np.arange(0.05, 0.99, 0.05)
_EPS = np.finfo(np.float64).eps

Box = tuple[float, float, float, float]


# ---------------------------------------------------------------------------------------------
# Boxes


def centre_error_px(a_xywh: np.ndarray, b_xywh: np.ndarray) -> np.ndarray:
    """Euclidean distance between box centres, element-wise over (N, 4) boxes."""
    a = np.asarray(a_xywh, dtype=np.float64)
    b = np.asarray(b_xywh, dtype=np.float64)
    ca = a[..., :2] + a[..., 2:4] / 2.0
    cb = b[..., :2] + b[..., 2:4] / 2.0
    return np.sqrt(((ca - cb) ** 2).sum(axis=-1))


# ---------------------------------------------------------------------------------------------
# Single target (OTB one-pass evaluation)


@dataclass(frozen=True)
class SingleTargetScores:
    """OTB OPE scores of one tracker on one sequence.

    success_curve: (21,) over SUCCESS_THRESHOLDS; precision_curve: (51,) over 0..50 px.
    no_box_rate: share of scored frames where the tracker gave no (tracked) box.
    """

    frames_scored: int
    success_auc: float
    precision_20px: float
    lock_rate: float
    mean_iou: float
    no_box_rate: float
    success_curve: tuple[float, ...]
    precision_curve: tuple[float, ...]

    def to_dict(self) -> dict[str, object]:
        return asdict(self)


def per_frame_overlap(
    pred: Seq[Box | None], gt_xywh: np.ndarray, gt_valid: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """IoU and centre error (px) of the scored frames; a missing prediction gives 0 and inf.

    pred: one box or None per frame; gt_xywh: (N, 4); gt_valid: (N,) bool.
    """
    gt_xywh = np.asarray(gt_xywh, dtype=np.float64).reshape(-1, 4)
    gt_valid = np.asarray(gt_valid, dtype=bool)
    if len(pred) != len(gt_xywh) or len(gt_valid) != len(gt_xywh):
        raise ValueError(
            f"need one prediction per gt frame: {len(pred)} predictions, "
            f"{len(gt_xywh)} gt boxes, {len(gt_valid)} valid flags"
        )
    has = np.array([p is not None for p in pred], dtype=bool)
    pred_xywh = np.zeros_like(gt_xywh)
    if has.any():
        pred_xywh[has] = np.array([p for p in pred if p is not None], dtype=np.float64)
    iou = np.where(has, iou_xywh(pred_xywh, gt_xywh), 0.0)
    err = np.where(has, centre_error_px(pred_xywh, gt_xywh), np.inf)
    return iou[gt_valid], err[gt_valid]


def success_curve(iou: np.ndarray) -> np.ndarray:
    """Share of frames with IoU > t for each OTB threshold t (strict, as OTB's toolkit)."""
    iou = np.asarray(iou, dtype=np.float64)
    if iou.size == 0:
        return np.zeros(len(SUCCESS_THRESHOLDS))
    return (iou[None, :] > SUCCESS_THRESHOLDS[:, None]).mean(axis=1)


def precision_curve(err_px: np.ndarray) -> np.ndarray:
    """Share of frames with centre error <= d for d = 0..50 px."""
    err_px = np.asarray(err_px, dtype=np.float64)
    if err_px.size == 0:
        return np.zeros(len(PRECISION_THRESHOLDS_PX))
    return (err_px[None, :] <= PRECISION_THRESHOLDS_PX[:, None]).mean(axis=1)


def score_single(
    pred: Seq[Box | None], gt_xywh: np.ndarray, gt_valid: np.ndarray
) -> SingleTargetScores:
    """OTB one-pass scores of per-frame predictions against per-frame gt."""
    iou, err = per_frame_overlap(pred, gt_xywh, gt_valid)
    success = success_curve(iou)
    precision = precision_curve(err)
    at20 = int(np.flatnonzero(PRECISION_THRESHOLDS_PX == PRECISION_AT_PX)[0])
    n = int(iou.size)
    return SingleTargetScores(
        frames_scored=n,
        success_auc=float(success.mean()),
        precision_20px=float(precision[at20]),
        lock_rate=float((iou >= LOCK_IOU).mean()) if n else 0.0,
        mean_iou=float(iou.mean()) if n else 0.0,
        no_box_rate=float(np.isinf(err).mean()) if n else 0.0,
        success_curve=tuple(float(v) for v in success),
        precision_curve=tuple(float(v) for v in precision),
    )


def single_truth_arrays(
    truth: Seq[FrameTruth], track_id: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(N, 4) boxes and (N,) valid flags of one target (the first identity if None)."""
    boxes = np.zeros((len(truth), 4))
    valid = np.zeros(len(truth), dtype=bool)
    for index, frame in enumerate(truth):
        rows = (
            np.flatnonzero(frame.ids == track_id)
            if track_id is not None
            else np.arange(min(len(frame), 1))
        )
        if len(rows):
            boxes[index] = frame.boxes_xywh[rows[0]]
            valid[index] = not bool(frame.ignore[rows[0]])
    return boxes, valid


# ---------------------------------------------------------------------------------------------
# Multi target


@dataclass(frozen=True)
class FramePrediction:
    """Tracker output of one frame: ids (K,) int, boxes_xywh (K, 4)."""

    ids: np.ndarray
    boxes_xywh: np.ndarray

    @staticmethod
    def from_pairs(pairs: Seq[tuple[int, Box]]) -> FramePrediction:
        if not pairs:
            return FramePrediction(np.zeros(0, np.int64), np.zeros((0, 4)))
        return FramePrediction(
            np.array([p[0] for p in pairs], np.int64),
            np.array([p[1] for p in pairs], np.float64).reshape(-1, 4),
        )


@dataclass(frozen=True)
class MultiTargetScores:
    """CLEAR-MOT, identity and HOTA scores of one tracker on one sequence.

    motp_iou: mean IoU of matched pairs (higher is better). Counts are over all frames.
    """

    mota: float
    motp_iou: float
    idf1: float
    hota: float
    deta: float
    assa: float
    id_switches: int
    false_positives: int
    misses: int
    gt_boxes: int
    gt_tracks: int
    mostly_tracked: int
    partially_tracked: int
    mostly_lost: int
    precision: float
    recall: float
    ignored_predictions: int

    def to_dict(self) -> dict[str, object]:
        return asdict(self)


def drop_ignored_predictions(
    pred: FramePrediction, truth: FrameTruth
) -> tuple[FramePrediction, int]:
    """Remove tracker boxes that an ignored gt box claims.

    As TrackEval's MOTChallenge preprocessing: one Hungarian matching of the tracker boxes to
    all gt boxes (pairs under IoU 0.5 cannot match); boxes matched to an ignored gt box are
    dropped, so a box on a visible person next to a hidden one is kept.
    """
    if not truth.ignore.any() or len(pred.ids) == 0:
        return pred, 0
    iou = iou_matrix_xywh(truth.boxes_xywh, pred.boxes_xywh)
    iou[iou < MOT_MATCH_IOU - _EPS] = 0.0
    rows, cols = linear_sum_assignment(-iou)
    matched = iou[rows, cols] > _EPS
    drop = cols[matched & truth.ignore[rows]]
    keep = np.setdiff1d(np.arange(len(pred.ids)), drop)
    return FramePrediction(pred.ids[keep], pred.boxes_xywh[keep]), int(len(drop))


def mot_distance_matrix(gt_xywh: np.ndarray, pred_xywh: np.ndarray) -> np.ndarray:
    """(G, P) 1 - IoU, NaN where IoU < 0.5 (no match possible): what MOTAccumulator expects."""
    iou = iou_matrix_xywh(gt_xywh, pred_xywh)
    dist = 1.0 - iou
    dist[iou < MOT_MATCH_IOU - _EPS] = np.nan
    return dist


def _prepare(
    preds: Seq[FramePrediction], truth: Seq[FrameTruth]
) -> tuple[list[FrameTruth], list[FramePrediction], int]:
    if len(preds) != len(truth):
        raise ValueError(
            f"need one prediction per gt frame: {len(preds)} predictions, {len(truth)} gt frames"
        )
    gts: list[FrameTruth] = []
    kept: list[FramePrediction] = []
    dropped = 0
    for pred, frame in zip(preds, truth, strict=True):
        pred, n = drop_ignored_predictions(pred, frame)
        dropped += n
        gts.append(frame.scored())
        kept.append(pred)
    return gts, kept, dropped


def hota(preds: Seq[FramePrediction], truth: Seq[FrameTruth]) -> tuple[float, float, float]:
    """(HOTA, DetA, AssA), each averaged over alpha = 0.05..0.95 (Luiten et al. 2021).

    `truth` must hold only scored boxes (see `_prepare`).
    """
    gt_index = {int(i): k for k, i in enumerate(sorted({int(i) for f in truth for i in f.ids}))}
    tr_index = {int(i): k for k, i in enumerate(sorted({int(i) for p in preds for i in p.ids}))}
    n_gt, n_tr = len(gt_index), len(tr_index)
    if n_gt == 0 or n_tr == 0:
        return 0.0, 0.0, 0.0
    potential = np.zeros((n_gt, n_tr))
    gt_count = np.zeros((n_gt, 1))
    tr_count = np.zeros((1, n_tr))
    frames = []
    for pred, frame in zip(preds, truth, strict=True):
        g = np.array([gt_index[int(i)] for i in frame.ids], dtype=np.int64)
        t = np.array([tr_index[int(i)] for i in pred.ids], dtype=np.int64)
        sim = iou_matrix_xywh(frame.boxes_xywh, pred.boxes_xywh)
        frames.append((g, t, sim))
        if len(g) and len(t):
            # Soft co-occurrence of identities, normalised per frame (TrackEval's sim_iou).
            denom = sim.sum(0)[None, :] + sim.sum(1)[:, None] - sim
            soft = np.zeros_like(sim)
            np.divide(sim, denom, out=soft, where=denom > _EPS)
            potential[g[:, None], t[None, :]] += soft
        gt_count[g] += 1
        tr_count[0, t] += 1
    alignment = potential / (gt_count + tr_count - potential)
    tp = np.zeros(len(HOTA_ALPHAS))
    fn = np.zeros(len(HOTA_ALPHAS))
    fp = np.zeros(len(HOTA_ALPHAS))
    matches = np.zeros((len(HOTA_ALPHAS), n_gt, n_tr))
    for g, t, sim in frames:
        if len(g) == 0 or len(t) == 0:
            fn += len(g)
            fp += len(t)
            continue
        rows, cols = linear_sum_assignment(-(alignment[g[:, None], t[None, :]] * sim))
        for a, alpha in enumerate(HOTA_ALPHAS):
            ok = sim[rows, cols] >= alpha - _EPS
            r, c = rows[ok], cols[ok]
            tp[a] += len(r)
            fn[a] += len(g) - len(r)
            fp[a] += len(t) - len(r)
            matches[a][g[r], t[c]] += 1
    det_a = tp / np.maximum(1.0, tp + fn + fp)
    ass_a = np.zeros(len(HOTA_ALPHAS))
    for a in range(len(HOTA_ALPHAS)):
        m = matches[a]
        per_pair = m / np.maximum(1.0, gt_count + tr_count - m)
        ass_a[a] = (m * per_pair).sum() / max(1.0, tp[a])
    h = np.sqrt(det_a * ass_a)
    return float(h.mean()), float(det_a.mean()), float(ass_a.mean())


def score_multi(preds: Seq[FramePrediction], truth: Seq[FrameTruth]) -> MultiTargetScores:
    """CLEAR-MOT (MOTA, MOTP), IDF1, track coverage and HOTA of a multi-target run."""
    import motmetrics as mm

    gts, kept, dropped = _prepare(preds, truth)
    acc = mm.MOTAccumulator(auto_id=True)
    for frame, pred in zip(gts, kept, strict=True):
        acc.update(
            [int(i) for i in frame.ids],
            [int(i) for i in pred.ids],
            mot_distance_matrix(frame.boxes_xywh, pred.boxes_xywh),
        )
    names = [
        "mota",
        "motp",
        "idf1",
        "num_switches",
        "num_false_positives",
        "num_misses",
        "num_objects",
        "num_unique_objects",
        "mostly_tracked",
        "partially_tracked",
        "mostly_lost",
        "precision",
        "recall",
    ]
    summary = mm.metrics.create().compute(acc, metrics=names, name="run")
    row = {name: summary[name].iloc[0] for name in names}

    def number(name: str) -> float:
        value = float(row[name])
        return value if np.isfinite(value) else 0.0

    h, det_a, ass_a = hota(kept, gts)
    return MultiTargetScores(
        mota=number("mota"),
        motp_iou=1.0 - float(row["motp"]) if np.isfinite(float(row["motp"])) else 0.0,
        idf1=number("idf1"),
        hota=h,
        deta=det_a,
        assa=ass_a,
        id_switches=int(number("num_switches")),
        false_positives=int(number("num_false_positives")),
        misses=int(number("num_misses")),
        gt_boxes=int(number("num_objects")),
        gt_tracks=int(number("num_unique_objects")),
        mostly_tracked=int(number("mostly_tracked")),
        partially_tracked=int(number("partially_tracked")),
        mostly_lost=int(number("mostly_lost")),
        precision=number("precision"),
        recall=number("recall"),
        ignored_predictions=dropped,
    )


# ---------------------------------------------------------------------------------------------
# Motion masks (CDnet)


@dataclass(frozen=True)
class MaskCounts:
    """Pixel counts over the evaluated pixels; shadow_fp: detections on shadow (label 50)."""

    tp: int = 0
    fp: int = 0
    fn: int = 0
    tn: int = 0
    shadow_fp: int = 0

    def __add__(self, other: MaskCounts) -> MaskCounts:
        return MaskCounts(
            self.tp + other.tp,
            self.fp + other.fp,
            self.fn + other.fn,
            self.tn + other.tn,
            self.shadow_fp + other.shadow_fp,
        )


@dataclass(frozen=True)
class MotionScores:
    frames_scored: int
    tp: int
    fp: int
    fn: int
    tn: int
    shadow_fp: int
    precision: float
    recall: float
    f_measure: float
    specificity: float
    pwc: float  # percentage of wrong classifications, as CDnet reports it

    def to_dict(self) -> dict[str, object]:
        return asdict(self)


def mask_counts(
    pred_mask: np.ndarray, gt_labels: np.ndarray, roi_mask: np.ndarray | None = None
) -> MaskCounts:
    """CDnet confusion counts of one frame.

    pred_mask: (H, W) result, foreground where > 127; gt_labels: (H, W) CDnet labels;
    roi_mask: (H, W) spatial ROI, evaluated where nonzero (None = everywhere).
    """
    if pred_mask.shape[:2] != gt_labels.shape[:2]:
        raise ValueError(
            f"mask shapes differ: result {pred_mask.shape[:2]}, gt {gt_labels.shape[:2]}"
        )
    evaluated = (gt_labels != CDNET_OUTSIDE_ROI) & (gt_labels != CDNET_UNKNOWN)
    if roi_mask is not None:
        if roi_mask.shape[:2] != gt_labels.shape[:2]:
            raise ValueError(
                f"ROI shape {roi_mask.shape[:2]} differs from gt {gt_labels.shape[:2]}"
            )
        evaluated &= roi_mask > 0
    fg = pred_mask > 127
    positive = gt_labels == CDNET_MOTION
    negative = evaluated & ~positive
    positive &= evaluated
    return MaskCounts(
        tp=int(np.count_nonzero(fg & positive)),
        fp=int(np.count_nonzero(fg & negative)),
        fn=int(np.count_nonzero(~fg & positive)),
        tn=int(np.count_nonzero(~fg & negative)),
        shadow_fp=int(np.count_nonzero(fg & evaluated & (gt_labels == 50))),
    )


def motion_scores(counts: MaskCounts, frames_scored: int) -> MotionScores:
    """Precision, recall, F-measure, specificity and PWC from summed counts (0 when undefined)."""
    tp, fp, fn, tn = counts.tp, counts.fp, counts.fn, counts.tn
    precision = tp / (tp + fp) if tp + fp else 0.0
    recall = tp / (tp + fn) if tp + fn else 0.0
    f = 2 * precision * recall / (precision + recall) if precision + recall else 0.0
    total = tp + fp + fn + tn
    return MotionScores(
        frames_scored,
        tp,
        fp,
        fn,
        tn,
        counts.shadow_fp,
        precision,
        recall,
        f,
        tn / (tn + fp) if tn + fp else 0.0,
        100.0 * (fn + fp) / total if total else 0.0,
    )
