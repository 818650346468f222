"""Track lifecycle from injected detections (births='detector'): exact counts, as norfair's
tests."""

from types import SimpleNamespace

import numpy as np

from core.hue_search import bin_scheme, reference_model
from core.lifecycle import (
    assign_detections,
    confirm_births,
    crossing_ids,
    followed_detections,
    motion_births,
    tracks_to_end,
    unchanged_frames_after,
)
from core.params import make_params
from core.tracker import Tracker
from core.types import Detections

SIZE = (160, 120)
BOX = np.array([[60.0, 30, 24, 60]])


def _blank() -> np.ndarray:
    return np.full((SIZE[1], SIZE[0], 3), 90, np.uint8)


def _person() -> np.ndarray:
    frame = _blank()
    frame[30:90, 60:84] = (40, 40, 200)
    frame[30:50, 66:78] = (150, 200, 230)
    return frame


def _detections(boxes: np.ndarray) -> Detections:
    return Detections(np.asarray(boxes, float).reshape(-1, 4), np.zeros(len(boxes)))


def _tracker(**changes: object) -> Tracker:
    return Tracker(
        make_params({"births": "detector", "particles": 8, "iterations": 3, **changes}),
        frame_size=SIZE,
    )


def test_assign_detections_pairs_by_overlap_and_leaves_the_rest() -> None:
    tracks = np.array([[0.0, 0, 10, 10], [50, 50, 10, 10]])
    dets = np.array([[51.0, 51, 10, 10], [100, 100, 10, 10], [1, 0, 10, 10]])
    link = assign_detections(tracks, dets, min_iou=0.3)
    assert sorted(map(tuple, link.pairs.tolist())) == [(0, 2), (1, 0)]
    assert link.unmatched.tolist() == [1]
    assert assign_detections(np.zeros((0, 4)), dets, min_iou=0.3).unmatched.tolist() == [0, 1, 2]


def test_confirm_births_needs_birth_hits_runs_in_a_row() -> None:
    pending, born = confirm_births([], BOX, min_iou=0.3, birth_hits=2)
    assert len(born) == 0 and pending[0].hits == 1
    pending, born = confirm_births(pending, BOX + 1, min_iou=0.3, birth_hits=2)
    assert len(born) == 1 and pending == []
    pending, born = confirm_births([], BOX, min_iou=0.3, birth_hits=2)
    pending, born = confirm_births(pending, np.zeros((0, 4)), min_iou=0.3, birth_hits=2)
    assert pending == [] and len(born) == 0  # not seen again: dropped


def test_a_track_is_born_after_exactly_birth_frames_detector_runs() -> None:
    tracker = _tracker(birth_frames=3)
    counts = [len(tracker.update(_person(), detections=_detections(BOX)).tracks) for _ in range(4)]
    assert counts == [0, 0, 1, 1]
    assert (
        tracker.tracks[0].from_detector and tracker.tracks[0].target_model is not None
    )  # discriminative


def test_a_detector_born_track_ends_after_max_lost_frames_plus_one_without_it() -> None:
    tracker = _tracker(birth_frames=1, max_lost_frames=4, detector_max_misses=0)
    assert len(tracker.update(_person(), detections=_detections(BOX)).tracks) == 1
    ended_at = None
    for index in range(1, 12):
        update = tracker.update(_blank(), detections=_detections(np.zeros((0, 4))))
        if update.ended_track_ids:
            ended_at = index
            break
    assert ended_at == 4 + 1


def test_a_detector_born_track_ends_after_detector_max_misses_runs_without_a_match() -> None:
    tracker = _tracker(birth_frames=1, detector_max_misses=3, max_lost_frames=100)
    tracker.update(_person(), detections=_detections(BOX))
    alive = [
        len(tracker.update(_person(), detections=_detections(np.zeros((0, 4)))).tracks)
        for _ in range(4)
    ]
    assert alive == [1, 1, 0, 0]
    # a matching detection resets the count
    tracker = _tracker(birth_frames=1, detector_max_misses=3, max_lost_frames=100)
    tracker.update(_person(), detections=_detections(BOX))
    empty = _detections(np.zeros((0, 4)))
    runs = [empty, empty, _detections(BOX), empty, empty]
    assert [len(tracker.update(_person(), detections=d).tracks) for d in runs] == [1, 1, 1, 1, 1]


