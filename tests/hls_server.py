"""A tiny HLS server for the stream tests: a clip cut into MPEG-TS segments with PyAV when
it starts, served as a finished (VOD) playlist, a live sliding one, a master playlist, and
fragmented MP4.

    python tests/hls_server.py samples/three_movers/video.mp4 --port 8091

Paths, all under `/hls/`: `vod.m3u8` (every segment, EXT-X-ENDLIST), `live.m3u8` (the last
`window` segments of a clip that loops, one more every segment duration, an
EXT-X-DISCONTINUITY where it wraps), `master.m3u8` (an audio-only variant and 320x240,
640x480 and 1920x1080 ones of which only 640x480 exists: `vod.m3u8`), `fmp4.m3u8` (the
clip as fMP4 fragments after an EXT-X-MAP), `elsewhere.m3u8?to=BASE` (the VOD playlist with
absolute segment URLs on BASE), `elsewhere-master.m3u8?to=BASE` (a master playlist whose
variant is on BASE), `redirected.m3u8?to=BASE` (segments that redirect to BASE),
`playlist.txt` (the VOD playlist as text/plain), `not-a-playlist` (HTML),
`ranges.m3u8` (the segments as EXT-X-BYTERANGEs of `all.ts`, then an EXT-X-GAP),
`seg/N.ts` (media sequence N), `redirect?to=URL` (a 302). Setting `live_base` makes the
live playlist's segment URLs absolute on that base. `accepts` counts accepted TCP
connections and `fetched` the segment numbers requested; `freeze()` holds the live playlist
where it is (the clock goes on), `jump(n)` moves it n segments ahead at once, `stop()` cuts
every connection and `start()` listens again on the same port.
"""

from __future__ import annotations

import argparse
import io
import math
import time
from fractions import Fraction
from http.server import BaseHTTPRequestHandler
from pathlib import Path
from urllib.parse import parse_qs, urlsplit

import av
import cv2
import numpy as np
from counting_server import CountingServer

PLAYLIST_TYPE = "application/vnd.apple.mpegurl"


def clip_frames(path: Path, count: int) -> tuple[list[np.ndarray], float]:
    capture = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    fps = float(capture.get(cv2.CAP_PROP_FPS) or 25.0)
    frames: list[np.ndarray] = []
    while len(frames) < count:
        ok, frame = capture.read()
        if not ok:
            break
        frames.append(frame)
    capture.release()
    if not frames:
        raise ValueError(f"{path}: no frame decoded")
    return frames, fps


def _encoder(
    container: av.container.OutputContainer, fps: int, image: np.ndarray
) -> av.VideoStream:
    stream = container.add_stream("libx264", rate=fps)
    stream.width, stream.height = image.shape[1], image.shape[0]
    stream.pix_fmt = "yuv420p"
    stream.options = {"preset": "ultrafast", "tune": "zerolatency"}
    return stream


def encode_ts_segments(frames: list[np.ndarray], fps: int, per_segment: int) -> list[bytes]:
    """The frames as MPEG-TS segments of `per_segment` frames, each starting with a keyframe,
    their timestamps running on across segments (frame i at i / fps seconds)."""
    segments = []
    for start in range(0, len(frames), per_segment):
        buffer = io.BytesIO()
        container = av.open(buffer, "w", format="mpegts")
        stream = _encoder(container, fps, frames[0])
        for i, image in enumerate(frames[start : start + per_segment]):
            frame = av.VideoFrame.from_ndarray(image, format="bgr24")
            frame.pts, frame.time_base = start + i, Fraction(1, fps)
            container.mux(stream.encode(frame))
        container.mux(stream.encode(None))
        container.close()
        segments.append(buffer.getvalue())
    return segments


def encode_fmp4(frames: list[np.ndarray], fps: int, per_segment: int) -> tuple[bytes, list[bytes]]:
    """The frames as fragmented MP4: the initialisation section (ftyp + moov) and one
    fragment (moof + mdat) per `per_segment` frames."""
    buffer = io.BytesIO()
    container = av.open(
        buffer,
        "w",
        format="mp4",
        options={"movflags": "frag_keyframe+empty_moov+default_base_moof"},
    )
    stream = _encoder(container, fps, frames[0])
    stream.codec_context.gop_size = per_segment
    keyframes = f"keyint={per_segment}:min-keyint={per_segment}:scenecut=0"
    stream.options = {**stream.options, "x264-params": keyframes}
    for i, image in enumerate(frames):
        frame = av.VideoFrame.from_ndarray(image, format="bgr24")
        frame.pts, frame.time_base = i, Fraction(1, fps)
        container.mux(stream.encode(frame))
    container.mux(stream.encode(None))
    container.close()
    data = buffer.getvalue()
    boxes, at = [], 0
    while at < len(data):
        size = int.from_bytes(data[at : at + 4], "big")
        boxes.append((data[at + 4 : at + 8], data[at : at + size]))
        at += size
    init = b"".join(box for kind, box in boxes if kind in (b"ftyp", b"moov"))
    fragments, current = [], b""
    for kind, box in boxes:
        if kind == b"moof" and current:
            fragments.append(current)
            current = b""
        if kind in (b"moof", b"mdat"):
            current += box
    if current:
        fragments.append(current)
    return init, fragments


