"""Synthetic scenes with exact ground truth, for tests, benchmarks and the sample clips.

A scene is a smooth textured background, a few static coloured distractors, movers
(two-tone or striped filled rectangles on known paths) and static occluders (a light plate
with large dark text, as in the paper's Figure 4, a plain bar or a brick wall) drawn over
the movers, optionally under a global brightness ramp. Because every mover is a rectangle
of whole pixels, its box is exact, and its visibility is counted from masks rather than
estimated. `GENERATED_SETTINGS` is a family of named scene designs, each rendered per
seed, split into settings for tuning and settings held out of it.

Ground-truth convention: frames from 0, box = the mover's full extent clipped to the
image as top-left x, y, width, height in pixels; visibility = visible pixels / the
mover's full (unclipped) pixel count, where a pixel is hidden by an occluder, by a mover
drawn later (on top), or by lying outside the image. The MOTChallenge writer renumbers
frames from 1.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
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

MoverPattern = Literal["two_tone", "stripes", "walker", "dancer"]
OccluderStyle = Literal["text", "plain", "bricks", "tree", "fence", "awning"]
BackgroundPalette = Literal["natural", "grey"]


def _check_bgr(name: str, value: Sequence[int]) -> None:
    if len(value) != 3 or any(not 0 <= int(c) <= 255 for c in value):
        raise ValueError(f"{name} must be three BGR values in [0, 255], got {tuple(value)}")


@dataclass(frozen=True)
class Mover:
    """A two-tone or striped rectangle on a straight path with an optional sinusoidal wiggle.

    Centre at frame t (first_frame <= t <= last_frame), with s = t - first_frame:
        start_xy + velocity_px_per_frame * s + wiggle_px * sin(2 pi s / wiggle_period_frames)
    Size grows linearly from size_wh at first_frame to size_wh * (1 + size_change_pct/100)
    at last_frame. last_frame None means the last frame of the clip. With pause_frames > 0
    the mover stands still (path, wiggle and size frozen) for pause_frames frames from
    s = pause_at, then goes on where it stopped. pattern "two_tone":
    the body is body_bgr and an inner patch (the middle half in each direction) is
    patch_bgr; "stripes": horizontal bands stripe_px high, alternating body_bgr and
    patch_bgr from the top; "walker": an upright person, see `walker_mask`: a head
    (_HEAD_BGR), a body_bgr torso as wide as the box and two patch_bgr legs whose stride
    opens and closes once per wiggle period (the background shows between them); "dancer":
    a figure that changes its silhouette, see `dancer_mask`: size_wh is its canvas (arms
    level, standing), its arms swing and its knees bend with the wiggle period, and its box
    is the extent of the pose drawn in the canvas.
    in_truth False makes a passer-by: drawn (and hiding what is under it) but given no
    ground-truth rows.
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
    pattern: MoverPattern = "two_tone"
    stripe_px: int = 4
    in_truth: bool = True
    pause_at: int = 0
    pause_frames: int = 0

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
            raise ValueError(
                f"wiggle_period_frames must be >= 0 (0 = none), got {self.wiggle_period_frames}"
            )
        if self.first_frame < 0:
            raise ValueError(f"first_frame must be >= 0, got {self.first_frame}")
        if self.last_frame is not None and self.last_frame < self.first_frame:
            raise ValueError(
                f"last_frame must be >= first_frame ({self.first_frame}), got {self.last_frame}"
            )
        if self.pattern not in ("two_tone", "stripes", "walker", "dancer"):
            raise ValueError(
                f"pattern must be 'two_tone', 'stripes', 'walker' or 'dancer', got {self.pattern!r}"
            )
        if self.stripe_px < 1:
            raise ValueError(f"stripe_px must be >= 1, got {self.stripe_px}")
        if self.pause_at < 0 or self.pause_frames < 0:
            raise ValueError(
                f"pause_at and pause_frames must be >= 0, got {self.pause_at}, {self.pause_frames}"
            )

    def box_at(
        self, frame: int, clip_frames: int, *, camera_xy: tuple[float, float] = (0.0, 0.0)
    ) -> tuple[int, int, int, int] | None:
        """Full (unclipped) box x, y, w, h in whole pixels at `frame`, or None when not alive.

        camera_xy: the camera's shift of the picture at `frame` (`SceneSpec.camera_offsets_px`),
        added to the centre before rounding.
        """
        canvas = self.canvas_at(frame, clip_frames, camera_xy=camera_xy)
        if canvas is None or self.pattern != "dancer":
            return canvas
        x, y, w, h = canvas
        labels, (px, py) = dancer_mask(w, h, self.pose_phase(frame))
        return x + px, y + py, labels.shape[1], labels.shape[0]

    def canvas_at(
        self, frame: int, clip_frames: int, *, camera_xy: tuple[float, float] = (0.0, 0.0)
    ) -> tuple[int, int, int, int] | None:
        """size_wh (after the size change) around the centre at `frame`: the box, except for a
        dancer, whose box is its pose's extent in this canvas."""
        last = clip_frames - 1 if self.last_frame is None else min(self.last_frame, clip_frames - 1)
        if not self.first_frame <= frame <= last:
            return None
        s = frame - self.first_frame
        if self.pause_frames and s > self.pause_at:
            s = max(self.pause_at, s - self.pause_frames)  # stood still for pause_frames
        life = max(last - self.first_frame, 1)
        scale = 1.0 + self.size_change_pct / 100.0 * s / life
        wiggle = (
            math.sin(2 * math.pi * s / self.wiggle_period_frames)
            if self.wiggle_period_frames
            else 0.0
        )
        cx = self.start_xy[0] + self.velocity_px_per_frame[0] * s + self.wiggle_px[0] * wiggle
        cy = self.start_xy[1] + self.velocity_px_per_frame[1] * s + self.wiggle_px[1] * wiggle
        cx, cy = cx + camera_xy[0], cy + camera_xy[1]
        w = max(1, round(self.size_wh[0] * scale))
        h = max(1, round(self.size_wh[1] * scale))
        return round(cx - w / 2), round(cy - h / 2), w, h

    def pose_phase(self, frame: int) -> float:
        """A dancer's pose angle (radians) at `frame`: 2 pi per wiggle period, 0 without one."""
        if not self.wiggle_period_frames:
            return 0.0
        return 2 * math.pi * (frame - self.first_frame) / self.wiggle_period_frames

    def stride_at(self, frame: int) -> float:
        """A walker's leg spread in [0, 1] at `frame`: 0 legs together, 1 at the box's sides."""
        if not self.wiggle_period_frames:
            return 1.0
        return abs(math.sin(math.pi * (frame - self.first_frame) / self.wiggle_period_frames))


_HEAD_BGR: BGR = (120, 145, 180)  # a muted skin tone


