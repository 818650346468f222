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
from typing import TYPE_CHECKING, Literal
from urllib.parse import unquote, urljoin, urlsplit

import cv2
import numpy as np

from .frames import VideoError, VideoInfo

if TYPE_CHECKING:
    import httpx

log = logging.getLogger(__name__)

StreamKind = Literal["rtsp", "http", "file", "device"]
_DEFAULT_PORTS = {"rtsp": 554, "rtsps": 322, "http": 80, "https": 443}
# Characters a URL may hold (RFC 3986 unreserved, reserved and '%'); anything else (spaces,
# backslashes, control or non-ASCII characters) is where URL parsers disagree.
_URL_CHARS = re.compile(r"^[A-Za-z0-9\-._~:/?#\[\]@!$&'()*+,;=%]+$")
_MAX_REDIRECTS = 5
_GAP_HISTORY = 256


class StreamError(VideoError):
    """A stream that cannot be opened or read (refused connection, not a video, bad URL)."""


class StreamRefused(StreamError):
    """The address check refused a URL or a redirect (not on the allow list)."""


class _Fatal(StreamError):
    """A stream that is not worth reconnecting to (its frame size changed, a policy refusal)."""


@dataclass(frozen=True)
class StreamURL:
    """A parsed stream address.

    kind: 'rtsp', 'http' (also https), 'file' or 'device'.
    scheme: as given ('rtsp', 'rtsps', 'http', 'https', 'file', 'device').
    host: lower-case host name or IP literal (no brackets); None for files and devices.
    port: the port, explicit or the scheme's default; None for files and devices.
    target: path and query to request ('/stream.mjpg?x=1'); the file's path for 'file'.
    username / password: the URL's credentials, percent-decoded (None: none).
    device: the camera index for 'device'.
    """

    url: str
    kind: StreamKind
    scheme: str
    host: str | None = None
    port: int | None = None
    target: str = ""
    username: str | None = None
    password: str | None = None
    device: int | None = None

    @property
    def display(self) -> str:
        """The URL without its credentials, for messages and the job's name."""
        if self.kind == "device":
            return f"device:{self.device}"
        if self.kind == "file":
            return f"file://{self.target}"
        host = f"[{self.host}]" if self.host and ":" in self.host else self.host
        default = _DEFAULT_PORTS.get(self.scheme)
        port = "" if self.port == default else f":{self.port}"
        return f"{self.scheme}://{host}{port}{self.target}"


def parse_stream_url(url: str) -> StreamURL:
    """Parse `url` (rtsp://, rtsps://, http://, https://, file:///path or device:N).

    Raises StreamError naming what is wrong. The host is taken from the URL's authority as
    RFC 3986 splits it, so `http://allowed@evil/` names host `evil` (with user `allowed`).
    """
    if not isinstance(url, str) or not url:
        raise StreamError("a stream URL is required, e.g. rtsp://camera/stream or device:0")
    if len(url) > 2048:
        raise StreamError(f"the stream URL is {len(url)} characters long; at most 2048")
    match = re.fullmatch(r"device:(\d{1,3})", url)
    if match:
        return StreamURL(url, "device", "device", device=int(match.group(1)))
    if not _URL_CHARS.match(url):
        raise StreamError(
            "the stream URL holds characters a URL may not (spaces, backslashes, control or "
            "non-ASCII characters); percent-encode them"
        )
    parts = urlsplit(url)
    scheme = parts.scheme.lower()
    if scheme == "file":
        if parts.netloc not in ("", "localhost"):
            raise StreamError(f"a file URL names no host (file:///path), got host {parts.netloc!r}")
        path = unquote(parts.path)
        if not path.startswith("/"):
            raise StreamError(f"a file URL needs an absolute path (file:///path), got {url!r}")
        return StreamURL(url, "file", "file", target=path)
    if scheme not in _DEFAULT_PORTS:
        raise StreamError(
            f"stream URL scheme must be rtsp, rtsps, http, https or file (or device:N), "
            f"got {parts.scheme or url!r}"
        )
    try:
        host = parts.hostname
        port = parts.port
    except ValueError as error:  # a port that is not a number or out of range
        raise StreamError(f"stream URL {url!r}: {error}") from None
    if not host:
        raise StreamError(f"stream URL {url!r} names no host")
    if "%" in host:
        raise StreamError(f"stream URL host {host!r}: percent-encoded or scoped hosts are refused")
    target = parts.path or "/"
    if parts.query:
        target += "?" + parts.query
    return StreamURL(
        url,
        "rtsp" if scheme.startswith("rtsp") else "http",
        scheme,
        host=host.lower().rstrip("."),
        port=port or _DEFAULT_PORTS[scheme],
        target=target,
        username=None if parts.username is None else unquote(parts.username),
        password=None if parts.password is None else unquote(parts.password),
    )


