"""What every live source shares: the stream URL and its parsing, the errors, the options,
the address check, the connection interface, and HTTP(S) through the check (`GuardedHttp`,
for the MJPEG source in `core/streams.py` and the HLS source in `core/hls.py`).

Whom a stream may connect to is not decided here: an `AddressCheck` (the server's allow
list, `server/streams/guard.py`) is called for every URL and redirect and returns the IP
address to connect to; the connection goes to that address, not to a name resolved again.
"""

from __future__ import annotations

import contextlib
import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal
from urllib.parse import unquote, urljoin, urlsplit

import numpy as np

from .frames import VideoError

if TYPE_CHECKING:
    import httpx

StreamKind = Literal["rtsp", "http", "file", "device"]
_DEFAULT_PORTS = {"rtsp": 554, "rtsps": 322, "http": 80, "https": 443}
# Characters a URL may hold (RFC 3986 unreserved, reserved and '%'); anything else (spaces,
# backslashes, control or non-ASCII characters) is where URL parsers disagree.
_URL_CHARS = re.compile(r"^[A-Za-z0-9\-._~:/?#\[\]@!$&'()*+,;=%]+$")
_MAX_REDIRECTS = 5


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
