"""Memory and pacing of a live stream job over a long run: the MJPEG camera fixture
(tests/mjpeg_server.py) serves a sample clip fast-forwarded, the tracker follows it into the
rolling results window, the camera is cut and restarted half way, and the table shows RSS
growth, frames dropped for pacing, reconnects and gaps.

    python benchmarks/bench_stream.py                       # 10 minutes of stream time, 10x
    python benchmarks/bench_stream.py --minutes 60 --speed 20
    python benchmarks/bench_stream.py --server              # the same through psotrack serve

Without `--server` the job runs in this process (core/live.py over core/streams.py); with
it, a `psotrack serve --allow-stream-hosts 127.0.0.1` is started, the stream is posted to
`POST /api/streams`, followed with `GET /api/jobs/{id}/results?since=N`, and the server's
RSS is sampled.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import psutil

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO), str(REPO / "tests")]

from core.live import track_stream  # noqa: E402
from core.params import make_params  # noqa: E402
from core.rolling import DEFAULT_CHUNK_FRAMES, RollingResults  # noqa: E402
from core.streams import LiveSource, StreamOptions  # noqa: E402

MB = 1024 * 1024


class CameraProcess:
    """tests/mjpeg_server.py in a process of its own (so that it does not share this one's
    interpreter lock with the tracker), killed and restarted on the same port."""

    def __init__(self, clip: Path, speed: float, port: int) -> None:
        self.clip, self.speed, self.port = clip, speed, port
        self.fps = 25.0
        self.accepts = 0  # over every process, /stats requests not counted
        self._process: subprocess.Popen | None = None

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}/stream.mjpg"

    def start(self) -> None:
        import httpx

        self._process = subprocess.Popen(
            [
                sys.executable,
                str(REPO / "tests/mjpeg_server.py"),
                str(self.clip),
                "--port",
                str(self.port),
                "--speed",
                str(self.speed),
            ],
            stdout=subprocess.PIPE,
            text=True,
        )
        assert self._process.stdout is not None
        line = self._process.stdout.readline()  # "serving ... (25 fps x 10)"
        self.fps = float(line.rsplit("(", 1)[1].split()[0])
        self._stats_url = f"http://127.0.0.1:{self.port}/stats"
        httpx.get(self._stats_url, timeout=5)

    def kill(self) -> None:
        import httpx

        stats = httpx.get(self._stats_url, timeout=5).json()
        self.accepts += stats["accepts"] - 2  # its own /stats requests
        if self._process is not None:
            self._process.kill()
            self._process.wait()
            self._process = None

    def __enter__(self) -> CameraProcess:
        self.start()
        return self

    def __exit__(self, *_: object) -> None:
        if self._process is not None:
            self.kill()


def run_in_process(camera: CameraProcess, args: argparse.Namespace) -> dict[str, float]:
    process = psutil.Process()
    total_frames = int(args.minutes * 60 * camera.fps)
    options = StreamOptions(backoff_initial_s=0.2, backoff_max_s=2.0)
    source = LiveSource(camera.url, options=options).open()
    results = RollingResults(
        source.info.to_dict(), make_params({}), window_frames=args.window_frames
    )
    state = {"rss_start": 0.0, "rss_peak": 0.0, "last": 0}
    restart_at = total_frames // 2
    restarted = threading.Event()
    full = args.window_frames + DEFAULT_CHUNK_FRAMES  # the window is full from here on

    def stop() -> bool:
        last = results.window()[1] or 0
        if not state["rss_start"] and results.frames_done >= full:
            state["rss_start"] = process.memory_info().rss
        if last >= restart_at and not restarted.is_set():
            restarted.set()
            threading.Thread(target=cut_and_restart, args=(camera,), daemon=True).start()
        state["rss_peak"] = max(state["rss_peak"], process.memory_info().rss)
        return last >= total_frames

    started = time.monotonic()
    try:
        track_stream(source, make_params({}), results, should_stop=stop)
    finally:
        source.close()
    wall = time.monotonic() - started
    doc = results.document(since=10**12)
    stream = doc["stream"]
    return {
        "wall_s": wall,
        "last_frame": doc["window"]["last_frame"],
        "received": stream["received_frames"],
        "tracked": doc["frames_done"],
        "dropped": stream["dropped_frames"],
        "reconnects": stream["reconnects"],
        "gaps": doc["gaps_total"],
        "rss_start": state["rss_start"] / MB,
        "rss_end": process.memory_info().rss / MB,
        "rss_peak": state["rss_peak"] / MB,
        "ms_per_frame": doc["timing"]["ms_per_frame"],
    }


def run_on_server(camera: CameraProcess, args: argparse.Namespace) -> dict[str, float]:
    import httpx
    from support import free_port, serve, stop, wait_ready

    total_frames = int(args.minutes * 60 * camera.fps)
    restart_at = total_frames // 2
    port = free_port()
    with tempfile.TemporaryDirectory() as data:
        process = serve(
            Path(data),
            port,
            "--no-demo",
            "--allow-stream-hosts",
            "127.0.0.1",
            "--stream-window-frames",
            str(args.window_frames),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        base = f"http://127.0.0.1:{port}"
        try:
            wait_ready(process, base, 120)
            server = psutil.Process(process.pid)
            client = httpx.Client(base_url=base, timeout=30)
            job = client.post("/api/streams", json={"url": camera.url, "name": "bench"})
            job.raise_for_status()
            job_id = job.json()["job_id"]
            started = time.monotonic()
            since, rss_start, rss_peak, restarted = 0, 0.0, 0.0, False
            doc: dict = {}
            while since < total_frames:
                time.sleep(0.5)
                doc = client.get(f"/api/jobs/{job_id}/results", params={"since": since}).json()
                since = doc["next_since"]
                rss = server.memory_info().rss
                rss_peak = max(rss_peak, rss)
                if (
                    not rss_start
                    and doc["frames_done"] >= args.window_frames + DEFAULT_CHUNK_FRAMES
                ):
                    rss_start = rss
                if since >= restart_at and not restarted:
                    restarted = True
                    threading.Thread(target=cut_and_restart, args=(camera,), daemon=True).start()
            wall = time.monotonic() - started
            rss_end = server.memory_info().rss
            client.delete(f"/api/jobs/{job_id}")
        finally:
            stop(process, check=False)
    stream = doc["stream"]
    return {
        "wall_s": wall,
        "last_frame": doc["window"]["last_frame"],
        "received": stream["received_frames"],
        "tracked": doc["frames_done"],
        "dropped": stream["dropped_frames"],
        "reconnects": stream["reconnects"],
        "gaps": doc["gaps_total"],
        "rss_start": rss_start / MB,
        "rss_end": rss_end / MB,
        "rss_peak": rss_peak / MB,
        "ms_per_frame": doc["timing"]["ms_per_frame"],
    }


def cut_and_restart(camera: CameraProcess, away_s: float = 2.0) -> None:
    """The camera's process is killed and restarted on the same port `away_s` later."""
    camera.kill()
    time.sleep(away_s)
    camera.start()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clip", type=Path, default=REPO / "samples/three_movers/video.mp4")
    parser.add_argument("--minutes", type=float, default=10.0, help="stream time to run")
    parser.add_argument("--speed", type=float, default=10.0, help="fast-forward factor")
    parser.add_argument(
        "--window-frames",
        type=int,
        default=500,
        help="results window; RSS growth counts from when it is full (window + one chunk)",
    )
    parser.add_argument("--server", action="store_true", help="through psotrack serve")
    args = parser.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from support import free_port

    with CameraProcess(args.clip, args.speed, free_port()) as camera:
        row = run_on_server(camera, args) if args.server else run_in_process(camera, args)
    accepts = camera.accepts
    stream_s = row["last_frame"] / camera.fps
    growth = row["rss_end"] - row["rss_start"]
    print(
        f"\n{'in process' if not args.server else 'psotrack serve'}: {args.clip.name} at "
        f"{camera.fps:g} fps x {args.speed:g}, window {args.window_frames} frames, camera "
        "killed and restarted 2 s later half way\n"
    )
    print(
        "| stream time | wall time | frames sent | tracked | dropped | reconnects | gaps "
        "| accepts | ms/frame | RSS, window full | RSS end | peak | growth |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    print(
        f"| {stream_s / 60:.1f} min | {row['wall_s']:.0f} s | {row['received']:.0f} "
        f"| {row['tracked']:.0f} | {row['dropped']:.0f} | {row['reconnects']:.0f} "
        f"| {row['gaps']:.0f} | {accepts} | {row['ms_per_frame']:.1f} "
        f"| {row['rss_start']:.0f} MB | {row['rss_end']:.0f} MB | {row['rss_peak']:.0f} MB "
        f"| {growth:+.1f} MB |"
    )


if __name__ == "__main__":
    main()
