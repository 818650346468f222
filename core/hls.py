"""HTTP Live Streaming (HLS, RFC 8216) as a live source: our own playlist reader over the
guarded HTTP client of `core/stream_base.py`, segments decoded from memory with PyAV.

FFmpeg could open an `.m3u8` itself, but it would then fetch the segment URLs and follow
their redirects on its own, past the address check. Here every playlist, variant playlist,
segment and EXT-X-MAP URL (relative ones resolved against the playlist's URL) goes through
`GuardedHttp`, which checks it (and each redirect) before connecting, and connects to the
checked address.

What is read: media playlists (EXTINF, EXT-X-TARGETDURATION, EXT-X-MEDIA-SEQUENCE,
EXT-X-ENDLIST, EXT-X-DISCONTINUITY, EXT-X-GAP, EXT-X-BYTERANGE, EXT-X-MAP) and master
playlists (EXT-X-STREAM-INF with BANDWIDTH, RESOLUTION, CODECS; `choose_variant`).
Segments are MPEG-TS, or fragmented MP4 after an EXT-X-MAP. Encrypted streams (EXT-X-KEY
other than METHOD=NONE) and I-frame-only playlists are refused with a message.

Why not the `m3u8` package: it parses leniently (a malformed line is skipped, not named),
and its `load()` fetches URLs itself with urllib, which is exactly what must not happen
here; the dozen tags a tracker needs fit in a short parser that names the line it refuses.
"""

from __future__ import annotations

import contextlib
import io
import logging
import re
import threading
import time
from collections.abc import Generator, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, cast
from urllib.parse import urljoin

import numpy as np

from .stream_base import (
    GuardedHttp,
    StreamError,
    StreamOptions,
    StreamRefused,
    StreamURL,
    _check_size,
    _Connection,
    parse_stream_url,
)

if TYPE_CHECKING:
    from av.video.codeccontext import VideoCodecContext

log = logging.getLogger(__name__)

# A live playlist that gains no segment for this many target durations has stopped: the
# connection ends and the source reconnects with back-off (RFC 8216 leaves the number open).
STALL_TARGET_DURATIONS = 3.0
# A live stream starts this many target durations before the playlist's end (RFC 8216
# section 6.3.3: not less than three), so that the next segment is there when it is due.
LIVE_START_TARGET_DURATIONS = 3.0
_VIDEO_CODECS = ("avc1", "avc3", "hvc1", "hev1", "mp4v", "av01", "vp09", "vp08", "dvh1", "dvhe")
_ATTRIBUTE = re.compile(r'\s*([A-Z0-9-]+)=("[^"\r\n]*"|[^",\s]*)\s*(?:,|$)')


# The playlist ------------------------------------------------------------------------------


@dataclass(frozen=True)
class ByteRange:
    """`length` bytes from `offset` of a resource (EXT-X-BYTERANGE, EXT-X-MAP BYTERANGE)."""

    length: int
    offset: int

    @property
    def header(self) -> str:
        return f"bytes={self.offset}-{self.offset + self.length - 1}"


@dataclass(frozen=True)
class InitSection:
    """An EXT-X-MAP: the fMP4 initialisation section the following segments need."""

    url: str
    byterange: ByteRange | None = None


@dataclass(frozen=True)
class Segment:
    """One media segment. `url` absolute; `sequence` its media sequence number;
    `discontinuity`: an EXT-X-DISCONTINUITY precedes it; `gap`: EXT-X-GAP (not to fetch)."""

    url: str
    sequence: int
    duration_s: float
    discontinuity: bool = False
    gap: bool = False
    byterange: ByteRange | None = None
    init: InitSection | None = None


@dataclass(frozen=True)
class MediaPlaylist:
    """A media playlist: its segments in order, from `media_sequence` on. `ended`:
    EXT-X-ENDLIST (no segment will be added)."""

    url: str
    target_duration_s: float
    media_sequence: int
    segments: tuple[Segment, ...]
    ended: bool

    @property
    def last_sequence(self) -> int:
        """The media sequence number of the last segment (media_sequence - 1 if none)."""
        return self.media_sequence + len(self.segments) - 1


