"""Drawing a tracker's results onto video frames (pure drawing on BGR arrays, no I/O).

What is drawn, bottom to top: every particle's window of each track's last PSO iteration
(faint, optional), each track's trail (its recent centres), lost tracks' boxes (dashed,
faint), tracked boxes (solid), and the id labels. Track colours are the web UI's
(`PALETTE` in static/js/util.js; a test keeps the two equal), so the annotated video and the
results page's frame player show a track in the same colour.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from .types import SwarmTrace

# The web UI's track colours, as "#rrggbb" (static/js/util.js PALETTE).
TRACK_COLOURS_HEX = (
    "#39ff14",
    "#ffe600",
    "#ff3df5",
    "#00d0ff",
    "#ff8c00",
    "#ffffff",
    "#a98bff",
    "#ff5e5e",
    "#7dffd4",
    "#c8ff00",
)
MAX_TRAIL_FRAMES = 1000
LOST_ALPHA = 0.6  # a lost box is blended at this opacity (the web UI draws it at 0.45)
SWARM_ALPHA = 0.35  # the particles' windows are blended at this opacity
LABEL_TEXT_BGR = (0, 0, 0)


def _hex_to_bgr(colour: str) -> tuple[int, int, int]:
    value = int(colour.lstrip("#"), 16)
    return value & 0xFF, (value >> 8) & 0xFF, (value >> 16) & 0xFF


TRACK_COLOURS_BGR = tuple(_hex_to_bgr(c) for c in TRACK_COLOURS_HEX)


def track_colour_bgr(track_id: int) -> tuple[int, int, int]:
    """The colour of a track (ids count from 1), as the web UI's `trackColour(id)`."""
    return TRACK_COLOURS_BGR[(max(1, int(track_id)) - 1) % len(TRACK_COLOURS_BGR)]


def line_width_px(width: int, height: int) -> int:
    """Box line width for a frame size: 3 px at 640x480, growing with the frame. Three pixels
    keep a box edge's colour through 4:2:0 chroma subsampling (2x2 blocks) of H.264."""
    return max(3, round(min(width, height) / 160))


@dataclass(frozen=True)
class AnnotateOptions:
    """What to draw.

    trail_frames: how many past frames of each track's centre to draw as its trail (0: none).
    ids: label each box with its track id ("3", or "3 lost").
    lost: draw lost tracks (dashed, faint); tracked boxes are always drawn.
    swarm: draw every particle's window of the last PSO iteration, faint (needs the swarm
        traces: a live run's, or a deterministic re-run's).
    """

    trail_frames: int = 40
    ids: bool = True
    lost: bool = True
    swarm: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.trail_frames, int) or not (
            0 <= self.trail_frames <= MAX_TRAIL_FRAMES
        ):
            raise ValueError(
                f"trail_frames must be an integer in [0, {MAX_TRAIL_FRAMES}], "
                f"got {self.trail_frames!r}"
            )

    def cache_key(self) -> str:
        """A short file-name-safe name of these options, e.g. `t40-i1-l1-s0`."""
        return f"t{self.trail_frames}-i{int(self.ids)}-l{int(self.lost)}-s{int(self.swarm)}"


def _corners(box_xywh: Sequence[float]) -> tuple[int, int, int, int]:
    """Pixel corners (x0, y0, x1, y1) of a box, x1 and y1 inclusive."""
    x, y, w, h = (float(v) for v in box_xywh)
    x0, y0 = round(x), round(y)
    return x0, y0, max(x0, round(x + w) - 1), max(y0, round(y + h) - 1)


