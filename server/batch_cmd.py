"""`psotrack batch DIR_OR_GLOB`: track many clips, one job per clip, on an executor.

Every clip's results document goes to `--out/<clip>.json` (written atomically). A clip whose
JSON already exists there with `complete: true` is skipped, so an interrupted batch resumes
where it stopped. A progress bar over clips runs on stderr, and a table (clip, frames,
tracks, fps, status) is printed at the end. Exit code 0 when every clip is done or skipped,
1 when any failed, 2 for a usage problem.
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from core.frames import VIDEO_SUFFIXES
from core.params import ParamError, make_params, parse_assignment
from core.results import ResultsDocument

from .executor import make_executor
from .executor.spec import Executor, JobFailed, JobSpec
from .exits import EXIT_FAILED, EXIT_OK, fail
from .settings import check_engine
from .store import write_json_atomic
from .track_cmd import parse_init


@dataclass(frozen=True)
class Clip:
    """One clip of a batch: its file and the name its results are stored under."""

    path: Path
    name: str

    @property
    def out_name(self) -> str:
        return self.name + ".json"


@dataclass
class Outcome:
    clip: Clip
    status: str  # done, skipped, failed, cancelled
    frames: int = 0
    tracks: int = 0
    fps: float = 0.0
    error: str = ""


def find_clips(source: str) -> list[Clip]:
    """The video files of a folder (recursively), or the files a glob matches, sorted; each
    named by its path relative to the folder (or glob root) with '/' turned into '__'."""
    root = Path(source)
    if root.is_dir():
        files = sorted(
            p for p in root.rglob("*") if p.is_file() and p.suffix.lower() in VIDEO_SUFFIXES
        )
    else:
        files = sorted(Path(p) for p in glob.glob(source, recursive=True) if Path(p).is_file())
        root = Path(os.path.commonpath([str(p.parent) for p in files])) if files else root
    clips, seen = [], set()
    for path in files:
        name = str(path.relative_to(root).with_suffix("")).replace(os.sep, "__")
        if name in seen:  # clip.mp4 and clip.avi side by side
            name = str(path.relative_to(root)).replace(os.sep, "__")
        seen.add(name)
        clips.append(Clip(path, name))
    return clips


def already_done(path: Path) -> dict[str, Any] | None:
    """The results document at `path` if it exists and is complete, else None."""
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) and doc.get("complete") is True else None


def run_clips(
    executor: Executor,
    clips: list[Clip],
    out_dir: Path,
    params: dict[str, Any],
    *,
    init_xywh: tuple[float, float, float, float] | None = None,
    progress: bool = True,
    stop: threading.Event | None = None,
) -> list[Outcome]:
    """Track `clips` on `executor` (started), `capacity()` at a time; results to `out_dir`."""
    from tqdm import tqdm

    out_dir.mkdir(parents=True, exist_ok=True)
    stop = stop or threading.Event()
    outcomes: dict[Clip, Outcome] = {}
    todo = []
    for clip in clips:
        doc = already_done(out_dir / clip.out_name)
        if doc is None:
            todo.append(clip)
        else:
            outcomes[clip] = Outcome(
                clip,
                "skipped",
                doc.get("frames_done", len(doc.get("frames", ()))),
                len(doc.get("tracks", ())),
                float(doc.get("timing", {}).get("frames_per_second", 0.0)),
            )
    bar = tqdm(
        total=len(clips),
        initial=len(clips) - len(todo),
        unit="clip",
        disable=not progress,
        file=sys.stderr,
        desc="batch",
    )

    def one(clip: Clip, number: int) -> Outcome:
        if stop.is_set():
            return Outcome(clip, "cancelled")
        job_id = f"batch-{number}-{os.getpid()}-{clip.name}"
        try:
            spec = JobSpec(job_id, executor.video_ref(clip.path, clip.path.name), params, init_xywh)
            doc = executor.run(spec, lambda event: None, cancelled=stop.is_set)
        except (JobFailed, OSError) as error:
            return Outcome(clip, "failed", error=str(error))
        result = ResultsDocument.from_dict(doc)
        result = replace(result, video={**result.video, "name": clip.path.name})
        write_json_atomic(out_dir / clip.out_name, result.to_dict())
        status = "done" if result.complete else ("cancelled" if stop.is_set() else "failed")
        return Outcome(
            clip,
            status,
            len(result.frames),
            len(result.tracks),
            float(result.timing["frames_per_second"]),
            "" if status == "done" else str(result.stopped_reason or ""),
        )

    slots = max(1, min(executor.capacity(), len(todo) or 1))
    pool = ThreadPoolExecutor(slots, thread_name_prefix="psotrack-batch")
    futures = {pool.submit(one, clip, number): clip for number, clip in enumerate(todo)}
    try:
        for future in as_completed(futures):
            outcome = future.result()
            outcomes[outcome.clip] = outcome
            bar.update(1)
    except KeyboardInterrupt:
        stop.set()
        for job_number, clip in enumerate(todo):
            executor.cancel(f"batch-{job_number}-{os.getpid()}-{clip.name}")
        for future, clip in futures.items():
            outcomes.setdefault(
                clip, future.result() if not future.cancelled() else Outcome(clip, "cancelled")
            )
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        bar.close()
    return [outcomes.get(clip, Outcome(clip, "cancelled")) for clip in clips]


def summary_table(outcomes: list[Outcome]) -> str:
    """Plain-text table: clip, frames, tracks, fps (the tracker's), status."""
    rows = [
        (
            o.clip.name,
            str(o.frames),
            str(o.tracks),
            f"{o.fps:.1f}",
            o.status + (f": {o.error}" if o.error else ""),
        )
        for o in outcomes
    ]
    header = ("clip", "frames", "tracks", "fps", "status")
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(4)]
    lines = [
        "  ".join(
            [
                header[0].ljust(widths[0]),
                *(h.rjust(w) for h, w in zip(header[1:4], widths[1:4], strict=True)),
                header[4],
            ]
        )
    ]
    for row in rows:
        lines.append(
            "  ".join(
                [
                    row[0].ljust(widths[0]),
                    *(c.rjust(w) for c, w in zip(row[1:4], widths[1:4], strict=True)),
                    row[4],
                ]
            )
        )
    return "\n".join(lines)


