"""Value types that flow between the tracker's stages and out to its users."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, Protocol

import numpy as np

from .params import TrackerParams

TrackState = Literal["tracked", "lost"]


@dataclass(frozen=True)
class Detections:
    """Object boxes from one frame, with the motion detector's masks when it made them.

    boxes_xywh: (K, 4) float64, top-left corner, width, height in pixels.
    areas_px: (K,) foreground pixel count of each blob.
    foreground_mask: (H, W) uint8 0/255 moving pixels, or None (not from a motion detector).
    changed_mask: (H, W) uint8 0/255 pixels that changed over the last two frames, or None.
    """

    boxes_xywh: np.ndarray
    areas_px: np.ndarray
    foreground_mask: np.ndarray | None = None
    changed_mask: np.ndarray | None = None

    @staticmethod
    def empty() -> Detections:
        return Detections(np.zeros((0, 4)), np.zeros(0))

    def __len__(self) -> int:
        return len(self.boxes_xywh)


@dataclass(frozen=True)
class TrackOutput:
    """One track in one frame. Only `tracked` boxes count as output."""

    track_id: int
    box_xywh: tuple[float, float, float, float]
    fitness: float
    state: TrackState

    def to_dict(self) -> dict[str, object]:
        return {
            "id": self.track_id,
            "box": [round(v, 2) for v in self.box_xywh],
            "fitness": round(self.fitness, 4),
            "state": self.state,
        }


@dataclass(frozen=True)
class SwarmTrace:
    """One track's PSO search in one frame, for the viewer and for explaining a decision.

    positions_xywh: (T+1, N, 4) every particle's window at each iteration (0 = scattered).
    fitness: (T+1, N) fitness of those windows.
    best_xywh: (N, 4) personal bests after the last iteration; best_fitness: (N,).
    candidates: indices of the personal bests that passed `fitness_threshold`.
    chosen: index of the candidate the Bayes filter picked, or -1 when none passed.
    search_xywh: the region the particles were confined to.
    """

    track_id: int
    positions_xywh: np.ndarray
    fitness: np.ndarray
    best_xywh: np.ndarray
    best_fitness: np.ndarray
    candidates: np.ndarray
    chosen: int
    search_xywh: tuple[float, float, float, float]


@dataclass(frozen=True)
class FrameUpdate:
    """What the tracker did with one frame."""

    index: int
    tracks: tuple[TrackOutput, ...]
    swarms: tuple[SwarmTrace, ...]
    detections: Detections
    params: TrackerParams
    ended_track_ids: tuple[int, ...] = field(default=())


class TrackLike(Protocol):
    """What the pure stages read of a track (the tracker's mutable `_Track`); they never write it.

    centre, size, velocity, last_centre, reference_size, first_centre (where it was born):
    (2,) pixels (per frame); model: the hue reference histogram (n_bins,); reference_box:
    xyxy of the box it was taken from.
    """

    track_id: int
    centre: np.ndarray
    size: np.ndarray
    velocity: np.ndarray
    model: np.ndarray
    reference_box: tuple[int, int, int, int]
    first_frame: int
    first_centre: np.ndarray
    last_centre: np.ndarray
    reference_size: np.ndarray
    lost_frames: int
    fitness: float
    typical_fitness: float
    still_frames: int
    unchanged_frames: int
    tracked: bool
    from_detector: bool
    detector_misses: int

    def box_xywh(self) -> np.ndarray: ...


@dataclass(frozen=True)
class SearchResult:
    """One track's search in one frame: its trace, the chosen window (cx, cy, w, h) or None
    when no candidate passed, that window's fitness (the best one when none passed), the
    target's shift per frame, and the chosen window's histogram counts for a model update."""

    trace: SwarmTrace
    window_cxcywh: np.ndarray | None
    fitness: float
    motion: np.ndarray = field(default_factory=lambda: np.zeros(2))
    model_counts: np.ndarray | None = None


@dataclass(frozen=True)
class TrackFix:
    """A track's state after one frame's search, for the tracker to store.

    centre, size, velocity, last_centre, reference_size: (2,) pixels (per frame);
    learn: whether the track's appearance model learns from this frame's window.
    """

    centre: np.ndarray
    size: np.ndarray
    velocity: np.ndarray
    last_centre: np.ndarray
    reference_size: np.ndarray
    lost_frames: int
    tracked: bool
    fitness: float
    typical_fitness: float
    learn: bool = False
