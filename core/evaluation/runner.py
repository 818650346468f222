"""Run trackers on annotated sequences and score them: the engine behind `psotrack eval`.

Every tracker sees the same decoded frames (a clip is decoded once into memory, so decoding
is not in anyone's ms/frame) and, on single-target sequences, the same start box: the first
scored gt box. Multi-target sequences run psotrack without a start box, the IoU-linker
peer on the same motion detector and the HOG-linker peer on HOG people detections. CDnet
sequences score each psotrack preset's motion detector masks and OpenCV's raw KNN and MOG2
subtractors (`knn`, `mog2`). ms/frame is the wall-clock time of a tracker's whole run
divided by the frames it saw, on one thread (`cv2.setNumThreads(1)` is the caller's choice).
Each sequence carries its split (dev / report / unsplit, see splits.py) and the report
ends with per-split means.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from ..frames import ArraySource
from ..params import TrackerParams, make_params, parse_assignment, preset_params
from .datasets import Sequence as Clip
from .datasets import find_sequences, read_mask
from .metrics import (
    Box,
    FramePrediction,
    MaskCounts,
    MotionScores,
    mask_counts,
    motion_scores,
    score_multi,
    score_single,
    single_truth_arrays,
)
from .peers import (
    LINKER_PEERS,
    MOTION_PEERS,
    SINGLE_PEERS,
    BackgroundSubtractorPeer,
    PeerUnavailable,
    make_linker_peer,
    make_peer,
    peer_availability,
)
from .splits import sequence_split, split_summary

log = logging.getLogger(__name__)

Family = Literal["psotrack", "peer", "linker", "motion", "gt"]

DEFAULT_TRACKERS = (
    "psotrack:default",
    "psotrack:paper",
    "camshift",
    "meanshift",
    "mil",
    "kcf",
    "csrt",
    "mosse",
    "iou-linker",
    "hog-linker",
    "knn",
    "mog2",
)
SWEEP_PARTICLES = (10, 20, 40)
SWEEP_ITERATIONS = (5, 10, 15)
MAX_FRAMES_IN_MEMORY = 3000
MOTION_FAMILIES = ("psotrack", "motion")  # scored on CDnet masks


@dataclass(frozen=True)
class TrackerSpec:
    """A tracker named on the command line.

    `psotrack:<preset>[+name=value...]`, a single-target peer name, `iou-linker`, `hog-linker`,
    a motion peer (`knn`, `mog2`: CDnet only) or `gt`
    (replays the ground truth: a sanity check that must score 1).
    """

    name: str
    family: Family
    params: TrackerParams | None = None


def parse_tracker(name: str) -> TrackerSpec:
    """TrackerSpec for `name`; ValueError (or ParamError) naming what is wrong."""
    text = name.strip()
    if text == "psotrack" or text.startswith("psotrack:"):
        body = text.partition(":")[2] or "default"
        preset, *assignments = body.split("+")
        params = preset_params(preset)
        if assignments:
            params = make_params(dict(parse_assignment(a) for a in assignments), base=params)
        return TrackerSpec(text, "psotrack", params)
    if text in SINGLE_PEERS:
        return TrackerSpec(text, "peer")
    if text in LINKER_PEERS:
        return TrackerSpec(text, "linker", preset_params("default"))
    if text in MOTION_PEERS:
        return TrackerSpec(text, "motion")
    if text == "gt":
        return TrackerSpec(text, "gt")
    raise ValueError(
        f"unknown tracker {name!r}; use psotrack:<preset>[+name=value...], "
        f"{', '.join(SINGLE_PEERS)}, {', '.join((*LINKER_PEERS, *MOTION_PEERS))} or gt"
    )


def parse_trackers(names: Iterable[str] | str | None) -> list[TrackerSpec]:
    """Comma-separated names (or a list) as specs; None gives DEFAULT_TRACKERS."""
    if names is None:
        names = DEFAULT_TRACKERS
    if isinstance(names, str):
        names = [n for n in names.split(",") if n.strip()]
    specs = [parse_tracker(n) for n in names]
    if not specs:
        raise ValueError("no trackers given")
    return specs


# ---------------------------------------------------------------------------------------------
# Running one tracker


@dataclass
class RunResult:
    """Per-frame output of one tracker on one clip, and its speed."""

    ms_per_frame: float
    single: list[Box | None] = field(default_factory=list)
    multi: list[FramePrediction] = field(default_factory=list)


def _tracked_pairs(frame_doc: dict[str, Any]) -> list[tuple[int, Box]]:
    return [
        (int(t["id"]), tuple(float(v) for v in t["box"]))  # type: ignore[misc]
        for t in frame_doc["tracks"]
        if t["state"] == "tracked"
    ]


def _track_frames() -> Callable[..., dict[str, Any]]:
    from ..results import track_frames

    return track_frames


def run_single(
    spec: TrackerSpec,
    frames: Sequence[np.ndarray],
    start: int,
    box: Box,
    truth_boxes: np.ndarray | None = None,
) -> RunResult:
    """Run `spec` from frame `start` (initialised on `box`); one box or None per frame of
    `frames`."""
    out: list[Box | None] = [None] * len(frames)
    begun = time.perf_counter()
    if spec.family == "psotrack":
        assert spec.params is not None
        doc = _track_frames()(ArraySource(list(frames[start:])), spec.params, init_xywh=box)
        ms = 1000.0 * (time.perf_counter() - begun) / max(1, len(frames) - start)
        first_ids = [t["id"] for t in doc["frames"][0]["tracks"]] if doc["frames"] else []
        wanted = first_ids[0] if first_ids else None
        for offset, frame_doc in enumerate(doc["frames"]):
            pairs = _tracked_pairs(frame_doc)
            chosen = [b for i, b in pairs if i == wanted] or [b for _, b in pairs[:1]]
            out[start + offset] = chosen[0] if chosen else None
        return RunResult(ms, single=out)
    if spec.family == "gt":
        if truth_boxes is None:
            raise ValueError("the gt tracker needs the truth boxes")
        for index in range(start, len(frames)):
            out[index] = tuple(float(v) for v in truth_boxes[index])  # type: ignore[assignment]
        return RunResult(0.0, single=out)
    if spec.family != "peer":
        raise ValueError(f"{spec.name} is not a single-target tracker")
    peer = make_peer(spec.name)
    peer.init(frames[start], box)
    out[start] = box  # OTB convention: the first frame's result is the start box
    for index in range(start + 1, len(frames)):
        out[index] = peer.update(frames[index])
    ms = 1000.0 * (time.perf_counter() - begun) / max(1, len(frames) - start)
    return RunResult(ms, single=out)


def run_multi(
    spec: TrackerSpec,
    frames: Sequence[np.ndarray],
    truth_pairs: Sequence[list[tuple[int, Box]]] | None = None,
) -> RunResult:
    """Run a multi-target tracker (psotrack without init, a linker peer, or gt) over `frames`."""
    begun = time.perf_counter()
    if spec.family == "psotrack":
        assert spec.params is not None
        doc = _track_frames()(ArraySource(list(frames)), spec.params)
        preds = [FramePrediction.from_pairs(_tracked_pairs(f)) for f in doc["frames"]]
        preds += [FramePrediction.from_pairs([])] * (len(frames) - len(preds))
    elif spec.family == "linker":
        assert spec.params is not None
        peer = make_linker_peer(spec.name, spec.params)
        preds = [FramePrediction.from_pairs(peer.update(f)) for f in frames]
    elif spec.family == "gt":
        if truth_pairs is None:
            raise ValueError("the gt tracker needs the truth boxes")
        preds = [FramePrediction.from_pairs(p) for p in truth_pairs]
    else:
        raise ValueError(f"{spec.name} is not a multi-target tracker")
    ms = 1000.0 * (time.perf_counter() - begun) / max(1, len(frames))
    return RunResult(ms, multi=preds)


def _motion_masks(spec: TrackerSpec) -> Callable[[np.ndarray], np.ndarray]:
    """frame -> (H, W) foreground mask of `spec`'s detector: psotrack's cleaned detector mask
    (configured by its params) or a raw OpenCV subtractor's."""
    if spec.family == "motion":
        peer = BackgroundSubtractorPeer(spec.name)
        return peer.apply
    if spec.family != "psotrack" or spec.params is None:
        raise ValueError(f"{spec.name} has no motion detector")
    from ..motion import MotionDetector

    detector = MotionDetector(spec.params)

    def apply(frame: np.ndarray) -> np.ndarray:
        detector.apply(frame)
        mask = detector.foreground_mask
        return mask if mask is not None else np.zeros(frame.shape[:2], np.uint8)

    return apply


