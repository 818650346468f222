"""Running the tracker over a frame source and the results document of SPEC."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .detection_file import DetectionTable
from .frames import FrameSource, VideoError
from .params import ParamFeed, TrackerParams
from .tracker import Tracker
from .types import FrameUpdate

OnFrame = Callable[[FrameUpdate, np.ndarray], None]


def track_spans(frames: Sequence[Mapping[str, Any]]) -> list[dict[str, int]]:
    """The `tracks` list of a results document: each id's first and last tracked frame."""
    spans: dict[int, list[int]] = {}
    for frame in frames:
        index = int(frame["frame"])
        for track in frame["tracks"]:
            if track["state"] == "tracked":
                span = spans.setdefault(int(track["id"]), [index, index])
                span[0] = min(span[0], index)
                span[1] = max(span[1], index)
    return [{"id": tid, "first_frame": a, "last_frame": b} for tid, (a, b) in sorted(spans.items())]


_REQUIRED = ("video", "params", "param_changes", "frames")
# Fields the value holds itself (`tracks` and `frames_done` follow from `frames`).
_OWN = frozenset(
    (*_REQUIRED, "init", "tracks", "timing", "frames_done", "complete", "start_frame")
) | {"stopped_reason"}


@dataclass(frozen=True)
class ResultsDocument:
    """SPEC's results document as a value: `to_dict()` is its JSON, `from_dict` reads one
    (stored, posted or sent by a worker). `tracks` and `frames_done` follow from `frames`.

    extra: fields beyond SPEC's own, kept as they are (`passes`, `corrections`, ...).
    """

    video: dict[str, Any]
    params: dict[str, Any]
    init: list[float] | None
    param_changes: tuple[dict[str, Any], ...]
    frames: tuple[dict[str, Any], ...]
    complete: bool
    timing: dict[str, float] = field(
        default_factory=lambda: {"frames_per_second": 0.0, "ms_per_frame": 0.0}
    )
    start_frame: int = 0
    stopped_reason: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def tracks(self) -> list[dict[str, int]]:
        return track_spans(self.frames)

    def to_dict(self) -> dict[str, Any]:
        doc: dict[str, Any] = {
            "video": dict(self.video),
            "params": self.params,
            "init": self.init,
            "param_changes": list(self.param_changes),
            "frames": list(self.frames),
            "tracks": self.tracks,
            "timing": dict(self.timing),
            "frames_done": len(self.frames),
            "complete": self.complete,
        }
        if self.start_frame:
            doc["start_frame"] = self.start_frame
        if self.stopped_reason:
            doc["stopped_reason"] = self.stopped_reason
        doc.update(self.extra)
        return doc

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> ResultsDocument:
        """ValueError naming the first missing field of a document that is not one."""
        missing = [key for key in _REQUIRED if key not in doc]
        if missing:
            raise ValueError(f"not a results document: no {missing[0]!r}")
        return cls(
            video=dict(doc["video"]),
            params=dict(doc["params"]),
            init=None if doc.get("init") is None else [float(v) for v in doc["init"]],
            param_changes=tuple(doc["param_changes"]),
            frames=tuple(doc["frames"]),
            complete=bool(doc.get("complete", True)),
            timing=dict(doc.get("timing") or {"frames_per_second": 0.0, "ms_per_frame": 0.0}),
            start_frame=int(doc.get("start_frame", 0)),
            stopped_reason=doc.get("stopped_reason"),
            extra={k: v for k, v in doc.items() if k not in _OWN},
        )

    def with_correction(
        self, new: ResultsDocument, *, track_id: int, from_frame: int, new_track_id: int = 1
    ) -> ResultsDocument:
        """This document with track `track_id` replaced from frame `from_frame` on by track
        `new_track_id` of `new` (a re-run seeded with a corrected box): frames before
        `from_frame` as they were, and from it on the other tracks with `new`'s box for
        `track_id`. The correction is listed in `corrections`. The one correction merge."""
        if from_frame < 0:
            raise ValueError(f"from_frame must be >= 0, got {from_frame}")
        replacement = {
            int(f["frame"]): [
                dict(t, id=track_id) for t in f["tracks"] if int(t["id"]) == new_track_id
            ]
            for f in new.frames
            if int(f["frame"]) >= from_frame
        }
        frames: list[dict[str, Any]] = []
        for frame in self.frames:
            index = int(frame["frame"])
            tracks = [dict(t) for t in frame["tracks"]]
            if index >= from_frame:
                tracks = [t for t in tracks if int(t["id"]) != track_id] + replacement.pop(
                    index, []
                )
            frames.append({"frame": index, "tracks": tracks})
        frames += [{"frame": i, "tracks": tracks} for i, tracks in sorted(replacement.items())]
        frames.sort(key=lambda f: f["frame"])
        corrections = [
            *self.extra.get("corrections", []),
            {"track_id": track_id, "from_frame": from_frame},
        ]
        return replace(self, frames=tuple(frames), extra={**self.extra, "corrections": corrections})


class ResultsBuilder:
    """Accumulates frames into a ResultsDocument: the one builder (the tracking loop, and
    the server's copy of a running job's results)."""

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

    def add_change(self, frame: int, changed: dict[str, Any]) -> None:
        """Parameters that changed from `frame` on (names -> new values)."""
        if changed:
            self.param_changes.append({"frame": frame, "params": dict(changed)})

    def build(self, *, complete: bool, stopped_reason: str | None = None) -> ResultsDocument:
        done = len(self.frames)
        ms = 1000.0 * self.seconds / done if done else 0.0
        return ResultsDocument(
            video=dict(self.video),
            params=self.params,
            init=self.init_xywh,
            param_changes=tuple(self.param_changes),
            frames=tuple(self.frames),  # a copy: the builder may go on appending
            complete=complete,
            timing={
                "frames_per_second": round(1000.0 / ms, 2) if ms > 0 else 0.0,
                "ms_per_frame": round(ms, 3),
            },
            start_frame=self.start_frame,
            stopped_reason=stopped_reason,
        )

    def snapshot(self, *, stopped_reason: str | None = None) -> ResultsDocument:
        """The partial results so far (`complete: false`), safe to serialise while frames
        keep being added."""
        return self.build(complete=False, stopped_reason=stopped_reason)

    def document(self, *, complete: bool, stopped_reason: str | None = None) -> dict[str, Any]:
        return self.build(complete=complete, stopped_reason=stopped_reason).to_dict()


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
