"""Pure math of the viewer: pixel boxes to world-space line segments, the 3-D swarm.

No viser here. The image plane is z = 0 with pixel (u, v) at
((u - W/2)/ppu, (v - H/2)/ppu, 0): column to +x, row to +y (OpenCV's convention; the
scene's up direction is -y and the camera looks from -z, so nothing is flipped).
Overlays sit at small negative z, toward the camera.
"""

from __future__ import annotations

import math

import numpy as np

# Where unused segments of a fixed-capacity node are collapsed to: a point behind the
# image plane's centre, hidden by the opaque image from the flat view.
PARKED_Z = 0.5


def px_to_world(
    points_px: np.ndarray, frame_wh: tuple[int, int], ppu: float, z: float
) -> np.ndarray:
    """(..., 2) pixel (u, v) -> (..., 3) float32 world points at depth `z`."""
    w, h = frame_wh
    pts = np.asarray(points_px, dtype=np.float64)
    out = np.empty(pts.shape[:-1] + (3,), dtype=np.float32)
    out[..., 0] = (pts[..., 0] - w / 2.0) / ppu
    out[..., 1] = (pts[..., 1] - h / 2.0) / ppu
    out[..., 2] = z
    return out


def world_to_px(points: np.ndarray, frame_wh: tuple[int, int], ppu: float) -> np.ndarray:
    """(..., 3) world -> (..., 2) pixel (u, v) on the image plane (z ignored)."""
    w, h = frame_wh
    pts = np.asarray(points, dtype=np.float64)
    return np.stack([pts[..., 0] * ppu + w / 2.0, pts[..., 1] * ppu + h / 2.0], axis=-1)


def box_edges_px(boxes_xywh: np.ndarray) -> np.ndarray:
    """(K, 4) boxes [x, y, w, h] -> (4K, 2, 2) pixel segments: top, right, bottom, left."""
    b = np.asarray(boxes_xywh, dtype=np.float64).reshape(-1, 4)
    x0, y0 = b[:, 0], b[:, 1]
    x1, y1 = x0 + b[:, 2], y0 + b[:, 3]
    corners = np.stack(
        [
            np.stack([x0, y0], -1),
            np.stack([x1, y0], -1),
            np.stack([x1, y1], -1),
            np.stack([x0, y1], -1),
        ],
        axis=1,
    )  # (K, 4, 2)
    starts = corners
    ends = np.roll(corners, -1, axis=1)
    return np.stack([starts, ends], axis=2).reshape(-1, 2, 2)


def dashed_edges_px(boxes_xywh: np.ndarray, dashes_per_edge: int) -> np.ndarray:
    """(K, 4) boxes -> (4 * dashes_per_edge * K, 2, 2) segments: each edge cut into
    2 * dashes_per_edge pieces, every other one kept (a dashed outline)."""
    edges = box_edges_px(boxes_xywh)  # (4K, 2, 2)
    n = 2 * dashes_per_edge
    t0 = np.arange(0, n, 2, dtype=np.float64) / n  # dash starts
    t1 = t0 + 1.0 / n
    a, d = edges[:, None, 0, :], edges[:, None, 1, :] - edges[:, None, 0, :]
    starts = a + t0[None, :, None] * d
    ends = a + t1[None, :, None] * d
    return np.stack([starts, ends], axis=2).reshape(-1, 2, 2)


def capacity_for(count: int, minimum: int) -> int:
    """The smallest power of two >= max(count, minimum): node capacities only grow, and
    rarely, so a long run re-creates no node per frame."""
    need = max(int(count), int(minimum), 1)
    return 1 << (need - 1).bit_length()


def pad_segments(segments: np.ndarray, capacity: int) -> np.ndarray:
    """(M, 2, 3) -> (capacity, 2, 3) float32; the unused rest collapsed to a parked point.
    Raises ValueError if M > capacity."""
    seg = np.asarray(segments, dtype=np.float32).reshape(-1, 2, 3)
    if len(seg) > capacity:
        raise ValueError(f"{len(seg)} segments do not fit a capacity of {capacity}")
    out = np.zeros((capacity, 2, 3), dtype=np.float32)
    out[:, :, 2] = PARKED_Z
    out[: len(seg)] = seg
    return out


def live_segments(points: np.ndarray) -> np.ndarray:
    """The segments of a padded node that are not collapsed: (M, 2, 3)."""
    pts = np.asarray(points)
    length = np.linalg.norm(pts[:, 1] - pts[:, 0], axis=-1)
    return pts[length > 0]