def score_masks(
    detect: Callable[[np.ndarray], np.ndarray],
    clip: Clip,
    *,
    frame_step: int = 1,
    max_frames: int | None = None,
) -> tuple[MotionScores, float]:
    """Score a mask function on a CDnet clip: every frame is fed to it (a background model
    needs them), every `frame_step`-th frame of the temporal ROI is scored. Returns the
    scores and the function's ms per frame."""
    if clip.temporal_roi is None:
        raise ValueError(f"{clip.name} has no temporal ROI")
    first, last = clip.temporal_roi
    if max_frames is not None:
        last = min(last, first + max_frames - 1)
    roi = read_mask(clip.roi_path) if clip.roi_path is not None else None
    counts = MaskCounts()
    scored = 0
    seconds = 0.0
    seen = 0
    for index, frame in enumerate(clip.open_frames()):
        if index > last:
            break
        begun = time.perf_counter()
        mask = detect(frame)
        seconds += time.perf_counter() - begun
        seen += 1
        if index >= first and (index - first) % frame_step == 0:
            counts = counts + mask_counts(mask, read_mask(clip.mask_paths[index]), roi)
            scored += 1
    return motion_scores(counts, scored), 1000.0 * seconds / max(1, seen)


def run_motion(
    spec: TrackerSpec, clip: Clip, *, frame_step: int = 1, max_frames: int | None = None
) -> tuple[dict[str, Any], float]:
    """Score `spec`'s motion detector on a CDnet clip (see `score_masks`)."""
    scores, ms = score_masks(
        _motion_masks(spec), clip, frame_step=frame_step, max_frames=max_frames
    )
    return scores.to_dict(), ms


