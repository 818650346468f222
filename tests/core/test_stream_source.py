"""Live sources (core/streams.py) against the MJPEG camera fixture and generated clips."""

from __future__ import annotations

import time
from pathlib import Path

import cv2
import numpy as np
import pytest
from mjpeg_server import MjpegServer
from support import wait_until

from core.streams import (
    LiveSource,
    StreamError,
    StreamOptions,
    StreamRefused,
    iter_multipart,
    jpeg_size,
    parse_stream_url,
)
from server.streams.guard import StreamHosts

REPO = Path(__file__).resolve().parents[2]
CLIP = REPO / "samples" / "three_movers" / "video.mp4"
FAST = StreamOptions(backoff_initial_s=0.1, backoff_max_s=0.4, read_timeout_s=3.0)


def clip_frames(path: Path, count: int) -> list[np.ndarray]:
    capture = cv2.VideoCapture(str(path))
    frames = []
    while len(frames) < count:
        ok, frame = capture.read()
        if not ok:
            break
        frames.append(frame)
    capture.release()
    return frames


def jpeg(width: int, height: int, value: int) -> bytes:
    image = np.full((height, width, 3), value, np.uint8)
    return cv2.imencode(".jpg", image)[1].tobytes()


def multipart(parts: list[bytes], boundary: str, *, lengths: bool) -> bytes:
    out = b"preamble to skip\r\n"
    for part in parts:
        head = f"--{boundary}\r\nContent-Type: image/jpeg\r\n"
        if lengths:
            head += f"Content-Length: {len(part)}\r\n"
        out += head.encode() + b"\r\n" + part + b"\r\n"
    return out + f"--{boundary}--\r\n".encode()


@pytest.mark.parametrize("lengths", [True, False])
@pytest.mark.parametrize("chunk", [1, 7, 4096])
def test_multipart_parts_come_out_whole_however_the_bytes_are_split(
    lengths: bool, chunk: int
) -> None:
    parts = [jpeg(32, 24, v) for v in (0, 90, 200)]
    data = multipart(parts, "frame", lengths=lengths)
    chunks = [data[i : i + chunk] for i in range(0, len(data), chunk)]
    assert list(iter_multipart(chunks, b"frame", max_part_bytes=1 << 20)) == parts
    # A boundary parameter that carries the delimiter's dashes itself (some cameras do).
    assert list(iter_multipart(chunks, b"--frame", max_part_bytes=1 << 20)) == parts


def test_an_oversized_part_is_refused() -> None:
    big = jpeg(64, 64, 7)
    for lengths in (True, False):
        data = multipart([big, big], "frame", lengths=lengths)
        with pytest.raises(StreamError, match="exceeds"):
            list(iter_multipart([data], b"frame", max_part_bytes=len(big) - 1))


def test_jpeg_size_reads_the_frame_header() -> None:
    for width, height in ((32, 24), (641, 479), (1, 3000)):
        data = jpeg(width, height, 100)
        decoded = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
        assert jpeg_size(data) == (decoded.shape[1], decoded.shape[0]) == (width, height)
    assert jpeg_size(b"not a jpeg") is None


def test_mjpeg_frames_are_the_clips_frames_in_order(camera: MjpegServer) -> None:
    expected = clip_frames(CLIP, 5)
    source = LiveSource(camera.url, options=FAST).open()
    try:
        assert (source.info.width, source.info.height) == (640, 480)
        got = []
        for item in source.frames():
            got.append(item)
            if len(got) == 5:
                break
    finally:
        source.close()
    assert [f.index for f in got] == [0, 1, 2, 3, 4]
    assert all(b.wall_time > a.wall_time for a, b in zip(got, got[1:], strict=False))
    # JPEG at quality 85 stays within a few grey levels of the decoded clip.
    for item, frame in zip(got, expected, strict=True):
        assert np.abs(item.image.astype(int) - frame).mean() < 4.0


def test_parts_without_content_length(camera: MjpegServer) -> None:
    url = camera.url.replace("/stream.mjpg", "/stream-nolength.mjpg")
    with LiveSource(url, options=FAST) as source:
        first = next(source.frames())
    assert np.abs(first.image.astype(int) - clip_frames(CLIP, 1)[0]).mean() < 4.0


def test_a_slow_consumer_drops_frames_and_they_are_counted() -> None:
    with MjpegServer(CLIP, speed=4.0) as camera:  # 100 frames/s
        source = LiveSource(camera.url, options=FAST).open()
        seen = []
        try:
            started = time.monotonic()
            for item in source.frames():
                seen.append(item.index)
                time.sleep(0.04)  # a tracker at 25 frames/s
                if time.monotonic() - started > 1.5:
                    break
            stats = source.stats
        finally:
            source.close()
    holes = sum(b - a - 1 for a, b in zip(seen, seen[1:], strict=False))
    assert holes > len(seen)  # most frames were dropped...
    # ...and every frame received was taken, counted as dropped, or is the one waiting.
    assert 0 <= stats.received - len(seen) - stats.dropped <= 1
    assert holes <= stats.dropped
    assert stats.reconnects == 0 and source.gaps == []


