"""Live frame sources: RTSP, HTTP(S) MJPEG, HLS (`core/hls.py`), `file://` clips and local
cameras, read at their own rate.

`LiveSource` reads its stream on a thread of its own and keeps at most `buffer_frames`
frames for the consumer: when tracking is slower than the camera the oldest waiting frame
is dropped (and counted), never queued without bound. A stream that drops is reconnected
with exponential back-off and the frames it missed are recorded as a `StreamGap`.

Frames are numbered as the camera sent them: a frame dropped for pacing leaves its number
unused, and a gap covers the numbers the camera would have sent while it was away
(`round(seconds down x fps)`, at least 1), so a result's frame number says when it was
seen.

Whom a stream may connect to is not decided here: `LiveSource` takes an `AddressCheck`,
called for the URL, for every redirect and for every HLS playlist and segment, which
returns the IP address to connect to (the server's allow list, `server/streams/guard.py`).
The connection goes to that address, not to a name resolved again, so a DNS answer cannot
change between check and connect.
"""

from __future__ import annotations

import contextlib
import logging
import re
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np

from .frames import VideoInfo
from .hls import HlsConnection
from .stream_base import (
    AddressCheck,
    GuardedHttp,
    StreamError,
    StreamKind,
    StreamOptions,
    StreamRefused,
    StreamURL,
    _check_size,
    _Connection,
    _Fatal,
    _http_reason,
    parse_stream_url,
    resolve_any,
)

__all__ = [
    "AddressCheck",
    "GuardedHttp",
    "LiveSource",
    "StreamError",
    "StreamFrame",
    "StreamGap",
    "StreamKind",
    "StreamOptions",
    "StreamRefused",
    "StreamStats",
    "StreamURL",
    "iter_multipart",
    "jpeg_size",
    "parse_stream_url",
    "resolve_any",
]

if TYPE_CHECKING:
    import httpx

log = logging.getLogger(__name__)

_GAP_HISTORY = 256


@dataclass(frozen=True)
class StreamFrame:
    """One frame of a live source: its number in the stream, when it arrived (time.time()),
    and the BGR uint8 image of shape (H, W, 3)."""

    index: int
    wall_time: float
    image: np.ndarray


@dataclass(frozen=True)
class StreamGap:
    """Frames `from_frame`..`to_frame` (inclusive) the stream did not deliver, and why."""

    from_frame: int
    to_frame: int
    reason: str

    def to_dict(self) -> dict[str, object]:
        return {"from_frame": self.from_frame, "to_frame": self.to_frame, "reason": self.reason}


@dataclass(frozen=True)
class StreamStats:
    """Counters of a live source. `received`: frames read from the stream; `dropped`: of
    those, frames the consumer was too slow to take; `reconnects`: successful reconnections;
    `connected`: whether a connection is up now; `last_error`: why the last one ended."""

    received: int
    dropped: int
    reconnects: int
    connected: bool
    last_error: str | None
    fps: float


# Connections -----------------------------------------------------------------------------


class _CaptureConnection(_Connection):
    """RTSP, a file or a camera through OpenCV's FFmpeg (or V4L2) backend."""

    def __init__(self, url: StreamURL, address: str | None, options: StreamOptions) -> None:
        timeouts = [
            cv2.CAP_PROP_OPEN_TIMEOUT_MSEC,
            int(options.open_timeout_s * 1000),
            cv2.CAP_PROP_READ_TIMEOUT_MSEC,
            int(options.read_timeout_s * 1000),
        ]
        if url.kind == "device":
            assert url.device is not None
            capture = cv2.VideoCapture(url.device, cv2.CAP_ANY, timeouts)
        elif url.kind == "file":
            if not Path(url.target).is_file():
                raise StreamError(f"{url.display}: no such file")
            capture = cv2.VideoCapture(url.target, cv2.CAP_FFMPEG, timeouts)
            self.paced = True
        else:
            capture = cv2.VideoCapture(_pinned_rtsp_url(url, address), cv2.CAP_FFMPEG, timeouts)
        if not capture.isOpened():
            capture.release()
            raise StreamError(f"{url.display}: cannot open the stream")
        width = int(capture.get(cv2.CAP_PROP_FRAME_WIDTH) or 0)
        height = int(capture.get(cv2.CAP_PROP_FRAME_HEIGHT) or 0)
        if width and height:
            try:
                _check_size(width, height, options)
            except StreamError:
                capture.release()
                raise
        fps = float(capture.get(cv2.CAP_PROP_FPS) or 0.0)
        self.fps = fps if 0 < fps < 1000 else 0.0
        self._capture = capture

    def read(self) -> np.ndarray | None:
        ok, frame = self._capture.read()
        return frame if ok and frame is not None else None

    def close(self) -> None:
        self._capture.release()