# ---------------------------------------------------------------------------------------------
# Clips


def load_frames(clip: Clip, max_frames: int | None = None) -> list[np.ndarray]:
    """Decode a clip once (at most `max_frames`, or MAX_FRAMES_IN_MEMORY) for every tracker to
    share."""
    limit = min(max_frames or MAX_FRAMES_IN_MEMORY, MAX_FRAMES_IN_MEMORY)
    frames = []
    for index, frame in enumerate(clip.open_frames()):
        if index >= limit:
            break
        frames.append(frame)
    return frames


def truth_pairs(clip: Clip, count: int) -> list[list[tuple[int, Box]]]:
    """The scored gt boxes of each frame as (id, box) pairs: what a perfect tracker outputs."""
    out: list[list[tuple[int, Box]]] = []
    for frame in clip.truth[:count]:
        s = frame.scored()
        out.append(
            [
                (int(i), (float(b[0]), float(b[1]), float(b[2]), float(b[3])))
                for i, b in zip(s.ids, s.boxes_xywh, strict=True)
            ]
        )
    return out


def is_single_target(clip: Clip) -> bool:
    """OTB sequences, and MOT-layout clips with one identity (e.g. the `occlusion` sample)."""
    return clip.kind == "single" or (clip.kind == "multi" and len(clip.track_ids()) == 1)


def ablation_configs(fields: Iterable[str] | None = None) -> list[tuple[str, TrackerParams]]:
    """`paper`, `paper` with each field that differs from `default` switched alone, `default`.

    fields: only these of the differing fields (None = all of them).
    """
    paper, default = preset_params("paper"), preset_params("default")
    wanted = None if fields is None else set(fields)
    configs = [("paper", paper)]
    for f in dataclasses.fields(TrackerParams):
        if wanted is not None and f.name not in wanted:
            continue
        if getattr(paper, f.name) != getattr(default, f.name):
            value = getattr(default, f.name)
            configs.append((f"paper+{f.name}={value}", paper.replace({f.name: value})))
    configs.append(("default", default))
    return configs


def _error_text(error: Exception) -> str:
    """One line naming the exception (OpenCV's messages span lines)."""
    return f"{type(error).__name__}: {' '.join(str(error).split())}"


def _mean(values: Iterable[float]) -> float:
    """Mean of the finite values (a failed run is NaN and is left out); NaN if none."""
    finite = [v for v in values if np.isfinite(v)]
    return float(np.mean(finite)) if finite else float("nan")


# ---------------------------------------------------------------------------------------------
# The evaluation


