"""Reviewing a job's results: exports for annotation tools (MOTChallenge, CVAT video XML,
COCO, YOLO), and a deterministic replay up to a frame, paused there, for the live viewer."""

from __future__ import annotations

import json
import logging
from collections.abc import Iterable, Iterator
from typing import Annotated, Any

import numpy as np
from fastapi import APIRouter, Query, Request
from fastapi.responses import Response
from pydantic import BaseModel, Field

from core.exports import EXPORT_FORMATS, to_coco, to_cvat_xml, to_mot, to_yolo_zip
from core.frames import VideoError
from core.params import make_params

from ..deps import LibraryDep, RunnerDep
from ..errors import ConflictError, InvalidRequestError, NotFoundError
from ..executor.stream import STREAM_PREFIX
from ..library import Library, VideoEntry
from ..models import ErrorBody, JobPublic, ResultsDocument

log = logging.getLogger(__name__)
router = APIRouter(tags=["exports"])

# format -> (media type, file name suffix)
_MEDIA = {
    "mot": ("text/plain; charset=utf-8", "mot.txt"),
    "cvat": ("application/xml", "cvat.xml"),
    "coco": ("application/json", "coco.json"),
    "yolo": ("application/zip", "yolo.zip"),
}


_IMAGES = Query(
    description="yolo only: put the frames in the zip as images/frame_NNNNNN.jpg (false: labels "
    "only, for big clips; data.yaml says how to add them)"
)


@router.get(
    "/jobs/{job_id}/export",
    response_class=Response,
    responses={
        200: {"content": {media: {} for media, _ in _MEDIA.values()}},
        404: {"model": ErrorBody},
        409: {"model": ErrorBody},
        422: {"model": ErrorBody},
    },
)
def export_results(
    job_id: str,
    runner: RunnerDep,
    library: LibraryDep,
    format: Annotated[str, Query(description="mot | cvat | coco | yolo")] = "mot",
    images: Annotated[bool, _IMAGES] = True,
) -> Response:
    """The results document as a download: `mot` (MOTChallenge text, x, y from 1, conf 1),
    `cvat` (CVAT for video 1.1 XML), `coco` (COCO JSON with CocoVID/TAO video fields, score =
    fitness) or `yolo` (an Ultralytics dataset zip: 5-column labels, track ids in `ids/` and
    `mot.txt`, `data.yaml`, and the frames as JPEG unless `images=false`). A running job gives
    its results so far. 404 unknown job, 409 no results yet (or its video is gone and images
    were asked for), 422 unknown format."""
    _check_format(format)
    doc = runner.results(job_id)
    frames = None
    if format == "yolo" and images:
        try:
            entry = library.get(runner.get(job_id).video_id)
        except NotFoundError as error:
            raise ConflictError(
                f"the job's video is gone ({error}); export with images=false for the labels alone"
            ) from None
        frames = _video_frames(library, entry, doc)
    return _export(doc, format, f"psotrack-{job_id[:8]}", frames)


@router.post(
    "/exports",
    response_class=Response,
    responses={
        200: {"content": {media: {} for media, _ in _MEDIA.values()}},
        404: {"model": ErrorBody},
        409: {"model": ErrorBody},
        422: {"model": ErrorBody},
    },
)
def export_document(
    doc: ResultsDocument,
    library: LibraryDep,
    format: Annotated[str, Query(description="mot | cvat | coco | yolo")] = "mot",
    name: Annotated[
        str, Query(pattern=r"^[\w.-]{1,80}$", description="file name stem")
    ] = "psotrack",
    video_id: Annotated[
        str | None,
        Query(
            description="yolo only: the video the document tracks, "
            "whose frames go in the zip as JPEG"
        ),
    ] = None,
) -> Response:
    """A results document sent in the body (e.g. one merged with a correction by the web UI)
    in one of the export formats; a `yolo` zip holds the frames only when `video_id` names
    the video. 422 for a malformed document or an unknown format, 404 unknown video."""
    _check_format(format)
    body = doc.model_dump()
    frames = (
        _video_frames(library, library.get(video_id), body)
        if format == "yolo" and video_id
        else None
    )
    return _export(body, format, name, frames)


