"""MOTChallenge detection files (`det.txt`): boxes from any outside detector, per frame.

One box a line, `frame,id,x,y,w,h,conf,x,y,z` (the world coordinates are ignored); lines of
6 (`frame,id,x,y,w,h`) or 7 values (with `conf`) are read too. `frame` counts decoded frames
from 1; `id` is usually -1 and is ignored. Blank lines are skipped; any other malformed line
is refused with a ValueError naming its line number and what was wrong.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from os import PathLike
from pathlib import Path

import numpy as np

from .types import Detections

COLUMNS = "frame,id,x,y,w,h[,conf[,x,y,z]]"
_ACCEPTED_COUNTS = (6, 7, 10)
_NAMES = ("frame", "id", "x", "y", "w", "h", "conf")


@dataclass(frozen=True)
class DetectionTable:
    """Every box of a detection file, sorted by frame.

    frames: (M,) int64 0-based frame index of each box (the file's frame - 1).
    boxes_xywh: (M, 4) float64 top-left corner, width, height in pixels.
    scores: (M,) float64 the detector's confidence; `inf` on lines that gave none.
    """

    frames: np.ndarray
    boxes_xywh: np.ndarray
    scores: np.ndarray

    def __len__(self) -> int:
        return len(self.frames)

    @property
    def frame_count(self) -> int:
        """Frames the file covers: the last frame with a box, 1-based (0 when it is empty)."""
        return int(self.frames[-1]) + 1 if len(self.frames) else 0

    def for_frame(self, index0: int) -> Detections:
        """The boxes of frame `index0` (0-based, the N-th decoded frame minus one); empty
        Detections for a frame without boxes. `areas_px` is w * h."""
        if index0 < 0:
            raise ValueError(f"frame index must be >= 0 (0-based), got {index0}")
        start, stop = np.searchsorted(self.frames, [index0, index0 + 1])
        if start == stop:
            return Detections.empty()
        boxes = self.boxes_xywh[start:stop].copy()
        return Detections(boxes, boxes[:, 2] * boxes[:, 3])


def _number(text: str, name: str, where: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{where}: {name} must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"{where}: {name} must be finite, got {text!r}")
    return value


def parse_detections(
    text: str, *, min_confidence: float | None = None, source: str = "detections"
) -> DetectionTable:
    """Parse the text of a MOTChallenge detection file.

    min_confidence: drop boxes whose `conf` is below it (lines without `conf` are kept).
    source: how messages name the file, e.g. its path.
    Raises ValueError `"<source>, line N: ..."` for the first malformed line.
    """
    if min_confidence is not None and not math.isfinite(min_confidence):
        raise ValueError(f"min_confidence must be a finite number, got {min_confidence}")
    frames: list[int] = []
    boxes: list[tuple[float, float, float, float]] = []
    scores: list[float] = []
    for number, line in enumerate(text.removeprefix("\ufeff").splitlines(), start=1):
        if not line.strip():
            continue
        where = f"{source}, line {number}"
        cells = [cell.strip() for cell in line.split(",")]
        if len(cells) not in _ACCEPTED_COUNTS:
            raise ValueError(
                f"{where}: expected 6, 7 or 10 comma-separated values ({COLUMNS}), "
                f"got {len(cells)}: {line.strip()[:80]!r}"
            )
        values = [
            _number(cell, _NAMES[i] if i < len(_NAMES) else "world coordinate", where)
            for i, cell in enumerate(cells)
        ]
        frame, _id, x, y, w, h = values[:6]
        if frame < 1 or not frame.is_integer():
            raise ValueError(
                f"{where}: frame must be a whole number >= 1 (frames count from 1), "
                f"got {cells[0]!r}"
            )
        if w <= 0 or h <= 0:
            raise ValueError(
                f"{where}: box width and height must be > 0 px, got w={cells[4]}, h={cells[5]}"
            )
        score = values[6] if len(values) > 6 else math.inf
        if min_confidence is not None and score < min_confidence:
            continue
        frames.append(int(frame) - 1)
        boxes.append((x, y, w, h))
        scores.append(score)
    order = np.argsort(np.asarray(frames, dtype=np.int64), kind="stable")
    return DetectionTable(
        frames=np.asarray(frames, dtype=np.int64)[order],
        boxes_xywh=np.asarray(boxes, dtype=np.float64).reshape(-1, 4)[order],
        scores=np.asarray(scores, dtype=np.float64)[order],
    )


def read_detections(
    path: str | PathLike[str], *, min_confidence: float | None = None
) -> DetectionTable:
    """Read and parse a detection file; OSError if it cannot be read, ValueError (naming the
    file and line) if it is malformed or not text."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as error:
        raise ValueError(f"{path}: not a UTF-8 text file (byte {error.start})") from None
    return parse_detections(text, min_confidence=min_confidence, source=str(path))
