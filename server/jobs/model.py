"""The job model: a job as clients see it is its stored row (`store.JobRecord`) with the
live state of a running job laid over it, composed (not copied field by field)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from core.detection_file import DetectionTable

from ..errors import InvalidRequestError
from ..library import VideoEntry
from ..store import JobRecord, JobStatus


@dataclass(frozen=True)
class LiveState:
    """What changes while a job is live, read from its runner in one go.

    runs_on: where a running job runs: "local" (its own child process of the server) or
    "dask"; None while it is queued.
    """

    params: dict[str, Any]
    pace_fps: float
    paused: bool
    frames_done: int
    fps: float
    passes: int
    runs_on: str | None


@dataclass(frozen=True)
class Job:
    """A job: its stored row, and while it runs, its live state (None otherwise)."""

    record: JobRecord
    live: LiveState | None = None

    # The stored fields that never change while a job runs.
    @property
    def job_id(self) -> str:
        return self.record.job_id

    @property
    def status(self) -> JobStatus:
        return self.record.status

    @property
    def video_id(self) -> str:
        return self.record.video_id

    @property
    def video_name(self) -> str:
        return self.record.video_name

    @property
    def sample(self) -> str | None:
        return self.record.sample

    @property
    def preset(self) -> str:
        return self.record.preset

    @property
    def init(self) -> list[float] | None:
        return self.record.init

    @property
    def loop(self) -> bool:
        return self.record.loop

    @property
    def start_frame(self) -> int:
        return self.record.start_frame

    @property
    def frames_total(self) -> int:
        return self.record.frames_total

    @property
    def error(self) -> str | None:
        return self.record.error

    @property
    def created_at(self) -> str:
        return self.record.created_at

    @property
    def started_at(self) -> str | None:
        return self.record.started_at

    @property
    def finished_at(self) -> str | None:
        return self.record.finished_at

    @property
    def detections_name(self) -> str | None:
        return self.record.detections_name

    @property
    def has_detections(self) -> bool:
        return self.record.detections_name is not None

    @property
    def has_results(self) -> bool:
        return self.record.results_file is not None

    @property
    def results_complete(self) -> bool | None:
        return self.record.results_complete

    # The fields a live job overlays.
    @property
    def params(self) -> dict[str, Any]:
        return self.live.params if self.live else self.record.params

    @property
    def pace_fps(self) -> float:
        return self.live.pace_fps if self.live else self.record.pace_fps

    @property
    def paused(self) -> bool:
        return bool(self.live and self.live.paused)

    @property
    def frames_done(self) -> int:
        return self.live.frames_done if self.live else self.record.frames_done

    @property
    def fps(self) -> float:
        return self.live.fps if self.live else self.record.fps

    @property
    def passes(self) -> int:
        return self.live.passes if self.live else self.record.passes

    @property
    def runs_on(self) -> str | None:
        return self.live.runs_on if self.live else None

    @property
    def progress(self) -> float:
        if self.status == "done" and not self.loop:
            return 1.0
        return min(1.0, self.frames_done / self.frames_total) if self.frames_total else 0.0


@dataclass(frozen=True)
class DetectionsFile:
    """A validated MOTChallenge detection file for a new job. `submit` moves it into the
    detections folder as `<job_id>.det.txt` (copies it, with `copy`, e.g. another job's).

    name: the file's name as the client knows it (a label, used in messages).
    """

    path: Path
    name: str
    copy: bool = False


def check_detections(table: DetectionTable, entry: VideoEntry, name: str) -> None:
    """A detection file must not name frames the clip does not have (it would be another
    sequence's); InvalidRequestError otherwise."""
    if entry.frames and table.frame_count > entry.frames:
        raise InvalidRequestError(
            f"detections {name} has boxes on frame {table.frame_count} (frames count from 1) but "
            f"{entry.name} has {entry.frames} frames: is it the file of another sequence?"
        )


def check_init(init_xywh: tuple[float, float, float, float], entry: VideoEntry) -> None:
    """The first window must have a positive size and lie inside the frame."""
    x, y, w, h = init_xywh
    if w < 1 or h < 1:
        raise InvalidRequestError(
            f"init [x, y, w, h] must have w and h >= 1 px, got {list(init_xywh)}"
        )
    if x < 0 or y < 0 or x + w > entry.width or y + h > entry.height:
        raise InvalidRequestError(
            f"init [x, y, w, h] must lie inside the {entry.width}x{entry.height} frame, got "
            f"{list(init_xywh)}"
        )
