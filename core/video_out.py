"""Annotated video out: an H.264 MP4 writer (PyAV) and the renderer of a results document.

The writer encodes with libx264 (bundled in PyAV's wheels, no system FFmpeg, no subprocess)
to yuv420p with the MP4 index ahead of the media (`movflags=+faststart`), so browsers play
and seek the file inline while it downloads. OpenCV's wheel cannot write H.264.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np

from .annotate import AnnotateOptions, Annotator
from .detection_file import DetectionTable
from .frames import FrameSource
from .params import ParamFeed, make_params
from .results import track_frames
from .types import FrameUpdate, SwarmTrace

log = logging.getLogger(__name__)

H264_CRF = 20  # libx264 constant rate factor: visually clean boxes at about 0.5-1 Mbit/s at 480p
H264_PRESET = "veryfast"  # about 4-8 ms per 640x480 frame on one core here

OnProgress = Callable[[int, int], None]


def frame_rate(fps: float) -> Fraction:
    """The clip's rate as the rational MP4 needs (29.97002997 -> 30000/1001, 25.0 -> 25)."""
    if not fps > 0:
        raise ValueError(f"fps must be > 0, got {fps}")
    return Fraction(fps).limit_denominator(1001)


class H264Writer:
    """BGR frames of one size -> an H.264 MP4 (yuv420p, faststart) at `fps`.

    A frame with an odd width or height is padded by one edge pixel (4:2:0 needs even
    sizes). Use as a context manager, or call `close()`: it flushes the encoder and writes
    the index; a file that was not closed is not playable.
    """

    def __init__(
        self,
        path: str | Path,
        width: int,
        height: int,
        fps: float,
        *,
        crf: int = H264_CRF,
        preset: str = H264_PRESET,
    ) -> None:
        import av  # imported here: `psotrack track` without --video does not load FFmpeg

        if width < 1 or height < 1:
            raise ValueError(f"frame size must be positive, got {width}x{height}")
        self.width, self.height = width, height
        self.frames = 0
        Path(path).open("wb").close()  # FFmpeg opens the file only at the first frame: fail now
        self._container: Any = av.open(
            str(path), "w", format="mp4", options={"movflags": "+faststart"}
        )
        try:
            stream = self._container.add_stream("libx264", rate=frame_rate(fps))
            stream.width, stream.height = width + width % 2, height + height % 2
            stream.pix_fmt = "yuv420p"
            stream.options = {"crf": str(crf), "preset": preset}
        except BaseException:
            self._container.close()
            raise
        self._stream = stream
        self._frame_type = av.VideoFrame

    def write(self, frame_bgr: np.ndarray) -> None:
        if frame_bgr.shape[:2] != (self.height, self.width) or frame_bgr.ndim != 3:
            raise ValueError(
                f"frame must be {self.height}x{self.width}x3 (BGR), got {frame_bgr.shape}"
            )
        if self.width % 2 or self.height % 2:
            frame_bgr = np.pad(
                frame_bgr, ((0, self.height % 2), (0, self.width % 2), (0, 0)), mode="edge"
            )
        frame = self._frame_type.from_ndarray(np.ascontiguousarray(frame_bgr), format="bgr24")
        for packet in self._stream.encode(frame):
            self._container.mux(packet)
        self.frames += 1

    def close(self) -> None:
        if self._container is None:
            return
        try:
            for packet in self._stream.encode():  # flush the encoder's delayed frames
                self._container.mux(packet)
        finally:
            self._container.close()
            self._container = None

    def __enter__(self) -> H264Writer:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        self.close()


@dataclass(frozen=True)
class RenderSummary:
    """What a render wrote.

    frames: frames in the video (the results' frames, first to last).
    swarm_frames: frames that show the swarm overlay.
    swarm_note: why the overlay stops early, or None.
    """

    frames: int
    swarm_frames: int = 0
    swarm_note: str | None = None


def result_frames(doc: Mapping[str, Any]) -> dict[int, list[dict[str, Any]]]:
    """frame index -> its tracks, from a results document."""
    return {int(f["frame"]): list(f["tracks"]) for f in doc["frames"]}


