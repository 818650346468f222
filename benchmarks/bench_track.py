"""Speed of `psotrack track` against a process that decodes the same clip and runs CamShift.

    python benchmarks/bench_track.py [--repeats 5]

Prints a table: whole-process wall time of `psotrack track --init` with each preset and of the
peer (start-up included, timed alternately in the same run), the ratios, the same for CPU time
(user + system: steadier than wall time on a shared machine), the tracker's own ms per frame,
and the floor (decode + BGR->HSV per frame, one thread). Uses the project's 640x480 samples.

Both processes run as a user runs them: OpenCV's default threads (the peer once had one thread
against psotrack's default), and Python's compiled bytecode, as an installed package has it
(an environment with PYTHONDONTWRITEBYTECODE made every psotrack process compile its own
modules, which the peer, a few lines on installed numpy and OpenCV, never paid). The bytecode
goes to a temporary PYTHONPYCACHEPREFIX, and each command runs once untimed first.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CAMSHIFT = r"""
import sys, cv2, numpy as np
path, x, y, w, h = sys.argv[1], *map(int, sys.argv[2:6])
cap = cv2.VideoCapture(path)
ok, frame = cap.read()
hsv = cv2.cvtColor(frame, cv2.COLOR_BGR2HSV)
mask = cv2.inRange(hsv, (0, 60, 32), (180, 255, 255))
hist = cv2.calcHist([hsv[y:y+h, x:x+w]], [0], mask[y:y+h, x:x+w], [16], [0, 180])
cv2.normalize(hist, hist, 0, 255, cv2.NORM_MINMAX)
window = (x, y, w, h)
criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 10, 1)
while True:
    ok, frame = cap.read()
    if not ok:
        break
    hsv = cv2.cvtColor(frame, cv2.COLOR_BGR2HSV)
    back = cv2.calcBackProject([hsv], [0], hist, [0, 180], 1)
    _, window = cv2.CamShift(back, window, criteria)
"""

FLOOR = r"""
import sys, time, cv2
cv2.setNumThreads(1)
cap = cv2.VideoCapture(sys.argv[1])
n = 0
t = time.perf_counter()
while True:
    ok, frame = cap.read()
    if not ok:
        break
    cv2.cvtColor(frame, cv2.COLOR_BGR2HSV)
    n += 1
print((time.perf_counter() - t) * 1000 / n)
"""


def first_box(sample: Path) -> list[int]:
    row = (sample / "gt" / "gt.txt").read_text().splitlines()[0].split(",")
    return [int(float(v)) for v in row[2:6]]


def child_env(pycache: str) -> dict[str, str]:
    """The environment of every timed process: bytecode kept (in `pycache`), as installed."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPYCACHEPREFIX"] = pycache
    return env


def timed(cmd: list[str], env: dict[str, str]) -> tuple[float, float]:
    """Wall and CPU (user + system) seconds of one run of `cmd`."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, env=env)
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    env = child_env(tempfile.mkdtemp(prefix="psotrack-pycache-"))
    rows = []
    for name in ("occlusion", "three_movers"):
        sample = ROOT / "samples" / name
        video = str(sample / "video.mp4")
        box = first_box(sample)
        outs = {
            preset: Path(tempfile.mkdtemp()) / f"{preset}.json" for preset in ("paper", "default")
        }
        commands = {
            preset: [
                sys.executable,
                "-m",
                "server.cli",
                "track",
                video,
                "--quiet",
                "--preset",
                preset,
                "--init",
                ",".join(map(str, box)),
                "--json",
                str(out),
            ]
            for preset, out in outs.items()
        }
        commands["camshift"] = [sys.executable, "-c", CAMSHIFT, video, *map(str, box)]
        for command in commands.values():  # untimed: bytecode written, files in the page cache
            timed(command, env)
        times: dict[str, list[tuple[float, float]]] = {key: [] for key in commands}
        for _ in range(args.repeats):  # alternate, so machine noise hits all three alike
            for key, command in commands.items():
                times[key].append(timed(command, env))
        docs = {preset: json.loads(out.read_text()) for preset, out in outs.items()}
        floor = float(
            subprocess.run(
                [sys.executable, "-c", FLOOR, video],
                check=True,
                capture_output=True,
                text=True,
                env=env,
            ).stdout
        )
        wall = {key: statistics.median(t[0] for t in values) for key, values in times.items()}
        cpu = {key: statistics.median(t[1] for t in values) for key, values in times.items()}
        rows.append((name, docs["paper"]["frames_done"], wall, cpu, docs, floor))
    print(
        f"{args.repeats} alternate runs each, medians; CPUs {os.cpu_count()}, "
        f"load {os.getloadavg()[0]:.1f}"
    )
    print(
        "| clip | frames | decode + CamShift (s) | paper process (s) | ratio "
        "| default process (s) | ratio | CPU s CamShift / paper / default | CPU ratio paper "
        "| CPU ratio default | ms/frame paper | ms/frame default | floor ms/frame (decode+HSV) |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name, frames, wall, cpu, docs, floor in rows:
        peer, peer_cpu = wall["camshift"], cpu["camshift"]
        print(
            f"| {name} | {frames} | {peer:.2f} | {wall['paper']:.2f} "
            f"| {wall['paper'] / peer:.2f} | "
            f"{wall['default']:.2f} | {wall['default'] / peer:.2f} | "
            f"{peer_cpu:.2f} / {cpu['paper']:.2f} / {cpu['default']:.2f} | "
            f"{cpu['paper'] / peer_cpu:.2f} | {cpu['default'] / peer_cpu:.2f} | "
            f"{docs['paper']['timing']['ms_per_frame']:.2f} "
            f"| {docs['default']['timing']['ms_per_frame']:.2f} | "
            f"{floor:.2f} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
