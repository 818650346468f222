"""The viewer's 3-D scene: every scene node is created here, once, under a fixed name, and
then only updated (no node name is made per frame, so memory stays flat over hours).

Nodes (image plane z = 0, overlays toward the camera on -z):
  /video/frame            the current frame (`add_image`, then `handle.image = rgb`)
  /overlay/history        earlier PSO iterations' windows, faint (optional)
  /overlay/particles      every particle's window after the last PSO iteration
  /overlay/candidates     personal bests that passed the fitness threshold
  /overlay/search         each swarm's search region
  /tracks/<slot>/box      the chosen window of one track: solid colour, or grey dashes when lost
  /tracks/<slot>/trail    that track's recent centres
  /tracks/<slot>/label    "#id fitness"
  /swarm3d/points         particles in (x, y, scale) above the plane, coloured by fitness
  /swarm3d/paths          their paths across the PSO iterations
Line-segment nodes have a fixed capacity with the unused segments collapsed; a capacity
only grows (to the next power of two) when a bigger swarm needs it, re-adding the node
under the same name.
"""

from __future__ import annotations

import math
import threading
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from core.types import FrameUpdate, SwarmTrace, TrackOutput

from . import geometry as geo

ViewMode = Literal["flat", "3d"]

PPU = 100.0  # pixels per world unit
FOV_RAD = math.radians(40.0)
JPEG_QUALITY = 80
MAX_TRACK_SLOTS = 8
TRAIL_LEN = 30
DASHES_PER_EDGE = 5
HISTORY_MAX_BOXES = 2048
SWARM_Z_BASE = 0.6  # world units above the plane of a particle window as wide as its track's
SWARM_Z_GAIN = 2.0  # and the extra lift per unit of relative width (scale 1.2 -> 0.4 higher)

Z_HISTORY, Z_SEARCH, Z_PARTICLES, Z_CANDIDATES, Z_TRAIL, Z_BOX = (
    -0.004,
    -0.006,
    -0.008,
    -0.012,
    -0.016,
    -0.02,
)

RGB = tuple[int, int, int]
TRACK_PALETTE: tuple[RGB, ...] = (
    (0, 255, 70),
    (255, 200, 0),
    (255, 90, 0),
    (0, 140, 255),
    (255, 0, 200),
    (160, 255, 0),
    (255, 255, 255),
    (140, 80, 255),
)
LOST_RGB: RGB = (210, 210, 210)
PARTICLE_RGB: RGB = (235, 235, 235)
CANDIDATE_RGB: RGB = (0, 220, 255)
HISTORY_RGB: RGB = (90, 100, 150)
SEARCH_RGB: RGB = (110, 110, 110)
PATH_RGB: RGB = (120, 170, 255)

BOX_PX, LOST_BOX_PX, PARTICLE_PX, CANDIDATE_PX, HISTORY_PX, TRAIL_PX = 4.0, 3.5, 1.0, 1.5, 1.0, 2.0


def track_colour(track_id: int) -> RGB:
    return TRACK_PALETTE[(track_id - 1) % len(TRACK_PALETTE)]


@dataclass
class _Slot:
    """The fixed nodes that show one track."""

    box: Any
    trail: Any
    label: Any
    track_id: int | None = None
    state: str = ""
    centres: deque[tuple[float, float]] = field(default_factory=lambda: deque(maxlen=TRAIL_LEN))


