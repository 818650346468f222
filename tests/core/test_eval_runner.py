"""The evaluation runner: tracker names, the ablation grid, peers, and end-to-end runs on
generated clips."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from core.evaluation.clips import SingleClip, identity_clips, load_frames
from core.evaluation.datasets import load_sequence
from core.evaluation.metrics import score_single
from core.evaluation.peers import IouLinker, PeerUnavailable, make_peer, peer_availability
from core.evaluation.runner import EvalOptions, evaluate
from core.evaluation.runs import run_motion, run_single
from core.evaluation.studies import ablation_configs
from core.evaluation.trackers import parse_tracker, parse_trackers
from core.params import ParamError, preset_params


def test_tracker_names() -> None:
    spec = parse_tracker("psotrack:paper+particles=40+iterations=5")
    assert spec.params is not None
    assert (spec.params.particles, spec.params.iterations) == (40, 5)
    assert spec.params.fitness == preset_params("paper").fitness
    assert parse_tracker("psotrack").params == preset_params("default")

    def scored_as(names: str) -> list[str]:
        """What each tracker can be scored on: single target, multi target, masks."""
        kinds = ("single", "multi", "masks")
        return [
            "+".join(k for k in kinds if getattr(s, k) is not None) for s in parse_trackers(names)
        ]

    assert scored_as("psotrack:default,camshift,iou-linker,hog-linker,knn,mog2,gt") == [
        "single+multi+masks",
        "single",
        "multi",
        "multi",
        "masks",
        "masks",
        "single+multi",
    ]
    with pytest.raises(ValueError, match="unknown tracker 'foo'"):
        parse_tracker("foo")
    with pytest.raises(ParamError, match="particles"):
        parse_tracker("psotrack:default+particles=0")
    with pytest.raises(ParamError, match="preset"):
        parse_tracker("psotrack:nope")


def test_ablation_switches_each_differing_field_alone() -> None:
    paper, default = preset_params("paper"), preset_params("default")
    differing = {
        f.name
        for f in dataclasses.fields(paper)
        if getattr(paper, f.name) != getattr(default, f.name)
    }
    configs = ablation_configs()
    assert configs[0] == ("paper", paper) and configs[-1] == ("default", default)
    switched = set()
    for label, params in configs[1:-1]:
        changed = [
            f.name
            for f in dataclasses.fields(paper)
            if getattr(params, f.name) != getattr(paper, f.name)
        ]
        assert len(changed) == 1 and label.startswith(f"paper+{changed[0]}=")
        assert getattr(params, changed[0]) == getattr(default, changed[0])
        switched.add(changed[0])
    assert switched == differing


def test_iou_linker_births_keeps_ids_and_ends_tracks() -> None:
    linker = IouLinker(min_iou=0.3, birth_frames=2, max_missed_frames=1)
    a = np.array([0.0, 0, 10, 10])
    b = np.array([50.0, 0, 10, 10])
    shift = np.array([1.0, 0, 0, 0])
    assert linker.update(np.array([a, b])) == []  # not yet born
    out = linker.update(np.array([b + shift, a + shift]))  # order of detections does not matter
    assert sorted(out) == [(1, (1.0, 0.0, 10.0, 10.0)), (2, (51.0, 0.0, 10.0, 10.0))]
    assert linker.update(np.array([a + 2 * shift])) == [
        (1, (2.0, 0.0, 10.0, 10.0))
    ]  # 2 missed once
    assert linker.update(np.zeros((0, 4))) == []
    # Track 2 missed twice (> max_missed_frames): a detection there now starts track 3.
    linker.update(np.array([b]))
    assert [i for i, _ in linker.update(np.array([b]))] == [3]


def _clip(frames: list[np.ndarray], gt: np.ndarray, start: int = 0) -> SingleClip:
    b = gt[start]
    box = (float(b[0]), float(b[1]), float(b[2]), float(b[3]))
    return SingleClip("clip", frames, start, box, gt, np.ones(len(gt), bool))


def _moving_square(frames: int = 20, size: tuple[int, int] = (96, 72)) -> SingleClip:
    """A saturated red 16x12 square moving 2 px/frame right over mid grey; its exact boxes."""
    out, boxes = [], []
    for t in range(frames):
        frame = np.full((size[1], size[0], 3), 128, np.uint8)
        x, y = 10 + 2 * t, 30
        frame[y : y + 12, x : x + 16] = (0, 0, 230)
        out.append(frame)
        boxes.append([x, y, 16, 12])
    return _clip(out, np.array(boxes, float))


@pytest.mark.parametrize("name", ["camshift", "meanshift"])
def test_hue_peers_follow_a_coloured_square(name: str) -> None:
    clip = _moving_square()
    s = run_single(parse_tracker(name), clip).scores(clip)
    assert s.precision_20px == 1.0
    assert s.lock_rate >= 0.9


def test_every_single_target_tracker_outputs_the_start_box_then_its_own() -> None:
    """The runner starts each adapter at the clip's start frame: nothing before it, the start
    box (peers) or the tracker's own first box (psotrack) on it, and gt replays the truth."""
    square = _moving_square()
    clip = _clip(square.frames, square.truth_xywh, start=3)
    for name in ("camshift", "mil", "psotrack:default", "gt"):
        boxes = run_single(parse_tracker(name), clip).boxes
        assert boxes[:3] == [None, None, None], name
        assert boxes[3] is not None and len(boxes) == 20, name
        assert np.allclose(boxes[3], clip.box, atol=2.0), (name, boxes[3])
    replay = run_single(parse_tracker("gt"), clip).boxes
    assert [list(b) for b in replay[3:] if b is not None] == clip.truth_xywh[3:].tolist()
    with pytest.raises(ValueError, match="knn is not a single-target tracker"):
        run_single(parse_tracker("knn"), clip)


