"""The viewer's GUI panel. Every callback only forwards an intent to `ViewerActions` (the
adapter posts parameter changes to the job runner; nothing here touches a tracker).

Callbacks run on viser's thread pool. Values the viewer itself writes back into the panel
(to mirror the running job) are written inside `syncing()`, and the callbacks those writes
trigger synchronously are ignored, so mirroring never posts a change.
"""

from __future__ import annotations

import contextlib
import logging
import math
import threading
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any, Protocol

import numpy as np

from core.params import PARAM_SPECS, PRESETS

from .scene import ViewMode

log = logging.getLogger(__name__)

# The tunables with a control, and the step of each (ranges come from PARAM_SPECS).
# shift_px / scale_pct / fitness_threshold steer the hue search (the paper's, and tracks born
# from motion); search_radius / scale_step_pct / motion_penalty steer the discriminative one.
PARAM_CONTROLS: dict[str, float] = {
    "particles": 1,
    "iterations": 1,
    "shift_px": 0.5,
    "scale_pct": 1,
    "inertia": 0.01,
    "cognitive": 0.01,
    "social": 0.01,
    "fitness_threshold": 0.05,
    "search_radius": 0.05,
    "scale_step_pct": 0.5,
    "motion_penalty": 0.1,
}
# Wide ranges are typed number fields; a slider over [0, 1000] cannot be aimed. The fields
# have no client-side bounds, so an out-of-range value reaches the runner and its refusal
# (naming the range) is shown, instead of the browser silently putting the old value back.
NUMBER_FIELDS = frozenset({"fitness_threshold", "particles"})
# ...and these also get a slider on a log10 scale (1-500 particles over ~120 px of a linear
# slider moved 30 -> 132 in a 25 px drag; on a log scale each decade gets a third of it).
LOG_SLIDERS = frozenset({"particles"})
# The live fitness plot's top: a high percentile of what it shows, times this (at least 1).
# The hue fitness 1/D spikes towards 1000 as D -> 0 and would flatten the curve.
PLOT_TOP_PERCENTILE = 90.0
PLOT_TOP_FACTOR = 1.5
STREAM_FPS_DEFAULT = 12.0
STREAM_FPS_MAX = 30.0
PLOT_FRAMES = 300
NO_JOB = "(no running job)"


def plot_top(values: Sequence[float]) -> float:
    """The live fitness plot's top: PLOT_TOP_FACTOR x a high percentile of `values` (at
    least 1), so that one spike does not flatten the curve; values above it are drawn at it."""
    finite = [v for v in values if math.isfinite(v)]
    if not finite:
        return 1.0
    return max(1.0, PLOT_TOP_FACTOR * float(np.percentile(finite, PLOT_TOP_PERCENTILE)))


class ViewerActions(Protocol):
    """What the panel asks of the viewer; each may raise an error whose message is shown."""

    def set_params(self, changes: Mapping[str, Any]) -> None: ...
    def apply_preset(self, name: str) -> None: ...
    def play(self) -> None: ...
    def pause(self) -> None: ...
    def step(self) -> None: ...
    def restart(self) -> None: ...
    def set_stream_fps(self, fps: float) -> None: ...
    def set_pace_fps(self, fps: float) -> None: ...
    def choose_job(self, job_id: str) -> None: ...
    def choose_clip(self, video_id: str) -> None: ...
    def set_history_visible(self, visible: bool) -> None: ...
    def set_swarm3d_visible(self, visible: bool) -> None: ...
    def move_camera(self, client: Any, mode: ViewMode) -> None: ...


