"""The results document (SPEC) in the formats annotation tools read.

Pure functions of the document; nothing here does I/O. Only `tracked` boxes count as
output (SPEC): a lost box is dropped (MOT, COCO, YOLO) or written with `outside="1"`
(CVAT, whose tracks carry a box on every frame they span).

* `to_mot`: MOTChallenge text, `frame,id,x,y,w,h,conf,-1,-1,-1`, frames from 1.
* `to_cvat_xml`: CVAT for video 1.1 (`<track>` of `<box>` per frame, `outside="1"` where the
  track is lost or absent, and on the frame after its last one, as CVAT writes it).
* `to_coco`: a COCO detection dict, `score` = fitness, the track id in `attributes`.
* `to_yolo_zip`: Ultralytics YOLO text per frame, `class cx cy w h track_id` normalised to
  the image size, zipped with a `data.yaml`.
* `merge_correction`: a document whose track `track_id` is taken from another (re-tracked)
  document from frame `from_frame` on.
"""

from __future__ import annotations

import io
import json
import zipfile
from collections.abc import Mapping, Sequence
from typing import Any, Literal
from xml.etree import ElementTree as ET

from .results import results_to_mot

ExportFormat = Literal["mot", "cvat", "coco", "yolo"]
EXPORT_FORMATS: tuple[ExportFormat, ...] = ("mot", "cvat", "coco", "yolo")

DEFAULT_LABEL = "object"
_ZIP_DATE = (2000, 1, 1, 0, 0, 0)  # fixed, so that the same document gives the same bytes

Doc = Mapping[str, Any]


def to_mot(doc: Doc) -> str:
    """MOTChallenge lines `frame,id,x,y,w,h,conf,-1,-1,-1` (frames from 1, tracked boxes)."""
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
    for key, value in (("name", str(video.get("name", "psotrack"))), ("size", str(total)),
                       ("mode", "interpolation"), ("overlap", "0"),
                       ("start_frame", str(min(frames, default=0))),
                       ("stop_frame", str(max(frames, default=0)))):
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
            ET.SubElement(node, "box", frame=str(index), keyframe="1", outside="1" if outside else "0",
                          occluded="0", xtl=f"{x:.2f}", ytl=f"{y:.2f}", xbr=f"{x + w:.2f}",
                          ybr=f"{y + h:.2f}", z_order="0")
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def to_coco(doc: Doc, *, label: str = DEFAULT_LABEL) -> dict[str, Any]:
    """COCO detection dict: an image per frame in the document (id = frame + 1, `frame` the
    0-based index), an annotation per tracked box (`bbox` [x, y, w, h] in pixels, `score`
    the fitness, `attributes.track_id`), one category (id 1)."""
    video = doc.get("video", {})
    width, height = int(video.get("width", 0)), int(video.get("height", 0))
    images: list[dict[str, Any]] = []
    annotations: list[dict[str, Any]] = []
    for frame in doc["frames"]:
        index = int(frame["frame"])
        images.append({"id": index + 1, "file_name": frame_name(index) + ".jpg", "width": width,
                       "height": height, "frame": index})
        for track in frame["tracks"]:
            if track["state"] != "tracked":
                continue
            x, y, w, h = (round(float(v), 2) for v in track["box"])
            annotations.append({
                "id": len(annotations) + 1, "image_id": index + 1, "category_id": 1,
                "bbox": [x, y, w, h], "area": round(w * h, 2), "iscrowd": 0, "segmentation": [],
                "score": round(float(track["fitness"]), 4),
                "attributes": {"track_id": int(track["id"]), "occluded": False, "keyframe": True},
            })
    return {
        "info": {"description": f"psotrack results for {video.get('name', 'a clip')}",
                 "video": dict(video), "fps": video.get("fps")},
        "licenses": [],
        "categories": [{"id": 1, "name": label, "supercategory": ""}],
        "images": images,
        "annotations": annotations,
    }