def _pinned_rtsp_url(url: StreamURL, address: str | None) -> str:
    """The RTSP URL with its host replaced by the checked address (and credentials kept)."""
    from urllib.parse import quote

    host = address or url.host or ""
    host = f"[{host}]" if ":" in host else host
    auth = ""
    if url.username is not None:
        auth = quote(url.username, safe="")
        if url.password is not None:
            auth += ":" + quote(url.password, safe="")
        auth += "@"
    return f"{url.scheme}://{auth}{host}:{url.port}{url.target}"


class _MjpegConnection(_Connection):
    """An HTTP(S) multipart/x-mixed-replace stream of JPEG images (what IP cameras call
    MJPEG over HTTP), read from a response `GuardedHttp` opened."""

    def __init__(
        self,
        http: GuardedHttp,
        response: httpx.Response,
        boundary: bytes,
        options: StreamOptions,
    ) -> None:
        self._options = options
        self._http = http
        self._response = response
        self._closed = False
        self._parts = iter_multipart(
            response.iter_bytes(), boundary, max_part_bytes=options.max_part_bytes
        )

    def read(self) -> np.ndarray | None:
        import httpx

        try:
            jpeg = next(self._parts, None)
        except (httpx.HTTPError, httpx.StreamError) as error:
            if self._closed:
                return None
            raise StreamError(_http_reason(error)) from None
        if jpeg is None:
            return None
        size = jpeg_size(jpeg)
        if size is not None:
            _check_size(size[0], size[1], self._options)
        image = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
        if image is None:
            raise StreamError("an MJPEG part is not a decodable JPEG image")
        return image

    def close(self) -> None:
        self._closed = True
        with contextlib.suppress(Exception):
            self._response.close()
        self._http.close()


def _multipart_boundary(content_type: str) -> bytes | None:
    """The boundary of a multipart/x-mixed-replace content type, or None for another type."""
    kind, _, rest = content_type.partition(";")
    if kind.strip().lower() != "multipart/x-mixed-replace":
        return None
    match = re.search(r'boundary\s*=\s*"?([^";]+)"?', rest, re.IGNORECASE)
    return match.group(1).strip().encode("latin-1") if match else None


def iter_multipart(
    chunks: Iterable[bytes], boundary: bytes, *, max_part_bytes: int
) -> Iterator[bytes]:
    """The bodies of a multipart/x-mixed-replace stream's parts, as they complete.

    A part ends where its Content-Length says or, without one, at the next delimiter line.
    Cameras disagree on whether the boundary parameter carries the delimiter's leading
    '--', so the delimiter is found by the boundary's text alone. A part (or anything
    between delimiters) over `max_part_bytes` raises StreamError.
    """
    marker = boundary[2:] if boundary.startswith(b"--") else boundary
    buffer = bytearray()
    source = iter(chunks)

    def fill() -> bool:
        for chunk in source:
            if chunk:
                buffer.extend(chunk)
                return True
        return False

    while True:
        # The next part's headers: the delimiter, then a blank line.
        at = buffer.find(marker)
        end = buffer.find(b"\r\n\r\n", at) if at >= 0 else -1
        if end < 0:
            if at > 0:
                del buffer[:at]  # what precedes a delimiter is preamble or padding
            elif at < 0 and len(buffer) > len(marker):
                del buffer[: len(buffer) - len(marker)]
            if len(buffer) > max_part_bytes:
                raise StreamError(f"MJPEG part headers run over {max_part_bytes} bytes")
            if not fill():
                return
            continue
        headers = bytes(buffer[at:end]).decode("latin-1").lower()
        found = re.search(r"content-length\s*:\s*(\d+)", headers)
        start = end + 4
        if found:
            length = int(found.group(1))
            if length > max_part_bytes:
                raise StreamError(f"an MJPEG part of {length} bytes exceeds {max_part_bytes}")
            while len(buffer) - start < length:
                if not fill():
                    return
            body = bytes(buffer[start : start + length])
            del buffer[: start + length]
        else:
            while (stop := buffer.find(marker, start)) < 0:
                if len(buffer) - start > max_part_bytes:
                    raise StreamError(f"an MJPEG part exceeds {max_part_bytes} bytes")
                if not fill():
                    return
            # The body ends before the CRLF and the dashes of the delimiter line (a JPEG ends
            # with FF D9, never with those).
            if stop - start > max_part_bytes:
                raise StreamError(f"an MJPEG part exceeds {max_part_bytes} bytes")
            body = bytes(buffer[start:stop]).rstrip(b"-").rstrip(b"\r\n")
            del buffer[:stop]
        if body:
            yield body