class Controls:
    """Builds the panel once on `server.gui` and updates its readouts."""

    def __init__(self, server: Any, actions: ViewerActions) -> None:
        import viser.uplot as uplot

        self._gui = gui = server.gui
        self._actions = actions
        self._local = threading.local()
        self._job_ids: dict[str, str] = {}  # dropdown label -> job id
        self._clip_ids: dict[str, str] = {}  # dropdown label -> video id
        # What the job and clip dropdowns were last set to show (options, current): they are
        # written only when that changes, so a housekeeping tick does not put back the old
        # value between a user's pick arriving and its callback reading it.
        self._jobs_shown: tuple[tuple[str, ...], str | None] | None = None
        self._clips_shown: tuple[tuple[str, ...], str | None] | None = None
        self._plot_x: list[float] = []
        self._plot_best: list[float] = []
        self._plot_chosen: list[float] = []

        gui.configure_theme(
            show_share_button=False, control_width="medium", dark_mode=True, titlebar_content=None
        )
        gui.main_panel.dock_right()  # beside the frame, not over it
        with gui.add_folder("Job"):
            self.job = gui.add_dropdown("Running job", (NO_JOB,), hint="the job the viewer shows")
            self.clip = gui.add_dropdown(
                "Clip", ("(choose a clip)",), hint="choosing a clip starts a new job on it"
            )
            self.play_button = gui.add_button("Play", icon="player-play")
            self.pause_button = gui.add_button("Pause", icon="player-pause")
            self.step_button = gui.add_button("Step one frame", icon="player-track-next")
            self.restart_button = gui.add_button("Restart", icon="refresh")
            self.stream_fps = gui.add_slider(
                "Stream fps",
                1.0,
                STREAM_FPS_MAX,
                1.0,
                STREAM_FPS_DEFAULT,
                hint="frames sent to the browser per second (newest wins)",
            )
            self.pace_fps = gui.add_slider(
                "Tracking pace fps",
                0.0,
                60.0,
                1.0,
                25.0,
                hint="frames the job tracks per second (0 = as fast as it can)",
            )
        with gui.add_folder("Readout"):
            self.readout = gui.add_markdown("waiting for a frame")
            # A fixed x axis (the last PLOT_FRAMES shown frames, newest at 0): viser 1.1.1's
            # client does not re-range a uPlot x scale reliably when the x data moves (a chart
            # created before its data arrived stayed blank), so the x data never changes.
            self._plot_axis = np.arange(-(PLOT_FRAMES - 1), 1, dtype=np.float64)
            zeros = np.zeros(PLOT_FRAMES)
            self.plot = gui.add_uplot(
                (self._plot_axis, zeros, zeros),
                (
                    uplot.Series(label="frames shown ago"),
                    uplot.Series(label="best fitness", stroke="#ffc800", width=2),
                    uplot.Series(label="chosen", stroke="#00ff46", width=1.5),
                ),
                title="fitness",
                scales={"x": uplot.Scale(time=False, range=(-(PLOT_FRAMES - 1), 0))},
                aspect=2.0,
            )
        with gui.add_folder("Swarm"):
            self.preset = gui.add_button_group(
                "Preset", tuple(PRESETS), hint="apply every value of a preset"
            )
            self.params: dict[str, Any] = {}
            self.log_sliders: dict[str, Any] = {}
            defaults = PRESETS["default"]
            for name, step in PARAM_CONTROLS.items():
                spec = PARAM_SPECS[name]
                value = getattr(defaults, name)
                if name in LOG_SLIDERS:
                    assert spec.maximum is not None
                    self.log_sliders[name] = gui.add_slider(
                        f"{name} (log)",
                        0.0,
                        round(math.log10(spec.maximum), 2),
                        0.01,
                        round(math.log10(max(1.0, float(value))), 2),
                        hint=f"{name} on a log10 scale: 0 = 1, 1 = 10, 2 = 100; type it below",
                    )
                if name in NUMBER_FIELDS:
                    handle = gui.add_number(
                        name,
                        value,
                        step=step,
                        hint=f"{spec.description}. Allowed: {spec.range_text()}",
                    )
                else:
                    handle = gui.add_slider(
                        name, spec.minimum, spec.maximum, step, value, hint=spec.description
                    )
                self.params[name] = handle
            self.refusal = gui.add_markdown("")  # why the last change was not applied
        with gui.add_folder("Display"):
            self.history = gui.add_checkbox(
                "Earlier iterations",
                False,
                hint="faint windows of the PSO iterations before the last",
            )
            self.swarm3d = gui.add_checkbox(
                "3-D swarm",
                False,
                hint="particles in (x, y, scale) above the image with their paths",
            )
            self.camera = gui.add_button_group("Camera", ("Flat", "3-D"))
        self._wire()

    # Callbacks ------------------------------------------------------------------------

    @contextlib.contextmanager
    def syncing(self) -> Iterator[None]:
        """Writes inside this block mirror state; their callbacks do nothing."""
        previous = getattr(self._local, "syncing", False)
        self._local.syncing = True
        try:
            yield
        finally:
            self._local.syncing = previous

    def _on(self, handle: Any, action: Callable[[Any], None], *, click: bool = False) -> None:
        def callback(event: Any) -> None:
            if getattr(self._local, "syncing", False):
                return
            try:
                action(event)
            except Exception as error:  # shown to whoever moved the control
                label = getattr(handle, "label", "?")
                log.info("viewer control %s: %s", label, error)
                self.refusal.content = f"**{label}** not applied: {error}"
                if event.client is not None:
                    event.client.add_notification(
                        "Not applied", str(error), color="red", auto_close_seconds=6.0
                    )

        (handle.on_click if click else handle.on_update)(callback)

    def _param_action(self, name: str) -> Callable[[Any], None]:
        def action(ev: Any) -> None:
            self._actions.set_params({name: ev.target.value})

        return action

    def _log_action(self, name: str) -> Callable[[Any], None]:
        def action(ev: Any) -> None:
            self._actions.set_params({name: max(1, round(10 ** float(ev.target.value)))})

        return action

    def _wire(self) -> None:
        a = self._actions
        for name, handle in self.params.items():
            self._on(handle, self._param_action(name))
        for name, handle in self.log_sliders.items():
            self._on(handle, self._log_action(name))
        self._on(self.preset, lambda ev: a.apply_preset(ev.target.value), click=True)
        self._on(self.play_button, lambda ev: a.play(), click=True)
        self._on(self.pause_button, lambda ev: a.pause(), click=True)
        self._on(self.step_button, lambda ev: a.step(), click=True)
        self._on(self.restart_button, lambda ev: a.restart(), click=True)
        self._on(self.stream_fps, lambda ev: a.set_stream_fps(float(ev.target.value)))
        self._on(self.pace_fps, lambda ev: a.set_pace_fps(float(ev.target.value)))

        def choose_job(ev: Any) -> None:
            job_id = self._job_ids.get(ev.target.value)
            if job_id is not None:
                a.choose_job(job_id)

        def choose_clip(ev: Any) -> None:
            video_id = self._clip_ids.get(ev.target.value)
            if video_id is not None:
                a.choose_clip(video_id)

        self._on(self.job, choose_job)
        self._on(self.clip, choose_clip)
        self._on(self.history, lambda ev: a.set_history_visible(bool(ev.target.value)))
        self._on(self.swarm3d, lambda ev: a.set_swarm3d_visible(bool(ev.target.value)))

        def camera(ev: Any) -> None:
            mode: ViewMode = "3d" if ev.target.value == "3-D" else "flat"
            if mode == "3d" and not self.swarm3d.value:
                self.swarm3d.value = True  # runs its callback: shows the 3-D nodes
            if ev.client is not None:
                a.move_camera(ev.client, mode)

        self._on(self.camera, camera, click=True)

    # Mirroring state into the panel ------------------------------------------------------

    def mirror_params(self, params: Mapping[str, Any]) -> None:
        with self.syncing():
            for name, handle in self.params.items():
                value = params.get(name)
                if value is not None and handle.value != value:
                    handle.value = value
            for name, handle in self.log_sliders.items():
                value = params.get(name)
                if value is None:
                    continue
                position = round(math.log10(max(1.0, float(value))), 2)
                if round(10 ** float(handle.value)) != value:  # else a drag in progress
                    handle.value = position

    def mirror_pace(self, pace_fps: float) -> None:
        with self.syncing():
            value = min(max(float(pace_fps), 0.0), 60.0)
            if self.pace_fps.value != value:
                self.pace_fps.value = value

    def set_jobs(self, jobs: Sequence[tuple[str, str]], current: str | None) -> None:
        """jobs: (job_id, label) pairs; current: the job shown."""
        self._job_ids = {label: job_id for job_id, label in jobs}
        options = tuple(self._job_ids) or (NO_JOB,)
        if self._jobs_shown == (options, current):
            return
        self._jobs_shown = (options, current)
        value = next((label for job_id, label in jobs if job_id == current), options[0])
        with self.syncing():
            if tuple(self.job.options) != options:
                self.job.options = options
            if self.job.value != value:
                self.job.value = value

    def set_clips(self, clips: Sequence[tuple[str, str]], current: str | None) -> None:
        """clips: (video_id, label) pairs; current: the video id of the job shown."""
        self._clip_ids = {label: video_id for video_id, label in clips}
        options = tuple(self._clip_ids) or ("(no clips)",)
        if self._clips_shown == (options, current):
            return
        self._clips_shown = (options, current)
        value = next((label for video_id, label in clips if video_id == current), options[0])
        with self.syncing():
            if tuple(self.clip.options) != options:
                self.clip.options = options
            if self.clip.value != value:
                self.clip.value = value

    def show_readout(self, text: str) -> None:
        if self.readout.content != text:
            self.readout.content = text

    def add_plot_point(self, frame: int, best: float, chosen: float) -> None:
        if self._plot_x and frame < self._plot_x[-1]:  # a new pass or a new job
            self.clear_plot()
        self._plot_x.append(float(frame))
        self._plot_best.append(best)
        self._plot_chosen.append(chosen)
        del (
            self._plot_x[:-PLOT_FRAMES],
            self._plot_best[:-PLOT_FRAMES],
            self._plot_chosen[:-PLOT_FRAMES],
        )

    def flush_plot(self) -> None:
        if not self._plot_x:
            return

        top = plot_top(self._plot_best + self._plot_chosen)

        def padded(values: list[float]) -> np.ndarray:  # the oldest value repeated on the left
            out = np.full(PLOT_FRAMES, values[0], dtype=np.float64)
            out[PLOT_FRAMES - len(values) :] = values
            return np.minimum(out, top)

        self.plot.data = (self._plot_axis, padded(self._plot_best), padded(self._plot_chosen))

    def clear_plot(self) -> None:
        self._plot_x.clear()
        self._plot_best.clear()
        self._plot_chosen.clear()
