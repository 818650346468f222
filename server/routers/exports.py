"""Exports of a job's results for annotation tools: MOTChallenge, CVAT video XML, COCO, YOLO."""

from __future__ import annotations

import json
from typing import Annotated

from fastapi import APIRouter, Query
from fastapi.responses import Response

from core.exports import EXPORT_FORMATS, to_coco, to_cvat_xml, to_mot, to_yolo_zip

from ..deps import RunnerDep
from ..errors import InvalidRequestError
from ..models import ErrorBody

router = APIRouter(prefix="/jobs", tags=["jobs"])

# format -> (media type, file name suffix)
_MEDIA = {
    "mot": ("text/plain; charset=utf-8", "mot.txt"),
    "cvat": ("application/xml", "cvat.xml"),
    "coco": ("application/json", "coco.json"),
    "yolo": ("application/zip", "yolo.zip"),
}


@router.get("/{job_id}/export", response_class=Response,
            responses={200: {"content": {media: {} for media, _ in _MEDIA.values()}},
                       404: {"model": ErrorBody}, 409: {"model": ErrorBody}, 422: {"model": ErrorBody}})
def export_results(job_id: str, runner: RunnerDep,
                   format: Annotated[str, Query(description="mot | cvat | coco | yolo")] = "mot") -> Response:
    """The results document as a download: `mot` (MOTChallenge text), `cvat` (CVAT for video
    1.1 XML), `coco` (COCO JSON, score = fitness, track id in attributes) or `yolo` (zip of
    Ultralytics text files `class cx cy w h track_id`, normalised). A running job gives its
    results so far. 404 unknown job, 409 no results yet, 422 unknown format."""
    if format not in EXPORT_FORMATS:
        raise InvalidRequestError(f"unknown export format {format!r}; formats: {', '.join(EXPORT_FORMATS)}")
    doc = runner.results(job_id)
    if format == "mot":
        body: bytes = to_mot(doc).encode()
    elif format == "cvat":
        body = to_cvat_xml(doc).encode()
    elif format == "coco":
        body = json.dumps(to_coco(doc)).encode()
    else:
        body = to_yolo_zip(doc)
    media, suffix = _MEDIA[format]
    return Response(body, media_type=media,
                    headers={"Content-Disposition": f'attachment; filename="psotrack-{job_id[:8]}.{suffix}"'})
