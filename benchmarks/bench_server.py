"""Benchmarks of the tracking server, run against real `psotrack serve` processes.

    python benchmarks/bench_server.py [--seconds 5] [--upload-mb 100]

Prints a table:
1. requests per second of GET /api/jobs/{id} while two jobs run (one client, then four);
2. time from upload to `done` for the default sample, against `psotrack track` on the
   same clip (the server's overhead as a ratio);
3. peak RSS of the server process while a large upload streams in: a real MJPG video of
   about --upload-mb MB (streamed, then decoded in full to check it), and the same number
   of bytes of junk named .mp4 (streamed, then refused with 415).
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import httpx

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO), str(REPO / "tests")]  # run from a checkout; tests/support.py
SAMPLE = REPO / "samples" / "three_movers" / "video.mp4"

from support import free_port, serve, stop, wait_ready  # noqa: E402


class Server:
    """`psotrack serve --no-demo *extra` on a free port (support.serve), answering."""

    def __init__(self, data_dir: Path, *extra: str) -> None:
        self.port = free_port()
        self.base = f"http://127.0.0.1:{self.port}"
        self.process = serve(
            data_dir,
            self.port,
            "--no-demo",
            *extra,
            viewer_port=False,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        wait_ready(self.process, self.base)

    def rss_kib(self, field: str = "VmRSS") -> int:
        for line in Path(f"/proc/{self.process.pid}/status").read_text().splitlines():
            if line.startswith(field + ":"):
                return int(line.split()[1])
        return 0

    def stop(self) -> None:
        stop(self.process, 30, check=False)


def wait_done(client: httpx.Client, job_id: str) -> dict:
    while True:
        job = client.get(f"/api/jobs/{job_id}").json()
        if job["status"] in ("done", "failed", "cancelled"):
            return job
        time.sleep(0.02)


def bench_polling(server: Server, seconds: float) -> list[tuple[str, str]]:
    rows = []
    with httpx.Client(base_url=server.base, timeout=30) as client:
        idle = client.post("/api/jobs", json={"sample": "three_movers", "pace_fps": 1}).json()[
            "job_id"
        ]
        counted, stop_at = 0, time.monotonic() + seconds
        while time.monotonic() < stop_at:
            client.get(f"/api/jobs/{idle}").raise_for_status()
            counted += 1
        rows.append(
            (
                "GET /api/jobs/{id}, idle server (1 job at 1 fps), 1 client",
                f"{counted / seconds:.0f} req/s",
            )
        )
        client.delete(f"/api/jobs/{idle}")
        jobs = [
            client.post("/api/jobs", json={"sample": "three_movers", "loop": True}).json()["job_id"]
            for _ in range(2)
        ]
        while any(client.get(f"/api/jobs/{j}").json()["status"] != "running" for j in jobs):
            time.sleep(0.05)
        for threads in (1, 4):
            counts = [0] * threads
            stop_at = time.monotonic() + seconds

            def hammer(slot: int, counts: list[int], stop_at: float) -> None:
                with httpx.Client(base_url=server.base, timeout=30) as own:
                    while time.monotonic() < stop_at:
                        own.get(f"/api/jobs/{jobs[slot % 2]}").raise_for_status()
                        counts[slot] += 1

            workers = [
                threading.Thread(target=hammer, args=(i, counts, stop_at)) for i in range(threads)
            ]
            started = time.monotonic()
            for w in workers:
                w.start()
            for w in workers:
                w.join()
            rate = sum(counts) / (time.monotonic() - started)
            rows.append(
                (f"GET /api/jobs/{{id}} while 2 jobs run, {threads} client(s)", f"{rate:.0f} req/s")
            )
        fps = [client.get(f"/api/jobs/{j}").json()["fps"] for j in jobs]
        rows.append(("  the two jobs' rate meanwhile", " / ".join(f"{f:.1f} fps" for f in fps)))
        for j in jobs:
            client.delete(f"/api/jobs/{j}")
    return rows


def run_cli(work: Path) -> tuple[float, float]:
    """`psotrack track` on the sample: (process wall time, its own run time without start-up)."""
    started = time.monotonic()
    cli = subprocess.run(
        [
            sys.executable,
            "-m",
            "server.cli",
            "track",
            str(SAMPLE),
            "--quiet",
            "--json",
            str(work / "cli.json"),
        ],
        cwd=REPO,
        check=True,
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(REPO)},
    )
    wall_s = time.monotonic() - started
    # "video.mp4: 150 frames, 4 tracks, 34.5 frames per second (...)": decode + track.
    found = re.search(
        r"(\d+) frames, \d+ tracks, ([\d.]+) frames per second", cli.stdout + cli.stderr
    )
    return wall_s, int(found.group(1)) / float(found.group(2)) if found else float("nan")


def run_server_job(server: Server) -> tuple[float, float, float]:
    """Upload the sample and track it: (upload -> done, upload + decode check, tracker alone)."""
    with httpx.Client(base_url=server.base, timeout=60) as client:
        started = time.monotonic()
        with open(SAMPLE, "rb") as handle:
            video = client.post(
                "/api/videos", files={"file": ("video.mp4", handle, "video/mp4")}
            ).json()
        uploaded_s = time.monotonic() - started
        job = client.post("/api/jobs", json={"video_id": video["video_id"]}).json()
        wait_done(client, job["job_id"])
        total_s = time.monotonic() - started
        doc = client.get(f"/api/jobs/{job['job_id']}/results").json()
    return total_s, uploaded_s, doc["timing"]["ms_per_frame"] * len(doc["frames"]) / 1000


def bench_overhead(server: Server, work: Path, repeats: int) -> list[tuple[str, str]]:
    # Alternate the two and keep the fastest of each: the box may be shared, and the
    # fastest run is the one least disturbed by others.
    cli_runs, server_runs = [], []
    for _ in range(repeats):
        cli_runs.append(run_cli(work))
        server_runs.append(run_server_job(server))
    cli_s, cli_run_s = min(r[0] for r in cli_runs), min(r[1] for r in cli_runs)
    server_s, uploaded_s, tracker_s = min(server_runs)
    return [
        (f"psotrack track three_movers: process wall time (best of {repeats})", f"{cli_s:.2f} s"),
        ("  its own run (frames / its reported fps), no start-up", f"{cli_run_s:.2f} s"),
        (
            f"server: upload -> done (best of {repeats}; upload + decode check)",
            f"{server_s:.2f} s ({uploaded_s:.2f} s)",
        ),
        ("  tracker alone inside that server job", f"{tracker_s:.2f} s"),
        ("ratio server upload->done / CLI process wall", f"{server_s / cli_s:.2f}"),
        ("ratio server upload->done / CLI run (the overhead)", f"{server_s / cli_run_s:.2f}"),
    ]


def make_big_video(path: Path, target_bytes: int) -> Path:
    """A valid MJPG .avi of about `target_bytes`: noisy 640x480 frames at JPEG quality 95."""
    import cv2
    import numpy as np

    rng = np.random.default_rng(0)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"MJPG"), 25.0, (640, 480))
    writer.set(cv2.VIDEOWRITER_PROP_QUALITY, 95)
    frames = [rng.integers(0, 256, (480, 640, 3), dtype=np.uint8) for _ in range(8)]
    count = 0
    while True:
        writer.write(frames[count % len(frames)])
        count += 1
        if count % 25 == 0 and path.stat().st_size >= target_bytes:
            break
    writer.release()
    return path


def bench_upload_rss(data_dir: Path, work: Path, upload_mb: float) -> list[tuple[str, str]]:
    rows = []
    target = int(upload_mb * 1024 * 1024)
    video = make_big_video(work / "big.avi", target)
    junk = work / "junk.mp4"
    with open(junk, "wb") as handle:
        block = os.urandom(1024 * 1024)
        for _ in range(max(1, target // len(block))):
            handle.write(block)
    for label, path, expected in (("valid MJPG video", video, 201), ("junk named .mp4", junk, 415)):
        server = Server(data_dir / label.split()[0], "--max-upload-mb", str(upload_mb * 2))
        try:
            with httpx.Client(base_url=server.base, timeout=600) as client:
                client.get("/api/videos")  # warm up the import paths
                base_rss = server.rss_kib()
                peak = [base_rss]
                done = threading.Event()

                def sample(server: Server, peak: list[int], done: threading.Event) -> None:
                    while not done.is_set():
                        peak[0] = max(peak[0], server.rss_kib())
                        time.sleep(0.005)

                sampler = threading.Thread(target=sample, args=(server, peak, done))
                sampler.start()
                started = time.monotonic()
                with open(path, "rb") as handle:
                    response = client.post(
                        "/api/videos", files={"file": (path.name, handle, "video/mp4")}
                    )
                elapsed = time.monotonic() - started
                done.set()
                sampler.join()
                assert response.status_code == expected, response.text
                size_mb = path.stat().st_size / 2**20
                rows.append(
                    (
                        f"upload {size_mb:.0f} MB {label} -> {response.status_code}",
                        f"RSS {base_rss / 1024:.0f} MB before, peak {peak[0] / 1024:.0f} MB "
                        f"(+{(peak[0] - base_rss) / 1024:.0f} MB), {elapsed:.1f} s",
                    )
                )
        finally:
            server.stop()
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="length of each polling run")
    parser.add_argument("--upload-mb", type=float, default=100.0)
    parser.add_argument("--repeats", type=int, default=3, help="runs of the overhead comparison")
    args = parser.parse_args()
    rows: list[tuple[str, str]] = [("cpus", str(os.cpu_count()))]
    with tempfile.TemporaryDirectory(prefix="psotrack-bench-") as tmp:
        work = Path(tmp)
        server = Server(work / "data", "--workers", "2")
        try:
            rows += bench_polling(server, args.seconds)
            rows += bench_overhead(server, work, args.repeats)
        finally:
            server.stop()
        rows += bench_upload_rss(work / "rss", work, args.upload_mb)
    width = max(len(name) for name, _ in rows)
    print(f"{'measure'.ljust(width)} | value")
    print(f"{'-' * width}-|------")
    for name, value in rows:
        print(f"{name.ljust(width)} | {value}")


if __name__ == "__main__":
    main()
