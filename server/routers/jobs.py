"""Tracking jobs: start, list, inspect, retune, pause/step, cancel, fetch results."""

from __future__ import annotations

import contextlib
import uuid
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Body, Query, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, PlainTextResponse
from pydantic import ValidationError
from python_multipart.multipart import parse_options_header
from starlette.concurrency import run_in_threadpool

from core.detection_file import parse_detections
from core.params import make_params
from core.results import ResultsDocument as ResultsDocumentValue
from core.results import results_to_mot

from ..deps import LibraryDep, RunnerDep, SettingsDep
from ..errors import InvalidRequestError
from ..jobs import DetectionsFile, JobRunner, check_detections
from ..library import Library
from ..models import ErrorBody, JobCreate, JobPublic, PacePatch, ParamsUpdated, ResultsDocument
from ..uploads import display_name, receive_form

router = APIRouter(prefix="/jobs", tags=["jobs"])

_Responses = dict[int | str, dict[str, Any]]
_404: _Responses = {404: {"model": ErrorBody}}
_404_409: _Responses = {404: {"model": ErrorBody}, 409: {"model": ErrorBody}}
_ALL: _Responses = {**_404_409, 422: {"model": ErrorBody}}

JOB_FIELD = "job"
DETECTIONS_FIELD = "detections"
_CREATE_BODY = {
    "requestBody": {
        "required": True,
        "content": {
            "application/json": {"schema": JobCreate.model_json_schema()},
            "multipart/form-data": {
                "schema": {
                    "type": "object",
                    "required": [JOB_FIELD],
                    "properties": {
                        JOB_FIELD: {
                            "type": "string",
                            "description": "the job as a JSON object, the same "
                            "as the application/json body",
                        },
                        DETECTIONS_FIELD: {
                            "type": "string",
                            "format": "binary",
                            "description": "an outside detector's boxes, a MOTChallenge det.txt "
                            "(frame,id,x,y,w,h[,conf[,x,y,z]] per line, frames from 1)",
                        },
                    },
                }
            },
        },
    }
}


@router.post(
    "", status_code=201, openapi_extra=_CREATE_BODY, responses={**_ALL, 413: {"model": ErrorBody}}
)
async def create_job(
    request: Request, library: LibraryDep, runner: RunnerDep, settings: SettingsDep
) -> JobPublic:
    """Queue a job on an uploaded video or a sample: a JSON body, or multipart/form-data with
    that JSON as field `job` and a MOTChallenge det.txt as field `detections` (boxes from an
    outside detector, for births; stored with the job). 404 for an unknown video or sample,
    422 for a parameter out of range (the message names it and its range), a window outside
    the frame, or a malformed detections file (the message names the line); 413 for a
    detections file over the limit."""
    content_type, _ = parse_options_header(request.headers.get("content-type", ""))
    if content_type != b"multipart/form-data":
        if (
            content_type
            and content_type != b"application/json"
            and not content_type.endswith(b"+json")
        ):
            raise InvalidRequestError(
                "expected a JSON body (application/json), or multipart/form-data with the job's "
                f"JSON as field '{JOB_FIELD}', got content type "
                f"{content_type.decode('latin-1')!r}"
            )
        body = _job_body(await request.body())
        return await run_in_threadpool(_submit, body, library, runner, None)
    part = settings.detections_dir / f".{uuid.uuid4().hex}.part"
    try:
        form = await receive_form(
            request, part, max_bytes=settings.max_detections_bytes, field=DETECTIONS_FIELD
        )
        if JOB_FIELD not in form.fields:
            raise InvalidRequestError(
                f"the multipart body has no '{JOB_FIELD}' field (the job as a "
                'JSON object, e.g. {"sample": "three_movers"})'
            )
        body = _job_body(form.fields[JOB_FIELD].encode("utf-8"), prefix=JOB_FIELD)
        detections = None
        if form.file is not None:
            name = (
                display_name(form.file.client_name) if form.file.client_name else DETECTIONS_FIELD
            )
            detections = DetectionsFile(part, name)
        return await run_in_threadpool(_submit, body, library, runner, detections)
    finally:
        with contextlib.suppress(FileNotFoundError):
            part.unlink()


def _job_body(raw: bytes, *, prefix: str = "body") -> JobCreate:
    """The JobCreate in `raw` JSON; errors as FastAPI states a body's (422, naming the field)."""
    try:
        return JobCreate.model_validate_json(raw)
    except ValidationError as error:
        raise RequestValidationError(
            [{**item, "loc": (prefix, *item["loc"])} for item in error.errors(include_url=False)]
        ) from None


def _submit(
    body: JobCreate, library: Library, runner: JobRunner, detections: DetectionsFile | None
) -> JobPublic:
    entry = (
        library.get(body.video_id)
        if body.video_id is not None
        else library.sample(body.sample or "")
    )
    params = make_params(body.params, preset=body.preset)
    init = tuple(body.init) if body.init is not None else None
    if detections is not None and init is None:
        try:
            text = detections.path.read_bytes().decode("utf-8")
        except UnicodeDecodeError as error:
            raise InvalidRequestError(
                f"detections {detections.name}: not a UTF-8 text file "
                f"(byte {error.start}); expected a MOTChallenge det.txt"
            ) from None
        try:
            table = parse_detections(text, source=detections.name)
        except ValueError as error:
            raise InvalidRequestError(f"detections {error}") from None
        check_detections(table, entry, detections.name)
    return JobPublic.of(
        runner.submit(
            entry,
            params,
            preset=body.preset,
            init_xywh=init,  # type: ignore[arg-type]
            pace_fps=body.pace_fps,
            loop=body.loop,
            start_frame=body.start_frame,
            detections=detections,
        )
    )