def _check_format(format: str) -> None:
    if format not in EXPORT_FORMATS:
        raise InvalidRequestError(
            f"unknown export format {format!r}; formats: {', '.join(EXPORT_FORMATS)}"
        )


def _video_frames(
    library: Library, entry: VideoEntry, doc: dict[str, Any]
) -> Iterator[tuple[int, np.ndarray]]:
    """The video's frames up to the document's last, (0-based index, BGR), decoded in order
    by the core's frame reader; 409 when the file cannot be opened."""
    try:
        source = library.open(entry)
    except VideoError as error:
        raise ConflictError(
            f"the video of these results cannot be read ({error}); "
            "export with images=false for the labels alone"
        ) from None
    last = max((int(f["frame"]) for f in doc["frames"]), default=-1)

    def frames() -> Iterator[tuple[int, np.ndarray]]:
        try:
            for index, frame in enumerate(source):
                if index > last:
                    break
                yield index, frame
        except VideoError as error:  # a clip that stops decoding: the frames before it are kept
            log.warning(
                "export of %s: frames after the last decoded one left out: %s", entry.name, error
            )

    return frames()


def _export(
    doc: dict[str, Any],
    format: str,
    stem: str,
    frames: Iterable[tuple[int, np.ndarray]] | None = None,
) -> Response:
    if format == "mot":
        body: bytes = to_mot(doc).encode()
    elif format == "cvat":
        body = to_cvat_xml(doc).encode()
    elif format == "coco":
        body = json.dumps(to_coco(doc)).encode()
    else:
        body = to_yolo_zip(doc, images=frames)
    media, suffix = _MEDIA[format]
    return Response(
        body,
        media_type=media,
        headers={"Content-Disposition": f'attachment; filename="{stem}.{suffix}"'},
    )


class ReplayCreate(BaseModel):
    frame: int = Field(ge=0, description="pause the replay once this frame (0-based) is tracked")


class ReplayPublic(BaseModel):
    job: JobPublic = Field(description="the replay job (running, then paused at `frame`)")
    replay_of: str
    frame: int
    viewer: bool = Field(description="whether the live viewer was asked to show the replay")


@router.post(
    "/jobs/{job_id}/replay",
    status_code=201,
    responses={404: {"model": ErrorBody}, 409: {"model": ErrorBody}, 422: {"model": ErrorBody}},
)
def replay_job(
    job_id: str, body: ReplayCreate, request: Request, runner: RunnerDep, library: LibraryDep
) -> ReplayPublic:
    """Rerun a job exactly (its video, seed, initial box, start frame, detections file, and
    every parameter change at the frame it applied from) as fast as possible up to `frame`, and
    pause there; the live viewer, when it runs, shows it. Resume, step or cancel it like any job.
    409 when the job has no results to replay; 422 for a frame outside its results."""
    original = runner.get(job_id)
    if original.video_id.startswith(STREAM_PREFIX):
        raise ConflictError(
            f"job {job_id} tracks a live stream, which is not recorded: there is nothing to "
            "replay (the viewer follows a running stream job itself)"
        )
    doc = runner.results(job_id)
    frames = [int(f["frame"]) for f in doc["frames"]]
    if not frames:
        raise ConflictError(f"job {job_id} has no tracked frames to replay")
    if not frames[0] <= body.frame <= frames[-1]:
        raise InvalidRequestError(
            f"frame must be in [{frames[0]}, {frames[-1]}] (the job's results), got {body.frame}"
        )
    changes = doc["param_changes"]
    schedule = {int(c["frame"]): c["params"] for c in changes[1:]}
    init = doc.get("init")
    replay = runner.submit(
        library.get(original.video_id),
        make_params(changes[0]["params"]),
        preset=original.preset,
        init_xywh=tuple(init) if init else None,
        start_frame=original.start_frame,
        pause_after=body.frame,
        schedule=schedule,
        detections=runner.detections_of(job_id),
    )
    viewer = getattr(request.app.state, "viewer", None)
    if viewer is not None:
        viewer.follow(replay.job_id)
    return ReplayPublic(
        job=JobPublic.of(replay), replay_of=job_id, frame=body.frame, viewer=viewer is not None
    )
