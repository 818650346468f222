"""Dataset readers on tiny generated fixtures of each layout, and on the real OTB Crossing."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from support import SHARED_DATA

from core.evaluation.datasets import (
    find_sequences,
    load_sequence,
    parse_mot_rows,
    parse_otb_rows,
    parse_temporal_roi,
    parse_vot_rows,
    polygon_bbox_xywh,
    read_mask,
)


def _images(
    folder: Path, count: int, *, pattern: str = "{:04d}.jpg", size: tuple[int, int] = (32, 24)
) -> None:
    folder.mkdir(parents=True)
    for i in range(count):
        frame = np.full((size[1], size[0], 3), 10 * i, np.uint8)
        cv2.imwrite(str(folder / pattern.format(i + 1)), frame)


def test_otb_rows_any_separator_one_based_and_invalid_rows() -> None:
    boxes, valid = parse_otb_rows(
        "205,151,17,50\n10\t20\t30\t40\n1 2 3 4\n0,0,0,0\nNaN,NaN,NaN,NaN\n"
    )
    np.testing.assert_allclose(boxes[:3], [[204, 150, 17, 50], [9, 19, 30, 40], [0, 1, 3, 4]])
    assert valid.tolist() == [True, True, True, False, False]
    with pytest.raises(ValueError, match="line 1 must have 4 numbers"):
        parse_otb_rows("1,2,3\n")


def test_otb_folder(tmp_path: Path) -> None:
    seq = tmp_path / "Toy"
    _images(seq / "img", 3)
    (seq / "groundtruth_rect.txt").write_text("11\t21\t5\t6\n0\t0\t0\t0\n12\t22\t5\t6\n")
    clip = load_sequence(seq)
    assert (clip.name, clip.kind, clip.layout, clip.frame_count) == ("Toy", "single", "otb", 3)
    assert clip.first_box() == (0, (10.0, 20.0, 5.0, 6.0))
    assert [bool(f.ignore[0]) for f in clip.truth] == [False, True, False]
    frames = list(clip.open_frames())
    assert len(frames) == 3 and frames[0].shape == (24, 32, 3)


def test_otb_with_several_targets_takes_a_named_file(tmp_path: Path) -> None:
    seq = tmp_path / "Jog"
    _images(seq / "img", 1)
    (seq / "groundtruth_rect.1.txt").write_text("1,1,2,2\n")
    (seq / "groundtruth_rect.2.txt").write_text("5,5,2,2\n")
    assert load_sequence(seq).name == "Jog.1"
    second = load_sequence(seq / "groundtruth_rect.2.txt")
    assert second.name == "Jog.2" and second.first_box() == (0, (4.0, 4.0, 2.0, 2.0))


def test_mot_rows_frames_from_zero_and_conf_zero_ignored() -> None:
    truth = parse_mot_rows(
        "1,1,10,20,30,40,1,1,1.0\n1,2,50,60,5,5,0,1,0.1\n3,1,11,20,30,40,1,1,1.0\n", frame_count=4
    )
    assert len(truth) == 4
    assert truth[0].ids.tolist() == [1, 2] and truth[0].ignore.tolist() == [False, True]
    assert len(truth[1]) == 0 and len(truth[3]) == 0
    np.testing.assert_allclose(truth[2].boxes_xywh, [[11, 20, 30, 40]])
    with pytest.raises(ValueError, match="frames start at 1"):
        parse_mot_rows("0,1,1,1,1,1,1\n")


def test_mot_folder_with_img1_and_seqinfo(tmp_path: Path) -> None:
    seq = tmp_path / "MOT-XX"
    _images(seq / "img1", 4, pattern="{:06d}.jpg")
    (seq / "gt").mkdir()
    (seq / "gt" / "gt.txt").write_text("1,1,1,2,3,4,1,-1,-1,-1\n2,1,2,2,3,4,1,-1,-1,-1\n")
    (seq / "seqinfo.ini").write_text(
        "[Sequence]\nname=Toy-MOT\nimDir=img1\nframeRate=30\nseqLength=4\n"
    )
    clip = load_sequence(seq)
    assert (clip.name, clip.kind, clip.layout, clip.frame_count, clip.fps) == (
        "Toy-MOT",
        "multi",
        "mot",
        4,
        30.0,
    )
    assert clip.frames_path == seq / "img1"
    assert clip.track_ids() == [1]
    assert len(list(clip.open_frames())) == 4


def test_mot_folder_with_a_video_and_no_seqinfo(tmp_path: Path) -> None:
    seq = tmp_path / "sample"
    seq.mkdir()
    writer = cv2.VideoWriter(
        str(seq / "video.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (32, 24)
    )
    for i in range(5):
        writer.write(np.full((24, 32, 3), 40 * i, np.uint8))
    writer.release()
    (seq / "gt").mkdir()
    (seq / "gt" / "gt.txt").write_text("2,3,1,1,4,4,1,1,1\n5,3,2,1,4,4,1,1,1\n")
    clip = load_sequence(seq)
    assert clip.frames_path == seq / "video.avi"
    assert clip.frame_count == 5  # no seqinfo: the last gt frame
    assert clip.first_box() == (1, (1.0, 1.0, 4.0, 4.0))


def test_mot_folder_without_frames_is_an_error(tmp_path: Path) -> None:
    (tmp_path / "x" / "gt").mkdir(parents=True)
    (tmp_path / "x" / "gt" / "gt.txt").write_text("1,1,1,1,1,1,1\n")
    with pytest.raises(ValueError, match="neither img1/ nor a video file"):
        load_sequence(tmp_path / "x")


# A rotated square: corners (10, 2), (18, 10), (10, 18), (2, 10); by hand its bounding box
# spans x 2..18 and y 2..18, i.e. [2, 2, 16, 16].
VOT_DIAMOND = "10.0,2.0,18.0,10.0,10.0,18.0,2.0,10.0"


def test_vot_rows_polygons_boxes_and_missing_frames() -> None:
    boxes, valid = parse_vot_rows(
        f"{VOT_DIAMOND}\n3,4,5,6\n0\nnan,nan,nan,nan\n\n1,1,1,1,1,1,1,1\n\n"
    )
    assert len(boxes) == 6  # the interior empty line is a frame, the trailing one is not
    np.testing.assert_allclose(boxes[:2], [[2, 2, 16, 16], [3, 4, 5, 6]])  # 0-based as written
    assert valid.tolist() == [
        True,
        True,
        False,
        False,
        False,
        False,
    ]  # code 0, NaN, empty, zero size
    np.testing.assert_allclose(
        polygon_bbox_xywh(np.array([[492, 463, 539, 463, 539, 417, 492, 417.0]])),
        [[492, 417, 47, 46]],
    )
    with pytest.raises(ValueError, match="line 1 must have 8 numbers"):
        parse_vot_rows("1,2,3,4,5,6\n")


@pytest.mark.parametrize("frames_in", ["imgs", "color", "."])
def test_vot_folder(tmp_path: Path, frames_in: str) -> None:
    seq = tmp_path / "ball"
    _images(seq / frames_in if frames_in != "." else seq, 3, pattern="{:08d}.jpg")
    (seq / "groundtruth.txt").write_text(f"{VOT_DIAMOND}\n12,3,20,11,12,19,4,11\n0\n")
    clip = load_sequence(seq)
    assert (clip.name, clip.kind, clip.layout, clip.frame_count) == ("ball", "single", "vot", 3)
    assert clip.frames_path == (seq / frames_in if frames_in != "." else seq)
    assert clip.first_box() == (0, (2.0, 2.0, 16.0, 16.0))
    np.testing.assert_allclose(clip.truth[1].boxes_xywh, [[4, 3, 16, 16]])
    assert [bool(f.ignore[0]) for f in clip.truth] == [False, False, True]
    assert len(list(clip.open_frames())) == 3  # groundtruth.txt beside the frames is not a frame


def _cdnet(folder: Path, count: int = 4, roi: str = "2 4") -> None:
    _images(folder / "input", count, pattern="in{:06d}.jpg")
    (folder / "groundtruth").mkdir()
    for i in range(count):
        mask = np.full((24, 32), 85 if i == 0 else 0, np.uint8)
        mask[5:10, 5:10] = 255
        mask[0, 0] = 170
        mask[1, 1] = 50
        cv2.imwrite(str(folder / "groundtruth" / f"gt{i + 1:06d}.png"), mask)
    (folder / "temporalROI.txt").write_text(roi + "\n")


def test_cdnet_folder(tmp_path: Path) -> None:
    seq = tmp_path / "highway"
    _cdnet(seq)
    cv2.imwrite(str(seq / "ROI.bmp"), np.full((24, 32), 255, np.uint8))
    clip = load_sequence(seq)
    assert (clip.kind, clip.layout, clip.frame_count) == ("motion", "cdnet", 4)
    assert clip.temporal_roi == (1, 3)  # "2 4", 1-based inclusive
    assert clip.roi_path == seq / "ROI.bmp"
    labels = read_mask(clip.mask_paths[1])
    assert labels.shape == (24, 32) and set(np.unique(labels).tolist()) == {0, 50, 170, 255}
    assert parse_temporal_roi("470 1700") == (469, 1699)
    with pytest.raises(ValueError, match="first <= last"):
        parse_temporal_roi("9 3")


def test_unknown_layout_names_path_and_layouts(tmp_path: Path) -> None:
    (tmp_path / "clip").mkdir()
    with pytest.raises(ValueError) as info:
        load_sequence(tmp_path / "clip")
    text = str(info.value)
    assert (
        str(tmp_path / "clip") in text
        and "OTB" in text
        and "MOTChallenge" in text
        and "CDnet" in text
    )
    with pytest.raises(ValueError, match="no such file"):
        load_sequence(tmp_path / "missing")


def test_find_sequences_in_a_parent_folder_skips_unannotated(tmp_path: Path) -> None:
    _cdnet(tmp_path / "cd")
    _images(tmp_path / "otb" / "img", 2)
    (tmp_path / "otb" / "groundtruth_rect.txt").write_text("1,1,2,2\n1,1,2,2\n")
    (tmp_path / "videos").mkdir()  # no annotations
    names = sorted(s.name for s in find_sequences(tmp_path))
    assert names == ["cd", "otb"]
    _images(tmp_path / "vot" / "imgs", 2, pattern="{:08d}.jpg")
    (tmp_path / "vot" / "groundtruth.txt").write_text(f"{VOT_DIAMOND}\n{VOT_DIAMOND}\n")
    assert sorted((s.name, s.layout) for s in find_sequences(tmp_path)) == [
        ("cd", "cdnet"),
        ("otb", "otb"),
        ("vot", "vot"),
    ]
    with pytest.raises(ValueError, match="holds no annotated sequence"):
        find_sequences(tmp_path / "videos")


@pytest.mark.real_data("otb_crossing")
def test_real_otb_crossing_reader() -> None:
    clip = load_sequence(SHARED_DATA / "otb_crossing")
    assert clip.frame_count == 120 and len(clip.truth) == 120
    assert clip.first_box() == (
        0,
        (204.0, 150.0, 17.0, 50.0),
    )  # "205,151,17,50" after the 1-based shift
    assert all(not f.ignore.any() for f in clip.truth)


@pytest.mark.real_data("vot2015_ball1")
def test_real_vot_ball1_reader() -> None:
    clip = load_sequence(SHARED_DATA / "vot2015_ball1")
    assert (clip.layout, clip.kind, clip.frame_count, len(clip.truth)) == (
        "vot",
        "single",
        105,
        105,
    )
    assert clip.frames_path == SHARED_DATA / "vot2015_ball1" / "imgs" and clip.notes == ()
    # Line 1 is "492,463,539,463,539,417,492,417": x 492..539, y 417..463.
    assert clip.first_box() == (0, (492.0, 417.0, 47.0, 46.0))
    assert all(not f.ignore.any() for f in clip.truth)