@router.get("")
def list_jobs(
    runner: RunnerDep,
    status: Annotated[
        Literal["queued", "running", "done", "failed", "cancelled"] | None, Query()
    ] = None,
) -> list[JobPublic]:
    """Every job, newest first; `?status=` filters."""
    return [JobPublic.of(job) for job in runner.list_jobs(status)]


@router.get("/{job_id}", responses=_404)
def get_job(job_id: str, runner: RunnerDep) -> JobPublic:
    return JobPublic.of(runner.get(job_id))


@router.delete("/{job_id}", responses=_404_409)
def cancel_job(job_id: str, runner: RunnerDep) -> JobPublic:
    """Cancel a queued or running job (409 once it has ended). Answers once the job has
    stopped; its partial results stay available with `complete: false` (a stream's: its
    last window)."""
    return JobPublic.of(runner.cancel(job_id))


@router.patch("/{job_id}/params", responses=_ALL)
def retune_job(
    job_id: str,
    runner: RunnerDep,
    changes: Annotated[dict[str, Any], Body(examples=[{"particles": 40, "inertia": 0.6}])],
) -> ParamsUpdated:
    """Retune a queued or running job from its next frame on: a JSON object of parameter
    changes (or `{"params": {...}}`). All or nothing: one bad value refuses the lot (422)."""
    if set(changes) == {"params"} and isinstance(changes["params"], dict):
        changes = changes["params"]
    if not changes:
        raise InvalidRequestError('no parameter changes given; send e.g. {"particles": 40}')
    params = runner.post_params(job_id, changes)
    return ParamsUpdated(job_id=job_id, params=params.to_dict())


@router.post("/{job_id}/pause", responses=_404_409)
def pause_job(job_id: str, runner: RunnerDep) -> JobPublic:
    """Hold a running job after its current frame (409 unless running)."""
    return JobPublic.of(runner.pause(job_id))


@router.post("/{job_id}/resume", responses=_404_409)
def resume_job(job_id: str, runner: RunnerDep) -> JobPublic:
    return JobPublic.of(runner.resume(job_id))


@router.post("/{job_id}/step", responses=_404_409)
def step_job(job_id: str, runner: RunnerDep) -> JobPublic:
    """Let exactly one more frame through (pausing the job if it was not paused); answers
    once that frame is tracked."""
    return JobPublic.of(runner.step(job_id))


@router.put("/{job_id}/pace", responses=_ALL)
def pace_job(job_id: str, body: PacePatch, runner: RunnerDep) -> JobPublic:
    """Hold a queued or running job to `pace_fps` frames per second (0 = as fast as possible)."""
    return JobPublic.of(runner.set_pace(job_id, body.pace_fps))


@router.get("/{job_id}/results", responses={200: {"model": ResultsDocument}, **_404_409})
def job_results(
    job_id: str,
    runner: RunnerDep,
    since: Annotated[int | None, Query(ge=0, description="only frames from this one on")] = None,
    corrected_by: Annotated[
        str | None,
        Query(
            description="a correction job (started from a frame with a corrected box): merge its "
            "track 1 in place of `track_id` from its start frame on"
        ),
    ] = None,
    track_id: Annotated[
        int | None, Query(ge=1, description="with corrected_by: the track it corrects")
    ] = None,
) -> JSONResponse:
    """The results document (SPEC). A running job gives its results so far (`complete: false`,
    `in_progress: true`; a looping one its latest complete pass); cancelled and failed jobs
    their partial results with `complete: false`. 409 while queued or before the first frame.
    `?since=N`: only the frames numbered N or later (for clients that follow a job). A live
    stream's results are its rolling window (`window`, `gaps`, `stream`, `next_since`).
    `?corrected_by=JOB&track_id=T`: these results with track T replaced, from the correction
    job's start frame on, by that job's track 1 (the one correction merge, listed in
    `corrections`); 422 naming what does not fit."""
    if corrected_by is None:
        return JSONResponse(runner.results(job_id, since))
    doc = _corrected(job_id, runner.results(job_id), runner, corrected_by, track_id)
    if since is not None:
        doc = {**doc, "frames": [f for f in doc["frames"] if f["frame"] >= since], "since": since}
    return JSONResponse(doc)


def _corrected(
    job_id: str, doc: dict[str, Any], runner: JobRunner, correction_id: str, track_id: int | None
) -> dict[str, Any]:
    """Job `job_id`'s results `doc` merged with the correction job `correction_id` for
    `track_id`; 404 for an unknown correction job, 409 while it has no results, 422 if unfit."""
    if track_id is None:
        raise InvalidRequestError("corrected_by needs track_id: the track it corrects")
    correction = runner.get(correction_id)
    if correction.video_id != runner.get(job_id).video_id:
        raise InvalidRequestError(
            f"job {correction_id} tracked another video than job {job_id}: not a correction of it"
        )
    fresh = runner.results(correction_id)
    return (
        ResultsDocumentValue.from_dict(doc)
        .with_correction(
            ResultsDocumentValue.from_dict(fresh),
            track_id=track_id,
            from_frame=correction.start_frame,
        )
        .to_dict()
    )


@router.get("/{job_id}/results.mot", response_class=PlainTextResponse, responses=_404_409)
def job_results_mot(job_id: str, runner: RunnerDep) -> PlainTextResponse:
    """MOTChallenge text: `frame,id,x,y,w,h,conf,-1,-1,-1` per tracked box, frames from 1."""
    return PlainTextResponse(
        results_to_mot(runner.results(job_id)),
        headers={"Content-Disposition": f'inline; filename="{job_id}.mot.txt"'},
    )
