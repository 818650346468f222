"""Speed of `psotrack track` against a process that decodes the same clip and runs CamShift.

    python benchmarks/bench_track.py [--repeats 5]

Prints a table: whole-process wall time of each (start-up included, timed alternately in the
same run), their ratio, the tracker's own ms per frame (PSO search + filter), and the floor
(decode + BGR->HSV per frame). Uses the project's 640x480 sample clips.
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

ROOT = Path(__file__).resolve().parents[1]

CAMSHIFT = r"""
import sys, cv2, numpy as np
cv2.setNumThreads(1)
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


def timed(cmd: list[str]) -> float:
    started = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True)
    return time.perf_counter() - started


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    rows = []
    for name in ("occlusion", "three_movers"):
        sample = ROOT / "samples" / name
        video = str(sample / "video.mp4")
        box = first_box(sample)
        out = Path(tempfile.mkdtemp()) / "r.json"
        ours, peer = [], []
        for _ in range(args.repeats):  # alternate, so machine noise hits both alike
            ours.append(timed([sys.executable, "-m", "server.cli", "track", video, "--quiet", "--preset", "paper",
                               "--init", ",".join(map(str, box)), "--json", str(out)]))
            peer.append(timed([sys.executable, "-c", CAMSHIFT, video, *map(str, box)]))
        doc = json.loads(out.read_text())
        floor = float(subprocess.run([sys.executable, "-c", FLOOR, video], check=True, capture_output=True,
                                     text=True).stdout)
        default_out = Path(tempfile.mkdtemp()) / "d.json"
        subprocess.run([sys.executable, "-m", "server.cli", "track", video, "--quiet", "--init",
                        ",".join(map(str, box)), "--json", str(default_out)], check=True, capture_output=True)
        default_ms = json.loads(default_out.read_text())["timing"]["ms_per_frame"]
        rows.append((name, doc["frames_done"], statistics.median(ours), statistics.median(peer),
                     doc["timing"]["ms_per_frame"], default_ms, floor))
    print("| clip | frames | psotrack track --preset paper (s) | decode + CamShift (s) | ratio | "
          "PSO+filter ms/frame (paper) | PSO+filter ms/frame (default) | floor ms/frame (decode+HSV) |")
    print("|---|---|---|---|---|---|---|---|")
    for name, frames, ours_s, peer_s, ms, default_ms, floor in rows:
        print(f"| {name} | {frames} | {ours_s:.2f} | {peer_s:.2f} | {ours_s / peer_s:.2f} | {ms:.2f} | "
              f"{default_ms:.2f} | {floor:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
