"""psotrack and the ground-truth replay as evaluation adapters, and the one registry of names.

A tracker named on the command line becomes a `TrackerSpec`: factories for what it can be
scored as (single target, multi target, foreground masks). psotrack can be all three; the
OpenCV peers (core/evaluation/peers.py) are single-target, the linkers multi-target, KNN and
MOG2 mask detectors, and `gt` replays the ground truth (a sanity check that must score 1).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from ..motion import MotionDetector
from ..params import TrackerParams, make_params, parse_assignment, preset_params
from ..tracker import Tracker
from ..types import FrameUpdate
from .clips import MultiClip, SingleClip
from .peers import (
    LINKER_PEERS,
    MOTION_PEERS,
    SINGLE_PEERS,
    BackgroundSubtractorPeer,
    make_linker_peer,
    make_peer,
    peer_availability,
)
from .protocols import Box, MaskDetector, MultiTracker, SingleTracker

SingleFactory = Callable[[SingleClip], SingleTracker]
MultiFactory = Callable[[MultiClip], MultiTracker]
MaskFactory = Callable[[], MaskDetector]

DEFAULT_TRACKERS = (
    "psotrack:default",
    "psotrack:paper",
    "camshift",
    "meanshift",
    "mil",
    "kcf",
    "csrt",
    "mosse",
    "iou-linker",
    "hog-linker",
    "knn",
    "mog2",
)


# ---------------------------------------------------------------------------------------------
# psotrack


def _reported_box(box_xywh: tuple[float, float, float, float]) -> Box:
    """The box as the results document reports it (2 decimals), so the scores are those of
    what `psotrack track` writes."""
    x, y, w, h = (float(round(v, 2)) for v in box_xywh)
    return x, y, w, h


def _tracked_pairs(update: FrameUpdate) -> list[tuple[int, Box]]:
    return [(t.track_id, _reported_box(t.box_xywh)) for t in update.tracks if t.state == "tracked"]


class PsotrackSingle:
    """psotrack's `Tracker` from the start box: the box of its first track while that is
    tracked, else the first tracked box of the frame."""

    def __init__(self, params: TrackerParams) -> None:
        self.params = params
        self._tracker: Tracker | None = None
        self._track_id: int | None = None

    def init(self, frame_bgr: np.ndarray, box_xywh: Box) -> Box | None:
        height, width = frame_bgr.shape[:2]
        self._tracker = Tracker(self.params, frame_size=(width, height), init_xywh=box_xywh)
        update = self._tracker.update(frame_bgr)
        self._track_id = update.tracks[0].track_id if update.tracks else None
        return self._choose(update)

    def update(self, frame_bgr: np.ndarray) -> Box | None:
        if self._tracker is None:
            raise RuntimeError("psotrack: update() before init()")
        return self._choose(self._tracker.update(frame_bgr))

    def _choose(self, update: FrameUpdate) -> Box | None:
        pairs = _tracked_pairs(update)
        chosen = [b for i, b in pairs if i == self._track_id] or [b for _, b in pairs[:1]]
        return chosen[0] if chosen else None


class PsotrackMulti:
    """psotrack's `Tracker` without a start box: every tracked box of each frame."""

    def __init__(self, params: TrackerParams) -> None:
        self.params = params
        self._tracker: Tracker | None = None

    def update(self, frame_bgr: np.ndarray) -> list[tuple[int, Box]]:
        if self._tracker is None:  # the frame size comes with the first frame
            height, width = frame_bgr.shape[:2]
            self._tracker = Tracker(self.params, frame_size=(width, height))
        return _tracked_pairs(self._tracker.update(frame_bgr))


class PsotrackMasks:
    """psotrack's motion detector (configured by its params): its cleaned foreground mask."""

    def __init__(self, params: TrackerParams) -> None:
        self._detector = MotionDetector(params)

    def apply(self, frame_bgr: np.ndarray) -> np.ndarray:
        self._detector.apply(frame_bgr)
        mask = self._detector.foreground_mask
        return mask if mask is not None else np.zeros(frame_bgr.shape[:2], np.uint8)


# ---------------------------------------------------------------------------------------------
# Ground-truth replay


