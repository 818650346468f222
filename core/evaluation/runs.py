"""One tracker on one clip: the loops every adapter is driven by, and their speed.

ms/frame is the wall-clock time of a tracker's whole run (its construction included) divided
by the frames it saw; a mask detector's is the time of its `apply` calls. Both are on whatever
OpenCV thread count the caller set.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from .clips import MultiClip, SingleClip
from .datasets import Sequence, read_mask
from .metrics import (
    FramePrediction,
    MaskCounts,
    MotionScores,
    MultiTargetScores,
    SingleTargetScores,
    mask_counts,
    motion_scores,
    score_multi,
    score_single,
)
from .protocols import Box, MaskDetector
from .trackers import TrackerSpec


@dataclass(frozen=True)
class SingleRun:
    """boxes: one per frame of the clip, None before the start frame and where none was given."""

    boxes: list[Box | None]
    ms_per_frame: float

    def scores(self, clip: SingleClip) -> SingleTargetScores:
        return score_single(self.boxes, clip.truth_xywh, clip.truth_valid)


@dataclass(frozen=True)
class MultiRun:
    """predictions: one per frame of the clip."""

    predictions: list[FramePrediction]
    ms_per_frame: float

    def scores(self, clip: MultiClip) -> MultiTargetScores:
        return score_multi(self.predictions, clip.truth)


def run_single(spec: TrackerSpec, clip: SingleClip) -> SingleRun:
    """Run `spec` from the clip's start frame, initialised on its start box."""
    if spec.single is None:
        raise ValueError(f"{spec.name} is not a single-target tracker")
    frames = clip.frames
    out: list[Box | None] = [None] * len(frames)
    begun = time.perf_counter()
    tracker = spec.single(clip)
    out[clip.start] = tracker.init(frames[clip.start], clip.box)
    for index in range(clip.start + 1, len(frames)):
        out[index] = tracker.update(frames[index])
    ms = 1000.0 * (time.perf_counter() - begun) / max(1, len(frames) - clip.start)
    return SingleRun(out, ms)


def run_multi(spec: TrackerSpec, clip: MultiClip) -> MultiRun:
    """Run `spec` over every frame of the clip without a start box."""
    if spec.multi is None:
        raise ValueError(f"{spec.name} is not a multi-target tracker")
    begun = time.perf_counter()
    tracker = spec.multi(clip)
    preds = [FramePrediction.from_pairs(tracker.update(frame)) for frame in clip.frames]
    ms = 1000.0 * (time.perf_counter() - begun) / max(1, len(clip.frames))
    return MultiRun(preds, ms)


def score_masks(
    detector: MaskDetector,
    sequence: Sequence,
    *,
    frame_step: int = 1,
    max_frames: int | None = None,
) -> tuple[MotionScores, float]:
    """Score a mask detector on a CDnet clip: every frame is fed to it (a background model
    needs them), every `frame_step`-th frame of the temporal ROI is scored. Returns the
    scores and the detector's ms per frame."""
    if sequence.temporal_roi is None:
        raise ValueError(f"{sequence.name} has no temporal ROI")
    first, last = sequence.temporal_roi
    if max_frames is not None:
        last = min(last, first + max_frames - 1)
    roi = read_mask(sequence.roi_path) if sequence.roi_path is not None else None
    counts = MaskCounts()
    scored = 0
    seconds = 0.0
    seen = 0
    for index, frame in enumerate(sequence.open_frames()):
        if index > last:
            break
        begun = time.perf_counter()
        mask = detector.apply(frame)
        seconds += time.perf_counter() - begun
        seen += 1
        if index >= first and (index - first) % frame_step == 0:
            counts = counts + mask_counts(mask, read_mask(sequence.mask_paths[index]), roi)
            scored += 1
    return motion_scores(counts, scored), 1000.0 * seconds / max(1, seen)


def run_motion(
    spec: TrackerSpec, sequence: Sequence, *, frame_step: int = 1, max_frames: int | None = None
) -> tuple[MotionScores, float]:
    """Score `spec`'s mask detector on a CDnet clip (see `score_masks`)."""
    if spec.masks is None:
        raise ValueError(f"{spec.name} has no motion detector")
    return score_masks(spec.masks(), sequence, frame_step=frame_step, max_frames=max_frames)
