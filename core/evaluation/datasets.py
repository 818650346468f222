"""Readers for annotated sequences: OTB, VOT, MOTChallenge (and the project's samples), CDnet.

Every reader returns one `Sequence` whose frames are numbered from 0, whatever the
dataset's own convention (OTB rows, MOT frame numbers and CDnet file numbers start at 1).
Boxes are `[x, y, w, h]` in pixels with (x, y) the top-left corner, 0-based.

Layouts recognised by `load_sequence`:
- OTB: `img/` + `groundtruth_rect.txt` (or `groundtruth_rect.N.txt` for sequences with
  several targets: pass the file itself to pick one).
- VOT: `groundtruth.txt` of polygons (`x1,y1,...,x4,y4`) or boxes (`x,y,w,h`), one line per
  frame, with the frames in `imgs/` (VOT2013-2016 copies), `color/` (VOT2017+) or beside it.
  The single box is the polygon's axis-aligned bounding box.
- MOTChallenge: `gt/gt.txt` + `img1/` or a video file (named by `seqinfo.ini`'s `imDir`
  when present). The project's `samples/<name>/` use this layout with `video.mp4`.
- CDnet: `input/` + `groundtruth/` + `temporalROI.txt`, optional `ROI.bmp`.
"""

from __future__ import annotations

import configparser
import logging
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from ..frames import IMAGE_SUFFIXES, VIDEO_SUFFIXES, FrameSource, open_frames

log = logging.getLogger(__name__)

SequenceKind = Literal["single", "multi", "motion"]
Layout = Literal["otb", "vot", "mot", "cdnet"]

LAYOUTS_TEXT = (
    "OTB (img/ + groundtruth_rect.txt), VOT (groundtruth.txt + imgs/, color/ or frames beside it), "
    "MOTChallenge (gt/gt.txt + img1/ or a video file), "
    "CDnet (input/ + groundtruth/ + temporalROI.txt)"
)

# CDnet ground-truth labels (changedetection.net).
CDNET_STATIC = 0
CDNET_SHADOW = 50
CDNET_OUTSIDE_ROI = 85
CDNET_UNKNOWN = 170
CDNET_MOTION = 255

_SEPARATORS = re.compile(r"[,\s]+")


@dataclass(frozen=True)
class FrameTruth:
    """Ground-truth boxes of one frame.

    ids: (K,) int64 identities; boxes_xywh: (K, 4) float64; ignore: (K,) bool, True for
    boxes that are not scored (MOT conf 0 / mostly hidden, OTB rows of zeros or NaN).
    """

    ids: np.ndarray
    boxes_xywh: np.ndarray
    ignore: np.ndarray

    @staticmethod
    def empty() -> FrameTruth:
        return FrameTruth(np.zeros(0, np.int64), np.zeros((0, 4)), np.zeros(0, bool))

    def __len__(self) -> int:
        return len(self.ids)

    def scored(self) -> FrameTruth:
        """Only the boxes that count."""
        keep = ~self.ignore
        return FrameTruth(self.ids[keep], self.boxes_xywh[keep], self.ignore[keep])


@dataclass(frozen=True)
class Sequence:
    """One annotated clip.

    frames_path: what `open_frames` reads (an image folder or a video file).
    frame_count: frames in the clip (from the annotation or the folder; a video's own count
        may be off, so readers trust the annotation).
    truth: per frame, for 'single' and 'multi' sequences (empty for 'motion').
    mask_paths: per frame, the CDnet ground-truth mask ('motion' only).
    temporal_roi: 0-based inclusive (first, last) frame that is scored ('motion' only).
    roi_path: the spatial region-of-interest mask (nonzero = scored), when present.
    """

    name: str
    kind: SequenceKind
    layout: Layout
    path: Path
    frames_path: Path
    frame_count: int
    fps: float = 25.0
    truth: tuple[FrameTruth, ...] = ()
    mask_paths: tuple[Path, ...] = ()
    temporal_roi: tuple[int, int] | None = None
    roi_path: Path | None = None
    notes: tuple[str, ...] = field(default=())

    def open_frames(self) -> FrameSource:
        return open_frames(self.frames_path, fps=self.fps)

    def track_ids(self) -> list[int]:
        """Identities with at least one scored box, sorted."""
        ids: set[int] = set()
        for frame in self.truth:
            ids.update(int(i) for i in frame.ids[~frame.ignore])
        return sorted(ids)

    def first_box(self) -> tuple[int, tuple[float, float, float, float]] | None:
        """(frame, box) of the first scored box, where single-target trackers start."""
        for index, frame in enumerate(self.truth):
            scored = frame.scored()
            if len(scored):
                return index, tuple(float(v) for v in scored.boxes_xywh[0])  # type: ignore[return-value]
        return None


