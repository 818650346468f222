"""Detector births with the HOG detector run every N frames: exact lifecycle counts from a
stand-in detector that sees the person where the frame shows it (as norfair's tests)."""

import numpy as np

from core.params import make_params
from core.people import HOG_WINDOW_PX, detect_people_near
from core.search import model_settings
from core.target_model import build_model
from core.tracker import Tracker, detector_track_search

SIZE = (160, 160)  # the frame holds one HOG window (64 x 128)
BACKGROUND = 90
PERSON_XYWH = (60, 30, 24, 60)
BOX_SHARE = (0.56, 0.78)  # the default detector_box_width, detector_box_height


def _frame(person_xywh: tuple[int, int, int, int] | None = PERSON_XYWH) -> np.ndarray:
    frame = np.full((SIZE[1], SIZE[0], 3), BACKGROUND, np.uint8)
    if person_xywh is not None:
        x, y, w, h = person_xywh
        frame[y : y + h, x : x + w] = (40, 40, 200)
        frame[y : y + h // 3, x + w // 4 : x + 3 * w // 4] = (150, 200, 230)
    return frame


class _SeeingHog:
    """Stands in for OpenCV's HOG: finds the one non-background blob of the image it is given
    and returns the detector window whose centred BOX_SHARE part is the blob's box. Records
    the shapes of the images it searched."""

    def __init__(self) -> None:
        self.shapes: list[tuple[int, ...]] = []

    def detectMultiScale(self, image: np.ndarray, **_: object) -> tuple[np.ndarray, np.ndarray]:
        self.shapes.append(image.shape)
        ys, xs = np.nonzero(np.any(np.abs(image.astype(int) - BACKGROUND) > 20, axis=2))
        if len(xs) == 0:
            return np.zeros((0, 4)), np.zeros((0, 1))
        x, y = xs.min(), ys.min()
        w, h = xs.max() - x + 1, ys.max() - y + 1
        ww, wh = w / BOX_SHARE[0], h / BOX_SHARE[1]
        window = [x + w / 2 - ww / 2, y + h / 2 - wh / 2, ww, wh]
        return np.array([window]), np.array([[1.0]])


def _tracker(hog: _SeeingHog, **changes: object) -> Tracker:
    # The frame at full scale (detector_upscale 1): the stand-in finds the blob's exact pixels.
    params = make_params(
        {
            "births": "detector",
            "particles": 8,
            "iterations": 3,
            "birth_frames": 3,
            "detector_upscale": 1.0,
            **changes,
        }
    )
    tracker = Tracker(params, frame_size=SIZE)
    tracker._hog = hog  # type: ignore[assignment]
    return tracker


def _tracked_counts(tracker: Tracker, frames: int) -> list[int]:
    return [
        sum(t.state == "tracked" for t in tracker.update(_frame()).tracks) for _ in range(frames)
    ]


def test_detect_people_near_maps_crop_boxes_back_to_the_frame() -> None:
    hog = _SeeingHog()
    found = detect_people_near(
        _frame(),
        np.array([[58.0, 28, 24, 60]]),  # last seen 2 px up and left
        margin=0.25,
        smallest=0.85,
        box_share=BOX_SHARE,
        hog=hog,  # type: ignore[arg-type]
    )
    np.testing.assert_allclose(found.boxes_xywh, [PERSON_XYWH], atol=1.0)
    # One crop: the window (24/0.56 x 60/0.78 px) grown by a quarter on each side, clipped to
    # the frame, scaled so that a person 0.85 of the box's height fills the HOG window.
    half_w, half_h = 24 / 0.56 * 0.75, 60 / 0.78 * 0.75  # about the centre (70, 58)
    crop_w = int(np.ceil(70 + half_w)) - int(np.floor(70 - half_w))  # 66 px
    crop_h = int(np.ceil(58 + half_h)) - 0  # 116 px: clipped at the frame's top
    scale = HOG_WINDOW_PX[1] / (0.85 * 60 / 0.78)
    assert hog.shapes == [(round(crop_h * scale), round(crop_w * scale), 3)]


def test_between_full_runs_a_birth_confirms_after_exactly_birth_frames_frames() -> None:
    hog = _SeeingHog()
    tracker = _tracker(hog, detector_every=5)
    assert _tracked_counts(tracker, 6) == [0, 0, 1, 1, 1, 1]
    # frame 0: the whole frame; frames 1-2: only the region around the pending birth; then
    # nothing until the next full run at frame 5
    assert [s[:2] for s in hog.shapes][0] == (SIZE[1], SIZE[0])
    assert len(hog.shapes) == 4 and all(s[:2] != (SIZE[1], SIZE[0]) for s in hog.shapes[1:3])


def test_without_confirming_near_a_birth_takes_birth_frames_full_runs() -> None:
    tracker = _tracker(_SeeingHog(), detector_every=5, detector_confirm_near=False)
    counts = _tracked_counts(tracker, 12)
    assert counts.index(1) == 10  # runs at frames 0, 5 and 10


def test_a_pending_birth_missed_between_runs_is_dropped() -> None:
    hog = _SeeingHog()
    tracker = _tracker(hog, detector_every=5)
    tracker.update(_frame())
    tracker.update(_frame(None))  # the person is gone: the pending birth is not seen again
    assert tracker._pending == []
    assert [len(tracker.update(_frame()).tracks) for _ in range(3)] == [0, 0, 0]  # frames 2-4
    assert len(hog.shapes) == 2  # nothing pending: no detector run until frame 5


def test_a_matched_detector_born_track_learns_detection_learning_rate_of_its_detection() -> None:
    # learning_rate 0: the search learns nothing itself; detection_weight 1: the box is the
    # detection's
    tracker = _tracker(
        _SeeingHog(), detector_every=1, birth_frames=1, detection_weight=1.0, learning_rate=0
    )
    tracker.update(_frame())
    born = tracker.tracks[0].target_model
    assert born is not None
    moved = (64, 30, 24, 60)  # the person a little on: colours the birth frame never had there
    tracker.update(_frame(moved))
    track = tracker.tracks[0]
    assert track.target_model is not None
    fresh = build_model(_frame(moved), track.box_xywh(), model_settings(tracker.params))
    expected = 0.9 * born.colour_likelihood + 0.1 * fresh.colour_likelihood
    np.testing.assert_allclose(track.target_model.colour_likelihood, expected, atol=1e-9)
    np.testing.assert_allclose(track.box_xywh(), moved, atol=1.0)  # matched, not a new track
    assert len(tracker.tracks) == 1
    frozen = _tracker(
        _SeeingHog(), detector_every=1, birth_frames=1, learning_rate=0, detection_learning_rate=0
    )
    frozen.update(_frame())
    first = frozen.tracks[0].target_model
    frozen.update(_frame(moved))
    assert frozen.tracks[0].target_model is first  # never learns


def test_detector_births_keep_no_motion_detector_until_births_need_one() -> None:
    tracker = _tracker(_SeeingHog(), detector_every=5)
    tracker.update(_frame())
    assert tracker.detector is None
    tracker.set_params(tracker.params.replace({"births": "both"}))
    assert tracker.detector is not None
    assert tracker.update(_frame()).detections.foreground_mask is not None


def test_detector_born_tracks_search_with_their_own_iterations_and_region_size() -> None:
    tracker = _tracker(
        _SeeingHog(),
        detector_every=1,
        birth_frames=1,
        detector_iterations=2,
        detector_region_px_max=0,
        region_px_max=900,
        detector_skip_search_iou=0.0,  # every frame a detector run: no search would be left
    )
    tracker.update(_frame())
    update = tracker.update(_frame())
    assert len(update.swarms) == 1 and tracker.tracks[0].from_detector
    # The start and 2 iterations, not the 3 of `iterations`.
    assert update.swarms[0].positions_xywh.shape[0] == 3
    search = tracker._search_params(tracker.tracks[0])
    assert (search.iterations, search.region_px_max) == (2, 900)  # 0: region_px_max's own
    tracker.set_params(tracker.params.replace({"detector_region_px_max": 400}))
    assert tracker._search_params(tracker.tracks[0]).region_px_max == 400
    tracker.set_params(tracker.params.replace({"detector_iterations": 0}))
    assert tracker.update(_frame()).swarms[0].positions_xywh.shape[0] == 4  # iterations again
    unchanged = make_params({"detector_iterations": 0, "detector_region_px_max": 0})
    assert detector_track_search(unchanged) is unchanged  # nothing set: the same parameters


def test_a_detection_on_a_tracks_predicted_box_stands_in_for_its_search() -> None:
    changes = {"detector_every": 2, "birth_frames": 1, "detection_weight": 1.0}
    tracker = _tracker(_SeeingHog(), detector_skip_search_iou=0.5, **changes)
    tracker.update(_frame())  # frame 0: born from the detection
    assert len(tracker.update(_frame()).swarms) == 1  # frame 1: no detector run, a search
    moved = (62, 30, 24, 60)
    update = tracker.update(_frame(moved))  # frame 2: the detector runs and finds the person
    assert update.swarms == ()  # no search: the detection moved the track
    np.testing.assert_allclose(tracker.tracks[0].box_xywh(), moved, atol=1e-9)
    assert tracker.tracks[0].tracked and tracker.tracks[0].lost_frames == 0
    searching = _tracker(_SeeingHog(), detector_skip_search_iou=0.0, **changes)
    assert [len(searching.update(_frame()).swarms) for _ in range(3)] == [0, 1, 1]