def test_unknown_and_unavailable_peers() -> None:
    with pytest.raises(ValueError, match="unknown peer"):
        make_peer("goturn")
    assert peer_availability()["mil"] is None
    if peer_availability()["kcf"] is not None:
        with pytest.raises(PeerUnavailable, match="opencv-contrib"):
            make_peer("kcf")


def _write_tiny_mot(folder: Path) -> Path:
    from core.synth import render_scene, tiny_scene, write_mot_gt, write_seqinfo, write_video

    spec = tiny_scene()
    scene = render_scene(spec, seed=0)
    video = write_video(folder / "video.mp4", scene.frames, spec.fps)
    write_mot_gt(folder / "gt" / "gt.txt", scene)
    write_seqinfo(folder / "seqinfo.ini", folder.name, spec, im_dir=video.name, im_ext=video.suffix)
    return folder


def test_end_to_end_report_on_a_generated_clip(tmp_path: Path) -> None:
    clip_dir = _write_tiny_mot(tmp_path / "tiny")
    out = tmp_path / "out"
    options = EvalOptions(
        sweep_particles=(10,), sweep_iterations=(5, 10), seeds=(0,), ablation_fields=("fitness",)
    )
    report = evaluate(
        [clip_dir], "gt,psotrack:default,camshift,iou-linker", out, progress=False, options=options
    )
    seq = report.sequences[0]
    assert seq.name == "tiny" and seq.frames_used == 30
    assert seq.split == "unsplit"  # a generated clip: no README names it
    assert report.splits.counts == {"unsplit": 1}
    auc = {r.tracker: r.mean for r in report.splits.means["single"]["success_auc"]}
    assert auc["gt"] == pytest.approx(20 / 21) and set(auc) == {
        "gt",
        "psotrack:default",
        "camshift",
    }
    # One identity, so the clip is scored as single target as well as multi target.
    assert seq.single["gt"].scores.success_auc == pytest.approx(20 / 21)  # OTB's maximum
    assert seq.single["gt"].scores.precision_20px == 1.0
    gt_multi = seq.multi["gt"].scores
    assert gt_multi.mota == 1.0 and gt_multi.idf1 == 1.0 and gt_multi.hota == pytest.approx(1.0)
    assert set(seq.single) == {"gt", "psotrack:default", "camshift"}
    assert set(seq.multi) == {"gt", "psotrack:default", "iou-linker"}
    # The report's psotrack numbers are those of `psotrack track` on the same frames.
    from core import track_frames
    from core.frames import ArraySource

    clip = load_sequence(clip_dir)
    frames = list(clip.open_frames())
    gt = np.array([f.boxes_xywh[0] for f in clip.truth])
    doc = track_frames(ArraySource(frames), preset_params("default"), init_xywh=tuple(gt[0]))
    tracked = [
        next((tuple(t["box"]) for t in f["tracks"] if t["state"] == "tracked"), None)
        for f in doc["frames"]
    ]
    assert seq.single["psotrack:default"].scores.success_auc == pytest.approx(
        score_single(tracked, gt, np.ones(len(gt), bool)).success_auc, abs=1e-12
    )
    assert [(r.particles, r.iterations) for r in report.sweep] == [(10, 5), (10, 10)]
    assert report.ablation is not None
    assert [r.config for r in report.ablation.rows] == [
        "paper",
        "paper+fitness=discriminative",
        "default",
    ]
    assert set(report.ablation.rows[1].multi) == {"tiny"}
    for name in ("report.md", "report.json", "otb_tiny.png", "speed_accuracy_tiny.png"):
        assert (out / name).is_file(), name
    saved = json.loads((out / "report.json").read_text())
    assert saved["sequences"][0]["single"]["gt"]["success_auc"] == pytest.approx(20 / 21)
    text = (out / "report.md").read_text()
    assert "## Splits: dev vs report" in text and "| tracker | unsplit AUC (1 seq) |" in text
    assert saved["splits"]["sequences"] == {"tiny": "unsplit"}
    assert (
        "| tracker | AUC | P@20 |" in text and "| tracker | MOTA |" in text and "Ablation" in text
    )
    # A stored report reads back into the same report: the same JSON, the same markdown.
    from core.evaluation.report import read_report, render_markdown, report_json

    stored = read_report(out / "report.json")
    assert json.loads(report_json(stored)) == saved
    assert render_markdown(stored) == text


