"""The live viewer: a viser server that shows one job of the runner as it is tracked.

The adapter between the job runner and viser. The job's thread only hands each
`(FrameUpdate, frame)` to `_on_frame`, which keeps the newest one; a producer thread
pushes the newest update to the scene at the stream rate (older ones are dropped). The
job and clip lists and the panel's copy of the job's parameters follow the runner's event
bus (a job queued, started, paused or ended; parameters posted by anyone else, carried in
the event), not a poll; only the clip list is also re-read every few seconds (uploads have
no event). GUI callbacks (viser's thread pool) call the runner's control API
(`post_params`, `pause`, ...), never a tracker.
"""

from __future__ import annotations

import contextlib
import errno
import logging
import socket
import threading
import time
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any, Protocol

import cv2
import numpy as np

from core.params import PRESETS, ParamError, make_params
from core.types import FrameUpdate

from ..errors import ConflictError, NotFoundError
from ..executor.stream import STREAM_PREFIX
from ..settings import is_loopback
from .controls import STREAM_FPS_DEFAULT, STREAM_FPS_MAX, Controls
from .scene import SceneView, ViewMode

if TYPE_CHECKING:
    from core.params import TrackerParams

    from ..jobs import DetectionsFile, EventBus, Job
    from ..library import VideoEntry
    from ..settings import Settings

log = logging.getLogger(__name__)

CLIPS_REFRESH_S = 5.0
PLOT_EVERY = 3  # pushes per uPlot update


def _no_share(*args: Any, **kwargs: Any) -> None:
    """Stands in for ViserServer.request_share_url: no tunnel to share.viser.studio."""
    return None


class ViewerStartError(RuntimeError):
    """The viewer cannot listen where it was asked to."""


class ViewerPortInUse(ViewerStartError):
    """The viewer's port is taken (viser would silently move to the next one)."""


def check_port_free(host: str, port: int) -> None:
    """Raise ViewerPortInUse if `host:port` cannot be listened on (port 0 = any: no check)."""
    if port == 0:
        return
    try:
        family, kind, proto, _, address = socket.getaddrinfo(
            host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE
        )[0]
        with socket.socket(family, kind, proto) as sock:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            sock.bind(address)
            sock.listen(1)
    except OSError as error:
        if error.errno == errno.EADDRINUSE:
            raise ViewerPortInUse(
                f"viewer port {port} on {host} is already in use; stop the other server or "
                "choose another with --viewer-port"
            ) from None
        raise ViewerStartError(
            f"the viewer cannot listen on {host}:{port}: {error.strerror or error}"
        ) from None


class JobControl(Protocol):
    """The job runner's calls the viewer makes (`server.jobs.JobRunner` has them): the same
    control API as the REST routes, plus the frame subscription and the job event bus."""

    @property
    def events(self) -> EventBus: ...
    def subscribe(
        self, job_id: str, callback: Callable[[FrameUpdate, np.ndarray], None]
    ) -> Callable[[], None]: ...
    def active_jobs(self) -> list[Job]: ...
    def get(self, job_id: str) -> Job: ...
    def detections_of(self, job_id: str) -> DetectionsFile | None: ...
    def submit(
        self,
        entry: VideoEntry,
        params: TrackerParams,
        *,
        preset: str = ...,
        init_xywh: tuple[float, float, float, float] | None = ...,
        pace_fps: float = ...,
        loop: bool = ...,
        start_frame: int = ...,
        detections: DetectionsFile | None = ...,
    ) -> Job: ...
    def post_params(self, job_id: str, changes: Mapping[str, Any]) -> TrackerParams: ...
    def pause(self, job_id: str) -> Job: ...
    def resume(self, job_id: str) -> Job: ...
    def step(self, job_id: str) -> Job: ...
    def set_pace(self, job_id: str, pace_fps: float) -> Job: ...
    def cancel(self, job_id: str) -> Job: ...


