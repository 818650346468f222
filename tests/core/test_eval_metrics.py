"""Metric code against hand-computed cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from core.evaluation.datasets import FrameTruth
from core.evaluation.metrics import (
    FramePrediction,
    MaskCounts,
    centre_error_px,
    hota,
    iou_matrix_xywh,
    iou_xywh,
    mask_counts,
    motion_scores,
    score_multi,
    score_single,
    success_curve,
)

GT = [0.0, 0.0, 10.0, 10.0]


def truth(rows: list[tuple[int, list[float], bool]]) -> FrameTruth:
    """One frame's truth from (id, box, ignore) rows."""
    if not rows:
        return FrameTruth.empty()
    return FrameTruth(
        np.array([r[0] for r in rows]),
        np.array([r[1] for r in rows], float),
        np.array([r[2] for r in rows]),
    )


def pred(rows: list[tuple[int, list[float]]]) -> FramePrediction:
    return FramePrediction.from_pairs([(i, tuple(b)) for i, b in rows])  # type: ignore[misc]


def test_iou_of_known_boxes() -> None:
    # Half-overlapping 10x10 squares: intersection 50, union 150.
    assert iou_xywh(np.array(GT), np.array([5.0, 0, 10, 10])) == pytest.approx(1 / 3)
    assert iou_xywh(np.array(GT), np.array([20.0, 0, 10, 10])) == 0.0  # disjoint
    assert iou_xywh(np.array(GT), np.array([2.0, 2, 5, 5])) == pytest.approx(25 / 100)  # contained
    assert iou_xywh(np.array(GT), np.array([0.0, 0, 0, 0])) == 0.0  # empty box, no NaN
    m = iou_matrix_xywh(
        np.array([GT, [5.0, 0, 10, 10]]), np.array([GT, [20.0, 0, 10, 10], [5.0, 0, 10, 10]])
    )
    assert m.shape == (2, 3)
    np.testing.assert_allclose(m, [[1, 0, 1 / 3], [1 / 3, 0, 1]])
    assert centre_error_px(np.array(GT), np.array([3.0, 4, 10, 10])) == pytest.approx(5.0)


def test_success_curve_is_strict_greater_than() -> None:
    curve = success_curve(np.array([1.0, 0.5, 0.25, 0.0]))
    # t = 0..0.2: three frames above; t = 0.25..0.45: two; t = 0.5..0.95: one (0.5 is not > 0.5);
    # t = 1: none.
    expected = [0.75] * 5 + [0.5] * 5 + [0.25] * 10 + [0.0]
    np.testing.assert_allclose(curve, expected)


def test_score_single_known_sequence() -> None:
    gt = np.array([GT] * 5)
    valid = np.array([True, True, True, True, False])
    preds = [tuple(GT), (0.0, 0.0, 10.0, 5.0), (0.0, 0.0, 5.0, 5.0), None, (90.0, 90.0, 1.0, 1.0)]
    s = score_single(preds, gt, valid)  # type: ignore[arg-type]
    # IoUs 1, 0.5, 0.25, 0 (no box); the last frame's gt is ignored, so its bad box is not scored.
    assert s.frames_scored == 4
    assert s.success_auc == pytest.approx((5 * 0.75 + 5 * 0.5 + 10 * 0.25) / 21)
    assert s.lock_rate == pytest.approx(0.5)
    assert s.mean_iou == pytest.approx(1.75 / 4)
    assert s.no_box_rate == pytest.approx(1 / 4)
    # Centre errors 0, 2.5, 3.54, inf.
    assert s.precision_curve[0] == pytest.approx(0.25)
    assert s.precision_curve[2] == pytest.approx(0.25)
    assert s.precision_curve[3] == pytest.approx(0.5)
    assert s.precision_curve[4] == pytest.approx(0.75)
    assert s.precision_20px == pytest.approx(0.75)


def test_perfect_tracker_scores_otb_maximum() -> None:
    gt = np.array([[i, 2.0 * i, 10.0, 20.0] for i in range(8)])
    s = score_single([tuple(b) for b in gt], gt, np.ones(8, bool))
    # IoU 1 is > every threshold but t = 1 itself, so OTB's maximum AUC is 20/21.
    assert s.success_auc == pytest.approx(20 / 21)
    assert s.precision_20px == 1.0 and s.lock_rate == 1.0 and s.mean_iou == 1.0


def test_score_single_rejects_length_mismatch() -> None:
    with pytest.raises(ValueError, match="one prediction per gt frame"):
        score_single([None], np.array([GT, GT]), np.ones(2, bool))


def test_identity_switch_counts_once() -> None:
    frames = [truth([(1, GT, False)])] * 4
    preds = [pred([(7, GT)]), pred([(7, GT)]), pred([(8, GT)]), pred([(8, GT)])]
    s = score_multi(preds, frames)
    assert s.id_switches == 1
    assert s.mota == pytest.approx(1 - 1 / 4)  # 1 - (FN + FP + IDSW) / GT = 1 - 1/4
    # IDF1: the best one-to-one identity pairing covers 2 of 4 frames: 2*2 / (2*4) = 0.5.
    assert s.idf1 == pytest.approx(0.5)
    assert s.motp_iou == pytest.approx(1.0)
    # HOTA: DetA 1; AssA = 2 * (2 / (4 + 2 - 2)) / 4 = 0.5 for each identity -> sqrt(0.5).
    assert s.deta == pytest.approx(1.0)
    assert s.assa == pytest.approx(0.5)
    assert s.hota == pytest.approx(math.sqrt(0.5))