@dataclass
class EvalOptions:
    """Bounds of a run: frame limits, CDnet scoring step, and which studies to include."""

    max_frames: int | None = None
    motion_frame_step: int = 1
    motion_max_frames: int | None = None
    sweep: bool = True
    ablation: bool = True
    ablation_multi: bool = True
    sweep_particles: tuple[int, ...] = SWEEP_PARTICLES
    sweep_iterations: tuple[int, ...] = SWEEP_ITERATIONS
    # Seeds of the single-target runs in the sweep and the ablation: scores are averaged
    # over them, ms/frame is the fastest of them.
    seeds: tuple[int, ...] = (0, 1, 2)
    ablation_fields: tuple[str, ...] | None = (
        None  # None: every field where paper and default differ
    )
    notes: tuple[str, ...] = ()


def evaluate(
    paths: Sequence[str | Path],
    trackers: Iterable[str] | str | None,
    out_dir: str | Path,
    *,
    progress: bool = True,
    options: EvalOptions | None = None,
) -> dict[str, Any]:
    """Run and score every tracker on every sequence under `paths`; write the report to `out_dir`.

    Writes report.md, report.json and PNG plots; returns the report as a dict.
    Raises ValueError for an unknown tracker name or a path with no annotated sequence.
    """
    from tqdm import tqdm

    from .report import write_report

    options = options or EvalOptions()
    specs = parse_trackers(trackers)
    clips: list[Clip] = []
    for path in paths:
        clips.extend(find_sequences(path))
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)

    availability = peer_availability()
    notes: list[str] = list(options.notes)
    for spec in specs:
        if spec.family == "peer" and availability.get(spec.name):
            notes.append(f"{spec.name} skipped: {availability[spec.name]}")
    usable = [s for s in specs if not (s.family == "peer" and availability.get(s.name))]
    if options.max_frames:
        notes.append(f"every clip was cut to its first {options.max_frames} frames")
    if options.motion_frame_step > 1:
        notes.append(
            f"CDnet: every {options.motion_frame_step}-th frame of the temporal ROI was scored "
            "(the detector still saw every frame)"
        )
    if options.motion_max_frames:
        notes.append(
            f"CDnet: only the first {options.motion_max_frames} frames of the temporal ROI "
            f"were scored"
        )

    jobs = 0
    for clip in clips:
        if clip.kind == "motion":
            jobs += sum(s.family in MOTION_FAMILIES for s in usable)
            continue
        if is_single_target(clip):
            jobs += sum(s.family in ("psotrack", "peer", "gt") for s in usable)
        if clip.kind == "multi":
            jobs += sum(s.family in ("psotrack", "linker", "gt") for s in usable)
    bar = tqdm(total=jobs, disable=not progress, unit="run", desc="eval")

    report: dict[str, Any] = {
        "generated_at": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "trackers": [s.name for s in specs],
        "environment": _environment(),
        "notes": notes,
        "splits": {},  # filled in at the end: per-split means (splits.split_summary)
        "sequences": [],
        "sweep": [],
        "ablation": None,
    }
    single_clips: list[tuple[Clip, list[np.ndarray], int, Box, np.ndarray, np.ndarray]] = []
    multi_clips: list[tuple[Clip, list[np.ndarray]]] = []
    for clip in clips:
        entry: dict[str, Any] = {
            "name": clip.name,
            "kind": clip.kind,
            "layout": clip.layout,
            "split": sequence_split(clip.path),
            "path": str(clip.path),
            "frames": clip.frame_count,
            "notes": list(clip.notes),
            "single": {},
            "multi": {},
            "motion": {},
            "skipped": {},
        }
        report["sequences"].append(entry)
        if clip.kind == "motion":
            entry["temporal_roi"] = list(clip.temporal_roi or ())
            for spec in usable:
                if spec.family not in MOTION_FAMILIES:
                    entry["skipped"][spec.name] = "not a motion detector"
                    continue
                bar.set_postfix_str(f"{clip.name} {spec.name}")
                try:
                    motion, ms = run_motion(
                        spec,
                        clip,
                        frame_step=options.motion_frame_step,
                        max_frames=options.motion_max_frames,
                    )
                    entry["motion"][spec.name] = {**motion, "ms_per_frame": ms}
                except Exception as error:  # a broken run must not lose the others' numbers
                    log.exception("%s on %s failed", spec.name, clip.name)
                    entry["skipped"][spec.name] = f"failed: {_error_text(error)}"
                bar.update()
            continue
        frames = load_frames(clip, options.max_frames)
        count = len(frames)
        entry["frames_used"] = count
        if count < clip.frame_count:
            entry["notes"].append(f"{count} of {clip.frame_count} frames used")
        truth = list(clip.truth[:count])
        if is_single_target(clip):
            track_id = clip.track_ids()[0] if clip.kind == "multi" else None
            gt_boxes, gt_valid = single_truth_arrays(truth, track_id)
            starts = np.flatnonzero(gt_valid)
            if not len(starts):
                entry["notes"].append("no scored gt box: single-target scoring skipped")
            else:
                start = int(starts[0])
                box: Box = tuple(float(v) for v in gt_boxes[start])  # type: ignore[assignment]
                entry["start"] = {"frame": start, "box": list(box)}
                single_clips.append((clip, frames, start, box, gt_boxes, gt_valid))
                for spec in usable:
                    if spec.family not in ("psotrack", "peer", "gt"):
                        continue
                    bar.set_postfix_str(f"{clip.name} {spec.name}")
                    try:
                        run = run_single(spec, frames, start, box, gt_boxes)
                        scores = score_single(run.single, gt_boxes, gt_valid)
                        entry["single"][spec.name] = {
                            **scores.to_dict(),
                            "ms_per_frame": run.ms_per_frame,
                        }
                    except PeerUnavailable as error:
                        entry["skipped"][spec.name] = str(error)
                    except Exception as error:
                        log.exception("%s on %s failed", spec.name, clip.name)
                        entry["skipped"][spec.name] = f"failed: {_error_text(error)}"
                    bar.update()
        if clip.kind == "multi":
            multi_clips.append((clip, frames))
            pairs = truth_pairs(clip, count)
            for spec in usable:
                if spec.family not in ("psotrack", "linker", "gt"):
                    continue
                bar.set_postfix_str(f"{clip.name} {spec.name} (multi)")
                try:
                    run = run_multi(spec, frames, pairs)
                    scores_m = score_multi(run.multi, truth)
                    entry["multi"][spec.name] = {
                        **scores_m.to_dict(),
                        "ms_per_frame": run.ms_per_frame,
                    }
                except Exception as error:
                    log.exception("%s on %s failed", spec.name, clip.name)
                    entry["skipped"][spec.name] = f"failed: {_error_text(error)}"
                bar.update()
    bar.close()

    if options.sweep and single_clips:
        report["sweep"] = _sweep(single_clips, options, progress)
    if options.ablation and (single_clips or multi_clips):
        report["ablation"] = _ablation(
            single_clips,
            multi_clips if options.ablation_multi else [],
            progress,
            options.ablation_fields,
            options.seeds,
        )
    report["splits"] = split_summary(report["sequences"])
    write_report(report, out_dir)
    return report


