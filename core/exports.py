"""The results document (SPEC) in the formats annotation tools read.

Pure functions of the document (and, for YOLO, of frames already decoded); nothing here
does I/O. Only `tracked` boxes count as output (SPEC): a lost box is dropped (MOT, COCO,
YOLO) or written with `outside="1"` (CVAT, whose tracks carry a box on every frame they span).
The clip's name is the document's `video.name` (an upload's file name as the client sent it).

* `to_mot`: MOTChallenge text, `frame,id,x,y,w,h,conf,-1,-1,-1`, frames and x, y from 1,
  conf 1 on every row (core.results.MOT_CONFIDENCE).
* `to_cvat_xml`: CVAT for video 1.1 (`<track>` of `<box>` per frame, `outside="1"` where the
  track is lost or absent, and on the frame after its last one, as CVAT writes it).
* `to_coco`: a COCO detection dict with CocoVID/TAO video fields: `videos`, `video_id` and
  `frame_id` on images, `instance_id` and `track_id` on annotations, a `tracks` list;
  `score` = fitness.
* `to_yolo_zip`: an Ultralytics dataset: `labels/` of `class cx cy w h` normalised to the
  image size, `ids/` giving each label line's track id, `mot.txt`, `data.yaml`, and
  `images/` of JPEG frames when frames are given.
* `merge_correction`: a document whose track `track_id` is taken from another (re-tracked)
  document from frame `from_frame` on.
"""

from __future__ import annotations

import io
import json
import zipfile
from collections.abc import Iterable, Mapping
from typing import Any, Literal
from xml.etree import ElementTree as ET

import cv2
import numpy as np

from .results import ResultsDocument, results_to_mot
from .results import track_spans as track_spans  # the document's `tracks`, for callers here

ExportFormat = Literal["mot", "cvat", "coco", "yolo"]
EXPORT_FORMATS: tuple[ExportFormat, ...] = ("mot", "cvat", "coco", "yolo")

DEFAULT_LABEL = "object"
_ZIP_DATE = (2000, 1, 1, 0, 0, 0)  # fixed, so that the same document gives the same bytes
JPEG_QUALITY = 90  # the YOLO export's frames

Doc = Mapping[str, Any]


def to_mot(doc: Doc) -> str:
    """MOTChallenge lines `frame,id,x,y,w,h,conf,-1,-1,-1` (tracked boxes; frames and x, y
    from 1; conf 1)."""
    return results_to_mot(dict(doc))


def frame_name(frame: int) -> str:
    """The image name of frame `frame` (0-based) in the COCO and YOLO exports."""
    return f"frame_{frame:06d}"


def _frame_count(doc: Doc) -> int:
    """Frames of the clip: the video's count, or past the last frame in the document."""
    last = max((int(f["frame"]) for f in doc["frames"]), default=-1)
    return max(int(doc.get("video", {}).get("frames") or 0), last + 1)


def _track_boxes(doc: Doc) -> dict[int, dict[int, dict[str, Any]]]:
    """track id -> frame -> that track's entry in the frame (tracked or lost)."""
    boxes: dict[int, dict[int, dict[str, Any]]] = {}
    for frame in doc["frames"]:
        for track in frame["tracks"]:
            boxes.setdefault(int(track["id"]), {})[int(frame["frame"])] = track
    return boxes


