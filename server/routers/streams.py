"""Live streams as job sources: POST /api/streams starts a job with no end over a camera."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Depends, Request
from starlette.concurrency import run_in_threadpool

from core.params import make_params

from ..models import ErrorBody, JobPublic, StreamCreate
from ..streams.jobs import StreamJobs

router = APIRouter(prefix="/streams", tags=["streams"])


def get_streams(request: Request) -> StreamJobs:
    return request.app.state.streams


StreamsDep = Annotated[StreamJobs, Depends(get_streams)]

_RESPONSES: dict[int | str, dict[str, Any]] = {
    code: {"model": ErrorBody} for code in (403, 409, 422, 429, 502)
}


@router.post("", status_code=201, responses=_RESPONSES)
async def create_stream(body: StreamCreate, streams: StreamsDep) -> JobPublic:
    """Start a job over a live stream: it runs until cancelled (`DELETE /api/jobs/{id}`),
    follows with `GET /api/jobs/{id}/results?since=N` and `GET /api/events`, retunes with
    `PATCH .../params`, pauses and steps with `POST .../pause|step|resume` (a paused stream
    drops the frames it does not take, and counts them), shows in the viewer.

    403 when `--allow-stream-hosts` does not allow the URL's host (nothing is connected to),
    or when the stream redirects to a host it does not allow (or an HLS playlist's variant or
    segments lie on one); 422 for a malformed URL or
    parameters; 429 over `--max-streams`; 502 when the stream cannot be opened or sends no
    frame."""
    streams.check(body.url)  # before any connection: 422, 403 or 429
    params = make_params(body.params, preset=body.preset)
    init = None if body.init is None else (body.init[0], body.init[1], body.init[2], body.init[3])
    source = await run_in_threadpool(streams.open, body.url)
    job = await run_in_threadpool(
        streams.submit, source, params, name=body.name, preset=body.preset, init_xywh=init
    )
    return JobPublic.of(job)