def _seeded_single(
    params: TrackerParams,
    seeds: Sequence[int],
    label: str,
    frames: Sequence[np.ndarray],
    start: int,
    box: Box,
    gt_boxes: np.ndarray,
    gt_valid: np.ndarray,
) -> dict[str, Any]:
    """Scores of one setting averaged over `seeds` (one swarm draw says little on a short clip);
    ms/frame is the fastest run, the least disturbed by other load on the machine."""
    scores, times = [], []
    for seed in seeds:
        run = run_single(
            TrackerSpec(label, "psotrack", params.replace({"seed": seed})), frames, start, box
        )
        scores.append(score_single(run.single, gt_boxes, gt_valid))
        times.append(run.ms_per_frame)
    auc = [s.success_auc for s in scores]
    return {
        "success_auc": float(np.mean(auc)),
        "success_auc_sd": float(np.std(auc)),
        "precision_20px": float(np.mean([s.precision_20px for s in scores])),
        "lock_rate": float(np.mean([s.lock_rate for s in scores])),
        "ms_per_frame": float(min(times)),
        "seeds": list(seeds),
    }


def _sweep(single_clips: list, options: EvalOptions, progress: bool) -> list[dict[str, Any]]:
    """psotrack:default over particles x iterations on each single-target clip."""
    from tqdm import tqdm

    base = preset_params("default")
    grid = [(n, t) for n in options.sweep_particles for t in options.sweep_iterations]
    rows = []
    with tqdm(
        total=len(grid) * len(single_clips), disable=not progress, unit="run", desc="sweep"
    ) as bar:
        for clip, frames, start, box, gt_boxes, gt_valid in single_clips:
            for particles, iterations in grid:
                params = base.replace({"particles": particles, "iterations": iterations})
                label = f"psotrack:default+particles={particles}+iterations={iterations}"
                row: dict[str, Any] = {
                    "sequence": clip.name,
                    "particles": particles,
                    "iterations": iterations,
                }
                try:
                    row.update(
                        _seeded_single(
                            params, options.seeds, label, frames, start, box, gt_boxes, gt_valid
                        )
                    )
                except Exception as error:  # one broken setting must not lose the others
                    log.exception("%s on %s failed", label, clip.name)
                    row.update(
                        success_auc=float("nan"),
                        precision_20px=float("nan"),
                        lock_rate=float("nan"),
                        ms_per_frame=float("nan"),
                        error=_error_text(error),
                    )
                rows.append(row)
                bar.update()
    return rows


