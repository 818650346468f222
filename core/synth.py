"""Synthetic scenes with exact ground truth, for tests, benchmarks and the sample clips.

A scene is a smooth textured background, a few static coloured distractors, movers
(two-tone filled rectangles on known paths) and static occluders (a light plate with
large dark text, as in the paper's Figure 4) drawn over the movers. Because every mover
is a rectangle of whole pixels, its box is exact, and its visibility is counted from
masks rather than estimated.

Ground-truth convention: frames from 0, box = the mover's full extent clipped to the
image as top-left x, y, width, height in pixels; visibility = visible pixels / the
mover's full (unclipped) pixel count, where a pixel is hidden by an occluder, by a mover
drawn later (on top), or by lying outside the image. The MOTChallenge writer renumbers
frames from 1.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import cv2
import numpy as np

BGR = tuple[int, int, int]

GT_COLUMNS = ("frame", "id", "x", "y", "w", "h", "visibility")
"""Columns of `Scene.gt`; frame from 0, box in whole pixels."""

MOT_MIN_VISIBILITY = 0.25
"""Below this visibility a gt.txt row gets conf 0 (ignored), like MOTChallenge's flag."""

# Background palette: low-saturation grey, green and brown, so that no mover's hue is in it.
_BG_GREY: BGR = (128, 128, 128)
_BG_GREEN: BGR = (95, 135, 105)
_BG_BROWN: BGR = (85, 120, 140)
_BG_BLOCK_PX = 16  # coarse texture cell; a finer octave at a quarter of it adds grain
_BG_LUMA_RANGE = (0.6, 1.35)  # multiplies the palette colour: moderate contrast


def _check_bgr(name: str, value: Sequence[int]) -> None:
    if len(value) != 3 or any(not 0 <= int(c) <= 255 for c in value):
        raise ValueError(f"{name} must be three BGR values in [0, 255], got {tuple(value)}")


@dataclass(frozen=True)
class Mover:
    """A two-tone rectangle on a straight path with an optional sinusoidal wiggle.

    Centre at frame t (first_frame <= t <= last_frame), with s = t - first_frame:
        start_xy + velocity_px_per_frame * s + wiggle_px * sin(2 pi s / wiggle_period_frames)
    Size grows linearly from size_wh at first_frame to size_wh * (1 + size_change_pct/100)
    at last_frame. last_frame None means the last frame of the clip. The body is
    body_bgr; an inner patch (the middle half in each direction) is patch_bgr.
    """

    mover_id: int
    body_bgr: BGR
    patch_bgr: BGR
    size_wh: tuple[float, float]
    start_xy: tuple[float, float]
    velocity_px_per_frame: tuple[float, float] = (0.0, 0.0)
    wiggle_px: tuple[float, float] = (0.0, 0.0)
    wiggle_period_frames: float = 0.0
    size_change_pct: float = 0.0
    first_frame: int = 0
    last_frame: int | None = None

    def __post_init__(self) -> None:
        if self.mover_id < 1:
            raise ValueError(f"mover_id must be >= 1 (MOTChallenge ids), got {self.mover_id}")
        _check_bgr("body_bgr", self.body_bgr)
        _check_bgr("patch_bgr", self.patch_bgr)
        if min(self.size_wh) < 1:
            raise ValueError(f"size_wh must be >= 1 px each, got {self.size_wh}")
        if self.size_change_pct <= -100:
            raise ValueError(f"size_change_pct must be > -100, got {self.size_change_pct}")
        if self.wiggle_period_frames < 0:
            raise ValueError(f"wiggle_period_frames must be >= 0 (0 = none), got {self.wiggle_period_frames}")
        if self.first_frame < 0:
            raise ValueError(f"first_frame must be >= 0, got {self.first_frame}")
        if self.last_frame is not None and self.last_frame < self.first_frame:
            raise ValueError(f"last_frame must be >= first_frame ({self.first_frame}), got {self.last_frame}")

    def box_at(self, frame: int, clip_frames: int) -> tuple[int, int, int, int] | None:
        """Full (unclipped) box x, y, w, h in whole pixels at `frame`, or None when not alive."""
        last = clip_frames - 1 if self.last_frame is None else min(self.last_frame, clip_frames - 1)
        if not self.first_frame <= frame <= last:
            return None
        s = frame - self.first_frame
        life = max(last - self.first_frame, 1)
        scale = 1.0 + self.size_change_pct / 100.0 * s / life
        wiggle = math.sin(2 * math.pi * s / self.wiggle_period_frames) if self.wiggle_period_frames else 0.0
        cx = self.start_xy[0] + self.velocity_px_per_frame[0] * s + self.wiggle_px[0] * wiggle
        cy = self.start_xy[1] + self.velocity_px_per_frame[1] * s + self.wiggle_px[1] * wiggle
        w = max(1, round(self.size_wh[0] * scale))
        h = max(1, round(self.size_wh[1] * scale))
        return round(cx - w / 2), round(cy - h / 2), w, h


