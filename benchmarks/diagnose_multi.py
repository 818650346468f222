"""Why a multi-target run loses IDF1: every false positive and miss, frame by frame, named.

    PYTHONPATH=. python benchmarks/diagnose_multi.py /tmp/gen6/tuning/stop_and_go_s0 [...]
        [--set name=value ...] [--frames] [--jobs 2]

For each clip: the IDF1/MOTA scores, then each ground-truth person's story (the tracks that
matched it and when; the causes of its misses) and each track's (born where, on whom, how
it ended), and a count of causes over the clip. Matching is per frame at IoU 0.5 (as
CLEAR-MOT's), so a miss or false positive here is one the scores count.

Causes of a miss: `never_born` (no track ever matched the person), `before_birth` (missed
before its first matched frame), `part` (a track overlaps it below IoU 0.5), `lost` (a track
that matched it is still alive but lost or elsewhere), `ended` (the track that matched it
ended and no other took over), `hidden_gap` (otherwise). Causes of a false positive:
`part` (overlaps a person below 0.5), `duplicate` (on a person another track matches),
`ghost` (overlaps no person now, but one of the first frames' boxes: background bootstrap),
`linger` (overlaps where a person was in the last 30 frames), `stray` (otherwise).
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter, defaultdict
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a checkout

from core.boxes import iou_matrix_xywh  # noqa: E402
from core.evaluation.clips import load_frames, multi_clip  # noqa: E402
from core.evaluation.datasets import load_sequence  # noqa: E402
from core.evaluation.metrics import FramePrediction, score_multi  # noqa: E402
from core.params import make_params, parse_assignment  # noqa: E402
from core.tracker import Tracker  # noqa: E402

MATCH_IOU = 0.5
LINGER_FRAMES = 30


def run_clip(folder: str, changes: dict[str, str]) -> dict[str, object]:
    """Track one clip; returns per-frame outputs, truth and the scores."""
    sequence = load_sequence(folder)
    frames = load_frames(sequence)
    clip = multi_clip(sequence, frames)
    params = make_params(changes)
    height, width = frames[0].shape[:2]
    tracker = Tracker(params, frame_size=(width, height))
    outputs = []
    for frame in frames:
        update = tracker.update(frame)
        outputs.append(
            [
                (t.track_id, np.array(t.box_xywh), t.state, t.track_id in update.ended_track_ids)
                for t in update.tracks
            ]
            + [(i, None, "ended", True) for i in update.ended_track_ids]
        )
    preds = [
        FramePrediction.from_pairs(
            [(i, tuple(round(float(v), 2) for v in b)) for i, b, s, _ in out if s == "tracked"]
        )
        for out in outputs
    ]
    truth = clip.truth[: len(preds)]
    scores = score_multi(preds, truth)
    return {"name": sequence.name, "outputs": outputs, "truth": truth, "scores": scores}


def _best(iou_row: np.ndarray) -> tuple[int, float]:
    if not len(iou_row):
        return -1, 0.0
    j = int(np.argmax(iou_row))
    return j, float(iou_row[j])


def diagnose(run: dict[str, object], *, show_frames: bool) -> Counter[str]:
    """Print a clip's story and return its cause counts."""
    from scipy.optimize import linear_sum_assignment

    outputs = run["outputs"]
    truth = run["truth"]
    scores = run["scores"]
    assert isinstance(outputs, list) and isinstance(truth, tuple)
    causes: Counter[str] = Counter()
    matched_by: dict[int, list[tuple[int, int]]] = defaultdict(list)  # gt id -> (frame, track)
    track_story: dict[int, dict[str, object]] = {}
    first_boxes: list[np.ndarray] = []
    recent: list[tuple[int, np.ndarray]] = []  # (frame, box) of gt boxes
    ever_matched: dict[int, int] = {}  # gt id -> first frame matched
    last_track: dict[int, int] = {}  # gt id -> track that last matched it
    alive: set[int] = set()
    lines: list[str] = []
    for f, (out, frame_truth) in enumerate(zip(outputs, truth, strict=False)):
        scored = frame_truth.scored()
        if f < 5:
            first_boxes.extend(scored.boxes_xywh)
        tracked = [(i, b) for i, b, s, _ in out if s == "tracked"]
        alive = {i for i, b, s, e in out if s != "ended"}
        for i, b, s, _ in out:
            if s == "ended":
                story = track_story.get(i)
                if story is not None:
                    story["end"] = f
                continue
            story = track_story.setdefault(i, {"born": f, "box": b, "on": Counter(), "end": None})
            story["last"] = f
        gt_boxes = scored.boxes_xywh.reshape(-1, 4)
        tr_boxes = np.array([b for _, b in tracked]).reshape(-1, 4)
        iou = iou_matrix_xywh(gt_boxes, tr_boxes) if len(gt_boxes) and len(tr_boxes) else None
        pairs: dict[int, int] = {}
        if iou is not None:
            rows, cols = linear_sum_assignment(-iou)
            pairs = {
                int(r): int(c) for r, c in zip(rows, cols, strict=True) if iou[r, c] >= MATCH_IOU
            }
        matched_tracks = {c: r for r, c in pairs.items()}
        for g, gid in enumerate(int(x) for x in scored.ids):
            if g in pairs:
                tid = tracked[pairs[g]][0]
                matched_by[gid].append((f, tid))
                ever_matched.setdefault(gid, f)
                last_track[gid] = tid
                story = track_story[tid]
                story["on"][gid] += 1  # type: ignore[index]
                continue
            j, best = _best(iou[g]) if iou is not None else (-1, 0.0)
            if gid not in ever_matched:
                cause = "miss_part" if best > 0.1 else "miss_before_birth"
            elif best > 0.1:
                cause = "miss_part"
            elif last_track.get(gid) in alive:
                cause = "miss_lost"
            else:
                cause = "miss_ended"
            causes[cause] += 1
            if show_frames:
                lines.append(f"  f{f:3d} miss gt{gid} {cause} best IoU {best:.2f}")
        for c, (tid, box) in enumerate(tracked):
            if c in matched_tracks:
                continue
            col = iou[:, c] if iou is not None else np.zeros(0)
            g, best = _best(col)
            if best > 0.1 and g in pairs:
                cause = "fp_duplicate"
            elif best > 0.1:
                ratio = float(np.prod(box[2:]) / max(np.prod(gt_boxes[g][2:]), 1.0))
                shape = "big" if ratio > 1.5 else "small" if ratio < 1 / 1.5 else "offset"
                cause = f"fp_part_{shape}"
            elif len(first_boxes) and iou_matrix_xywh(box[None], np.array(first_boxes)).max() > 0.2:
                cause = "fp_ghost"
            elif (
                recent and iou_matrix_xywh(box[None], np.array([b for _, b in recent])).max() > 0.2
            ):
                cause = "fp_linger"
            else:
                cause = "fp_stray"
            causes[cause] += 1
            story = track_story[tid]
            story.setdefault("fp", Counter())[cause] += 1  # type: ignore[union-attr]
            if show_frames:
                lines.append(
                    f"  f{f:3d} fp  t{tid} {cause} box {np.round(box).astype(int).tolist()}"
                    f" best IoU {best:.2f}"
                )
        recent = [(ff, b) for ff, b in recent if ff > f - LINGER_FRAMES] + [
            (f, b) for b in gt_boxes
        ]
    gt_ids = sorted({int(i) for t in truth for i in t.scored().ids})
    never = [g for g in gt_ids if g not in ever_matched]
    causes["gt_never_born"] = len(never)
    for g in never:
        frames_in = sum(1 for t in truth if g in t.scored().ids)
        causes["miss_never_born_frames"] += frames_in
    sc = scores
    print(
        f"== {run['name']}: IDF1 {sc.idf1:.3f} MOTA {sc.mota:.3f} FP {sc.false_positives} "
        f"miss {sc.misses}/{sc.gt_boxes} switches {sc.id_switches}"
    )
    for g in gt_ids:
        seq = matched_by[g]
        tracks = Counter(t for _, t in seq)
        first = next((i for i, t in enumerate(truth) if g in t.scored().ids), -1)
        print(
            f"  gt{g}: in from f{first}, first matched f{ever_matched.get(g, '-')}, "
            f"matched {len(seq)} frames by tracks {dict(tracks)}"
        )
    for tid, story in sorted(track_story.items()):
        on = story["on"]
        fp = story.get("fp", {})
        box = story["box"]
        print(
            f"  t{tid}: born f{story['born']} at {np.round(box).astype(int).tolist()}, last f"
            f"{story.get('last')}, ended {story['end']}, on {dict(on)}, fp {dict(fp)}"  # type: ignore[arg-type]
        )
    for line in lines:
        print(line)
    print("  causes:", dict(sorted(causes.items())))
    return causes