def to_cvat_xml(doc: Doc, *, label: str = DEFAULT_LABEL) -> str:
    """CVAT for video 1.1 XML: one `<track>` per track id, one `<box>` per frame from its
    first to its last frame plus the next. `outside="1"` on frames where it is lost (the
    box given is where it was searched for) or absent (the last box seen), and after its
    last frame. Corners `xtl ytl xbr ybr` in pixels, 2 decimals; every box is a keyframe."""
    total = _frame_count(doc)
    video = doc.get("video", {})
    root = ET.Element("annotations")
    ET.SubElement(root, "version").text = "1.1"
    task = ET.SubElement(ET.SubElement(root, "meta"), "task")
    frames = [int(f["frame"]) for f in doc["frames"]]
    for key, value in (
        ("name", str(video.get("name", "psotrack"))),
        ("size", str(total)),
        ("mode", "interpolation"),
        ("overlap", "0"),
        ("start_frame", str(min(frames, default=0))),
        ("stop_frame", str(max(frames, default=0))),
    ):
        ET.SubElement(task, key).text = value
    label_node = ET.SubElement(ET.SubElement(task, "labels"), "label")
    ET.SubElement(label_node, "name").text = label
    ET.SubElement(label_node, "type").text = "rectangle"
    ET.SubElement(label_node, "attributes")
    size = ET.SubElement(task, "original_size")
    ET.SubElement(size, "width").text = str(video.get("width", 0))
    ET.SubElement(size, "height").text = str(video.get("height", 0))

    for track_id, by_frame in sorted(_track_boxes(doc).items()):
        node = ET.SubElement(root, "track", id=str(track_id), label=label, source="auto")
        first, last = min(by_frame), max(by_frame)
        box: list[float] = list(by_frame[first]["box"])
        for index in range(first, min(last + 1, total - 1) + 1):
            entry = by_frame.get(index)
            if entry is not None:
                box = list(entry["box"])
            outside = entry is None or entry["state"] != "tracked"
            x, y, w, h = box
            ET.SubElement(
                node,
                "box",
                frame=str(index),
                keyframe="1",
                outside="1" if outside else "0",
                occluded="0",
                xtl=f"{x:.2f}",
                ytl=f"{y:.2f}",
                xbr=f"{x + w:.2f}",
                ybr=f"{y + h:.2f}",
                z_order="0",
            )
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def to_coco(doc: Doc, *, label: str = DEFAULT_LABEL) -> dict[str, Any]:
    """COCO detection dict with the video fields of CocoVID and TAO: one video (id 1, the
    clip's name), an image per frame in the document (id = frame + 1, `frame_id` and `frame`
    the 0-based index, `video_id` 1), an annotation per tracked box (`bbox` [x, y, w, h] in
    pixels, `score` the fitness, `instance_id` = `track_id` = the track id, also under
    `attributes`), a `tracks` entry per track, one category (id 1)."""
    video = doc.get("video", {})
    name = str(video.get("name") or "clip")
    width, height = int(video.get("width", 0)), int(video.get("height", 0))
    images: list[dict[str, Any]] = []
    annotations: list[dict[str, Any]] = []
    for frame in doc["frames"]:
        index = int(frame["frame"])
        images.append(
            {
                "id": index + 1,
                "file_name": frame_name(index) + ".jpg",
                "width": width,
                "height": height,
                "video_id": 1,
                "frame_id": index,
                "frame": index,
            }
        )
        for track in frame["tracks"]:
            if track["state"] != "tracked":
                continue
            x, y, w, h = (round(float(v), 2) for v in track["box"])
            track_id = int(track["id"])
            annotations.append(
                {
                    "id": len(annotations) + 1,
                    "image_id": index + 1,
                    "video_id": 1,
                    "category_id": 1,
                    "instance_id": track_id,
                    "track_id": track_id,
                    "bbox": [x, y, w, h],
                    "area": round(w * h, 2),
                    "iscrowd": 0,
                    "segmentation": [],
                    "score": round(float(track["fitness"]), 4),
                    "attributes": {"track_id": track_id, "occluded": False, "keyframe": True},
                }
            )
    track_ids = sorted({int(a["track_id"]) for a in annotations})
    return {
        "info": {
            "description": f"psotrack results for {name}",
            "video_name": name,
            "video": dict(video),
            "fps": video.get("fps"),
        },
        "licenses": [],
        "categories": [{"id": 1, "name": label, "supercategory": ""}],
        "videos": [
            {
                "id": 1,
                "name": name,
                "width": width,
                "height": height,
                "fps": video.get("fps"),
                "frames": _frame_count(doc),
            }
        ],
        "images": images,
        "annotations": annotations,
        "tracks": [{"id": tid, "category_id": 1, "video_id": 1} for tid in track_ids],
    }


def yolo_rows(doc: Doc, frame: Mapping[str, Any], *, class_id: int = 0) -> list[tuple[str, int]]:
    """(Ultralytics line `class cx cy w h`, track id) for a frame's tracked boxes, each box
    clipped to the image and normalised by its width and height (6 decimals)."""
    video = doc.get("video", {})
    width, height = float(video.get("width") or 0), float(video.get("height") or 0)
    if width <= 0 or height <= 0:
        raise ValueError(
            f"YOLO export needs the video's width and height > 0, got {width}x{height}"
        )
    rows = []
    for track in frame["tracks"]:
        if track["state"] != "tracked":
            continue
        x, y, w, h = (float(v) for v in track["box"])
        x1, y1 = min(max(x, 0.0), width), min(max(y, 0.0), height)
        x2, y2 = min(max(x + w, 0.0), width), min(max(y + h, 0.0), height)
        if x2 - x1 <= 0 or y2 - y1 <= 0:
            continue  # entirely outside the image (a document from before min_visible_px)
        cx, cy = (x1 + x2) / 2 / width, (y1 + y2) / 2 / height
        rows.append(
            (
                f"{class_id} {cx:.6f} {cy:.6f} {(x2 - x1) / width:.6f} {(y2 - y1) / height:.6f}",
                int(track["id"]),
            )
        )
    return rows