def test_psotrack_locks_on_the_tiny_scene() -> None:
    from core.synth import render_scene, tiny_scene

    scene = render_scene(tiny_scene(), seed=0)
    clip = _clip(list(scene.frames), scene.gt[:, 2:6])
    s = run_single(parse_tracker("psotrack:default"), clip).scores(clip)
    assert s.lock_rate >= 0.9 and s.precision_20px == 1.0 and s.no_box_rate == 0.0


def test_motion_scoring_on_a_generated_cdnet_clip(tmp_path: Path) -> None:
    seq = tmp_path / "cd"
    (seq / "input").mkdir(parents=True)
    (seq / "groundtruth").mkdir()
    for t in range(20):
        frame = np.full((48, 64, 3), 40, np.uint8)
        labels = np.zeros((48, 64), np.uint8)
        x = 5 + 2 * t
        frame[20:30, x : x + 10] = 220
        labels[20:30, x : x + 10] = 255
        cv2.imwrite(str(seq / "input" / f"in{t + 1:06d}.png"), frame)
        cv2.imwrite(str(seq / "groundtruth" / f"gt{t + 1:06d}.png"), labels)
    (seq / "temporalROI.txt").write_text("10 20\n")
    clip = load_sequence(seq)
    scores, ms = run_motion(parse_tracker("psotrack:default"), clip)
    assert scores.frames_scored == 11  # frames 10..20, 1-based
    assert scores.tp + scores.fn == 11 * 100  # every moving pixel of the scored frames
    assert scores.tp + scores.fp + scores.fn + scores.tn == 11 * 48 * 64
    assert scores.recall > 0.5
    step = run_motion(parse_tracker("psotrack:default"), clip, frame_step=5)[0]
    assert step.frames_scored == 3  # frames 10, 15, 20
    assert ms >= 0
    for name in ("knn", "mog2"):  # OpenCV's raw subtractors, scored the same way
        peer, _ = run_motion(parse_tracker(name), clip)
        assert peer.frames_scored == 11 and peer.tp + peer.fn == 11 * 100
        assert peer.fp == 0 and peer.recall > 0.4, (name, peer)  # MOG2 absorbs the square's
        # trailing half within its 5-frame stay (1/min(2n, 500) learns fast early): recall 0.47


