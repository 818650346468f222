"""A job's annotated video: its results drawn on its clip, as an H.264 MP4 rendered on demand.

`GET /api/jobs/{id}/video` serves the file (rendering it first when it is not cached),
`POST` starts a render and answers at once, `GET .../video/progress` tells how far it is.
The drawing options (trails, ids, lost, swarm) are query parameters; each combination is
its own cached file (server/video_render.py).
"""

from __future__ import annotations

import asyncio
from typing import Annotated, Literal

from fastapi import APIRouter, Depends, Query, Request
from fastapi.responses import FileResponse, JSONResponse
from pydantic import BaseModel, Field
from starlette.concurrency import run_in_threadpool

from core.annotate import MAX_TRAIL_FRAMES, AnnotateOptions

from ..deps import LibraryDep, RunnerDep
from ..errors import ConflictError, NotFoundError
from ..executor.stream import STREAM_PREFIX
from ..jobs import JobRunner
from ..library import Library
from ..models import ErrorBody
from ..video_render import RenderInput, RenderStatus, VideoRenders, frames_covered

router = APIRouter(prefix="/jobs", tags=["video"])

WAIT_POLL_S = 0.2  # how often a waiting GET looks whether its render has ended
MEDIA_TYPE = "video/mp4"
RENDER_HEADER = "X-Psotrack-Render"  # "cached": served from the cache; "rendered": just made


def get_renders(request: Request) -> VideoRenders:
    return request.app.state.video_renders


RendersDep = Annotated[VideoRenders, Depends(get_renders)]


def annotate_options(
    trails: Annotated[
        int,
        Query(ge=0, le=MAX_TRAIL_FRAMES, description="frames of each track's path (0: none)"),
    ] = 40,
    ids: Annotated[bool, Query(description="label each box with its track id")] = True,
    lost: Annotated[bool, Query(description="draw lost tracks' boxes, dashed and faint")] = True,
    swarm: Annotated[
        bool,
        Query(
            description="every particle's window of the last PSO iteration, faint. The results "
            "keep no swarm traces, so this re-runs the tracker exactly as the job ran (same "
            "seed, box, parameter changes, detections): slower, about the job's own time"
        ),
    ] = False,
) -> AnnotateOptions:
    return AnnotateOptions(trail_frames=trails, ids=ids, lost=lost, swarm=swarm)


OptionsDep = Annotated[AnnotateOptions, Depends(annotate_options)]


class VideoProgress(BaseModel):
    job_id: str
    state: Literal["none", "queued", "rendering", "ready", "failed"] = Field(
        description="none: not rendered yet (POST starts it); queued: waiting for a render "
        "slot; rendering; ready: cached, GET .../video serves it; failed: see error"
    )
    frames_done: int = Field(description="frames drawn and encoded so far")
    frames_total: int = Field(description="frames the video will have (the results' frames)")
    progress: float = Field(description="frames_done / frames_total, 0..1")
    error: str | None = None
    swarm_note: str | None = Field(
        None, description="why the swarm overlay ends before the video does, if it does"
    )
    size_bytes: int | None = Field(None, description="the file's size once ready")
    url: str = Field(description="where the video is served (with these options)")


def _video_url(job_id: str, options: AnnotateOptions) -> str:
    return (
        f"/api/jobs/{job_id}/video?trails={options.trail_frames}&ids={str(options.ids).lower()}"
        f"&lost={str(options.lost).lower()}&swarm={str(options.swarm).lower()}"
    )


def _progress(
    job_id: str, options: AnnotateOptions, status: RenderStatus, runner: JobRunner
) -> VideoProgress:
    size = status.path.stat().st_size if status.path is not None else None
    frames_total = status.frames_total
    if status.state == "ready" and not frames_total:  # cached by an earlier server
        frames_total = frames_covered(runner.results(job_id))
    return VideoProgress(
        job_id=job_id,
        state=status.state,
        frames_done=frames_total if status.state == "ready" else status.frames_done,
        frames_total=frames_total,
        progress=round(status.progress, 4),
        error=status.error,
        swarm_note=status.swarm_note,
        size_bytes=size,
        url=_video_url(job_id, options),
    )


def _check_ended(runner: JobRunner, job_id: str) -> None:
    """404 for an unknown job; 409 while it is queued or running (its results still grow)."""
    job = runner.get(job_id)
    if job.status in ("queued", "running"):
        where = f" (frame {job.frames_done} of {job.frames_total})" if job.frames_total else ""
        raise ConflictError(
            f"job {job_id} is {job.status}{where}: its annotated video can be rendered once "
            "the job has ended"
        )


