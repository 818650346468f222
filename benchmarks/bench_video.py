"""Cost of the annotated video: drawing, H.264 encoding, and the server's swarm re-run.

    python benchmarks/bench_video.py [--clip samples/three_movers/video.mp4] [--repeats 3]

Tracks the clip once (multi-target, default preset), then times, in this process, each stage
over the clip's frames: decoding alone, decoding + drawing, decoding + drawing + encoding
(what `GET /api/jobs/{id}/video` does), and the same with the swarm overlay (the tracker
re-run from the results). Prints ms per frame (medians of the repeats) and the file sizes.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from core import make_params, open_frames, track_frames  # noqa: E402
from core.annotate import AnnotateOptions, Annotator  # noqa: E402
from core.video_out import render_results_video  # noqa: E402


def _decode(clip: Path) -> int:
    return sum(1 for _ in open_frames(clip))


def _draw(clip: Path, doc: dict) -> int:
    source = open_frames(clip)
    annotator = Annotator(AnnotateOptions(), (source.info.width, source.info.height))
    by_frame = {f["frame"]: f["tracks"] for f in doc["frames"]}
    count = 0
    for index, frame in enumerate(source):
        annotator.draw(frame, index, by_frame.get(index, []))
        count += 1
    return count


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clip", default=str(ROOT / "samples" / "three_movers" / "video.mp4"))
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    clip = Path(args.clip)
    started = time.perf_counter()
    doc = track_frames(open_frames(clip), make_params({}))
    track_s = time.perf_counter() - started
    frames = len(doc["frames"])
    info = open_frames(clip).info
    print(f"{clip.name}: {info.width}x{info.height}, {frames} frames at {info.fps:g} fps")
    print(f"tracking it (for reference): {1000 * track_s / frames:.1f} ms/frame\n")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "v.mp4"
        stages = {
            "decode": lambda: _decode(clip),
            "decode + draw": lambda: _draw(clip, doc),
            "decode + draw + H.264 (render)": lambda: render_results_video(
                open_frames(clip), doc, out, AnnotateOptions()
            ),
            "render with swarm (re-tracks)": lambda: render_results_video(
                open_frames(clip), doc, out, AnnotateOptions(swarm=True)
            ),
        }
        print(f"| stage | ms/frame (median of {args.repeats}) | file |")
        print("| --- | --- | --- |")
        for name, run in stages.items():
            times = []
            for _ in range(args.repeats):
                began = time.perf_counter()
                run()
                times.append(time.perf_counter() - began)
            size = f"{out.stat().st_size / 1e6:.2f} MB" if "render" in name else ""
            print(f"| {name} | {1000 * statistics.median(times) / frames:.1f} | {size} |")


if __name__ == "__main__":
    main()