def test_motion_births_are_unchanged_by_the_detector_parameters() -> None:
    params = make_params({"detector_max_misses": 1, "detector_fitness": "centre_surround"})
    tracker = Tracker(params, frame_size=SIZE)
    tracker.update(_person())
    assert tracker._object_detections(_person()) is None


def _motion_track(first_frame: int = 0, **fields: object) -> SimpleNamespace:
    box = np.array([40.0, 30, 20, 20])
    base = dict(
        track_id=1,
        centre=box[:2] + box[2:] / 2,
        first_centre=box[:2] + box[2:] / 2,
        size=box[2:].copy(),
        first_frame=first_frame,
        lost_frames=0,
        still_frames=0,
        unchanged_frames=0,
        tracked=True,
        from_detector=False,
        detector_misses=0,
        box_xywh=lambda: box,
    )
    return SimpleNamespace(**{**base, **fields})


def test_a_young_motion_track_on_unchanging_background_ends_after_exactly_ghost_track_frames():
    params = make_params({"ghost_track_frames": 4, "ghost_check_frames": 30})
    still = np.zeros((SIZE[1], SIZE[0]), np.uint8)  # nothing changed between the last frames
    track = _motion_track()
    ended_at = None
    for frame in range(1, 10):
        track.unchanged_frames = unchanged_frames_after(still, track, frame, params)
        if tracks_to_end([track], params, SIZE):
            ended_at = frame
            break
    assert ended_at == 4


def test_a_slow_mover_changing_every_other_frame_or_an_older_or_detected_track_is_no_ghost():
    params = make_params({"ghost_track_frames": 4, "ghost_check_frames": 30})
    still = np.zeros((SIZE[1], SIZE[0]), np.uint8)
    edge = still.copy()
    edge[30:50, 58:60] = 255  # its leading edge: 10 % of the 20x20 window
    slow = _motion_track()
    for frame in range(1, 30):
        slow.unchanged_frames = unchanged_frames_after(
            edge if frame % 2 else still, slow, frame, params
        )
        assert not tracks_to_end([slow], params, SIZE)
    for track, frame in (
        (_motion_track(first_frame=0), 31),  # older than ghost_check_frames: may have stopped
        (_motion_track(from_detector=True), 5),  # people who stand still are the detector's
        (_motion_track(tracked=False), 5),  # a lost track's window shows what hides it
    ):
        assert unchanged_frames_after(still, track, frame, params) == 0


def test_a_young_track_that_travelled_and_stopped_is_no_ghost() -> None:
    # Born 30 px (1.5x its 20 px side) from where it stands still now: an object that
    # stopped; one born 10 px away may be a ghost the search slid along.
    params = make_params({"ghost_track_frames": 4, "ghost_check_frames": 30, "ghost_travel": 1.0})
    still = np.zeros((SIZE[1], SIZE[0]), np.uint8)
    centre = np.array([50.0, 40.0])
    stopped = _motion_track(first_centre=centre - [30.0, 0.0])
    near = _motion_track(first_centre=centre - [10.0, 0.0])
    for frame in range(1, 10):
        stopped.unchanged_frames = unchanged_frames_after(still, stopped, frame, params)
        near.unchanged_frames = unchanged_frames_after(still, near, frame, params)
    assert stopped.unchanged_frames == 0 and near.unchanged_frames == 9
    assert tracks_to_end([stopped, near], params, SIZE) == (near.track_id,)


def _sliver_detections() -> Detections:
    """A motion detector's view of a person there since the first frames (x 60..83): its 4 px
    leading edge, the rest held by the background model."""
    mask = np.zeros((SIZE[1], SIZE[0]), np.uint8)
    mask[30:90, 80:84] = 255
    return Detections(np.array([[80.0, 30, 4, 60]]), np.array([240.0]), foreground_mask=mask)


