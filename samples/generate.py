"""Regenerate the project's sample clips deterministically: `python samples/generate.py`.

Each sample folder gets `video.mp4`, `gt/gt.txt` (MOTChallenge layout) and `seqinfo.ini`.
The clips are rendered by `core.synth`, so their ground truth is exact.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))  # run from a checkout without installing

from core.synth import (  # noqa: E402
    SceneSpec,
    occlusion_scene,
    render_scene,
    three_movers_scene,
    write_mot_gt,
    write_seqinfo,
    write_video,
)

# Sample name -> (scene spec, noise seed). Changing either changes the committed files.
SAMPLES: dict[str, tuple[SceneSpec, int]] = {
    "occlusion": (occlusion_scene(), 1),
    "three_movers": (three_movers_scene(), 2),
}


def generate(out_dir: Path, names: list[str]) -> None:
    for name in names:
        spec, seed = SAMPLES[name]
        scene = render_scene(spec, seed=seed)
        folder = out_dir / name
        video = write_video(folder / "video.mp4", scene.frames, spec.fps)
        write_mot_gt(folder / "gt" / "gt.txt", scene)
        # imDir names the video file (no img1/ folder); readers of this layout accept that.
        write_seqinfo(folder / "seqinfo.ini", name, spec, im_dir=video.name, im_ext=video.suffix)
        print(f"{folder}: {video.name} {video.stat().st_size / 1024:.0f} KiB, "
              f"{spec.frames} frames {spec.width}x{spec.height} @ {spec.fps:g} fps, "
              f"{len(scene.gt)} gt rows")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", default=list(SAMPLES), help=f"samples (default all: {', '.join(SAMPLES)})")
    parser.add_argument("--out", type=Path, default=HERE, help="output folder (default: samples/)")
    args = parser.parse_args()
    unknown = sorted(set(args.names) - set(SAMPLES))
    if unknown:
        parser.error(f"unknown sample(s) {unknown}; choose from {list(SAMPLES)}")
    generate(args.out, args.names)


if __name__ == "__main__":
    main()