def render_results_video(
    source: FrameSource,
    doc: Mapping[str, Any],
    path: str | Path,
    options: AnnotateOptions,
    *,
    detections: DetectionTable | None = None,
    on_progress: OnProgress | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> RenderSummary:
    """Draw the results document `doc` onto the frames of its clip (`source`, opened anew)
    and write them to `path`: the frames the results cover, first to last, at the clip's
    rate.

    The results keep no swarm traces, so `options.swarm` re-runs the tracker exactly as the
    results record it (the parameters with their seed, the first box, the start frame, every
    parameter change at its frame, and `detections`, the job's detection file if it had one)
    and draws each frame's swarm under the stored boxes. If a re-run frame's boxes differ
    from the stored ones (results of another psotrack version), the overlay stops there and
    `swarm_note` says so.

    Raises ValueError for results without frames; VideoError from the source. `should_stop`
    (checked between frames) ends the render early with an InterruptedError.
    """
    by_frame = result_frames(doc)
    if not by_frame:
        raise ValueError("the results have no frames to draw")
    first, last = min(by_frame), max(by_frame)
    total = last - first + 1
    info = source.info
    annotator = Annotator(options, (info.width, info.height))
    written = 0

    def stop_now() -> bool:
        return should_stop is not None and should_stop()

    with H264Writer(path, info.width, info.height, info.fps) as writer:

        def put(index: int, frame: np.ndarray, swarms: tuple[SwarmTrace, ...]) -> None:
            nonlocal written
            writer.write(annotator.draw(frame, index, by_frame.get(index, []), swarms))
            written += 1
            if on_progress is not None:
                on_progress(written, total)

        if not options.swarm:
            for index, frame in _numbered(source):
                if index > last or stop_now():
                    break
                if index >= first:
                    put(index, frame, ())
            swarm_frames, note = 0, None
        else:
            swarm_frames, note = _render_rerun(doc, source, by_frame, put, detections, stop_now)
        if stop_now():
            raise InterruptedError("the render was stopped")
    if written < total:
        log.warning("render: the clip ended after %d of %d result frames", written, total)
    return RenderSummary(written, swarm_frames, note)


def _numbered(source: FrameSource) -> Iterator[tuple[int, np.ndarray]]:
    yield from enumerate(source)


def _render_rerun(
    doc: Mapping[str, Any],
    source: FrameSource,
    by_frame: dict[int, list[dict[str, Any]]],
    put: Callable[[int, np.ndarray, tuple[SwarmTrace, ...]], None],
    detections: DetectionTable | None,
    stop_now: Callable[[], bool],
) -> tuple[int, str | None]:
    """Re-track the clip as `doc` records it, drawing the stored boxes with each frame's
    swarm traces; (frames with the overlay, why it stopped early or None)."""
    changes = doc["param_changes"]
    params = make_params(changes[0]["params"])
    schedule = {int(c["frame"]): c["params"] for c in changes[1:]}
    feed = ParamFeed(params)
    init = doc.get("init")
    last = max(by_frame)
    state: dict[str, Any] = {"next": 0, "overlay": 0, "note": None}

    def on_frame(update: FrameUpdate, frame: np.ndarray) -> None:
        stored = by_frame.get(update.index, [])
        if state["note"] is None and [t.to_dict() for t in update.tracks] != stored:
            state["note"] = (
                f"the swarm overlay stops at frame {update.index}: re-tracking gave other "
                "boxes there than the stored results (made by another version?)"
            )
            log.warning("render: %s", state["note"])
        same = state["note"] is None
        put(update.index, frame, update.swarms if same else ())
        state["overlay"] += int(same)
        state["next"] = update.index + 1
        scheduled = schedule.get(update.index + 1)
        if scheduled:  # the tracker takes it before the next frame: it applies from there
            feed.post(scheduled)

    track_frames(
        source,
        params,
        init_xywh=None if init is None else (init[0], init[1], init[2], init[3]),
        feed=feed,
        on_frame=on_frame,
        should_stop=lambda: state["next"] > last or stop_now(),
        start_frame=int(doc.get("start_frame", 0)),
        detections=detections,
    )
    return int(state["overlay"]), state["note"]