def _baked_in_person() -> np.ndarray:
    frame = _blank()
    frame[::2, ::2] = 70  # some texture, so the surroundings have colours of their own
    frame[30:90, 60:84] = (40, 40, 200)
    return frame


# The ring around a 4 px sliver is a fifth the person's red: rare below 0.25.
_SLIVER = {"birth_motion_px": 0.0, "birth_frames": 3, "distinct_share": 0.25}


def test_a_sliver_of_a_baked_in_object_starts_exactly_one_track_on_its_whole_box() -> None:
    params = make_params(_SLIVER)
    frame, pending = _baked_in_person(), []
    starts_per_frame = []
    for _ in range(3):
        step = motion_births(frame, _sliver_detections(), [], pending, params)
        pending = step.pending
        starts_per_frame.append(len(step.starts))
    assert starts_per_frame == [0, 0, 1]
    box, mask = step.starts[0]
    assert box.tolist() == [60, 30, 24, 60]
    assert np.count_nonzero(mask) == 24 * 60


def test_without_birth_extent_the_track_starts_on_the_sliver() -> None:
    params = make_params({**_SLIVER, "birth_extent_reach": 0})
    frame, pending = _baked_in_person(), []
    for _ in range(3):
        step = motion_births(frame, _sliver_detections(), [], pending, params)
        pending = step.pending
    assert [box.tolist() for box, _ in step.starts] == [[80, 30, 4, 60]]


def _olive_walker() -> tuple[np.ndarray, Detections]:
    """A walker (x 60..83, y 30..89) in the olive of half the grass around it, with a red
    patch (x 72..83, y 40..59), moving right: its detection, foreground and changed masks
    (its leading edge x 80..83 and the grass just behind it, x 56..59)."""
    frame = _blank()
    frame[::2, :] = (40, 80, 60)  # grass: grey and olive rows
    frame[30:90, 60:84] = (40, 80, 60)
    frame[40:60, 72:84] = (40, 40, 200)
    foreground = np.zeros((SIZE[1], SIZE[0]), np.uint8)
    foreground[30:90, 60:84] = 255
    changed = np.zeros_like(foreground)
    changed[30:90, 80:84] = 255
    changed[30:90, 56:60] = 255
    detections = Detections(
        np.array([[60.0, 30, 24, 60]]),
        np.array([24.0 * 60]),
        foreground_mask=foreground,
        changed_mask=changed,
    )
    return frame, detections


_OLIVE = {"birth_motion_px": 0.0, "birth_frames": 3}


def test_a_walker_in_its_surroundings_colours_is_born_on_its_changing_extent() -> None:
    frame, detections = _olive_walker()
    for changed_box, expected in ((False, [72, 40, 12, 20]), (True, [60, 30, 24, 60])):
        params = make_params({**_OLIVE, "birth_changed_box": changed_box})
        pending, starts = [], []
        for _ in range(3):
            step = motion_births(frame, detections, [], pending, params)
            pending, starts = step.pending, starts + step.starts
        # Its distinct colours are the patch alone; its change brackets all of it.
        assert [box.tolist() for box, _ in starts] == [expected]


def _moved_walker(dx: int) -> tuple[np.ndarray, Detections]:
    """The olive walker shifted right by dx px (its detection, masks and frame with it)."""
    frame, detections = _olive_walker()

    def shift(image: np.ndarray) -> np.ndarray:
        return np.roll(image, dx, axis=1)

    assert detections.foreground_mask is not None and detections.changed_mask is not None
    return shift(frame), Detections(
        detections.boxes_xywh + [dx, 0, 0, 0],
        detections.areas_px,
        foreground_mask=shift(detections.foreground_mask),
        changed_mask=shift(detections.changed_mask),
    )


def test_a_ghost_that_never_moves_is_never_born_and_a_walker_is_after_birth_frames() -> None:
    params = make_params({"birth_motion_px": 3.0, "birth_frames": 3, "birth_changed_box": True})
    for step_px, first_start in ((0, None), (2, 2)):
        pending, starts_at = [], None
        for index in range(10):
            frame, detections = _moved_walker(step_px * index)
            step = motion_births(frame, detections, [], pending, params)
            pending = step.pending
            if step.starts and starts_at is None:
                starts_at = index
        # Still: it moves 0 px in any number of frames. 2 px a frame: 4 px by its third.
        assert starts_at == first_start