class _SegmentsNode:
    """One line-segments node of growing fixed capacity and a single colour."""

    def __init__(
        self, scene: Any, name: str, colour: RGB, thickness_px: float, minimum: int
    ) -> None:
        self._scene, self.name, self._colour, self._thickness = scene, name, colour, thickness_px
        self.capacity = geo.capacity_for(0, minimum)
        self.live = 0
        self.handle = self._add(geo.pad_segments(np.zeros((0, 2, 3)), self.capacity), True)

    def _add(self, points: np.ndarray, visible: bool) -> Any:
        return self._scene.add_line_segments(
            self.name,
            points,
            self._colour,
            thickness=self._thickness,
            thickness_units="screen",
            visible=visible,
        )

    def set(self, segments: np.ndarray) -> None:
        segments = np.asarray(segments, dtype=np.float32).reshape(-1, 2, 3)
        self.live = len(segments)
        if len(segments) > self.capacity:
            self.capacity = geo.capacity_for(len(segments), self.capacity)
            self.handle = self._add(geo.pad_segments(segments, self.capacity), self.handle.visible)
        else:
            self.handle.points = geo.pad_segments(segments, self.capacity)

    @property
    def visible(self) -> bool:
        return bool(self.handle.visible)

    @visible.setter
    def visible(self, value: bool) -> None:
        self.handle.visible = value


