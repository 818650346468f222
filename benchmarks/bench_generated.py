"""Write every generated setting's clip as a MOTChallenge folder, for the evaluator.

    python benchmarks/bench_generated.py --split all --seeds 0 1 --out /tmp/generated
    python -m server.cli eval /tmp/generated/held_out --trackers psotrack:default,csrt --quick

Layout: <out>/<split>/<setting>_s<seed>/{video.mp4, gt/gt.txt, seqinfo.ini}, as
samples/generate.py writes the samples. The render seed is the setting's seed, so a
folder is reproducible from its name. Occlusion settings have one target (scored as a
single-target clip); multi settings several (scored with MOTA/IDF1). <out>/README.md gets
the split table the evaluator reads (core/evaluation/splits.py), so its report gives
per-split means for `tuning` and `held_out` instead of `unsplit`.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a checkout

from core.synth import (  # noqa: E402
    GENERATED_SETTINGS,
    GeneratedSetting,
    render_scene,
    settings_in,
    write_mot_gt,
    write_seqinfo,
    write_video,
)


def write_setting(
    setting: GeneratedSetting, seed: int, out_dir: Path, *, frames: int | None = None
) -> Path:
    """Render `setting` for `seed` and write it under out_dir/<split>/<name>_s<seed>/."""
    spec = setting.spec(seed, frames=frames)
    scene = render_scene(spec, seed=seed)
    name = f"{setting.name}_s{seed}"
    folder = out_dir / setting.split / name
    video = write_video(folder / "video.mp4", scene.frames, spec.fps)
    write_mot_gt(folder / "gt" / "gt.txt", scene)
    write_seqinfo(folder / "seqinfo.ini", name, spec, im_dir=video.name, im_ext=video.suffix)
    return folder


def write_readme(out_dir: Path) -> Path:
    """<out>/README.md: the split of each split folder present, then every setting."""
    splits = sorted(
        p.name for p in out_dir.iterdir() if p.is_dir() and p.name in ("tuning", "held_out")
    )
    lines = [
        "# Generated clips (benchmarks/bench_generated.py)",
        "",
        "Tune on `tuning`; report `held_out` only.",
        "",
        "| folder | split |",
        "| --- | --- |",
    ]
    lines += [f"| {name} | {name} |" for name in splits]
    lines += ["", "| setting | split | kind | size | varies |", "| --- | --- | --- | --- | --- |"]
    lines += [
        f"| {g.name} | {g.split} | {g.kind} | {g.width}x{g.height}x{g.frames} | {g.varies} |"
        for g in GENERATED_SETTINGS.values()
    ]
    path = out_dir / "README.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("/tmp/generated"),
        help="output folder (default /tmp/generated)",
    )
    parser.add_argument("--split", choices=("tuning", "held_out", "all"), default="all")
    parser.add_argument(
        "--seeds", type=int, nargs="+", default=[0], help="render seeds per setting (default 0)"
    )
    parser.add_argument(
        "--frames", type=int, default=None, help="clip length (default: each setting's own)"
    )
    parser.add_argument(
        "--only", nargs="*", default=None, help="setting names (default: all in the split)"
    )
    args = parser.parse_args()
    settings = settings_in(args.split)
    if args.only:
        unknown = sorted(set(args.only) - {g.name for g in settings})
        if unknown:
            parser.error(
                f"unknown setting(s) {unknown} in split {args.split}; "
                f"choose from {[g.name for g in settings]}"
            )
        settings = [g for g in settings if g.name in args.only]
    if any(seed < 0 for seed in args.seeds):
        parser.error(f"--seeds must be >= 0, got {args.seeds}")
    for setting in settings:
        for seed in args.seeds:
            start = time.perf_counter()
            folder = write_setting(setting, seed, args.out, frames=args.frames)
            print(
                f"{folder}: {setting.kind}, {time.perf_counter() - start:.1f} s  ({setting.varies})"
            )
    print(f"{write_readme(args.out)}: split table")


if __name__ == "__main__":
    main()