def run_batch(args: argparse.Namespace) -> int:
    try:
        changes = dict(parse_assignment(a) for a in args.assignments)
        params = make_params(changes, preset=args.preset).to_dict()
    except ParamError as error:
        return fail("batch", str(error))
    try:
        engine = check_engine(args.engine)
        init = parse_init(args.init) if args.init else None
    except ValueError as error:
        return fail("batch", str(error))
    if args.workers < 1 or args.max_attempts < 1:
        return fail("batch", "--workers and --max-attempts must be at least 1")
    clips = find_clips(args.source)
    if not clips:
        return fail(
            "batch", f"no video files in {args.source!r} (looked for {', '.join(VIDEO_SUFFIXES)})"
        )
    executor = make_executor(
        engine,
        workers=args.workers,
        max_attempts=args.max_attempts,
        shared_dir=args.shared_dir,
        inline_max_bytes=max(0, int(args.inline_max_mb * 1024 * 1024)),
    )
    try:
        executor.start()
    except Exception as error:  # EngineError, or Dask's own while connecting
        return fail("batch", str(error))
    started = time.perf_counter()
    try:
        outcomes = run_clips(
            executor, clips, Path(args.out), params, init_xywh=init, progress=not args.quiet
        )
    finally:
        executor.close()
    print(summary_table(outcomes))
    counts = {
        s: sum(o.status == s for o in outcomes) for s in ("done", "skipped", "failed", "cancelled")
    }
    print(
        f"{len(outcomes)} clips in {time.perf_counter() - started:.1f} s on the {engine} engine: "
        + ", ".join(f"{n} {s}" for s, n in counts.items() if n)
        + f"; results in {args.out}"
    )
    return EXIT_OK if counts["failed"] == 0 and counts["cancelled"] == 0 else EXIT_FAILED
