"""Reviewing a job's results: exports for annotation tools (MOTChallenge, CVAT video XML,
COCO, YOLO), and a deterministic replay up to a frame, paused there, for the live viewer."""

from __future__ import annotations

import json
from typing import Annotated, Any

from fastapi import APIRouter, Query, Request
from fastapi.responses import Response
from pydantic import BaseModel, Field

from core.exports import EXPORT_FORMATS, to_coco, to_cvat_xml, to_mot, to_yolo_zip
from core.params import make_params

from ..deps import LibraryDep, RunnerDep
from ..errors import ConflictError, InvalidRequestError
from ..models import ErrorBody, JobPublic, ResultsDocument

router = APIRouter(tags=["exports"])

# format -> (media type, file name suffix)
_MEDIA = {
    "mot": ("text/plain; charset=utf-8", "mot.txt"),
    "cvat": ("application/xml", "cvat.xml"),
    "coco": ("application/json", "coco.json"),
    "yolo": ("application/zip", "yolo.zip"),
}


@router.get("/jobs/{job_id}/export", response_class=Response,
            responses={200: {"content": {media: {} for media, _ in _MEDIA.values()}},
                       404: {"model": ErrorBody}, 409: {"model": ErrorBody}, 422: {"model": ErrorBody}})
def export_results(job_id: str, runner: RunnerDep,
                   format: Annotated[str, Query(description="mot | cvat | coco | yolo")] = "mot") -> Response:
    """The results document as a download: `mot` (MOTChallenge text), `cvat` (CVAT for video
    1.1 XML), `coco` (COCO JSON, score = fitness, track id in attributes) or `yolo` (zip of
    Ultralytics text files `class cx cy w h track_id`, normalised). A running job gives its
    results so far. 404 unknown job, 409 no results yet, 422 unknown format."""
    _check_format(format)
    return _export(runner.results(job_id), format, f"psotrack-{job_id[:8]}")


@router.post("/exports", response_class=Response,
             responses={200: {"content": {media: {} for media, _ in _MEDIA.values()}}, 422: {"model": ErrorBody}})
def export_document(doc: ResultsDocument,
                    format: Annotated[str, Query(description="mot | cvat | coco | yolo")] = "mot",
                    name: Annotated[str, Query(pattern=r"^[\w.-]{1,80}$", description="file name stem")] = "psotrack"
                    ) -> Response:
    """A results document sent in the body (e.g. one merged with a correction by the web UI)
    in one of the export formats. 422 for a malformed document or an unknown format."""
    _check_format(format)
    return _export(doc.model_dump(), format, name)


def _check_format(format: str) -> None:
    if format not in EXPORT_FORMATS:
        raise InvalidRequestError(f"unknown export format {format!r}; formats: {', '.join(EXPORT_FORMATS)}")


def _export(doc: dict[str, Any], format: str, stem: str) -> Response:
    if format == "mot":
        body: bytes = to_mot(doc).encode()
    elif format == "cvat":
        body = to_cvat_xml(doc).encode()
    elif format == "coco":
        body = json.dumps(to_coco(doc)).encode()
    else:
        body = to_yolo_zip(doc)
    media, suffix = _MEDIA[format]
    return Response(body, media_type=media, headers={"Content-Disposition": f'attachment; filename="{stem}.{suffix}"'})


class ReplayCreate(BaseModel):
    frame: int = Field(ge=0, description="pause the replay once this frame (0-based) is tracked")


class ReplayPublic(BaseModel):
    job: JobPublic = Field(description="the replay job (running, then paused at `frame`)")
    replay_of: str
    frame: int
    viewer: bool = Field(description="whether the live viewer was asked to show the replay")


@router.post("/jobs/{job_id}/replay", status_code=201,
             responses={404: {"model": ErrorBody}, 409: {"model": ErrorBody}, 422: {"model": ErrorBody}})
def replay_job(job_id: str, body: ReplayCreate, request: Request, runner: RunnerDep,
               library: LibraryDep) -> ReplayPublic:
    """Rerun a job exactly (its video, seed, initial box, start frame, detections file, and
    every parameter change at the frame it applied from) as fast as possible up to `frame`, and pause there;
    the live viewer, when it runs, shows it. Resume, step or cancel it like any job.
    409 when the job has no results to replay; 422 for a frame outside its results."""
    original = runner.get(job_id)
    doc = runner.results(job_id)
    frames = [int(f["frame"]) for f in doc["frames"]]
    if not frames:
        raise ConflictError(f"job {job_id} has no tracked frames to replay")
    if not frames[0] <= body.frame <= frames[-1]:
        raise InvalidRequestError(f"frame must be in [{frames[0]}, {frames[-1]}] (the job's results), got {body.frame}")
    changes = doc["param_changes"]
    schedule = {int(c["frame"]): c["params"] for c in changes[1:]}
    init = doc.get("init")
    replay = runner.submit(library.get(original.video_id), make_params(changes[0]["params"]),
                           preset=original.preset, init_xywh=tuple(init) if init else None,
                           start_frame=int(doc.get("start_frame", 0)), pause_after=body.frame,
                           schedule=schedule, detections=runner.detections_of(job_id))
    viewer = getattr(request.app.state, "viewer", None)
    if viewer is not None:
        viewer.follow(replay.job_id)
    return ReplayPublic(job=JobPublic.of(replay), replay_of=job_id, frame=body.frame, viewer=viewer is not None)
