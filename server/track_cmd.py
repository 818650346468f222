"""`psotrack track` and `psotrack params`: the offline tracker on the command line.

Imports only the core (tqdm unless --quiet, the drawing code only with --video), so the
command starts fast.
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from core import (
    PARAM_SPECS,
    PRESETS,
    DetectionTable,
    FrameUpdate,
    ParamError,
    VideoError,
    VideoInfo,
    make_params,
    open_frames,
    parse_assignment,
    preset_params,
    read_detections,
    results_to_mot,
    track_frames,
)

from .allocator import keep_freed_memory
from .exits import EXIT_OK, fail

if TYPE_CHECKING:
    from core.annotate import AnnotateOptions


def parse_init(text: str) -> tuple[float, float, float, float]:
    """`X,Y,W,H` in pixels; raises ValueError naming the problem."""
    parts = [p for p in text.replace(" ", "").split(",") if p]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise ValueError(f"--init must be X,Y,W,H in pixels, got {text!r}") from None
    if len(values) != 4:
        raise ValueError(f"--init must be X,Y,W,H in pixels, got {text!r}")
    if values[2] < 1 or values[3] < 1:
        raise ValueError(f"--init width and height must be >= 1 px, got {text!r}")
    return values[0], values[1], values[2], values[3]


def run_track(args: argparse.Namespace) -> int:
    keep_freed_memory()
    try:
        changes = dict(parse_assignment(a) for a in args.assignments)
        params = make_params(changes, preset=args.preset)
    except ParamError as error:
        return fail("track", str(error))
    try:
        init = parse_init(args.init) if args.init else None
    except ValueError as error:
        return fail("track", str(error))
    if init is not None and args.detections:
        return fail(
            "track",
            "--detections gives births to multi-target tracking; with --init one window "
            "is tracked and nothing is born: give one or the other",
        )
    detections: DetectionTable | None = None
    if args.detections:
        try:
            detections = read_detections(args.detections)
        except OSError as error:
            return fail(
                "track",
                f"--detections {args.detections}: cannot read it ({error.strerror or error})",
            )
        except ValueError as error:
            return fail("track", f"--detections: {error}")
    try:
        source = open_frames(args.video)
    except VideoError as error:
        return fail("track", str(error))
    info = source.info
    if init is not None and (
        init[0] + init[2] <= 0
        or init[1] + init[3] <= 0
        or init[0] >= info.width
        or init[1] >= info.height
    ):
        return fail(
            "track", f"--init box {list(init)} lies outside the {info.width}x{info.height} frame"
        )
    if detections is not None and info.frames and detections.frame_count > info.frames:
        return fail(
            "track",
            f"--detections {args.detections} has boxes on frame {detections.frame_count} "
            f"but {info.name} has {info.frames} frames: is it the file of another sequence?",
        )
    if detections is not None and params.births == "motion":
        return fail(
            "track",
            f"--detections {args.detections}: detections start tracks only with "
            "--set births=detector (or both); this run has births=motion",
        )

    try:
        video_options = _video_options(args)
    except ValueError as error:
        return fail("track", str(error))

    bar = _progress_bar(info, quiet=args.quiet)

    annotated: AnnotatedVideoOut | None = None
    if video_options is not None:
        try:
            annotated = AnnotatedVideoOut(args.video_out, video_options, info)
        except (OSError, ValueError) as error:
            return fail("track", f"--video {args.video_out}: cannot write it ({error})")

    video_failed: list[str] = []  # why the annotated video could not be written

    def on_frame(update: FrameUpdate, frame: Any) -> None:
        if annotated is not None and not video_failed:
            try:
                annotated.add(update, frame)
            except Exception as error:  # the encoder or the disk: stop, and say so below
                video_failed.append(str(error) or type(error).__name__)
        bar.update(1)

    started = time.perf_counter()
    try:
        doc = track_frames(
            source,
            params,
            init_xywh=init,
            on_frame=on_frame,
            detections=detections,
            should_stop=lambda: bool(video_failed),
        )
    except VideoError as error:
        return fail("track", str(error))
    finally:
        bar.close()
        if annotated is not None:
            try:
                annotated.close()
            except Exception as error:
                video_failed.append(str(error) or type(error).__name__)
    if video_failed:
        return fail("track", f"--video {args.video_out}: cannot write it ({video_failed[0]})")
    seconds = time.perf_counter() - started
    if args.json_out:
        Path(args.json_out).write_text(json.dumps(doc))
    if args.mot_out:
        Path(args.mot_out).write_text(results_to_mot(doc))
    if annotated is not None:
        print(f"{args.video_out}: {annotated.frames} frames at {info.fps:g} fps (H.264 MP4)")
    frames = doc["frames_done"]
    fps = frames / seconds if seconds > 0 else 0.0
    note = "" if doc["complete"] else f" (incomplete: {doc.get('stopped_reason')})"
    boxes = f", {len(detections)} boxes from {args.detections}" if detections is not None else ""
    print(
        f"{info.name}: {frames} frames, {len(doc['tracks'])} tracks, {fps:.1f} frames per second "
        f"(tracker alone {doc['timing']['frames_per_second']:.1f}){boxes}{note}"
    )
    return EXIT_OK


class _NoProgress:
    """--quiet: no bar, and tqdm (with the logging, email and socket modules it brings, about
    30 ms of start-up) is not imported."""

    def update(self, n: int = 1) -> None:
        pass

    def close(self) -> None:
        pass


def _progress_bar(info: VideoInfo, *, quiet: bool) -> Any:
    """The progress bar on stderr (tqdm), or one that draws nothing."""
    if quiet:
        return _NoProgress()
    from tqdm import tqdm

    # One process, one bar: a thread lock spares tqdm's default multiprocessing lock, whose
    # import costs about 0.1 s of start-up.
    tqdm.set_lock(threading.RLock())
    return tqdm(
        total=info.frames or None,
        unit="frame",
        file=sys.stderr,
        desc=info.name,
        leave=False,
    )


def _video_options(args: argparse.Namespace) -> AnnotateOptions | None:
    """The --video drawing options, or None without --video; ValueError for a bad one."""
    if not args.video_out:
        return None
    # Only with --video: a run without it never imports the drawing code.
    from core.annotate import MAX_TRAIL_FRAMES, AnnotateOptions

    if Path(args.video_out).suffix.lower() != ".mp4":
        raise ValueError(
            f"--video writes an MP4 file: give a name ending in .mp4, not {args.video_out!r}"
        )
    if not 0 <= args.trails <= MAX_TRAIL_FRAMES:
        raise ValueError(f"--trails must be in [0, {MAX_TRAIL_FRAMES}] frames, got {args.trails}")
    return AnnotateOptions(
        trail_frames=args.trails, ids=not args.no_ids, lost=not args.no_lost, swarm=args.swarm
    )


class AnnotatedVideoOut:
    """Draws each tracked frame as it comes (with its live swarm traces) and encodes it."""

    def __init__(self, path: str, options: AnnotateOptions, info: VideoInfo) -> None:
        from core.annotate import Annotator
        from core.video_out import H264Writer

        self._annotator = Annotator(options, (info.width, info.height))
        self._writer = H264Writer(path, info.width, info.height, info.fps)

    @property
    def frames(self) -> int:
        return self._writer.frames

    def add(self, update: FrameUpdate, frame: Any) -> None:
        tracks = [t.to_dict() for t in update.tracks]
        self._writer.write(self._annotator.draw(frame, update.index, tracks, update.swarms))

    def close(self) -> None:
        self._writer.close()


def run_params(args: argparse.Namespace) -> int:
    try:
        presets = [args.preset] if args.preset else sorted(PRESETS)
        values = {name: preset_params(name).to_dict() for name in presets}
    except ParamError as error:
        return fail("params", str(error))
    header = f"{'name':<22} {'range':<34} " + " ".join(f"{p:<16}" for p in presets) + " meaning"
    print(header)
    for name, spec in PARAM_SPECS.items():
        cells = " ".join(f"{values[p][name]!s:<16}" for p in presets)
        print(f"{name:<22} {spec.range_text():<34} {cells} {spec.description}")
    return EXIT_OK
