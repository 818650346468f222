"""Scale-out: a batch of clips on 1 and 2 workers, local executor and Dask side by side.

    python benchmarks/bench_scaleout.py [--clips 8] [--frames 200] [--rounds 2] [--trap]

Generates `--clips` clips (three movers, 320x240), then per round, interleaved:

* serial in-process (`core.track_frames`, one clip after the other): the reference;
* N threads in this process (how the server ran jobs before each got a process);
* the local executor (a process per job) on 1 and 2 workers;
* Dask (LocalCluster, 1 and 2 single-threaded worker processes on 127.0.0.1);
* with `--trap`, Dask with the nanny's default MALLOC_TRIM_THRESHOLD_=65536, the setting
  that halved this workload's speed (what psotrack unsets).

Prints the best wall time over rounds, the speed-up of 2 workers over 1, and the median
per-frame tracker time inside the workers against in-process (`timing.ms_per_frame`).
Cluster start-up is not counted. The results of every mode are compared with the
in-process ones (same seed); every worker process runs a warm-up job first so that all of
them import the tracker at the same moment (a checkout edited meanwhile would differ).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO), str(REPO / "tests")]  # run from a checkout; tests/support.py

from support import results_equal  # noqa: E402

from core import make_params, open_frames, track_frames  # noqa: E402
from core.synth import render_scene, three_movers_scene, write_video  # noqa: E402
from server.batch_cmd import Clip, run_clips  # noqa: E402

PARAMS = make_params({"seed": 11}).to_dict()


def make_clips(root: Path, count: int, frames: int) -> list[Clip]:
    clips = []
    for number in range(count):
        scene = render_scene(three_movers_scene(320, 240, frames), seed=number)
        path = write_video(root / f"clip{number}.mp4", scene.frames, 25.0)
        clips.append(Clip(path, f"clip{number}"))
    return clips


def serial(clips: list[Clip]) -> tuple[float, list[dict[str, Any]]]:
    started = time.perf_counter()
    docs = [track_frames(open_frames(c.path), make_params(PARAMS)) for c in clips]
    return time.perf_counter() - started, docs


def threads(clips: list[Clip], workers: int) -> tuple[float, list[dict[str, Any]]]:
    docs: dict[int, dict[str, Any]] = {}
    todo = list(enumerate(clips))
    lock = threading.Lock()

    def work() -> None:
        while True:
            with lock:
                if not todo:
                    return
                number, clip = todo.pop(0)
            docs[number] = track_frames(open_frames(clip.path), make_params(PARAMS))

    started = time.perf_counter()
    pool = [threading.Thread(target=work) for _ in range(workers)]
    for t in pool:
        t.start()
    for t in pool:
        t.join()
    return time.perf_counter() - started, [docs[i] for i in range(len(clips))]


def on_executor(executor: Any, clips: list[Clip], out: Path) -> tuple[float, list[dict[str, Any]]]:
    import json
    import shutil

    shutil.rmtree(out, ignore_errors=True)
    started = time.perf_counter()
    outcomes = run_clips(executor, clips, out, PARAMS, progress=False)
    seconds = time.perf_counter() - started
    bad = [o for o in outcomes if o.status != "done"]
    if bad:
        raise SystemExit(f"{executor.name}: {bad}")
    return seconds, [json.loads((out / c.out_name).read_text()) for c in clips]


def dask_executor(workers: int, *, trap: bool = False) -> Any:
    from server.executor.dask import DaskExecutor

    # trap: what Dask's nanny sets by default, which psotrack unsets.
    config = {"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": 65536} if trap else None
    executor = DaskExecutor(None, workers=workers, max_attempts=3, config=config)
    before = os.environ.get("MALLOC_TRIM_THRESHOLD_")
    executor.start()
    # A LocalCluster's nannies live in this process and set pre-spawn-environ here too
    # ("poisoning the process running the Nanny", says Dask): undo it for the other rows.
    if before is None:
        os.environ.pop("MALLOC_TRIM_THRESHOLD_", None)
    else:
        os.environ["MALLOC_TRIM_THRESHOLD_"] = before
    return executor


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clips", type=int, default=8)
    parser.add_argument("--frames", type=int, default=200)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument(
        "--trap", action="store_true", help="also run Dask with the nanny's default malloc setting"
    )
    parser.add_argument("--no-dask", action="store_true")
    args = parser.parse_args()

    from server.executor.local import LocalExecutor

    tmp = Path(tempfile.mkdtemp(prefix="psotrack-bench-"))
    clips = make_clips(tmp, args.clips, args.frames)
    local = {n: LocalExecutor(workers=n, max_attempts=1) for n in (1, 2)}
    for executor in local.values():
        executor.start()
        # The forkserver starts with this process's environment, before any Dask cluster.
        on_executor(executor, clips[:1], tmp / "warm-up")
    dask: dict[str, Any] = {}
    if not args.no_dask:
        try:
            dask = {"dask 1": dask_executor(1), "dask 2": dask_executor(2)}
            if args.trap:
                dask["trap 1"], dask["trap 2"] = (
                    dask_executor(1, trap=True),
                    dask_executor(2, trap=True),
                )
        except ImportError:
            print(
                "dask not installed: Dask rows skipped (pip install 'dask[distributed]')",
                file=sys.stderr,
            )

    # Every process imports the tracker now, so that all of them run the same code.
    for executor in dask.values():
        on_executor(executor, clips[:1], tmp / "warm-up")

    runs: dict[str, list[float]] = {}
    same: dict[str, bool] = {}
    ms: dict[str, list[float]] = {}
    reference: list[dict[str, Any]] | None = None
    modes: list[tuple[str, Any]] = [
        ("serial in-process", lambda: serial(clips)),
        ("threads 1", lambda: threads(clips, 1)),
        ("threads 2", lambda: threads(clips, 2)),
        ("local 1", lambda: on_executor(local[1], clips, tmp / "out")),
        ("local 2", lambda: on_executor(local[2], clips, tmp / "out")),
    ] + [(name, lambda ex=ex: on_executor(ex, clips, tmp / "out")) for name, ex in dask.items()]
    try:
        for round_number in range(args.rounds):
            for name, run in modes:
                seconds, docs = run()
                if reference is None:
                    reference = docs
                same[name] = same.get(name, True) and all(
                    results_equal({**a, "video": {}}, {**b, "video": {}})
                    for a, b in zip(docs, reference, strict=True)
                )
                runs.setdefault(name, []).append(seconds)
                ms.setdefault(name, []).extend(d["timing"]["ms_per_frame"] for d in docs)
                print(f"round {round_number + 1} {name:<18} {seconds:6.2f} s", file=sys.stderr)
    finally:
        for executor in [*local.values(), *dask.values()]:
            executor.close()

    base_ms = statistics.median(ms["serial in-process"])
    print(
        f"\n{args.clips} clips x {args.frames} frames (320x240, three movers), "
        f"best of {args.rounds} round(s), {os.cpu_count()} CPUs; "
        f"load average now {os.getloadavg()[0]:.1f}\n"
    )
    print(
        "| engine | workers | batch wall s | speed-up 2 vs 1 worker | speed-up vs serial | "
        "tracker ms/frame (median) | vs in-process | results = in-process |"
    )
    print("|---|---|---|---|---|---|---|---|")
    serial_s = min(runs["serial in-process"])
    print(f"| serial in-process | - | {serial_s:.2f} | - | 1.00 | {base_ms:.2f} | 1.00 | - |")
    for family in ("threads", "local", "dask", "trap"):
        one, two = f"{family} 1", f"{family} 2"
        if one not in runs:
            continue
        label = {
            "threads": "server threads (in-process)",
            "local": "local executor (process per job)",
            "dask": "Dask LocalCluster",
            "trap": "Dask, nanny default MALLOC_TRIM_THRESHOLD_",
        }[family]
        for name, workers in ((one, 1), (two, 2)):
            wall = min(runs[name])
            speed = f"{min(runs[one]) / wall:.2f}" if workers == 2 else "-"
            m = statistics.median(ms[name])
            print(
                f"| {label} | {workers} | {wall:.2f} | {speed} | {serial_s / wall:.2f} | {m:.2f} | "
                f"{m / base_ms:.2f} | {'yes' if same[name] else 'NO'} |"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
