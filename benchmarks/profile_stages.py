"""Where a single-target `psotrack track` run spends its CPU, stage by stage, per frame.

    python benchmarks/profile_stages.py [--runs 5] [--clips occlusion three_movers]

Tracks each 640x480 sample from its first box with both presets, in this process, and prints
a table of thread CPU time per frame (min over runs; OpenCV on one thread so that its work is
counted where it is asked for): the search region's build (the default's colour, gradient and
template cues, or the paper's hue bins and integral histogram), the swarm loop (PSO with every
particle's window score), the pick, the model update and the whole `Tracker.update`, then the
results records and their JSON. CPU time, not wall time: the machine is shared. Decoding is
left out: FFmpeg decodes on its own threads. glibc's allocator is set as `psotrack track` sets
it (server.allocator).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2

import core.hue_search as hue_search
import core.search as search
import core.tracker as tracker_module
from core import make_params, open_frames
from core.tracker import Tracker
from server.allocator import keep_freed_memory

ROOT = Path(__file__).resolve().parents[1]

# (module, function, stage): each call of the function counts towards its stage.
STAGES = (
    (search, "RegionScorer", "region build"),
    (hue_search, "bin_image", "region build"),
    (hue_search, "IntegralHistogram", "region build"),
    (search, "run_pso", "swarm loop"),
    (hue_search, "run_pso", "swarm loop"),
    (tracker_module, "pick_discriminative", "pick"),
    (hue_search, "select_hue_candidate", "pick"),
    (tracker_module, "build_model", "model update"),
    (tracker_module, "blend_models", "model update"),
)
COLUMNS = ("region build", "swarm loop", "pick", "model update", "update", "records", "JSON")


def timed_stages(seconds: dict[str, float]) -> None:
    """Wrap every STAGES function so that its thread CPU time adds to `seconds[stage]`."""

    def wrap(function: Callable[..., Any], stage: str) -> Callable[..., Any]:
        def timed(*args: Any, **kwargs: Any) -> Any:
            started = time.thread_time()
            try:
                return function(*args, **kwargs)
            finally:
                seconds[stage] = seconds.get(stage, 0.0) + time.thread_time() - started

        return timed

    for module, name, stage in STAGES:
        setattr(module, name, wrap(getattr(module, name), stage))


def first_box(sample: Path) -> tuple[float, float, float, float]:
    row = (sample / "gt" / "gt.txt").read_text().splitlines()[0].split(",")
    x, y, w, h = (float(v) for v in row[2:6])
    return x, y, w, h


def profile(sample: Path, preset: str, runs: int, seconds: dict[str, float]) -> dict[str, float]:
    """Milliseconds of thread CPU per frame for each column (min over `runs`)."""
    source = open_frames(sample / "video.mp4")
    frames = list(source)
    best: dict[str, float] = {}
    for _ in range(runs):
        seconds.clear()
        tracker = Tracker(
            make_params({}, preset=preset),
            frame_size=(source.info.width, source.info.height),
            init_xywh=first_box(sample),
        )
        started = time.thread_time()
        updates = [tracker.update(frame) for frame in frames]
        seconds["update"] = time.thread_time() - started
        started = time.thread_time()
        records = [{"frame": u.index, "tracks": [t.to_dict() for t in u.tracks]} for u in updates]
        seconds["records"] = time.thread_time() - started
        started = time.thread_time()
        json.dumps({"frames": records})
        seconds["JSON"] = time.thread_time() - started
        for key, value in seconds.items():
            best[key] = min(best.get(key, float("inf")), 1000.0 * value / len(frames))
    return best


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--clips", nargs="+", default=["occlusion", "three_movers"])
    args = parser.parse_args()
    keep_freed_memory()
    cv2.setNumThreads(1)
    seconds: dict[str, float] = {}
    timed_stages(seconds)
    print(f"thread CPU ms per frame, min of {args.runs} runs")
    print("| clip | preset | " + " | ".join(COLUMNS) + " |")
    print("|---|---|" + "---|" * len(COLUMNS))
    for clip in args.clips:
        for preset in ("default", "paper"):
            ms = profile(ROOT / "samples" / clip, preset, args.runs, seconds)
            cells = " | ".join(f"{ms.get(column, 0.0):.2f}" for column in COLUMNS)
            print(f"| {clip} | {preset} | {cells} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