def jpeg_size(data: bytes) -> tuple[int, int] | None:
    """(width, height) from a JPEG's frame header (SOFn), without decoding; None if absent."""
    i = 2 if data[:2] == b"\xff\xd8" else -1
    if i < 0:
        return None
    while i + 9 <= len(data):
        if data[i] != 0xFF:
            return None
        marker = data[i + 1]
        if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7:
            i += 2
            continue
        segment = int.from_bytes(data[i + 2 : i + 4], "big")
        if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):
            height = int.from_bytes(data[i + 5 : i + 7], "big")
            width = int.from_bytes(data[i + 7 : i + 9], "big")
            return width, height
        i += 2 + segment
    return None


# Content types servers give HLS playlists (RFC 8216 section 4 and the older names).
_HLS_TYPES = frozenset(
    {"application/vnd.apple.mpegurl", "application/x-mpegurl", "audio/mpegurl", "audio/x-mpegurl"}
)


_HLS_SIGNATURE = b"#EXTM3U"


def _first_bytes(chunks: Iterator[bytes], count: int) -> bytes:
    """At least `count` bytes from `chunks` (fewer at the body's end); StreamError on a
    failed read."""
    import httpx

    head = b""
    try:
        for chunk in chunks:
            head += chunk
            if len(head) >= count:
                break
    except (httpx.HTTPError, httpx.StreamError) as error:
        raise StreamError(_http_reason(error)) from None
    return head


def _connect(
    url: StreamURL,
    check: AddressCheck,
    options: StreamOptions,
    *,
    stop: threading.Event | None = None,
    resume: object | None = None,
) -> _Connection:
    if url.kind == "http":
        return _connect_http(url, check, options, stop=stop, resume=resume)
    return _CaptureConnection(url, check(url), options)


def _connect_http(
    url: StreamURL,
    check: AddressCheck,
    options: StreamOptions,
    *,
    stop: threading.Event | None,
    resume: object | None,
) -> _Connection:
    """An MJPEG or HLS connection, by what the server answers: a multipart/x-mixed-replace
    body is MJPEG; an HLS content type, a path ending in .m3u8 or a body that starts with
    #EXTM3U is a playlist."""
    http = GuardedHttp(check, options)
    try:
        response, final = http.get(url)
        content_type = response.headers.get("content-type", "")
        boundary = _multipart_boundary(content_type)
        if boundary is not None:
            return _MjpegConnection(http, response, boundary, options)
        kind = content_type.partition(";")[0].strip().lower()
        head, chunks = b"", None
        if kind not in _HLS_TYPES and not final.target.partition("?")[0].lower().endswith(".m3u8"):
            # Servers often send playlists as text/plain or octet-stream: look at the start.
            chunks = response.iter_bytes()
            head = _first_bytes(chunks, len(_HLS_SIGNATURE) + 3)
        if chunks is None or head.removeprefix(b"\xef\xbb\xbf").startswith(_HLS_SIGNATURE):
            body = http.read_body(
                response,
                max_bytes=options.max_playlist_bytes,
                what=f"playlist {final.display}",
                head=head,
                chunks=chunks,
            )
            return HlsConnection(http, final, body, options, stop=stop, resume=resume)
        response.close()
        raise StreamError(
            f"{url.display}: not an MJPEG stream (content type {content_type or 'none'}; "
            "expected multipart/x-mixed-replace) nor an HLS playlist (#EXTM3U)"
        )
    except BaseException:
        http.close()
        raise


# The source ------------------------------------------------------------------------------


