"""The `psotrack` command: track, serve, eval, batch.

Heavy imports happen inside each subcommand, so `psotrack track` starts without loading
the web stack.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from .exits import EXIT_USAGE


def _add_param_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--preset", default="default", help="parameter preset: default or paper")
    parser.add_argument(
        "--set",
        dest="assignments",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="override one parameter (repeatable); see `psotrack params`",
    )


def _add_engine_options(parser: argparse.ArgumentParser, *, workers_help: str) -> None:
    parser.add_argument(
        "--engine",
        default="local",
        metavar="local|dask|tcp://HOST:PORT",
        help="where jobs run: this machine (default), a Dask LocalCluster on 127.0.0.1 "
        "(dask), or the Dask scheduler at an address (needs psotrack[dask])",
    )
    parser.add_argument("--workers", type=int, default=2, help=workers_help)
    parser.add_argument(
        "--max-attempts",
        type=int,
        default=3,
        help="attempts a job gets when its worker dies (1 = fail at the first loss); "
        "a remote scheduler uses its own distributed.scheduler.allowed-failures",
    )
    parser.add_argument(
        "--shared-dir",
        default=None,
        metavar="DIR",
        help="a folder every Dask worker reads at the same path; clips under it are "
        "sent by path, others (up to --inline-max-mb) with the job",
    )
    parser.add_argument(
        "--inline-max-mb",
        type=float,
        default=64.0,
        help="largest clip sent to remote workers with the job",
    )


# Commands that must start fast: they never need `eval`'s options, whose module imports
# scipy (about 0.4 s of a `psotrack track` process, half its start-up).
FAST_COMMANDS = ("track", "params")


def _one_blas_thread() -> None:
    """numpy's OpenBLAS on one thread, unless the environment chose: set before numpy loads.
    A track process asks BLAS only for products of a few dozen numbers, which run on one
    thread anyway, but each idle BLAS thread spins for a while at start-up and after calls:
    with one per core, a `psotrack track` process spent about 0.05 s of CPU so."""
    if "numpy" not in sys.modules:
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def build_parser(*, eval_options: bool = True) -> argparse.ArgumentParser:
    """The command line; without `eval_options`, `eval` is listed but its options are not read."""
    parser = argparse.ArgumentParser(prog="psotrack", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    track = sub.add_parser("track", help="track a video file or a folder of frames offline")
    track.add_argument(
        "video", help="video file, or a folder of image files (e.g. an OTB img/ folder)"
    )
    track.add_argument(
        "--init", metavar="X,Y,W,H", help="track this window from the first frame (single target)"
    )
    track.add_argument(
        "--json", dest="json_out", metavar="OUT.json", help="write the results document"
    )
    track.add_argument("--mot", dest="mot_out", metavar="OUT.txt", help="write MOTChallenge text")
    track.add_argument(
        "--detections",
        metavar="DET.txt",
        help="boxes from an outside detector, MOTChallenge det.txt "
        "(frame,-1,x,y,w,h,score,...; frames from 1): births from them as the "
        "births parameter says; not with --init",
    )
    track.add_argument("--quiet", action="store_true", help="no progress bar")
    video = track.add_argument_group("annotated video (--video)")
    video.add_argument(
        "--video",
        dest="video_out",
        metavar="OUT.mp4",
        help="write the clip with the results drawn on it: H.264 MP4 at the clip's frame rate",
    )
    video.add_argument(
        "--trails",
        type=int,
        default=40,
        metavar="FRAMES",
        help="frames of each track's path to draw (0: no trails; default 40)",
    )
    video.add_argument("--no-ids", action="store_true", help="no id labels on the boxes")
    video.add_argument("--no-lost", action="store_true", help="do not draw lost tracks (dashed)")
    video.add_argument(
        "--swarm", action="store_true", help="draw every particle's window, faint (the PSO search)"
    )
    _add_param_options(track)

    params = sub.add_parser("params", help="list every parameter with its range and preset values")
    params.add_argument("--preset", default=None)

    serve = sub.add_parser("serve", help="start the REST API, web UI and live viewer")
    serve.add_argument("--host", default="127.0.0.1")
    serve.add_argument("--port", type=int, default=8000)
    serve.add_argument("--viewer-port", type=int, default=8080)
    serve.add_argument("--data-dir", default=None, help="uploads, results and the job store")
    _add_engine_options(
        serve,
        workers_help="jobs tracked at the same time (LocalCluster workers with --engine dask)",
    )
    serve.add_argument(
        "--max-jobs",
        type=int,
        default=16,
        help="live (queued or running) jobs at once; one more is refused with 429",
    )
    serve.add_argument("--max-upload-mb", type=float, default=500.0)
    serve.add_argument(
        "--max-detections-mb",
        type=float,
        default=32.0,
        help="largest detections file (det.txt) a job can be created with",
    )
    serve.add_argument(
        "--max-video-pixels",
        type=int,
        default=4096 * 4096,
        help="most pixels (width x height) of an uploaded video's frame",
    )
    serve.add_argument(
        "--max-video-size",
        default="4096x4096",
        metavar="WxH",
        help="largest frame width and height of an uploaded video",
    )
    serve.add_argument(
        "--max-video-frames", type=int, default=100_000, help="most frames of an uploaded video"
    )
    serve.add_argument(
        "--max-video-duration-s",
        type=float,
        default=6 * 3600.0,
        help="longest uploaded video (frames / fps)",
    )
    serve.add_argument(
        "--max-video-bit-depth",
        type=int,
        default=10,
        help="deepest colour samples of an uploaded video, in bits (10: HDR phone video)",
    )
    serve.add_argument(
        "--decode-memory-mb",
        type=float,
        default=512.0,
        help="decoded bytes (width x height x 3 x frames in flight) of the decodes "
        "running at once; more are answered 503 with Retry-After",
    )
    serve.add_argument(
        "--job-memory-mb",
        type=float,
        default=None,
        help="address space (RLIMIT_AS) of each local job's process; a job over it fails "
        "alone (default: sized from the video limits, 1984 with theirs; 0: no limit)",
    )
    serve.add_argument(
        "--token", default=None, help="access token (required off loopback; or PSOTRACK_TOKEN)"
    )
    serve.add_argument(
        "--no-demo", action="store_true", help="do not start a job on the default sample"
    )
    serve.add_argument("--no-viewer", action="store_true", help="do not start the viser viewer")
    serve.add_argument(
        "--allow-stream-hosts",
        action="append",
        default=[],
        metavar="LIST",
        help="what POST /api/streams may open, comma-separated: host names, IP addresses, "
        "CIDR networks (10.0.0.0/24), 'device' or 'device:N' (local cameras), 'file:/folder'; "
        "live streams are off without it",
    )
    serve.add_argument(
        "--stream-window-frames",
        type=int,
        default=3000,
        help="frames of results a live stream job keeps (older ones are let go)",
    )
    serve.add_argument(
        "--max-streams", type=int, default=4, help="live stream jobs at once; one more is 429"
    )

    batch = sub.add_parser("batch", help="track many clips, one job each, resumable")
    batch.add_argument(
        "source",
        metavar="DIR_OR_GLOB",
        help="a folder (its video files, recursively) or a glob such as 'clips/*.mp4'",
    )
    batch.add_argument(
        "--out", default="psotrack-batch", help="folder for one results JSON per clip"
    )
    batch.add_argument(
        "--init", metavar="X,Y,W,H", help="track this window from the first frame of every clip"
    )
    batch.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_engine_options(
        batch,
        workers_help="clips tracked at the same time (LocalCluster workers with --engine dask)",
    )
    _add_param_options(batch)

    evaluate = sub.add_parser("eval", help="score trackers on annotated sequences")
    if eval_options:
        from .eval_cmd import add_eval_arguments

        add_eval_arguments(evaluate)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    eval_options = not argv or argv[0] not in FAST_COMMANDS
    args = build_parser(eval_options=eval_options).parse_args(argv)
    if args.command == "track":
        _one_blas_thread()
        from .track_cmd import run_track

        return run_track(args)
    if args.command == "params":
        from .track_cmd import run_params

        return run_params(args)
    if args.command == "serve":
        from .serve_cmd import run_serve

        return run_serve(args)
    if args.command == "batch":
        from .batch_cmd import run_batch

        return run_batch(args)
    if args.command == "eval":
        from .eval_cmd import run_eval

        return run_eval(args)
    print(f"psotrack: unknown command {args.command}", file=sys.stderr)
    return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