class HlsServer(CountingServer):
    """An HLS server on `host` (see the module's docstring)."""

    def __init__(
        self,
        clip: Path,
        *,
        max_frames: int = 100,
        segment_frames: int = 25,
        window: int = 4,
        host: str = "127.0.0.1",
        port: int = 0,
    ) -> None:
        self.frames, clip_fps = clip_frames(clip, max_frames)
        self.fps = round(clip_fps)
        self.segment_frames = segment_frames
        self.segment_s = segment_frames / self.fps
        self.segments = encode_ts_segments(self.frames, self.fps, segment_frames)
        self.init, self.fragments = encode_fmp4(self.frames, self.fps, segment_frames)
        self.window = window
        self.live_base = ""  # set: the live playlist's segments are absolute URLs there
        super().__init__(host=host, port=port)
        self.fetched: list[int] = []  # media sequence numbers of the segments requested
        self.ranges: list[tuple[int, int]] = []  # byte ranges of all.ts served
        self._started = time.monotonic()
        self._frozen: tuple[int, int] | None = None  # the live window held by freeze()

    def url(self, name: str, host: str | None = None) -> str:
        return f"http://{host or self.host}:{self.port}/hls/{name}"

    @property
    def target_duration(self) -> int:
        return max(1, math.ceil(self.segment_s))

    # The live window -----------------------------------------------------------------------

    def live_window(self) -> tuple[int, int]:
        """(first, last) media sequence numbers the live playlist lists now."""
        with self._lock:
            if self._frozen is not None:
                return self._frozen
            last = self.window - 1 + int((time.monotonic() - self._started) / self.segment_s)
        return last - self.window + 1, last

    def freeze(self) -> None:
        window = self.live_window()
        with self._lock:
            self._frozen = window

    def thaw(self) -> None:
        with self._lock:
            self._frozen = None

    def jump(self, segments: int) -> None:
        with self._lock:
            self._started -= segments * self.segment_s

    def live_playlist(self) -> str:
        first, last = self.live_window()
        count = len(self.segments)
        lines = [
            "#EXTM3U",
            "#EXT-X-VERSION:3",
            f"#EXT-X-TARGETDURATION:{self.target_duration}",
            f"#EXT-X-MEDIA-SEQUENCE:{first}",
            f"#EXT-X-DISCONTINUITY-SEQUENCE:{first // count}",
        ]
        for sequence in range(first, last + 1):
            if sequence % count == 0 and sequence > first:
                lines.append("#EXT-X-DISCONTINUITY")  # the clip loops: its timestamps restart
            uri = f"seg/{sequence}.ts"
            if self.live_base:
                uri = f"{self.live_base}/hls/{uri}"
            lines += [f"#EXTINF:{self._duration(sequence % count):.3f},", uri]
        return "\n".join(lines) + "\n"

    def vod_playlist(self, base: str = "seg/", *, fmp4: bool = False) -> str:
        lines = ["#EXTM3U", "#EXT-X-VERSION:7" if fmp4 else "#EXT-X-VERSION:3"]
        lines += [f"#EXT-X-TARGETDURATION:{self.target_duration}", "#EXT-X-PLAYLIST-TYPE:VOD"]
        if fmp4:
            lines.append('#EXT-X-MAP:URI="init.mp4"')
        for index in range(len(self.fragments if fmp4 else self.segments)):
            uri = f"frag/{index}.m4s" if fmp4 else f"{base}{index}.ts"
            lines += [f"#EXTINF:{self._duration(index):.3f},", uri]
        return "\n".join(lines + ["#EXT-X-ENDLIST"]) + "\n"

    def ranges_playlist(self) -> str:
        """The segments as byte ranges of one file (`all.ts`; the second range without an
        offset, so it follows the first), then an EXT-X-GAP segment."""
        lines = ["#EXTM3U", "#EXT-X-VERSION:4", f"#EXT-X-TARGETDURATION:{self.target_duration}"]
        for index, segment in enumerate(self.segments):
            offset = "@0" if index == 0 else ""
            lines += [
                f"#EXTINF:{self._duration(index):.3f},",
                f"#EXT-X-BYTERANGE:{len(segment)}{offset}",
                "all.ts",
            ]
        lines += ["#EXT-X-GAP", f"#EXTINF:{self.segment_s:.3f},", "seg/0.ts", "#EXT-X-ENDLIST"]
        return "\n".join(lines) + "\n"

    def _duration(self, index: int) -> float:
        return min(self.segment_frames, len(self.frames) - index * self.segment_frames) / self.fps

    # Serving -------------------------------------------------------------------------------

    def _handler(self) -> type[BaseHTTPRequestHandler]:
        return _handler(self)