# (the URL, or a redirect's target) -> the IP address to connect to; None for a file or a
# device. Raises StreamRefused for an address that is not allowed.
AddressCheck = Callable[[StreamURL], str | None]


def resolve_any(url: StreamURL) -> str | None:
    """An AddressCheck that allows everything (command line use): the first address."""
    import socket

    if url.host is None:
        return None
    try:
        infos = socket.getaddrinfo(url.host, url.port, type=socket.SOCK_STREAM)
    except socket.gaierror as error:
        raise StreamError(f"cannot resolve {url.host}: {error.strerror}") from None
    return str(infos[0][4][0])


@dataclass(frozen=True)
class StreamOptions:
    """How a live source connects, paces and reconnects.

    buffer_frames: frames kept for a slow consumer (1 or 2); a newer one drops the oldest.
    open_timeout_s / read_timeout_s: a connection that does not open, or sends no frame,
    for this long is dropped.
    backoff_initial_s, backoff_factor, backoff_max_s: waits between reconnection attempts.
    max_part_bytes: an MJPEG part larger than this drops the connection.
    max_playlist_bytes / max_segment_bytes: the largest HLS playlist and segment fetched.
    hls_variant_pixels: of an HLS master playlist's variants, the largest whose RESOLUTION
    is at most this many pixels is played (tracking costs grow with the pixel count); if
    every one is larger, the smallest.
    max_width / max_height / max_pixels: larger frames are refused before they are decoded.
    """

    buffer_frames: int = 1
    open_timeout_s: float = 10.0
    read_timeout_s: float = 10.0
    backoff_initial_s: float = 0.5
    backoff_factor: float = 2.0
    backoff_max_s: float = 10.0
    max_part_bytes: int = 16 * 1024 * 1024
    max_playlist_bytes: int = 1024 * 1024
    max_segment_bytes: int = 64 * 1024 * 1024
    hls_variant_pixels: int = 1280 * 720
    max_width: int = 4096
    max_height: int = 4096
    max_pixels: int = 4096 * 4096

    def __post_init__(self) -> None:
        if self.buffer_frames not in (1, 2):
            raise ValueError(f"buffer_frames must be 1 or 2, got {self.buffer_frames}")
        for name in ("open_timeout_s", "read_timeout_s", "backoff_initial_s", "backoff_max_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.backoff_factor < 1:
            raise ValueError(f"backoff_factor must be >= 1, got {self.backoff_factor}")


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


class _Connection:
    """One open connection to a stream: `read()` gives the next frame, or None at its end."""

    fps: float = 0.0  # what the stream states (0: unknown)
    paced: bool = False  # a file: the source itself holds it to its frame rate
    ended: bool = False  # read() gave None at the stream's own end (HLS EXT-X-ENDLIST)
    # What a reconnection picks up from (HLS: the last segment played), or None.
    resume_state: object | None = None

    def read(self) -> np.ndarray | None:
        raise NotImplementedError

    def take_skips(self) -> list[tuple[float, str]]:
        """Stretches of the stream the connection passed over before the next frame
        (seconds, why): HLS segments that left the playlist, EXT-X-GAP, discontinuities."""
        return []

    def close(self) -> None:
        """Release the connection (on the thread that reads it)."""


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


class GuardedHttp:
    """HTTP(S) GETs through the address check, for the MJPEG and HLS sources.

    Every URL, and every redirect's target, goes through `check` before anything is sent;
    the connection goes to the address it returned, with the URL's host in Host and SNI.
    Redirects are followed by hand (at most 5) and must stay on HTTP(S). One client per
    origin name, so a TLS connection verified for one name is never reused for another
    that happens to share its address.
    """

    def __init__(self, check: AddressCheck, options: StreamOptions) -> None:
        self._check = check
        self._options = options
        self._clients: dict[tuple[str, str, int], httpx.Client] = {}

    def _client(self, url: StreamURL) -> httpx.Client:
        import httpx

        key = (url.scheme, url.host or "", url.port or 0)
        client = self._clients.get(key)
        if client is None:
            client = self._clients[key] = httpx.Client(
                timeout=httpx.Timeout(
                    self._options.read_timeout_s, connect=self._options.open_timeout_s
                ),
                follow_redirects=False,
                trust_env=False,  # no proxy from the environment: the checked address is the peer
            )
        return client

    def get(
        self, url: StreamURL, *, headers: dict[str, str] | None = None, what: str = ""
    ) -> tuple[httpx.Response, StreamURL]:
        """The streaming response to GET `url` (status 200, or 206 for a Range request) and
        the URL it came from after redirects. StreamRefused for a URL or redirect the check
        refuses (nothing is sent to it), StreamError for a failed request."""
        import httpx

        origin: StreamURL | None = None  # the URL that redirected here
        label = f"{what} " if what else ""
        for _ in range(_MAX_REDIRECTS + 1):
            try:
                address = self._check(url)
            except StreamRefused as error:
                if origin is None:
                    raise StreamRefused(f"{label}{url.display} refused: {error}") from None
                raise StreamRefused(
                    f"{label}{origin.display} redirected to {url.display}, refused: {error}"
                ) from None
            peer = address or url.host or ""
            peer = f"[{peer}]" if ":" in peer else peer
            name = url.host or ""
            named = f"[{name}]" if ":" in name else name
            client = self._client(url)
            request = client.build_request(
                "GET",
                f"{url.scheme}://{peer}:{url.port}{url.target}",
                headers={
                    **(headers or {}),
                    "Host": named
                    if url.port == _DEFAULT_PORTS[url.scheme]
                    else f"{named}:{url.port}",
                },
                extensions={"sni_hostname": url.host} if url.scheme == "https" else {},
            )
            # Credentials go only where the URL that names them points.
            auth = None if url.username is None else (url.username, url.password or "")
            try:
                response = client.send(request, auth=auth, stream=True)
            except httpx.HTTPError as error:
                raise StreamError(f"{label}{url.display}: {_http_reason(error)}") from None
            if response.is_redirect:
                location = response.headers.get("location", "")
                response.close()
                try:
                    target = parse_stream_url(urljoin(url.url, location))
                except StreamError as error:
                    raise StreamRefused(
                        f"{label}{url.display} redirected to {location!r}, refused: {error}"
                    ) from None
                if target.kind != "http":
                    raise StreamRefused(
                        f"{label}{url.display} redirected to {target.display}, refused: a "
                        "redirect must stay on HTTP(S)"
                    )
                origin, url = url, target
                continue
            if response.status_code != 200 and not (
                response.status_code == 206 and headers and "Range" in headers
            ):
                response.close()
                raise StreamError(f"{label}{url.display}: HTTP {response.status_code}")
            return response, url
        raise StreamError(f"{label}{url.display}: more than {_MAX_REDIRECTS} redirects")

    def read_body(
        self,
        response: httpx.Response,
        *,
        max_bytes: int,
        what: str,
        head: bytes = b"",
        chunks: Iterator[bytes] | None = None,
    ) -> bytes:
        """The whole body of `response` (closing it); StreamError past `max_bytes`. `head`
        and `chunks`: what was read of it already, and the iterator that read it."""
        import httpx

        try:
            declared = response.headers.get("content-length", "")
            if declared.isdigit() and int(declared) > max_bytes:
                raise StreamError(f"{what} is {int(declared)} bytes, over the {max_bytes} limit")
            body = bytearray(head)
            for chunk in chunks if chunks is not None else response.iter_bytes():
                body.extend(chunk)
                if len(body) > max_bytes:
                    raise StreamError(f"{what} runs over the {max_bytes} byte limit")
            return bytes(body)
        except (httpx.HTTPError, httpx.StreamError) as error:
            raise StreamError(f"{what}: {_http_reason(error)}") from None
        finally:
            response.close()

    def close(self) -> None:
        for client in self._clients.values():
            with contextlib.suppress(Exception):
                client.close()
        self._clients.clear()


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


def _http_reason(error: Exception) -> str:
    import httpx

    if isinstance(error, httpx.TimeoutException):
        return f"timed out ({type(error).__name__})"
    if isinstance(error, httpx.RemoteProtocolError):
        return "the server closed the connection"
    return str(error) or type(error).__name__


def _check_size(width: int, height: int, options: StreamOptions) -> None:
    if width > options.max_width or height > options.max_height:
        raise _Fatal(
            f"frames of {width}x{height} exceed the limit of "
            f"{options.max_width}x{options.max_height}"
        )
    if width * height > options.max_pixels:
        raise _Fatal(f"frames of {width}x{height} exceed {options.max_pixels} pixels")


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
            from .hls import HlsConnection  # PyAV is imported only for HLS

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