# ---------------------------------------------------------------------------------------------
# OTB


def parse_otb_rows(text: str, *, source: str = "groundtruth") -> tuple[np.ndarray, np.ndarray]:
    """OTB `x,y,w,h` rows (any mix of commas, tabs, spaces) as 0-based boxes.

    Returns boxes_xywh (N, 4) and valid (N,) bool; a row of zeros, NaN or a non-positive
    size is not valid (OTB marks frames where the target is out of view that way).
    """
    rows: list[list[float]] = []
    for number, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if not line:
            continue
        parts = [p for p in _SEPARATORS.split(line) if p]
        if len(parts) != 4:
            raise ValueError(f"{source}: line {number} must have 4 numbers x,y,w,h, got {line!r}")
        try:
            rows.append([float(p) for p in parts])
        except ValueError:
            raise ValueError(f"{source}: line {number} is not numeric: {line!r}") from None
    boxes = np.array(rows, dtype=np.float64).reshape(-1, 4)
    valid = np.isfinite(boxes).all(axis=1) & (boxes[:, 2] > 0) & (boxes[:, 3] > 0)
    boxes = boxes.copy()
    boxes[:, :2] -= 1.0  # MATLAB 1-based corners -> 0-based
    boxes[~valid] = 0.0
    return boxes, valid