def test_misses_false_positives_and_ignored_boxes() -> None:
    b2 = [30.0, 0, 10, 10]
    hidden = [60.0, 0, 10, 10]
    frames = [
        truth([(1, GT, False), (2, b2, False)]),
        truth([(1, GT, False), (2, b2, False), (3, hidden, True)]),
        truth([(1, GT, False), (2, b2, False)]),
    ]
    preds = [
        pred([(1, GT), (2, b2)]),
        pred(
            [(1, GT), (2, b2), (5, [100.0, 100, 10, 10]), (6, [60.0, 1, 10, 10])]
        ),  # FP; box on ignored gt
        pred([(1, GT)]),
    ]  # object 2 missed
    s = score_multi(preds, frames)
    assert s.gt_boxes == 6  # the ignored box is not a gt box
    assert s.misses == 1 and s.false_positives == 1 and s.id_switches == 0
    assert s.ignored_predictions == 1  # the box on the hidden person is neither hit nor FP
    assert s.mota == pytest.approx(1 - 2 / 6)
    assert s.recall == pytest.approx(5 / 6) and s.precision == pytest.approx(5 / 6)


def test_mota_agrees_with_a_motmetrics_run_built_by_hand() -> None:
    import motmetrics as mm

    frames = [truth([(1, GT, False), (2, [30.0, 0, 10, 10], False)])] * 3
    preds = [
        pred([(1, GT), (2, [31.0, 0, 10, 10])]),
        pred([(2, GT), (1, [30.0, 0, 10, 10])]),
        pred([(2, GT)]),
    ]
    ours = score_multi(preds, frames)
    acc = mm.MOTAccumulator(auto_id=True)
    iou_shift = 90 / 110
    acc.update([1, 2], [1, 2], [[0.0, np.nan], [np.nan, 1 - iou_shift]])
    acc.update([1, 2], [2, 1], [[0.0, np.nan], [np.nan, 0.0]])
    acc.update([1, 2], [2], [[0.0], [np.nan]])
    ref = mm.metrics.create().compute(acc, metrics=["mota", "idf1", "num_switches"], name="x")
    assert ours.mota == pytest.approx(float(ref["mota"].iloc[0]))
    assert ours.idf1 == pytest.approx(float(ref["idf1"].iloc[0]))
    assert ours.id_switches == int(ref["num_switches"].iloc[0]) == 2


def test_hota_localisation_threshold() -> None:
    frames = [truth([(1, GT, False)])] * 3
    preds = [pred([(1, [0.0, 0, 10, 6.2])])] * 3  # IoU 0.62 in every frame
    h, det_a, ass_a = hota(preds, frames)
    # Matches count for alpha = 0.05 .. 0.60 (12 of 19 alphas), with DetA = AssA = 1 there.
    assert det_a == pytest.approx(12 / 19)
    assert h == pytest.approx(12 / 19)


def test_cdnet_counts_exclude_unknown_outside_roi_and_count_shadow_as_negative() -> None:
    gt = np.array([[255, 255, 255, 0, 0], [255, 50, 50, 0, 0], [170, 170, 85, 85, 0]], np.uint8)
    result = np.array([[255, 255, 0, 255, 0], [0, 255, 0, 0, 0], [255, 0, 255, 0, 255]], np.uint8)
    roi = np.full(gt.shape, 255, np.uint8)
    roi[0, 4] = 0  # a background pixel outside the spatial ROI
    c = mask_counts(result, gt, roi)
    # Positives (255): 4 pixels, 2 detected. Negatives: the 0s inside the ROI (4) and the
    # shadows (2).
    assert (c.tp, c.fn) == (2, 2)
    assert c.fp == 3  # (0,3), (1,1) on shadow, (2,4); 170 and 85 pixels are not evaluated
    assert c.tn == 6 - 3
    assert c.shadow_fp == 1
    s = motion_scores(c + MaskCounts(), frames_scored=1)
    assert s.precision == pytest.approx(2 / 5)
    assert s.recall == pytest.approx(2 / 4)
    assert s.f_measure == pytest.approx(2 * 0.4 * 0.5 / 0.9)
    assert s.pwc == pytest.approx(100 * 5 / 10)


def test_cdnet_empty_result_gives_defined_zeros() -> None:
    s = motion_scores(mask_counts(np.zeros((2, 2), np.uint8), np.zeros((2, 2), np.uint8)), 1)
    assert (s.precision, s.recall, s.f_measure) == (0.0, 0.0, 0.0)
    assert s.tn == 4 and s.specificity == 1.0


def test_box_between_a_visible_and_a_hidden_person_is_kept() -> None:
    visible = [0.0, 0, 10, 10]
    hidden = [3.0, 0, 10, 10]  # IoU 7/13 with the visible one
    frames = [truth([(1, visible, False), (2, hidden, True)])]
    # The tracker box sits on the visible person (IoU 1) and also overlaps the hidden one
    # (IoU 7/13 > 0.5).
    s = score_multi([pred([(4, visible)])], frames)
    assert s.ignored_predictions == 0 and s.false_positives == 0 and s.misses == 0 and s.mota == 1.0
    # A box on the hidden person alone is dropped: neither a hit nor a false positive.
    s = score_multi([pred([(4, visible), (5, [4.0, 0, 10, 10])])], frames)
    assert s.ignored_predictions == 1 and s.false_positives == 0 and s.mota == 1.0
