"""Track every moving object of a clip, frame by frame, with the library's `Tracker`.

    python examples/01_multi_target.py                     # the three_movers sample
    python examples/01_multi_target.py VIDEO [--frames N] [--preset paper|default]

Without an initial box the tracker finds moving objects itself (background subtraction) and
starts a track on each; `Tracker.update(frame)` returns that frame's tracks. Printed: each
track's span and the share of it where it was locked on (`tracked`, not `lost`), and where
its last box is.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))  # run from a checkout without installing

from core import Tracker, make_params, open_frames  # noqa: E402

SAMPLE = REPO / "samples" / "three_movers" / "video.mp4"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("video", nargs="?", default=str(SAMPLE))
    parser.add_argument("--frames", type=int, default=0, help="track only the first N (0: all)")
    parser.add_argument("--preset", default="default", choices=("default", "paper"))
    args = parser.parse_args()

    source = open_frames(args.video)
    info = source.info
    tracker = Tracker(
        make_params({"seed": 0}, preset=args.preset), frame_size=(info.width, info.height)
    )
    seen: dict[int, dict] = {}  # track id -> first and last frame, frames tracked, last box
    frames = 0
    for index, frame in enumerate(source):
        if args.frames and index >= args.frames:
            break
        update = tracker.update(frame)
        frames += 1
        for track in update.tracks:
            span = seen.setdefault(track.track_id, {"first": index, "tracked": 0})
            span["last"] = index
            span["tracked"] += track.state == "tracked"
            span["box"] = [round(v) for v in track.box_xywh]

    print(f"{args.video}: {frames} frames, {len(seen)} tracks ({args.preset} preset)")
    for track_id, span in sorted(seen.items()):
        length = span["last"] - span["first"] + 1
        print(
            f"  track {track_id}: frames {span['first']}-{span['last']}, "
            f"locked on in {span['tracked']} of {length}, last box {span['box']}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