def _load_otb(folder: Path, gt_file: Path) -> Sequence:
    img = folder / "img"
    paths = sorted(p for p in img.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    boxes, valid = parse_otb_rows(gt_file.read_text(), source=str(gt_file))
    notes: list[str] = []
    if len(boxes) != len(paths):
        notes.append(
            f"{len(boxes)} gt rows for {len(paths)} frames; frames without a row are not scored"
        )
    count = len(paths)
    truth = []
    for index in range(count):
        if index < len(boxes) and valid[index]:
            truth.append(FrameTruth(np.array([1]), boxes[index : index + 1], np.array([False])))
        elif index < len(boxes):
            truth.append(FrameTruth(np.array([1]), boxes[index : index + 1], np.array([True])))
        else:
            truth.append(FrameTruth.empty())
    name = (
        folder.name
        if gt_file.name == "groundtruth_rect.txt"
        else f"{folder.name}.{gt_file.name.split('.')[1]}"
    )
    return Sequence(
        name=name,
        kind="single",
        layout="otb",
        path=folder,
        frames_path=img,
        frame_count=count,
        truth=tuple(truth),
        notes=tuple(notes),
    )


# ---------------------------------------------------------------------------------------------
# VOT

VOT_GT_FILE = "groundtruth.txt"
VOT_FRAME_FOLDERS = ("imgs", "color")


def polygon_bbox_xywh(polygon_xy: np.ndarray) -> np.ndarray:
    """Axis-aligned bounding boxes of (N, 2K) polygons `x1,y1,...,xK,yK` as (N, 4) xywh."""
    points = np.asarray(polygon_xy, dtype=np.float64).reshape(len(polygon_xy), -1, 2)
    low = points.min(axis=1)
    high = points.max(axis=1)
    return np.concatenate([low, high - low], axis=1)


def parse_vot_rows(text: str, *, source: str = VOT_GT_FILE) -> tuple[np.ndarray, np.ndarray]:
    """VOT ground truth, one line per frame, as boxes_xywh (N, 4) and valid (N,) bool.

    A line is a polygon of 8 values `x1,y1,...,x4,y4` (read as its axis-aligned bounding box)
    or a box of 4 values `x,y,w,h`. Coordinates are taken as they are: VOT's are 0-based
    (the toolkit and TraX use them directly, unlike OTB's MATLAB corners). An empty line, a
    single value (VOT's codes for frames without an annotation), NaN or a zero-size box is
    not valid. Trailing empty lines are not frames.
    """
    lines = text.rstrip().splitlines()
    boxes = np.zeros((len(lines), 4))
    valid = np.zeros(len(lines), dtype=bool)
    for index, line in enumerate(lines):
        parts = [p for p in _SEPARATORS.split(line.strip()) if p]
        if len(parts) <= 1:
            continue
        if len(parts) not in (4, 8):
            raise ValueError(
                f"{source}: line {index + 1} must have 8 numbers x1,y1,...,x4,y4 or 4 numbers "
                f"x,y,w,h, got {len(parts)}: {line.strip()!r}"
            )
        try:
            values = np.array([float(p) for p in parts])
        except ValueError:
            raise ValueError(
                f"{source}: line {index + 1} is not numeric: {line.strip()!r}"
            ) from None
        box = polygon_bbox_xywh(values[None, :])[0] if len(values) == 8 else values
        if np.isfinite(box).all() and box[2] > 0 and box[3] > 0:
            boxes[index], valid[index] = box, True
    return boxes, valid


def _vot_frames_path(folder: Path) -> Path | None:
    """Where a VOT sequence's frames are: `imgs/`, `color/`, or the folder itself."""
    for name in VOT_FRAME_FOLDERS:
        if (folder / name).is_dir() and any(
            p.suffix.lower() in IMAGE_SUFFIXES for p in (folder / name).iterdir()
        ):
            return folder / name
    if any(p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES for p in folder.iterdir()):
        return folder
    return None


def _load_vot(folder: Path) -> Sequence:
    frames_path = _vot_frames_path(folder)
    if frames_path is None:
        raise ValueError(
            f"{folder}: has {VOT_GT_FILE} but no frames in {'/, '.join(VOT_FRAME_FOLDERS)}/ "
            f"or beside it"
        )
    paths = sorted(p for p in frames_path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    gt_file = folder / VOT_GT_FILE
    boxes, valid = parse_vot_rows(gt_file.read_text(), source=str(gt_file))
    notes: list[str] = []
    if len(boxes) != len(paths):
        notes.append(
            f"{len(boxes)} gt lines for {len(paths)} frames; frames without a line are not scored"
        )
    truth = []
    for index in range(len(paths)):
        if index < len(boxes):
            truth.append(
                FrameTruth(np.array([1]), boxes[index : index + 1], np.array([not valid[index]]))
            )
        else:
            truth.append(FrameTruth.empty())
    return Sequence(
        name=folder.name,
        kind="single",
        layout="vot",
        path=folder,
        frames_path=frames_path,
        frame_count=len(paths),
        truth=tuple(truth),
        notes=tuple(notes),
    )


# ---------------------------------------------------------------------------------------------
# MOTChallenge


def parse_mot_rows(
    text: str, *, frame_count: int | None = None, source: str = "gt.txt"
) -> tuple[FrameTruth, ...]:
    """MOTChallenge `frame,id,x,y,w,h,conf,...` rows as per-frame truth, frames from 0.

    Rows with conf 0 are kept but flagged `ignore` (MOT16+ uses them for mostly hidden
    people and non-pedestrian classes; a tracker box on one is neither a hit nor a false
    positive). Columns after conf differ between MOT15 (world x, y, z) and MOT16+ (class,
    visibility), so they are not read.
    """
    per_frame: dict[int, list[tuple[int, float, float, float, float, bool]]] = {}
    last = 0
    for number, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if not line:
            continue
        parts = [p for p in _SEPARATORS.split(line) if p]
        if len(parts) < 6:
            raise ValueError(
                f"{source}: line {number} needs at least frame,id,x,y,w,h, got {line!r}"
            )
        try:
            frame = int(float(parts[0]))
            track_id = int(float(parts[1]))
            x, y, w, h = (float(p) for p in parts[2:6])
            conf = float(parts[6]) if len(parts) > 6 else 1.0
        except ValueError:
            raise ValueError(f"{source}: line {number} is not numeric: {line!r}") from None
        if frame < 1:
            raise ValueError(f"{source}: line {number}: MOT frames start at 1, got {frame}")
        ignore = conf == 0 or not (w > 0 and h > 0)
        per_frame.setdefault(frame - 1, []).append((track_id, x, y, w, h, ignore))
        last = max(last, frame)
    count = frame_count if frame_count else last
    if last > count:
        log.warning(
            "%s: gt rows up to frame %d, beyond the %d frames of the clip; those are dropped",
            source,
            last,
            count,
        )
    truth = []
    for index in range(count):
        rows = per_frame.get(index, [])
        if not rows:
            truth.append(FrameTruth.empty())
            continue
        truth.append(
            FrameTruth(
                np.array([r[0] for r in rows], np.int64),
                np.array([r[1:5] for r in rows], np.float64),
                np.array([r[5] for r in rows], bool),
            )
        )
    return tuple(truth)


def _read_seqinfo(folder: Path) -> dict[str, str]:
    ini = folder / "seqinfo.ini"
    if not ini.is_file():
        return {}
    parser = configparser.ConfigParser()
    parser.read(ini)
    if not parser.has_section("Sequence"):
        return {}
    return {k.lower(): v for k, v in parser.items("Sequence")}


def _mot_frames_path(folder: Path, info: dict[str, str]) -> Path | None:
    named = info.get("imdir")
    if named and (folder / named).exists():
        return folder / named
    if (folder / "img1").is_dir():
        return folder / "img1"
    videos = sorted(
        p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in VIDEO_SUFFIXES
    )
    if videos:
        preferred = [p for p in videos if p.stem == "video"]
        return (preferred or videos)[0]
    return None


def _load_mot(folder: Path) -> Sequence:
    info = _read_seqinfo(folder)
    frames_path = _mot_frames_path(folder, info)
    if frames_path is None:
        raise ValueError(
            f"{folder}: has gt/gt.txt but neither img1/ nor a video file "
            f"({', '.join(VIDEO_SUFFIXES)}) to read frames from"
        )
    fps = float(info.get("framerate", 25.0) or 25.0)
    seq_length = int(info["seqlength"]) if info.get("seqlength") else None
    if seq_length is None and frames_path.is_dir():
        seq_length = sum(1 for p in frames_path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    gt_file = folder / "gt" / "gt.txt"
    truth = parse_mot_rows(gt_file.read_text(), frame_count=seq_length, source=str(gt_file))
    return Sequence(
        name=info.get("name", folder.name),
        kind="multi",
        layout="mot",
        path=folder,
        frames_path=frames_path,
        frame_count=len(truth),
        fps=fps,
        truth=truth,
    )


# ---------------------------------------------------------------------------------------------
# CDnet


def parse_temporal_roi(text: str, *, source: str = "temporalROI.txt") -> tuple[int, int]:
    """CDnet's `first last` (1-based, inclusive) as 0-based inclusive frame indices."""
    parts = [p for p in _SEPARATORS.split(text.strip()) if p]
    try:
        first, last = int(parts[0]), int(parts[1])
    except (IndexError, ValueError):
        raise ValueError(
            f"{source}: expected two frame numbers 'first last', got {text.strip()!r}"
        ) from None
    if not 1 <= first <= last:
        raise ValueError(f"{source}: expected 1 <= first <= last, got {first} {last}")
    return first - 1, last - 1


def _load_cdnet(folder: Path) -> Sequence:
    inputs = sorted(p for p in (folder / "input").iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    masks = sorted(
        p for p in (folder / "groundtruth").iterdir() if p.suffix.lower() in IMAGE_SUFFIXES
    )
    if not inputs:
        raise ValueError(f"{folder / 'input'}: no image files")
    if len(masks) != len(inputs):
        raise ValueError(
            f"{folder}: {len(inputs)} input frames but {len(masks)} ground-truth masks"
        )
    roi_file = folder / "temporalROI.txt"
    first, last = parse_temporal_roi(roi_file.read_text(), source=str(roi_file))
    if last >= len(inputs):
        raise ValueError(f"{roi_file}: last frame {last + 1} is beyond the {len(inputs)} frames")
    roi_path = folder / "ROI.bmp"
    return Sequence(
        name=folder.name,
        kind="motion",
        layout="cdnet",
        path=folder,
        frames_path=folder / "input",
        frame_count=len(inputs),
        mask_paths=tuple(masks),
        temporal_roi=(first, last),
        roi_path=roi_path if roi_path.is_file() else None,
    )


# ---------------------------------------------------------------------------------------------
# Detection


def detect_layout(path: Path) -> Layout | None:
    """Which layout the folder (or OTB gt file) `path` has, or None."""
    if (
        path.is_file()
        and path.name.startswith("groundtruth_rect")
        and (path.parent / "img").is_dir()
    ):
        return "otb"
    if not path.is_dir():
        return None
    if (path / "img").is_dir() and any(path.glob("groundtruth_rect*.txt")):
        return "otb"
    if (path / "gt" / "gt.txt").is_file():
        return "mot"
    if (
        (path / "input").is_dir()
        and (path / "groundtruth").is_dir()
        and (path / "temporalROI.txt").is_file()
    ):
        return "cdnet"
    if (path / VOT_GT_FILE).is_file() and _vot_frames_path(path) is not None:
        return "vot"
    return None


def load_sequence(path: str | Path) -> Sequence:
    """The annotated sequence at `path`; raises ValueError naming the path and the layouts tried."""
    path = Path(path)
    if not path.exists():
        raise ValueError(f"{path}: no such file or folder")
    layout = detect_layout(path)
    if layout == "otb":
        if path.is_file():
            return _load_otb(path.parent, path)
        main = path / "groundtruth_rect.txt"
        if not main.is_file():
            numbered = sorted(path.glob("groundtruth_rect.*.txt"))
            log.info(
                "%s: %d targets; using %s (pass the file to pick another)",
                path,
                len(numbered),
                numbered[0].name,
            )
            main = numbered[0]
        return _load_otb(path, main)
    if layout == "mot":
        return _load_mot(path)
    if layout == "cdnet":
        return _load_cdnet(path)
    if layout == "vot":
        return _load_vot(path)
    raise ValueError(f"{path}: not an annotated sequence; looked for {LAYOUTS_TEXT}")


def find_sequences(path: str | Path) -> list[Sequence]:
    """The sequence at `path`, or every sequence in its sub-folders (one level, then two).

    Sub-folders without annotations (e.g. plain sample videos) are skipped with a log line;
    a `path` that holds no sequence at all raises ValueError.
    """
    path = Path(path)
    if not path.exists():
        raise ValueError(f"{path}: no such file or folder")
    if detect_layout(path) is not None:
        return [load_sequence(path)]
    if not path.is_dir():
        raise ValueError(f"{path}: not an annotated sequence; looked for {LAYOUTS_TEXT}")
    found: list[Sequence] = []
    for child in sorted(p for p in path.iterdir() if p.is_dir()):
        if detect_layout(child) is not None:
            found.append(load_sequence(child))
            continue
        grandchildren = [g for g in sorted(child.iterdir()) if g.is_dir() and detect_layout(g)]
        if grandchildren:
            found.extend(load_sequence(g) for g in grandchildren)
        else:
            log.info("%s: no annotations, skipped", child)
    if not found:
        raise ValueError(f"{path}: holds no annotated sequence; looked for {LAYOUTS_TEXT}")
    return found


def read_mask(path: Path) -> np.ndarray:
    """A CDnet label mask (or a binary result) as (H, W) uint8."""
    import cv2

    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise ValueError(f"{path}: not a readable mask image")
    if image.ndim == 3:
        # Labels are stored grey; take one channel so 50/85/170 survive exactly.
        image = image[:, :, 0]
    return image.astype(np.uint8, copy=False)


__all__ = [
    "CDNET_MOTION",
    "CDNET_OUTSIDE_ROI",
    "CDNET_SHADOW",
    "CDNET_STATIC",
    "CDNET_UNKNOWN",
    "FrameTruth",
    "Sequence",
    "detect_layout",
    "find_sequences",
    "load_sequence",
    "parse_mot_rows",
    "parse_otb_rows",
    "parse_temporal_roi",
    "parse_vot_rows",
    "polygon_bbox_xywh",
    "read_mask",
]
