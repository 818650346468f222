"""Running the tracker over a frame source and the results document of SPEC."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from .detection_file import DetectionTable
from .frames import FrameSource, VideoError
from .params import ParamFeed, TrackerParams
from .tracker import Tracker
from .types import FrameUpdate

OnFrame = Callable[[FrameUpdate, np.ndarray], None]


class ResultsBuilder:
    """Accumulates FrameUpdates into the results document."""

    def __init__(
        self,
        video: dict[str, Any],
        params: TrackerParams,
        init_xywh: tuple[float, float, float, float] | None,
        *,
        start_frame: int = 0,
    ) -> None:
        self.video = video
        self.params = params.to_dict()
        self.init_xywh = None if init_xywh is None else [float(v) for v in init_xywh]
        self.start_frame = start_frame
        self.param_changes: list[dict[str, Any]] = [
            {"frame": start_frame, "params": dict(self.params)}
        ]
        self.frames: list[dict[str, Any]] = []
        self._spans: dict[int, list[int]] = {}
        self.seconds = 0.0

    def record_change(self, frame: int, old: TrackerParams, new: TrackerParams) -> None:
        old_d, new_d = old.to_dict(), new.to_dict()
        self.add_change(frame, {k: v for k, v in new_d.items() if old_d[k] != v})

    def add(self, update: FrameUpdate) -> None:
        self.add_record({"frame": update.index, "tracks": [t.to_dict() for t in update.tracks]})

    def add_record(self, record: dict[str, Any]) -> None:
        """One frame as the document holds it: `{"frame": i, "tracks": [track dicts]}` (what
        a job's worker sends)."""
        self.frames.append(record)
        index = record["frame"]
        for track in record["tracks"]:
            if track["state"] == "tracked":
                span = self._spans.setdefault(track["id"], [index, index])
                span[1] = index

    def add_change(self, frame: int, changed: dict[str, Any]) -> None:
        """Parameters that changed from `frame` on (names -> new values)."""
        if changed:
            self.param_changes.append({"frame": frame, "params": dict(changed)})

    def document(self, *, complete: bool, stopped_reason: str | None = None) -> dict[str, Any]:
        done = len(self.frames)
        video = dict(self.video)
        ms = 1000.0 * self.seconds / done if done else 0.0
        doc: dict[str, Any] = {
            "video": video,
            "params": self.params,
            "init": self.init_xywh,
            "param_changes": self.param_changes,
            "frames": self.frames,
            "tracks": [
                {"id": tid, "first_frame": a, "last_frame": b}
                for tid, (a, b) in sorted(self._spans.items())
            ],
            "timing": {
                "frames_per_second": round(1000.0 / ms, 2) if ms > 0 else 0.0,
                "ms_per_frame": round(ms, 3),
            },
            "frames_done": done,
            "complete": complete,
        }
        if self.start_frame:
            doc["start_frame"] = self.start_frame
        if stopped_reason:
            doc["stopped_reason"] = stopped_reason
        return doc


class TrackingError(RuntimeError):
    """Tracking broke off with an error; `partial_results` holds the document so far."""

    def __init__(self, message: str, partial_results: dict[str, Any]) -> None:
        super().__init__(message)
        self.partial_results = partial_results


def track_frames(
    source: FrameSource,
    params: TrackerParams,
    *,
    init_xywh: tuple[float, float, float, float] | None = None,
    feed: ParamFeed | None = None,
    on_frame: OnFrame | None = None,
    should_stop: Callable[[], bool] | None = None,
    start_frame: int = 0,
    detections: DetectionTable | None = None,
) -> dict[str, Any]:
    """Track every frame of `source` and return the results document.

    `detections`: an outside detector's boxes (a MOTChallenge det.txt); each frame's are
    passed to `Tracker.update`, which uses them for births as `params.births` says.

    With `start_frame` N the frames before N are decoded and skipped and tracking starts at
    N (`init_xywh`, if given, is the box on frame N); frames keep the video's numbers.

    Parameter changes posted to `feed` apply from the next frame and are recorded in
    `param_changes`. When `should_stop()` turns true the run stops and the document says
    `"complete": false`. A source that ends before the frame count it announced yields
    `"complete": false` with the reason.
    """
    info = source.info
    if start_frame < 0 or (info.frames and start_frame >= info.frames):
        raise ValueError(
            f"start_frame must be in [0, {max(info.frames - 1, 0)}], got {start_frame}"
        )
    tracker = Tracker(params, frame_size=(info.width, info.height), init_xywh=init_xywh)
    tracker.frame_index = start_frame
    builder = ResultsBuilder(info.to_dict(), params, init_xywh, start_frame=start_frame)
    reason: str | None = None
    try:
        for index, frame in enumerate(source):
            if should_stop is not None and should_stop():
                reason = "stopped"
                break
            if index < start_frame:
                continue
            if feed is not None:
                new = feed.take()
                if new is not None:
                    builder.record_change(index, tracker.params, new)
                    tracker.set_params(new)
            boxes = None if detections is None else detections.for_frame(index)
            started = time.perf_counter()
            update = tracker.update(frame, boxes)
            builder.seconds += time.perf_counter() - started
            builder.add(update)
            if on_frame is not None:
                on_frame(update, frame)
    except VideoError as error:
        reason = str(error)
    except Exception as error:
        # Whatever broke, the frames tracked so far are not lost with it.
        raise TrackingError(
            f"{type(error).__name__}: {error}",
            builder.document(complete=False, stopped_reason=str(error)),
        ) from error
    done = len(builder.frames)
    if reason is None and info.frames and start_frame + done < info.frames:
        reason = (
            f"the video ended after {start_frame + done} of {info.frames} frames (truncated or "
            f"corrupt)"
        )
    if done == 0 and reason is None:
        raise VideoError(f"{info.name}: no frame could be decoded")
    return builder.document(complete=reason is None, stopped_reason=reason)


# The confidence column of the MOTChallenge export: every row is a box the tracker reports as
# `tracked` (lost boxes are not written), so each has the same confidence, including a track's
# first row. The fitness behind it is not a probability (its scale depends on the fitness kind;
# a new track's first frame has none); it stays in the results document.
MOT_CONFIDENCE = 1.0


def results_to_mot(doc: dict[str, Any]) -> str:
    """MOTChallenge lines `frame,id,x,y,w,h,conf,-1,-1,-1` for tracked boxes: frames from 1,
    and x, y 1-based as MOTChallenge's are (the document's pixel (0, 0) is MOT's (1, 1));
    conf is MOT_CONFIDENCE (1) on every row."""
    lines = []
    for frame in doc["frames"]:
        for track in frame["tracks"]:
            if track["state"] != "tracked":
                continue
            x, y, w, h = track["box"]
            lines.append(
                f"{frame['frame'] + 1},{track['id']},{x + 1:.2f},{y + 1:.2f},{w:.2f},{h:.2f},"
                f"{MOT_CONFIDENCE:g},-1,-1,-1"
            )
    return "\n".join(lines) + ("\n" if lines else "")