class GroundTruthSingle:
    """Outputs the clip's gt box of each frame (whatever its validity)."""

    def __init__(self, clip: SingleClip) -> None:
        self._boxes = clip.truth_xywh
        self._start = clip.start
        self._next = clip.start

    def _box(self) -> Box | None:
        index, self._next = self._next, self._next + 1
        if index >= len(self._boxes):
            return None
        b = self._boxes[index]
        return float(b[0]), float(b[1]), float(b[2]), float(b[3])

    def init(self, frame_bgr: np.ndarray, box_xywh: Box) -> Box | None:
        self._next = self._start  # where the runner starts every tracker on this clip
        return self._box()

    def update(self, frame_bgr: np.ndarray) -> Box | None:
        return self._box()


class GroundTruthMulti:
    """Outputs the clip's scored gt boxes of each frame."""

    def __init__(self, clip: MultiClip) -> None:
        self._pairs = clip.truth_pairs()
        self._next = 0

    def update(self, frame_bgr: np.ndarray) -> list[tuple[int, Box]]:
        index, self._next = self._next, self._next + 1
        return self._pairs[index] if index < len(self._pairs) else []


# ---------------------------------------------------------------------------------------------
# The registry


@dataclass(frozen=True)
class TrackerSpec:
    """A tracker named on the command line: a factory per kind of clip it can be scored on
    (None where it cannot), psotrack's parameters, and why this build cannot run it."""

    name: str
    single: SingleFactory | None = None
    multi: MultiFactory | None = None
    masks: MaskFactory | None = None
    params: TrackerParams | None = None
    unavailable: str | None = None


def psotrack_spec(name: str, params: TrackerParams) -> TrackerSpec:
    """psotrack with `params` under the label `name`, on every kind of clip."""
    return TrackerSpec(
        name,
        single=lambda _clip: PsotrackSingle(params),
        multi=lambda _clip: PsotrackMulti(params),
        masks=lambda: PsotrackMasks(params),
        params=params,
    )


def _single_peer(name: str) -> TrackerSpec:
    return TrackerSpec(
        name, single=lambda _clip: make_peer(name), unavailable=peer_availability()[name]
    )


def _linker_peer(name: str) -> TrackerSpec:
    # The linkers' motion detector and birth count are those of psotrack's default preset.
    params = preset_params("default")
    return TrackerSpec(name, multi=lambda _clip: make_linker_peer(name, params))


def _mask_peer(name: str) -> TrackerSpec:
    return TrackerSpec(name, masks=lambda: BackgroundSubtractorPeer(name))


def _ground_truth(name: str) -> TrackerSpec:
    return TrackerSpec(name, single=GroundTruthSingle, multi=GroundTruthMulti)


# Every fixed tracker name and the factory of its spec; psotrack's names are a grammar
# (psotrack:<preset>[+name=value...]) parsed in parse_tracker.
NAMED_TRACKERS: dict[str, Callable[[str], TrackerSpec]] = {
    **dict.fromkeys(SINGLE_PEERS, _single_peer),
    **dict.fromkeys(LINKER_PEERS, _linker_peer),
    **dict.fromkeys(MOTION_PEERS, _mask_peer),
    "gt": _ground_truth,
}


def parse_tracker(name: str) -> TrackerSpec:
    """The spec of `name`: `psotrack:<preset>[+name=value...]`, a peer name or `gt`;
    ValueError (or ParamError) naming what is wrong."""
    text = name.strip()
    if text == "psotrack" or text.startswith("psotrack:"):
        body = text.partition(":")[2] or "default"
        preset, *assignments = body.split("+")
        params = preset_params(preset)
        if assignments:
            params = make_params(dict(parse_assignment(a) for a in assignments), base=params)
        return psotrack_spec(text, params)
    factory = NAMED_TRACKERS.get(text)
    if factory is None:
        raise ValueError(
            f"unknown tracker {name!r}; use psotrack:<preset>[+name=value...], "
            f"{', '.join(NAMED_TRACKERS)}"
        )
    return factory(text)


def parse_trackers(names: Iterable[str] | str | None) -> list[TrackerSpec]:
    """Comma-separated names (or a list) as specs; None gives DEFAULT_TRACKERS."""
    if names is None:
        names = DEFAULT_TRACKERS
    if isinstance(names, str):
        names = [n for n in names.split(",") if n.strip()]
    specs = [parse_tracker(n) for n in names]
    if not specs:
        raise ValueError("no trackers given")
    return specs