def _render_input(runner: JobRunner, library: Library, job_id: str) -> RenderInput:
    """The job's clip, results and detections; 409 when it has no results or its clip is gone."""
    job = runner.get(job_id)
    if job.video_id.startswith(STREAM_PREFIX):
        raise ConflictError(
            f"job {job_id} tracked a live stream, which is not recorded: there is no clip to "
            "draw its results on (its results and exports are available)"
        )
    doc = runner.results(job_id)  # 409 for a job that ended without results
    if not doc.get("frames"):
        raise ConflictError(f"job {job_id} has no tracked frames to draw")
    try:
        entry = library.get(job.video_id)
    except NotFoundError as error:
        raise ConflictError(f"the job's video is gone ({error})") from None
    if not entry.path.is_file():
        raise ConflictError(f"the job's video {entry.name} is no longer on the server")
    detections = runner.detections_of(job_id)
    text = None
    if detections is not None:
        try:
            text = detections.path.read_text(encoding="utf-8")
        except OSError as error:
            raise ConflictError(
                f"cannot read the job's detections {detections.name}: {error.strerror or error}"
            ) from None
    return RenderInput(
        entry.path,
        entry.name,
        entry.width,
        entry.height,
        doc,
        detections_text=text,
        detections_name=None if detections is None else detections.name,
    )


def _start(
    runner: JobRunner,
    library: Library,
    renders: VideoRenders,
    job_id: str,
    options: AnnotateOptions,
) -> RenderStatus:
    _check_ended(runner, job_id)
    status = renders.status(job_id, options)
    if status.state in ("ready", "queued", "rendering"):
        return status
    return renders.start(job_id, options, _render_input(runner, library, job_id))


_ERRORS: dict[int | str, dict[str, object]] = {
    404: {"model": ErrorBody},
    409: {"model": ErrorBody},
    422: {"model": ErrorBody},
}


@router.get(
    "/{job_id}/video",
    response_class=FileResponse,
    responses={
        200: {"content": {MEDIA_TYPE: {}}, "description": "the whole MP4"},
        206: {"content": {MEDIA_TYPE: {}}, "description": "the byte range asked for (Range)"},
        **_ERRORS,
    },
)
async def job_video(
    job_id: str,
    options: OptionsDep,
    runner: RunnerDep,
    library: LibraryDep,
    renders: RendersDep,
) -> FileResponse:
    """The job's annotated video: its clip with the results drawn on it (boxes in each
    track's colour, ids, trails, lost tracks dashed, optionally the swarm), H.264 in MP4
    (yuv420p, index first) at the clip's frame rate, the results' frames first to last.
    Rendered on first request and cached per job and options, so this request waits for
    the render (use POST and `.../video/progress` to follow it instead); later requests are
    served from the cache (header `X-Psotrack-Render: cached`). Supports `Range` (206), so a
    `<video>` element can seek. 404 unknown job; 409 while the job is queued or running, when
    it has no results, or when its video is gone or the render failed (the detail says why)."""
    status = await run_in_threadpool(_start, runner, library, renders, job_id, options)
    made = "cached"
    while status.state in ("queued", "rendering"):
        made = "rendered"
        await asyncio.sleep(WAIT_POLL_S)
        status = renders.status(job_id, options)
    if status.state != "ready" or status.path is None:
        raise ConflictError(
            f"the annotated video of job {job_id} could not be made: {status.error}"
        )
    return FileResponse(
        status.path,
        media_type=MEDIA_TYPE,
        filename=f"psotrack-{job_id[:8]}.mp4",
        content_disposition_type="inline",
        headers={RENDER_HEADER: made},
    )


@router.post(
    "/{job_id}/video", status_code=202, responses={200: {"model": VideoProgress}, **_ERRORS}
)
async def start_job_video(
    job_id: str,
    options: OptionsDep,
    runner: RunnerDep,
    library: LibraryDep,
    renders: RendersDep,
) -> JSONResponse:
    """Start rendering the job's annotated video with these options and answer at once:
    202 with its progress while it renders (or queues), 200 when it is already cached. A
    failed render is tried again. 404 unknown job; 409 while the job is queued or running,
    without results, or when its video is gone."""
    status = await run_in_threadpool(_start, runner, library, renders, job_id, options)
    body = await run_in_threadpool(_progress, job_id, options, status, runner)
    return JSONResponse(
        body.model_dump(),
        status_code=200 if status.state == "ready" else 202,
        headers={"Location": body.url},
    )


@router.get("/{job_id}/video/progress", responses=_ERRORS)
def job_video_progress(
    job_id: str, options: OptionsDep, runner: RunnerDep, renders: RendersDep
) -> VideoProgress:
    """How far the render of the job's annotated video with these options is: `none` (not
    started), `queued`, `rendering` (frames_done of frames_total), `ready` or `failed`
    (with the error). Starts nothing. 404 unknown job; 409 while the job is queued or running."""
    _check_ended(runner, job_id)
    return _progress(job_id, options, renders.status(job_id, options), runner)
