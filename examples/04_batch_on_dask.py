"""Track many clips at once on a local Dask cluster, one task per clip, with the library.

    python examples/04_batch_on_dask.py                       # both samples, 2 workers
    python examples/04_batch_on_dask.py CLIP... [--workers N] [--frames N] [--out DIR]

A `LocalCluster` of single-threaded worker processes (one per core is the most that helps:
the tracker is single-threaded) runs `track_clip` on each clip; the results documents come
back to this process and are printed as a table, or written to --out as CLIP.json. The same
seed gives the same document on any worker. `psotrack batch 'clips/*.mp4' --engine dask`
does this with resumption, retries and remote clusters (`--engine tcp://HOST:PORT`).
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))  # run from a checkout without installing

SAMPLES = [REPO / "samples" / name / "video.mp4" for name in ("occlusion", "three_movers")]


def track_clip(path: str, params: dict[str, Any], frames: int) -> dict[str, Any]:
    """Runs on a worker: the results document of `path` (its first `frames`, 0: all)."""
    from core import ArraySource, make_params, open_frames, track_frames

    source = open_frames(path)
    if frames:
        kept = list(itertools.islice(source, frames))
        source = ArraySource(kept, fps=source.info.fps, name=source.info.name)
    return track_frames(source, make_params(params))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("clips", nargs="*", default=[str(p) for p in SAMPLES])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--frames", type=int, default=0, help="track only the first N (0: all)")
    parser.add_argument("--out", type=Path, help="write each results document here as NAME.json")
    args = parser.parse_args()

    from distributed import Client, LocalCluster

    params = {"seed": 0}  # multi-target (motion births), the `default` preset
    started = time.perf_counter()
    with (
        LocalCluster(
            n_workers=args.workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
        ) as cluster,
        Client(cluster) as client,
    ):
        # Workers import the core from this checkout too.
        client.run(sys.path.insert, 0, str(REPO))
        futures = client.map(track_clip, args.clips, params=params, frames=args.frames, pure=False)
        docs = client.gather(futures)
    elapsed = time.perf_counter() - started

    print(f"{'clip':<40} {'frames':>6} {'tracks':>6} {'fps':>6}")
    for clip, doc in zip(args.clips, docs, strict=True):
        name = Path(clip).parent.name if Path(clip).name == "video.mp4" else Path(clip).stem
        fps = doc["timing"]["frames_per_second"]
        print(f"{name:<40} {len(doc['frames']):>6} {len(doc['tracks']):>6} {fps:>6.1f}")
        if args.out:
            args.out.mkdir(parents=True, exist_ok=True)
            (args.out / f"{name}.json").write_text(json.dumps(doc))
    print(f"{len(docs)} clips in {elapsed:.1f} s on {args.workers} Dask workers")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
