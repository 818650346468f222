"""Multi-target speed with 8 people at 640x480 and detector births, one core.

    PYTHONPATH=. python benchmarks/bench_multi8.py [--every 5] [--seeds 0] [--frames 150]
        [--set NAME=VALUE ...]

TUD-Stadtmitte (the shared data's one real MOT sequence) has about 4 people a frame; this
benchmark has 8. It renders a generated 640x480 street (the tuning settings' textured
background, blur and JPEG; not a held-out setting) in which 8 walkers 150-180 px tall cross,
meet and pass one another, writes it as an MP4 and tracks the decoded frames with `default` +
`births=detector` (detector_every N), one OpenCV thread, glibc's allocator as `psotrack
track` sets it.

The detector: OpenCV's HOG people detector runs as the tracker calls it (the full frame every
N frames, and around pending births in between), so its cost is paid as on real video. Its
boxes are then replaced by the walkers' true boxes: HOG finds none of the rendered walkers
(their blocky bodies are not its pedestrians), so its own boxes would start no track at all.
This is an oracle at HOG's cost: it measures the speed of tracking 8 people, not detection.

Prints per seed: fps and ms/frame (wall), process CPU ms/frame and the fps one core gives at
that CPU time (what the goal counts: on a shared machine wall time also waits for other work),
tracked tracks a frame, searches a frame (tracks whose swarm ran), the HOG share of the wall
time, the boxes HOG itself found a full-frame run, and MOTA / IDF1 against the walkers (a sanity
check, not a score to tune: the detections are the truth). Timings depend on the machine's
load: compare rows of one run.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # run from a checkout

import core.people  # noqa: E402
import core.tracker  # noqa: E402
from core import make_params  # noqa: E402
from core.evaluation.clips import load_frames, multi_clip  # noqa: E402
from core.evaluation.datasets import load_sequence  # noqa: E402
from core.evaluation.metrics import FramePrediction  # noqa: E402
from core.evaluation.runs import MultiRun  # noqa: E402
from core.synth import (  # noqa: E402
    Mover,
    SceneSpec,
    render_scene,
    write_mot_gt,
    write_seqinfo,
    write_video,
)
from core.tracker import Tracker  # noqa: E402
from server.allocator import keep_freed_memory  # noqa: E402

WIDTH, HEIGHT = 640, 480

# (start, end) centres as fractions of the frame, and height in px: four walk right, four
# left, at 0.9-2 px/frame over 150 frames; pairs cross and overlap on the way.
WALKS: tuple[tuple[tuple[float, float], tuple[float, float], float], ...] = (
    ((0.05, 0.42), (0.55, 0.45), 170.0),
    ((0.95, 0.47), (0.45, 0.44), 176.0),
    ((0.20, 0.55), (0.70, 0.58), 180.0),
    ((0.80, 0.60), (0.30, 0.56), 172.0),
    ((0.10, 0.66), (0.42, 0.66), 178.0),
    ((0.62, 0.40), (0.96, 0.42), 154.0),
    ((0.38, 0.36), (0.06, 0.38), 150.0),
    ((0.88, 0.70), (0.60, 0.68), 180.0),
)


# Torso and legs (BGR): navy, charcoal, brown, olive, maroon, grey, green, beige; the legs
# dark, denim or khaki.
TORSOS = (
    (95, 62, 45),
    (62, 62, 68),
    (50, 72, 112),
    (72, 96, 84),
    (60, 50, 130),
    (150, 150, 150),
    (70, 110, 60),
    (140, 170, 190),
)
LEGS = ((42, 42, 46), (112, 78, 52), (108, 132, 150), (78, 78, 82))


def street_scene(seed: int, frames: int) -> SceneSpec:
    """8 walkers (core.synth's walker pattern) on a textured street, blurred and JPEG-coded as
    the tuning settings draw theirs."""
    rng = np.random.default_rng(seed)
    span = max(frames - 1, 1)
    movers = []
    for i, (start, end, height) in enumerate(WALKS):
        x0, y0 = start[0] * WIDTH, (start[1] + rng.uniform(-0.02, 0.02)) * HEIGHT
        movers.append(
            Mover(
                i + 1,
                TORSOS[i],
                LEGS[(3 * i + 1) % len(LEGS)],
                (0.38 * height, height),
                (x0, y0),
                ((end[0] * WIDTH - x0) / span, (end[1] * HEIGHT - y0) / span),
                wiggle_px=(0.0, 2.0),
                wiggle_period_frames=float(rng.uniform(12, 18)),
                pattern="walker",
            )
        )
    return SceneSpec(
        WIDTH,
        HEIGHT,
        frames,
        25.0,
        tuple(movers),
        (),
        (),
        background_seed=int(rng.integers(1 << 30)),
        bg_block_px=24,
        bg_luma_range=(0.75, 1.25),
        blur_sigma_px=0.8,
        jpeg_quality=int(rng.integers(50, 70)),
    )


class OracleHog:
    """Runs the tracker's HOG calls (timed) and answers with the true boxes of the frame."""

    def __init__(self, truth: list[np.ndarray]) -> None:
        self.truth = truth  # per frame (K, 4) xywh of the walkers
        self.frame = 0
        self.seconds = 0.0
        self.hog_found: list[int] = []
        self._full = core.tracker.detect_people
        self._near = core.tracker.detect_people_near

    @staticmethod
    def _as_detected(boxes: np.ndarray) -> np.ndarray:
        return boxes.astype(np.float64).reshape(-1, 4)

    def full(self, frame: np.ndarray, **kwargs: Any) -> core.people.PeopleDetections:
        begun = time.perf_counter()
        found = self._full(frame, **kwargs)
        self.seconds += time.perf_counter() - begun
        self.hog_found.append(len(found))
        boxes = self._as_detected(self.truth[self.frame])
        return core.people.PeopleDetections(boxes, np.ones(len(boxes)))

    def near(
        self, frame: np.ndarray, pending_xywh: np.ndarray, **kwargs: Any
    ) -> core.people.PeopleDetections:
        begun = time.perf_counter()
        self._near(frame, pending_xywh, **kwargs)
        self.seconds += time.perf_counter() - begun
        boxes = self._as_detected(self.truth[self.frame])
        keep = [
            i
            for i, box in enumerate(boxes)
            if any(_iou(box, pending) >= 0.3 for pending in pending_xywh)
        ]
        return core.people.PeopleDetections(boxes[keep], np.ones(len(keep)))


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    x1, y1 = max(a[0], b[0]), max(a[1], b[1])
    x2, y2 = min(a[0] + a[2], b[0] + b[2]), min(a[1] + a[3], b[1] + b[3])
    inter = max(0.0, x2 - x1) * max(0.0, y2 - y1)
    union = a[2] * a[3] + b[2] * b[3] - inter
    return inter / union if union > 0 else 0.0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--every", type=int, default=5, help="detector_every")
    parser.add_argument("--seeds", default="0", help="comma list of scene and tracker seeds")
    parser.add_argument("--frames", type=int, default=150)
    parser.add_argument("--set", action="append", default=[], help="NAME=VALUE for every row")
    args = parser.parse_args(argv)
    keep_freed_memory()
    cv2.setNumThreads(1)
    changes: dict[str, Any] = dict(item.split("=", 1) for item in args.set)
    print(
        f"8 walkers, {WIDTH}x{HEIGHT}, {args.frames} frames, births=detector every "
        f"{args.every}, one OpenCV thread{''.join(f', {item}' for item in args.set)}"
    )
    print(
        "| seed | fps (wall) | ms/frame | CPU ms/frame | fps on one core (CPU) "
        "| tracked a frame | searches a frame "
        "| HOG ms/frame | HOG share | HOG's own boxes a run | MOTA | IDF1 |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for seed in (int(v) for v in args.seeds.split(",")):
        with tempfile.TemporaryDirectory() as tmp:
            folder = Path(tmp) / f"street8_s{seed}"
            spec = street_scene(seed, args.frames)
            scene = render_scene(spec, seed=seed)
            video = write_video(folder / "video.mp4", scene.frames, spec.fps)
            write_mot_gt(folder / "gt" / "gt.txt", scene)
            write_seqinfo(folder / "seqinfo.ini", folder.name, spec, im_dir=video.name)
            sequence = load_sequence(folder)
            clip = multi_clip(sequence, load_frames(sequence))
        params = make_params(
            {"births": "detector", "detector_every": args.every, "seed": seed, **changes}
        )
        truth = [frame.scored().boxes_xywh for frame in clip.truth]
        oracle = OracleHog(truth)
        core.tracker.detect_people = oracle.full  # type: ignore[assignment]
        core.tracker.detect_people_near = oracle.near  # type: ignore[assignment]
        try:
            tracker = Tracker(params, frame_size=(WIDTH, HEIGHT))
            preds, tracked, searches = [], 0, 0
            cpu_begun, begun = time.process_time(), time.perf_counter()
            for index, frame in enumerate(clip.frames):
                oracle.frame = index
                update = tracker.update(frame)
                preds.append(
                    FramePrediction.from_pairs(
                        [(t.track_id, t.box_xywh) for t in update.tracks if t.state == "tracked"]
                    )
                )
                tracked += sum(1 for t in update.tracks if t.state == "tracked")
                searches += len(update.swarms)
            wall = time.perf_counter() - begun
            cpu = time.process_time() - cpu_begun
        finally:
            core.tracker.detect_people = oracle._full
            core.tracker.detect_people_near = oracle._near
        n = len(clip.frames)
        scores = MultiRun(preds, 1000.0 * wall / n).scores(clip)
        print(
            f"| {seed} | {n / wall:.1f} | {1000 * wall / n:.1f} | {1000 * cpu / n:.1f} "
            f"| {n / cpu:.1f} "
            f"| {tracked / n:.1f} | {searches / n:.1f} | {1000 * oracle.seconds / n:.1f} "
            f"| {oracle.seconds / wall:.0%} | {np.mean(oracle.hog_found):.1f} "
            f"| {scores.mota:.3f} | {scores.idf1:.3f} |",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