class ClipLibrary(Protocol):
    """The clip lookups the viewer makes (`server.library.Library` has them)."""

    def get(self, video_id: str) -> VideoEntry: ...
    def all_videos(self) -> list[VideoEntry]: ...


class Viewer:
    """Shows one live job of `runner` in viser. `start()` then `stop()`.

    library: where the clips to choose from come from.
    """

    def __init__(
        self,
        runner: JobControl,
        library: ClipLibrary,
        *,
        host: str = "127.0.0.1",
        port: int = 8080,
        stream_fps: float = STREAM_FPS_DEFAULT,
    ) -> None:
        self._runner = runner
        self._library = library
        self._host, self._requested_port = host, port
        self._stream_fps = float(stream_fps)
        self._cond = threading.Condition()
        self._stop = threading.Event()
        self._latest: tuple[str, FrameUpdate, np.ndarray] | None = None
        self._seq = 0
        self._dirty = True
        self._current: str | None = None  # job shown
        self._unsubscribe: Callable[[], None] | None = None
        self._unwatch: Callable[[], None] | None = None
        self._started_job: str | None = None  # the last job this viewer started
        self._thread: threading.Thread | None = None
        self._follow_lock = threading.Lock()
        self._status_line = "waiting for a job"
        self._posting = threading.local()  # set while this viewer posts (its own events)
        self._pending_params: dict[str, Any] | None = None  # posted by someone else
        self._mirror_job = True  # mirror the whole job on the next housekeeping (a new job)
        self._last_frame_at = 0.0
        self._tracker_fps = 0.0
        self._frames_total = 0
        self._clips: list[tuple[str, str]] = []
        self.server: Any = None
        self.scene: SceneView | None = None
        self.controls: Controls | None = None
        self.pushed = 0  # frames pushed to viser
        self.last_pushed: FrameUpdate | None = None

    # Lifecycle ------------------------------------------------------------------------

    @property
    def port(self) -> int:
        return int(self.server.get_port()) if self.server is not None else self._requested_port

    @property
    def url(self) -> str:
        host = "127.0.0.1" if self._host in ("0.0.0.0", "::") else self._host
        return f"http://{host}:{self.port}/"

    @property
    def local_ws_url(self) -> str:
        """Where a relay in this process reaches viser."""
        host = "127.0.0.1" if self._host in ("0.0.0.0", "::", "") else self._host
        return f"ws://{host}:{self.port}/"

    @property
    def current_job(self) -> str | None:
        return self._current

    def start(self) -> Viewer:
        import viser

        check_port_free(self._host, self._requested_port)
        if not is_loopback(self._host):
            log.warning("the viewer listens on %s without any access check", self._host)
        server = viser.ViserServer(host=self._host, port=self._requested_port, verbose=False)
        if self._requested_port and server.get_port() != self._requested_port:  # lost a race
            server.stop()
            raise ViewerPortInUse(
                f"viewer port {self._requested_port} on {self._host} was taken "
                "while the viewer started; choose another with --viewer-port"
            )
        # No outbound traffic: the share tunnel is the only one, and its button is hidden.
        server.request_share_url = _no_share  # type: ignore[method-assign]
        self.server = server
        try:
            self.scene = SceneView(server)
            self.controls = Controls(server, self)
            server.on_client_connect(self._on_client)  # fit each new tab's canvas
            self._unwatch = self._runner.events.subscribe(self._on_event)
            self._thread = threading.Thread(
                target=self._produce, name="psotrack-viewer", daemon=True
            )
            self._thread.start()
        except BaseException:
            self.stop()
            raise
        log.info("viewer on %s", self.url)
        return self

    def stop(self) -> None:
        """Producer first (nothing is pushed any more), then the subscriptions, then viser."""
        self._stop.set()
        with self._cond:
            self._cond.notify_all()
        if self._thread is not None:
            self._thread.join(5.0)
            if self._thread.is_alive():
                log.warning("the viewer's producer thread did not stop")
            self._thread = None
        if self._unwatch is not None:
            self._unwatch()
            self._unwatch = None
        if self._unsubscribe is not None:
            self._unsubscribe()
            self._unsubscribe = None
        if self.server is not None:
            self.server.stop()
            self.server = None

    # From the job's thread: keep only the newest frame -----------------------------------

    def _on_frame(self, job_id: str, update: FrameUpdate, frame_bgr: np.ndarray) -> None:
        with self._cond:
            if job_id != self._current:
                return
            self._latest = (job_id, update, frame_bgr)
            self._seq += 1
            now = time.monotonic()
            if self._last_frame_at:
                rate = 1.0 / max(now - self._last_frame_at, 1e-6)
                self._tracker_fps = (
                    rate if not self._tracker_fps else 0.8 * self._tracker_fps + 0.2 * rate
                )
            self._last_frame_at = now
            self._cond.notify_all()

    def _on_client(self, client: Any) -> None:
        server = self.server
        if (
            self.scene is not None
            and server is not None
            and client.client_id in server.get_clients()
        ):
            self.scene.move_camera(client, "flat")  # (a tab closed right away is skipped)

    def _on_event(self, event: Any) -> None:
        """A job event (on the thread that caused it): refresh on status changes; take the
        parameters another client posted to the shown job from the event itself."""
        if event.kind == "applied":
            return
        with self._cond:
            if event.kind == "params":
                if event.job_id != self._current or getattr(self._posting, "on", False):
                    return
                self._pending_params = event.params
            self._dirty = True
            self._cond.notify_all()

    # The producer ---------------------------------------------------------------------

    def _produce(self) -> None:
        pushed_seq = 0
        last_push = 0.0
        last_clips = -CLIPS_REFRESH_S
        while not self._stop.is_set():
            seen = pushed_seq
            with self._cond:
                self._cond.wait_for(
                    lambda: self._stop.is_set() or self._seq != seen or self._dirty,  # noqa: B023
                    timeout=CLIPS_REFRESH_S,
                )
            if self._stop.is_set():
                return
            now = time.monotonic()
            refresh_clips = now - last_clips >= CLIPS_REFRESH_S
            if self._dirty or refresh_clips:
                self._dirty = False
                if refresh_clips:
                    last_clips = now
                self._guarded(self._housekeeping, refresh_clips)
            with self._cond:
                fresh = self._seq != pushed_seq
            if not fresh:
                continue
            # Pace the stream: wait out the rest of this frame's interval, then take the newest.
            delay = last_push + 1.0 / self._stream_fps - time.monotonic()
            if delay > 0 and self._stop.wait(delay):
                return
            with self._cond:
                latest, pushed_seq = self._latest, self._seq
            if latest is None or latest[0] != self._current:
                continue
            last_push = time.monotonic()
            self._guarded(self.push, latest[1], latest[2])

    @staticmethod
    def _guarded(fn: Callable[..., None], *args: Any) -> None:
        try:
            fn(*args)
        except Exception:
            log.exception("viewer: %s failed", getattr(fn, "__name__", fn))

    def push(self, update: FrameUpdate, frame_bgr: np.ndarray) -> None:
        """Show one frame and its readout now (the producer calls this; so may tests)."""
        assert self.scene is not None and self.controls is not None and self.server is not None
        rgb = cv2.cvtColor(frame_bgr, cv2.COLOR_BGR2RGB)
        self.scene.show(update, rgb)
        searched = {s.track_id for s in update.swarms}
        if searched:  # frames without a PSO search (e.g. the first, given window) are not plotted
            best = (
                max(float(np.max(s.best_fitness)) for s in update.swarms if len(s.best_fitness))
                if any(len(s.best_fitness) for s in update.swarms)
                else 0.0
            )
            chosen = max(
                (
                    t.fitness
                    for t in update.tracks
                    if t.state == "tracked" and t.track_id in searched
                ),
                default=0.0,
            )
            self.controls.add_plot_point(update.index, best, chosen)
        self.pushed += 1
        if self.pushed % PLOT_EVERY == 1:
            self.controls.flush_plot()
        self.controls.show_readout(self._readout(update))
        self.last_pushed = update
        self.server.flush()

    def _readout(self, update: FrameUpdate) -> str:
        # "frame 60 / 178" as on the web page: frames count from 0, the last is frames - 1.
        total = f" / {self._frames_total - 1}" if self._frames_total else ""
        lines = [
            f"**frame** {update.index}{total} · **tracker** {self._tracker_fps:.1f} fps · "
            f"**stream** ≤{self._stream_fps:.0f} fps",
            "",
            self._status_line,
            "",
        ]
        if update.tracks:
            lines += ["| track | state | fitness |", "|---|---|---|"]
            lines += [f"| #{t.track_id} | {t.state} | {t.fitness:.3f} |" for t in update.tracks]
        else:
            lines.append("no tracks yet")
        return "\n".join(lines)

    def _housekeeping(self, refresh_clips: bool) -> None:
        assert self.controls is not None
        active = self._runner.active_jobs()
        ids = [s.job_id for s in active]
        if self._current not in ids and active:
            # Prefer the newest job that is tracking already (a queued one shows nothing yet).
            watchable = [s.job_id for s in active if s.status == "running"] or ids
            preferred = (
                self._started_job
                if self._started_job is not None and self._started_job in ids
                else watchable[-1]
            )
            self.follow(preferred)
        self.controls.set_jobs(
            [(s.job_id, f"{s.video_name} · {s.job_id[:8]}") for s in active], self._current
        )
        snapshot = None
        if self._current is not None:
            try:
                snapshot = self._runner.get(self._current)
            except NotFoundError:
                snapshot = None
        if snapshot is not None:
            state = "paused" if snapshot.paused else snapshot.status
            self._frames_total = int(snapshot.frames_total)
            self._status_line = f"**job** {snapshot.video_name} ({snapshot.job_id[:8]}) {state}"
            with self._cond:
                pending, self._pending_params = self._pending_params, None
                whole, self._mirror_job = self._mirror_job, False
            # Only handles that differ are set; the panel's own posts are not mirrored back
            # (a slider being dragged would jump back to the value it had a moment ago).
            if whole:
                self.controls.mirror_params(snapshot.params)
            elif pending is not None:
                self.controls.mirror_params(pending)
            self.controls.mirror_pace(snapshot.pace_fps)
            if self.last_pushed is not None:  # e.g. paused: no push will refresh the status
                self.controls.show_readout(self._readout(self.last_pushed))
        if refresh_clips or snapshot is not None:
            if refresh_clips:
                self._clips = [
                    (
                        e.video_id,
                        f"{e.name} (sample)" if e.sample else f"{e.name} · {e.video_id[:6]}",
                    )
                    for e in self._library.all_videos()
                ]
            self.controls.set_clips(
                self._clips, snapshot.video_id if snapshot is not None else None
            )

    # Following a job ------------------------------------------------------------------

    def follow(self, job_id: str) -> None:
        """Show `job_id` from its next frame on (raises ConflictError if it is not live)."""
        with self._follow_lock:
            if job_id == self._current and self._unsubscribe is not None:
                return
            unsubscribe = self._runner.subscribe(job_id, lambda u, f: self._on_frame(job_id, u, f))
            if self._unsubscribe is not None:
                self._unsubscribe()
            with self._cond:
                self._unsubscribe = unsubscribe
                self._current = job_id
                self._latest = None
                self._pending_params = None
                self._mirror_job = True
                self._last_frame_at = 0.0
                self._dirty = True
                self._cond.notify_all()
            if self.scene is not None:
                self.scene.reset_tracks()
            if self.controls is not None:
                self.controls.clear_plot()
        log.info("viewer follows job %s", job_id)

    def _job(self) -> str:
        if self._current is None:
            raise ConflictError("no job is shown; start one by choosing a clip")
        return self._current

    # Intents from the panel (viser's thread pool) ---------------------------------------

    def _post(self, job_id: str, changes: Mapping[str, Any]) -> None:
        self._posting.on = True
        try:
            self._runner.post_params(job_id, changes)
        finally:
            self._posting.on = False

    def set_params(self, changes: Mapping[str, Any]) -> None:
        job_id = self._job()
        try:
            self._post(job_id, changes)
        except ParamError:
            if self.controls is not None:  # put the refused control back to the job's value
                self.controls.mirror_params(self._runner.get(job_id).params)
            raise

    def apply_preset(self, name: str) -> None:
        values = PRESETS[name].to_dict()
        self._post(self._job(), values)
        if self.controls is not None:
            self.controls.mirror_params(values)

    def play(self) -> None:
        self._runner.resume(self._job())
        self._kick()

    def pause(self) -> None:
        self._runner.pause(self._job())
        self._kick()

    def step(self) -> None:
        self._runner.step(self._job())
        self._kick()

    def restart(self) -> None:
        """Cancel the shown job and start the same clip again with its current settings."""
        old = self._runner.get(self._job())
        if old.video_id.startswith(STREAM_PREFIX):
            raise ConflictError(
                f"job {old.job_id} tracks a live stream, which has no start to go back to; "
                "start another with POST /api/streams"
            )
        entry = self._library.get(old.video_id)
        self._cancel_quietly(old.job_id)
        new = self._runner.submit(
            entry,
            make_params(old.params),
            preset=old.preset,
            init_xywh=_box(old.init),
            start_frame=old.start_frame,
            pace_fps=old.pace_fps,
            loop=old.loop,
            detections=self._runner.detections_of(old.job_id),
        )
        self._started_job = new.job_id
        self.follow(new.job_id)

    def choose_clip(self, video_id: str) -> None:
        """Start a new (looping, paced) job on a clip with the shown job's settings and show it.
        The job the viewer started before, if still live, is cancelled to free its worker."""
        entry = self._library.get(video_id)
        params = make_params()
        if self._current is not None:
            with contextlib.suppress(NotFoundError):
                params = make_params(self._runner.get(self._current).params)
        if self._started_job is not None:
            self._cancel_quietly(self._started_job)
        new = self._runner.submit(entry, params, pace_fps=entry.fps, loop=True)
        self._started_job = new.job_id
        self.follow(new.job_id)

    def choose_job(self, job_id: str) -> None:
        self.follow(job_id)

    def set_stream_fps(self, fps: float) -> None:
        self._stream_fps = min(max(float(fps), 0.5), STREAM_FPS_MAX)

    def set_pace_fps(self, fps: float) -> None:
        self._runner.set_pace(self._job(), fps)

    def set_history_visible(self, visible: bool) -> None:
        assert self.scene is not None
        self.scene.set_history_visible(visible)

    def set_swarm3d_visible(self, visible: bool) -> None:
        assert self.scene is not None
        self.scene.set_swarm3d_visible(visible)

    def move_camera(self, client: Any, mode: ViewMode) -> None:
        assert self.scene is not None
        self.scene.move_camera(client, mode)

    def _cancel_quietly(self, job_id: str) -> None:
        with contextlib.suppress(ConflictError, NotFoundError):  # already ended
            self._runner.cancel(job_id)

    def _kick(self) -> None:
        with self._cond:
            self._dirty = True
            self._cond.notify_all()


def _box(init: list[float] | None) -> tuple[float, float, float, float] | None:
    """A job's initial [x, y, w, h] as submit takes it (None: multi-target)."""
    if not init:
        return None
    x, y, w, h = init
    return (x, y, w, h)


def start_viewer(settings: Settings, runner: JobControl, library: ClipLibrary) -> Viewer:
    """The app's lifespan hook: a started viewer on `settings.host:settings.viewer_port`."""
    return Viewer(runner, library, host=settings.host, port=settings.viewer_port).start()