class LiveSource:
    """A live stream read on its own thread, with a bounded buffer, drop counting and
    reconnection. `open()` makes the first connection (raising StreamError or StreamRefused);
    `frames()` yields `StreamFrame`s until `close()`, the end of a `file://` clip, or a
    failure that reconnecting cannot fix (raised from `frames()`)."""

    def __init__(
        self,
        url: str | StreamURL,
        *,
        check: AddressCheck = resolve_any,
        options: StreamOptions | None = None,
        clock: Callable[[], float] = time.time,
    ) -> None:
        self.url = url if isinstance(url, StreamURL) else parse_stream_url(url)
        self._check = check
        self._options = options or StreamOptions()
        self._clock = clock
        self._cond = threading.Condition()
        self._buffer: deque[StreamFrame] = deque(maxlen=self._options.buffer_frames)
        self._closed = threading.Event()
        self._connection: _Connection | None = None
        self._thread: threading.Thread | None = None
        self._next_index = 0
        self._received = 0
        self._dropped = 0
        self._reconnects = 0
        self._gaps: deque[StreamGap] = deque(maxlen=_GAP_HISTORY)
        self._new_gaps: list[StreamGap] = []  # recorded since the last take_gaps()
        self._ended = False
        self._failure: StreamError | None = None
        self._last_error: str | None = None
        self._fps = 0.0
        self._first: np.ndarray | None = None
        self._last_arrival: float | None = None
        self._interval_s = 0.0
        self._intervals = 0
        self.info = VideoInfo(self.url.display, 0, 0, 0, 0.0)

    # Consumer side ---------------------------------------------------------------------

    def open(self) -> LiveSource:
        """Connect and read the first frame (its size is `info`'s); start the reader."""
        if self._thread is not None:
            return self
        connection = _connect(self.url, self._check, self._options, stop=self._closed)
        try:
            first = connection.read()
        except BaseException:
            connection.close()
            raise
        if first is None:
            connection.close()
            raise StreamError(f"{self.url.display}: the stream sent no frame")
        self._connection = connection
        self._fps = connection.fps
        height, width = first.shape[:2]
        self.info = VideoInfo(self.url.display, 0, width, height, connection.fps)
        self._push(first)
        self._thread = threading.Thread(
            target=self._read_loop, name=f"psotrack-stream-{self.url.display[:40]}", daemon=True
        )
        self._thread.start()
        return self

    def frames(self, should_stop: Callable[[], bool] | None = None) -> Iterator[StreamFrame]:
        """The frames as the consumer can take them (waiting for the next one). Ends at
        `close()`, when `should_stop()` turns true, or at a file's end; raises the
        StreamError that ended the stream for good."""
        if self._thread is None:
            self.open()
        while True:
            with self._cond:
                while not self._buffer and not self._finished():
                    if should_stop is not None and should_stop():
                        return
                    self._cond.wait(0.1)
                if self._buffer:
                    item = self._buffer.popleft()
                elif self._failure is not None:
                    raise self._failure
                else:
                    return
            if should_stop is not None and should_stop():
                return
            yield item

    def close(self, *, wait_s: float = 0.5) -> None:
        """Stop reading. The reader thread releases the connection when its current read
        returns (at most `read_timeout_s`: an FFmpeg capture must not be released under a
        read running on another thread); this waits for that up to `wait_s`."""
        self._closed.set()
        with self._cond:
            self._cond.notify_all()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(wait_s)

    def __enter__(self) -> LiveSource:
        return self.open()

    def __exit__(self, *_: object) -> None:
        self.close()

    @property
    def gaps(self) -> list[StreamGap]:
        """The gaps recorded so far (the last 256)."""
        with self._cond:
            return list(self._gaps)

    def take_gaps(self) -> list[StreamGap]:
        """The gaps recorded since the last call (for the consumer's results)."""
        with self._cond:
            new, self._new_gaps = self._new_gaps, []
            return new

    @property
    def stats(self) -> StreamStats:
        with self._cond:
            return StreamStats(
                self._received,
                self._dropped,
                self._reconnects,
                self._connection is not None and not self._finished(),
                self._last_error,
                self._fps,
            )

    # Reader side -----------------------------------------------------------------------

    def _finished(self) -> bool:
        return self._closed.is_set() or self._ended or self._failure is not None

    def _push(self, image: np.ndarray) -> None:
        if self._first is None:
            self._first = image
        elif image.shape != self._first.shape:
            raise _Fatal(
                f"the frame size changed from {self._first.shape[1]}x{self._first.shape[0]} "
                f"to {image.shape[1]}x{image.shape[0]}"
            )
        now = self._clock()
        with self._cond:
            if len(self._buffer) == self._buffer.maxlen:
                self._dropped += 1  # the deque drops the oldest waiting frame
            self._buffer.append(StreamFrame(self._next_index, now, image))
            self._next_index += 1
            self._received += 1
            self._cond.notify_all()

    def _read_loop(self) -> None:
        try:
            while not self._closed.is_set():
                reason = self._read_until_drop()
                if self._closed.is_set() or self._ended:
                    return
                self._reconnect(reason)
        except StreamError as error:
            with self._cond:
                self._failure = error
                self._last_error = str(error)
                self._cond.notify_all()
            log.warning("stream %s ended: %s", self.url.display, error)
        except Exception as error:  # a bug or a decoder failure: end the stream, say why
            log.exception("stream %s failed", self.url.display)
            with self._cond:
                self._failure = StreamError(f"{type(error).__name__}: {error}")
                self._cond.notify_all()
        finally:
            with self._cond:
                connection, self._connection = self._connection, None
            if connection is not None:
                connection.close()

    def _read_until_drop(self) -> str:
        """Read frames until the connection ends; why it ended."""
        connection = self._connection
        assert connection is not None
        period = 1.0 / connection.fps if connection.paced and connection.fps else 0.0
        due = time.monotonic()
        while not self._closed.is_set():
            try:
                image = connection.read()
            except (_Fatal, StreamRefused):  # reconnecting would be refused again
                raise
            except StreamError as error:
                return str(error)
            except (OSError, cv2.error) as error:
                return f"{type(error).__name__}: {error}"
            for seconds, why in connection.take_skips():  # the rate the stream states
                self._record_gap(max(1, round(seconds * (connection.fps or self._fps or 1.0))), why)
            if image is None:
                if connection.paced or connection.ended:  # a file's end is the stream's end
                    with self._cond:
                        self._ended = True
                        self._cond.notify_all()
                return "the stream ended (end of data)"
            if period:  # a file plays at its own frame rate, as a camera would send it
                due += period
                delay = due - time.monotonic()
                if delay > 0 and self._closed.wait(delay):
                    return "closed"
                due = max(due, time.monotonic() - period)
            self._push(image)
            if not period and self._received > 1:
                self._measure_fps()
        return "closed"

    def _record_gap(self, missed: int, reason: str) -> None:
        """The next `missed` frame numbers were not delivered, for `reason`."""
        with self._cond:
            gap = StreamGap(self._next_index, self._next_index + missed - 1, reason)
            self._next_index += missed
            self._gaps.append(gap)
            if len(self._new_gaps) < _GAP_HISTORY:  # a consumer that never takes them
                self._new_gaps.append(gap)

    def _measure_fps(self) -> None:
        now = time.monotonic()
        last, self._last_arrival = self._last_arrival, now
        if last is None or now <= last:
            return
        # Averaged over intervals, not rates: bursts (frames read from a socket's buffer
        # together) would inflate an average of 1/interval. A plain mean over the first 20,
        # then exponential smoothing, so that the first burst does not linger.
        self._intervals += 1
        weight = max(1.0 / self._intervals, 0.05)
        self._interval_s += weight * ((now - last) - self._interval_s)
        self._fps = 1.0 / self._interval_s

    def _reconnect(self, reason: str) -> None:
        """Reconnect with back-off; record the frames missed meanwhile as a gap."""
        options = self._options
        with self._cond:
            connection, self._connection = self._connection, None
            self._last_error = reason
        resume = None
        if connection is not None:
            resume = connection.resume_state
            connection.close()
        log.info("stream %s dropped (%s); reconnecting", self.url.display, reason)
        down_at = self._clock()
        delay = options.backoff_initial_s
        while not self._closed.wait(delay):
            try:
                connection = _connect(
                    self.url, self._check, options, stop=self._closed, resume=resume
                )
            except StreamRefused as error:
                raise _Fatal(str(error)) from None
            except _Fatal:
                raise
            except StreamError as error:
                with self._cond:
                    self._last_error = str(error)
                delay = min(delay * options.backoff_factor, options.backoff_max_s)
                continue
            with self._cond:
                self._connection = connection
            break
        down_s = max(0.0, self._clock() - down_at)
        fps = self._fps or (connection.fps if connection is not None else 0.0)
        self._record_gap(max(1, round(down_s * (fps or 1.0))), reason)
        with self._cond:
            if self._connection is not None:
                self._reconnects += 1
        self._last_arrival = None
        if self._connection is not None:
            log.info("stream %s reconnected after %.1f s", self.url.display, down_s)
