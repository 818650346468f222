"""The tracker's pure stages on hand-made inputs: exact decisions of the motion lifecycle, the
hue search's bounds, and the masks the motion detector hands on in its Detections."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pytest

from core.boxes import cxcywh_to_xywh
from core.hue_search import held_shape, hue_bounds, scatter
from core.lifecycle import (
    MotionBirth,
    distinct_box,
    motion_births,
    outside_frame,
    settlement,
    still_frames_after,
    tracks_to_end,
)
from core.motion import MotionDetector
from core.params import make_params
from core.search import (
    SearchOutcome,
    UncertainGate,
    discriminative_fix,
    partly_hidden_fix,
    pick_discriminative,
    uncertain_gate,
)
from core.types import Detections, SearchResult, SwarmTrace

SIZE = (160, 120)


@dataclass
class FakeTrack:
    """Just the fields the stages read (core.types.TrackLike)."""

    track_id: int
    centre: np.ndarray
    size: np.ndarray
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(2))
    model: np.ndarray = field(default_factory=lambda: np.full(20, 0.05))
    first_frame: int = 0
    first_centre: np.ndarray = field(default_factory=lambda: np.zeros(2))
    reference_box: tuple[int, int, int, int] = (0, 0, 20, 20)
    last_centre: np.ndarray = field(default_factory=lambda: np.zeros(2))
    reference_size: np.ndarray = field(default_factory=lambda: np.ones(2))
    lost_frames: int = 0
    fitness: float = 0.0
    typical_fitness: float = 0.0
    still_frames: int = 0
    unchanged_frames: int = 0
    tracked: bool = True
    from_detector: bool = False
    detector_misses: int = 0

    def box_xywh(self) -> np.ndarray:
        return cxcywh_to_xywh(np.concatenate([self.centre, self.size]))


def _track(
    track_id: int, cx: float, cy: float, w: float = 20, h: float = 20, **kw: object
) -> FakeTrack:
    return FakeTrack(track_id, np.array([cx, cy], float), np.array([w, h], float), **kw)  # type: ignore[arg-type]


def _scene() -> tuple[np.ndarray, np.ndarray]:
    """A grey frame with a red 30x20 block at (60, 40) and its foreground mask."""
    frame = np.full((SIZE[1], SIZE[0], 3), 90, np.uint8)
    frame[40:60, 60:90] = (30, 30, 220)
    mask = np.zeros(frame.shape[:2], np.uint8)
    mask[40:60, 60:90] = 255
    return frame, mask


def test_the_motion_detector_hands_its_masks_on_in_its_detections() -> None:
    detector = MotionDetector(make_params())
    blank = np.full((SIZE[1], SIZE[0], 3), 90, np.uint8)
    frame = blank.copy()
    frame[40:60, 60:90] = 250
    for _ in range(6):
        detections = detector.apply(blank)
    detections = detector.apply(frame)
    assert detections.foreground_mask is detector.foreground_mask
    assert detections.changed_mask is detector.changed_mask
    assert len(detections) == 1
    assert Detections.empty().foreground_mask is None and Detections.empty().changed_mask is None


def test_tracks_end_when_lost_too_long_lost_outside_still_or_duplicated() -> None:
    p = make_params(
        {"max_lost_frames": 5, "max_still_frames": 10, "border_px": 0, "duplicate_iou": 0.5}
    )
    tracks = [
        _track(1, 50, 50, lost_frames=6, tracked=False),  # lost too long
        _track(2, -5, 50, lost_frames=1, tracked=False),  # lost outside the frame
        _track(3, -5, 80, lost_frames=0, tracked=True),  # outside, but tracked: stays
        _track(4, 120, 20, still_frames=11),  # still too long
        _track(
            5, 120, 100, still_frames=11, from_detector=True
        ),  # detector-born: stillness is no reason
        _track(6, 80, 90),
        _track(7, 81, 90),  # duplicates: the younger (7) ends
    ]
    assert tracks_to_end(tracks, p, SIZE) == (1, 2, 4, 7)
    assert [t.track_id for t in tracks] == [1, 2, 3, 4, 5, 6, 7]  # read, not written


@pytest.mark.parametrize(
    ("velocities", "ends"),
    [
        (((2.0, 0.0), (2.5, 0.0)), (9,)),  # one object: 0.5 px a frame apart, the younger ends
        (((2.0, 0.0), (-2.0, 0.0)), ()),  # two people crossing: 4 px a frame apart, both stay
        (((0.0, 0.0), (0.8, 0.0)), (9,)),  # slow: within the 1 px a frame floor
    ],
)
def test_overlapping_tracks_are_one_object_only_if_they_move_together(
    velocities: tuple[tuple[float, float], tuple[float, float]], ends: tuple[int, ...]
) -> None:
    # Overlapping at IoU 0.9; duplicate_speed_share 0.5: a duplicate's velocity differs by at
    # most half the faster speed plus 1 px a frame (1 + 0.5 * 2.5 = 2.25 for the first pair).
    p = make_params(
        {"duplicate_iou": 0.5, "duplicate_speed_share": 0.5, "duplicate_speed_floor": 1.0}
    )
    tracks = [
        _track(8, 80, 90, velocity=np.array(velocities[0])),
        _track(9, 81, 90, velocity=np.array(velocities[1])),
    ]
    assert tracks_to_end(tracks, p, SIZE) == ends
    off = make_params({"duplicate_iou": 0.5, "duplicate_speed_share": 0.0})
    assert tracks_to_end(tracks, off, SIZE) == (9,)


def test_outside_frame_counts_the_border() -> None:
    assert not outside_frame(np.array([-3.0, 10]), SIZE, 5)
    assert outside_frame(np.array([-6.0, 10]), SIZE, 5)
    assert outside_frame(np.array([10.0, SIZE[1] + 6]), SIZE, 5)


def test_still_frames_count_up_without_motion_and_reset_with_it() -> None:
    _, mask = _scene()
    p = make_params({"still_coverage": 0.5})
    assert still_frames_after(mask, _track(1, 75, 50, 30, 20, still_frames=4), p) == 0
    assert still_frames_after(mask, _track(1, 20, 20, still_frames=4), p) == 5


def test_a_birth_starts_after_birth_frames_linked_frames_that_move() -> None:
    frame, mask = _scene()
    p = make_params(
        {
            "birth_frames": 2,
            "birth_motion_px": 3.0,
            "birth_link_iou": 0.3,
            "distinct_share": 0.0,
            "birth_change_share": 0.0,
            "birth_max_similarity": 1.0,
            "reacquire_similarity": 1.01,
        }
    )
    first = motion_births(
        frame, Detections(np.array([[56.0, 40, 30, 20]]), np.zeros(1), mask, None), [], [], p
    )
    assert first.starts == [] and len(first.pending) == 1 and first.pending[0].frames == 1
    second = motion_births(
        frame,
        Detections(np.array([[60.0, 40, 30, 20]]), np.zeros(1), mask, None),
        [],
        first.pending,
        p,
    )
    assert len(second.starts) == 1 and second.pending == [] and second.reacquired == []
    np.testing.assert_array_equal(second.starts[0][0], [60.0, 40, 30, 20])
    # Below birth_link_iou the detection is a new birth, not the old one's second frame.
    strict = p.replace({"birth_link_iou": 0.9})
    again = motion_births(
        frame,
        Detections(np.array([[60.0, 40, 30, 20]]), np.zeros(1), mask, None),
        [],
        first.pending,
        strict,
    )
    assert again.starts == [] and again.pending[0].frames == 1


def test_a_detection_on_a_track_is_no_birth() -> None:
    frame, mask = _scene()
    p = make_params({"birth_frames": 1, "birth_motion_px": 0.0})
    pending = [MotionBirth(np.array([60.0, 40, 30, 20]), np.array([70.0, 50]))]
    step = motion_births(
        frame,
        Detections(np.array([[60.0, 40, 30, 20]]), np.zeros(1), mask, None),
        [_track(1, 75, 50)],
        pending,
        p,
    )
    assert step.starts == [] and step.pending == [] and step.reacquired == []


def test_a_young_track_settles_on_a_detection_more_than_settle_area_factor_its_size() -> None:
    frame, mask = _scene()
    detections = Detections(np.array([[60.0, 40, 30, 20]]), np.array([600.0]), mask, None)
    p = make_params(
        {
            "distinct_share": 0.0,
            "birth_max_similarity": 1.0,
            "settle_frames": 10,
            "settle_area_factor": 1.3,
        }
    )
    small = _track(1, 70, 50, 15, 15)  # 225 px against the detection's 600
    found = settlement(frame, detections, small, 3, p)
    assert (
        found is not None
        and found.box_xyxy == (60, 40, 90, 60)
        and found.patch_mask.shape == (20, 30)
    )
    assert settlement(frame, detections, _track(1, 70, 50, 25, 20), 3, p) is None  # 500 * 1.3 > 600
    assert settlement(frame, detections, small, 10, p) is None  # too old
    assert settlement(frame, detections, small, 3, p.replace({"settle_area_factor": 3.0})) is None


def test_distinct_parts_need_the_foreground_mask() -> None:
    frame, _ = _scene()
    with pytest.raises(RuntimeError, match="foreground mask"):
        distinct_box(
            frame,
            Detections(np.array([[60.0, 40, 30, 20]]), np.zeros(1)),
            np.array([60.0, 40, 30, 20]),
            make_params(),
        )


def test_hue_bounds_clamp_the_size_reach_and_stay_in_the_frame() -> None:
    track = _track(1, 5, 60, 40, 40)
    track.reference_size = np.array([40.0, 40.0])
    p = make_params(
        {
            "scale_pct": 60.0,
            "search_factor": 2.0,
            "size_reach_max": 0.5,
            "min_window_px": 2.0,
            "predict_motion": False,
            "shift_px": 10.0,
        }
    )
    bounds = hue_bounds(track, p, SIZE, single_target=True)
    np.testing.assert_allclose(
        bounds.lower, [0.0, 40.0, 20.0, 20.0]
    )  # 40 * (1 - 0.5); x clipped at 0
    np.testing.assert_allclose(bounds.upper, [25.0, 80.0, 60.0, 60.0])
    start = scatter(bounds, 8, size_memory=0.0, rng=np.random.default_rng(0))
    np.testing.assert_array_equal(
        start[0], [5.0, 60.0, 40.0, 40.0]
    )  # the prediction is always tried


def _found(fitness: float) -> SearchResult:
    trace = SwarmTrace(
        1, np.zeros((1, 1, 4)), np.zeros((1, 1)), np.zeros((1, 4)), np.zeros(1), np.zeros(1), 0,
        (0.0, 0.0, 1.0, 1.0),
    )  # fmt: skip
    return SearchResult(trace, np.array([50.0, 40.0, 20.0, 60.0]), fitness, np.array([1.0, 0.0]))


@pytest.mark.parametrize(
    ("drift", "fitness", "typical", "learn"),
    [
        (0.0, 1.5, 2.0, False),  # under 0.95 * 2.0: uncertain, the typical match held
        (0.1, 1.5, 2.0 - 0.1 * 0.5, False),  # uncertain: 10 % of the way to 1.5, no learning
        (0.1, 1.96, 0.9 * 2.0 + 0.1 * 1.96, True),  # confident: fitness_memory's EMA, learns
    ],
)
def test_the_typical_match_drifts_slowly_after_uncertain_matches(
    drift: float, fitness: float, typical: float, learn: bool
) -> None:
    p = make_params({"typical_drift": drift, "update_threshold": 0.95, "fitness_memory": 0.1})
    track = _track(1, 49, 40, 20, 60, typical_fitness=2.0)
    fix = discriminative_fix(track, _found(fitness), p)  # type: ignore[arg-type]
    assert fix.tracked and fix.typical_fitness == pytest.approx(typical)
    assert fix.learn is learn


def test_held_shape_bounds_a_windows_aspect_and_area_by_the_model_box() -> None:
    reference = (10, 10, 30, 50)  # 20 x 40: aspect 0.5, area 800
    windows = np.array(
        [
            [50.0, 50, 100, 20],  # stretched sideways: aspect 5, area 2000
            [50.0, 50, 21, 40],  # within both bounds
            [50.0, 50, 4, 8],  # aspect 0.5 but 1/25 of the area
        ]
    )
    held = held_shape(windows, reference, aspect_change_max=0.25, area_change_max=2.0)
    aspect, area = held[:, 2] / held[:, 3], held[:, 2] * held[:, 3]
    assert aspect[0] == pytest.approx(0.625) and area[0] == pytest.approx(1600)
    np.testing.assert_allclose(held[1], windows[1])
    assert aspect[2] == pytest.approx(0.5) and area[2] == pytest.approx(400)
    np.testing.assert_array_equal(held[:, :2], windows[:, :2])  # centres stay
    off = held_shape(windows, reference, aspect_change_max=0.0, area_change_max=0.0)
    np.testing.assert_array_equal(off, windows)


class _SharesScorer:
    """A scorer stand-in whose object share is set per window centre x; its appearance is flat,
    so the centre fit keeps every window where it is."""

    def __init__(self, share_by_x: dict[float, float]) -> None:
        self.share_by_x = share_by_x

    def appearance(self, windows_cxcywh: np.ndarray) -> np.ndarray:
        return np.zeros(len(windows_cxcywh))

    def object_share(self, windows_cxcywh: np.ndarray) -> np.ndarray:
        return np.array([self.share_by_x[float(x)] for x in windows_cxcywh[:, 0]])


def _outcome(
    best: np.ndarray,
    appearance: np.ndarray,
    shares: dict[float, float],
    *,
    gate: UncertainGate | None = None,
    predicted_share: float = 0.0,
) -> SearchOutcome:
    """A search's outcome whose personal bests `best` (N, 3) score `appearance` (posterior and
    appearance alike), over a 120 x 100 region, predicted at (50, 50) where a window shows
    `predicted_share` of object pixels."""
    return SearchOutcome(
        positions_xys=best[None],
        fitness=appearance[None],
        best_xys=best,
        best_fitness=appearance,
        best_appearance=appearance,
        region_xyxy=(0, 0, 120, 100),
        scorer=_SharesScorer(shares),  # type: ignore[arg-type]
        predicted_xy=np.array([50.0, 50.0]),
        predicted_share=predicted_share,
        gate=gate,
    )


@pytest.mark.parametrize(("pick", "chosen_x"), [(0.0, 40.0), (0.8, 58.0)])
def test_a_hidden_target_is_picked_among_the_windows_showing_most_of_it(
    pick: float, chosen_x: float
) -> None:
    # Two personal bests, both over their lowered thresholds (0.75 * 2.0 * visible share):
    # x 40 scores higher (the occluder's stripes) but shows 0.2 of the target, x 58 shows 0.35.
    best = np.array([[40.0, 50.0, 1.0], [58.0, 50.0, 1.0]])
    outcome = _outcome(best, np.array([1.3, 1.1]), {40.0: 0.2, 58.0: 0.35})
    p = make_params({"hidden_visible_pick": pick, "hidden_share": 0.15, "uncertain_reach": 0.0})
    track = _track(1, 50, 50, 20, 40, typical_fitness=2.0)
    result = pick_discriminative(outcome, track, p, hidden=True, typical_share=1.0)  # type: ignore[arg-type]
    assert result.window_cxcywh is not None and result.window_cxcywh[0] == chosen_x


@pytest.mark.parametrize(
    ("reach", "far_appearance", "share_at_prediction", "chosen_x"),
    [(0.0, 1.7, 0.5, 75.0), (0.5, 1.7, 0.5, 52.0), (0.5, 2.0, 0.5, 75.0), (0.5, 1.7, 0.05, 75.0)],
)
def test_an_uncertain_match_far_from_the_prediction_is_not_taken(
    reach: float, far_appearance: float, share_at_prediction: float, chosen_x: float
) -> None:
    # A 20 x 20 target predicted at (50, 50), typical match 2.0 (confident from 0.95 * 2.0 = 1.9)
    # and typical object share 0.5: x 52 matches 1.6, x 75 (1.25 sizes away: a look-alike
    # crossing) scores higher. While the predicted box still shows the target (hidden_share
    # 0.15 of 0.5), an uncertain match is taken only within `reach` sizes; a confident one, or
    # any once the target has left the predicted box, anywhere.
    best = np.array([[52.0, 50.0, 1.0], [75.0, 50.0, 1.0]])
    appearance = np.array([1.6, far_appearance])
    p = make_params({"uncertain_reach": reach, "update_threshold": 0.95, "hidden_share": 0.15})
    track = _track(1, 50, 50, typical_fitness=2.0)
    gate = uncertain_gate(track, p, typical_share=0.5)  # type: ignore[arg-type]
    assert gate is None or gate.reach_px == pytest.approx(reach * 20)
    # run_search keeps the gate only while the predicted box shows the target.
    shown = share_at_prediction >= 0.15 * 0.5
    outcome = _outcome(best, appearance, {52.0: 0.5, 75.0: 0.5}, gate=gate if shown else None)
    result = pick_discriminative(outcome, track, p, typical_share=0.5)  # type: ignore[arg-type]
    assert result.window_cxcywh is not None and result.window_cxcywh[0] == chosen_x


@pytest.mark.parametrize(
    ("look_change", "share", "best_x", "coasts"),
    [
        (0.0, 0.5, 52.0, False),
        (0.9, 0.5, 52.0, True),
        (0.9, 0.46, 52.0, True),
        (0.9, 0.4, 52.0, False),
        (0.9, 0.7, 52.0, False),
        (0.9, 0.5, 90.0, False),
    ],
)
def test_a_changed_look_with_all_its_colours_coasts_on(
    look_change: float, share: float, best_x: float, coasts: bool
) -> None:
    # No candidate this frame, and none confident for 20 frames (past hidden_recent_frames 8):
    # the track would be lost. Its predicted box (50, 50) shows `share` of object pixels, its
    # typical share 0.5. Within 0.9-1.1 of it (0.45-0.55: a dancer's new pose) it coasts on,
    # if the swarm's best match is there too (x 52), not on a look-alike 2 sizes away (x 90:
    # out of uncertain_reach, 0.3 sizes); a box fuller of object colours (0.7) is on
    # something else.
    best = np.array([[best_x, 50.0, 1.0]])
    appearance = np.array([1.2])
    p = make_params({"look_change_share": look_change, "uncertain_reach": 0.3})
    track = _track(1, 50, 50, typical_fitness=2.0)
    gate = uncertain_gate(track, p, typical_share=0.5)  # type: ignore[arg-type]
    outcome = _outcome(best, appearance, {50.0: share}, gate=gate, predicted_share=share)
    result = pick_discriminative(outcome, track, p, typical_share=0.5)  # type: ignore[arg-type]
    assert result.window_cxcywh is None
    fix = partly_hidden_fix(
        track,  # type: ignore[arg-type]
        result,
        outcome,
        p,
        hidden_frames=0,
        since_confident=20,
        typical_share=0.5,
    )
    assert (fix is not None) == coasts
    if fix is not None:
        assert fix.tracked and fix.centre.tolist() == [50.0, 50.0]