def _handler(owner: HlsServer) -> type[BaseHTTPRequestHandler]:
    class Handler(BaseHTTPRequestHandler):
        protocol_version = "HTTP/1.1"

        def log_message(self, format: str, *args: object) -> None:  # quiet
            pass

        def _send(self, body: bytes, content_type: str, status: int = 200) -> None:
            self.send_response(status)
            self.send_header("Content-Type", content_type)
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "no-cache")
            self.end_headers()
            self.wfile.write(body)

        def _ranged(self, body: bytes, content_type: str) -> None:
            """`body`, or the part a `Range: bytes=A-B` header asks for (206)."""
            asked = self.headers.get("Range", "")
            if not asked.startswith("bytes="):
                return self._send(body, content_type)
            first, _, last = asked.removeprefix("bytes=").partition("-")
            start, stop = int(first), min(int(last), len(body) - 1)
            with owner._lock:
                owner.ranges.append((start, stop))
            part = body[start : stop + 1]
            self.send_response(206)
            self.send_header("Content-Type", content_type)
            self.send_header("Content-Range", f"bytes {start}-{stop}/{len(body)}")
            self.send_header("Content-Length", str(len(part)))
            self.end_headers()
            self.wfile.write(part)

        def do_GET(self) -> None:
            parts = urlsplit(self.path)
            path, query = parts.path, parse_qs(parts.query)
            to = query.get("to", [""])[0]
            name = path.removeprefix("/hls/")
            if name == "live.m3u8":
                self._send(owner.live_playlist().encode(), PLAYLIST_TYPE)
            elif name == "vod.m3u8":
                self._send(owner.vod_playlist().encode(), PLAYLIST_TYPE)
            elif name == "playlist.txt":  # a server that does not know the HLS type
                self._send(owner.vod_playlist().encode(), "text/plain; charset=utf-8")
            elif name == "not-a-playlist":
                self._send(b"<html>no</html>", "text/html")
            elif name == "ranges.m3u8":
                self._send(owner.ranges_playlist().encode(), PLAYLIST_TYPE)
            elif name == "all.ts":
                self._ranged(b"".join(owner.segments), "video/mp2t")
            elif name == "fmp4.m3u8":
                self._send(owner.vod_playlist(fmp4=True).encode(), PLAYLIST_TYPE)
            elif name == "elsewhere.m3u8":
                self._send(owner.vod_playlist(f"{to}/hls/seg/").encode(), PLAYLIST_TYPE)
            elif name == "elsewhere-master.m3u8":
                body = f"#EXTM3U\n#EXT-X-STREAM-INF:BANDWIDTH=1\n{to}/hls/vod.m3u8\n"
                self._send(body.encode(), PLAYLIST_TYPE)
            elif name == "redirected.m3u8":
                base = f"redirect?to={to}/hls/seg/"
                self._send(owner.vod_playlist(base).encode(), PLAYLIST_TYPE)
            elif name == "master.m3u8":
                body = "\n".join(
                    [
                        "#EXTM3U",
                        '#EXT-X-STREAM-INF:BANDWIDTH=64000,CODECS="mp4a.40.2"',
                        "audio.m3u8",
                        '#EXT-X-STREAM-INF:BANDWIDTH=300000,RESOLUTION=320x240,CODECS="avc1.42c00d"',
                        "low/missing.m3u8",
                        '#EXT-X-STREAM-INF:BANDWIDTH=1200000,RESOLUTION=640x480,CODECS="avc1.42c01e"',
                        "vod.m3u8",
                        "#EXT-X-STREAM-INF:BANDWIDTH=6000000,RESOLUTION=1920x1080",
                        "high/missing.m3u8",
                    ]
                )
                self._send(body.encode() + b"\n", PLAYLIST_TYPE)
            elif name.startswith("seg/") and name.endswith(".ts"):
                number = name[4:-3]
                if not number.isdigit():
                    return self.send_error(404)
                with owner._lock:
                    owner.fetched.append(int(number))
                self._send(owner.segments[int(number) % len(owner.segments)], "video/mp2t")
            elif name == "init.mp4":
                self._send(owner.init, "video/mp4")
            elif name.startswith("frag/") and name.endswith(".m4s"):
                index = int(name[5:-4])
                self._send(owner.fragments[index], "video/iso.segment")
            elif name.startswith("redirect"):
                self.send_response(302)
                self.send_header("Location", to)
                self.send_header("Content-Length", "0")
                self.end_headers()
            else:
                self.send_error(404)

    return Handler


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("clip", type=Path)
    parser.add_argument("--port", type=int, default=8091)
    args = parser.parse_args()
    server = HlsServer(args.clip, port=args.port).start()
    print(f"{server.url('live.m3u8')}  {server.url('vod.m3u8')}  {server.url('master.m3u8')}")
    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        server.stop()


if __name__ == "__main__":
    main()
