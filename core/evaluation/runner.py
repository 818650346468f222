"""Run trackers on annotated sequences and score them: the engine behind `psotrack eval`.

Every tracker sees the same decoded frames (clips.py) and, on single-target sequences, the
same start box: the first scored gt box. Multi-target sequences run every tracker that can
find targets by itself (psotrack without a start box, the linker peers, the gt replay); CDnet
sequences score every mask detector (psotrack's, OpenCV's raw KNN and MOG2). ms/frame is on
one thread (`cv2.setNumThreads(1)` is the caller's choice). Each sequence carries its split
(dev / report / unsplit, see splits.py) and the report ends with per-split means.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .clips import MultiClip, SingleClip, is_single_target, load_frames, multi_clip, single_clip
from .datasets import Sequence as Clip
from .datasets import find_sequences
from .peers import PeerUnavailable
from .records import (
    Environment,
    EvaluationReport,
    MotionResult,
    MultiResult,
    SequenceReport,
    SingleResult,
    StartBox,
)
from .runs import run_motion, run_multi, run_single
from .splits import SplitSummary, sequence_split, split_summary
from .studies import SWEEP_ITERATIONS, SWEEP_PARTICLES, ablation, error_text, sweep
from .trackers import TrackerSpec, parse_trackers

log = logging.getLogger(__name__)


@dataclass
class EvalOptions:
    """Bounds of a run: frame limits, CDnet scoring step, and which studies to include."""

    max_frames: int | None = None
    motion_frame_step: int = 1
    motion_max_frames: int | None = None
    sweep: bool = True
    ablation: bool = True
    ablation_multi: bool = True
    sweep_particles: tuple[int, ...] = SWEEP_PARTICLES
    sweep_iterations: tuple[int, ...] = SWEEP_ITERATIONS
    # Seeds of the single-target runs in the sweep and the ablation: scores are averaged
    # over them, ms/frame is the fastest of them.
    seeds: tuple[int, ...] = (0, 1, 2)
    ablation_fields: tuple[str, ...] | None = None  # None: every field where the presets differ
    notes: tuple[str, ...] = ()


def _option_notes(options: EvalOptions) -> list[str]:
    notes = []
    if options.max_frames:
        notes.append(f"every clip was cut to its first {options.max_frames} frames")
    if options.motion_frame_step > 1:
        notes.append(
            f"CDnet: every {options.motion_frame_step}-th frame of the temporal ROI was scored "
            "(the detector still saw every frame)"
        )
    if options.motion_max_frames:
        notes.append(
            f"CDnet: only the first {options.motion_max_frames} frames of the temporal ROI "
            f"were scored"
        )
    return notes


def _run_count(clips: Sequence[Clip], specs: Sequence[TrackerSpec]) -> int:
    runs = 0
    for clip in clips:
        if clip.kind == "motion":
            runs += sum(s.masks is not None for s in specs)
            continue
        if is_single_target(clip):
            runs += sum(s.single is not None for s in specs)
        if clip.kind == "multi":
            runs += sum(s.multi is not None for s in specs)
    return runs


def evaluate(
    paths: Sequence[str | Path],
    trackers: Iterable[str] | str | None,
    out_dir: str | Path,
    *,
    progress: bool = True,
    options: EvalOptions | None = None,
) -> EvaluationReport:
    """Run and score every tracker on every sequence under `paths`; write the report to `out_dir`.

    Writes report.md, report.json and PNG plots (report.py); returns the report.
    Raises ValueError for an unknown tracker name or a path with no annotated sequence.
    """
    from tqdm import tqdm

    from .report import write_report

    options = options or EvalOptions()
    specs = parse_trackers(trackers)
    clips: list[Clip] = []
    for path in paths:
        clips.extend(find_sequences(path))
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)

    notes = list(options.notes)
    notes += [f"{s.name} skipped: {s.unavailable}" for s in specs if s.unavailable]
    usable = [s for s in specs if not s.unavailable]
    notes += _option_notes(options)
    bar = tqdm(total=_run_count(clips, usable), disable=not progress, unit="run", desc="eval")

    report = EvaluationReport(
        generated_at=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        trackers=[s.name for s in specs],
        environment=_environment(),
        notes=notes,
        splits=SplitSummary(),  # filled in at the end
        sequences=[],
    )
    single_clips: list[SingleClip] = []
    multi_clips: list[MultiClip] = []
    for clip in clips:
        entry = SequenceReport(
            name=clip.name,
            kind=clip.kind,
            layout=clip.layout,
            split=sequence_split(clip.path),
            path=str(clip.path),
            frames=clip.frame_count,
            notes=list(clip.notes),
        )
        report.sequences.append(entry)
        if clip.kind == "motion":
            entry.temporal_roi = tuple(clip.temporal_roi or ())
            for spec in usable:
                if spec.masks is None:
                    entry.skipped[spec.name] = "not a motion detector"
                    continue
                bar.set_postfix_str(f"{clip.name} {spec.name}")
                try:
                    scores, ms = run_motion(
                        spec,
                        clip,
                        frame_step=options.motion_frame_step,
                        max_frames=options.motion_max_frames,
                    )
                    entry.motion[spec.name] = MotionResult(scores, ms)
                except Exception as error:  # a broken run must not lose the others' numbers
                    log.exception("%s on %s failed", spec.name, clip.name)
                    entry.skipped[spec.name] = f"failed: {error_text(error)}"
                bar.update()
            continue
        frames = load_frames(clip, options.max_frames)
        entry.frames_used = len(frames)
        if len(frames) < clip.frame_count:
            entry.notes.append(f"{len(frames)} of {clip.frame_count} frames used")
        if is_single_target(clip):
            single = single_clip(clip, frames)
            if single is None:
                entry.notes.append("no scored gt box: single-target scoring skipped")
            else:
                entry.start = StartBox(single.start, single.box)
                single_clips.append(single)
                _score_single(single, usable, entry, bar)
        if clip.kind == "multi":
            multi = multi_clip(clip, frames)
            multi_clips.append(multi)
            _score_multi(multi, usable, entry, bar)
    bar.close()

    if options.sweep and single_clips:
        report.sweep = sweep(
            single_clips,
            particles=options.sweep_particles,
            iterations=options.sweep_iterations,
            seeds=options.seeds,
            progress=progress,
        )
    if options.ablation and (single_clips or multi_clips):
        report.ablation = ablation(
            single_clips,
            multi_clips if options.ablation_multi else [],
            fields=options.ablation_fields,
            seeds=options.seeds,
            progress=progress,
        )
    report.splits = split_summary(s.to_dict() for s in report.sequences)
    write_report(report, out_dir)
    return report


def _score_single(
    clip: SingleClip, specs: Sequence[TrackerSpec], entry: SequenceReport, bar: Any
) -> None:
    for spec in specs:
        if spec.single is None:
            continue
        bar.set_postfix_str(f"{clip.name} {spec.name}")
        try:
            run = run_single(spec, clip)
            entry.single[spec.name] = SingleResult(run.scores(clip), run.ms_per_frame)
        except PeerUnavailable as error:
            entry.skipped[spec.name] = str(error)
        except Exception as error:  # a broken run must not lose the others' numbers
            log.exception("%s on %s failed", spec.name, clip.name)
            entry.skipped[spec.name] = f"failed: {error_text(error)}"
        bar.update()


def _score_multi(
    clip: MultiClip, specs: Sequence[TrackerSpec], entry: SequenceReport, bar: Any
) -> None:
    for spec in specs:
        if spec.multi is None:
            continue
        bar.set_postfix_str(f"{clip.name} {spec.name} (multi)")
        try:
            run = run_multi(spec, clip)
            entry.multi[spec.name] = MultiResult(run.scores(clip), run.ms_per_frame)
        except Exception as error:
            log.exception("%s on %s failed", spec.name, clip.name)
            entry.skipped[spec.name] = f"failed: {error_text(error)}"
        bar.update()


def _environment() -> Environment:
    import platform

    import cv2

    return Environment(
        python=platform.python_version(),
        numpy=np.__version__,
        opencv=cv2.__version__,
        opencv_threads=cv2.getNumThreads(),
        machine=platform.machine(),
        contrib_trackers=hasattr(cv2, "TrackerKCF_create") or hasattr(cv2, "legacy"),
    )
