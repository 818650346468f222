"""Leave-one-out ablation of the `default` preset on single-target sequences.

Each row takes one departure of `default` back out (or changes one design choice) and
reports the mean success AUC over seeds on every sequence, so each parameter's effect is
measured where it is used: on top of everything else, not alone on the paper preset.
ms/frame is the median over the sequences of each one's fastest seed.
Runs the **dev** split unless told otherwise (tune on dev, never on report):

    python benchmarks/ablation_single.py                       # dev sequences of ../shared/data
    python benchmarks/ablation_single.py --split report        # only to report, never to tune
    python benchmarks/ablation_single.py --data DIR --seeds 3 \
        --rows gradient_weight=0,template_weight=0
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from core.evaluation.clips import load_frames, single_clip  # noqa: E402
from core.evaluation.datasets import find_sequences  # noqa: E402
from core.evaluation.splits import sequence_split  # noqa: E402
from core.evaluation.studies import seeded_single  # noqa: E402
from core.params import make_params  # noqa: E402

# Row label -> parameter changes on `default`. Each is one departure taken back out.
ROWS: dict[str, dict[str, object]] = {
    "default": {},
    "hue centre-surround fitness, free (w, h) search": {"fitness": "centre_surround"},
    "no gradient cue": {"gradient_weight": 0.0},
    "no template cue": {"template_weight": 0.0},
    "2x2 gradient cells (not 3x3)": {"gradient_cells": 2},
    "16 px template (not 24)": {"template_px": 16},
    "no motion prior": {"motion_penalty": 0.0},
    "untruncated motion prior": {"motion_penalty_max": 20.0},
    "scale step 20 % (not 3 %)": {"scale_step_pct": 20.0},
    "no likelihood scale fit (scale_fit_rate 0)": {"scale_fit_rate": 0.0},
    "no appearance centre fit (centre_fit_reach 0)": {"centre_fit_reach": 0.0},
    "learn from every frame (update_threshold 0)": {"update_threshold": 0.0},
    "never learn (learning_rate 0)": {"learning_rate": 0.0},
    "no re-detection seeds while lost (lost_seeds 0)": {"lost_seeds": 0},
    "search radius 0.5x size": {"search_radius": 0.5},
    "search radius 2x size": {"search_radius": 2.0},
    "lost search widens x1.15 a frame (not x1.05)": {"lost_search_growth": 1.15},
    "no light normalisation": {"light_normalise": False},
    "partly hidden at 25 % object pixels (not 15 %)": {"hidden_share": 0.25},
    "acceptance not scaled by visible share (hidden_visible_threshold off)": {
        "hidden_visible_threshold": False
    },
    "lowered acceptance not kept while tracked (hidden_visible_carry off)": {
        "hidden_visible_carry": False
    },
    "hidden target picked by posterior alone (hidden_visible_pick 0)": {"hidden_visible_pick": 0.0},
    "an uncertain match taken anywhere (uncertain_reach 0)": {"uncertain_reach": 0.0},
    "after coasting, the full reach (coasting_uncertain_reach 0.3)": {
        "coasting_uncertain_reach": 0.3
    },
    "a changed look is lost as a cover is (look_change_share 0)": {"look_change_share": 0.0},
    "no changed-pixel cue in the first frames (start_motion_frames 0)": {"start_motion_frames": 0},
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--data",
        type=Path,
        default=Path(os.environ.get("PSOTRACK_DATA", ROOT.parent / "shared" / "data")),
    )
    parser.add_argument("--split", default="dev", help="dev, report, unsplit or all")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument(
        "--rows",
        default=None,
        help="extra rows as NAME=VALUE+NAME=VALUE,... (replaces the built-in rows)",
    )
    args = parser.parse_args()
    if not args.data.is_dir():
        sys.exit(f"no data folder at {args.data} (set PSOTRACK_DATA)")
    rows = (
        ROWS
        if args.rows is None
        else {
            "default": {},
            **{
                row: dict(item.split("=", 1) for item in row.split("+"))
                for row in args.rows.split(",")
            },
        }
    )
    clips = []
    for seq in find_sequences(args.data):
        if seq.kind != "single" or (args.split != "all" and sequence_split(seq.path) != args.split):
            continue
        clip = single_clip(seq, load_frames(seq))
        if clip is not None:
            clips.append(clip)
    if not clips:
        sys.exit(f"no single-target {args.split} sequences under {args.data}")
    seeds = list(range(args.seeds))
    print(f"split {args.split}, seeds 0-{args.seeds - 1}, mean success AUC")
    print("| change from default | " + " | ".join(c.name for c in clips) + " | mean | ms/frame |")
    print("|---" * (len(clips) + 3) + "|")
    for label, changes in rows.items():
        params = make_params(changes, preset="default")
        results = [seeded_single(params, seeds, clip) for clip in clips]
        aucs = [r.success_auc for r in results]
        cells = " | ".join(f"{a:.3f}" for a in aucs)
        ms = np.median([r.ms_per_frame for r in results])
        print(f"| {label} | {cells} | {np.mean(aucs):.3f} | {ms:.1f} |", flush=True)


if __name__ == "__main__":
    main()
