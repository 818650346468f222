"""Benchmark of the live viewer, in-process, on the 640x480 sample `three_movers`.

    python benchmarks/bench_viewer.py [--seconds 6] [--trials 15] [--soak 20] [--browser]

Prints a table:
1. frames per second the viewer delivers to one browser-less protocol client (image
   updates decoded from viser's websocket), per stream-rate setting, while a job tracks
   as fast as it can (pace 0) and at the clip's own 25 fps; with the job's own tracking
   rate next to it, and the same job without the viewer for comparison;
2. time from a slider change sent over the websocket (GuiUpdateMessage, as a browser
   sends it) to the first frame tracked with the new value, and to that frame being
   pushed to viser (p50 / p95 over --trials changes);
3. --soak SECONDS: a viewer fed the same tracked frames as fast as it takes them, with a
   protocol client connected: push rate, process RSS growth and the size of viser's replay
   buffer (flat memory needs fixed node names);
4. with --browser: image updates per second received by headless Chromium's websocket
   (delivered, not necessarily displayed: README.md#headless-chromium-and-viser).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO), str(REPO / "tests")]  # run from a checkout; tests/ for the helpers

from support import CHROMIUM_ARGS, percentile  # noqa: E402
from viser_client import ViserProtocolClient, decode_window  # noqa: E402

from core.params import make_params  # noqa: E402
from server.jobs import JobRunner  # noqa: E402
from server.library import Library  # noqa: E402
from server.settings import Settings  # noqa: E402
from server.store import Store  # noqa: E402
from server.viewer import Viewer  # noqa: E402

SAMPLE = "three_movers"


class Rig:
    def __init__(self, data_dir: Path, *, viewer: bool) -> None:
        self.settings = Settings(
            data_dir=data_dir, demo=False, viewer=viewer, viewer_port=0, workers=2
        )
        self.settings.data_dir.mkdir(parents=True, exist_ok=True)
        self.store = Store(self.settings.db_path, self.settings.results_dir)
        self.library = Library(self.settings, self.store)
        self.runner = JobRunner(self.settings, self.store, self.library)
        self.runner.start()
        self.viewer = Viewer(self.runner, self.library, port=0).start() if viewer else None

    def job(self, pace_fps: float) -> tuple[str, list[tuple[float, object]]]:
        entry = self.library.sample(SAMPLE)
        job = self.runner.submit(entry, make_params({}), pace_fps=pace_fps, loop=True)
        seen: list[tuple[float, object]] = []
        while self.runner.get(job.job_id).status != "running":
            time.sleep(0.01)
        self.runner.subscribe(job.job_id, lambda u, f: seen.append((time.monotonic(), u)))
        if self.viewer is not None:
            while self.viewer.current_job != job.job_id:
                time.sleep(0.01)
        return job.job_id, seen

    def close(self) -> None:
        if self.viewer is not None:
            self.viewer.stop()
        self.runner.shutdown(timeout_s=5)
        self.store.close()


def tracked_fps(seen: list, t0: float, t1: float) -> float:
    return sum(1 for t, _ in seen if t0 <= t < t1) / (t1 - t0)


def delivery(rig: Rig, pace: float, stream_fps: float, seconds: float) -> tuple[float, float]:
    job_id, seen = rig.job(pace)
    assert rig.viewer is not None
    rig.viewer.set_stream_fps(stream_fps)
    client = ViserProtocolClient(f"ws://127.0.0.1:{rig.viewer.port}/")
    client.replay_done.wait(10)
    time.sleep(1.0)
    t0 = time.monotonic()
    time.sleep(seconds)
    t1 = time.monotonic()
    delivered = client.images_since(t0) / (t1 - t0)
    tracked = tracked_fps(seen, t0, t1)
    client.close()
    rig.runner.cancel(job_id)
    return delivered, tracked


def latency(rig: Rig, pace: float, trials: int) -> tuple[list[float], list[float]]:
    job_id, seen = rig.job(pace)
    assert rig.viewer is not None
    rig.viewer.set_stream_fps(15)
    client = ViserProtocolClient(f"ws://127.0.0.1:{rig.viewer.port}/")
    client.replay_done.wait(10)
    client.wait_for_gui("shift_px")
    time.sleep(1.0)
    to_tracked, to_pushed = [], []
    for k in range(trials):
        value = 20.0 + k  # a new value every time
        start = len(seen)
        t0 = time.monotonic()
        client.set_value("shift_px", value)
        while True:
            hit = next(((t, u) for t, u in seen[start:] if u.params.shift_px == value), None)
            if hit is not None:
                break
            time.sleep(0.0005)
        to_tracked.append(hit[0] - t0)
        while not (
            rig.viewer.last_pushed is not None and rig.viewer.last_pushed.params.shift_px == value
        ):
            time.sleep(0.0005)
        to_pushed.append(time.monotonic() - t0)
        time.sleep(0.2)
    client.close()
    rig.runner.cancel(job_id)
    return to_tracked, to_pushed


def browser_delivery(rig: Rig, stream_fps: float, seconds: float) -> float:
    from playwright.sync_api import sync_playwright

    job_id, _ = rig.job(25.0)
    assert rig.viewer is not None
    rig.viewer.set_stream_fps(stream_fps)
    times: list[float] = []
    lock = threading.Lock()

    def on_frame(payload: bytes | str) -> None:
        if isinstance(payload, str):
            return
        for m in decode_window(payload):
            if m.get("name") == "/video/frame" and "_data" in m.get("updates", {}):
                with lock:
                    times.append(time.monotonic())

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path="/usr/bin/chromium", args=CHROMIUM_ARGS)
        page = browser.new_page(viewport={"width": 1280, "height": 720})
        page.on("websocket", lambda ws: ws.on("framereceived", on_frame))
        page.goto(rig.viewer.url)
        page.wait_for_timeout(4000)
        t0 = time.monotonic()
        page.wait_for_timeout(seconds * 1000)
        t1 = time.monotonic()
        browser.close()
    rig.runner.cancel(job_id)
    with lock:
        return sum(1 for t in times if t0 <= t < t1) / (t1 - t0)


def rss_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def soak(rig: Rig, seconds: float) -> str:
    from core import Tracker, open_frames

    assert rig.viewer is not None
    entry = rig.library.sample(SAMPLE)
    source = open_frames(entry.path)
    tracker = Tracker(make_params({}), frame_size=(entry.width, entry.height))
    frames = [(tracker.update(f), f) for f in source]
    rig.viewer.set_swarm3d_visible(True)
    rig.viewer.set_history_visible(True)
    client = ViserProtocolClient(f"ws://127.0.0.1:{rig.viewer.port}/")
    client.replay_done.wait(10)
    buffer = rig.viewer.server._websock_server._broadcast_buffer
    for update, frame in frames[:30]:
        rig.viewer.push(update, frame)
    rss0, buf0, pushes = rss_mb(), len(buffer.message_from_id), 0
    t0 = time.monotonic()
    while time.monotonic() - t0 < seconds:
        update, frame = frames[pushes % len(frames)]
        rig.viewer.push(update, frame)
        pushes += 1
    elapsed = time.monotonic() - t0
    delivered = client.images_since(t0) / elapsed
    client.close()
    return (
        f"{pushes / elapsed:.0f} pushes/s ({1000 * elapsed / pushes:.1f} ms each), "
        f"{delivered:.0f}/s delivered; RSS {rss0:.0f} -> {rss_mb():.0f} MB; "
        f"replay buffer {buf0} -> {len(buffer.message_from_id)} msgs"
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=6.0)
    parser.add_argument("--trials", type=int, default=15)
    parser.add_argument(
        "--soak", type=float, default=20.0, help="seconds of the push soak (0 = skip)"
    )
    parser.add_argument("--browser", action="store_true")
    args = parser.parse_args()
    rows: list[tuple[str, str]] = []
    with tempfile.TemporaryDirectory() as tmp:
        base = Rig(Path(tmp) / "noviewer", viewer=False)
        try:
            job_id, seen = base.job(0.0)
            time.sleep(1.0)
            t0 = time.monotonic()
            time.sleep(args.seconds)
            rows.append(
                (
                    "tracking alone, pace 0 (no viewer)",
                    f"{tracked_fps(seen, t0, time.monotonic()):.1f} fps tracked",
                )
            )
            base.runner.cancel(job_id)
        finally:
            base.close()
        rig = Rig(Path(tmp) / "viewer", viewer=True)
        try:
            for pace in (0.0, 25.0):
                for stream in (10.0, 15.0, 30.0):
                    delivered, tracked = delivery(rig, pace, stream, args.seconds)
                    rows.append(
                        (
                            f"pace {pace:g}, stream {stream:g} fps -> 1 protocol client",
                            f"{delivered:.1f} frames/s delivered, {tracked:.1f} fps tracked",
                        )
                    )
            for pace in (25.0, 0.0):
                tracked_s, pushed_s = latency(rig, pace, args.trials)
                rows.append(
                    (
                        f"slider -> first frame tracked with it, pace {pace:g}",
                        f"p50 {1000 * statistics.median(tracked_s):.0f} ms, "
                        f"p95 {1000 * percentile(tracked_s, 95):.0f} ms",
                    )
                )
                rows.append(
                    (
                        f"slider -> that frame pushed to viser, pace {pace:g}, stream 15",
                        f"p50 {1000 * statistics.median(pushed_s):.0f} ms, "
                        f"p95 {1000 * percentile(pushed_s, 95):.0f} ms",
                    )
                )
            if args.soak > 0:
                rows.append(
                    (
                        f"soak: {args.soak:g} s of pushes, all overlays + 3-D + history on",
                        soak(rig, args.soak),
                    )
                )
            if args.browser:
                for stream in (10.0, 15.0):
                    rows.append(
                        (
                            f"pace 25, stream {stream:g} fps -> headless Chromium",
                            f"{browser_delivery(rig, stream, args.seconds):.1f} frames/s received",
                        )
                    )
        finally:
            rig.close()
    width = max(len(r[0]) for r in rows)
    print(
        f"\nviewer benchmark: sample {SAMPLE} (640x480), {args.seconds:g} s windows, "
        f"{args.trials} slider trials"
    )
    print(f"{'measurement'.ljust(width)} | result")
    print(f"{'-' * width}-|-{'-' * 44}")
    for name, value in rows:
        print(f"{name.ljust(width)} | {value}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
