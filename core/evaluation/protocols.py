"""What the evaluation runs: single-target trackers, multi-target trackers and mask detectors.

psotrack, the OpenCV peers, the detection linkers and the ground-truth replay are adapters
behind these three protocols (core/evaluation/trackers.py, core/evaluation/peers.py); the
runner drives any of them the same way.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

Box = tuple[float, float, float, float]
"""x, y, w, h in pixels."""


class SingleTracker(Protocol):
    """Follows one target from a start box, one frame at a time."""

    def init(self, frame_bgr: np.ndarray, box_xywh: Box) -> Box | None:
        """Start on `box_xywh` in `frame_bgr`; this frame's output box (None: no box)."""
        ...

    def update(self, frame_bgr: np.ndarray) -> Box | None:
        """The next frame's box, or None when the tracker gives none."""
        ...


class MultiTracker(Protocol):
    """Finds and follows every target, one frame at a time."""

    def update(self, frame_bgr: np.ndarray) -> list[tuple[int, Box]]:
        """This frame's reported (track id, box) pairs."""
        ...


class MaskDetector(Protocol):
    """A foreground (motion) detector scored on CDnet masks."""

    def apply(self, frame_bgr: np.ndarray) -> np.ndarray:
        """Learn this frame; its (H, W) uint8 mask, 255 foreground and 0 background."""
        ...