def yolo_lines(doc: Doc, frame: Mapping[str, Any], *, class_id: int = 0) -> list[str]:
    """Ultralytics lines `class cx cy w h` (5 columns, normalised) for a frame's tracked boxes."""
    return [line for line, _ in yolo_rows(doc, frame, class_id=class_id)]


def _data_yaml(doc: Doc, label: str, *, with_images: bool) -> str:
    video = doc.get("video", {})
    images = (
        "images/: the frames as JPEG"
        if with_images
        else "images/ left out (images=false): decode the clip into images/frame_NNNNNN.jpg, "
        "frame 0 first, e.g. ffmpeg -i CLIP -start_number 0 -q:v 2 images/frame_%06d.jpg"
    )
    return (
        f"# psotrack results for {json.dumps(str(video.get('name', '')))} "
        f"({video.get('width')}x{video.get('height')}, {video.get('fps')} fps)\n"
        f"# labels/frame_NNNNNN.txt: class cx cy w h, normalised to the image size\n"
        f"# ids/frame_NNNNNN.txt: the track id of each label line, line for line; "
        f"mot.txt: the tracks as MOTChallenge text\n"
        f"# {images}\n"
        f"path:  # empty: the folder holding this file\n"
        f"train: images\nval: images\n"
        f"names:\n  0: {json.dumps(label)}\n"
    )


def to_yolo_zip(
    doc: Doc,
    *,
    label: str = DEFAULT_LABEL,
    images: Iterable[tuple[int, np.ndarray]] | None = None,
    jpeg_quality: int = JPEG_QUALITY,
) -> bytes:
    """An Ultralytics detection dataset as a zip: `data.yaml` (`path`, `train`, `val`,
    `names`), `labels/frame_NNNNNN.txt` with 5-column lines (one file per frame in the
    document, empty when nothing is tracked there), `ids/frame_NNNNNN.txt` with the track
    id of each label line, `mot.txt` (to_mot), and, when `images` yields (0-based frame
    index, BGR frame (H, W, 3) uint8), `images/frame_NNNNNN.jpg` for the document's frames.
    Deterministic bytes."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED) as archive:

        def write(name: str, data: str | bytes, compress: int = zipfile.ZIP_DEFLATED) -> None:
            info = zipfile.ZipInfo(name, date_time=_ZIP_DATE)
            info.compress_type = compress
            archive.writestr(info, data)

        write("data.yaml", _data_yaml(doc, label, with_images=images is not None))
        for frame in doc["frames"]:
            rows = yolo_rows(doc, frame)
            stem = frame_name(int(frame["frame"]))
            write(f"labels/{stem}.txt", "".join(line + "\n" for line, _ in rows))
            write(f"ids/{stem}.txt", "".join(f"{track_id}\n" for _, track_id in rows))
        write("mot.txt", to_mot(doc))
        if images is not None:
            wanted = {int(f["frame"]) for f in doc["frames"]}
            for index, bgr in images:
                if index not in wanted:
                    continue
                ok, jpeg = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality])
                if not ok:
                    raise ValueError(f"frame {index} could not be encoded as JPEG")
                write(
                    f"images/{frame_name(index)}.jpg", jpeg.tobytes(), zipfile.ZIP_STORED
                )  # JPEG is compressed
    return buffer.getvalue()


def merge_correction(
    old: Doc, new: Doc, *, track_id: int, from_frame: int, new_track_id: int = 1
) -> dict[str, Any]:
    """`ResultsDocument.with_correction` on two documents as dicts (posted, stored)."""
    merged = ResultsDocument.from_dict(old).with_correction(
        ResultsDocument.from_dict(new),
        track_id=track_id,
        from_frame=from_frame,
        new_track_id=new_track_id,
    )
    return merged.to_dict()