def boxes_segments(
    boxes_xywh: np.ndarray, frame_wh: tuple[int, int], ppu: float, z: float
) -> np.ndarray:
    """(K, 4) boxes -> (4K, 2, 3) world segments at depth z."""
    return px_to_world(box_edges_px(boxes_xywh), frame_wh, ppu, z)


def polyline_segments(
    points_px: np.ndarray, frame_wh: tuple[int, int], ppu: float, z: float
) -> np.ndarray:
    """(L, 2) pixel points -> (L-1, 2, 3) world segments joining consecutive points."""
    pts = np.asarray(points_px, dtype=np.float64).reshape(-1, 2)
    if len(pts) < 2:
        return np.zeros((0, 2, 3), dtype=np.float32)
    pairs = np.stack([pts[:-1], pts[1:]], axis=1)
    return px_to_world(pairs, frame_wh, ppu, z)


def swarm_points_3d(
    positions_xywh: np.ndarray,
    ref_width_px: float,
    frame_wh: tuple[int, int],
    ppu: float,
    z_base: float,
    z_gain: float,
    z_min: float = 0.05,
) -> np.ndarray:
    """Particles as points in (x, y, scale) above the image plane.

    positions_xywh: (T+1, N, 4) windows per PSO iteration.
    Returns (T+1, N, 3) world points: the window centre on the plane, lifted toward the
    camera by z = -(z_base + z_gain * (w / ref_width_px - 1)), never closer to the plane
    than z_min: a window of the reference width floats at -z_base, larger ones higher.
    """
    pos = np.asarray(positions_xywh, dtype=np.float64)
    centres = pos[..., :2] + pos[..., 2:4] / 2.0
    ref = ref_width_px if ref_width_px > 0 and math.isfinite(ref_width_px) else 1.0
    out = px_to_world(centres, frame_wh, ppu, 0.0)
    lift = z_base + z_gain * (pos[..., 2] / ref - 1.0)
    out[..., 2] = (-np.maximum(lift, z_min)).astype(np.float32)
    return out


def swarm_paths_3d(points_3d: np.ndarray) -> np.ndarray:
    """(T+1, N, 3) -> (T * N, 2, 3) segments from each particle's position at iteration t
    to t+1."""
    p = np.asarray(points_3d, dtype=np.float32)
    if len(p) < 2:
        return np.zeros((0, 2, 3), dtype=np.float32)
    return np.stack([p[:-1], p[1:]], axis=2).reshape(-1, 2, 3)


def fitness_colours(fitness: np.ndarray, low: float, high: float) -> np.ndarray:
    """(N,) fitness -> (N, 3) uint8, dark blue (low) through yellow (high)."""
    f = np.asarray(fitness, dtype=np.float64)
    span = high - low if high > low else 1.0
    t = np.clip(np.nan_to_num((f - low) / span, nan=0.0), 0.0, 1.0)
    r = 40 + 215 * t
    g = 60 + 180 * t
    b = 200 - 170 * t
    return np.stack([r, g, b], axis=-1).astype(np.uint8)


def flat_camera(
    frame_wh: tuple[int, int],
    ppu: float,
    fov_rad: float,
    aspect: float = 4.0 / 3.0,
    margin: float = 1.06,
) -> tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]:
    """(position, look_at, up) of a camera on -z that shows the whole frame on a canvas of
    `aspect` (width / height); `fov_rad` is the vertical field of view."""
    w, h = frame_wh
    tan = math.tan(fov_rad / 2.0)
    d = max((h / ppu / 2.0) / tan, (w / ppu / 2.0) / (tan * max(aspect, 0.1))) * margin
    return (0.0, 0.0, -d), (0.0, 0.0, 0.0), (0.0, -1.0, 0.0)


def oblique_camera(
    frame_wh: tuple[int, int], ppu: float, fov_rad: float, aspect: float = 4.0 / 3.0
) -> tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]:
    """(position, look_at, up) of a camera looking at the frame from below-left and in front,
    so the swarm's height above the plane (its scale) is visible."""
    (_, _, z), _, up = flat_camera(frame_wh, ppu, fov_rad, aspect)
    w, h = frame_wh
    return (-0.35 * w / ppu, 0.9 * h / ppu, 0.8 * z), (0.0, 0.0, -0.8), up