# -- lost tracks following motion detections (lost_follow_similarity) ----------------------


def _red_person_at(x: int) -> tuple[np.ndarray, Detections]:
    """The red person (24x60, a light patch) at column x on grey: the frame and its changing
    motion detection (foreground and changed masks over the whole box)."""
    frame = _blank()
    frame[30:90, x : x + 24] = (40, 40, 200)
    frame[30:50, x + 6 : x + 18] = (150, 200, 230)
    mask = np.zeros((SIZE[1], SIZE[0]), np.uint8)
    mask[30:90, x : x + 24] = 255
    return frame, Detections(
        np.array([[float(x), 30, 24, 60]]),
        np.array([24.0 * 60]),
        foreground_mask=mask,
        changed_mask=mask.copy(),
    )


def _lost_red_track(centre_x: float, **fields: object) -> SimpleNamespace:
    """A lost motion-born track of the red person's colours, 24x60, centred at (centre_x, 60)."""
    frame, _ = _red_person_at(60)
    params = make_params({})
    model = reference_model(frame[30:90, 60:84], None, bin_scheme(params))
    centre = np.array([centre_x, 60.0])
    values: dict[str, object] = {
        "centre": centre,
        "size": np.array([24.0, 60.0]),
        "model": model,
        "tracked": False,
        "lost_frames": 5,
        "box_xywh": lambda: np.array([centre[0] - 12, 30, 24, 60]),
    }
    return _motion_track(**{**values, **fields})


_FOLLOW = {"lost_follow_similarity": 0.5, "lost_follow_reach": 1.0, "lost_search_growth": 1.0}


def test_a_lost_track_follows_a_like_detection_within_its_reach_and_no_other() -> None:
    params = make_params(_FOLLOW)
    frame, detections = _red_person_at(100)  # centred at x 112
    # Reach: 1.0 x its 60 px side. 52 px away: followed; 62 px away: not.
    near, far = _lost_red_track(60.0), _lost_red_track(50.0)
    pairs = followed_detections(frame, detections, [near], params)
    assert [(i, box.tolist()) for i, box in pairs] == [(0, [100.0, 30.0, 24.0, 60.0])]
    assert followed_detections(frame, detections, [far], params) == []
    # Not lost, born from the detector, or the feature off: nothing follows.
    for track, changes in (
        (_lost_red_track(60.0, tracked=True), {}),
        (_lost_red_track(60.0, from_detector=True), {}),
        (near, {"lost_follow_similarity": 1.01}),
    ):
        assert followed_detections(frame, detections, [track], params.replace(changes)) == []


def test_a_lost_track_does_not_follow_another_colour_a_size_unlike_its_own_or_a_tracked_ones():
    params = make_params(_FOLLOW)
    frame, detections = _red_person_at(100)
    frame[30:90, 100:124] = (200, 120, 40)  # a blue person there instead
    assert followed_detections(frame, detections, [_lost_red_track(60.0)], params) == []
    frame, detections = _red_person_at(100)
    grown = _lost_red_track(60.0, size=np.array([60.0, 60.0]))  # 2.5x the detection's area
    assert followed_detections(frame, detections, [grown], params.replace({})) == []
    # The detection is a tracked track's (holds its centre): the lost one does not take it.
    owner = _motion_track(centre=np.array([112.0, 60.0]), size=np.array([24.0, 60.0]))
    owner.box_xywh = lambda: np.array([100.0, 30, 24, 60])
    assert followed_detections(frame, detections, [_lost_red_track(60.0), owner], params) == []


def test_a_followed_detection_starts_no_track_and_reaches_the_tracker_once() -> None:
    params = make_params({**_FOLLOW, "birth_frames": 1, "birth_motion_px": 0.0})
    frame, detections = _red_person_at(100)
    step = motion_births(frame, detections, [_lost_red_track(60.0)], [], params)
    assert step.starts == [] and step.reacquired == [] and len(step.followed) == 1
    unfollowed = motion_births(
        frame, detections, [_lost_red_track(60.0)], [], params.replace({"lost_follow_reach": 0.5})
    )
    assert unfollowed.followed == [] and len(unfollowed.reacquired) == 1  # the colour rule's


