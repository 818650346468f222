"""Jobs through the REST API of a real `psotrack serve --workers 2` (each job in its own
process): two CPU-bound jobs submitted together against one after the other, and a server
job's whole time against `psotrack track` on the same clip.

    python benchmarks/bench_jobs.py [--frames 240] [--rounds 3]

The clip is generated (three movers, 640x480, default preset, no initial box: every mover
is detected and tracked). Rounds alternate the modes; the table gives each round and the
medians. On a shared machine the ratios within one run are what to read.

1. serial: job A submitted, waited for; then job B. together: A and B submitted at once.
   speed-up = serial time / together time (2.0 is perfect on 2 cores).
2. job whole time: POST /api/jobs -> `done` (the clip uploaded before), against the wall time
   of a `psotrack track CLIP` process (its start-up included).
The end of a job is read from `GET /api/events?job=ID`, not by polling: polling every 20 ms
cost the server a fifth of a core, which the two jobs then lacked.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench_server import REPO, Server  # noqa: E402

from core.synth import render_scene, three_movers_scene, write_video  # noqa: E402


def make_clip(path: Path, frames: int) -> Path:
    scene = render_scene(three_movers_scene(640, 480, frames), seed=7)
    return write_video(path, scene.frames, 25.0)


FINAL = ("done", "failed", "cancelled")


def wait_done(client: httpx.Client, job_id: str) -> dict:
    """The job's JSON once it has ended, from its server-sent `status` events (the stream
    opens with the job's status as it is, so a job that already ended answers at once)."""
    event = ""
    with client.stream("GET", f"/api/events?job={job_id}", timeout=None) as stream:
        for line in stream.iter_lines():
            if line.startswith("event:"):
                event = line.split(":", 1)[1].strip()
            elif line.startswith("data:") and event == "status":
                job = json.loads(line.split(":", 1)[1])
                if job["status"] in FINAL:
                    return dict(job)
    raise RuntimeError(f"the event stream ended before job {job_id} did")


def submit(client: httpx.Client, video_id: str, seed: int) -> str:
    answer = client.post("/api/jobs", json={"video_id": video_id, "params": {"seed": seed}})
    answer.raise_for_status()
    return str(answer.json()["job_id"])


def serial(client: httpx.Client, video_id: str) -> float:
    started = time.monotonic()
    for seed in (1, 2):
        assert wait_done(client, submit(client, video_id, seed))["status"] == "done"
    return time.monotonic() - started


def together(client: httpx.Client, video_id: str) -> float:
    started = time.monotonic()
    jobs = [submit(client, video_id, seed) for seed in (1, 2)]
    for job_id in jobs:
        assert wait_done(client, job_id)["status"] == "done"
    return time.monotonic() - started


def one_job(client: httpx.Client, video_id: str) -> float:
    started = time.monotonic()
    assert wait_done(client, submit(client, video_id, 1))["status"] == "done"
    return time.monotonic() - started


def cli_track(clip: Path, work: Path) -> float:
    started = time.monotonic()
    subprocess.run(
        [sys.executable, "-m", "server.cli", "track", str(clip), "--set", "seed=1", "--quiet"]
        + ["--json", str(work / "cli.json")],
        cwd=REPO,
        check=True,
        capture_output=True,
    )
    return time.monotonic() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=240)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="psotrack-jobs-") as tmp:
        work = Path(tmp)
        clip = make_clip(work / "movers.mp4", args.frames)
        server = Server(work / "data", "--workers", "2")
        try:
            with httpx.Client(base_url=server.base, timeout=120) as client:
                with open(clip, "rb") as handle:
                    video = client.post(
                        "/api/videos", files={"file": ("movers.mp4", handle, "video/mp4")}
                    ).json()
                video_id = video["video_id"]
                one_job(client, video_id)  # warm: the forkserver and the first child
                rows = []
                for number in range(1, args.rounds + 1):
                    s = serial(client, video_id)
                    t = together(client, video_id)
                    j = one_job(client, video_id)
                    c = cli_track(clip, work)
                    rows.append((number, s, t, j, c))
        finally:
            server.stop()
    print(
        f"\n{args.frames} frames 640x480, default preset, three movers, `--workers 2`, "
        f"{args.rounds} rounds\n"
    )
    print(
        "| round | serial (A then B) | together (A and B) | speed-up | one job POST->done "
        "| `psotrack track` process | job / track |"
    )
    print("|---|---|---|---|---|---|---|")
    for number, s, t, j, c in rows:
        print(
            f"| {number} | {s:.2f} s | {t:.2f} s | {s / t:.2f}x | {j:.2f} s | {c:.2f} s "
            f"| {j / c:.2f} |"
        )
    med = [statistics.median(r[k] for r in rows) for k in range(1, 5)]
    print(
        f"| median | {med[0]:.2f} s | {med[1]:.2f} s | {med[0] / med[1]:.2f}x | {med[2]:.2f} s "
        f"| {med[3]:.2f} s | {med[2] / med[3]:.2f} |"
    )


if __name__ == "__main__":
    main()