@pytest.mark.parametrize("name", ["knn", "mog2"])
def test_motion_peers_count_their_shadow_label_as_background(name: str) -> None:
    from core.evaluation.peers import BackgroundSubtractorPeer

    background = np.full((48, 64, 3), (120, 140, 160), np.uint8)
    peer = BackgroundSubtractorPeer(name)
    for _ in range(30):
        peer.apply(background)  # KNN calls everything foreground in its first frame
    frame = background.copy()
    frame[10:30, 5:25] = (0.7 * background[10:30, 5:25]).astype(
        np.uint8
    )  # a shadow: same colour, darker
    frame[10:30, 35:55] = (20, 230, 20)  # an object
    mask = peer.apply(frame)
    assert set(np.unique(mask).tolist()) == {0, 255}
    assert mask[10:30, 5:25].max() == 0  # labelled 127 (shadow) by OpenCV: background here
    assert mask[10:30, 35:55].min() == 255 and np.count_nonzero(mask) == 400


def test_cli_exit_codes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from server.cli import main

    def main_eval(args: list[str]) -> int:
        return main(["eval", *args])

    assert main_eval([str(tmp_path / "missing"), "--out", str(tmp_path / "o"), "--quick"]) == 2
    assert "psotrack eval: error:" in (err := capsys.readouterr().err)
    assert "no such file or folder" in err
    clip_dir = _write_tiny_mot(tmp_path / "tiny")
    assert main_eval([str(clip_dir), "--trackers", "nope", "--out", str(tmp_path / "o")]) == 2
    assert "unknown tracker 'nope'" in capsys.readouterr().err
    assert (
        main_eval(
            [str(clip_dir), "--trackers", "gt,camshift", "--out", str(tmp_path / "o"), "--quick"]
        )
        == 0
    )
    err = capsys.readouterr().err
    assert "psotrack eval: unsplit mean AUC (1 seq): gt 0.952" in err
    assert "psotrack eval: unsplit mean MOTA/IDF1 (1 seq): gt 1.000/1.000" in err
    assert (tmp_path / "o" / "report.md").is_file()


def test_each_identity_of_a_mot_clip_is_a_single_target_clip_over_its_span(
    tmp_path: Path,
) -> None:
    seq = tmp_path / "crowd"
    (seq / "img1").mkdir(parents=True)
    for i in range(8):
        cv2.imwrite(str(seq / "img1" / f"{i + 1:06d}.jpg"), np.full((24, 32, 3), 10 * i, np.uint8))
    (seq / "gt").mkdir()
    rows = [f"{f},1,{f},2,5,6,1,-1,-1,-1" for f in range(1, 9)]  # id 1 in frames 1-8
    rows += ["3,2,1,1,4,4,1,-1,-1,-1", "4,2,2,1,4,4,0,-1,-1,-1", "6,2,3,1,4,4,1,-1,-1,-1"]
    rows += ["5,3,1,1,4,4,1,-1,-1,-1"]  # id 3: one frame, under min_frames
    (seq / "gt" / "gt.txt").write_text("\n".join(rows) + "\n")
    sequence = load_sequence(seq)
    clips = identity_clips(sequence, load_frames(sequence), min_frames=3)
    assert [c.name for c in clips] == [f"{sequence.name}#1", f"{sequence.name}#2"]
    one, two = clips
    assert len(one.frames) == 8 and one.box == (1.0, 2.0, 5.0, 6.0) and one.truth_valid.all()
    # Id 2 from MOT frame 3 to 6: frame 4 is conf 0 (not scored), frame 5 has no box.
    assert len(two.frames) == 4 and two.start == 0 and two.box == (1.0, 1.0, 4.0, 4.0)
    assert two.truth_valid.tolist() == [True, False, False, True]
    assert float(two.frames[0][0, 0, 0]) == pytest.approx(20, abs=2)  # MOT frame 3's image
