"""What reading a live source costs: the CPU of the stream reader per frame (fetching,
parsing, decoding to BGR) and the bytes per second on the wire, for the same clip served as
MJPEG (tests/mjpeg_server.py) and as HLS, MPEG-TS and fMP4 segments (tests/hls_server.py).

    python benchmarks/bench_hls.py                  # three_movers, 150 frames, 1 s segments
    python benchmarks/bench_hls.py --frames 100 --repeats 3

Each source is read by `LiveSource` to its end (the HLS ones are finished playlists, paced at
their timestamps like a live one; the MJPEG camera is cut after the same number of frames),
with nothing tracking. CPU is this process's (`time.process_time`): the fixture serving from
memory is included, and is small beside the decoding.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO), str(REPO / "tests")]

from hls_server import HlsServer  # noqa: E402
from mjpeg_server import MjpegServer  # noqa: E402

from core.streams import LiveSource, StreamOptions  # noqa: E402


def read(url: str, frames: int) -> tuple[float, int, float]:
    """(CPU ms per frame, frames read, wall seconds) for `frames` frames of `url`."""
    options = StreamOptions(buffer_frames=2)
    cpu, wall = time.process_time(), time.monotonic()
    count = 0
    with LiveSource(url, options=options) as source:
        for _ in source.frames():
            count += 1
            if count >= frames:
                break
    return 1000 * (time.process_time() - cpu) / max(count, 1), count, time.monotonic() - wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clip", type=Path, default=REPO / "samples/three_movers/video.mp4")
    parser.add_argument("--frames", type=int, default=150)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()

    hls = HlsServer(args.clip, max_frames=args.frames).start()
    mjpeg = MjpegServer(args.clip).start()
    seconds = len(hls.frames) / hls.fps
    sizes = {
        "MJPEG (JPEG q85, OpenCV decode)": sum(len(j) for j in mjpeg.jpegs[: len(hls.frames)]),
        "HLS MPEG-TS (x264 ultrafast, PyAV)": sum(len(s) for s in hls.segments),
        "HLS fMP4 (x264 ultrafast, PyAV)": len(hls.init) + sum(len(f) for f in hls.fragments),
    }
    urls = {
        "MJPEG (JPEG q85, OpenCV decode)": mjpeg.url,
        "HLS MPEG-TS (x264 ultrafast, PyAV)": hls.url("vod.m3u8"),
        "HLS fMP4 (x264 ultrafast, PyAV)": hls.url("fmp4.m3u8"),
    }
    rows = []
    try:
        for name, url in urls.items():
            runs = [read(url, len(hls.frames)) for _ in range(args.repeats)]
            ms = statistics.median(r[0] for r in runs)
            rows.append((name, runs[-1][1], runs[-1][2], ms, sizes[name] / seconds / 1e6 * 8))
    finally:
        hls.stop()
        mjpeg.stop()
    width, height = hls.frames[0].shape[1], hls.frames[0].shape[0]
    print(f"{args.clip.name}: {len(hls.frames)} frames {width}x{height} at {hls.fps} fps")
    print("| source | frames | wall s | reader CPU ms/frame | Mbit/s on the wire |")
    print("|---|---|---|---|---|")
    for name, count, wall, ms, mbits in rows:
        print(f"| {name} | {count} | {wall:.1f} | {ms:.2f} | {mbits:.1f} |")


if __name__ == "__main__":
    main()
