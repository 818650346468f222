"""Track one target through a clip with the library, and print a summary.

    python examples/00_track_a_clip.py                     # the occlusion sample, its first box
    python examples/00_track_a_clip.py VIDEO --init X,Y,W,H [--frames N] [--json OUT.json]

`core.track_frames` runs the tracker over a frame source and returns the results document
(the same JSON as `psotrack track --json` and the REST API's results). Without `--init` the
sample's first ground-truth box is the target. With `--frames N` only the first N frames are
decoded (into memory) and tracked.
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))  # run from a checkout without installing

from core import ArraySource, make_params, open_frames, track_frames  # noqa: E402

SAMPLE = REPO / "samples" / "occlusion" / "video.mp4"
SAMPLE_BOX = "32,220,64,40"  # the first row of samples/occlusion/gt/gt.txt


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("video", nargs="?", default=str(SAMPLE))
    parser.add_argument("--init", default=SAMPLE_BOX, help="the target's box on frame 0: X,Y,W,H")
    parser.add_argument("--frames", type=int, default=0, help="track only the first N (0: all)")
    parser.add_argument("--json", type=Path, help="write the results document here")
    args = parser.parse_args()

    x, y, w, h = (float(v) for v in args.init.split(","))
    source = open_frames(args.video)
    if args.frames:
        frames = list(itertools.islice(source, args.frames))
        source = ArraySource(frames, fps=source.info.fps, name=source.info.name)
    params = make_params({"seed": 0})  # the `default` preset; any parameter may be set here
    doc = track_frames(source, params, init_xywh=(x, y, w, h))

    tracked = [f for f in doc["frames"] if any(t["state"] == "tracked" for t in f["tracks"])]
    last = doc["frames"][-1]["tracks"][0]
    print(f"{doc['video']['name']}: {len(doc['frames'])} frames tracked from box {args.init}")
    print(f"  target locked on in {len(tracked)} of {len(doc['frames'])} frames")
    print(f"  last box {last['box']} ({last['state']}, fitness {last['fitness']:.2f})")
    print(f"  {doc['timing']['ms_per_frame']:.1f} ms per frame")
    if args.json:
        args.json.write_text(json.dumps(doc))
        print(f"  results document in {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
