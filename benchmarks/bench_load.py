"""Load test of a real `psotrack serve` process (README.md#operations-and-security), loopback only,
bounded in count and time.

    python benchmarks/bench_load.py [--uploads 20] [--clip-mb 20] [--jobs 4] [--timeout-s 240]

What it does, all against 127.0.0.1:
1. generates an MJPG clip of about --clip-mb MB (noisy frames at high JPEG quality);
2. starts `psotrack serve` on a free port with a temp data folder and --workers = --jobs;
3. starts --jobs jobs on the default sample, and a client that polls one job's status
   (GET /api/jobs/{id}) back to back, timing each request;
4. sends --uploads uploads of the clip at once (one thread each). An upload answered 429/503
   must carry Retry-After; it is retried after that many seconds (at most --attempts times);
5. samples the server's RSS every 50 ms.

Then checks: every upload ended 201 or a clean 429/503 with Retry-After, every job ended
in a terminal state, every stored upload decodes to the frame count the server reported.
Prints a table; exits 1 if a check failed.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import httpx
import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO), str(REPO / "tests")]  # run from a checkout; tests/support.py

from support import free_port, percentile, serve, stop, wait_ready  # noqa: E402

from core.frames import count_frames, open_frames  # noqa: E402

TERMINAL = ("done", "failed", "cancelled")


def make_clip(
    path: Path, target_mb: float, *, width: int = 640, height: int = 480, fps: float = 25.0
) -> int:
    """An MJPG .avi of about `target_mb` MB: a moving box over per-frame noise. Returns frames."""
    rng = np.random.default_rng(0)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"MJPG"), fps, (width, height))
    if not writer.isOpened():
        raise RuntimeError("OpenCV cannot write MJPG here")
    writer.set(cv2.VIDEOWRITER_PROP_QUALITY, 100)
    background = rng.integers(0, 256, (height, width, 3), dtype=np.uint8)
    frames = 0
    try:
        while True:
            frame = background.copy()
            noise = rng.integers(0, 64, (height, width, 3), dtype=np.uint8)
            cv2.add(frame, noise, frame)
            x = 40 + (frames * 4) % (width - 120)
            cv2.rectangle(frame, (x, 180), (x + 60, 260), (0, 0, 255), -1)
            writer.write(frame)
            frames += 1
            if frames % 10 == 0 and path.stat().st_size >= target_mb * 1e6:
                break
            if frames >= 5000:
                break
    finally:
        writer.release()
    return frames


class Server:
    """`psotrack serve --no-demo *extra` on a free port (support.serve), answering."""

    def __init__(self, data_dir: Path, *extra: str) -> None:
        self.port = free_port()
        self.base = f"http://127.0.0.1:{self.port}"
        self.data_dir = data_dir
        self.process = serve(
            data_dir, self.port, "--no-demo", *extra, viewer_port=False, stdout=subprocess.DEVNULL
        )
        wait_ready(self.process, self.base)

    def rss_mib(self) -> float:
        for line in Path(f"/proc/{self.process.pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
        return 0.0

    def stop(self) -> str:
        return stop(self.process, 30, check=False)[1] or ""


@dataclass
class UploadOutcome:
    statuses: list[int] = field(default_factory=list)  # one per attempt
    retry_after: list[str | None] = field(default_factory=list)
    seconds: float = 0.0
    video: dict | None = None
    error: str | None = None


def upload(base: str, clip: Path, attempts: int, deadline: float) -> UploadOutcome:
    outcome = UploadOutcome()
    started = time.monotonic()
    with httpx.Client(base_url=base, timeout=120) as client:
        for _ in range(attempts):
            try:
                with open(clip, "rb") as handle:
                    response = client.post(
                        "/api/videos", files={"file": (clip.name, handle, "video/x-msvideo")}
                    )
            except httpx.HTTPError as error:
                outcome.error = f"{type(error).__name__}: {error}"
                break
            outcome.statuses.append(response.status_code)
            outcome.retry_after.append(response.headers.get("retry-after"))
            if response.status_code == 201:
                outcome.video = response.json()
                break
            if response.status_code not in (429, 503) or not response.headers.get("retry-after"):
                outcome.error = f"{response.status_code}: {response.text[:200]}"
                break
            wait = float(response.headers["retry-after"])
            if time.monotonic() + wait > deadline:
                break
            time.sleep(wait)
    outcome.seconds = time.monotonic() - started
    return outcome


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--uploads", type=int, default=20)
    parser.add_argument("--clip-mb", type=float, default=20.0)
    parser.add_argument("--jobs", type=int, default=4)
    parser.add_argument(
        "--attempts", type=int, default=10, help="tries per upload (429/503 are retried)"
    )
    parser.add_argument(
        "--timeout-s", type=float, default=240.0, help="the whole run is cut off after this"
    )
    args = parser.parse_args()
    if not (1 <= args.uploads <= 100 and 0 < args.clip_mb <= 200 and 1 <= args.jobs <= 16):
        parser.error("bounded: --uploads 1..100, --clip-mb up to 200, --jobs 1..16")

    failures: list[str] = []
    with tempfile.TemporaryDirectory(prefix="psotrack-load-") as tmp:
        tmp_path = Path(tmp)
        clip = tmp_path / "load.avi"
        t0 = time.monotonic()
        clip_frames = make_clip(clip, args.clip_mb)
        clip_mb = clip.stat().st_size / 1e6
        print(
            f"clip: {clip_mb:.1f} MB, {clip_frames} frames 640x480 MJPG "
            f"({time.monotonic() - t0:.1f} s to write)"
        )

        server = Server(tmp_path / "data", "--workers", str(args.jobs))
        deadline = time.monotonic() + args.timeout_s
        stop = threading.Event()
        rss: list[float] = []
        latencies_ms: list[float] = []
        poll_errors: list[str] = []

        def sample_rss() -> None:
            while not stop.is_set():
                try:
                    rss.append(server.rss_mib())
                except OSError:
                    return
                stop.wait(0.05)

        rss_thread = threading.Thread(target=sample_rss, daemon=True)
        rss_thread.start()
        time.sleep(0.3)
        idle_rss = max(rss) if rss else server.rss_mib()
        try:
            with httpx.Client(base_url=server.base, timeout=30) as client:
                jobs = []
                for _ in range(args.jobs):
                    response = client.post("/api/jobs", json={"sample": "three_movers"})
                    if response.status_code != 201:
                        failures.append(f"job start: {response.status_code} {response.text[:200]}")
                        continue
                    jobs.append(response.json()["job_id"])

                def poll() -> None:
                    target = jobs[0] if jobs else "none"
                    with httpx.Client(base_url=server.base, timeout=30) as poller:
                        while not stop.is_set():
                            started = time.perf_counter()
                            try:
                                response = poller.get(f"/api/jobs/{target}")
                            except httpx.HTTPError as error:
                                poll_errors.append(type(error).__name__)
                                continue
                            latencies_ms.append(1000 * (time.perf_counter() - started))
                            if response.status_code != 200:
                                poll_errors.append(str(response.status_code))

                poller_thread = threading.Thread(target=poll, daemon=True)
                poller_thread.start()

                t_up = time.monotonic()
                with ThreadPoolExecutor(max_workers=args.uploads) as pool:
                    outcomes = list(
                        pool.map(
                            lambda _: upload(server.base, clip, args.attempts, deadline),
                            range(args.uploads),
                        )
                    )
                upload_wall = time.monotonic() - t_up

                job_states = {}
                for job_id in jobs:
                    while True:
                        job = client.get(f"/api/jobs/{job_id}").json()
                        if job["status"] in TERMINAL or time.monotonic() > deadline:
                            job_states[job_id] = job["status"]
                            break
                        time.sleep(0.2)
                stop.set()
                poller_thread.join(10)

                # Every stored upload decodes to the frames the server reported.
                listed = [v for v in client.get("/api/videos").json() if not v.get("sample")]
                videos_dir = server.data_dir / "videos"
                undecodable = []
                for video in listed:
                    files = list(videos_dir.glob(f"{video['video_id']}.*"))
                    decoded = count_frames(open_frames(files[0])) if len(files) == 1 else -1
                    if decoded != video["frames"] or decoded != clip_frames:
                        undecodable.append((video["video_id"], decoded, video["frames"]))
                leftovers = [p.name for p in videos_dir.iterdir() if p.suffix == ".part"]
        finally:
            stop.set()
            err = server.stop()
            rss_thread.join(5)

    accepted = [o for o in outcomes if o.video is not None]
    refused_clean = sum(
        1
        for o in outcomes
        for s, r in zip(o.statuses, o.retry_after, strict=True)
        if s in (429, 503) and r
    )
    first_refused = sum(1 for o in outcomes if o.statuses and o.statuses[0] in (429, 503))
    bad = [o for o in outcomes if o.error is not None]
    unfinished = [o for o in outcomes if o.video is None and o.error is None]
    for outcome in bad:
        failures.append(f"upload: {outcome.error}")
    if unfinished:
        failures.append(
            f"{len(unfinished)} upload(s) still refused when their attempts or time ran out"
        )
    non_terminal = {j: s for j, s in job_states.items() if s not in TERMINAL}
    if non_terminal or len(job_states) != args.jobs:
        failures.append(f"jobs not terminal: {non_terminal or 'missing'}")
    if undecodable:
        failures.append(f"stored videos that do not decode to their frame count: {undecodable}")
    if len(listed) != len(accepted):
        failures.append(f"{len(listed)} uploads listed, {len(accepted)} accepted")
    if leftovers:
        failures.append(f"partial files left: {leftovers}")
    if poll_errors:
        failures.append(f"status polls failed: {sorted(set(poll_errors))} x{len(poll_errors)}")
    if "Traceback" in err:
        failures.append("the server logged a traceback")

    upload_s = [o.seconds for o in accepted]
    rows = [
        ("uploads sent at once", f"{args.uploads} x {clip_mb:.1f} MB"),
        ("uploads accepted (201)", f"{len(accepted)} / {args.uploads}"),
        (
            "first attempts refused 429/503",
            f"{first_refused} (all with Retry-After: {refused_clean} refusals in all)",
        ),
        ("attempts per upload (max)", str(max((len(o.statuses) for o in outcomes), default=0))),
        ("uploads with a transport error / other status", str(len(bad))),
        (
            "upload time, accepted (median / max)",
            f"{statistics.median(upload_s):.2f} s / {max(upload_s):.2f} s" if upload_s else "-",
        ),
        ("all uploads done in", f"{upload_wall:.1f} s"),
        ("jobs (final states)", ", ".join(f"{s}" for s in job_states.values()) or "-"),
        (
            "stored uploads decoding to their frames",
            f"{len(listed) - len(undecodable)} / {len(listed)}",
        ),
        ("status polls", f"{len(latencies_ms)} ({len(poll_errors)} failed)"),
        (
            "status latency p50 / p99 / max",
            f"{percentile(latencies_ms, 50):.1f} / {percentile(latencies_ms, 99):.1f} / "
            f"{max(latencies_ms, default=float('nan')):.1f} ms",
        ),
        (
            "server RSS idle / peak",
            f"{idle_rss:.0f} / {max(rss, default=0):.0f} MiB"
            " (the server process only; jobs ran in children)",
        ),
    ]
    width = max(len(name) for name, _ in rows)
    print(f"\n| {'measure'.ljust(width)} | value |\n| {'-' * width} | --- |")
    for name, value in rows:
        print(f"| {name.ljust(width)} | {value} |")
    if failures:
        print("\nFAILED:\n  " + "\n  ".join(failures))
        return 1
    print("\nall checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
