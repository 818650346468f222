"""A tiny HTTP MJPEG camera for the stream tests and the benchmark: serves a clip's frames
as multipart/x-mixed-replace JPEG parts, looping, at the clip's frame rate times `speed`.

    python tests/mjpeg_server.py samples/three_movers/video.mp4 --port 8090 --speed 10

Paths: `/stream.mjpg` (parts with Content-Length), `/stream-nolength.mjpg` (without, as some
cameras send), `/redirect?to=URL` (a 302 to URL), `/not-a-stream` (text/plain), `/stats`
(accepts and frames sent, as JSON). `accepts` counts accepted TCP connections and
`host_headers` the requests' Host headers; `stop()` closes the listening socket and every
open connection (a camera that goes away), `start()` again listens on the same port.
"""

from __future__ import annotations

import argparse
import json
import time
from http.server import BaseHTTPRequestHandler
from pathlib import Path
from urllib.parse import parse_qs, urlsplit

import cv2
from counting_server import CountingServer

BOUNDARY = "psotrackframe"


def encode_clip(path: Path, *, quality: int = 85) -> tuple[list[bytes], float]:
    """The clip's frames as JPEG bytes, and its frame rate."""
    capture = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    fps = float(capture.get(cv2.CAP_PROP_FPS) or 25.0)
    frames = []
    while True:
        ok, frame = capture.read()
        if not ok:
            break
        frames.append(cv2.imencode(".jpg", frame, [cv2.IMWRITE_JPEG_QUALITY, quality])[1].tobytes())
    capture.release()
    if not frames:
        raise ValueError(f"{path}: no frame decoded")
    return frames, fps if 0 < fps < 1000 else 25.0


class MjpegServer(CountingServer):
    """An MJPEG camera on 127.0.0.1 (see the module's docstring)."""

    def __init__(
        self,
        clip: Path,
        *,
        port: int = 0,
        speed: float = 1.0,
        fps: float | None = None,
        host: str = "127.0.0.1",
    ) -> None:
        self.jpegs, clip_fps = encode_clip(clip)
        self.fps = fps or clip_fps
        self.speed = speed
        super().__init__(host=host, port=port)
        self.frames_sent = 0
        self.host_headers: list[str] = []  # the Host header of every request

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}/stream.mjpg"

    def _handler(self) -> type[BaseHTTPRequestHandler]:
        return _handler(self)


def _handler(owner: MjpegServer) -> type[BaseHTTPRequestHandler]:
    class Handler(BaseHTTPRequestHandler):
        protocol_version = "HTTP/1.1"

        def log_message(self, format: str, *args: object) -> None:  # quiet
            pass

        def do_GET(self) -> None:
            with owner._lock:
                owner.host_headers.append(self.headers.get("Host", ""))
            parts = urlsplit(self.path)
            if parts.path in ("/stream.mjpg", "/stream-nolength.mjpg"):
                self._stream(with_length=parts.path == "/stream.mjpg")
            elif parts.path == "/redirect":
                target = parse_qs(parts.query).get("to", ["/stream.mjpg"])[0]
                self.send_response(302)
                self.send_header("Location", target)
                self.send_header("Content-Length", "0")
                self.end_headers()
            elif parts.path == "/stats":
                with owner._lock:
                    stats = {"accepts": owner.accepts, "frames_sent": owner.frames_sent}
                body = json.dumps(stats).encode()
                self.send_response(200)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)
            elif parts.path == "/not-a-stream":
                body = b"hello\n"
                self.send_response(200)
                self.send_header("Content-Type", "text/plain")
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)
            else:
                self.send_error(404)

        def _stream(self, *, with_length: bool) -> None:
            self.send_response(200)
            self.send_header("Content-Type", f"multipart/x-mixed-replace; boundary={BOUNDARY}")
            self.send_header("Cache-Control", "no-cache")
            self.send_header("Connection", "close")
            self.end_headers()
            period = 1.0 / (owner.fps * owner.speed)
            due = time.monotonic()
            index = 0
            try:
                while True:
                    jpeg = owner.jpegs[index % len(owner.jpegs)]
                    head = f"--{BOUNDARY}\r\nContent-Type: image/jpeg\r\n"
                    if with_length:
                        head += f"Content-Length: {len(jpeg)}\r\n"
                    self.wfile.write(head.encode() + b"\r\n" + jpeg + b"\r\n")
                    with owner._lock:
                        owner.frames_sent += 1
                    index += 1
                    due += period
                    delay = due - time.monotonic()
                    if delay > 0:
                        time.sleep(delay)
                    else:
                        due = time.monotonic()  # behind (a slow reader): do not burst
            except OSError:  # the client went away, or stop() cut the connection
                return

    return Handler


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("clip", type=Path)
    parser.add_argument("--port", type=int, default=8090)
    parser.add_argument("--speed", type=float, default=1.0, help="fast-forward factor")
    args = parser.parse_args()
    server = MjpegServer(args.clip, port=args.port, speed=args.speed).start()
    print(f"serving {args.clip} at {server.url} ({server.fps:g} fps x {args.speed:g})", flush=True)
    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        server.stop()


if __name__ == "__main__":
    main()