def draw_frames(folder: str, run: dict[str, object], indices: list[int], out: Path) -> None:
    """PNGs of the chosen frames: ground truth in green (its id), tracks in red (tracked) or
    grey (lost), with their ids."""
    import cv2

    out.mkdir(parents=True, exist_ok=True)
    frames = load_frames(load_sequence(folder))
    outputs, truth = run["outputs"], run["truth"]
    assert isinstance(outputs, list) and isinstance(truth, tuple)
    for f in indices:
        image = frames[f].copy()
        scored = truth[f].scored()
        for gid, b in zip(scored.ids, scored.boxes_xywh, strict=True):
            x, y, w, h = (int(round(v)) for v in b)
            cv2.rectangle(image, (x, y), (x + w, y + h), (0, 255, 0), 1)
            cv2.putText(image, f"g{gid}", (x, y + h + 12), 0, 0.4, (0, 255, 0), 1)
        for tid, b, state, _ in outputs[f]:
            if b is None:
                continue
            x, y, w, h = (int(round(v)) for v in b)
            colour = (0, 0, 255) if state == "tracked" else (160, 160, 160)
            cv2.rectangle(image, (x, y), (x + w, y + h), colour, 1)
            cv2.putText(image, f"t{tid}", (x, y - 3), 0, 0.4, colour, 1)
        cv2.imwrite(str(out / f"{run['name']}_f{f:03d}.png"), image)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("clips", nargs="+")
    parser.add_argument("--set", nargs="*", default=[], help="NAME=VALUE parameter changes")
    parser.add_argument("--frames", action="store_true", help="print every miss and FP")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument(
        "--draw", nargs="*", type=int, default=[], help="frames to draw (first clip only)"
    )
    parser.add_argument("--draw-to", default="/tmp/diagnose_multi")
    args = parser.parse_args()
    changes = dict(parse_assignment(text) for text in args.set)
    with ProcessPoolExecutor(args.jobs) as pool:
        runs = list(pool.map(run_clip, args.clips, [changes] * len(args.clips)))
    total: Counter[str] = Counter()
    idf1 = []
    for run in runs:
        total += diagnose(run, show_frames=args.frames)
        idf1.append(run["scores"].idf1)  # type: ignore[union-attr]
    if args.draw:
        draw_frames(args.clips[0], runs[0], args.draw, Path(args.draw_to))
    print("TOTAL causes:", dict(sorted(total.items())))
    print(f"mean IDF1 {np.mean(idf1):.4f} worst {np.min(idf1):.4f} over {len(idf1)} clips")


if __name__ == "__main__":
    main()