@dataclass(frozen=True)
class Occluder:
    """A static opaque plate drawn over the movers, with lines of large dark text on it."""

    box_xywh: tuple[int, int, int, int]
    text_lines: tuple[str, ...] = ("PETS", "2007", "TEXT")
    plate_bgr: BGR = (222, 226, 228)
    text_bgr: BGR = (28, 28, 32)

    def __post_init__(self) -> None:
        if min(self.box_xywh[2:]) < 1:
            raise ValueError(f"Occluder box_xywh width and height must be >= 1, got {self.box_xywh}")
        _check_bgr("plate_bgr", self.plate_bgr)
        _check_bgr("text_bgr", self.text_bgr)


@dataclass(frozen=True)
class Distractor:
    """A static coloured shape painted on the background (under the movers)."""

    box_xywh: tuple[int, int, int, int]
    bgr: BGR
    shape: Literal["rect", "ellipse"] = "rect"

    def __post_init__(self) -> None:
        if min(self.box_xywh[2:]) < 1:
            raise ValueError(f"Distractor box_xywh width and height must be >= 1, got {self.box_xywh}")
        _check_bgr("bgr", self.bgr)


@dataclass(frozen=True)
class SceneSpec:
    """Everything that defines a scene; `render_scene` turns it into frames and ground truth.

    Movers are drawn in order (a later one covers an earlier one), occluders over all movers.
    noise_sigma is the standard deviation of fresh per-frame Gaussian pixel noise (grey levels).
    """

    width: int
    height: int
    frames: int
    fps: float = 25.0
    movers: tuple[Mover, ...] = ()
    occluders: tuple[Occluder, ...] = ()
    distractors: tuple[Distractor, ...] = ()
    background_seed: int = 0
    noise_sigma: float = 3.0

    def __post_init__(self) -> None:
        for name, value, low in (("width", self.width, 16), ("height", self.height, 16),
                                 ("frames", self.frames, 1)):
            if value < low:
                raise ValueError(f"{name} must be >= {low}, got {value}")
        if not 0 < self.fps <= 1000:
            raise ValueError(f"fps must be in (0, 1000], got {self.fps}")
        if not 0 <= self.noise_sigma <= 64:
            raise ValueError(f"noise_sigma must be in [0, 64], got {self.noise_sigma}")
        ids = [m.mover_id for m in self.movers]
        if len(set(ids)) != len(ids):
            raise ValueError(f"movers must have distinct mover_id values, got {ids}")


@dataclass(frozen=True)
class Scene:
    """A rendered scene.

    frames: (T, H, W, 3) uint8 BGR.
    gt: (K, 7) float64 rows (frame, id, x, y, w, h, visibility), see GT_COLUMNS; one row
        per mover per frame in which it is alive and at least partly inside the image.
    """

    spec: SceneSpec
    frames: np.ndarray
    gt: np.ndarray = field(repr=False)

    def gt_at(self, frame: int) -> np.ndarray:
        """Rows of `gt` for one frame (0-based)."""
        return self.gt[self.gt[:, 0] == frame]

    def track(self, mover_id: int) -> np.ndarray:
        """Rows of `gt` for one mover, in frame order."""
        return self.gt[self.gt[:, 1] == mover_id]


# ---------------------------------------------------------------------------------------
# Rendering


