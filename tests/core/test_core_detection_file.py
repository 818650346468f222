"""MOTChallenge detection files: hand-written files with known boxes, and every refusal."""

from __future__ import annotations

import numpy as np
import pytest

from core import Detections, DetectionTable, parse_detections, read_detections


def test_ten_seven_and_six_column_lines_give_their_boxes_per_frame() -> None:
    text = (
        "1,-1,10,20,30,40,0.9,-1,-1,-1\n"
        "1,-1,100.5,50,20,10,0.4,-1,-1,-1\n"
        "\n"
        "3,-1,-5,0,8,16,0.7\n"
        "3,7,1,2,3,4\n"
    )
    table = parse_detections(text)
    assert isinstance(table, DetectionTable)
    assert len(table) == 4
    assert table.frame_count == 3

    first = table.for_frame(0)
    assert isinstance(first, Detections)
    np.testing.assert_array_equal(first.boxes_xywh, [[10, 20, 30, 40], [100.5, 50, 20, 10]])
    np.testing.assert_array_equal(first.areas_px, [1200, 200])
    assert first.boxes_xywh.dtype == np.float64 and first.boxes_xywh.shape == (2, 4)

    assert len(table.for_frame(1)) == 0  # a frame without boxes
    assert table.for_frame(1).boxes_xywh.shape == (0, 4)
    third = table.for_frame(2)
    np.testing.assert_array_equal(third.boxes_xywh, [[-5, 0, 8, 16], [1, 2, 3, 4]])
    np.testing.assert_array_equal(third.areas_px, [128, 12])
    assert len(table.for_frame(99)) == 0  # past the file's last frame
    np.testing.assert_array_equal(table.scores, [0.9, 0.4, 0.7, np.inf])


def test_unsorted_lines_are_grouped_by_frame_in_file_order() -> None:
    table = parse_detections("2,-1,5,5,5,5,1\n1,-1,1,1,1,1,1\n2,-1,6,6,6,6,1\n")
    np.testing.assert_array_equal(table.frames, [0, 1, 1])
    np.testing.assert_array_equal(table.for_frame(1).boxes_xywh, [[5, 5, 5, 5], [6, 6, 6, 6]])


def test_min_confidence_drops_weak_boxes_but_keeps_lines_without_a_score() -> None:
    text = "1,-1,0,0,10,10,0.2\n1,-1,0,0,20,20,0.8\n1,-1,0,0,30,30\n"
    table = parse_detections(text, min_confidence=0.5)
    np.testing.assert_array_equal(table.for_frame(0).boxes_xywh[:, 2], [20, 30])
    with pytest.raises(ValueError, match="min_confidence"):
        parse_detections(text, min_confidence=float("nan"))


def test_windows_line_ends_spaces_and_a_bom_are_read() -> None:
    table = parse_detections("\ufeff1, -1, 1, 2, 3, 4, 0.5, -1, -1, -1\r\n  \r\n2,-1,1,2,3,4,1\r\n")
    assert len(table) == 2 and table.frame_count == 2


def test_an_empty_file_is_an_empty_table() -> None:
    table = parse_detections("\n\n")
    assert len(table) == 0 and table.frame_count == 0
    assert len(table.for_frame(0)) == 0


@pytest.mark.parametrize(
    ("text", "line", "says"),
    [
        ("1,-1,1,2,3,4,1\n1,-1,1,2,3\n", 2, "expected 6, 7 or 10"),
        ("1,-1,1,2,3,4,1,1,1\n", 1, "got 9"),
        ("1,-1,1,2,3,4,1\n\n0,-1,1,2,3,4,1\n", 3, "frame must be a whole number >= 1"),
        ("1.5,-1,1,2,3,4,1\n", 1, "frame must be a whole number"),
        ("1,-1,x,2,3,4,1\n", 1, "x must be a number, got 'x'"),
        ("1,-1,1,2,-3,4,1\n", 1, "width and height must be > 0"),
        ("1,-1,1,2,3,0,1\n", 1, "width and height must be > 0"),
        ("1,-1,1,2,inf,4,1\n", 1, "w must be finite"),
        ("1,-1,1,2,3,nan,1\n", 1, "h must be finite"),
        ("1,-1,1,2,3,4,nan\n", 1, "conf must be finite"),
        ("1,-1,1,2,3,4,1,-1,-1,oops\n", 1, "world coordinate must be a number"),
        ("1;-1;1;2;3;4;1\n", 1, "got 1"),
    ],
)
def test_malformed_lines_are_refused_naming_the_line_and_the_fault(
    text: str, line: int, says: str
) -> None:
    with pytest.raises(ValueError, match=f"^det.txt, line {line}: ") as caught:
        parse_detections(text, source="det.txt")
    assert says in str(caught.value)


def test_read_detections_names_the_file(tmp_path) -> None:
    good = tmp_path / "det.txt"
    good.write_text("2,-1,1,2,3,4,0.5,-1,-1,-1\n")
    assert read_detections(good).for_frame(1).boxes_xywh.tolist() == [[1, 2, 3, 4]]
    bad = tmp_path / "bad.txt"
    bad.write_text("1,-1,1,2,3,4\n1,-1,1,2\n")
    with pytest.raises(ValueError, match=f"^{bad}, line 2: "):
        read_detections(bad)
    binary = tmp_path / "video.mp4"
    binary.write_bytes(b"\x00\x00\x00\x18ftypmp42\xff\xfe")
    with pytest.raises(ValueError, match="not a UTF-8 text file"):
        read_detections(binary)
    with pytest.raises(OSError):
        read_detections(tmp_path / "missing.txt")


def test_for_frame_refuses_a_negative_index() -> None:
    with pytest.raises(ValueError, match="0-based"):
        parse_detections("1,-1,1,2,3,4\n").for_frame(-1)


def test_track_frames_hands_each_frames_boxes_to_the_tracker(monkeypatch) -> None:
    import core.results
    from core import ArraySource, Tracker, make_params, track_frames

    seen: dict[int, Detections | None] = {}

    class Recording(Tracker):
        def update(self, frame_bgr, detections=None):  # type: ignore[no-untyped-def]
            index = self.frame_index
            update = super().update(frame_bgr, detections)
            seen[index] = self.external_detections
            return update

    monkeypatch.setattr(core.results, "Tracker", Recording)
    frames = [np.zeros((24, 32, 3), np.uint8) for _ in range(4)]
    table = parse_detections("1,-1,1,2,3,4,0.9\n3,-1,5,6,7,8,0.9\n3,-1,0,0,2,2,0.1\n")
    doc = track_frames(ArraySource(frames), make_params({}), detections=table, start_frame=1)
    assert doc["complete"] and doc["frames_done"] == 3
    assert sorted(seen) == [1, 2, 3]  # frame 0 is skipped by start_frame
    assert seen[1] is not None and len(seen[1]) == 0
    assert seen[2] is not None and seen[2].boxes_xywh.tolist() == [[5, 6, 7, 8], [0, 0, 2, 2]]
    assert seen[3] is not None and len(seen[3]) == 0

    seen.clear()
    track_frames(ArraySource(frames), make_params({}))
    assert set(seen.values()) == {None}  # no file: the tracker is told there is none
