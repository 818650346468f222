"""`psotrack track` and `psotrack params`: the offline tracker on the command line.

Imports only the core (and tqdm), so the command starts fast.
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from pathlib import Path
from typing import Any

from core import (
    PARAM_SPECS,
    PRESETS,
    DetectionTable,
    FrameUpdate,
    ParamError,
    VideoError,
    make_params,
    open_frames,
    parse_assignment,
    preset_params,
    read_detections,
    results_to_mot,
    track_frames,
)

EXIT_USAGE = 2


def _fail(message: str) -> int:
    print(f"psotrack: error: {message}", file=sys.stderr)
    return EXIT_USAGE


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
    try:
        changes = dict(parse_assignment(a) for a in args.assignments)
        params = make_params(changes, preset=args.preset)
    except ParamError as error:
        return _fail(str(error))
    try:
        init = parse_init(args.init) if args.init else None
    except ValueError as error:
        return _fail(str(error))
    if init is not None and args.detections:
        return _fail(
            "--detections gives births to multi-target tracking; with --init one window "
            "is tracked and nothing is born: give one or the other"
        )
    detections: DetectionTable | None = None
    if args.detections:
        try:
            detections = read_detections(args.detections)
        except OSError as error:
            return _fail(
                f"--detections {args.detections}: cannot read it ({error.strerror or error})"
            )
        except ValueError as error:
            return _fail(f"--detections: {error}")
    try:
        source = open_frames(args.video)
    except VideoError as error:
        return _fail(str(error))
    info = source.info
    if init is not None and (
        init[0] + init[2] <= 0
        or init[1] + init[3] <= 0
        or init[0] >= info.width
        or init[1] >= info.height
    ):
        return _fail(f"--init box {list(init)} lies outside the {info.width}x{info.height} frame")
    if detections is not None and info.frames and detections.frame_count > info.frames:
        return _fail(
            f"--detections {args.detections} has boxes on frame {detections.frame_count} "
            f"but {info.name} has {info.frames} frames: is it the file of another sequence?"
        )
    if detections is not None and params.births == "motion":
        return _fail(
            f"--detections {args.detections}: detections start tracks only with "
            "--set births=detector (or both); this run has births=motion"
        )

    from tqdm import tqdm

    # One process, one bar: a thread lock spares tqdm's default multiprocessing lock, whose
    # import costs about 0.1 s of start-up.
    tqdm.set_lock(threading.RLock())
    bar = tqdm(
        total=info.frames or None,
        unit="frame",
        disable=args.quiet,
        file=sys.stderr,
        desc=info.name,
        leave=False,
    )

    def on_frame(update: FrameUpdate, _frame: Any) -> None:
        bar.update(1)

    started = time.perf_counter()
    try:
        doc = track_frames(source, params, init_xywh=init, on_frame=on_frame, detections=detections)
    except VideoError as error:
        bar.close()
        return _fail(str(error))
    bar.close()
    seconds = time.perf_counter() - started
    if args.json_out:
        Path(args.json_out).write_text(json.dumps(doc))
    if args.mot_out:
        Path(args.mot_out).write_text(results_to_mot(doc))
    frames = doc["frames_done"]
    fps = frames / seconds if seconds > 0 else 0.0
    note = "" if doc["complete"] else f" (incomplete: {doc.get('stopped_reason')})"
    boxes = f", {len(detections)} boxes from {args.detections}" if detections is not None else ""
    print(
        f"{info.name}: {frames} frames, {len(doc['tracks'])} tracks, {fps:.1f} frames per second "
        f"(tracker alone {doc['timing']['frames_per_second']:.1f}){boxes}{note}"
    )
    return 0


def run_params(args: argparse.Namespace) -> int:
    try:
        presets = [args.preset] if args.preset else sorted(PRESETS)
        values = {name: preset_params(name).to_dict() for name in presets}
    except ParamError as error:
        return _fail(str(error))
    header = f"{'name':<22} {'range':<34} " + " ".join(f"{p:<16}" for p in presets) + " meaning"
    print(header)
    for name, spec in PARAM_SPECS.items():
        cells = " ".join(f"{values[p][name]!s:<16}" for p in presets)
        print(f"{name:<22} {spec.range_text():<34} {cells} {spec.description}")
    return 0
