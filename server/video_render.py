"""Annotated videos of ended jobs: rendered on demand in child processes, cached on disk.

A render is keyed by the job and the drawing options; its file sits beside the job's results
as `<results_dir>/<job_id>.video-v<N>-<options>.mp4` (N: the renderer's version, so that a
drawing change does not serve stale files). It is written to a hidden `.tmp` file and renamed
when complete, so a cached file is always whole; the store removes leftover `.tmp` files at
start-up. Each render runs in its own process (multiprocessing 'forkserver'; decoding,
drawing and encoding never hold the server's GIL or event loop, and a crashing decoder or
encoder ends that render only), with its address space capped. At most
`MAX_PARALLEL_RENDERS` run at once; the others wait `queued`.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import resource
import threading
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any, Literal

from core.annotate import AnnotateOptions

log = logging.getLogger(__name__)

RENDER_VERSION = 1
MAX_PARALLEL_RENDERS = 1  # two cores: one render beside the tracking jobs
# RLIMIT_AS of a render child: the interpreter with numpy, OpenCV and FFmpeg mapped, plus the
# encoder's and decoder's frame buffers (x264's lookahead and references, about 64 frames).
RENDER_BASE_ADDRESS_SPACE = 2 << 30
RENDER_FRAME_BUFFERS = 64

RenderStateName = Literal["none", "queued", "rendering", "ready", "failed"]


@dataclass(frozen=True)
class RenderInput:
    """What a render needs of a job: its clip, its results and its detection file.

    video_path: the clip on disk; video_name: its name as the client knows it (for messages).
    detections_text / detections_name: the job's MOTChallenge detections (swarm re-runs only).
    """

    video_path: Path
    video_name: str
    width: int
    height: int
    doc: dict[str, Any]
    detections_text: str | None = None
    detections_name: str | None = None


@dataclass(frozen=True)
class RenderStatus:
    """Where one (job, options) render stands; `path` is set once it is `ready`."""

    state: RenderStateName
    frames_done: int = 0
    frames_total: int = 0
    error: str | None = None
    swarm_note: str | None = None
    path: Path | None = None

    @property
    def progress(self) -> float:
        if self.state == "ready":
            return 1.0
        return min(1.0, self.frames_done / self.frames_total) if self.frames_total else 0.0


@dataclass(eq=False)
class _Render:
    key: str
    path: Path
    frames_total: int
    state: RenderStateName = "queued"
    error: str | None = None
    swarm_note: str | None = None
    progress: Any = None  # a shared multiprocessing Value: frames written so far
    process: Any = None
    done: threading.Event = field(default_factory=threading.Event)

    def status(self) -> RenderStatus:
        frames = int(self.progress.value) if self.progress is not None else 0
        return RenderStatus(
            self.state,
            self.frames_total if self.state == "ready" else frames,
            self.frames_total,
            self.error,
            self.swarm_note,
            self.path if self.state == "ready" else None,
        )


def frames_covered(doc: dict[str, Any]) -> int:
    """Frames an annotated video of `doc` has: its results' first to last frame."""
    frames = [int(f["frame"]) for f in doc.get("frames", [])]
    return max(frames) - min(frames) + 1 if frames else 0


