"""Tracking jobs: start, list, inspect, retune, pause/step, cancel, fetch results."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, Body, Query
from fastapi.responses import JSONResponse, PlainTextResponse

from core.params import make_params
from core.results import results_to_mot

from ..deps import LibraryDep, RunnerDep
from ..errors import InvalidRequestError
from ..models import ErrorBody, JobCreate, JobPublic, PacePatch, ParamsUpdated, ResultsDocument

router = APIRouter(prefix="/jobs", tags=["jobs"])

_Responses = dict[int | str, dict[str, Any]]
_404: _Responses = {404: {"model": ErrorBody}}
_404_409: _Responses = {404: {"model": ErrorBody}, 409: {"model": ErrorBody}}
_ALL: _Responses = {**_404_409, 422: {"model": ErrorBody}}


@router.post("", status_code=201, responses=_ALL)
def create_job(body: JobCreate, library: LibraryDep, runner: RunnerDep) -> JobPublic:
    """Queue a job on an uploaded video or a sample. 404 for an unknown video or sample,
    422 for a parameter out of range (the message names it and its range) or a window
    outside the frame."""
    entry = library.get(body.video_id) if body.video_id is not None else library.sample(body.sample or "")
    params = make_params(body.params, preset=body.preset)
    init = tuple(body.init) if body.init is not None else None
    return JobPublic.of(runner.submit(entry, params, preset=body.preset, init_xywh=init,  # type: ignore[arg-type]
                                      pace_fps=body.pace_fps, loop=body.loop, start_frame=body.start_frame))


@router.get("")
def list_jobs(runner: RunnerDep, status: Annotated[
        Literal["queued", "running", "done", "failed", "cancelled"] | None, Query()] = None) -> list[JobPublic]:
    """Every job, newest first; `?status=` filters."""
    return [JobPublic.of(job) for job in runner.list_jobs(status)]


@router.get("/{job_id}", responses=_404)
def get_job(job_id: str, runner: RunnerDep) -> JobPublic:
    return JobPublic.of(runner.get(job_id))


@router.delete("/{job_id}", responses=_404_409)
def cancel_job(job_id: str, runner: RunnerDep) -> JobPublic:
    """Cancel a queued or running job (409 once it has ended). Answers once the job has
    stopped; its partial results stay available with `complete: false`."""
    return JobPublic.of(runner.cancel(job_id))


@router.patch("/{job_id}/params", responses=_ALL)
def retune_job(job_id: str, runner: RunnerDep,
               changes: Annotated[dict[str, Any], Body(examples=[{"particles": 40, "inertia": 0.6}])]
               ) -> ParamsUpdated:
    """Retune a queued or running job from its next frame on: a JSON object of parameter
    changes (or `{"params": {...}}`). All or nothing: one bad value refuses the lot (422)."""
    if set(changes) == {"params"} and isinstance(changes["params"], dict):
        changes = changes["params"]
    if not changes:
        raise InvalidRequestError("no parameter changes given; send e.g. {\"particles\": 40}")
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
def job_results(job_id: str, runner: RunnerDep) -> JSONResponse:
    """The results document (SPEC). A running job gives its results so far (`complete: false`,
    `in_progress: true`; a looping one its latest complete pass); cancelled and failed jobs
    their partial results with `complete: false`. 409 while queued or before the first frame."""
    return JSONResponse(runner.results(job_id))


@router.get("/{job_id}/results.mot", response_class=PlainTextResponse, responses=_404_409)
def job_results_mot(job_id: str, runner: RunnerDep) -> PlainTextResponse:
    """MOTChallenge text: `frame,id,x,y,w,h,conf,-1,-1,-1` per tracked box, frames from 1."""
    return PlainTextResponse(results_to_mot(runner.results(job_id)),
                             headers={"Content-Disposition": f'inline; filename="{job_id}.mot.txt"'})
