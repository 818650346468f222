"""Wire models of the REST API, split by role: what clients send (`*Create`, `*Patch`) and
what the server answers (`*Public`, ...). Conversion from domain objects lives here too."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from core.params import PARAM_SPECS, PRESETS

from .jobs import Job
from .library import VideoEntry
from .store import JobStatus


class ErrorBody(BaseModel):
    detail: str = Field(description="what was wrong, in words")


class HealthPublic(BaseModel):
    status: Literal["ok"] = "ok"
    version: str


# Parameters ---------------------------------------------------------------------------


class ParamInfo(BaseModel):
    name: str
    type: Literal["int", "float", "bool", "str"]
    description: str
    unit: str = ""
    minimum: float | None = None
    maximum: float | None = None
    choices: list[str] | None = None
    range: str = Field(description="the allowed values, as error messages state them")
    presets: dict[str, Any] = Field(description="this parameter's value in each preset")


class ParamsCatalog(BaseModel):
    presets: list[str]
    params: list[ParamInfo]

    @classmethod
    def build(cls) -> ParamsCatalog:
        preset_values = {name: preset.to_dict() for name, preset in PRESETS.items()}
        params = [
            ParamInfo(
                name=spec.name,
                type=spec.kind.__name__,  # type: ignore[arg-type]
                description=spec.description,
                unit=spec.unit,
                minimum=spec.minimum,
                maximum=spec.maximum,
                choices=list(spec.choices) if spec.choices is not None else None,
                range=spec.range_text(),
                presets={name: values[spec.name] for name, values in preset_values.items()},
            )
            for spec in PARAM_SPECS.values()
        ]
        return cls(presets=list(PRESETS), params=params)


# Videos -------------------------------------------------------------------------------


class SamplePublic(BaseModel):
    name: str
    video_id: str = Field(description="'sample:<name>'; usable wherever a video id is")
    frames: int
    width: int
    height: int
    fps: float
    has_ground_truth: bool

    @classmethod
    def of(cls, entry: VideoEntry) -> SamplePublic:
        return cls(
            name=entry.name,
            video_id=entry.video_id,
            frames=entry.frames,
            width=entry.width,
            height=entry.height,
            fps=entry.fps,
            has_ground_truth=entry.has_ground_truth,
        )


class VideoPublic(BaseModel):
    video_id: str
    name: str = Field(description="the uploaded file's name (a label only) or the sample's name")
    frames: int = Field(description="decoded frame count")
    width: int
    height: int
    fps: float
    sample: bool = False
    size_bytes: int
    created_at: str | None = None

    @classmethod
    def of(cls, entry: VideoEntry) -> VideoPublic:
        return cls(
            video_id=entry.video_id,
            name=entry.name,
            frames=entry.frames,
            width=entry.width,
            height=entry.height,
            fps=entry.fps,
            sample=entry.sample,
            size_bytes=entry.size_bytes,
            created_at=entry.created_at,
        )


# Jobs ---------------------------------------------------------------------------------


class JobCreate(BaseModel):
    """Start tracking a video (`video_id`) or a sample (`sample`): exactly one of them."""

    model_config = ConfigDict(extra="forbid")

    video_id: str | None = Field(
        default=None, description="an uploaded video's id, or 'sample:<name>'"
    )
    sample: str | None = Field(default=None, description="a sample's name, see GET /api/samples")
    params: dict[str, Any] = Field(
        default_factory=dict, description="parameter overrides, see GET /api/params"
    )
    preset: str = Field(default="default", description="the preset that `params` override")
    init: list[float] | None = Field(
        default=None,
        min_length=4,
        max_length=4,
        description="[x, y, w, h]: track this window from frame 0 "
        "(single target); without it moving objects are "
        "detected and all tracked",
    )
    pace_fps: float = Field(
        default=0.0,
        ge=0,
        le=1000,
        description="hold the job to this many frames per second (0 = as fast as possible)",
    )
    loop: bool = Field(default=False, description="rerun the clip until the job is cancelled")
    start_frame: int = Field(
        default=0,
        ge=0,
        description="skip to this frame (0-based) and track from it; `init` is then "
        "the box on that frame. Results keep the video's frame numbers",
    )

    @model_validator(mode="after")
    def _one_source(self) -> JobCreate:
        if (self.video_id is None) == (self.sample is None):
            raise ValueError("give exactly one of 'video_id' and 'sample'")
        return self


class JobPublic(BaseModel):
    job_id: str
    status: JobStatus
    progress: float = Field(description="frames_done / frames_total, 0..1")
    frames_done: int
    frames_total: int
    fps: float = Field(description="frames per second: live while running, the run's rate after")
    error: str | None
    created_at: str
    started_at: str | None
    finished_at: str | None
    video_id: str
    video_name: str
    sample: str | None
    preset: str
    params: dict[str, Any] = Field(description="the parameters in force now (or at the end)")
    init: list[float] | None
    start_frame: int = Field(description="the clip's frame (0-based) tracking started from")
    pace_fps: float
    loop: bool
    paused: bool
    passes: int = Field(description="completed passes over the clip (more than 1 only with loop)")
    has_results: bool
    results_complete: bool | None
    has_detections: bool = Field(description="whether the job was created with a detections file")
    detections_name: str | None = Field(description="that file's name as uploaded (a label only)")

    @classmethod
    def of(cls, job: Job) -> JobPublic:
        return cls(
            job_id=job.job_id,
            status=job.status,
            progress=round(job.progress, 4),
            frames_done=job.frames_done,
            frames_total=job.frames_total,
            fps=job.fps,
            error=job.error,
            created_at=job.created_at,
            started_at=job.started_at,
            finished_at=job.finished_at,
            video_id=job.video_id,
            video_name=job.video_name,
            sample=job.sample,
            preset=job.preset,
            params=job.params,
            init=job.init,
            start_frame=job.start_frame,
            pace_fps=job.pace_fps,
            loop=job.loop,
            paused=job.paused,
            passes=job.passes,
            has_results=job.has_results,
            results_complete=job.results_complete,
            has_detections=job.has_detections,
            detections_name=job.detections_name,
        )


class ParamsUpdated(BaseModel):
    job_id: str
    params: dict[str, Any] = Field(
        description="the full parameter set the job uses from its next frame"
    )
    applies_from: Literal["next frame"] = "next frame"


class PacePatch(BaseModel):
    model_config = ConfigDict(extra="forbid")

    pace_fps: float = Field(ge=0, le=1000, description="frames per second; 0 = as fast as possible")


# Results (documented shape of the core's results document; served as stored) -------------


class TrackBox(BaseModel):
    id: int
    box: list[float] = Field(
        min_length=4, max_length=4, description="[x, y, w, h] in pixels, (x, y) the top-left corner"
    )
    fitness: float
    state: Literal["tracked", "lost"] = Field(description="only 'tracked' boxes count as output")


class FrameResult(BaseModel):
    frame: int = Field(description="0-based")
    tracks: list[TrackBox]


class ParamChange(BaseModel):
    frame: int = Field(description="the first frame the change applied to")
    params: dict[str, Any]


class TrackSpan(BaseModel):
    id: int
    first_frame: int
    last_frame: int


class Timing(BaseModel):
    frames_per_second: float
    ms_per_frame: float


class ResultsVideo(BaseModel):
    name: str
    frames: int
    width: int
    height: int
    fps: float


class ResultsDocument(BaseModel):
    """The results document of SPEC (served exactly as the core wrote it)."""

    model_config = ConfigDict(extra="allow")

    video: ResultsVideo
    params: dict[str, Any]
    init: list[float] | None = None
    param_changes: list[ParamChange]
    frames: list[FrameResult]
    tracks: list[TrackSpan]
    timing: Timing
    frames_done: int | None = None
    complete: bool = Field(
        True, description="false when the run stopped early (cancelled, failed, stopped)"
    )
    stopped_reason: str | None = None
    passes: int | None = Field(None, description="completed passes, for looping jobs")
    in_progress: bool | None = Field(
        None, description="true for the results so far of a running job"
    )


class ViewerPublic(BaseModel):
    enabled: bool
    port: int | None = None
    url: str | None = None


class StreamCreate(BaseModel):
    """Start tracking a live stream (POST /api/streams)."""

    model_config = ConfigDict(extra="forbid")

    url: str = Field(
        min_length=1,
        max_length=2048,
        description="rtsp://, rtsps://, http(s):// (MJPEG, multipart/x-mixed-replace, or an HLS "
        ".m3u8 playlist), file:///path or device:N; allowed only as `psotrack serve "
        "--allow-stream-hosts` says (for HLS, every playlist and segment host too)",
        examples=[
            "rtsp://camera.local:8554/live",
            "http://10.0.0.20/video.mjpg",
            "https://cam.example.com/live/index.m3u8",
            "device:0",
        ],
    )
    name: str | None = Field(default=None, max_length=200, description="a label for the job")
    params: dict[str, Any] = Field(
        default_factory=dict, description="parameter overrides, see GET /api/params"
    )
    preset: str = Field(default="default", description="the preset that `params` override")
    init: list[float] | None = Field(
        default=None,
        min_length=4,
        max_length=4,
        description="[x, y, w, h]: track this window from the first frame (single target)",
    )
