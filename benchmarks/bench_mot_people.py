"""Every person of the MOT sequences as a single-target test: psotrack beside its peers.

A crowd's people are single-target clips with what a street does to a tracker: look-alikes
crossing in front, neighbours inside the first box, people leaving at the frame's edge. Each
identity with at least --min-frames frames is tracked from its first scored box; the table
shows each one's success AUC (psotrack: the mean over --seeds) and the mean. Runs the **dev**
split unless told otherwise (tune on dev, never on report):

    python benchmarks/bench_mot_people.py                     # dev MOT sequences of ../shared/data
    python benchmarks/bench_mot_people.py --seeds 4 --trackers psotrack:default,csrt \\
        --set start_motion_frames=0
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from core.evaluation.clips import SingleClip, identity_clips, load_frames  # noqa: E402
from core.evaluation.datasets import find_sequences  # noqa: E402
from core.evaluation.runs import run_single  # noqa: E402
from core.evaluation.splits import sequence_split  # noqa: E402
from core.evaluation.studies import seeded_single  # noqa: E402
from core.evaluation.trackers import TrackerSpec, parse_tracker  # noqa: E402


def _auc(spec: TrackerSpec, clip: SingleClip, seeds: int) -> float:
    if spec.params is None:  # a peer: one run
        return run_single(spec, clip).scores(clip).success_auc
    return seeded_single(spec.params, range(seeds), clip).success_auc


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--data",
        type=Path,
        default=Path(os.environ.get("PSOTRACK_DATA", ROOT.parent / "shared" / "data")),
    )
    parser.add_argument("--split", default="dev", choices=("dev", "report", "all"))
    parser.add_argument("--seeds", type=int, default=4, help="psotrack seeds 0..N-1 per person")
    parser.add_argument("--min-frames", type=int, default=30)
    parser.add_argument(
        "--trackers",
        default="psotrack:default,psotrack:paper,csrt",
        help="comma-separated, as `psotrack eval --trackers` takes them",
    )
    parser.add_argument(
        "--set",
        default="",
        help="changes for every psotrack tracker, name=value joined by +",
    )
    args = parser.parse_args()
    if not args.data.is_dir():
        raise SystemExit(f"no data at {args.data} (set PSOTRACK_DATA or pass --data)")
    names = [n.strip() for n in args.trackers.split(",") if n.strip()]
    if args.set:
        names = [f"{n}+{args.set}" if n.startswith("psotrack") else n for n in names]
    specs = [parse_tracker(n) for n in names]
    rows: list[tuple[str, int, list[float]]] = []
    for sequence in find_sequences(args.data):
        split = sequence_split(sequence.path)
        if sequence.kind != "multi" or (args.split != "all" and split != args.split):
            continue
        for clip in identity_clips(sequence, load_frames(sequence), args.min_frames):
            aucs = [_auc(spec, clip, args.seeds) for spec in specs]
            rows.append((clip.name, len(clip.frames), aucs))
            print(f"  {clip.name}: " + " ".join(f"{a:.3f}" for a in aucs), flush=True)
    if not rows:
        raise SystemExit(f"no {args.split} MOT sequence with people in {args.data}")
    width = max(12, *(len(n) for n in names))
    print(f"\n{'person':28s} {'frames':>6s} " + " ".join(f"{n:>{width}s}" for n in names))
    for name, frames, aucs in rows:
        print(f"{name:28s} {frames:6d} " + " ".join(f"{a:>{width}.3f}" for a in aucs))
    means = np.mean([aucs for _, _, aucs in rows], axis=0)
    print(f"{'mean':28s} {'':6s} " + " ".join(f"{m:>{width}.3f}" for m in means))


if __name__ == "__main__":
    main()