class VideoRenders:
    """The annotated-video cache of one data folder and the renders in flight.

    The app's lifespan makes one and calls `close()` at shutdown (which ends running renders).
    """

    def __init__(self, results_dir: Path, *, parallel: int = MAX_PARALLEL_RENDERS) -> None:
        self.results_dir = Path(results_dir)
        self._lock = threading.Lock()
        self._renders: dict[str, _Render] = {}
        self._slots = threading.Semaphore(parallel)
        self._closing = False
        self._context = multiprocessing.get_context("forkserver")

    def path_for(self, job_id: str, options: AnnotateOptions) -> Path:
        return self.results_dir / f"{job_id}.video-v{RENDER_VERSION}-{options.cache_key()}.mp4"

    def status(self, job_id: str, options: AnnotateOptions) -> RenderStatus:
        """The render's state; `ready` when its file is cached, `none` before any render."""
        path = self.path_for(job_id, options)
        with self._lock:
            render = self._renders.get(path.name)
        if render is not None and (render.state != "ready" or path.is_file()):
            return render.status()
        if path.is_file():  # rendered by an earlier server: its frame count is not known here
            return RenderStatus("ready", path=path)
        return RenderStatus("none")

    def start(self, job_id: str, options: AnnotateOptions, source: RenderInput) -> RenderStatus:
        """Start rendering (unless cached or already under way; a failed render is retried)."""
        path = self.path_for(job_id, options)
        with self._lock:
            if self._closing:
                return RenderStatus("failed", error="the server is stopping")
            render = self._renders.get(path.name)
            if render is not None and render.state in ("queued", "rendering"):
                return render.status()
            if path.is_file():
                return RenderStatus("ready", path=path)
            render = _Render(path.name, path, frames_covered(source.doc))
            self._renders[path.name] = render
        thread = threading.Thread(
            target=self._run, args=(render, options, source), name="psotrack-render", daemon=True
        )
        thread.start()
        return render.status()

    def wait(self, job_id: str, options: AnnotateOptions, timeout_s: float) -> RenderStatus:
        """Block up to `timeout_s` for a started render to end; its status then."""
        path = self.path_for(job_id, options)
        with self._lock:
            render = self._renders.get(path.name)
        if render is not None:
            render.done.wait(timeout_s)
        return self.status(job_id, options)

    def close(self) -> None:
        """End renders in flight (their temporary files are removed)."""
        with self._lock:
            self._closing = True
            renders = list(self._renders.values())
        for render in renders:
            process = render.process
            if process is not None and process.is_alive():
                process.terminate()
        for render in renders:
            render.done.wait(5.0)

    # Internals ------------------------------------------------------------------------

    def _run(self, render: _Render, options: AnnotateOptions, source: RenderInput) -> None:
        temp = render.path.with_name(f".{render.path.name}.tmp")
        try:
            with self._slots:
                if self._closing:
                    raise RuntimeError("the server is stopping")
                render.progress = self._context.Value("q", 0, lock=False)
                render.state = "rendering"
                summary = self._render_in_child(render, options, source, temp)
            os.replace(temp, render.path)
            render.swarm_note = summary.get("swarm_note")
            render.state = "ready"
            log.info("rendered %s (%d frames)", render.path.name, summary.get("frames", 0))
        except Exception as error:
            render.error = str(error).replace(str(source.video_path), source.video_name)
            render.state = "failed"
            log.warning("render %s failed: %s", render.path.name, render.error)
            with contextlib.suppress(FileNotFoundError):
                temp.unlink()
        finally:
            render.done.set()

    def _render_in_child(
        self, render: _Render, options: AnnotateOptions, source: RenderInput, temp: Path
    ) -> dict[str, Any]:
        parent_end, child_end = self._context.Pipe(duplex=False)
        address_space = (
            RENDER_BASE_ADDRESS_SPACE + source.width * source.height * 3 * RENDER_FRAME_BUFFERS
        )
        process = self._context.Process(
            target=_render_child,
            name="psotrack-render",
            daemon=True,
            args=(
                child_end,
                str(source.video_path),
                source.doc,
                source.detections_text,
                source.detections_name,
                options,
                str(temp),
                render.progress,
                address_space,
            ),
        )
        process.start()
        render.process = process
        child_end.close()
        try:
            message: tuple[str, Any] | None = None
            # The child's only message is its last; EOF without one means it died.
            with contextlib.suppress(EOFError):
                message = parent_end.recv()
            process.join()
        finally:
            parent_end.close()
        if message is None:
            code = process.exitcode
            raise RuntimeError(
                "the render stopped"
                if self._closing
                else f"the render process died (exit code {code}): out of memory, or a "
                "decoder or encoder crash"
            )
        kind, value = message
        if kind != "ok":
            raise RuntimeError(value)
        return dict(value)


def _render_child(
    conn: Connection,
    video_path: str,
    doc: dict[str, Any],
    detections_text: str | None,
    detections_name: str | None,
    options: AnnotateOptions,
    out_path: str,
    progress: Any,
    address_space_bytes: int,
) -> None:
    """Body of a render process: draw `doc` onto the clip into `out_path`, reporting frames
    written through `progress`; sends ("ok", summary) or ("error", message)."""
    try:
        resource.setrlimit(resource.RLIMIT_AS, (address_space_bytes, address_space_bytes))
        from core.detection_file import parse_detections
        from core.frames import open_frames
        from core.video_out import render_results_video

        def on_progress(done: int, _total: int) -> None:
            progress.value = done

        detections = (
            parse_detections(detections_text, source=detections_name or "detections")
            if detections_text is not None and options.swarm
            else None
        )
        summary = render_results_video(
            open_frames(video_path),
            doc,
            out_path,
            options,
            detections=detections,
            on_progress=on_progress,
        )
        conn.send(("ok", {"frames": summary.frames, "swarm_note": summary.swarm_note}))
    except MemoryError:
        conn.send(("error", "the render ran out of memory"))
    except Exception as error:
        conn.send(("error", f"{type(error).__name__}: {error}" if not str(error) else str(error)))
    finally:
        conn.close()
