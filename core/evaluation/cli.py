"""Entry points for `psotrack eval`: `run_eval(args)` for server/cli.py, `main_eval(argv)`
standalone.

Exit codes: 0 done, 2 bad arguments (unknown tracker, bad parameter, no annotated sequence).
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..params import ParamError

log = logging.getLogger(__name__)

EXIT_OK = 0
EXIT_USAGE = 2


def run_eval_cli(
    datasets: Sequence[str],
    trackers: str | Sequence[str] | None,
    out: str | Path,
    *,
    quick: bool = False,
    max_frames: int | None = None,
    motion_step: int = 1,
    motion_max_frames: int | None = None,
    progress: bool = True,
) -> int:
    """Evaluate and write the report; a one-line summary and errors go to stderr."""
    import cv2

    from .runner import EvalOptions, evaluate

    # One thread for every tracker, so ms/frame compares like with like (README.md#peers).
    cv2.setNumThreads(1)
    notes = (
        f"command: psotrack eval {' '.join(str(d) for d in datasets)}"
        + (
            f" --trackers {trackers if isinstance(trackers, str) else ','.join(trackers)}"
            if trackers
            else ""
        )
        + f" --out {out}"
        + (" --quick" if quick else "")
        + (f" --max-frames {max_frames}" if max_frames else "")
        + (f" --motion-step {motion_step}" if motion_step > 1 else "")
        + (f" --motion-max-frames {motion_max_frames}" if motion_max_frames else ""),
        f"code: {_code_version()}",
    )
    options = EvalOptions(
        max_frames=max_frames,
        motion_frame_step=max(1, motion_step),
        motion_max_frames=motion_max_frames,
        sweep=not quick,
        ablation=not quick,
        notes=notes,
    )
    try:
        report = evaluate(list(datasets), trackers, out, progress=progress, options=options)
    except (ParamError, ValueError) as error:
        sys.stderr.write(f"psotrack eval: {error}\n")
        return EXIT_USAGE
    from .report import summary_lines

    for line in summary_lines(report.get("splits") or {}):
        sys.stderr.write(f"psotrack eval: {line}\n")
    sys.stderr.write(
        f"psotrack eval: {len(report['sequences'])} sequences, {len(report['trackers'])} trackers; "
        f"report in {Path(out) / 'report.md'}\n"
    )
    return EXIT_OK


def _code_version() -> str:
    """The git commit of this checkout, and whether it has uncommitted changes, if known."""
    import subprocess

    root = Path(__file__).resolve().parents[2]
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


def run_eval(args: Any) -> int:
    """Adapter for server/cli.py's argparse namespace (datasets, trackers, out, quick, ...)."""
    return run_eval_cli(
        args.datasets,
        getattr(args, "trackers", None),
        getattr(args, "out", "psotrack-eval"),
        quick=bool(getattr(args, "quick", False)),
        max_frames=getattr(args, "max_frames", None),
        motion_step=getattr(args, "motion_step", 1) or 1,
        motion_max_frames=getattr(args, "motion_max_frames", None),
    )


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The options of `psotrack eval`, declared once for this module and server/cli.py."""
    parser.add_argument(
        "datasets",
        nargs="+",
        help="sequence folders (OTB, VOT, MOTChallenge, CDnet) or parents of them",
    )
    parser.add_argument(
        "--trackers",
        default=None,
        help="comma list, e.g. psotrack:default,psotrack:paper,camshift,meanshift,mil,csrt,"
        "iou-linker,hog-linker,knn,mog2; psotrack:default+NAME=VALUE+... for variants",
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
    return parser


def build_parser() -> argparse.ArgumentParser:
    return add_arguments(
        argparse.ArgumentParser(
            prog="psotrack eval", description="score trackers on annotated sequences"
        )
    )


def main_eval(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    return run_eval(args)


if __name__ == "__main__":
    sys.exit(main_eval())
