"""Other trackers run on the same frames and start box, so psotrack's numbers have a context.

Single target: CamShift and meanShift on a hue back-projection (16 bins, S > 60, V > 32 mask,
as measured in notes/peers.md), OpenCV's TrackerMIL (core build), and KCF, CSRT, MOSSE when
the contrib build is installed. Multi target: `IouLinker`, which links the same motion
detections psotrack starts its tracks from, frame to frame by IoU with the Hungarian
method (`iou-linker`); the gap between it and psotrack is what the swarm and the Bayes step
add. `hog-linker` links OpenCV's HOG people detections (core/people.py) the same way: a
detector that finds people who never move, which no background model can. Motion (CDnet):
OpenCV's own KNN and MOG2 background subtractors with their defaults (`knn`, `mog2`), next to
psotrack's detector.
"""

from __future__ import annotations

import functools
import logging
from collections.abc import Callable
from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy.optimize import linear_sum_assignment

from ..params import TrackerParams
from ..people import detect_people, people_hog
from .metrics import iou_matrix_xywh
from .protocols import Box, SingleTracker

log = logging.getLogger(__name__)

# Hue back-projection settings of the CamShift / meanShift peers (notes/peers.md, 2.3).
HUE_BINS = 16
SAT_MIN = 60
VAL_MIN = 32
MEANSHIFT_MAX_ITER = 10
MEANSHIFT_EPS_PX = 1.0

# hog-linker: TUD-Stadtmitte's people are 128-226 px tall, above the ~100 px the 64x128 window
# needs, so frames are not upscaled (1.3x measured MOTA 0.24 vs 0.21 there at 1.8x the cost;
# left at 1 so the peer is the detector as shipped, not tuned on our clips).
HOG_UPSCALE = 1.0
HOG_MIN_SCORE = 0.0

SHADOW_LABEL = 127  # what KNN and MOG2 write for a shadow with detectShadows=True: background here
FOREGROUND_LABEL = 255


class PeerUnavailable(ValueError):
    """A peer that this OpenCV build does not have (KCF, CSRT, MOSSE need opencv-contrib)."""


def _clip_window(box_xywh: Box, width: int, height: int) -> tuple[int, int, int, int]:
    """Integer window inside the image, at least 1x1 (OpenCV's window APIs need that)."""
    x, y, w, h = box_xywh
    x0 = int(np.clip(round(x), 0, width - 1))
    y0 = int(np.clip(round(y), 0, height - 1))
    x1 = int(np.clip(round(x + w), x0 + 1, width))
    y1 = int(np.clip(round(y + h), y0 + 1, height))
    return x0, y0, x1 - x0, y1 - y0