def make_background(width: int, height: int, *, seed: int) -> np.ndarray:
    """Smooth random texture of greys, greens and browns, (H, W, 3) uint8 BGR."""
    rng = np.random.default_rng(seed)

    def field_(block_px: int) -> np.ndarray:
        grid = rng.random((height // block_px + 2, width // block_px + 2)).astype(np.float32)
        return cv2.resize(grid, (width, height), interpolation=cv2.INTER_CUBIC)

    greenness = np.clip(field_(_BG_BLOCK_PX * 4), 0, 1)[..., None]  # large patches of grass/soil
    brownness = np.clip(field_(_BG_BLOCK_PX * 2), 0, 1)[..., None]
    luma = 0.75 * field_(_BG_BLOCK_PX) + 0.25 * field_(_BG_BLOCK_PX // 4)
    low, high = _BG_LUMA_RANGE
    luma = (low + (high - low) * np.clip(luma, 0, 1))[..., None]
    grey, green, brown = (np.array(c, np.float32) for c in (_BG_GREY, _BG_GREEN, _BG_BROWN))
    colour = grey + greenness * (green - grey)
    colour = colour + 0.6 * brownness * (brown - colour)
    return np.clip(colour * luma, 0, 255).astype(np.uint8)


def _clip_box(box: tuple[int, int, int, int], width: int, height: int) -> tuple[int, int, int, int]:
    x, y, w, h = box
    x0, y0 = max(x, 0), max(y, 0)
    x1, y1 = min(x + w, width), min(y + h, height)
    return x0, y0, max(x1 - x0, 0), max(y1 - y0, 0)


def _occluder_patch(occ: Occluder) -> np.ndarray:
    """The plate with its text, (h, w, 3) uint8; the text is fitted to the plate's width."""
    w, h = occ.box_xywh[2], occ.box_xywh[3]
    plate = np.empty((h, w, 3), np.uint8)
    plate[:] = occ.plate_bgr
    lines = [line for line in occ.text_lines if line]
    if not lines:
        return plate
    font, thickness = cv2.FONT_HERSHEY_DUPLEX, max(2, round(min(w, h) / 30))
    margin = 0.08
    widest = max(cv2.getTextSize(line, font, 1.0, thickness)[0][0] for line in lines)
    line_h = cv2.getTextSize("X", font, 1.0, thickness)[0][1]
    scale = min(w * (1 - 2 * margin) / widest, h * (1 - 2 * margin) / (len(lines) * line_h * 1.5))
    pitch = h / len(lines)
    for i, line in enumerate(lines):
        (tw, th), _ = cv2.getTextSize(line, font, scale, thickness)
        org = (round((w - tw) / 2), round(pitch * i + (pitch + th) / 2))
        cv2.putText(plate, line, org, font, scale, occ.text_bgr, thickness, cv2.LINE_AA)
    return plate


def _static_layer(spec: SceneSpec) -> np.ndarray:
    frame = make_background(spec.width, spec.height, seed=spec.background_seed)
    for d in spec.distractors:
        x, y, w, h = d.box_xywh
        if d.shape == "rect":
            cv2.rectangle(frame, (x, y), (x + w - 1, y + h - 1), d.bgr, thickness=-1)
        else:
            cv2.ellipse(frame, (x + w // 2, y + h // 2), (w // 2, h // 2), 0, 0, 360, d.bgr,
                        thickness=-1, lineType=cv2.LINE_AA)
    return frame


def render_scene(spec: SceneSpec, *, seed: int) -> Scene:
    """Draw every frame of `spec` and its exact ground truth; `seed` drives the pixel noise."""
    rng = np.random.default_rng(seed)
    width, height = spec.width, spec.height
    static = _static_layer(spec)
    occluders = [(_clip_box(o.box_xywh, width, height), o.box_xywh, _occluder_patch(o))
                 for o in spec.occluders]
    frames = np.empty((spec.frames, height, width, 3), np.uint8)
    # owner[y, x] = index of the mover whose pixel is on top there, -1 for background/occluder.
    owner = np.empty((height, width), np.int16)
    noise = np.empty((height, width, 3), np.float32)
    rows: list[tuple[float, ...]] = []
    for t in range(spec.frames):
        frame = static.copy()
        owner.fill(-1)
        alive: list[tuple[int, tuple[int, int, int, int]]] = []
        for k, mover in enumerate(spec.movers):
            box = mover.box_at(t, spec.frames)
            if box is None:
                continue
            alive.append((k, box))
            x, y, w, h = box
            _fill(frame, owner, (x, y, w, h), mover.body_bgr, k, width, height)
            # Inner patch: the middle half in each direction, at least 1 px.
            pw, ph = max(1, w // 2), max(1, h // 2)
            _fill(frame, owner, (x + (w - pw) // 2, y + (h - ph) // 2, pw, ph), mover.patch_bgr, k,
                  width, height)
        for (cx, cy, cw, ch), (ox, oy, _, _), patch in occluders:
            if cw and ch:
                frame[cy:cy + ch, cx:cx + cw] = patch[cy - oy:cy - oy + ch, cx - ox:cx - ox + cw]
                owner[cy:cy + ch, cx:cx + cw] = -1
        if alive:
            counts = np.bincount(owner[owner >= 0].ravel(), minlength=len(spec.movers))
            for k, box in alive:
                clipped = _clip_box(box, width, height)
                if clipped[2] == 0 or clipped[3] == 0:
                    continue  # wholly outside the image: no row
                visibility = counts[k] / (box[2] * box[3])
                rows.append((t, spec.movers[k].mover_id, *clipped, float(visibility)))
        if spec.noise_sigma > 0:
            # In place in one float32 buffer: this is most of the rendering time.
            rng.standard_normal(dtype=np.float32, out=noise)
            noise *= spec.noise_sigma
            noise += frame
            noise += 0.5  # round half up on the truncating cast below
            np.clip(noise, 0, 255, out=noise)
            frame = noise.astype(np.uint8)
        frames[t] = frame
    gt = np.array(rows, np.float64).reshape(-1, len(GT_COLUMNS))
    return Scene(spec, frames, gt)


def _fill(frame: np.ndarray, owner: np.ndarray, box: tuple[int, int, int, int], bgr: BGR,
          index: int, width: int, height: int) -> None:
    x, y, w, h = _clip_box(box, width, height)
    if w and h:
        frame[y:y + h, x:x + w] = bgr
        owner[y:y + h, x:x + w] = index


# ---------------------------------------------------------------------------------------
# Ready-made scenes. Layouts are fractions of the frame, so smaller/shorter versions keep
# the same story (the occlusion still happens mid-clip); sizes scale with width / 640.

# Saturated hues outside the background's (OpenCV hue about 15-60): red 0, cyan 90, blue 108,
# magenta 148, pink 169. Distractors use yellow 25 and orange 14: saturated, but in no mover.
_RED, _BLUE, _MAGENTA = (35, 35, 205), (200, 95, 25), (190, 45, 180)
_CYAN, _PINK = (210, 200, 30), (120, 50, 235)
_DISTRACT_YELLOW, _DISTRACT_ORANGE = (35, 205, 235), (30, 120, 230)


def _layout(width: int, height: int, frames: int, start: tuple[float, float],
            end: tuple[float, float], first: int = 0
            ) -> tuple[tuple[float, float], tuple[float, float]]:
    """Start centre and velocity (px/frame) that go from `start` to `end` (fractions of the frame)."""
    span = max(frames - 1 - first, 1)
    return ((start[0] * width, start[1] * height),
            ((end[0] - start[0]) * width / span, (end[1] - start[1]) * height / span))


def _text_block(width: int, height: int) -> Occluder:
    # Wide enough (>= 2x the target's width) that the target is wholly hidden for a while.
    w, h = round(0.24 * width), round(0.34 * height)
    return Occluder((round(0.5 * width - w / 2), round(0.5 * height - h / 2), w, h),
                    text_lines=("PETS", "2007", "TEXT"))


def occlusion_scene(width: int = 640, height: int = 480, frames: int = 150) -> SceneSpec:
    """One car-like target crossing left to right, wholly behind a text block mid-clip."""
    s = width / 640
    target = Mover(1, _RED, _CYAN, (64 * s, 40 * s),
                   *_layout(width, height, frames, (0.1, 0.5), (0.9, 0.5)),
                   wiggle_px=(0.0, 6 * s), wiggle_period_frames=frames / 2)
    distractors = (Distractor((round(0.08 * width), round(0.12 * height), round(40 * s), round(28 * s)),
                              _DISTRACT_YELLOW),
                   Distractor((round(0.78 * width), round(0.78 * height), round(46 * s), round(46 * s)),
                              _DISTRACT_ORANGE, "ellipse"))
    return SceneSpec(width, height, frames, 25.0, (target,), (_text_block(width, height),),
                     distractors, background_seed=7)


def three_movers_scene(width: int = 640, height: int = 480, frames: int = 150) -> SceneSpec:
    """Three movers of different colours; 1 passes behind the text block, 2 grows, 3 enters late."""
    s = width / 640
    late = round(0.13 * frames)
    movers = (
        # Crosses the frame horizontally through the text block.
        Mover(1, _RED, _CYAN, (60 * s, 40 * s),
              *_layout(width, height, frames, (0.07, 0.5), (0.95, 0.5))),
        # Walks down the left side, coming closer (growing).
        Mover(2, _BLUE, _PINK, (40 * s, 70 * s),
              *_layout(width, height, frames, (0.22, 0.13), (0.31, 0.8)),
              size_change_pct=30.0),
        # Enters from the right edge later, drifting left along the bottom, wiggling and shrinking.
        Mover(3, _MAGENTA, _CYAN, (54 * s, 54 * s),
              *_layout(width, height, frames, (1.04, 0.84), (0.47, 0.76), first=late),
              wiggle_px=(0.0, 10 * s), wiggle_period_frames=frames / 3,
              size_change_pct=-20.0, first_frame=late),
    )
    distractors = (Distractor((round(0.72 * width), round(0.1 * height), round(44 * s), round(30 * s)),
                              _DISTRACT_YELLOW),
                   Distractor((round(0.05 * width), round(0.86 * height), round(40 * s), round(40 * s)),
                              _DISTRACT_ORANGE, "ellipse"))
    return SceneSpec(width, height, frames, 25.0, movers, (_text_block(width, height),),
                     distractors, background_seed=11)


def tiny_scene(width: int = 160, height: int = 120, frames: int = 30) -> SceneSpec:
    """One small mover at constant velocity over a textured background, for unit tests."""
    s = width / 160
    mover = Mover(1, _RED, _CYAN, (24 * s, 16 * s),
                  *_layout(width, height, frames, (0.2, 0.4), (0.75, 0.6)))
    return SceneSpec(width, height, frames, 25.0, (mover,), background_seed=3)


# ---------------------------------------------------------------------------------------
# Writers (the only I/O in this module)


def write_video(path: str | Path, frames: np.ndarray, fps: float) -> Path:
    """Encode (T, H, W, 3) uint8 BGR frames with mp4v (or MJPG .avi if mp4v is unavailable).

    Returns the path written (the suffix changes to .avi on the fallback). Raises
    RuntimeError when no codec opens or the file does not decode back to T frames.
    """
    from .frames import VideoFileSource, count_frames  # the one module that reads videos

    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[3] != 3 or frames.dtype != np.uint8 or len(frames) == 0:
        raise ValueError(f"frames must be a non-empty uint8 (T, H, W, 3) array, got {frames.dtype} {frames.shape}")
    if not 0 < fps <= 1000:
        raise ValueError(f"fps must be in (0, 1000], got {fps}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)  # VideoWriter fails silently without it
    size = (frames.shape[2], frames.shape[1])
    for fourcc, suffix in (("mp4v", path.suffix or ".mp4"), ("MJPG", ".avi")):
        target = path.with_suffix(suffix)
        writer = cv2.VideoWriter(str(target), cv2.VideoWriter.fourcc(*fourcc), float(fps), size)
        if not writer.isOpened():
            writer.release()
            continue
        try:
            for frame in frames:
                writer.write(np.ascontiguousarray(frame))
        finally:
            writer.release()
        try:
            decoded = count_frames(VideoFileSource(target))
        except ValueError:
            decoded = 0
        if decoded == len(frames):
            return target
        target.unlink(missing_ok=True)
    raise RuntimeError(f"{path}: neither mp4v nor MJPG wrote a video that decodes back to {len(frames)} frames")


def mot_gt_rows(scene: Scene) -> list[str]:
    """gt.txt lines `frame,id,x,y,w,h,conf,class,visibility`, frames from 1, class 1."""
    lines = []
    for t, mover_id, x, y, w, h, vis in scene.gt:
        conf = 1 if vis >= MOT_MIN_VISIBILITY else 0
        lines.append(f"{int(t) + 1},{int(mover_id)},{int(x)},{int(y)},{int(w)},{int(h)},{conf},1,{vis:.5f}")
    return lines


def write_mot_gt(path: str | Path, scene: Scene) -> Path:
    """Write the scene's ground truth in MOTChallenge gt.txt layout (see `mot_gt_rows`)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(line + "\n" for line in mot_gt_rows(scene)))
    return path


def write_seqinfo(path: str | Path, name: str, spec: SceneSpec, *, im_dir: str = "img1",
                  im_ext: str = ".jpg") -> Path:
    """Write a MOTChallenge seqinfo.ini for `spec` under the sequence name `name`."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fps = int(spec.fps) if float(spec.fps).is_integer() else spec.fps
    path.write_text(
        "[Sequence]\n"
        f"name={name}\nimDir={im_dir}\nframeRate={fps}\nseqLength={spec.frames}\n"
        f"imWidth={spec.width}\nimHeight={spec.height}\nimExt={im_ext}\n"
    )
    return path
