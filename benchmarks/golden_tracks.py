"""Every track and swarm of both presets on the samples and dev sequences, to check that a speed
change leaves tracking bit-identical.

    python benchmarks/golden_tracks.py OUT.json                  # write this build's runs
    python benchmarks/golden_tracks.py OUT.json --against OLD.json  # and compare with another's

Runs: single target from the first box on samples/occlusion, samples/three_movers and the dev
sequences otb_crossing, otb_walking2, otb_man, vot2015_ball1 (those found in ../shared/data);
multi-target on samples/three_movers and mot15_tud_stadtmitte, and on mot15_tud_stadtmitte with
HOG people-detector births (`births=detector`, every 5th frame). Each run keeps every frame's
tracks (box, fitness, state) and a SHA-256 of every particle's position and fitness. Prints a
table: identical, or the first frame whose tracks differ.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from core import make_params
from core.evaluation.clips import load_frames, single_clip
from core.evaluation.datasets import load_sequence
from core.tracker import Tracker

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
SINGLE = [ROOT / "samples" / "occlusion", ROOT / "samples" / "three_movers"] + [
    DATA / name for name in ("otb_crossing", "otb_walking2", "otb_man", "vot2015_ball1")
]
MULTI = [ROOT / "samples" / "three_movers", DATA / "mot15_tud_stadtmitte"]


DETECTOR_BIRTHS = {"births": "detector", "detector_every": 5}


def run(
    frames: list[np.ndarray], preset: str, init: Any, overrides: dict[str, Any] | None = None
) -> dict[str, Any]:
    height, width = frames[0].shape[:2]
    params = make_params(overrides or {}, preset=preset)
    tracker = Tracker(params, frame_size=(width, height), init_xywh=init)
    digest = hashlib.sha256()
    tracks = []
    for frame in frames:
        update = tracker.update(frame)
        tracks.append([t.to_dict() for t in update.tracks])
        for swarm in update.swarms:
            digest.update(np.ascontiguousarray(swarm.positions_xywh).tobytes())
            digest.update(np.ascontiguousarray(swarm.fitness).tobytes())
    return {"tracks": tracks, "swarm_sha256": digest.hexdigest()}


def all_runs() -> dict[str, dict[str, Any]]:
    runs = {}
    for path in SINGLE:
        if not path.exists():
            continue
        sequence = load_sequence(path)
        clip = single_clip(sequence, load_frames(sequence))
        if clip is None:
            continue
        for preset in ("default", "paper"):
            runs[f"{sequence.name} {preset} single"] = run(
                clip.frames[clip.start :], preset, clip.box
            )
    for path in MULTI:
        if not path.exists():
            continue
        sequence = load_sequence(path)
        frames = load_frames(sequence)
        for preset in ("default", "paper"):
            runs[f"{sequence.name} {preset} multi"] = run(frames, preset, None)
        if path.name == "mot15_tud_stadtmitte":
            # One OpenCV thread, as `psotrack eval` runs: HOG's detectMultiScale gathers the
            # windows of its threads in the order they finish, and so the order of the people
            # it returns (and the births made from them) can change from run to run.
            threads = cv2.getNumThreads()
            cv2.setNumThreads(1)
            try:
                runs[f"{sequence.name} default births=detector multi"] = run(
                    frames, "default", None, DETECTOR_BIRTHS
                )
            finally:
                cv2.setNumThreads(threads)
    return runs


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", help="write this build's runs here (JSON)")
    parser.add_argument("--against", help="a file this script wrote for another build")
    args = parser.parse_args()
    runs = all_runs()
    Path(args.out).write_text(json.dumps(runs))
    if not args.against:
        print(f"{len(runs)} runs written to {args.out}")
        return 0
    old = json.loads(Path(args.against).read_text())
    print("| run | tracks | swarms |")
    print("|---|---|---|")
    differ = 0
    for name, new in runs.items():
        if name not in old:
            print(f"| {name} | not in {args.against} | |")
            continue
        first = next(
            (
                i
                for i, (a, b) in enumerate(zip(old[name]["tracks"], new["tracks"], strict=False))
                if a != b
            ),
            None,
        )
        same_length = len(old[name]["tracks"]) == len(new["tracks"])
        tracks = "identical" if first is None and same_length else f"differ from frame {first}"
        swarms = "identical" if old[name]["swarm_sha256"] == new["swarm_sha256"] else "differ"
        differ += tracks != "identical" or swarms != "identical"
        print(f"| {name} | {tracks} | {swarms} |")
    print(f"{differ} of {len(runs)} runs differ")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