def yolo_lines(doc: Doc, frame: Mapping[str, Any], *, class_id: int = 0) -> list[str]:
    """Ultralytics lines `class cx cy w h track_id` for a frame's tracked boxes, each box
    clipped to the image and normalised by its width and height (6 decimals)."""
    video = doc.get("video", {})
    width, height = float(video.get("width") or 0), float(video.get("height") or 0)
    if width <= 0 or height <= 0:
        raise ValueError(f"YOLO export needs the video's width and height > 0, got {width}x{height}")
    lines = []
    for track in frame["tracks"]:
        if track["state"] != "tracked":
            continue
        x, y, w, h = (float(v) for v in track["box"])
        x1, y1 = min(max(x, 0.0), width), min(max(y, 0.0), height)
        x2, y2 = min(max(x + w, 0.0), width), min(max(y + h, 0.0), height)
        if x2 - x1 <= 0 or y2 - y1 <= 0:
            continue  # entirely outside the image
        cx, cy = (x1 + x2) / 2 / width, (y1 + y2) / 2 / height
        lines.append(f"{class_id} {cx:.6f} {cy:.6f} {(x2 - x1) / width:.6f} {(y2 - y1) / height:.6f} "
                     f"{int(track['id'])}")
    return lines


def to_yolo_zip(doc: Doc, *, label: str = DEFAULT_LABEL) -> bytes:
    """A zip of `labels/frame_NNNNNN.txt` (one per frame in the document, empty when nothing
    is tracked there) and `data.yaml` naming the class. Deterministic bytes."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        def write(name: str, text: str) -> None:
            info = zipfile.ZipInfo(name, date_time=_ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            archive.writestr(info, text)

        video = doc.get("video", {})
        write("data.yaml", f"# psotrack results for {json.dumps(str(video.get('name', '')))}\n"
                           f"# lines: class cx cy w h track_id, normalised to "
                           f"{video.get('width')}x{video.get('height')}\n"
                           f"path: .\nnames:\n  0: {json.dumps(label)}\n")
        for frame in doc["frames"]:
            lines = yolo_lines(doc, frame)
            write(f"labels/{frame_name(int(frame['frame']))}.txt", "\n".join(lines) + ("\n" if lines else ""))
    return buffer.getvalue()


def track_spans(frames: Sequence[Mapping[str, Any]]) -> list[dict[str, int]]:
    """The `tracks` list of a results document: each id's first and last tracked frame."""
    spans: dict[int, list[int]] = {}
    for frame in frames:
        for track in frame["tracks"]:
            if track["state"] == "tracked":
                span = spans.setdefault(int(track["id"]), [int(frame["frame"]), int(frame["frame"])])
                span[0] = min(span[0], int(frame["frame"]))
                span[1] = max(span[1], int(frame["frame"]))
    return [{"id": tid, "first_frame": a, "last_frame": b} for tid, (a, b) in sorted(spans.items())]


def merge_correction(old: Doc, new: Doc, *, track_id: int, from_frame: int,
                     new_track_id: int = 1) -> dict[str, Any]:
    """`old` with track `track_id` replaced from frame `from_frame` on by track `new_track_id`
    of `new` (a re-run seeded with a corrected box): old frames before `from_frame` as they
    were, and from it on the other tracks of `old` with `new`'s box for `track_id`.
    Returns a new document; the inputs are not changed."""
    if from_frame < 0:
        raise ValueError(f"from_frame must be >= 0, got {from_frame}")
    replacement = {int(f["frame"]): [dict(t, id=track_id) for t in f["tracks"] if int(t["id"]) == new_track_id]
                   for f in new["frames"] if int(f["frame"]) >= from_frame}
    frames: list[dict[str, Any]] = []
    for frame in old["frames"]:
        index = int(frame["frame"])
        tracks = [dict(t) for t in frame["tracks"]]
        if index >= from_frame:
            tracks = [t for t in tracks if int(t["id"]) != track_id] + replacement.pop(index, [])
        frames.append({"frame": index, "tracks": tracks})
    frames += [{"frame": index, "tracks": tracks} for index, tracks in sorted(replacement.items())]
    frames.sort(key=lambda f: f["frame"])
    merged: dict[str, Any] = {key: value for key, value in old.items() if key not in ("frames", "tracks")}
    merged["frames"] = frames
    merged["tracks"] = track_spans(frames)
    merged["corrections"] = [*old.get("corrections", []), {"track_id": track_id, "from_frame": from_frame}]
    return merged
