"""`psotrack eval`: score trackers on annotated sequences (core/evaluation)."""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

from core.params import ParamError

from .exits import EXIT_OK, fail


def add_eval_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "datasets",
        nargs="+",
        help="sequence folders (OTB, VOT, MOTChallenge, CDnet) or parents of them",
    )
    parser.add_argument(
        "--trackers",
        default=None,
        help="comma list, e.g. psotrack:default,psotrack:paper,camshift,meanshift,mil,csrt,"
        "iou-linker,hog-linker,knn,mog2,gt; psotrack:default+NAME=VALUE+... for variants",
    )
    parser.add_argument(
        "--out", default="psotrack-eval", help="folder for report.md, report.json and plots"
    )
    parser.add_argument(
        "--quick", action="store_true", help="skip the speed-accuracy sweep and the ablation"
    )
    parser.add_argument(
        "--max-frames", type=int, default=None, help="use only the first N frames of each clip"
    )
    parser.add_argument(
        "--motion-step",
        type=int,
        default=1,
        help="CDnet: score every N-th frame of the temporal ROI",
    )
    parser.add_argument(
        "--motion-max-frames",
        type=int,
        default=None,
        help="CDnet: score only the first N frames of the temporal ROI",
    )


def _command_line(args: argparse.Namespace) -> str:
    """The command that gives this report, for its notes."""
    return (
        f"command: psotrack eval {' '.join(str(d) for d in args.datasets)}"
        + (f" --trackers {args.trackers}" if args.trackers else "")
        + f" --out {args.out}"
        + (" --quick" if args.quick else "")
        + (f" --max-frames {args.max_frames}" if args.max_frames else "")
        + (f" --motion-step {args.motion_step}" if args.motion_step > 1 else "")
        + (f" --motion-max-frames {args.motion_max_frames}" if args.motion_max_frames else "")
    )


def code_version() -> str:
    """The git commit of this checkout, and whether it has uncommitted changes, if known."""
    root = Path(__file__).resolve().parents[1]
    try:
        head = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=5,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown (not a git checkout)"
    return f"git {head}" + (" with uncommitted changes" if dirty else "")


def run_eval(args: argparse.Namespace, *, progress: bool = True) -> int:
    """Evaluate and write the report; a per-split summary and errors go to stderr."""
    import cv2

    from core.evaluation.report import summary_lines
    from core.evaluation.runner import EvalOptions, evaluate

    from .allocator import keep_freed_memory

    # One thread for every tracker, so ms/frame compares like with like.
    cv2.setNumThreads(1)
    keep_freed_memory()
    options = EvalOptions(
        max_frames=args.max_frames,
        motion_frame_step=max(1, args.motion_step),
        motion_max_frames=args.motion_max_frames,
        sweep=not args.quick,
        ablation=not args.quick,
        notes=(_command_line(args), f"code: {code_version()}"),
    )
    try:
        report = evaluate(
            list(args.datasets), args.trackers, args.out, progress=progress, options=options
        )
    except (ParamError, ValueError) as error:
        return fail("eval", str(error))
    for line in summary_lines(report.splits):
        sys.stderr.write(f"psotrack eval: {line}\n")
    sys.stderr.write(
        f"psotrack eval: {len(report.sequences)} sequences, {len(report.trackers)} trackers; "
        f"report in {Path(args.out) / 'report.md'}\n"
    )
    return EXIT_OK