@dataclass(frozen=True)
class Variant:
    """One EXT-X-STREAM-INF of a master playlist. `resolution`: (width, height) or None."""

    url: str
    bandwidth: int
    resolution: tuple[int, int] | None = None
    codecs: str | None = None

    @property
    def has_video(self) -> bool:
        """False for a variant whose CODECS name no video codec (audio only)."""
        if not self.codecs:
            return True
        return any(c.strip().lower().startswith(_VIDEO_CODECS) for c in self.codecs.split(","))


@dataclass(frozen=True)
class MasterPlaylist:
    url: str
    variants: tuple[Variant, ...]


def parse_attributes(text: str) -> dict[str, str]:
    """An attribute list (`BANDWIDTH=800000,RESOLUTION=640x360,CODECS="avc1.4d401e"`),
    quoted values unquoted. Raises ValueError where it does not parse."""
    attributes: dict[str, str] = {}
    at = 0
    while at < len(text):
        match = _ATTRIBUTE.match(text, at)
        if match is None or match.end() == at:
            raise ValueError(f"attribute list does not parse at {text[at : at + 30]!r}")
        value = match.group(2)
        attributes[match.group(1)] = value[1:-1] if value.startswith('"') else value
        at = match.end()
    return attributes


def parse_playlist(text: str, url: str) -> MediaPlaylist | MasterPlaylist:
    """Parse an HLS playlist fetched from `url` (URIs in it are resolved against it).

    Raises StreamError naming the line for what is malformed or not supported (encryption,
    I-frame-only playlists, a media playlist without EXT-X-TARGETDURATION)."""
    lines = text.lstrip("\ufeff").splitlines()
    if not lines or lines[0].strip() != "#EXTM3U":
        raise StreamError(f"{url}: not an HLS playlist (the first line is not #EXTM3U)")
    target: float | None = None
    sequence = 0
    ended = False
    segments: list[Segment] = []
    variants: list[Variant] = []
    duration: float | None = None
    discontinuity = gap = False
    byterange: ByteRange | None = None
    next_offset: dict[str, int] = {}  # where a BYTERANGE without @offset starts, per URL
    init: InitSection | None = None
    stream_inf: dict[str, str] | None = None

    for number, raw in enumerate(lines[1:], start=2):
        line = raw.strip()
        if not line:
            continue

        def bad(why: str, line: str = line, number: int = number) -> StreamError:
            return StreamError(f"{url} line {number} ({line[:60]!r}): {why}")

        if line.startswith("#"):
            tag, _, value = line.partition(":")
            try:
                if tag == "#EXTINF":
                    duration = float(value.partition(",")[0])
                    if not 0 <= duration < 86400:
                        raise bad("EXTINF duration must be 0 or more seconds")
                elif tag == "#EXT-X-TARGETDURATION":
                    target = float(int(value))
                    if target <= 0:
                        raise bad("EXT-X-TARGETDURATION must be positive")
                elif tag == "#EXT-X-MEDIA-SEQUENCE":
                    sequence = int(value)
                    if sequence < 0:
                        raise bad("EXT-X-MEDIA-SEQUENCE must be 0 or more")
                elif tag == "#EXT-X-ENDLIST":
                    ended = True
                elif tag == "#EXT-X-DISCONTINUITY":
                    discontinuity = True
                elif tag == "#EXT-X-GAP":
                    gap = True
                elif tag == "#EXT-X-BYTERANGE":
                    length, _, offset = value.partition("@")
                    byterange = ByteRange(int(length), int(offset) if offset else -1)
                elif tag == "#EXT-X-MAP":
                    attributes = parse_attributes(value)
                    if "URI" not in attributes:
                        raise bad("EXT-X-MAP needs a URI")
                    init = InitSection(
                        urljoin(url, attributes["URI"]),
                        _byterange(attributes["BYTERANGE"]) if "BYTERANGE" in attributes else None,
                    )
                elif tag == "#EXT-X-KEY":
                    method = parse_attributes(value).get("METHOD", "")
                    if method != "NONE":
                        raise bad(f"encrypted HLS (METHOD={method}) is not supported")
                elif tag == "#EXT-X-I-FRAMES-ONLY":
                    raise bad("I-frame-only playlists are not supported")
                elif tag == "#EXT-X-STREAM-INF":
                    stream_inf = parse_attributes(value)
            except ValueError as error:
                raise bad(str(error)) from None
            continue  # other tags and comments say nothing a tracker needs

        # A URI line: a variant after EXT-X-STREAM-INF, or else a segment after EXTINF.
        absolute = urljoin(url, line)
        if stream_inf is not None:
            try:
                bandwidth = int(stream_inf.get("BANDWIDTH", "0"))
                resolution = None
                if "RESOLUTION" in stream_inf:
                    width, _, height = stream_inf["RESOLUTION"].lower().partition("x")
                    resolution = (int(width), int(height))
            except ValueError:
                raise bad(f"EXT-X-STREAM-INF does not parse: {stream_inf}") from None
            variants.append(Variant(absolute, bandwidth, resolution, stream_inf.get("CODECS")))
            stream_inf = None
            continue
        if duration is None:
            raise bad("a segment URI without an EXTINF before it")
        if byterange is not None and byterange.offset < 0:
            if absolute not in next_offset:
                raise bad("EXT-X-BYTERANGE without an offset, and no earlier range of it")
            byterange = ByteRange(byterange.length, next_offset[absolute])
        if byterange is not None:
            next_offset[absolute] = byterange.offset + byterange.length
        segments.append(
            Segment(
                absolute,
                sequence + len(segments),
                duration,
                discontinuity=discontinuity,
                gap=gap,
                byterange=byterange,
                init=init,
            )
        )
        duration, discontinuity, gap, byterange = None, False, False, None

    if variants and segments:
        raise StreamError(f"{url}: a playlist may not list both variants and segments")
    if variants:
        return MasterPlaylist(url, tuple(variants))
    if target is None:
        raise StreamError(f"{url}: a media playlist needs EXT-X-TARGETDURATION")
    return MediaPlaylist(url, target, sequence, tuple(segments), ended)


