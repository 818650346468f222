"""Annotated clips decoded into memory, as the trackers and the studies take them.

A clip is decoded once (at most MAX_FRAMES_IN_MEMORY frames) and every tracker sees the same
frames, so decoding is in no one's ms/frame. A `SingleClip` also fixes where single-target
trackers start: the first scored ground-truth box.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .datasets import FrameTruth, Sequence
from .metrics import single_truth_arrays
from .protocols import Box

MAX_FRAMES_IN_MEMORY = 3000


@dataclass(frozen=True)
class SingleClip:
    """One target on decoded frames.

    frames: (H, W, 3) BGR uint8 each; start: index of the first scored gt box, `box` that box;
    truth_xywh: (N, 4) the target's gt box per frame; truth_valid: (N,) True where scored.
    """

    name: str
    frames: list[np.ndarray]
    start: int
    box: Box
    truth_xywh: np.ndarray
    truth_valid: np.ndarray


@dataclass(frozen=True)
class MultiClip:
    """Every target on decoded frames; truth: the gt boxes of each frame (as many as frames,
    or fewer if the annotation is shorter)."""

    name: str
    frames: list[np.ndarray]
    truth: tuple[FrameTruth, ...]

    def truth_pairs(self) -> list[list[tuple[int, Box]]]:
        """The scored gt boxes of each frame as (id, box) pairs: what a perfect tracker outputs."""
        out: list[list[tuple[int, Box]]] = []
        for frame in self.truth:
            s = frame.scored()
            out.append(
                [
                    (int(i), (float(b[0]), float(b[1]), float(b[2]), float(b[3])))
                    for i, b in zip(s.ids, s.boxes_xywh, strict=True)
                ]
            )
        return out


def load_frames(sequence: Sequence, max_frames: int | None = None) -> list[np.ndarray]:
    """Decode a clip once: at most `max_frames`, and never more than MAX_FRAMES_IN_MEMORY."""
    limit = min(max_frames or MAX_FRAMES_IN_MEMORY, MAX_FRAMES_IN_MEMORY)
    frames = []
    for index, frame in enumerate(sequence.open_frames()):
        if index >= limit:
            break
        frames.append(frame)
    return frames


def is_single_target(sequence: Sequence) -> bool:
    """OTB and VOT sequences, and MOT-layout clips with one identity (the `occlusion` sample)."""
    return sequence.kind == "single" or (
        sequence.kind == "multi" and len(sequence.track_ids()) == 1
    )


def single_clip(sequence: Sequence, frames: list[np.ndarray]) -> SingleClip | None:
    """The single-target clip of `sequence` on its decoded `frames`; None if no gt box is scored.

    A MOT-layout clip is scored on its one identity; the truth is cut to the frames decoded.
    """
    track_id = sequence.track_ids()[0] if sequence.kind == "multi" else None
    truth_xywh, truth_valid = single_truth_arrays(sequence.truth[: len(frames)], track_id)
    starts = np.flatnonzero(truth_valid)
    if not len(starts):
        return None
    start = int(starts[0])
    b = truth_xywh[start]
    box = (float(b[0]), float(b[1]), float(b[2]), float(b[3]))
    return SingleClip(sequence.name, frames, start, box, truth_xywh, truth_valid)


def identity_clips(
    sequence: Sequence, frames: list[np.ndarray], min_frames: int = 30
) -> list[SingleClip]:
    """Each identity of a MOT-layout `sequence` as a single-target clip on its decoded `frames`:
    from its first scored box to its last, if that spans at least `min_frames` frames (a
    crowd's people are single-target tests with occlusions and look-alikes; clip names are
    `<sequence>#<id>`)."""
    clips = []
    for track_id in sequence.track_ids():
        truth_xywh, truth_valid = single_truth_arrays(sequence.truth[: len(frames)], track_id)
        scored = np.flatnonzero(truth_valid)
        if not len(scored) or scored[-1] + 1 - scored[0] < min_frames:
            continue
        first, end = int(scored[0]), int(scored[-1]) + 1
        b = truth_xywh[first]
        clips.append(
            SingleClip(
                f"{sequence.name}#{track_id}",
                frames[first:end],
                0,
                (float(b[0]), float(b[1]), float(b[2]), float(b[3])),
                truth_xywh[first:end],
                truth_valid[first:end],
            )
        )
    return clips


def multi_clip(sequence: Sequence, frames: list[np.ndarray]) -> MultiClip:
    """The multi-target clip of `sequence` on its decoded `frames`."""
    return MultiClip(sequence.name, frames, tuple(sequence.truth[: len(frames)]))