def _ablation(
    single_clips: list,
    multi_clips: list,
    progress: bool,
    fields: Iterable[str] | None = None,
    seeds: Sequence[int] = (0,),
) -> dict[str, Any]:
    """Each single departure from the paper, scored on every single- and multi-target clip."""
    from tqdm import tqdm

    configs = ablation_configs(fields)
    rows = []
    total = len(configs) * (len(single_clips) + len(multi_clips))
    with tqdm(total=total, disable=not progress, unit="run", desc="ablation") as bar:
        for label, params in configs:
            spec = TrackerSpec(label, "psotrack", params)
            row: dict[str, Any] = {"config": label, "single": {}, "multi": {}}
            ms: list[float] = []
            nan = float("nan")
            for clip, frames, start, box, gt_boxes, gt_valid in single_clips:
                try:
                    result = _seeded_single(
                        params, seeds, label, frames, start, box, gt_boxes, gt_valid
                    )
                    row["single"][clip.name] = result
                    ms.append(result["ms_per_frame"])
                except Exception as error:  # one broken setting must not lose the others
                    log.exception("ablation %s on %s failed", label, clip.name)
                    row["single"][clip.name] = {
                        "success_auc": nan,
                        "precision_20px": nan,
                        "ms_per_frame": nan,
                        "error": _error_text(error),
                    }
                bar.update()
            for clip, frames in multi_clips:
                try:
                    run = run_multi(spec, frames)
                    m = score_multi(run.multi, list(clip.truth[: len(frames)]))
                    row["multi"][clip.name] = {
                        "mota": m.mota,
                        "idf1": m.idf1,
                        "hota": m.hota,
                        "ms_per_frame": run.ms_per_frame,
                    }
                    ms.append(run.ms_per_frame)
                except Exception as error:
                    log.exception("ablation %s on %s failed", label, clip.name)
                    row["multi"][clip.name] = {
                        "mota": nan,
                        "idf1": nan,
                        "hota": nan,
                        "ms_per_frame": nan,
                        "error": _error_text(error),
                    }
                bar.update()
            row["mean_success_auc"] = _mean(v["success_auc"] for v in row["single"].values())
            row["mean_mota"] = _mean(v["mota"] for v in row["multi"].values())
            row["mean_idf1"] = _mean(v["idf1"] for v in row["multi"].values())
            row["mean_ms_per_frame"] = _mean(ms)
            row["single_ms_per_frame"] = _mean(v["ms_per_frame"] for v in row["single"].values())
            row["multi_ms_per_frame"] = _mean(v["ms_per_frame"] for v in row["multi"].values())
            rows.append(row)
    return {
        "seeds": list(seeds),
        "single_sequences": [c[0].name for c in single_clips],
        "multi_sequences": [c[0].name for c in multi_clips],
        "rows": rows,
    }


def _environment() -> dict[str, Any]:
    import platform

    import cv2

    return {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "opencv": cv2.__version__,
        "opencv_threads": cv2.getNumThreads(),
        "machine": platform.machine(),
        "contrib_trackers": hasattr(cv2, "TrackerKCF_create") or hasattr(cv2, "legacy"),
    }