def _byterange(text: str) -> ByteRange:
    length, _, offset = text.partition("@")
    return ByteRange(int(length), int(offset or 0))


def choose_variant(
    variants: tuple[Variant, ...] | list[Variant], options: StreamOptions
) -> Variant:
    """The variant to play: of those with video and within the frame limits, the largest
    whose RESOLUTION is at most `options.hls_variant_pixels` (the lowest bandwidth of
    equals), else the smallest; without RESOLUTIONs, the lowest bandwidth."""
    video = [v for v in variants if v.has_video]
    if not video:
        raise StreamError("the master playlist lists no variant with video")

    def fits(v: Variant) -> bool:
        if v.resolution is None:
            return True
        width, height = v.resolution
        return (
            width <= options.max_width
            and height <= options.max_height
            and width * height <= options.max_pixels
        )

    usable = [v for v in video if fits(v)]
    if not usable:
        raise StreamError(
            f"every variant of the master playlist exceeds the frame limit of "
            f"{options.max_width}x{options.max_height}"
        )
    sized = [(v.resolution[0] * v.resolution[1], v) for v in usable if v.resolution]
    if sized:
        under = [(p, v) for p, v in sized if p <= options.hls_variant_pixels]
        if under:
            return max(under, key=lambda pv: (pv[0], -pv[1].bandwidth))[1]
        return min(sized, key=lambda pv: (pv[0], pv[1].bandwidth))[1]
    return min(usable, key=lambda v: v.bandwidth)


def start_sequence(playlist: MediaPlaylist) -> int:
    """Where a fresh connection starts: a finished playlist (EXT-X-ENDLIST) at its first
    segment, a live one three target durations before its end."""
    if playlist.ended or not playlist.segments:
        return playlist.media_sequence
    wanted = LIVE_START_TARGET_DURATIONS * playlist.target_duration_s
    total = 0.0
    for segment in reversed(playlist.segments):
        total += segment.duration_s
        if total >= wanted:
            return segment.sequence
    return playlist.media_sequence


