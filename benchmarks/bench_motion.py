"""Motion masks scored the CDnet way: our detector variants against raw OpenCV KNN and MOG2.

    PYTHONPATH=. python benchmarks/bench_motion.py [--step 5] [--variants V1,V2,...] [SEQ ...]

A variant is `psotrack:<preset>[+name=value...]` (our MotionDetector, as `psotrack eval`
scores it) or `knn` / `mog2` (OpenCV's subtractor with its own defaults and
`detectShadows=True`; 127 = shadow counts as background, nothing else done to the mask).
Every frame is fed to every detector; every `--step`-th frame of the temporal ROI is scored
with core.evaluation.metrics.mask_counts (gt 255 = motion, 50 = shadow = background,
85/170 not evaluated, ROI.bmp as the spatial ROI), so the numbers are those of `psotrack eval
--motion-step STEP`. ms/frame is the detector's own time per frame, one OpenCV thread.

Prints one table: variant x sequence -> F, precision, recall, shadow FP px, ms/frame.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]  # run from a checkout; tests/support.py

from support import SHARED_DATA  # noqa: E402

from core.evaluation.datasets import load_sequence  # noqa: E402
from core.evaluation.runs import score_masks  # noqa: E402
from core.evaluation.trackers import parse_tracker  # noqa: E402

SEQUENCES = ("cdnet2014_highway", "cdnet2014_pedestrians")
VARIANTS = ("psotrack:paper", "psotrack:default", "knn", "mog2")


def score(name: str, folder: Path, step: int, max_frames: int | None) -> dict[str, float]:
    detector = parse_tracker(name).masks
    if detector is None:
        raise ValueError(f"{name}: not a psotrack variant, knn or mog2")
    s, ms = score_masks(detector(), load_sequence(folder), frame_step=step, max_frames=max_frames)
    return {
        "f": s.f_measure,
        "precision": s.precision,
        "recall": s.recall,
        "shadow_fp": float(s.shadow_fp),
        "ms_per_frame": ms,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("sequences", nargs="*", default=[str(SHARED_DATA / s) for s in SEQUENCES])
    parser.add_argument("--variants", default=",".join(VARIANTS), help="comma list")
    parser.add_argument(
        "--step", type=int, default=5, help="score every N-th frame of the temporal ROI"
    )
    parser.add_argument(
        "--max-frames", type=int, default=None, help="score only the first N frames of the ROI"
    )
    args = parser.parse_args(argv)
    cv2.setNumThreads(1)
    variants = [v.strip() for v in args.variants.split(",") if v.strip()]
    print(
        f"step {args.step}" + (f", first {args.max_frames} ROI frames" if args.max_frames else "")
    )
    print("| variant | sequence | F | precision | recall | shadow FP px | ms/frame |")
    print("|---|---|---|---|---|---|---|")
    for folder in args.sequences:
        path = Path(folder)
        for name in variants:
            r = score(name, path, max(1, args.step), args.max_frames)
            print(
                f"| {name} | {path.name} | {r['f']:.3f} | {r['precision']:.3f} | {r['recall']:.3f} "
                f"| {int(r['shadow_fp'])} | {r['ms_per_frame']:.2f} |",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