class HueBackProjectionTracker:
    """The back-projection of the start window's hue histogram, searched by `_locate`
    (CamShift or meanShift)."""

    name = "hue back-projection"

    def __init__(self) -> None:
        self._hist: np.ndarray | None = None
        self._window: tuple[int, int, int, int] = (0, 0, 1, 1)
        self._criteria = (
            cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT,
            MEANSHIFT_MAX_ITER,
            MEANSHIFT_EPS_PX,
        )

    @staticmethod
    def _hsv_mask(frame_bgr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        hsv = cv2.cvtColor(frame_bgr, cv2.COLOR_BGR2HSV)
        mask = cv2.inRange(hsv, (0, SAT_MIN, VAL_MIN), (180, 255, 255))
        return hsv, mask

    def init(self, frame_bgr: np.ndarray, box_xywh: Box) -> Box | None:
        height, width = frame_bgr.shape[:2]
        self._window = _clip_window(box_xywh, width, height)
        x, y, w, h = self._window
        hsv, mask = self._hsv_mask(frame_bgr)
        hist = cv2.calcHist(
            [hsv[y : y + h, x : x + w]], [0], mask[y : y + h, x : x + w], [HUE_BINS], [0, 180]
        )
        self._hist = cv2.normalize(hist, None, 0, 255, cv2.NORM_MINMAX)
        return box_xywh  # OTB convention: the first frame's result is the start box

    def update(self, frame_bgr: np.ndarray) -> Box | None:
        if self._hist is None:
            raise RuntimeError(f"{self.name}: update() before init()")
        hsv, mask = self._hsv_mask(frame_bgr)
        prob = cv2.calcBackProject([hsv], [0], self._hist, [0, 180], 1)
        prob = cv2.bitwise_and(prob, mask)
        height, width = frame_bgr.shape[:2]
        return self._locate(prob, width, height)

    def _locate(self, prob: np.ndarray, width: int, height: int) -> Box | None:
        raise NotImplementedError


class CamShiftTracker(HueBackProjectionTracker):
    """CamShift: the window moves and resizes to the back-projection's mass."""

    name = "camshift"

    def _locate(self, prob: np.ndarray, width: int, height: int) -> Box | None:
        rotated, _ = cv2.CamShift(prob, self._window, self._criteria)
        if rotated[1][0] <= 0 or rotated[1][1] <= 0:
            return None  # no back-projection mass: lost; keep the last window to search from
        # The upright box around the rotated rectangle, clipped to the image.
        x, y, w, h = cv2.boundingRect(cv2.boxPoints(rotated).astype(np.float32))
        self._window = _clip_window((x, y, w, h), width, height)
        return tuple(float(v) for v in self._window)  # type: ignore[return-value]


class MeanShiftTracker(HueBackProjectionTracker):
    """meanShift: the window keeps its size and moves to the back-projection's mass."""

    name = "meanshift"

    def _locate(self, prob: np.ndarray, width: int, height: int) -> Box | None:
        _, window = cv2.meanShift(prob, self._window, self._criteria)
        self._window = _clip_window(tuple(window), width, height)  # type: ignore[arg-type]
        return tuple(float(v) for v in self._window)  # type: ignore[return-value]


class OpenCVTracker:
    """One of OpenCV's `Tracker*` objects behind the uniform interface."""

    def __init__(self, name: str, factory: Callable[[], object]) -> None:
        self.name = name
        self._factory = factory
        self._tracker: object | None = None

    def init(self, frame_bgr: np.ndarray, box_xywh: Box) -> Box | None:
        height, width = frame_bgr.shape[:2]
        self._tracker = self._factory()
        self._tracker.init(frame_bgr, _clip_window(box_xywh, width, height))  # type: ignore[attr-defined]
        return box_xywh  # OTB convention: the first frame's result is the start box

    def update(self, frame_bgr: np.ndarray) -> Box | None:
        if self._tracker is None:
            raise RuntimeError(f"{self.name}: update() before init()")
        ok, box = self._tracker.update(frame_bgr)  # type: ignore[attr-defined]
        if not ok:
            return None
        return tuple(float(v) for v in box)  # type: ignore[return-value]


# OpenCV's trackers by name: the constructors that make one, in the order they are tried
# (`module.attribute`; KCF, CSRT and MOSSE are only in the contrib build, some under legacy).
OPENCV_TRACKERS: dict[str, tuple[str, ...]] = {
    "mil": ("cv2.TrackerMIL_create",),
    "kcf": ("cv2.TrackerKCF_create", "cv2.legacy.TrackerKCF_create"),
    "csrt": ("cv2.TrackerCSRT_create", "cv2.legacy.TrackerCSRT_create"),
    "mosse": ("cv2.legacy.TrackerMOSSE_create", "cv2.TrackerMOSSE_create"),
}


def _opencv_factory(name: str) -> Callable[[], object] | None:
    """The constructor of an OpenCV tracker in this build, or None."""
    for dotted in OPENCV_TRACKERS[name]:
        found: object = cv2
        for attribute in dotted.split(".")[1:]:
            found = getattr(found, attribute, None)
        if found is not None:
            return found  # type: ignore[return-value]
    return None


def opencv_unavailable(name: str) -> str | None:
    """Why this build has no OpenCV tracker `name`, or None if it has one."""
    if _opencv_factory(name) is not None:
        return None
    return (
        f"{name}: not in this OpenCV build ({cv2.__version__}); it needs "
        f"opencv-contrib-python-headless"
    )


def opencv_peer(name: str) -> OpenCVTracker:
    """A fresh OpenCV tracker; PeerUnavailable if this build has none of that name."""
    factory = _opencv_factory(name)
    if factory is None:
        raise PeerUnavailable(opencv_unavailable(name) or name)
    return OpenCVTracker(name, factory)


# Every single-target peer by name.
SINGLE_PEERS: dict[str, Callable[[], SingleTracker]] = {
    "camshift": CamShiftTracker,
    "meanshift": MeanShiftTracker,
    **{name: functools.partial(opencv_peer, name) for name in OPENCV_TRACKERS},
}


def peer_availability() -> dict[str, str | None]:
    """Each single-target peer's name -> None if usable here, else why not."""
    return {n: opencv_unavailable(n) if n in OPENCV_TRACKERS else None for n in SINGLE_PEERS}


def make_peer(name: str) -> SingleTracker:
    """A fresh single-target peer; ValueError for an unknown name, PeerUnavailable if not built."""
    factory = SINGLE_PEERS.get(name)
    if factory is None:
        raise ValueError(f"unknown peer {name!r}; known: {', '.join(SINGLE_PEERS)}")
    return factory()


# ---------------------------------------------------------------------------------------------
# Multi target: detections linked by IoU


@dataclass
class _Link:
    track_id: int
    box_xywh: np.ndarray
    hits: int = 1
    missed: int = 0


@dataclass
class IouLinker:
    """Links per-frame detection boxes into tracks by IoU (Hungarian assignment).

    A detection continues the track it overlaps most (IoU >= min_iou, one-to-one); others
    start tracks. A track is reported from its `birth_frames`-th hit on, only in frames
    where it was matched, and ends after `max_missed_frames` frames without a match.
    """

    min_iou: float = 0.3
    birth_frames: int = 3
    max_missed_frames: int = 5
    _links: list[_Link] = field(default_factory=list)
    _next_id: int = 1

    def update(self, boxes_xywh: np.ndarray) -> list[tuple[int, Box]]:
        """Link this frame's (K, 4) detection boxes; returns the reported (id, box) pairs."""
        boxes = np.asarray(boxes_xywh, dtype=np.float64).reshape(-1, 4)
        matched_links: set[int] = set()
        matched_dets: set[int] = set()
        if self._links and len(boxes):
            iou = iou_matrix_xywh(np.array([link.box_xywh for link in self._links]), boxes)
            rows, cols = linear_sum_assignment(-iou)
            for r, c in zip(rows, cols, strict=True):
                if iou[r, c] >= self.min_iou:
                    link = self._links[r]
                    link.box_xywh, link.hits, link.missed = boxes[c], link.hits + 1, 0
                    matched_links.add(r)
                    matched_dets.add(int(c))
        out: list[tuple[int, Box]] = []
        survivors: list[_Link] = []
        for index, link in enumerate(self._links):
            if index in matched_links:
                if link.hits >= self.birth_frames:
                    out.append((link.track_id, tuple(float(v) for v in link.box_xywh)))  # type: ignore[arg-type]
                survivors.append(link)
            elif link.missed + 1 <= self.max_missed_frames:
                link.missed += 1
                survivors.append(link)
        for c in range(len(boxes)):
            if c not in matched_dets:
                link = _Link(self._next_id, boxes[c])
                self._next_id += 1
                survivors.append(link)
                if self.birth_frames <= 1:
                    out.append((link.track_id, tuple(float(v) for v in link.box_xywh)))  # type: ignore[arg-type]
        self._links = survivors
        return out


class DetectionLinker:
    """A per-frame box detector and an `IouLinker`: the multi-target peers.

    detect: frame (H, W, 3) BGR uint8 -> (K, 4) xywh boxes.
    """

    def __init__(
        self, name: str, detect: Callable[[np.ndarray], np.ndarray], linker: IouLinker
    ) -> None:
        self.name = name
        self._detect = detect
        self._linker = linker

    def update(self, frame_bgr: np.ndarray) -> list[tuple[int, Box]]:
        """Detect in this frame and link; the reported (id, box) pairs."""
        return self._linker.update(self._detect(frame_bgr))


# Both linkers link with IoU >= 0.3, `params.birth_frames` hits to report a track and 5 missed
# frames to end it, so they differ only in the detector.


def iou_linker(params: TrackerParams) -> DetectionLinker:
    """psotrack's motion detections (its detector configured by `params`), linked by IoU."""
    from ..motion import MotionDetector

    motion = MotionDetector(params)
    linker = IouLinker(birth_frames=params.birth_frames)
    return DetectionLinker("iou-linker", lambda frame: motion.apply(frame).boxes_xywh, linker)


def hog_linker(params: TrackerParams) -> DetectionLinker:
    """OpenCV's HOG people detections (core/people.py), linked by IoU."""
    hog = people_hog()
    linker = IouLinker(birth_frames=params.birth_frames)
    return DetectionLinker(
        "hog-linker",
        lambda frame: (
            detect_people(frame, upscale=HOG_UPSCALE, min_score=HOG_MIN_SCORE, hog=hog).boxes_xywh
        ),
        linker,
    )


LINKER_PEERS: dict[str, Callable[[TrackerParams], DetectionLinker]] = {
    "iou-linker": iou_linker,
    "hog-linker": hog_linker,
}


def make_linker_peer(name: str, params: TrackerParams) -> DetectionLinker:
    """A fresh linker peer; ValueError for an unknown name."""
    factory = LINKER_PEERS.get(name)
    if factory is None:
        raise ValueError(f"unknown linker peer {name!r}; known: {', '.join(LINKER_PEERS)}")
    return factory(params)


# ---------------------------------------------------------------------------------------------
# Motion: OpenCV's background subtractors as they ship


# OpenCV's subtractors by name, with their defaults (history 500, automatic learning rate
# 1/min(2n, history)) and shadow detection on.
MOTION_PEERS: dict[str, Callable[[], cv2.BackgroundSubtractor]] = {
    "knn": lambda: cv2.createBackgroundSubtractorKNN(detectShadows=True),
    "mog2": lambda: cv2.createBackgroundSubtractorMOG2(detectShadows=True),
}


class BackgroundSubtractorPeer:
    """One of OpenCV's subtractors as it ships (MOTION_PEERS): its raw mask, shadows as
    background."""

    def __init__(self, name: str) -> None:
        factory = MOTION_PEERS.get(name)
        if factory is None:
            raise ValueError(f"unknown motion peer {name!r}; known: {', '.join(MOTION_PEERS)}")
        self.name = name
        self._subtractor = factory()

    def apply(self, frame_bgr: np.ndarray) -> np.ndarray:
        """Learn this frame; its (H, W) uint8 foreground mask, 255 moving and 0 otherwise
        (the subtractor's shadow label 127 becomes 0)."""
        labels = self._subtractor.apply(frame_bgr)
        return np.where(labels == FOREGROUND_LABEL, FOREGROUND_LABEL, 0).astype(np.uint8)
