"""The HOG people detector (core/people.py) and the linker peers built on it."""

from __future__ import annotations

import numpy as np
import pytest
from support import SHARED_DATA

from core.evaluation.clips import MultiClip
from core.evaluation.datasets import FrameTruth
from core.evaluation.peers import LINKER_PEERS, make_linker_peer
from core.evaluation.runs import run_multi
from core.evaluation.trackers import parse_tracker
from core.params import preset_params
from core.people import PeopleDetections, detect_people, people_hog, shrink_window_xywh

TUD = SHARED_DATA / "mot15_tud_stadtmitte"


def test_shrink_is_the_peopledetect_sample_box() -> None:
    # A 64x128 window at (10, 20): x + 0.15*64, y + 0.05*128, 0.7*64 x 0.9*128.
    np.testing.assert_allclose(
        shrink_window_xywh(np.array([[10, 20, 64, 128], [0, 0, 100, 200]])),
        [[19.6, 26.4, 44.8, 115.2], [15, 10, 70, 180]],
    )
    assert shrink_window_xywh(np.zeros((0, 4))).shape == (0, 4)


def test_flat_frame_has_no_people() -> None:
    found = detect_people(np.full((240, 320, 3), 128, np.uint8))
    assert isinstance(found, PeopleDetections) and len(found) == 0
    assert found.boxes_xywh.shape == (0, 4) and found.boxes_xywh.dtype == np.float64
    assert len(detect_people(np.zeros((100, 50, 3), np.uint8))) == 0  # smaller than one window


class _FakeHog:
    """Finds one fixed 64x128 window at (10, 20) with score 1.5, and one at score 0.2, in any
    image."""

    def __init__(self) -> None:
        self.shapes: list[tuple[int, ...]] = []

    def detectMultiScale(self, image: np.ndarray, **_: object) -> tuple[np.ndarray, np.ndarray]:
        self.shapes.append(image.shape)
        return np.array([[10, 20, 64, 128], [100, 0, 64, 128]]), np.array([[1.5], [0.2]])


def test_upscaled_boxes_map_back_to_the_frame_and_low_scores_drop() -> None:
    hog = _FakeHog()
    found = detect_people(np.zeros((150, 200, 3), np.uint8), upscale=2.0, min_score=0.5, hog=hog)  # type: ignore[arg-type]
    assert hog.shapes == [(300, 400, 3)]
    np.testing.assert_allclose(found.boxes_xywh, [[9.8, 13.2, 22.4, 57.6]])  # the shrunk window / 2
    np.testing.assert_allclose(found.scores, [1.5])
    with pytest.raises(ValueError, match="upscale must be in"):
        detect_people(np.zeros((150, 200, 3), np.uint8), upscale=0.0)
    with pytest.raises(ValueError, match="frame_bgr must be uint8"):
        detect_people(np.zeros((150, 200), np.uint8))


def test_linker_peers_run_on_frames() -> None:
    specs = [parse_tracker(n) for n in LINKER_PEERS]
    assert all(s.multi is not None and s.single is None for s in specs)
    frames = [np.full((160, 120, 3), 90, np.uint8) for _ in range(4)]
    clip = MultiClip("flat", frames, (FrameTruth.empty(),) * 4)
    run = run_multi(parse_tracker("hog-linker"), clip)
    assert len(run.predictions) == 4 and all(len(p.ids) == 0 for p in run.predictions)
    with pytest.raises(ValueError, match="unknown linker peer"):
        make_linker_peer("sift-linker", preset_params("default"))


@pytest.mark.real_data(TUD.name)
def test_hog_finds_the_people_of_tud_stadtmitte_frame_1() -> None:
    from core.evaluation.datasets import load_sequence
    from core.evaluation.metrics import iou_matrix_xywh

    clip = load_sequence(TUD)
    frame = next(iter(clip.open_frames()))
    found = detect_people(frame, hog=people_hog())
    truth = clip.truth[0].scored()
    best = iou_matrix_xywh(truth.boxes_xywh, found.boxes_xywh).max(axis=1)
    # 7 people in frame 1; at 1x HOG finds 6 of them (IoU 0.41-0.64 with the gt, OpenCV 5.1).
    assert (best >= 0.4).sum() >= 4, best


def test_downscaled_boxes_map_back_to_the_full_frame() -> None:
    hog = _FakeHog()
    found = detect_people(np.zeros((200, 250, 3), np.uint8), upscale=0.8, min_score=0.5, hog=hog)  # type: ignore[arg-type]
    assert hog.shapes == [(160, 200, 3)]
    # The shrunk window (19.6, 26.4, 44.8, 115.2) of the 0.8x image, divided by 0.8.
    np.testing.assert_allclose(found.boxes_xywh, [[24.5, 33.0, 56.0, 144.0]])


@pytest.mark.real_data(TUD.name)
def test_hog_on_a_downscaled_tud_frame_finds_the_full_scale_people_where_they_are() -> None:
    from core.evaluation.datasets import load_sequence
    from core.evaluation.metrics import iou_matrix_xywh

    frame = next(iter(load_sequence(TUD).open_frames()))
    hog = people_hog()
    full = detect_people(frame, hog=hog, scale_step=1.1, box_share=(0.56, 0.78))
    small = detect_people(frame, hog=hog, upscale=0.8, scale_step=1.1, box_share=(0.56, 0.78))
    # Frame 1's people are 128-226 px tall: at 0.8 their windows are still the detector's size
    # or larger, so each person found at full scale is found again, in full-frame pixels.
    assert len(full) >= 3
    best = iou_matrix_xywh(full.boxes_xywh, small.boxes_xywh).max(axis=1)
    assert (best >= 0.8).all(), best