def test_a_dropped_stream_is_reconnected_and_the_gap_recorded() -> None:
    camera = MjpegServer(CLIP).start()
    source = LiveSource(camera.url, options=FAST).open()
    frames = source.frames()
    try:
        before = [next(frames).index for _ in range(5)]
        cut_at = time.time()
        camera.stop()
        time.sleep(1.0)  # the camera is away for a second
        camera.start()  # the same port
        after: list[int] = []  # what was in flight at the cut, then 5 frames past the gap
        back_at = 0.0
        for item in frames:
            after.append(item.index)
            if source.gaps and not back_at:
                back_at = item.wall_time
            if source.gaps and item.index > source.gaps[0].to_frame + 4:
                break
        gaps = source.gaps
        stats = source.stats
    finally:
        source.close()
        camera.stop()
    assert len(gaps) == 1 and stats.reconnects == 1
    gap = gaps[0]
    # At least the second the camera was away is missing, at 25 fps, and at most the time
    # from the cut to the first frame back (the source measures the rate: some slack).
    assert 0.6 * 25 <= gap.to_frame - gap.from_frame + 1 <= 1.3 * 25 * (back_at - cut_at), gap
    # No frame carries a number of the gap; frames after it follow on from to_frame + 1
    # (the one before it may have been dropped while the test slept, and is counted).
    seen = before + after
    assert seen == sorted(set(seen))
    assert not [i for i in seen if gap.from_frame <= i <= gap.to_frame]
    past = [i for i in seen if i > gap.to_frame]
    assert past == list(range(gap.to_frame + 1, gap.to_frame + 1 + len(past)))
    assert stats.dropped == sum(b - a - 1 for a, b in zip(seen, seen[1:], strict=False)) - (
        gap.to_frame - gap.from_frame + 1
    )
    assert gap.reason
    assert camera.accepts == 2


def test_the_connection_goes_to_the_checked_address_with_the_name_in_host(
    camera: MjpegServer,
) -> None:
    # 'camera.invalid' resolves nowhere: the stream opens only if the checked address is used.
    url = f"http://camera.invalid:{camera.port}/stream.mjpg"
    checked = []

    def check(target):
        checked.append(target.host)
        return "127.0.0.1"

    with LiveSource(url, check=check, options=FAST) as source:
        next(source.frames())
    assert checked == ["camera.invalid"]
    assert camera.host_headers[-1] == f"camera.invalid:{camera.port}"


def test_a_redirect_to_an_unlisted_host_is_refused_before_connecting(
    camera: MjpegServer,
) -> None:
    hosts = StreamHosts.parse("localhost")
    elsewhere = f"http://127.0.0.1:{camera.port}/stream.mjpg"  # 127.0.0.1 is not listed
    url = f"http://localhost:{camera.port}/redirect?to={elsewhere}"
    accepts = camera.accepts
    with pytest.raises(StreamRefused, match=r"redirected to http://127\.0\.0\.1"):
        LiveSource(url, check=hosts.check, options=FAST).open()
    assert camera.accepts == accepts + 1  # the redirect only; nothing at its target
    # A redirect within the list is followed.
    same = f"http://localhost:{camera.port}/redirect?to=/stream.mjpg"
    with LiveSource(same, check=hosts.check, options=FAST) as source:
        assert next(source.frames()).index == 0
    # And to another scheme, never.
    other = f"http://localhost:{camera.port}/redirect?to=file:///etc/passwd"
    with pytest.raises(StreamRefused, match="HTTP"):
        LiveSource(other, check=hosts.check, options=FAST).open()


def test_what_is_not_a_stream_is_named(camera: MjpegServer) -> None:
    url = camera.url.replace("/stream.mjpg", "/not-a-stream")
    with pytest.raises(StreamError, match="text/plain"):
        LiveSource(url, options=FAST).open()
    with pytest.raises(StreamError, match="404"):
        LiveSource(camera.url.replace("/stream.mjpg", "/nothing"), options=FAST).open()
    port = camera.port
    camera.stop()
    try:
        with pytest.raises(StreamError, match="refused"):
            LiveSource(f"http://127.0.0.1:{port}/stream.mjpg", options=FAST).open()
    finally:
        camera.start()


def test_a_file_plays_at_its_frame_rate_and_ends(tmp_path: Path) -> None:
    path = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 40.0, (64, 48))
    for value in range(0, 240, 20):  # 12 frames
        writer.write(np.full((48, 64, 3), value, np.uint8))
    writer.release()
    options = StreamOptions(buffer_frames=2)
    with LiveSource(parse_stream_url(f"file://{path}"), options=options) as source:
        assert source.info.fps == pytest.approx(40.0)
        frames = list(source.frames())
        dropped = source.stats.dropped
    # Each frame is the file's frame of its number (a loaded machine may drop one, counted).
    assert [round(float(f.image.mean()) / 20) for f in frames] == [f.index for f in frames]
    assert frames[-1].index == 11 and len(frames) + dropped == 12
    # Held to 40 frames/s (a camera's pace), not decoded as fast as possible.
    assert frames[-1].wall_time - frames[0].wall_time >= 11 / 40 * 0.9


def test_the_reader_stops_when_closed(camera: MjpegServer) -> None:
    source = LiveSource(camera.url, options=FAST).open()
    next(source.frames())
    source.close(wait_s=5.0)
    wait_until(lambda: not source.stats.connected, "the reader to stop", 5.0)
    started = time.monotonic()
    assert len(list(source.frames())) <= 1  # at most the frame that was waiting; no block
    assert time.monotonic() - started < 1.0