def test_the_tracker_moves_a_following_track_there_and_its_lost_count_starts_again() -> None:
    for found in (False, True):
        tracker = Tracker(
            make_params({**_FOLLOW, "lost_follow_found": found, "motion_smoothing": 0.5}),
            frame_size=SIZE,
        )
        frame, _ = _red_person_at(60)
        tracker._start_track(frame, np.array([60.0, 30, 24, 60]), None)
        track = tracker.tracks[0]
        track.tracked, track.lost_frames = False, 4
        track.velocity = np.array([1.0, 0.0])  # last seen at x 72, 4 frames ago
        tracker._follow_lost(track, np.array([88.0, 30, 24, 60]))  # centred at x 100
        assert track.centre.tolist() == [100.0, 60.0] and track.last_centre.tolist() == [100, 60]
        assert track.velocity.tolist() == [0.5 * 7.0 + 0.5 * 1.0, 0.0]  # (100 - 72) / 4 = 7
        assert track.lost_frames == 0 and track.tracked is found


def test_a_followed_lost_track_ends_max_lost_frames_plus_one_after_the_last_follow() -> None:
    params = make_params({"max_lost_frames": 3})
    track = _lost_red_track(60.0, lost_frames=0)  # just followed
    ended_at = None
    for frame in range(1, 10):
        track.lost_frames += 1  # its search found nothing, nothing followed
        if tracks_to_end([track], params, SIZE):
            ended_at = frame
            break
    assert ended_at == 3 + 1


# -- crossing tracks (crossing_iou) -----------------------------------------------------------


def _walker_track(track_id: int, x: float, vx: float, **fields: object) -> SimpleNamespace:
    """A tracked 20x40 track with its left edge at x, moving vx px a frame."""
    box = np.array([x, 30.0, 20, 40])
    values: dict[str, object] = {
        "track_id": track_id,
        "centre": box[:2] + box[2:] / 2,
        "size": box[2:].copy(),
        "velocity": np.array([vx, 0.0]),
        "box_xywh": lambda: box,
    }
    return _motion_track(**{**values, **fields})


def test_crossing_tracks_are_the_moving_ones_overlapping_more_than_crossing_iou() -> None:
    params = make_params({"crossing_iou": 0.1, "duplicate_speed_floor": 1.0})
    # Boxes 20 wide, 10 px apart: IoU 10/30 = 0.33; 18 px apart: 2/38 = 0.05.
    left, right, far = (
        _walker_track(1, 40, 2.0),
        _walker_track(2, 50, -2.0),
        _walker_track(3, 68, -2.0),
    )
    assert crossing_ids([left, right], params) == {1, 2}
    assert crossing_ids([left, far], params) == set()
    assert crossing_ids([left, right], params.replace({"crossing_iou": 0.0})) == set()
    # A track that has not moved yet (0.5 px a frame, under the floor) or is lost: no pair.
    assert crossing_ids([left, _walker_track(2, 50, -0.5)], params) == set()
    assert crossing_ids([left, _walker_track(2, 50, -2.0, tracked=False)], params) == set()
    assert crossing_ids([left, _walker_track(2, 50, -2.0, from_detector=True)], params) == set()


def test_a_crossing_track_keeps_its_velocity_through_its_search() -> None:
    frame, _ = _red_person_at(60)  # the person stands at x 60..83
    for crossing, kept in ((True, True), (False, False)):
        tracker = Tracker(make_params({"particles": 8, "iterations": 3}), frame_size=SIZE)
        tracker._start_track(frame, np.array([60.0, 30, 24, 60]), None)
        track = tracker.tracks[0]
        track.velocity = np.array([4.0, 0.0])
        tracker._search_and_fix(track, frame, crossing=crossing)
        assert track.tracked
        assert (track.velocity.tolist() == [4.0, 0.0]) is kept