# The connection ----------------------------------------------------------------------------


@dataclass(frozen=True)
class HlsPosition:
    """Where a connection got to, for the next one after a drop: the media playlist's URL
    and the last segment played."""

    playlist_url: str
    sequence: int


class HlsConnection(_Connection):
    """An HLS stream: the playlist re-read at its target duration, new segments taken by
    media sequence number, decoded in memory, frames paced at their timestamps.

    Frames come out at the rate their timestamps say (a live playlist delivers a segment's
    worth at once). A playlist that fails to load, or stops gaining segments for three
    target durations, raises StreamError and the source reconnects; the new connection
    starts at the live edge but never before the segment after `resume` (nothing is played
    twice). Segments that left the playlist before they were fetched, EXT-X-GAP segments
    and discontinuities are reported by `take_skips()`.
    """

    def __init__(
        self,
        http: GuardedHttp,
        url: StreamURL,
        body: bytes,
        options: StreamOptions,
        *,
        stop: threading.Event | None = None,
        resume: object | None = None,
    ) -> None:
        self._http = http
        self._options = options
        self._stop = stop or threading.Event()
        self._skips: list[tuple[float, str]] = []
        self._missed: tuple[float, str] | None = None  # segments gone before they were fetched
        self._decoder: VideoCodecContext | None = None
        self._init_cache: tuple[InitSection, bytes] | None = None
        self._anchor: tuple[float, float] | None = None  # (monotonic s, media s) in step
        self._last_time_s: float | None = None
        self._delivered = 0
        self.variant: Variant | None = None
        playlist = parse_playlist(_text(body, url), url.url)
        if isinstance(playlist, MasterPlaylist):
            self.variant = choose_variant(playlist.variants, options)
            self._url = self._checked_url(self.variant.url, "variant playlist", url)
            playlist = self._fetch_playlist()
        else:
            self._url = url
        self._playlist = playlist
        self._changed_at = self._loaded_at = time.monotonic()
        self._unchanged = False
        self._next = start_sequence(playlist)
        if isinstance(resume, HlsPosition) and resume.playlist_url == self._url.url:
            if playlist.last_sequence == resume.sequence and not playlist.ended:
                raise StreamError(
                    f"{self._url.display}: no new segment since {resume.sequence} "
                    "(the playlist has not moved on)"
                )
            if playlist.last_sequence > resume.sequence:  # else it restarted: a fresh start
                self._next = max(self._next, resume.sequence + 1)
        self._frames = self._play()

    # _Connection -------------------------------------------------------------------------

    def read(self) -> np.ndarray | None:
        import av

        try:
            return next(self._frames, None)
        except av.FFmpegError as error:
            raise StreamError(f"{self._url.display}: a segment does not decode: {error}") from None

    def take_skips(self) -> list[tuple[float, str]]:
        skips, self._skips = self._skips, []
        return skips

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self._frames.close()
        self._http.close()

    # Playing -----------------------------------------------------------------------------

    def _play(self) -> Generator[np.ndarray, None, None]:
        while True:
            segment = self._next_segment()
            missed, self._missed = self._missed, None
            if segment is None or segment.gap or segment.discontinuity or missed:
                # The next frames do not follow the decoder's: what it still holds (frames
                # kept for reordering) comes out first, and the next segment gets a new one.
                for frame in self._flush():
                    if not self._pace(frame.time, segment):
                        return
                    yield self._image(frame)
            if missed is not None:
                self._skip(*missed)
            if segment is None:
                if not self._stop.is_set():  # EXT-X-ENDLIST, and every segment played
                    self.ended = True
                return
            if segment.gap:
                self._skip(segment.duration_s, f"segment {segment.sequence} is an EXT-X-GAP")
                continue
            if segment.discontinuity and self._delivered:
                # The timeline (and maybe the encoding) restarts: no frames are missing, but
                # the motion before and after it is not one motion.
                self._skip(0.0, f"EXT-X-DISCONTINUITY before segment {segment.sequence}")
            data = self._fetch_segment(segment)
            self.resume_state = HlsPosition(self._url.url, segment.sequence)
            for frame, time_s in self._decode(segment, data):
                if not self._pace(time_s, segment):
                    return
                yield self._image(frame)

    def _image(self, frame: Any) -> np.ndarray:
        self._delivered += 1
        image: np.ndarray = frame.to_ndarray(format="bgr24")
        return image

    def _skip(self, seconds: float, reason: str) -> None:
        self._skips.append((seconds, reason))
        self._anchor = None  # the clock restarts at the next frame

    def _next_segment(self) -> Segment | None:
        """The next segment to play (re-reading a live playlist until there is one), or
        None at the end of a finished playlist or when stopped."""
        while not self._stop.is_set():
            playlist = self._playlist
            if self._next < playlist.media_sequence:
                missed = playlist.media_sequence - self._next
                self._missed = (
                    missed * playlist.target_duration_s,
                    f"segments {self._next}..{playlist.media_sequence - 1} left the playlist "
                    "before they were fetched",
                )
                self._next = playlist.media_sequence
            index = self._next - playlist.media_sequence
            if index < len(playlist.segments):
                self._next += 1
                return playlist.segments[index]
            if playlist.ended:
                return None
            self._reload()
        return None

    def _reload(self) -> None:
        """Wait as RFC 8216 section 6.3.4 says (a target duration after a load that
        changed the playlist, half of one after one that did not), then load it again."""
        playlist = self._playlist
        wait = playlist.target_duration_s * (0.5 if self._unchanged else 1.0)
        delay = self._loaded_at + wait - time.monotonic()
        if delay > 0 and self._stop.wait(delay):
            return
        fresh = self._fetch_playlist()
        self._loaded_at = now = time.monotonic()
        if fresh.last_sequence < self._next - 1:
            raise StreamError(
                f"{self._url.display}: the playlist restarted (its last segment went from "
                f"{self._next - 1} back to {fresh.last_sequence})"
            )
        self._unchanged = fresh.last_sequence <= playlist.last_sequence and not fresh.ended
        if self._unchanged:
            stalled_s = now - self._changed_at
            if stalled_s > STALL_TARGET_DURATIONS * fresh.target_duration_s:
                raise StreamError(
                    f"{self._url.display}: the playlist has not updated for {stalled_s:.1f} s "
                    f"(last segment {fresh.last_sequence})"
                )
        else:
            self._changed_at = now
        self._playlist = fresh

    # Fetching ----------------------------------------------------------------------------

    def _checked_url(self, absolute: str, what: str, base: StreamURL) -> StreamURL:
        """`absolute` parsed, refused unless HTTP(S) (the check itself comes at the fetch)."""
        try:
            url = parse_stream_url(absolute)
        except StreamError as error:
            raise StreamRefused(f"{what} {absolute!r} of {base.display} refused: {error}") from None
        if url.kind != "http":
            raise StreamRefused(
                f"{what} {url.display} of {base.display} refused: HLS fetches HTTP(S) only"
            )
        return url

    def _fetch(
        self, url: StreamURL, what: str, max_bytes: int, byterange: ByteRange | None = None
    ) -> tuple[bytes, StreamURL]:
        headers = {"Range": byterange.header} if byterange is not None else None
        response, final = self._http.get(url, headers=headers, what=what)
        if byterange is not None and response.status_code == 200:  # the server ignored Range
            max_bytes = max(max_bytes, byterange.offset + byterange.length)
            data = self._http.read_body(response, max_bytes=max_bytes, what=f"{what} {url.display}")
            return data[byterange.offset : byterange.offset + byterange.length], final
        data = self._http.read_body(response, max_bytes=max_bytes, what=f"{what} {url.display}")
        return data, final

    def _fetch_playlist(self) -> MediaPlaylist:
        body, final = self._fetch(self._url, "playlist", self._options.max_playlist_bytes)
        playlist = parse_playlist(_text(body, final), final.url)
        if not isinstance(playlist, MediaPlaylist):
            raise StreamError(f"{self._url.display}: a variant playlist lists variants itself")
        return playlist

    def _fetch_segment(self, segment: Segment) -> bytes:
        url = self._checked_url(segment.url, "segment", self._url)
        data, _ = self._fetch(
            url, f"segment {segment.sequence}", self._options.max_segment_bytes, segment.byterange
        )
        if segment.init is None:
            return data
        if self._init_cache is None or self._init_cache[0] != segment.init:
            init_url = self._checked_url(segment.init.url, "EXT-X-MAP", self._url)
            init, _ = self._fetch(
                init_url, "EXT-X-MAP", self._options.max_segment_bytes, segment.init.byterange
            )
            self._init_cache = (segment.init, init)
        return self._init_cache[1] + data

    # Decoding and pacing ------------------------------------------------------------------

    def _decode(self, segment: Segment, data: bytes) -> Iterator[tuple[Any, float | None]]:
        """The segment's frames with their times in seconds (None if unstamped). One
        decoder runs across segments, so frames held for reordering at a segment's end come
        out with the next; a discontinuity (or another codec) starts a new decoder."""
        import av

        # No MP4 data references to other files: FFmpeg must open nothing by itself.
        fmp4 = {"enable_drefs": "0"}
        container = av.open(
            io.BytesIO(data),
            "r",
            format="mp4" if segment.init else "mpegts",
            options=fmp4 if segment.init else None,
        )
        try:
            if not container.streams.video:
                raise StreamError(f"segment {segment.sequence} holds no video stream")
            stream = container.streams.video[0]
            context = stream.codec_context
            if context.width and context.height:
                _check_size(context.width, context.height, self._options)
            if self.fps == 0.0 and stream.average_rate:
                rate = float(stream.average_rate)
                self.fps = rate if 0 < rate < 1000 else 0.0
            if self._decoder is None or self._decoder.name != context.name:
                for frame in self._flush():
                    yield frame, frame.time
                decoder = cast("VideoCodecContext", av.CodecContext.create(context.name, "r"))
                if context.extradata:
                    decoder.extradata = context.extradata
                self._decoder = decoder
                self._anchor = None
            for packet in container.demux(stream):
                if packet.size == 0:  # the demuxer's end-of-stream marker: not the decoder's
                    continue
                for frame in self._decoder.decode(packet):
                    yield frame, frame.time
        finally:
            container.close()

    def _flush(self) -> Iterator[Any]:
        decoder, self._decoder = self._decoder, None
        if decoder is not None:
            with contextlib.suppress(Exception):
                yield from decoder.decode(None)

    def _pace(self, time_s: float | None, segment: Segment | None) -> bool:
        """Wait until the frame at `time_s` is due; False if stopped meanwhile. The clock
        restarts at a discontinuity, a skip, a time that goes back or jumps, and when the
        frames fall more than a target duration behind (a slow fetch), rather than burst."""
        step = 1.0 / self.fps if self.fps else 0.04
        last = self._last_time_s
        if time_s is None:
            time_s = (last + step) if last is not None else 0.0
        self._last_time_s = time_s
        target_s = self._playlist.target_duration_s
        now = time.monotonic()
        if (
            self._anchor is None
            or last is None
            or time_s < last
            or time_s - last > 2 * max(target_s, segment.duration_s if segment else 0.0)
        ):
            self._anchor = (now, time_s)
        due = self._anchor[0] + (time_s - self._anchor[1])
        delay = due - now
        if delay > 0:
            return not self._stop.wait(delay)
        if -delay > target_s:
            self._anchor = (now, time_s)
        return not self._stop.is_set()


def _text(body: bytes, url: StreamURL) -> str:
    try:
        return body.decode("utf-8")
    except UnicodeDecodeError:
        raise StreamError(f"{url.display}: the playlist is not UTF-8 text") from None
