"""Uploading clips, listing every trackable clip, and reading single frames."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Request, Response

from ..deps import LibraryDep, RunnerDep
from ..errors import ConflictError
from ..executor.stream import STREAM_PREFIX
from ..models import ErrorBody, VideoPublic

router = APIRouter(prefix="/videos", tags=["videos"])

_UPLOAD_BODY = {
    "requestBody": {
        "required": True,
        "content": {
            "multipart/form-data": {
                "schema": {
                    "type": "object",
                    "required": ["file"],
                    "properties": {"file": {"type": "string", "format": "binary"}},
                }
            }
        },
    }
}


@router.post(
    "",
    status_code=201,
    openapi_extra=_UPLOAD_BODY,
    responses={
        413: {"model": ErrorBody},
        415: {"model": ErrorBody},
        422: {"model": ErrorBody},
        503: {"model": ErrorBody},
    },
)
async def upload_video(request: Request, library: LibraryDep) -> VideoPublic:
    """Upload a clip as multipart field `file`. It is streamed to disk (413 as soon as it passes
    the size limit); then, in a child process, its container's claims are checked against the
    limits before any frame is decoded (422), and it is decoded in full to count its frames
    (415 if it does not decode or its decoder crashes; 503 + Retry-After when the decode memory
    budget is in use)."""
    return VideoPublic.of(await library.receive(request))


@router.get("")
def list_videos(library: LibraryDep) -> list[VideoPublic]:
    """Uploaded clips, then the samples (`"sample": true`)."""
    return [VideoPublic.of(entry) for entry in library.all_videos()]


@router.get("/{video_id}", responses={404: {"model": ErrorBody}})
def get_video(video_id: str, library: LibraryDep) -> VideoPublic:
    return VideoPublic.of(library.get(video_id))


@router.delete(
    "/{video_id}",
    status_code=204,
    response_class=Response,
    responses={404: {"model": ErrorBody}, 409: {"model": ErrorBody}},
)
def delete_video(video_id: str, library: LibraryDep, runner: RunnerDep) -> Response:
    """Delete an uploaded video (409 for a sample or while a queued or running job uses it).
    Finished jobs on it keep their results."""
    library.get(video_id)
    users = [job.job_id for job in runner.active_jobs() if job.video_id == video_id]
    if users:
        raise ConflictError(
            f"video {video_id} is in use by job(s) {', '.join(users)}; cancel them first"
        )
    library.delete(video_id)
    return Response(status_code=204)


@router.get(
    "/{video_id}/frames/{index}",
    response_class=Response,
    responses={
        200: {"content": {"image/jpeg": {}}},
        404: {"model": ErrorBody},
        502: {"model": ErrorBody},
        503: {"model": ErrorBody},
    },
)
def get_frame(
    video_id: str,
    index: int,
    library: LibraryDep,
    runner: RunnerDep,
    quality: Annotated[int, Query(ge=10, le=100)] = 85,
) -> Response:
    """Frame `index` (0-based) as JPEG of the given quality, decoded in a child process (502 if
    it crashes; 503 + Retry-After when the decode memory budget is in use). For a running
    stream job's video (`stream:<job_id>`), one of its newest tracked frames (404 naming the
    frames kept for one that is gone or was dropped)."""
    if video_id.startswith(STREAM_PREFIX):
        return Response(
            runner.stream_frame(video_id.removeprefix(STREAM_PREFIX), index),
            media_type="image/jpeg",
            headers={"Cache-Control": "no-store"},
        )
    return Response(
        library.frame_jpeg(video_id, index, quality=quality),
        media_type="image/jpeg",
        headers={"Cache-Control": "max-age=3600"},
    )