def walker_mask(w: int, h: int, stride: float) -> np.ndarray:
    """Part labels of an upright walker in a w x h box, (h, w) uint8: 0 background, 1 head,
    2 torso, 3 legs.

    Head: the top seventh, the middle half of the width. Torso (with arms): down to 0.52 of
    the height, the full width. Legs: two columns 0.38 of the width each, down to the bottom,
    together in the middle at stride 0 and at the box's left and right edges at stride 1.
    Every row and column of the box's edge is covered by some part at any stride (the head
    touches the top, the torso both sides, the legs the bottom), so the box is the extent.
    """
    labels = np.zeros((h, w), np.uint8)
    head_h = max(1, round(h / 7))
    head_w = max(1, round(w / 2))
    labels[:head_h, (w - head_w) // 2 : (w - head_w) // 2 + head_w] = 1
    torso_end = max(head_h + 1, round(0.52 * h))
    labels[head_h:torso_end] = 2
    leg_w = max(1, round(0.38 * w))
    inner_left = max(0, w // 2 - leg_w)  # the left leg's x when the legs are together
    left = round(inner_left * (1.0 - stride))
    right = w - leg_w - left
    labels[torso_end:, left : left + leg_w] = 3
    labels[torso_end:, right : right + leg_w] = 3
    return labels


_SKIN_BGR: BGR = (175, 195, 215)  # a dancer's bare head and arms: lighter than any background
_POINT_SHIFT = 4  # cv2 fixed-point bits: sub-pixel limb ends, so a pose changes smoothly


def dancer_mask(w: int, h: int, phase: float) -> tuple[np.ndarray, tuple[int, int]]:
    """Part labels of a dancer posed at `phase` (radians) in a w x h canvas, cropped to the
    figure's extent, (h', w') uint8: 0 background, 1 head and arms (skin), 2 torso, 3 legs;
    and the crop's top-left (x, y) in the canvas.

    In units of h: the feet stay on the canvas's bottom row; the knees bend by up to 0.12
    (the head comes down that much and the feet spread) at 1.5x the arm rate; each arm, 0.36
    long from a shoulder of a torso 0.2 wide, swings between 0.3 rad from hanging straight
    down and 2.1 (above the head; the right an eighth of a cycle behind the left). The
    extent's width varies by about +-30 % and its height by about +-10 %: the box is the
    figure's own size.
    """
    labels = np.zeros((h, w), np.uint8)
    one = 1 << _POINT_SHIFT

    def pt(x: float, y: float) -> tuple[int, int]:
        return round(x * one), round(y * one)

    def thick(fraction: float) -> int:
        return max(1, round(fraction * h))

    cx = (w - 1) / 2
    drop = 0.12 * h * (1 - math.cos(1.5 * phase)) / 2
    foot_y, hip_y = h - 1 - thick(0.08) / 2, 0.55 * h + drop
    leg_len = foot_y - 0.55 * h
    spread = math.sqrt(max(leg_len**2 - (foot_y - hip_y) ** 2, 0.0))
    for side in (-1, 1):
        hip_x = cx + side * 0.05 * h
        cv2.line(
            labels,
            pt(hip_x, hip_y),
            pt(hip_x + side * spread, foot_y),
            3,
            thick(0.08),
            cv2.LINE_8,
            _POINT_SHIFT,
        )
    torso_half, shoulder_y = 0.1 * h, 0.17 * h + drop
    cv2.rectangle(
        labels,
        pt(cx - torso_half, 0.14 * h + drop),
        pt(cx + torso_half, hip_y),
        2,
        -1,
        cv2.LINE_8,
        _POINT_SHIFT,
    )
    for side, lag in ((-1, 0.0), (1, math.pi / 4)):
        angle = 1.2 + 0.9 * math.sin(phase - lag)
        shoulder_x = cx + side * torso_half
        hand = (
            shoulder_x + side * 0.36 * h * math.sin(angle),
            shoulder_y + 0.36 * h * math.cos(angle),
        )
        cv2.line(
            labels,
            pt(shoulder_x, shoulder_y),
            pt(*hand),
            1,
            thick(0.06),
            cv2.LINE_8,
            _POINT_SHIFT,
        )
    head_r = max(1.0, 0.07 * h)
    cv2.circle(labels, pt(cx, head_r + drop), round(head_r * one), 1, -1, cv2.LINE_8, _POINT_SHIFT)
    ys, xs = np.nonzero(labels)
    if not len(xs):  # a canvas too small to draw in: one pixel of torso
        return np.full((1, 1), 2, np.uint8), (w // 2, h - 1)
    x0, y0 = int(xs.min()), int(ys.min())
    return labels[y0 : int(ys.max()) + 1, x0 : int(xs.max()) + 1], (x0, y0)


@dataclass(frozen=True)
class Occluder:
    """A static opaque shape drawn over the movers.

    style "text": a plate_bgr plate with lines of large dark text (text_bgr) on it;
    "plain": a solid plate_bgr bar, pole or wall; "bricks": a wall of plate_bgr bricks
    brick_px high with text_bgr mortar lines. Styles that do not fill their box (what lies
    between their parts shows through): "tree", a text_bgr elliptic crown over the top 60 %
    of the box on a plate_bgr trunk a quarter of its width; "fence", plate_bgr pickets
    brick_px wide with gaps of half that between them, on two text_bgr rails; "awning",
    vertical stripes brick_px wide of plate_bgr and text_bgr with a scalloped lower edge.
    A box reaching past the image border makes a wall edge.
    """

    box_xywh: tuple[int, int, int, int]
    text_lines: tuple[str, ...] = ("PETS", "2007", "TEXT")
    plate_bgr: BGR = (222, 226, 228)
    text_bgr: BGR = (28, 28, 32)
    style: OccluderStyle = "text"
    brick_px: int = 12

    def __post_init__(self) -> None:
        if min(self.box_xywh[2:]) < 1:
            raise ValueError(
                f"Occluder box_xywh width and height must be >= 1, got {self.box_xywh}"
            )
        _check_bgr("plate_bgr", self.plate_bgr)
        _check_bgr("text_bgr", self.text_bgr)
        styles = ("text", "plain", "bricks", "tree", "fence", "awning")
        if self.style not in styles:
            raise ValueError(f"style must be one of {styles}, got {self.style!r}")
        if self.brick_px < 3:
            raise ValueError(f"brick_px must be >= 3, got {self.brick_px}")


@dataclass(frozen=True)
class Distractor:
    """A static coloured shape painted on the background (under the movers)."""

    box_xywh: tuple[int, int, int, int]
    bgr: BGR
    shape: Literal["rect", "ellipse"] = "rect"

    def __post_init__(self) -> None:
        if min(self.box_xywh[2:]) < 1:
            raise ValueError(
                f"Distractor box_xywh width and height must be >= 1, got {self.box_xywh}"
            )
        _check_bgr("bgr", self.bgr)


@dataclass(frozen=True)
class SceneSpec:
    """Everything that defines a scene; `render_scene` turns it into frames and ground truth.

    Movers are drawn in order (a later one covers an earlier one), occluders over all movers.
    noise_sigma is the standard deviation of fresh per-frame Gaussian pixel noise (grey levels).
    Background texture: bg_block_px is the coarse cell (larger = smoother), bg_luma_range the
    (low, high) brightness multipliers of the palette colour (wider = more contrast),
    bg_palette "natural" (greys, greens, browns) or "grey". light_ramp is the brightness
    gain at the last frame, rising or falling linearly from 1 at frame 0 (a cloud, dusk);
    it applies to the whole picture before the noise, and does not change the ground truth.
    blur_sigma_px (0 = none) is a Gaussian blur of the drawn picture (soft optics), before
    the light and the noise; jpeg_quality (0 = none, else 1-100) round-trips each finished
    frame through JPEG at that quality, for the blocking and ringing of cheap cameras.
    light_flicker multiplies that gain by 1 + light_flicker * sin(2 pi t /
    light_flicker_period_frames) (a flickering lamp, or with a period of twice the clip and
    a negative amplitude a cloud that dims the scene and passes).
    greyscale True makes every finished frame grey (three equal channels, JPEG-coded as
    grey). Camera: camera_drift_px is the farthest the picture drifts from where it starts
    (a slow smooth random path), camera_jitter_px the standard deviation of a fresh
    per-frame shake, camera_seed their randomness; see `camera_offsets_px`. The background
    (with its distractors) moves by the exact sub-pixel offset, interpolated; movers and
    occluders, drawn in whole pixels, by the offset rounded, so the ground truth is the box
    drawn in the shifted picture.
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
    bg_block_px: int = _BG_BLOCK_PX
    bg_luma_range: tuple[float, float] = _BG_LUMA_RANGE
    bg_palette: BackgroundPalette = "natural"
    light_ramp: float = 1.0
    blur_sigma_px: float = 0.0
    jpeg_quality: int = 0
    light_flicker: float = 0.0
    light_flicker_period_frames: float = 0.0
    greyscale: bool = False
    camera_drift_px: float = 0.0
    camera_jitter_px: float = 0.0
    camera_seed: int = 0

    def __post_init__(self) -> None:
        for name, value, low in (
            ("width", self.width, 16),
            ("height", self.height, 16),
            ("frames", self.frames, 1),
        ):
            if value < low:
                raise ValueError(f"{name} must be >= {low}, got {value}")
        if not 0 < self.fps <= 1000:
            raise ValueError(f"fps must be in (0, 1000], got {self.fps}")
        if not 0 <= self.noise_sigma <= 64:
            raise ValueError(f"noise_sigma must be in [0, 64], got {self.noise_sigma}")
        ids = [m.mover_id for m in self.movers]
        if len(set(ids)) != len(ids):
            raise ValueError(f"movers must have distinct mover_id values, got {ids}")
        _check_texture(self.bg_block_px, self.bg_luma_range, self.bg_palette)
        if not 0.1 <= self.light_ramp <= 4.0:
            raise ValueError(
                f"light_ramp must be in [0.1, 4] (gain at the last frame), got {self.light_ramp}"
            )
        if not -0.9 <= self.light_flicker <= 0.9:
            raise ValueError(f"light_flicker must be in [-0.9, 0.9], got {self.light_flicker}")
        if self.light_flicker and self.light_flicker_period_frames <= 0:
            raise ValueError(
                "light_flicker_period_frames must be > 0 with a light_flicker, got "
                f"{self.light_flicker_period_frames}"
            )
        if not 0 <= self.blur_sigma_px <= 8:
            raise ValueError(
                f"blur_sigma_px must be in [0, 8] (0 = none), got {self.blur_sigma_px}"
            )
        if not 0 <= self.jpeg_quality <= 100:
            raise ValueError(
                f"jpeg_quality must be in [0, 100] (0 = no JPEG), got {self.jpeg_quality}"
            )
        if not 0 <= self.camera_drift_px <= 64:
            raise ValueError(f"camera_drift_px must be in [0, 64], got {self.camera_drift_px}")
        if not 0 <= self.camera_jitter_px <= 8:
            raise ValueError(f"camera_jitter_px must be in [0, 8], got {self.camera_jitter_px}")

    def camera_offsets_px(self) -> np.ndarray:
        """The camera's shift of the picture per frame, (frames, 2) float64 dx, dy in pixels.

        Drift: per axis a sum of three sines with periods of 0.6-2.5 clip lengths and random
        phases, from (0, 0) at frame 0, scaled so that its farthest point is camera_drift_px
        away; jitter: Gaussian camera_jitter_px per frame and axis, clipped at 2.5 sigma.
        All zeros without drift and jitter.
        """
        offsets = np.zeros((self.frames, 2))
        rng = np.random.default_rng(self.camera_seed)
        t = np.arange(self.frames)
        if self.camera_drift_px:
            for axis in range(2):
                for _ in range(3):
                    period = rng.uniform(0.6, 2.5) * self.frames
                    offsets[:, axis] += rng.uniform(0.3, 1.0) * np.sin(
                        2 * np.pi * t / period + rng.uniform(0, 2 * np.pi)
                    )
            offsets -= offsets[0]
            farthest = float(np.hypot(offsets[:, 0], offsets[:, 1]).max())
            if farthest > 0:
                offsets *= self.camera_drift_px / farthest
        if self.camera_jitter_px:
            shake = rng.normal(0.0, self.camera_jitter_px, (self.frames, 2))
            offsets += np.clip(shake, -2.5 * self.camera_jitter_px, 2.5 * self.camera_jitter_px)
        return offsets

    def light_gain(self, frame: int) -> float:
        """Brightness multiplier at `frame`: the ramp (1 at frame 0, light_ramp at the last
        frame) times the flicker."""
        ramp = 1.0 + (self.light_ramp - 1.0) * frame / max(self.frames - 1, 1)
        if not self.light_flicker:
            return ramp
        phase = 2 * math.pi * frame / self.light_flicker_period_frames
        return ramp * (1.0 + self.light_flicker * math.sin(phase))


def _check_texture(block_px: int, luma_range: tuple[float, float], palette: str) -> None:
    if not 4 <= block_px <= 256:
        raise ValueError(f"bg_block_px must be in [4, 256], got {block_px}")
    if len(luma_range) != 2 or not 0 <= luma_range[0] <= luma_range[1] <= 3:
        raise ValueError(
            f"bg_luma_range must be (low, high) with 0 <= low <= high <= 3, got {luma_range}"
        )
    if palette not in ("natural", "grey"):
        raise ValueError(f"bg_palette must be 'natural' or 'grey', got {palette!r}")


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


def make_background(
    width: int,
    height: int,
    *,
    seed: int,
    block_px: int = _BG_BLOCK_PX,
    luma_range: tuple[float, float] = _BG_LUMA_RANGE,
    palette: BackgroundPalette = "natural",
) -> np.ndarray:
    """Smooth random texture of greys, greens and browns (or greys only), (H, W, 3) uint8 BGR.

    block_px: the coarse texture cell; luma_range: (low, high) brightness multipliers.
    """
    _check_texture(block_px, luma_range, palette)
    rng = np.random.default_rng(seed)

    def field_(block_px: int) -> np.ndarray:
        grid = rng.random((height // block_px + 2, width // block_px + 2)).astype(np.float32)
        return cv2.resize(grid, (width, height), interpolation=cv2.INTER_CUBIC)

    # The fields are drawn in this order whatever the palette, so a seed gives one texture.
    greenness = np.clip(field_(block_px * 4), 0, 1)[..., None]  # large patches of grass/soil
    brownness = np.clip(field_(block_px * 2), 0, 1)[..., None]
    luma = 0.75 * field_(block_px) + 0.25 * field_(block_px // 4)
    low, high = luma_range
    luma = (low + (high - low) * np.clip(luma, 0, 1))[..., None]
    grey, green, brown = (np.array(c, np.float32) for c in (_BG_GREY, _BG_GREEN, _BG_BROWN))
    if palette == "grey":
        colour = np.broadcast_to(grey, (height, width, 3))
    else:
        colour = grey + greenness * (green - grey)
        colour = colour + 0.6 * brownness * (brown - colour)
    return np.clip(colour * luma, 0, 255).astype(np.uint8)


def _clip_box(box: tuple[int, int, int, int], width: int, height: int) -> tuple[int, int, int, int]:
    x, y, w, h = box
    x0, y0 = max(x, 0), max(y, 0)
    x1, y1 = min(x + w, width), min(y + h, height)
    return x0, y0, max(x1 - x0, 0), max(y1 - y0, 0)


def _occluder_patch(occ: Occluder) -> tuple[np.ndarray, np.ndarray | None]:
    """The occluder's pixels, (h, w, 3) uint8, and which of them it covers, (h, w) bool
    (None: all); text is fitted to the plate's width."""
    w, h = occ.box_xywh[2], occ.box_xywh[3]
    plate = np.empty((h, w, 3), np.uint8)
    plate[:] = occ.plate_bgr
    if occ.style == "plain":
        return plate, None
    if occ.style == "bricks":
        return _bricks(plate, occ.brick_px, occ.text_bgr), None
    if occ.style in ("tree", "fence", "awning"):
        return _open_shape(plate, occ)
    lines = [line for line in occ.text_lines if line]
    if not lines:
        return plate, None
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
    return plate, None


def _open_shape(plate: np.ndarray, occ: Occluder) -> tuple[np.ndarray, np.ndarray]:
    """A tree, fence or awning drawn on `plate` in place, and the mask of what it covers."""
    h, w = plate.shape[:2]
    ys, xs = np.mgrid[0:h, 0:w]
    if occ.style == "tree":
        crown_h = max(1, round(0.6 * h))
        trunk = (np.abs(xs - (w - 1) / 2) <= w / 8) & (ys >= crown_h // 2)
        rx, ry = (xs - (w - 1) / 2) / (w / 2), (ys - (crown_h - 1) / 2) / (crown_h / 2)
        crown_mask = rx**2 + ry**2 <= 1.0
        plate[crown_mask] = occ.text_bgr
        return plate, trunk | crown_mask
    if occ.style == "fence":
        pitch = occ.brick_px + max(1, occ.brick_px // 2)
        pickets = (xs % pitch) < occ.brick_px
        rail_px = max(1, occ.brick_px // 3)
        rails = (np.abs(ys - round(0.25 * h)) < rail_px) | (np.abs(ys - round(0.7 * h)) < rail_px)
        plate[rails] = occ.text_bgr
        return plate, pickets | rails
    # awning: stripes, and a lower edge of half-discs one stripe pair wide
    plate[(xs // occ.brick_px) % 2 == 1] = occ.text_bgr
    radius = occ.brick_px
    body = ys < h - radius
    centre_x = (xs // (2 * radius)) * 2 * radius + radius
    scallop = (xs - centre_x) ** 2 + (ys - (h - radius)) ** 2 <= radius**2
    return plate, body | scallop


def _bricks(plate: np.ndarray, brick_px: int, mortar_bgr: BGR) -> np.ndarray:
    """Draw rows of bricks (2 x brick_px wide, offset by half a brick every other row) in place."""
    h, w = plate.shape[:2]
    brick_w = 2 * brick_px
    for row, y in enumerate(range(0, h, brick_px)):
        plate[y, :] = mortar_bgr
        offset = (row % 2) * brick_px
        for x in range(offset % brick_w, w, brick_w):
            plate[y : y + brick_px, x] = mortar_bgr
    return plate


def _static_layer(spec: SceneSpec, margin_px: int = 0) -> np.ndarray:
    """Background and distractors, with margin_px more on every side for a moving camera."""
    frame = make_background(
        spec.width + 2 * margin_px,
        spec.height + 2 * margin_px,
        seed=spec.background_seed,
        block_px=spec.bg_block_px,
        luma_range=spec.bg_luma_range,
        palette=spec.bg_palette,
    )
    for d in spec.distractors:
        x, y, w, h = d.box_xywh
        x, y = x + margin_px, y + margin_px
        if d.shape == "rect":
            cv2.rectangle(frame, (x, y), (x + w - 1, y + h - 1), d.bgr, thickness=-1)
        else:
            cv2.ellipse(
                frame,
                (x + w // 2, y + h // 2),
                (w // 2, h // 2),
                0,
                0,
                360,
                d.bgr,
                thickness=-1,
                lineType=cv2.LINE_AA,
            )
    return frame


def render_scene(spec: SceneSpec, *, seed: int) -> Scene:
    """Draw every frame of `spec` and its exact ground truth; `seed` drives the pixel noise."""
    rng = np.random.default_rng(seed)
    width, height = spec.width, spec.height
    camera = spec.camera_offsets_px()
    moving_camera = bool(camera.any())
    margin_px = math.ceil(float(np.abs(camera).max())) + 1 if moving_camera else 0
    static = _static_layer(spec, margin_px)
    occluders = [(o.box_xywh, _occluder_patch(o)) for o in spec.occluders]
    frames = np.empty((spec.frames, height, width, 3), np.uint8)
    # owner[y, x] = index of the mover whose pixel is on top there, -1 for background/occluder.
    owner = np.empty((height, width), np.int16)
    noise = np.empty((height, width, 3), np.float32)
    rows: list[tuple[float, ...]] = []
    for t in range(spec.frames):
        dx, dy = float(camera[t, 0]), float(camera[t, 1])
        if moving_camera:
            # dst(x, y) = static(x - dx + margin, y - dy + margin), bilinear: sub-pixel drift.
            shift = np.array([[1, 0, dx - margin_px], [0, 1, dy - margin_px]], np.float64)
            frame = cv2.warpAffine(
                static,
                shift,
                (width, height),
                flags=cv2.INTER_LINEAR,
                borderMode=cv2.BORDER_REFLECT,
            )
        else:
            frame = static.copy()
        owner.fill(-1)
        alive: list[tuple[int, tuple[int, int, int, int]]] = []
        full_px = np.zeros(len(spec.movers), np.int64)  # a walker's drawn pixel count
        for k, mover in enumerate(spec.movers):
            box = mover.box_at(t, spec.frames, camera_xy=(dx, dy))
            if box is None:
                continue
            alive.append((k, box))
            x, y, w, h = box
            if mover.pattern == "walker":
                labels = walker_mask(w, h, mover.stride_at(t))
                colours = (_HEAD_BGR, mover.body_bgr, mover.patch_bgr)
                full_px[k] = _draw_parts(frame, owner, box, labels, colours, k)
                continue
            if mover.pattern == "dancer":
                canvas = mover.canvas_at(t, spec.frames)
                assert canvas is not None  # alive, as box_at said
                labels = dancer_mask(canvas[2], canvas[3], mover.pose_phase(t))[0]
                colours = (_SKIN_BGR, mover.body_bgr, mover.patch_bgr)
                full_px[k] = _draw_parts(frame, owner, box, labels, colours, k)
                continue
            _fill(frame, owner, (x, y, w, h), mover.body_bgr, k, width, height)
            if mover.pattern == "stripes":
                for sy in range(y + mover.stripe_px, y + h, 2 * mover.stripe_px):
                    _fill(
                        frame,
                        owner,
                        (x, sy, w, min(mover.stripe_px, y + h - sy)),
                        mover.patch_bgr,
                        k,
                        width,
                        height,
                    )
            else:
                # Inner patch: the middle half in each direction, at least 1 px.
                pw, ph = max(1, w // 2), max(1, h // 2)
                _fill(
                    frame,
                    owner,
                    (x + (w - pw) // 2, y + (h - ph) // 2, pw, ph),
                    mover.patch_bgr,
                    k,
                    width,
                    height,
                )
        for (ox, oy, ow, oh), (patch, covers) in occluders:
            ox, oy = ox + round(dx), oy + round(dy)  # whole pixels, as the movers
            cx, cy, cw, ch = _clip_box((ox, oy, ow, oh), width, height)
            if cw and ch:
                part = patch[cy - oy : cy - oy + ch, cx - ox : cx - ox + cw]
                if covers is None:
                    frame[cy : cy + ch, cx : cx + cw] = part
                    owner[cy : cy + ch, cx : cx + cw] = -1
                else:
                    cover = covers[cy - oy : cy - oy + ch, cx - ox : cx - ox + cw]
                    frame[cy : cy + ch, cx : cx + cw][cover] = part[cover]
                    owner[cy : cy + ch, cx : cx + cw][cover] = -1
        if alive:
            counts = np.bincount(owner[owner >= 0].ravel(), minlength=len(spec.movers))
            for k, box in alive:
                clipped = _clip_box(box, width, height)
                if clipped[2] == 0 or clipped[3] == 0 or not spec.movers[k].in_truth:
                    continue  # wholly outside the image, or a passer-by: no row
                visibility = counts[k] / (full_px[k] or box[2] * box[3])
                rows.append((t, spec.movers[k].mover_id, *clipped, float(visibility)))
        if spec.blur_sigma_px > 0:
            frame = cv2.GaussianBlur(frame, (0, 0), spec.blur_sigma_px)
        gain = spec.light_gain(t)
        if spec.noise_sigma > 0 or gain != 1.0:
            # In place in one float32 buffer: this is most of the rendering time.
            if spec.noise_sigma > 0:
                rng.standard_normal(dtype=np.float32, out=noise)
                noise *= spec.noise_sigma
            else:
                noise.fill(0.0)
            if gain == 1.0:
                noise += frame
            else:
                noise += np.multiply(frame, np.float32(gain), dtype=np.float32)
            noise += 0.5  # round half up on the truncating cast below
            np.clip(noise, 0, 255, out=noise)
            frame = noise.astype(np.uint8)
        if spec.greyscale:
            grey = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
            if spec.jpeg_quality:
                grey = _jpeg_round_trip(grey, spec.jpeg_quality, t)
            frame = cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR)
        elif spec.jpeg_quality:
            frame = _jpeg_round_trip(frame, spec.jpeg_quality, t)
        frames[t] = frame
    gt = np.array(rows, np.float64).reshape(-1, len(GT_COLUMNS))
    return Scene(spec, frames, gt)


def _jpeg_round_trip(image: np.ndarray, quality: int, t: int) -> np.ndarray:
    """Encode and decode a BGR or grey image as JPEG at `quality`."""
    _, jpeg = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, quality])
    decoded = cv2.imdecode(jpeg, cv2.IMREAD_COLOR if image.ndim == 3 else cv2.IMREAD_GRAYSCALE)
    if decoded is None:
        raise RuntimeError(f"JPEG round trip of frame {t} failed")
    return decoded


def _draw_parts(
    frame: np.ndarray,
    owner: np.ndarray,
    box: tuple[int, int, int, int],
    labels: np.ndarray,
    colours: tuple[BGR, BGR, BGR],
    index: int,
) -> int:
    """Draw part labels 1, 2, 3 of a figure filling `box` in `colours`, in place; returns its
    full (unclipped) pixel count."""
    x, y, _, _ = box
    height, width = owner.shape
    x0, y0, cw, ch = _clip_box(box, width, height)
    if cw and ch:
        local = labels[y0 - y : y0 - y + ch, x0 - x : x0 - x + cw]
        region = frame[y0 : y0 + ch, x0 : x0 + cw]
        for label, bgr in enumerate(colours, start=1):
            region[local == label] = bgr
        owner[y0 : y0 + ch, x0 : x0 + cw][local > 0] = index
    return int(np.count_nonzero(labels))


def _fill(
    frame: np.ndarray,
    owner: np.ndarray,
    box: tuple[int, int, int, int],
    bgr: BGR,
    index: int,
    width: int,
    height: int,
) -> None:
    x, y, w, h = _clip_box(box, width, height)
    if w and h:
        frame[y : y + h, x : x + w] = bgr
        owner[y : y + h, x : x + w] = index


# ---------------------------------------------------------------------------------------
# Ready-made scenes. Layouts are fractions of the frame, so smaller/shorter versions keep
# the same story (the occlusion still happens mid-clip); sizes scale with width / 640.

# Saturated hues outside the background's (OpenCV hue about 15-60): red 0, cyan 90, blue 108,
# magenta 148, pink 169. Distractors use yellow 25 and orange 14: saturated, but in no mover.
_RED, _BLUE, _MAGENTA = (35, 35, 205), (200, 95, 25), (190, 45, 180)
_CYAN, _PINK = (210, 200, 30), (120, 50, 235)
_DISTRACT_YELLOW, _DISTRACT_ORANGE = (35, 205, 235), (30, 120, 230)


def _layout(
    width: int,
    height: int,
    frames: int,
    start: tuple[float, float],
    end: tuple[float, float],
    first: int = 0,
) -> tuple[tuple[float, float], tuple[float, float]]:
    """Start centre and velocity (px/frame) that go from `start` to `end` (fractions of the
    frame)."""
    span = max(frames - 1 - first, 1)
    return (
        (start[0] * width, start[1] * height),
        ((end[0] - start[0]) * width / span, (end[1] - start[1]) * height / span),
    )


def _text_block(width: int, height: int) -> Occluder:
    # Wide enough (>= 2x the target's width) that the target is wholly hidden for a while.
    w, h = round(0.24 * width), round(0.34 * height)
    return Occluder(
        (round(0.5 * width - w / 2), round(0.5 * height - h / 2), w, h),
        text_lines=("PETS", "2007", "TEXT"),
    )


def occlusion_scene(width: int = 640, height: int = 480, frames: int = 150) -> SceneSpec:
    """One car-like target crossing left to right, wholly behind a text block mid-clip."""
    s = width / 640
    target = Mover(
        1,
        _RED,
        _CYAN,
        (64 * s, 40 * s),
        *_layout(width, height, frames, (0.1, 0.5), (0.9, 0.5)),
        wiggle_px=(0.0, 6 * s),
        wiggle_period_frames=frames / 2,
    )
    distractors = (
        Distractor(
            (round(0.08 * width), round(0.12 * height), round(40 * s), round(28 * s)),
            _DISTRACT_YELLOW,
        ),
        Distractor(
            (round(0.78 * width), round(0.78 * height), round(46 * s), round(46 * s)),
            _DISTRACT_ORANGE,
            "ellipse",
        ),
    )
    return SceneSpec(
        width,
        height,
        frames,
        25.0,
        (target,),
        (_text_block(width, height),),
        distractors,
        background_seed=7,
    )


def three_movers_scene(width: int = 640, height: int = 480, frames: int = 150) -> SceneSpec:
    """Three movers of different colours; 1 passes behind the text block, 2 grows, 3 enters late."""
    s = width / 640
    late = round(0.13 * frames)
    movers = (
        # Crosses the frame horizontally through the text block.
        Mover(
            1,
            _RED,
            _CYAN,
            (60 * s, 40 * s),
            *_layout(width, height, frames, (0.07, 0.5), (0.95, 0.5)),
        ),
        # Walks down the left side, coming closer (growing).
        Mover(
            2,
            _BLUE,
            _PINK,
            (40 * s, 70 * s),
            *_layout(width, height, frames, (0.22, 0.13), (0.31, 0.8)),
            size_change_pct=30.0,
        ),
        # Enters from the right edge later, drifting left along the bottom, wiggling and shrinking.
        Mover(
            3,
            _MAGENTA,
            _CYAN,
            (54 * s, 54 * s),
            *_layout(width, height, frames, (1.04, 0.84), (0.47, 0.76), first=late),
            wiggle_px=(0.0, 10 * s),
            wiggle_period_frames=frames / 3,
            size_change_pct=-20.0,
            first_frame=late,
        ),
    )
    distractors = (
        Distractor(
            (round(0.72 * width), round(0.1 * height), round(44 * s), round(30 * s)),
            _DISTRACT_YELLOW,
        ),
        Distractor(
            (round(0.05 * width), round(0.86 * height), round(40 * s), round(40 * s)),
            _DISTRACT_ORANGE,
            "ellipse",
        ),
    )
    return SceneSpec(
        width,
        height,
        frames,
        25.0,
        movers,
        (_text_block(width, height),),
        distractors,
        background_seed=11,
    )


def tiny_scene(width: int = 160, height: int = 120, frames: int = 30) -> SceneSpec:
    """One small mover at constant velocity over a textured background, for unit tests."""
    s = width / 160
    mover = Mover(
        1, _RED, _CYAN, (24 * s, 16 * s), *_layout(width, height, frames, (0.2, 0.4), (0.75, 0.6))
    )
    return SceneSpec(width, height, frames, 25.0, (mover,), background_seed=3)


# ---------------------------------------------------------------------------------------
# Generated settings: scene designs as data, each rendered per seed. The split keeps some
# designs out of tuning, so a test scene is not the scene the tracker was tuned on.

SettingSplit = Literal["tuning", "held_out"]
SettingKind = Literal["occlusion", "single", "multi"]
SceneDesign = Callable[[np.random.Generator, int, int, int], SceneSpec]
"""(rng, width, height, frames) -> SceneSpec; rng jitters paths and picks the background."""

_DARK_BODY, _DARK_PATCH = (44, 44, 50), (66, 64, 70)  # dark clothes: low saturation, low value
_YELLOW_STRIPE, _GREEN = (40, 190, 220), (60, 170, 40)
_DARK_RED = (50, 45, 170)  # a look-alike of _RED
_POLE_BGR, _WALL_BGR, _MORTAR_BGR = (70, 72, 78), (92, 110, 150), (190, 195, 200)


@dataclass(frozen=True)
class GeneratedSetting:
    """A named scene design with its split and default size.

    kind "occlusion": one target (id 1), fully visible at frame 0, hidden mid-clip down to
    a visibility of at most `hidden_to` (0 = wholly hidden), fully visible again later.
    kind "single": one target (id 1) that need not be hidden (passers-by may cover it);
    kind "multi": several movers. `varies` says what the design changes against the
    original scenes.
    """

    name: str
    split: SettingSplit
    kind: SettingKind
    varies: str
    design: SceneDesign = field(repr=False)
    width: int = 640
    height: int = 480
    frames: int = 150
    hidden_to: float = 0.0

    def spec(
        self,
        seed: int,
        *,
        width: int | None = None,
        height: int | None = None,
        frames: int | None = None,
    ) -> SceneSpec:
        """The scene for `seed` (path jitter, background); sizes default to the setting's."""
        if seed < 0:
            raise ValueError(f"seed must be >= 0, got {seed}")
        rng = np.random.default_rng([zlib.crc32(self.name.encode()), seed])
        return self.design(
            rng,
            self.width if width is None else width,
            self.height if height is None else height,
            self.frames if frames is None else frames,
        )


def _corner_distractors(width: int, height: int) -> tuple[Distractor, ...]:
    s = width / 640
    return (
        Distractor(
            (round(0.06 * width), round(0.08 * height), round(40 * s), round(28 * s)),
            _DISTRACT_YELLOW,
        ),
        Distractor(
            (round(0.84 * width), round(0.84 * height), round(44 * s), round(44 * s)),
            _DISTRACT_ORANGE,
            "ellipse",
        ),
    )


def _bg_seed(rng: np.random.Generator) -> int:
    return int(rng.integers(0, 2**31 - 1))


def _crossing_path(
    rng: np.random.Generator,
    width: int,
    height: int,
    frames: int,
    y: float,
    x0: float = 0.08,
    x1: float = 0.92,
) -> tuple[tuple[float, float], tuple[float, float]]:
    """Left-to-right path at height fraction y, start, end and y jittered by the rng."""
    dy = rng.uniform(-0.03, 0.03)
    return _layout(
        width,
        height,
        frames,
        (x0 + rng.uniform(-0.02, 0.02), y + dy),
        (x1 + rng.uniform(-0.02, 0.02), y + dy + rng.uniform(-0.02, 0.02)),
    )


def _text_plate_design(rng: np.random.Generator, width: int, height: int, frames: int) -> SceneSpec:
    s = width / 640
    target = Mover(
        1,
        _RED,
        _CYAN,
        (64 * s, 40 * s),
        *_crossing_path(rng, width, height, frames, 0.5),
        wiggle_px=(0.0, 6 * s),
        wiggle_period_frames=frames / 2,
    )
    return SceneSpec(
        width,
        height,
        frames,
        25.0,
        (target,),
        (_text_block(width, height),),
        _corner_distractors(width, height),
        background_seed=_bg_seed(rng),
    )


def _fast_design(rng: np.random.Generator, width: int, height: int, frames: int) -> SceneSpec:
    # Crosses 0.9 of the frame in `frames` (60 by default: about 10 px/frame at 640 wide).
    s = width / 640
    target = Mover(
        1,
        _BLUE,
        _PINK,
        (48 * s, 36 * s),
        *_crossing_path(rng, width, height, frames, 0.5, 0.07, 0.95),
    )
    return SceneSpec(
        width,
        height,
        frames,
        25.0,
        (target,),
        (_text_block(width, height),),
        _corner_distractors(width, height),
        background_seed=_bg_seed(rng),
    )


def _growing_bar_design(
    rng: np.random.Generator, width: int, height: int, frames: int
) -> SceneSpec:
    # Comes closer: 40x26 -> 2.2x; mid-clip it is about 64 wide, behind a 0.15-wide bar.
    s = width / 640
    target = Mover(
        1,
        _MAGENTA,
        _CYAN,
        (40 * s, 26 * s),
        *_crossing_path(rng, width, height, frames, 0.45),
        size_change_pct=120.0,
    )
    w = round(0.15 * width)
    bar = Occluder(
        (round(0.5 * width - w / 2), round(0.1 * height), w, round(0.8 * height)),
        plate_bgr=(150, 140, 120),
        style="plain",
    )
    return SceneSpec(
        width,
        height,
        frames,
        25.0,
        (target,),
        (bar,),
        _corner_distractors(width, height),
        background_seed=_bg_seed(rng),
    )


def _bricks_fine_design(
    rng: np.random.Generator, width: int, height: int, frames: int
) -> SceneSpec:
    s = width / 640
    target = Mover(
        1, _RED, _CYAN, (56 * s, 40 * s), *_crossing_path(rng, width, height, frames, 0.5)
    )
    w, h = round(0.22 * width), round(0.3 * height)
    plate = Occluder(
        (round(0.5 * width - w / 2), round(0.5 * height - h / 2), w, h),
        plate_bgr=_WALL_BGR,
        text_bgr=_MORTAR_BGR,
        style="bricks",
        brick_px=max(3, round(12 * s)),
    )
    return SceneSpec(
        width,
        height,
        frames,
        25.0,
        (target,),
        (plate,),
        _corner_distractors(width, height),
        background_seed=_bg_seed(rng),
        bg_block_px=6,
        bg_luma_range=(0.45, 1.6),
    )


def _pole_design(rng: np.random.Generator, width: int, height: int, frames: int) -> SceneSpec:
    # The pole is 0.6 of the target's width: it hides the middle (all of the inner patch),
    # never the whole target.
    s = width / 640
    size = (60 * s, 44 * s)
    target = Mover(
        1,
        _RED,
        _CYAN,
        size,
        *_crossing_path(rng, width, height, frames, 0.55),
        wiggle_px=(0.0, 4 * s),
        wiggle_period_frames=frames / 3,
    )
    w = max(1, round(0.6 * size[0]))
    pole = Occluder(
        (round(0.5 * width - w / 2), -1, w, round(0.9 * height)), plate_bgr=_POLE_BGR, style="plain"
    )
    return SceneSpec(
        width,
        height,
        frames,
        25.0,
        (target,),
        (pole,),
        _corner_distractors(width, height),
        background_seed=_bg_seed(rng),
        bg_block_px=32,
        bg_luma_range=(0.8, 1.2),
    )


def _dark_pedestrian_design(
    rng: np.random.Generator, width: int, height: int, frames: int
) -> SceneSpec:
    # Upright, dark and grey on a grey background, bobbing as it walks, behind the text plate.
    s = width / 640
    target = Mover(
        1,
        _DARK_BODY,
        _DARK_PATCH,
        (26 * s, 64 * s),
        *_crossing_path(rng, width, height, frames, 0.5, 0.12, 0.88),
        wiggle_px=(0.0, 3 * s),
        wiggle_period_frames=12.0,
    )
    return SceneSpec(
        width,
        height,
        frames,
        25.0,
        (target,),
        (_text_block(width, height),),
        _corner_distractors(width, height),
        background_seed=_bg_seed(rng),
        bg_palette="grey",
    )


def _light_ramp_design(rng: np.random.Generator, width: int, height: int, frames: int) -> SceneSpec:
    # Dusk: the whole picture darkens to 0.55 of its brightness over the clip.
    return replace(_text_plate_design(rng, width, height, frames), light_ramp=0.55)


def _small_large_design(
    rng: np.random.Generator, width: int, height: int, frames: int
) -> SceneSpec:
    # A 24x16 target (at 960 wide) behind a plate 4x its width.
    s = width / 960
    target = Mover(
        1,
        _RED,
        _CYAN,
        (24 * s, 16 * s),
        *_crossing_path(rng, width, height, frames, 0.6),
        wiggle_px=(0.0, 4 * s),
        wiggle_period_frames=frames / 2,
    )
    w, h = round(0.1 * width), round(0.16 * height)
    plate = Occluder(
        (round(0.5 * width - w / 2), round(0.6 * height - h / 2), w, h), text_lines=("BUS", "STOP")
    )
    return SceneSpec(
        width,
        height,
        frames,
        25.0,
        (target,),
        (plate,),
        _corner_distractors(width, height),
        background_seed=_bg_seed(rng),
    )


def _striped_low_wall_design(
    rng: np.random.Generator, width: int, height: int, frames: int
) -> SceneSpec:
    # A striped body walks behind a low brick wall that runs off the bottom edge: mid-clip
    # only its top (under half) shows.
    s = width / 640
    target = Mover(
        1,
        _YELLOW_STRIPE,
        _GREEN,
        (44 * s, 60 * s),
        *_layout(
            width,
            height,
            frames,
            (0.08 + rng.uniform(-0.02, 0.02), 0.47),
            (0.92 + rng.uniform(-0.02, 0.02), 0.47),
        ),
        pattern="stripes",
        stripe_px=max(1, round(6 * s)),
    )
    wall = Occluder(
        (round(0.35 * width), round(0.46 * height), round(0.3 * width), round(0.6 * height)),
        plate_bgr=_WALL_BGR,
        text_bgr=_MORTAR_BGR,
        style="bricks",
        brick_px=max(3, round(10 * s)),
    )
    return SceneSpec(
        width,
        height,
        frames,
        25.0,
        (target,),
        (wall,),
        _corner_distractors(width, height),
        background_seed=_bg_seed(rng),
    )


def _four_movers_design(
    rng: np.random.Generator, width: int, height: int, frames: int
) -> SceneSpec:
    s = width / 640
    late = round(0.2 * frames)
    movers = (
        Mover(
            1,
            _RED,
            _CYAN,
            (60 * s, 40 * s),
            *_crossing_path(rng, width, height, frames, 0.5, 0.08, 0.94),
        ),
        Mover(
            2,
            _BLUE,
            _PINK,
            (36 * s, 60 * s),
            *_layout(width, height, frames, (0.2, 0.12), (0.28, 0.8)),
            size_change_pct=40.0,
        ),
        Mover(
            3,
            _YELLOW_STRIPE,
            _MAGENTA,
            (50 * s, 36 * s),
            *_layout(width, height, frames, (0.95, 0.2), (0.45, 0.24), first=late),
            pattern="stripes",
            stripe_px=max(1, round(6 * s)),
            first_frame=late,
            size_change_pct=-30.0,
        ),
        Mover(
            4,
            _MAGENTA,
            _GREEN,
            (44 * s, 44 * s),
            *_layout(width, height, frames, (0.7, 0.85), (0.9, 0.7)),
            wiggle_px=(8 * s, 0.0),
            wiggle_period_frames=frames / 4,
        ),
    )
    return SceneSpec(
        width,
        height,
        frames,
        25.0,
        movers,
        (_text_block(width, height),),
        _corner_distractors(width, height),
        background_seed=_bg_seed(rng),
    )


def _crossing_lookalikes_design(
    rng: np.random.Generator, width: int, height: int, frames: int
) -> SceneSpec:
    # Two red-bodied movers cross mid-clip; the second passes in front of the first.
    s = width / 640
    dy = rng.uniform(-0.03, 0.03)
    movers = (
        Mover(
            1,
            _RED,
            _CYAN,
            (56 * s, 40 * s),
            *_layout(width, height, frames, (0.08, 0.42 + dy), (0.92, 0.52 + dy)),
        ),
        Mover(
            2,
            _DARK_RED,
            _PINK,
            (56 * s, 40 * s),
            *_layout(width, height, frames, (0.92, 0.56 + dy), (0.08, 0.46 + dy)),
        ),
    )
    return SceneSpec(
        width,
        height,
        frames,
        25.0,
        movers,
        (),
        _corner_distractors(width, height),
        background_seed=_bg_seed(rng),
    )


def _five_movers_dusk_design(
    rng: np.random.Generator, width: int, height: int, frames: int
) -> SceneSpec:
    s = width / 640
    late = round(0.25 * frames)
    movers = (
        Mover(
            1,
            _RED,
            _CYAN,
            (56 * s, 38 * s),
            *_crossing_path(rng, width, height, frames, 0.35, 0.08, 0.94),
        ),
        Mover(
            2,
            _DARK_BODY,
            _DARK_PATCH,
            (24 * s, 60 * s),
            *_layout(width, height, frames, (0.85, 0.6), (0.15, 0.62)),
            wiggle_px=(0.0, 3 * s),
            wiggle_period_frames=12.0,
        ),
        Mover(
            3,
            _BLUE,
            _PINK,
            (40 * s, 40 * s),
            *_layout(width, height, frames, (0.12, 0.85), (0.4, 0.7)),
            size_change_pct=-35.0,
        ),
        Mover(
            4,
            _YELLOW_STRIPE,
            _GREEN,
            (38 * s, 52 * s),
            *_layout(width, height, frames, (0.6, 1.05), (0.75, 0.4), first=late),
            pattern="stripes",
            stripe_px=max(1, round(5 * s)),
            first_frame=late,
        ),
        Mover(
            5,
            _MAGENTA,
            _CYAN,
            (30 * s, 20 * s),
            *_layout(width, height, frames, (0.3, 0.12), (0.8, 0.14)),
        ),
    )
    w = round(0.035 * width)
    pole = Occluder(
        (round(0.5 * width - w / 2), -1, w, round(0.95 * height)),
        plate_bgr=_POLE_BGR,
        style="plain",
    )
    return SceneSpec(
        width,
        height,
        frames,
        25.0,
        movers,
        (pole,),
        _corner_distractors(width, height),
        background_seed=_bg_seed(rng),
        bg_block_px=28,
        bg_luma_range=(0.75, 1.25),
        light_ramp=0.6,
    )


# Colours of the widened tuning settings: a low-saturation olive coat, a tree, a lamp post,
# a fence and an awning (none of them the held-out pole, wall or plate).
_OLIVE_BODY, _OLIVE_PATCH = (62, 92, 98), (104, 108, 112)
_TRUNK_BGR, _CROWN_BGR = (40, 62, 90), (46, 98, 58)
_LAMP_BGR, _FENCE_BGR, _RAIL_BGR = (175, 178, 182), (200, 214, 222), (120, 130, 140)
_AWNING_BGR, _AWNING_STRIPE_BGR = (60, 60, 190), (225, 225, 230)


def _tree(width: int, height: int, x: float, crown_w: float) -> Occluder:
    """A tree standing on the ground, its crown crown_w of the frame wide, centred at x."""
    w = round(crown_w * width)
    return Occluder(
        (round(x * width - w / 2), round(0.04 * height), w, round(0.8 * height)),
        plate_bgr=_TRUNK_BGR,
        text_bgr=_CROWN_BGR,
        style="tree",
    )


def _three_movers_tree_design(
    rng: np.random.Generator, width: int, height: int, frames: int
) -> SceneSpec:
    # Two movers are in the first frames (the background is built with them in it); the blue
    # one stops for 30 frames; the dark one passes behind the tree; the light rises.
    s = width / 640
    dy = rng.uniform(-0.03, 0.03)
    movers = (
        Mover(
            1,
            _DARK_BODY,
            _DARK_PATCH,
            (26 * s, 62 * s),
            *_layout(width, height, frames, (0.12, 0.62 + dy), (0.88, 0.6 + dy)),
            wiggle_px=(0.0, 3 * s),
            wiggle_period_frames=12.0,
        ),
        Mover(
            2,
            _BLUE,
            _PINK,
            (48 * s, 36 * s),
            *_layout(width, height, frames - 30, (0.82, 0.22 + dy), (0.2, 0.3 + dy)),
            pause_at=round(0.35 * frames),
            pause_frames=30,
        ),
        Mover(
            3,
            _OLIVE_BODY,
            _OLIVE_PATCH,
            (40 * s, 44 * s),
            *_layout(width, height, frames, (0.3, 1.02), (0.36, 0.4), first=round(0.1 * frames)),
            first_frame=round(0.1 * frames),
        ),
    )
    return SceneSpec(
        width,
        height,
        frames,
        25.0,
        movers,
        (_tree(width, height, 0.42 + rng.uniform(-0.03, 0.03), 0.16),),
        _corner_distractors(width, height),
        background_seed=_bg_seed(rng),
        light_ramp=1.3,
    )


def _six_movers_flicker_design(
    rng: np.random.Generator, width: int, height: int, frames: int
) -> SceneSpec:
    # Six movers under a flickering lamp (+-12 %): two cross, one stops, one enters late,
    # one is dark; a lamp post stands in the middle.
    s = width / 640
    late = round(0.3 * frames)
    dy = rng.uniform(-0.03, 0.03)
    movers = (
        Mover(
            1,
            _RED,
            _CYAN,
            (54 * s, 36 * s),
            *_layout(width, height, frames, (0.08, 0.45 + dy), (0.9, 0.5 + dy)),
        ),
        Mover(
            2,
            _MAGENTA,
            _GREEN,
            (44 * s, 40 * s),
            *_layout(width, height, frames, (0.9, 0.55 + dy), (0.1, 0.44 + dy)),
            pattern="stripes",
            stripe_px=max(1, round(5 * s)),
        ),
        Mover(
            3,
            _DARK_BODY,
            _DARK_PATCH,
            (24 * s, 58 * s),
            *_layout(width, height, frames, (0.2, 0.18), (0.3, 0.82)),
            wiggle_px=(0.0, 3 * s),
            wiggle_period_frames=12.0,
        ),
        Mover(
            4,
            _BLUE,
            _PINK,
            (40 * s, 44 * s),
            *_layout(width, height, frames, (1.03, 0.82), (0.62, 0.78), first=late),
            first_frame=late,
            size_change_pct=-25.0,
        ),
        Mover(
            5,
            _YELLOW_STRIPE,
            _MAGENTA,
            (36 * s, 36 * s),
            *_layout(width, height, frames - 25, (0.72, 0.12), (0.9, 0.35)),
            pause_at=round(0.3 * frames),
            pause_frames=25,
        ),
        Mover(
            6,
            _CYAN,
            _RED,
            (30 * s, 22 * s),
            *_layout(width, height, frames, (0.45, 0.92), (0.8, 0.68)),
            size_change_pct=30.0,
        ),
    )
    w = max(2, round(0.02 * width))
    lamp = Occluder(
        (round((0.42 + rng.uniform(-0.02, 0.02)) * width), round(0.15 * height), w, height),
        plate_bgr=_LAMP_BGR,
        style="plain",
    )
    return SceneSpec(
        width,
        height,
        frames,
        25.0,
        movers,
        (lamp,),
        _corner_distractors(width, height),
        background_seed=_bg_seed(rng),
        light_flicker=0.12,
        light_flicker_period_frames=37.0,
    )


def _stop_and_go_design(
    rng: np.random.Generator, width: int, height: int, frames: int
) -> SceneSpec:
    # Four movers, three of them in the first frame; two stop for 40 frames; a low fence
    # hides the lower part of the ones behind it; a cloud dims the light to 0.75 and passes.
    s = width / 640
    dy = rng.uniform(-0.03, 0.03)
    movers = (
        Mover(
            1,
            _OLIVE_BODY,
            _OLIVE_PATCH,
            (30 * s, 60 * s),
            *_layout(width, height, frames - 40, (0.15, 0.7 + dy), (0.85, 0.7 + dy)),
            pause_at=round(0.25 * frames),
            pause_frames=40,
        ),
        Mover(
            2,
            _RED,
            _CYAN,
            (50 * s, 34 * s),
            *_layout(width, height, frames, (0.25, 0.3 + dy), (0.75, 0.2 + dy)),
        ),
        Mover(
            3,
            _DARK_BODY,
            _DARK_PATCH,
            (26 * s, 60 * s),
            *_layout(width, height, frames - 40, (0.8, 0.45), (0.4, 0.5)),
            pause_at=round(0.45 * frames),
            pause_frames=40,
        ),
        Mover(
            4,
            _MAGENTA,
            _CYAN,
            (44 * s, 34 * s),
            *_layout(width, height, frames, (1.04, 0.85), (0.3, 0.9), first=round(0.2 * frames)),
            first_frame=round(0.2 * frames),
        ),
    )
    fence = Occluder(
        (round(0.3 * width), round(0.74 * height + dy * height), round(0.4 * width), height),
        plate_bgr=_FENCE_BGR,
        text_bgr=_RAIL_BGR,
        style="fence",
        brick_px=max(3, round(8 * s)),
    )
    return SceneSpec(
        width,
        height,
        frames,
        25.0,
        movers,
        (fence,),
        _corner_distractors(width, height),
        background_seed=_bg_seed(rng),
        light_flicker=-0.25,
        light_flicker_period_frames=2.0 * max(frames - 1, 1),
    )


def _fence_rising_design(
    rng: np.random.Generator, width: int, height: int, frames: int
) -> SceneSpec:
    # A target crosses behind a picket fence that runs off the bottom edge: mid-clip its
    # lower part shows only between the pickets; the light rises to 1.35.
    s = width / 640
    target = Mover(
        1,
        _MAGENTA,
        _CYAN,
        (52 * s, 44 * s),
        *_crossing_path(rng, width, height, frames, 0.56),
        wiggle_px=(0.0, 3 * s),
        wiggle_period_frames=frames / 3,
    )
    # The fence's top is just under the target's top mid-clip, whatever the path's jitter.
    mid_y = target.start_xy[1] + target.velocity_px_per_frame[1] * frames / 2
    fence = Occluder(
        (round(0.3 * width), round(mid_y - 0.4 * target.size_wh[1]), round(0.4 * width), height),
        plate_bgr=_FENCE_BGR,
        text_bgr=_RAIL_BGR,
        style="fence",
        brick_px=max(3, round(10 * s)),
    )
    return SceneSpec(
        width,
        height,
        frames,
        25.0,
        (target,),
        (fence,),
        _corner_distractors(width, height),
        background_seed=_bg_seed(rng),
        light_ramp=1.35,
    )


def _awning_flicker_design(
    rng: np.random.Generator, width: int, height: int, frames: int
) -> SceneSpec:
    # An upright target walks under a striped awning hanging from the top edge, which hides
    # its upper part; the light flickers (+-15 %).
    s = width / 640
    target = Mover(
        1,
        _BLUE,
        _PINK,
        (36 * s, 66 * s),
        *_crossing_path(rng, width, height, frames, 0.42),
    )
    # The awning's scallops reach to just under the target's middle mid-clip.
    mid_y = target.start_xy[1] + target.velocity_px_per_frame[1] * frames / 2
    awning = Occluder(
        (round(0.36 * width), -1, round(0.3 * width), round(mid_y + 0.2 * target.size_wh[1])),
        plate_bgr=_AWNING_BGR,
        text_bgr=_AWNING_STRIPE_BGR,
        style="awning",
        brick_px=max(3, round(14 * s)),
    )
    return SceneSpec(
        width,
        height,
        frames,
        25.0,
        (target,),
        (awning,),
        _corner_distractors(width, height),
        background_seed=_bg_seed(rng),
        light_flicker=0.15,
        light_flicker_period_frames=30.0,
    )


def _tree_cloud_design(rng: np.random.Generator, width: int, height: int, frames: int) -> SceneSpec:
    # A target passes wholly behind a tree's crown while a cloud dims the light to 0.75 and
    # passes.
    s = width / 640
    target = Mover(
        1,
        _YELLOW_STRIPE,
        _BLUE,
        (50 * s, 34 * s),
        *_crossing_path(rng, width, height, frames, 0.28),
        pattern="stripes",
        stripe_px=max(1, round(5 * s)),
    )
    return SceneSpec(
        width,
        height,
        frames,
        25.0,
        (target,),
        (_tree(width, height, 0.5, 0.3),),
        _corner_distractors(width, height),
        background_seed=_bg_seed(rng),
        light_flicker=-0.25,
        light_flicker_period_frames=2.0 * max(frames - 1, 1),
    )


# Clothes for the walkers: muted, like real pedestrians (torsos; legs).
_TORSO_BGR: tuple[BGR, ...] = (
    (95, 62, 45),  # navy
    (62, 62, 68),  # charcoal
    (50, 72, 112),  # brown
    (72, 96, 84),  # olive
    (62, 52, 122),  # maroon
    (150, 156, 162),  # light grey
)
_LEGS_BGR: tuple[BGR, ...] = ((112, 78, 52), (42, 42, 46), (108, 132, 150), (78, 78, 82))
_LANE_BGR, _FAR_TRUNK_BGR = (186, 188, 184), (58, 74, 92)


def _clothes(rng: np.random.Generator) -> tuple[BGR, BGR]:
    return (
        _TORSO_BGR[int(rng.integers(len(_TORSO_BGR)))],
        _LEGS_BGR[int(rng.integers(len(_LEGS_BGR)))],
    )


def _walker(
    mover_id: int,
    clothes: tuple[BGR, BGR],
    size_wh: tuple[float, float],
    path: tuple[tuple[float, float], tuple[float, float]],
    gait_frames: float,
    *,
    bob_px: float,
    size_change_pct: float = 0.0,
    in_truth: bool = True,
) -> Mover:
    return Mover(
        mover_id,
        clothes[0],
        clothes[1],
        size_wh,
        *path,
        wiggle_px=(0.0, bob_px),
        wiggle_period_frames=gait_frames,
        size_change_pct=size_change_pct,
        pattern="walker",
        in_truth=in_truth,
    )


def _small_walker_pole_design(
    rng: np.random.Generator, width: int, height: int, frames: int
) -> SceneSpec:
    # Seen from high up: a ~20x60 walker (at 768 wide) on a fine-grained grey road with a lane
    # line, crossing behind a pole 1.5x its width; three passers-by in the same clothes
    # family, one in the target's own torso colour, walk under it on nearby lanes.
    s = width / 768
    size = (20 * s * rng.uniform(0.9, 1.1), 60 * s * rng.uniform(0.92, 1.08))
    gait = rng.uniform(12, 16)
    y = rng.uniform(0.5, 0.6)
    clothes = _clothes(rng)
    target = _walker(
        1,
        clothes,
        size,
        _layout(width, height, frames, (0.14, y), (0.78, y + rng.uniform(0.02, 0.06))),
        gait,
        bob_px=1.5 * s,
        size_change_pct=rng.uniform(5, 15),
    )
    passers = (
        _walker(  # the other way, one lane up, passing the target mid-clip
            2,
            _clothes(rng),
            size,
            _layout(width, height, frames, (0.86, y - 0.09), (0.2, y - 0.07)),
            rng.uniform(12, 16),
            bob_px=1.5 * s,
            in_truth=False,
        ),
        _walker(  # the target's torso colour, same way, a lane down, slower
            3,
            (clothes[0], _LEGS_BGR[int(rng.integers(len(_LEGS_BGR)))]),
            (size[0] * 1.05, size[1] * 1.05),
            _layout(width, height, frames, (0.05, y + 0.14), (0.5, y + 0.15)),
            rng.uniform(12, 16),
            bob_px=1.5 * s,
            in_truth=False,
        ),
        _walker(  # crossing the road top to bottom, ahead of the target
            4,
            _clothes(rng),
            (size[0] * 0.9, size[1] * 0.9),
            _layout(width, height, frames, (0.66, 0.12), (0.6, 0.95)),
            rng.uniform(12, 16),
            bob_px=1.5 * s,
            in_truth=False,
        ),
    )
    pole_w = max(2, round(1.5 * size[0]))
    pole = Occluder(
        (round(rng.uniform(0.4, 0.5) * width), -1, pole_w, round(0.85 * height)),
        plate_bgr=_POLE_BGR,
        style="plain",
    )
    dash_w, dash_h = max(2, round(40 * s)), max(1, round(4 * s))
    lane = tuple(
        Distractor((round(x), round(0.78 * height), dash_w, dash_h), _LANE_BGR)
        for x in np.arange(0.02 * width, width, 3 * dash_w)
    )
    return SceneSpec(
        width,
        height,
        frames,
        25.0,
        (*passers, target),
        (pole,),
        lane,
        background_seed=_bg_seed(rng),
        noise_sigma=4.0,
        bg_block_px=6,
        bg_luma_range=(0.78, 1.12),
        bg_palette="grey",
        blur_sigma_px=0.8,
        jpeg_quality=int(rng.integers(45, 70)),
    )


def _far_walkers_tree_design(
    rng: np.random.Generator, width: int, height: int, frames: int
) -> SceneSpec:
    # Farther away: a ~14x44 walker (at 768 wide) going up and away (shrinking) on a low-contrast
    # campus (grass and paths), behind a tree trunk; a look-alike in the same clothes walks
    # beside it, and a passer-by crosses its path the other way.
    s = width / 768
    size = (14 * s * rng.uniform(0.9, 1.1), 44 * s * rng.uniform(0.92, 1.08))
    gait = rng.uniform(10, 14)
    x0, y0 = rng.uniform(0.15, 0.22), rng.uniform(0.62, 0.7)
    x1, y1 = x0 + rng.uniform(0.45, 0.55), y0 - rng.uniform(0.16, 0.22)
    clothes = _clothes(rng)
    target = _walker(
        1,
        clothes,
        size,
        _layout(width, height, frames, (x0, y0), (x1, y1)),
        gait,
        bob_px=1.0 * s,
        size_change_pct=-20.0,
    )
    lag = 2.6 * size[0] / width  # the companion walks 2.6 widths behind, a little lower
    dy = 0.6 * size[1] / height
    passers = (
        _walker(
            2,
            clothes,
            size,
            _layout(width, height, frames, (x0 - lag, y0 + dy), (x1 - lag, y1 + dy)),
            gait * rng.uniform(0.9, 1.1),
            bob_px=1.0 * s,
            size_change_pct=-20.0,
            in_truth=False,
        ),
        _walker(
            3,
            _clothes(rng),
            (size[0] * 1.1, size[1] * 1.1),
            _layout(width, height, frames, (x1 + 0.05, y1 + 0.02), (x0 - 0.02, y0 - 0.04)),
            rng.uniform(10, 14),
            bob_px=1.0 * s,
            in_truth=False,
        ),
    )
    # The trunk stands on the path about 40 % of the way along (entering it ~35-40 % through).
    tx = x0 + 0.42 * (x1 - x0)
    trunk_w = max(2, round(1.8 * size[0]))
    trunk = Occluder(
        (round(tx * width - trunk_w / 2), round(0.1 * height), trunk_w, round(0.75 * height)),
        plate_bgr=_FAR_TRUNK_BGR,
        style="plain",
    )
    return SceneSpec(
        width,
        height,
        frames,
        25.0,
        (*passers, target),
        (trunk,),
        _corner_distractors(width, height),
        background_seed=_bg_seed(rng),
        noise_sigma=3.0,
        bg_block_px=10,
        bg_luma_range=(0.82, 1.1),
        blur_sigma_px=1.0,
        jpeg_quality=int(rng.integers(40, 60)),
    )


# Greyscale clothes whose grey levels (0.299 R + 0.587 G + 0.114 B) lie outside the grey
# backgrounds' (about 90-140), so the figure's edge rows and columns differ from what is
# behind them: a dancer's torso dark or light, legs dark; walkers' torsos and legs.
_DANCER_TORSO_BGR: tuple[BGR, ...] = ((40, 40, 44), (205, 205, 210))
_DANCER_LEGS_BGR: BGR = (70, 70, 74)
_GREY_TORSO_BGR = tuple(c for c in _TORSO_BGR if c != (72, 96, 84))  # olive greys to ~90
_GREY_LEGS_BGR = tuple(c for c in _LEGS_BGR if c != (108, 132, 150))  # ~135


def _grey_dancer_design(
    rng: np.random.Generator, width: int, height: int, frames: int
) -> SceneSpec:
    # A dancer about half the frame high on a textured grey floor and wall, greyscale: its
    # arms swing and its knees bend over about two seconds (box width +-30 %, height +-10 %),
    # it sways and wanders slowly; the camera drifts up to ~10 px (at 400 wide), sub-pixel,
    # with a slight shake; soft optics and JPEG.
    s = width / 400
    canvas_h = 0.5 * height * rng.uniform(0.92, 1.08)
    period = rng.uniform(40, 60)
    x0, y = rng.uniform(0.36, 0.44), rng.uniform(0.5, 0.56)
    dancer = Mover(
        1,
        _DANCER_TORSO_BGR[int(rng.integers(len(_DANCER_TORSO_BGR)))],
        _DANCER_LEGS_BGR,
        (canvas_h, canvas_h),
        *_layout(width, height, frames, (x0, y), (x0 + rng.uniform(0.12, 0.2), y)),
        wiggle_px=(6 * s, 2 * s),
        wiggle_period_frames=period,
        size_change_pct=rng.uniform(-8, 8),
        pattern="dancer",
    )
    return SceneSpec(
        width,
        height,
        frames,
        25.0,
        (dancer,),
        background_seed=_bg_seed(rng),
        noise_sigma=3.0,
        bg_block_px=10,
        bg_luma_range=(0.72, 1.08),
        bg_palette="grey",
        blur_sigma_px=0.8,
        jpeg_quality=int(rng.integers(50, 75)),
        greyscale=True,
        camera_drift_px=rng.uniform(7, 10) * s,
        camera_jitter_px=0.3 * s,
        camera_seed=_bg_seed(rng),
    )


def _grey_walkers_design(
    rng: np.random.Generator, width: int, height: int, frames: int
) -> SceneSpec:
    # Greyscale, a hand-held camera (shake and a few px of drift): a ~30x90 walker (at 640
    # wide) crossing among three passers-by whose clothes look alike in grey: one in the
    # target's torso colour walks the same way just behind, one crosses in front of it (drawn
    # over it) the other way, one walks down the frame ahead of it.
    s = width / 640
    size = (30 * s * rng.uniform(0.9, 1.1), 90 * s * rng.uniform(0.92, 1.08))
    gait = rng.uniform(12, 16)
    y = rng.uniform(0.5, 0.58)
    clothes = (
        _GREY_TORSO_BGR[int(rng.integers(len(_GREY_TORSO_BGR)))],
        _GREY_LEGS_BGR[int(rng.integers(len(_GREY_LEGS_BGR)))],
    )
    target = _walker(
        1,
        clothes,
        size,
        _layout(width, height, frames, (0.12, y), (0.8, y + rng.uniform(-0.03, 0.03))),
        gait,
        bob_px=1.5 * s,
        size_change_pct=rng.uniform(-10, 10),
    )
    behind = (
        _walker(  # the target's torso colour, same way, a little higher and slower
            2,
            (clothes[0], _LEGS_BGR[int(rng.integers(len(_LEGS_BGR)))]),
            (size[0] * 0.95, size[1] * 0.95),
            _layout(width, height, frames, (0.02, y - 0.08), (0.55, y - 0.07)),
            rng.uniform(12, 16),
            bob_px=1.5 * s,
            in_truth=False,
        ),
        _walker(  # walking down the frame ahead of the target
            3,
            _clothes(rng),
            (size[0] * 0.9, size[1] * 0.9),
            _layout(width, height, frames, (0.7, 0.1), (0.64, 0.9)),
            rng.uniform(12, 16),
            bob_px=1.5 * s,
            in_truth=False,
        ),
    )
    in_front = _walker(  # the other way, a little lower (nearer): passes over the target
        4,
        _clothes(rng),
        (size[0] * 1.08, size[1] * 1.08),
        _layout(width, height, frames, (0.9, y + 0.05), (0.15, y + 0.06)),
        rng.uniform(12, 16),
        bob_px=1.5 * s,
        in_truth=False,
    )
    return SceneSpec(
        width,
        height,
        frames,
        25.0,
        (*behind, target, in_front),
        background_seed=_bg_seed(rng),
        noise_sigma=3.5,
        bg_block_px=8,
        bg_luma_range=(0.72, 1.08),
        bg_palette="grey",
        blur_sigma_px=0.7,
        jpeg_quality=int(rng.integers(45, 70)),
        greyscale=True,
        camera_drift_px=rng.uniform(3, 5) * s,
        camera_jitter_px=0.8 * s,
        camera_seed=_bg_seed(rng),
    )


def _drift_occluder_design(
    rng: np.random.Generator, width: int, height: int, frames: int
) -> SceneSpec:
    # The text-plate crossing with the camera drifting up to ~10 px (at 640 wide, sub-pixel)
    # and shaking slightly; soft optics and JPEG.
    s = width / 640
    return replace(
        _text_plate_design(rng, width, height, frames),
        blur_sigma_px=0.7,
        jpeg_quality=int(rng.integers(50, 75)),
        camera_drift_px=rng.uniform(7, 10) * s,
        camera_jitter_px=0.3 * s,
        camera_seed=_bg_seed(rng),
    )


def _slow_plaza_design(rng: np.random.Generator, width: int, height: int, frames: int) -> SceneSpec:
    # A plaza on a fine grey texture: two movers are there from the first frame and creep
    # (~0.5 px/frame, so the first frames' background holds them), a third there from the
    # first frame crosses at a normal pace, a fourth comes in later. Taller movers than the
    # other multi settings; JPEG, a slight blur.
    s = width / 720
    y = rng.uniform(0.55, 0.62)
    slow = rng.uniform(0.45, 0.6) * s
    late = round(0.3 * frames)
    movers = (
        Mover(
            1,
            (95, 62, 45),  # navy
            (150, 156, 162),  # light grey
            (34 * s, 90 * s),
            ((0.22 + rng.uniform(-0.03, 0.03)) * width, y * height),
            (slow, 0.0),
            wiggle_px=(0.0, 1.0 * s),
            wiggle_period_frames=16.0,
        ),
        Mover(
            2,
            _PINK,
            _BLUE,
            (42 * s, 38 * s),
            ((0.72 + rng.uniform(-0.03, 0.03)) * width, 0.25 * height),
            (-slow * 0.6, slow * 0.8),
        ),
        Mover(
            3,
            (62, 52, 122),  # maroon
            (42, 42, 46),
            (30 * s, 80 * s),
            *_layout(width, height, frames, (0.9, 0.78), (0.15, 0.8)),
            wiggle_px=(0.0, 1.5 * s),
            wiggle_period_frames=14.0,
        ),
        Mover(
            4,
            _YELLOW_STRIPE,
            _GREEN,
            (30 * s, 74 * s),
            *_layout(width, height, frames, (1.03, 0.4), (0.45, 0.42), first=late),
            first_frame=late,
        ),
    )
    return SceneSpec(
        width,
        height,
        frames,
        25.0,
        movers,
        (),
        _corner_distractors(width, height),
        background_seed=_bg_seed(rng),
        noise_sigma=3.5,
        bg_block_px=8,
        bg_luma_range=(0.7, 1.25),
        bg_palette="grey",
        blur_sigma_px=0.6,
        jpeg_quality=int(rng.integers(55, 75)),
    )


_STRIPE_BGR: tuple[tuple[BGR, BGR], ...] = (
    ((62, 52, 122), (150, 156, 162)),  # maroon and light grey
    ((96, 128, 104), (44, 44, 50)),  # grass green (the background's) and charcoal
)


def _striped_pause_park_design(
    rng: np.random.Generator, width: int, height: int, frames: int
) -> SceneSpec:
    # A park on a coarse low-contrast texture, the light rising to 1.2, a soft cheap camera:
    # two movers in striped clothes (fine 2 px maroon and grey stripes that blur and JPEG mix
    # into a brown like the soil's; grass green and charcoal), a mover that stands still for 45
    # frames and a two-tone mover that stops for 35; all walk in after the first frames.
    s = width / 640
    dy = rng.uniform(-0.03, 0.03)
    movers = (
        Mover(
            1,
            *_STRIPE_BGR[0],
            (34 * s, 70 * s),
            *_layout(width, height, frames, (-0.03, 0.5 + dy), (0.85, 0.52 + dy), first=8),
            wiggle_px=(0.0, 2 * s),
            wiggle_period_frames=14.0,
            first_frame=8,
            pattern="stripes",
            stripe_px=max(1, round(2 * s)),
        ),
        Mover(
            2,
            *_STRIPE_BGR[1],
            (44 * s, 48 * s),
            *_layout(width, height, frames, (0.88, 1.04), (0.55, 0.3), first=15),
            first_frame=15,
            pattern="stripes",
            stripe_px=max(1, round(3 * s)),
        ),
        Mover(
            3,
            (50, 72, 112),  # brown
            (108, 132, 150),
            (28 * s, 72 * s),
            *_layout(width, height, frames - 45, (0.2, -0.05), (0.3, 0.8), first=5),
            wiggle_px=(0.0, 1.5 * s),
            wiggle_period_frames=12.0,
            first_frame=5,
            pause_at=round(0.3 * frames),
            pause_frames=45,
        ),
        Mover(
            4,
            _CYAN,
            _RED,
            (40 * s, 32 * s),
            *_layout(width, height, frames - 35, (1.04, 0.2 + dy), (0.5, 0.15 + dy), first=10),
            first_frame=10,
            pause_at=round(0.35 * frames),
            pause_frames=35,
        ),
    )
    return SceneSpec(
        width,
        height,
        frames,
        25.0,
        movers,
        (),
        _corner_distractors(width, height),
        background_seed=_bg_seed(rng),
        bg_block_px=28,
        bg_luma_range=(0.75, 1.2),
        light_ramp=1.2,
        blur_sigma_px=0.8,
        jpeg_quality=int(rng.integers(45, 60)),
    )


def _lookalike_crossings_design(
    rng: np.random.Generator, width: int, height: int, frames: int
) -> SceneSpec:
    # Upright two-tone movers (26x70) in like muted clothes whose paths cross: a pair in the
    # same clothes head-on, a pair a shade apart at an angle drawn per seed (30-75 degrees),
    # and a third in the first pair's clothes coming down from the top; speeds drawn per seed.
    # A park whose light falls to 0.85, a slight blur, JPEG. (With the `walker` pattern, its
    # legs in the background's greys, births took the torso alone: IDF1 0.34, renders 0-3.)
    s = width / 640
    size = (26 * s, 70 * s)
    first, second = rng.choice(len(_TORSO_BGR), 2, replace=False)
    torso_a, torso_b = _TORSO_BGR[int(first)], _TORSO_BGR[int(second)]
    shade_b: BGR = (min(torso_b[0] + 14, 255), min(torso_b[1] + 14, 255), min(torso_b[2] + 14, 255))
    legs = _LEGS_BGR[int(rng.integers(len(_LEGS_BGR)))]

    def start_at(
        meet: tuple[float, float], velocity: tuple[float, float], at: int
    ) -> tuple[float, float]:
        # The start centre that reaches `meet` (px) at frame `at`.
        return (meet[0] - velocity[0] * at, meet[1] - velocity[1] * at)

    meet_a = (rng.uniform(0.4, 0.6) * width, rng.uniform(0.3, 0.4) * height)
    at_a = round(rng.uniform(0.35, 0.5) * frames)
    right = (rng.uniform(1.8, 3.2) * s, rng.uniform(-0.3, 0.3) * s)
    left = (-rng.uniform(1.2, 2.6) * s, rng.uniform(-0.3, 0.3) * s)
    meet_b = (rng.uniform(0.35, 0.65) * width, rng.uniform(0.62, 0.72) * height)
    at_b = round(rng.uniform(0.55, 0.7) * frames)
    angle = np.deg2rad(rng.uniform(30, 75))
    speed = rng.uniform(1.5, 2.8) * s
    slant = (speed * float(np.cos(angle)), speed * float(np.sin(angle)))
    across = (-rng.uniform(1.5, 2.8) * s, 0.0)
    down = (0.0, rng.uniform(1.0, 1.6) * s)
    x_down = meet_a[0] + rng.uniform(-0.15, 0.15) * width

    def mover(
        mover_id: int, torso: BGR, start: tuple[float, float], velocity: tuple[float, float]
    ) -> Mover:
        return Mover(
            mover_id,
            torso,
            legs,
            size,
            start,
            velocity,
            wiggle_px=(0.0, 1.5 * s),
            wiggle_period_frames=14.0,
        )

    movers = (
        mover(1, torso_a, start_at(meet_a, right, at_a), right),
        mover(2, torso_a, start_at(meet_a, left, at_a), left),
        mover(3, torso_b, start_at(meet_b, slant, at_b), slant),
        mover(4, shade_b, start_at(meet_b, across, at_b), across),
        mover(5, torso_a, (x_down, -0.05 * height), down),
    )
    return SceneSpec(
        width,
        height,
        frames,
        25.0,
        movers,
        (),
        _corner_distractors(width, height),
        background_seed=_bg_seed(rng),
        bg_block_px=12,
        bg_luma_range=(0.75, 1.25),
        light_ramp=0.85,
        blur_sigma_px=0.6,
        jpeg_quality=int(rng.integers(55, 75)),
    )


GENERATED_SETTINGS: dict[str, GeneratedSetting] = {
    g.name: g
    for g in (
        GeneratedSetting(
            "text_plate",
            "tuning",
            "occlusion",
            "the original occlusion design, path and background jittered per seed",
            _text_plate_design,
        ),
        GeneratedSetting(
            "fast_mover",
            "tuning",
            "occlusion",
            "speed: about 10 px/frame at 640 wide (3x), smaller target",
            _fast_design,
            frames=60,
        ),
        GeneratedSetting(
            "growing_bar",
            "tuning",
            "occlusion",
            "size: grows 2.2x while crossing; occluder: a plain vertical bar",
            _growing_bar_design,
        ),
        GeneratedSetting(
            "bricks_fine_texture",
            "tuning",
            "occlusion",
            "texture: fine high-contrast background; occluder: a brick plate",
            _bricks_fine_design,
        ),
        GeneratedSetting(
            "small_walker_pole",
            "tuning",
            "occlusion",
            "size: a ~20x60 upright walker in 768x576 (elevated camera), three passers-by in "
            "like clothes, a pole; fine grey road, blur, JPEG, low contrast",
            _small_walker_pole_design,
            width=768,
            height=576,
        ),
        GeneratedSetting(
            "far_walkers_tree",
            "tuning",
            "occlusion",
            "size: a ~14x44 walker going away (shrinking) beside a look-alike companion, behind "
            "a tree trunk; low-contrast campus, blur, JPEG",
            _far_walkers_tree_design,
            width=768,
            height=576,
        ),
        GeneratedSetting(
            "four_movers",
            "tuning",
            "multi",
            "count 4: two-tone, striped, growing, shrinking (late) movers; text plate",
            _four_movers_design,
        ),
        GeneratedSetting(
            "three_movers_tree",
            "tuning",
            "multi",
            "count 3: dark, low-saturation and stopping movers, two there from frame 1, a tree, "
            "light rising to 1.3",
            _three_movers_tree_design,
        ),
        GeneratedSetting(
            "six_movers_flicker",
            "tuning",
            "multi",
            "count 6: two crossing, one dark, one stopping, one late; a lamp post; light "
            "flickering +-12 %",
            _six_movers_flicker_design,
        ),
        GeneratedSetting(
            "stop_and_go",
            "tuning",
            "multi",
            "count 4: three there from frame 1, two stopping 40 frames, dark and olive bodies; "
            "a low fence; a cloud dims the light to 0.75",
            _stop_and_go_design,
        ),
        GeneratedSetting(
            "fence_rising_light",
            "tuning",
            "occlusion",
            "occluder: a picket fence off the bottom edge (partial, gaps); light rising to 1.35",
            _fence_rising_design,
            hidden_to=0.45,
        ),
        GeneratedSetting(
            "awning_flicker",
            "tuning",
            "occlusion",
            "occluder: a striped awning off the top edge (partial); light flickering +-15 %",
            _awning_flicker_design,
            hidden_to=0.45,
        ),
        GeneratedSetting(
            "tree_cloud",
            "tuning",
            "occlusion",
            "occluder: a tree's crown (wholly hidden); a cloud dims the light to 0.75",
            _tree_cloud_design,
        ),
        GeneratedSetting(
            "grey_dancer",
            "tuning",
            "single",
            "appearance: greyscale; shape: a dancer swinging its arms and bending its knees "
            "(box width +-30 %); camera: drift up to ~10 px, sub-pixel; blur, JPEG",
            _grey_dancer_design,
            width=400,
            height=320,
        ),
        GeneratedSetting(
            "grey_walkers",
            "tuning",
            "single",
            "appearance: greyscale; a ~30x90 walker among three passers-by alike in grey, one "
            "crossing in front; camera: shake and a few px of drift; blur, JPEG",
            _grey_walkers_design,
        ),
        GeneratedSetting(
            "drift_occluder",
            "tuning",
            "occlusion",
            "camera: drift up to ~10 px (sub-pixel) and a slight shake; the text plate; blur, JPEG",
            _drift_occluder_design,
        ),
        GeneratedSetting(
            "slow_plaza",
            "tuning",
            "multi",
            "count 4: two there from frame 1 creeping ~0.5 px/frame, tall movers (~34x90 in "
            "720x400); fine grey texture, blur, JPEG",
            _slow_plaza_design,
            width=720,
            height=400,
        ),
        GeneratedSetting(
            "striped_pause_park",
            "tuning",
            "multi",
            "count 4: two in striped clothes (fine 2 px stripes that blur into the soil's brown; "
            "one half the grass's colour), one standing 45 frames, one stopping 35; coarse "
            "low-contrast texture, light rising to 1.2, blur, JPEG",
            _striped_pause_park_design,
        ),
        GeneratedSetting(
            "lookalike_crossings",
            "tuning",
            "multi",
            "count 5: upright movers in like muted clothes crossing (a pair alike head-on, a pair "
            "a shade apart at an angle drawn per seed, a third coming down from the top); light "
            "falling to 0.85, blur, JPEG",
            _lookalike_crossings_design,
        ),
        GeneratedSetting(
            "pole",
            "held_out",
            "occlusion",
            "occluder: a pole 0.6 of the target wide (partial, splits it); coarse low-contrast "
            "background",
            _pole_design,
            hidden_to=0.45,
        ),
        GeneratedSetting(
            "dark_pedestrian",
            "held_out",
            "occlusion",
            "appearance: upright dark low-saturation body on a grey background, bobbing",
            _dark_pedestrian_design,
        ),
        GeneratedSetting(
            "light_ramp",
            "held_out",
            "occlusion",
            "light: brightness falls linearly to 0.55 over the clip",
            _light_ramp_design,
        ),
        GeneratedSetting(
            "small_in_large",
            "held_out",
            "occlusion",
            "size: a 24x16 target in a 960x540 frame, smaller text plate",
            _small_large_design,
            width=960,
            height=540,
            frames=120,
        ),
        GeneratedSetting(
            "striped_low_wall",
            "held_out",
            "occlusion",
            "appearance: striped body; occluder: a low brick wall off the bottom edge (partial)",
            _striped_low_wall_design,
            hidden_to=0.45,
        ),
        GeneratedSetting(
            "crossing_lookalikes",
            "held_out",
            "multi",
            "count 2: look-alike red movers crossing, one in front of the other",
            _crossing_lookalikes_design,
        ),
        GeneratedSetting(
            "five_movers_dusk",
            "held_out",
            "multi",
            "count 5 (one dark, one striped, one late), a pole, coarse texture, light falls to 0.6",
            _five_movers_dusk_design,
        ),
    )
}
"""Name -> setting; `settings_in(split)` selects a split."""


def settings_in(split: SettingSplit | Literal["all"]) -> list[GeneratedSetting]:
    """The settings of one split ('tuning', 'held_out') or all of them, in definition order."""
    if split not in ("tuning", "held_out", "all"):
        raise ValueError(f"split must be 'tuning', 'held_out' or 'all', got {split!r}")
    return [g for g in GENERATED_SETTINGS.values() if split == "all" or g.split == split]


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
        raise ValueError(
            f"frames must be a non-empty uint8 (T, H, W, 3) array, got {frames.dtype} "
            f"{frames.shape}"
        )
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
    raise RuntimeError(
        f"{path}: neither mp4v nor MJPG wrote a video that decodes back to {len(frames)} frames"
    )


def mot_gt_rows(scene: Scene) -> list[str]:
    """gt.txt lines `frame,id,x,y,w,h,conf,class,visibility`, frames from 1, class 1."""
    lines = []
    for t, mover_id, x, y, w, h, vis in scene.gt:
        conf = 1 if vis >= MOT_MIN_VISIBILITY else 0
        lines.append(
            f"{int(t) + 1},{int(mover_id)},{int(x)},{int(y)},{int(w)},{int(h)},{conf},1,{vis:.5f}"
        )
    return lines


def write_mot_gt(path: str | Path, scene: Scene) -> Path:
    """Write the scene's ground truth in MOTChallenge gt.txt layout (see `mot_gt_rows`)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(line + "\n" for line in mot_gt_rows(scene)))
    return path


def write_seqinfo(
    path: str | Path, name: str, spec: SceneSpec, *, im_dir: str = "img1", im_ext: str = ".jpg"
) -> Path:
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