def draw_box(
    image: np.ndarray,
    box_xywh: Sequence[float],
    colour: tuple[int, int, int],
    width_px: int,
    *,
    dashed: bool = False,
) -> None:
    """Outline a box in place: a `width_px` line centred on the box's edge pixels; dashed:
    dashes of 3 line widths and gaps of 2."""
    x0, y0, x1, y1 = _corners(box_xywh)
    if not dashed:
        cv2.rectangle(image, (x0, y0), (x1, y1), colour, width_px, cv2.LINE_8)
        return
    # Dashes as filled rectangles across the edge (a thick cv2.line has round caps that
    # would close the gaps).
    lo, hi = -(width_px // 2), width_px - 1 - width_px // 2
    dash, gap = 3 * width_px, 2 * width_px
    for horizontal, at, start, stop in (
        (True, y0, x0 + lo, x1 + hi),
        (True, y1, x0 + lo, x1 + hi),
        (False, x0, y0 + lo, y1 + hi),
        (False, x1, y0 + lo, y1 + hi),
    ):
        for a in range(start, stop + 1, dash + gap):
            b = min(stop, a + dash - 1)
            corner_a, corner_b = (
                ((a, at + lo), (b, at + hi)) if horizontal else ((at + lo, a), (at + hi, b))
            )
            cv2.rectangle(image, corner_a, corner_b, colour, cv2.FILLED)


def draw_label(
    image: np.ndarray,
    box_xywh: Sequence[float],
    text: str,
    colour: tuple[int, int, int],
    width_px: int,
) -> None:
    """A filled tag in the track's colour with black text, above the box (inside its top
    edge when the box touches the frame's top), kept inside the frame."""
    height, width = image.shape[:2]
    scale = 0.15 * width_px
    thickness = max(1, width_px // 3)
    (tw, th), baseline = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, thickness)
    pad = width_px
    tag_w, tag_h = tw + 2 * pad, th + baseline + 2 * pad
    x0, y0, _, _ = _corners(box_xywh)
    top = y0 - width_px // 2 - tag_h
    if top < 0:
        top = y0 + width_px - width_px // 2
    left = min(max(0, x0 - width_px // 2), max(0, width - tag_w))
    top = min(max(0, top), max(0, height - tag_h))
    cv2.rectangle(image, (left, top), (left + tag_w - 1, top + tag_h - 1), colour, cv2.FILLED)
    cv2.putText(
        image,
        text,
        (left + pad, top + pad + th),
        cv2.FONT_HERSHEY_SIMPLEX,
        scale,
        LABEL_TEXT_BGR,
        thickness,
        cv2.LINE_AA,
    )


def draw_swarm(image: np.ndarray, traces: Iterable[SwarmTrace], width_px: int) -> np.ndarray:
    """Every particle's window after each trace's last PSO iteration, one pixel wide in its
    track's colour, blended at SWARM_ALPHA; returns the blended image (a new array)."""
    layer = image.copy()
    drawn = False
    for trace in traces:
        if trace.positions_xywh.size == 0:
            continue
        colour = track_colour_bgr(trace.track_id)
        for window in trace.positions_xywh[-1]:
            x0, y0, x1, y1 = _corners(window)
            cv2.rectangle(layer, (x0, y0), (x1, y1), colour, max(1, width_px // 3), cv2.LINE_8)
            drawn = True
    if not drawn:
        return image
    return cv2.addWeighted(layer, SWARM_ALPHA, image, 1.0 - SWARM_ALPHA, 0.0)


class Annotator:
    """Draws one frame after another (in order) and keeps each track's trail between them.

    Tracks are the results document's per-frame entries: `{"id", "box": [x, y, w, h],
    "state": "tracked" | "lost", ...}`.
    """

    def __init__(self, options: AnnotateOptions, frame_size: tuple[int, int]) -> None:
        self.options = options
        self.width_px = line_width_px(*frame_size)
        # track id -> (frame index, centre x, centre y) of its recent tracked frames
        self._trails: dict[int, deque[tuple[int, int, int]]] = {}

    def draw(
        self,
        frame_bgr: np.ndarray,
        index: int,
        tracks: Sequence[Mapping[str, Any]],
        swarms: Sequence[SwarmTrace] = (),
    ) -> np.ndarray:
        """The annotated copy of frame `index` (the input is left as it is)."""
        options, lw = self.options, self.width_px
        image = np.ascontiguousarray(frame_bgr).copy()
        if options.swarm and swarms:
            image = draw_swarm(image, swarms, lw)
        self._remember(index, tracks)
        if options.trail_frames:
            for track_id, points in self._trails.items():
                self._draw_trail(image, track_id, points, index)
        lost = [t for t in tracks if t["state"] != "tracked"]
        tracked = [t for t in tracks if t["state"] == "tracked"]
        if options.lost and lost:
            layer = image.copy()
            for t in lost:
                draw_box(layer, t["box"], track_colour_bgr(t["id"]), lw, dashed=True)
            image = cv2.addWeighted(layer, LOST_ALPHA, image, 1.0 - LOST_ALPHA, 0.0)
        for t in tracked:
            draw_box(image, t["box"], track_colour_bgr(t["id"]), lw)
        if options.ids:
            for t in [*(lost if options.lost else []), *tracked]:
                text = str(t["id"]) if t["state"] == "tracked" else f"{t['id']} lost"
                draw_label(image, t["box"], text, track_colour_bgr(t["id"]), lw)
        return image

    def _remember(self, index: int, tracks: Sequence[Mapping[str, Any]]) -> None:
        keep = self.options.trail_frames
        if not keep:
            return
        for t in tracks:
            if t["state"] != "tracked":
                continue
            x, y, w, h = (float(v) for v in t["box"])
            trail = self._trails.setdefault(int(t["id"]), deque())
            trail.append((index, round(x + w / 2), round(y + h / 2)))
        for track_id in list(self._trails):
            trail = self._trails[track_id]
            while trail and trail[0][0] <= index - keep:
                trail.popleft()
            if not trail:
                del self._trails[track_id]

    def _draw_trail(
        self,
        image: np.ndarray,
        track_id: int,
        points: deque[tuple[int, int, int]],
        index: int,
    ) -> None:
        """Consecutive tracked frames joined by lines; a lost stretch leaves a gap."""
        colour = track_colour_bgr(track_id)
        width = max(1, self.width_px - 1)
        previous: tuple[int, int, int] | None = None
        for point in points:
            if previous is not None and point[0] == previous[0] + 1:
                cv2.line(image, previous[1:], point[1:], colour, width, cv2.LINE_AA)
            previous = point
        if previous is not None and previous[0] == index:
            cv2.circle(image, previous[1:], width, colour, cv2.FILLED, cv2.LINE_AA)