class SceneView:
    """Owns every scene node of one ViserServer; `show(update, frame_rgb)` updates them."""

    def __init__(self, server: Any, *, frame_wh: tuple[int, int] = (640, 480)) -> None:
        self._server = server
        self._scene = server.scene
        self._lock = threading.Lock()
        self.frame_wh = frame_wh
        self.show_history = False
        self.show_swarm3d = False
        self._scene.set_up_direction("-y")
        self._fit_initial_camera()
        self.image = self._add_image(np.zeros((frame_wh[1], frame_wh[0], 3), np.uint8))
        self.history = _SegmentsNode(self._scene, "/overlay/history", HISTORY_RGB, HISTORY_PX, 1024)
        self.history.visible = False
        self.search = _SegmentsNode(
            self._scene, "/overlay/search", SEARCH_RGB, 1.0, 4 * MAX_TRACK_SLOTS
        )
        self.particles = _SegmentsNode(
            self._scene, "/overlay/particles", PARTICLE_RGB, PARTICLE_PX, 512
        )
        self.candidates = _SegmentsNode(
            self._scene, "/overlay/candidates", CANDIDATE_RGB, CANDIDATE_PX, 512
        )
        self.slots: list[_Slot] = []
        for k in range(MAX_TRACK_SLOTS):
            box = _SegmentsNode(
                self._scene, f"/tracks/{k}/box", TRACK_PALETTE[k], BOX_PX, 4 * DASHES_PER_EDGE
            )
            trail = _SegmentsNode(
                self._scene, f"/tracks/{k}/trail", TRACK_PALETTE[k], TRAIL_PX, TRAIL_LEN
            )
            label = self._scene.add_label(
                f"/tracks/{k}/label",
                "",
                position=(0.0, 0.0, Z_BOX),
                anchor="bottom-left",
                visible=False,
            )
            self.slots.append(_Slot(box, trail, label))
        self._point_capacity = geo.capacity_for(0, 256)
        self.points3d = self._add_points(
            self._parked_points(self._point_capacity), np.zeros((self._point_capacity, 3), np.uint8)
        )
        self.paths3d = _SegmentsNode(self._scene, "/swarm3d/paths", PATH_RGB, 1.0, 4096)
        self.points3d.visible = self.paths3d.visible = False

    # Nodes ----------------------------------------------------------------------------

    def _add_image(self, rgb: np.ndarray) -> Any:
        w, h = self.frame_wh
        return self._scene.add_image(
            "/video/frame",
            rgb,
            w / PPU,
            h / PPU,
            format="jpeg",
            jpeg_quality=JPEG_QUALITY,
            cast_shadow=False,
            receive_shadow=False,
        )

    def _add_points(self, points: np.ndarray, colours: np.ndarray) -> Any:
        return self._scene.add_point_cloud(
            "/swarm3d/points",
            points,
            colours,
            point_size=0.035,
            point_shape="circle",
            precision="float32",
            visible=self.show_swarm3d,
        )

    @staticmethod
    def _parked_points(n: int) -> np.ndarray:
        pts = np.zeros((n, 3), np.float32)
        pts[:, 2] = geo.PARKED_Z
        return pts

    def _fit_initial_camera(self) -> None:
        position, look_at, up = geo.flat_camera(self.frame_wh, PPU, FOV_RAD)
        cam = self._server.initial_camera
        cam.fov = FOV_RAD
        cam.position = position
        cam.look_at = look_at
        cam.up = up

    # Per frame ------------------------------------------------------------------------

    def show(self, update: FrameUpdate, frame_rgb: np.ndarray) -> None:
        """Show one tracked frame: the image and every overlay. Called from one thread."""
        with self._lock, self._server.atomic():
            h, w = frame_rgb.shape[:2]
            if (w, h) != self.frame_wh:
                self.frame_wh = (w, h)
                self._fit_initial_camera()
                self.image = self._add_image(frame_rgb)
                for slot in self.slots:
                    slot.centres.clear()
            else:
                self.image.image = frame_rgb
            self._show_swarms(update.swarms)
            self._show_tracks(update.tracks)
            if self.show_swarm3d:
                self._show_swarm3d(update)

    def _show_swarms(self, swarms: Sequence[SwarmTrace]) -> None:
        wh = self.frame_wh
        last = [s.positions_xywh[-1] for s in swarms]
        cands = [s.best_xywh[s.candidates] for s in swarms if len(s.candidates)]
        self.particles.set(geo.boxes_segments(_cat(last), wh, PPU, Z_PARTICLES))
        self.candidates.set(geo.boxes_segments(_cat(cands), wh, PPU, Z_CANDIDATES))
        self.search.set(
            geo.boxes_segments(
                np.array([s.search_xywh for s in swarms]).reshape(-1, 4), wh, PPU, Z_SEARCH
            )
        )
        if self.show_history:
            earlier = _cat([s.positions_xywh[:-1].reshape(-1, 4) for s in swarms])
            if len(earlier) > HISTORY_MAX_BOXES:
                earlier = earlier[np.linspace(0, len(earlier) - 1, HISTORY_MAX_BOXES).astype(int)]
            self.history.set(geo.boxes_segments(earlier, wh, PPU, Z_HISTORY))

    def _show_tracks(self, tracks: Sequence[TrackOutput]) -> None:
        wh = self.frame_wh
        by_id = {t.track_id: t for t in tracks}
        for slot in self.slots:  # free the slots of ended tracks
            if slot.track_id is not None and slot.track_id not in by_id:
                self._release(slot)
        for track in tracks:
            found = next((s for s in self.slots if s.track_id == track.track_id), None)
            if found is None:
                found = next((s for s in self.slots if s.track_id is None), None)
                if found is None:
                    continue  # more tracks than slots: shown only by their particles
                found.track_id, found.state = track.track_id, ""
                found.centres.clear()
                found.trail.handle.colors = np.array(track_colour(track.track_id), np.uint8)
            slot = found
            box = np.array(track.box_xywh, dtype=np.float64)[None]
            lost = track.state != "tracked"
            if lost:
                seg = geo.px_to_world(geo.dashed_edges_px(box, DASHES_PER_EDGE), wh, PPU, Z_BOX)
            else:
                seg = geo.boxes_segments(box, wh, PPU, Z_BOX)
            if track.state != slot.state:
                slot.state = track.state
                slot.box.handle.colors = np.array(
                    LOST_RGB if lost else track_colour(track.track_id), np.uint8
                )
                slot.box.handle.thickness = LOST_BOX_PX if lost else BOX_PX
            slot.box.set(seg)
            slot.box.visible = True
            x, y, bw, bh = track.box_xywh
            slot.centres.append((x + bw / 2.0, y + bh / 2.0))
            slot.trail.set(geo.polyline_segments(np.array(slot.centres), wh, PPU, Z_TRAIL))
            slot.trail.visible = True
            slot.label.text = (
                f"#{track.track_id} lost" if lost else f"#{track.track_id} {track.fitness:.2f}"
            )
            slot.label.position = tuple(geo.px_to_world(np.array([x, y]), wh, PPU, Z_BOX).tolist())
            slot.label.visible = True

    def _release(self, slot: _Slot) -> None:
        slot.track_id, slot.state = None, ""
        slot.centres.clear()
        slot.box.set(np.zeros((0, 2, 3)))
        slot.trail.set(np.zeros((0, 2, 3)))
        slot.box.visible = slot.trail.visible = False
        slot.label.visible = False

    def _show_swarm3d(self, update: FrameUpdate) -> None:
        wh = self.frame_wh
        widths = {t.track_id: t.box_xywh[2] for t in update.tracks}
        points, fitness, paths = [], [], []
        for s in update.swarms:
            ref = widths.get(s.track_id) or float(np.median(s.positions_xywh[0][:, 2]))
            p3 = geo.swarm_points_3d(s.positions_xywh, ref, wh, PPU, SWARM_Z_BASE, SWARM_Z_GAIN)
            points.append(p3[-1])
            fitness.append(s.fitness[-1])
            paths.append(geo.swarm_paths_3d(p3))
        pts = _cat(points, 3)
        fit = np.concatenate(fitness) if fitness else np.zeros(0)
        finite = fit[np.isfinite(fit)]
        colours = geo.fitness_colours(
            fit,
            float(finite.min()) if len(finite) else 0.0,
            float(finite.max()) if len(finite) else 1.0,
        )
        if len(pts) > self._point_capacity:
            self._point_capacity = geo.capacity_for(len(pts), self._point_capacity)
            self.points3d = self._add_points(
                self._parked_points(self._point_capacity),
                np.zeros((self._point_capacity, 3), np.uint8),
            )
        padded = self._parked_points(self._point_capacity)
        padded[: len(pts)] = pts
        padded_colours = np.zeros((self._point_capacity, 3), np.uint8)
        padded_colours[: len(pts)] = colours
        self.points3d.points = padded
        self.points3d.colors = padded_colours
        self.paths3d.set(_cat(paths, (2, 3)))

    def reset_tracks(self) -> None:
        """Forget every track's slot and trail (another job is shown from now on)."""
        with self._lock, self._server.atomic():
            for slot in self.slots:
                if slot.track_id is not None:
                    self._release(slot)

    # Display options (from GUI callbacks; serialised with `show`) ------------------------

    def set_history_visible(self, visible: bool) -> None:
        with self._lock:
            self.show_history = visible
            if not visible:
                self.history.set(np.zeros((0, 2, 3)))
            self.history.visible = visible

    def set_swarm3d_visible(self, visible: bool) -> None:
        with self._lock:
            self.show_swarm3d = visible
            self.points3d.visible = visible
            self.paths3d.visible = visible

    def move_camera(self, client: Any, mode: ViewMode) -> None:
        """Move one client's camera to the flat (2-D) view or the oblique 3-D view."""
        fit = geo.flat_camera if mode == "flat" else geo.oblique_camera
        try:
            aspect = float(client.camera.aspect)  # this client's canvas
        except (AssertionError, ZeroDivisionError):
            aspect = 4.0 / 3.0  # not reported yet
        position, look_at, up = fit(self.frame_wh, PPU, FOV_RAD, aspect)
        with client.atomic():
            client.camera.fov = FOV_RAD
            client.camera.up_direction = up
            client.camera.position = position
            client.camera.look_at = look_at  # after position: setting position moves look_at


def _cat(arrays: Sequence[np.ndarray], tail: int | tuple[int, ...] = 4) -> np.ndarray:
    tail_shape = (tail,) if isinstance(tail, int) else tail
    parts = [np.asarray(a, dtype=np.float64).reshape((-1, *tail_shape)) for a in arrays]
    return np.concatenate(parts) if parts else np.zeros((0, *tail_shape))
