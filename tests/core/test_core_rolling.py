"""The rolling results window of live jobs (core/rolling.py)."""

from __future__ import annotations

import pytest

from core.params import make_params
from core.rolling import RollingResults
from core.streams import StreamGap
from core.types import Detections, FrameUpdate, TrackOutput

PARAMS = make_params({})


def update(index: int, *track_ids: int, state: str = "tracked") -> FrameUpdate:
    tracks = tuple(
        TrackOutput(tid, (float(index), 10.0, 20.0, 30.0), 1.0, state)  # type: ignore[arg-type]
        for tid in track_ids
    )
    return FrameUpdate(index, tracks, (), Detections.empty(), PARAMS)


def numbers(frames: list[dict]) -> list[int]:
    return [f["frame"] for f in frames]


def test_the_window_keeps_exactly_the_last_frames_in_chunks() -> None:
    results = RollingResults({"name": "cam"}, PARAMS, window_frames=10, chunk_frames=4)
    frame_numbers = [i * 2 for i in range(25)]  # every other number: frames dropped between
    for n in frame_numbers:
        results.add(update(n, 1))
    doc = results.document()
    assert numbers(doc["frames"]) == frame_numbers[-10:]
    assert doc["window"] == {"frames": 10, "first_frame": 30, "last_frame": 48}
    assert doc["frames_done"] == 25 and doc["next_since"] == 49
    # Memory: whole chunks go; never more than window + chunk - 1 frames held.
    held = sum(len(c.frames) for c in results._chunks)
    assert 10 <= held < 10 + 4


@pytest.mark.parametrize("since", [None, 0, 29, 30, 31, 36, 37, 48, 49, 500])
def test_since_gives_the_frames_from_that_number_on(since: int | None) -> None:
    results = RollingResults({}, PARAMS, window_frames=10, chunk_frames=3)
    for n in range(0, 50, 2):
        results.add(update(n))
    window = list(range(30, 50, 2))
    expected = window if since is None else [n for n in window if n >= since]
    doc = results.document(since=since)
    assert numbers(doc["frames"]) == expected
    assert doc["since"] == since


def test_memory_stays_flat_over_a_long_run() -> None:
    results = RollingResults({}, PARAMS, window_frames=100, chunk_frames=16)
    sizes = []
    for n in range(20_000):
        # A new track every 50 frames, so the span table would grow without pruning.
        results.add(update(n, n // 50, n // 50 + 1))
        if n % 5000 == 4999:
            sizes.append(
                (
                    sum(len(c.frames) for c in results._chunks),
                    len(results._spans),
                    len(results.document()["tracks"]),
                )
            )
    for frames_held, spans, tracks in sizes:
        assert 100 <= frames_held < 100 + 16 and spans <= 4 and tracks <= 4


def test_tracks_of_the_window_keep_their_real_first_frame() -> None:
    results = RollingResults({}, PARAMS, window_frames=5, chunk_frames=2)
    for n in range(20):
        ids = [7] + ([8] if n < 6 else []) + ([9] if n >= 14 else [])
        results.add(update(n, *ids))
    tracks = results.document()["tracks"]
    # 8 ended at frame 5, long before the window (15-19): it is let go with its frames.
    assert tracks == [
        {"id": 7, "first_frame": 0, "last_frame": 19},
        {"id": 9, "first_frame": 14, "last_frame": 19},
    ]


def test_lost_boxes_do_not_make_a_span() -> None:
    results = RollingResults({}, PARAMS, window_frames=10)
    results.add(update(0, 1))
    results.add(update(1, 1, state="lost"))
    assert results.document()["tracks"] == [{"id": 1, "first_frame": 0, "last_frame": 0}]


def test_parameter_changes_before_the_window_fold_into_its_first_setting() -> None:
    results = RollingResults({}, PARAMS, window_frames=4, chunk_frames=2)
    current = PARAMS
    for n in range(12):
        if n in (2, 5, 10):
            new = current.replace({"particles": 20 + n})
            results.record_change(n, current, new)
            current = new
        results.add(update(n))
    doc = results.document()
    assert numbers(doc["frames"]) == [8, 9, 10, 11]
    # At frame 8 the setting of frame 5 was in force; frame 10's change follows.
    assert doc["param_changes"][0]["frame"] == 8
    assert doc["param_changes"][0]["params"]["particles"] == 25
    assert doc["param_changes"][1:] == [{"frame": 10, "params": {"particles": 30}}]
    assert doc["params"]["particles"] == 25
    assert set(doc["param_changes"][0]["params"]) == set(PARAMS.to_dict())


def test_gaps_overlapping_the_window_are_kept() -> None:
    results = RollingResults({}, PARAMS, window_frames=5, chunk_frames=1)
    results.add(update(0))
    results.add_gap(StreamGap(1, 9, "camera away"))
    for n in range(10, 13):
        results.add(update(n))
    results.add_gap(StreamGap(13, 20, "read timed out"))
    for n in range(21, 24):
        results.add(update(n))
    doc = results.document()
    assert numbers(doc["frames"]) == [11, 12, 21, 22, 23]
    assert doc["gaps"] == [{"from_frame": 13, "to_frame": 20, "reason": "read timed out"}]
    assert doc["gaps_total"] == 2
    for n in range(24, 30):
        results.add(update(n))
    assert results.document()["gaps"] == []


def test_frames_must_come_in_increasing_numbers() -> None:
    results = RollingResults({}, PARAMS, window_frames=5)
    results.add(update(3))
    with pytest.raises(ValueError, match="increasing"):
        results.add(update(3))
    with pytest.raises(ValueError, match="window_frames"):
        RollingResults({}, PARAMS, window_frames=0)


def test_a_document_is_a_copy_the_writer_does_not_change() -> None:
    results = RollingResults({}, PARAMS, window_frames=3, chunk_frames=1)
    for n in range(3):
        results.add(update(n, 1))
    doc = results.document()
    for n in range(3, 9):
        results.add(update(n, 1))
    assert numbers(doc["frames"]) == [0, 1, 2]
