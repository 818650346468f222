"""Multi-target tracking with HOG people-detector births at several detector cadences.

    PYTHONPATH=. python benchmarks/bench_detector_cadence.py [--every 1,3,5,10] [--seeds 0]
        [--glibc-default] [SEQ]

Runs `psotrack:default+births=detector+detector_every=N` (as `psotrack eval` does, one OpenCV
thread) on a MOTChallenge folder (TUD-Stadtmitte of the shared data by default, dev split)
and prints per cadence: MOTA and IDF1 (py-motmetrics, IoU >= 0.5), the tracker's wall time
per frame and fps, its process CPU time per frame (what one core would take when the machine
is shared), and the part of the wall time the HOG detector takes (full-frame runs plus the
runs around pending births), timed by wrapping the detector's calls. glibc's allocator is set
as `psotrack track` sets it (server.allocator: freed arrays kept for reuse; without it, each
track's search regions cost fresh zeroed pages every frame); `--glibc-default` leaves glibc
as it starts. Timings depend on the machine's load: compare rows of one run.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import cv2

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]  # run from a checkout; tests/support.py

from support import SHARED_DATA  # noqa: E402

import core.people  # noqa: E402
import core.tracker  # noqa: E402
from core.evaluation.clips import load_frames, multi_clip  # noqa: E402
from core.evaluation.datasets import load_sequence  # noqa: E402
from core.evaluation.runs import run_multi  # noqa: E402
from core.evaluation.trackers import parse_tracker  # noqa: E402
from server.allocator import keep_freed_memory  # noqa: E402


class _DetectorClock:
    """Wraps core.people.detect_people where the tracker calls it and adds up its time."""

    def __init__(self) -> None:
        self.seconds = 0.0
        self._inner = core.people.detect_people

    def __call__(self, *args: Any, **kwargs: Any) -> core.people.PeopleDetections:
        begun = time.perf_counter()
        try:
            return self._inner(*args, **kwargs)
        finally:
            self.seconds += time.perf_counter() - begun


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "sequence", nargs="?", default=str(SHARED_DATA / "mot15_tud_stadtmitte"), type=Path
    )
    parser.add_argument("--every", default="1,3,5,10", help="comma list of detector_every")
    parser.add_argument("--seeds", default="0", help="comma list of seeds")
    parser.add_argument("--set", action="append", default=[], help="NAME=VALUE for every row")
    parser.add_argument(
        "--glibc-default", action="store_true", help="leave glibc's allocator as it starts"
    )
    args = parser.parse_args(argv)
    allocator = "glibc default" if args.glibc_default or not keep_freed_memory() else "kept"
    cv2.setNumThreads(1)
    sequence = load_sequence(args.sequence)
    clip = multi_clip(sequence, load_frames(sequence))
    clock = _DetectorClock()
    # Full-frame runs call core.tracker's name, the runs around pending births core.people's.
    core.tracker.detect_people = clock  # type: ignore[assignment]
    core.people.detect_people = clock  # type: ignore[assignment]
    extra = "".join(f"+{item}" for item in args.set)
    print(
        f"{sequence.name}: {len(clip.frames)} frames, one OpenCV thread, freed memory {allocator}"
    )
    print(
        "| detector_every | seed | MOTA | IDF1 | IDSW | ms/frame | fps | CPU ms/frame "
        "| HOG ms/frame |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for every in (int(v) for v in args.every.split(",")):
        for seed in (int(v) for v in args.seeds.split(",")):
            name = f"psotrack:default+births=detector+detector_every={every}+seed={seed}{extra}"
            clock.seconds = 0.0
            cpu_begun = time.process_time()
            run = run_multi(parse_tracker(name), clip)
            cpu_ms = 1000.0 * (time.process_time() - cpu_begun) / len(clip.frames)
            scores = run.scores(clip)
            hog_ms = 1000.0 * clock.seconds / len(clip.frames)
            print(
                f"| {every} | {seed} | {scores.mota:.3f} | {scores.idf1:.3f} | "
                f"{scores.id_switches} | {run.ms_per_frame:.1f} | "
                f"{1000.0 / run.ms_per_frame:.1f} | {cpu_ms:.1f} | {hog_ms:.1f} |",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
