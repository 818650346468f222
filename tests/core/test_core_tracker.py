"""The tracker on generated clips with known boxes; parameters; frame sources; the CLI."""

import json
import subprocess
import sys
import threading

import numpy as np
import pytest

from core import (
    ArraySource,
    ParamError,
    ParamFeed,
    Tracker,
    VideoError,
    make_params,
    open_frames,
    preset_params,
    results_to_mot,
    track_frames,
)
from core.boxes import iou_xywh
from core.synth import occlusion_scene, render_scene, three_movers_scene, tiny_scene, write_video


@pytest.fixture(scope="module")
def occlusion():
    return render_scene(occlusion_scene(320, 240, 80), seed=1)


def _truth(scene, mover_id=1):
    rows = scene.track(mover_id)
    return {int(r[0]): (r[2:6], r[6]) for r in rows}


def _locked_share(doc, truth) -> float:
    hits = []
    for frame in doc["frames"]:
        box, visibility = truth.get(frame["frame"], (None, 0.0))
        if box is None or visibility < 0.25:  # mostly hidden frames are not scored
            continue
        tracked = [t for t in frame["tracks"] if t["state"] == "tracked"]
        hits.append(bool(tracked) and iou_xywh(np.array(tracked[0]["box"]), box) >= 0.5)
    return float(np.mean(hits))


def test_default_preset_is_lost_while_hidden_and_reacquires_after_an_occlusion(occlusion) -> None:
    truth = _truth(occlusion)
    doc = track_frames(
        ArraySource(occlusion.frames), preset_params("default"), init_xywh=tuple(truth[0][0])
    )
    # Measured 0.84 on this render: while a quarter or more of the target's colours still show
    # in its predicted box it is taken as partly hidden and moves on its prediction; wholly
    # hidden it is lost, and found again once mostly out (the hue model held 0.93).
    assert _locked_share(doc, truth) >= 0.8
    hidden = [f for f in doc["frames"] if truth[f["frame"]][1] == 0.0]
    assert hidden and all(
        f["tracks"][0]["state"] == "lost" for f in hidden
    )  # lost, not a wrong box
    after = [f for f in doc["frames"] if f["frame"] > hidden[-1]["frame"] + 15]
    boxes = [(f["tracks"][0], truth[f["frame"]][0]) for f in after]
    assert boxes and all(
        t["state"] == "tracked" and iou_xywh(np.array(t["box"]), b) >= 0.5 for t, b in boxes
    )


def test_paper_preset_collapses_the_window_as_measured(occlusion) -> None:
    # The paper's fitness alone favours sub-windows; this pins the documented failure.
    truth = _truth(occlusion)
    doc = track_frames(
        ArraySource(occlusion.frames), preset_params("paper"), init_xywh=tuple(truth[0][0])
    )
    w0, h0 = truth[0][0][2:]
    w, h = doc["frames"][20]["tracks"][0]["box"][2:]
    assert w * h < 0.7 * w0 * h0


def test_same_seed_same_results_and_results_document_shape(occlusion) -> None:
    init = tuple(_truth(occlusion)[0][0])
    frames = ArraySource(occlusion.frames[:20])
    a = track_frames(frames, preset_params("default"), init_xywh=init)
    b = track_frames(frames, preset_params("default"), init_xywh=init)
    assert a["frames"] == b["frames"]
    c = track_frames(frames, make_params({"seed": 5}), init_xywh=init)
    assert c["frames"] != a["frames"]
    assert a["video"] == {"name": "frames", "frames": 20, "width": 320, "height": 240, "fps": 25.0}
    assert a["tracks"] == [{"id": 1, "first_frame": 0, "last_frame": 19}]
    assert a["complete"] is True and a["param_changes"][0]["frame"] == 0
    json.dumps(a)  # plain JSON
    mot = results_to_mot(a).splitlines()
    assert len(mot) == 20 and mot[0].startswith("1,1,") and mot[0].endswith(",-1,-1,-1")


def test_multi_target_finds_the_movers_with_unique_ids() -> None:
    # A render of the three-movers scene (640x480: three movers, one through the text block,
    # one entering from the edge), scored with IDF1 against its exact ground truth.
    from core.evaluation.datasets import FrameTruth
    from core.evaluation.metrics import FramePrediction, score_multi
    from core.synth import MOT_MIN_VISIBILITY

    scene = render_scene(three_movers_scene(), seed=1)
    doc = track_frames(ArraySource(scene.frames), preset_params("default"))
    ids = [t["id"] for t in doc["tracks"]]
    assert len(ids) == len(set(ids))
    truth, predictions = [], []
    for index, frame in enumerate(doc["frames"]):
        rows = scene.gt_at(index)
        truth.append(
            FrameTruth(rows[:, 1].astype(np.int64), rows[:, 2:6], rows[:, 6] < MOT_MIN_VISIBILITY)
        )
        predictions.append(
            FramePrediction.from_pairs(
                [(t["id"], t["box"]) for t in frame["tracks"] if t["state"] == "tracked"]
            )
        )
    scores = score_multi(predictions, truth)
    assert scores.idf1 >= 0.8
    assert scores.id_switches <= 1


def test_param_feed_applies_from_the_next_frame_and_is_recorded() -> None:
    scene = render_scene(tiny_scene(), seed=0)
    init = tuple(scene.track(1)[0][2:6])
    feed = ParamFeed(preset_params("default"))
    seen = []

    def on_frame(update, _frame):
        seen.append(update.params.particles)
        if update.index == 4:
            feed.post({"particles": 7, "shift_px": 30})

    doc = track_frames(
        ArraySource(scene.frames),
        preset_params("default"),
        init_xywh=init,
        feed=feed,
        on_frame=on_frame,
    )
    assert seen[:5] == [24] * 5 and seen[5:] == [7] * (len(seen) - 5)
    assert doc["param_changes"][1] == {"frame": 5, "params": {"particles": 7, "shift_px": 30.0}}
    # The swarm of frame 5 has 7 particles.
    with pytest.raises(ParamError, match=r"particles must be int in \[1, 500\], got 0"):
        feed.post({"particles": 0, "shift_px": 1})
    assert feed.current.shift_px == 30.0  # nothing half-applied


def test_param_feed_is_safe_across_threads() -> None:
    feed = ParamFeed(preset_params("default"))
    threads = [
        threading.Thread(target=lambda v=v: feed.post({"particles": v})) for v in range(1, 30)
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert feed.take() is not None and feed.take() is None


@pytest.mark.parametrize(("preset", "reach"), [("paper", "shift_px"), ("default", "search_radius")])
def test_swarm_trace_widens_with_its_reach(preset: str, reach: str) -> None:
    scene = render_scene(tiny_scene(), seed=0)
    init = tuple(scene.track(1)[0][2:6])
    spreads = []
    for shift in (3.0, 25.0) if reach == "shift_px" else (0.1, 1.0):
        tracker = Tracker(
            make_params({reach: shift, "particles": 24}, preset=preset),
            frame_size=(160, 120),
            init_xywh=init,
        )
        tracker.update(scene.frames[0])
        trace = tracker.update(scene.frames[1]).swarms[0]
        assert trace.positions_xywh.shape == (tracker.params.iterations + 1, 24, 4)
        spreads.append(trace.positions_xywh[0, :, 0].std())
    assert spreads[1] > 3 * spreads[0]


def test_parameters_are_validated_with_their_range() -> None:
    with pytest.raises(ParamError, match="unknown parameter 'swarm'"):
        make_params({"swarm": 3})
    with pytest.raises(ParamError, match=r"inertia must be float in \[0, 1.5\], got 9"):
        make_params({"inertia": 9})
    with pytest.raises(ParamError, match="topology must be one of 'global', 'ring'"):
        make_params({"topology": "star"})
    with pytest.raises(ParamError, match="preset must be one of"):
        preset_params("fast")
    assert make_params({"particles": "40"}).particles == 40
    assert (
        preset_params("paper").particles == 20 and preset_params("paper").fitness == "bhattacharyya"
    )


def test_core_imports_no_web_code() -> None:
    code = (
        "import sys, core, core.evaluation; bad = [m for m in ('fastapi', 'pydantic', 'viser', "
        "'uvicorn', 'server') if m in sys.modules]; print(bad)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert out.strip() == "[]"


def test_frame_sources(tmp_path) -> None:
    scene = render_scene(tiny_scene(frames=12), seed=0)
    video = write_video(tmp_path / "clip.mp4", scene.frames, 25.0)
    source = open_frames(video)
    assert (source.info.frames, source.info.width, source.info.height) == (12, 160, 120)
    frames = list(source)
    assert len(frames) == 12 and frames[0].shape == (120, 160, 3)
    assert np.abs(source.read(7).astype(int) - frames[7].astype(int)).mean() < 1.0
    folder = tmp_path / "seq" / "img"
    folder.mkdir(parents=True)
    import cv2

    for i, frame in enumerate(scene.frames[:5]):
        cv2.imwrite(str(folder / f"{i + 1:04d}.png"), frame)
    seq = open_frames(tmp_path / "seq")
    assert seq.info.frames == 5 and np.array_equal(seq.read(2), scene.frames[2])
    (tmp_path / "bad.mp4").write_text("not a video")
    with pytest.raises(VideoError, match="not a readable video"):
        open_frames(tmp_path / "bad.mp4")
    with pytest.raises(VideoError, match="no such file"):
        open_frames(tmp_path / "missing.mp4")


def _cli(*args: str):
    return subprocess.run(
        [sys.executable, "-m", "server.cli", *args], capture_output=True, text=True
    )


def test_track_cli_end_to_end(tmp_path) -> None:
    scene = render_scene(tiny_scene(frames=20), seed=0)
    video = write_video(tmp_path / "clip.mp4", scene.frames, 25.0)
    x, y, w, h = scene.track(1)[0][2:6]
    result = _cli(
        "track",
        str(video),
        "--init",
        f"{x},{y},{w},{h}",
        "--json",
        str(tmp_path / "r.json"),
        "--mot",
        str(tmp_path / "r.txt"),
        "--set",
        "particles=16",
    )
    assert result.returncode == 0, result.stderr
    assert "20 frames, 1 tracks" in result.stdout
    doc = json.loads((tmp_path / "r.json").read_text())
    assert doc["params"]["particles"] == 16
    last = doc["frames"][-1]["tracks"][0]
    assert iou_xywh(np.array(last["box"]), scene.track(1)[-1][2:6]) >= 0.5
    assert len((tmp_path / "r.txt").read_text().splitlines()) >= 18


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["track", "/nonexistent.mp4"], "no such file"),
        (["track", "{bad}"], "not a readable video"),
        (["track", "{video}", "--set", "particles=0"], "particles must be int in [1, 500]"),
        (["track", "{video}", "--set", "nope=1"], "unknown parameter 'nope'"),
        (["track", "{video}", "--init", "1,2,3"], "--init must be X,Y,W,H"),
        (["track", "{video}", "--preset", "fast"], "preset must be one of"),
    ],
)
def test_track_cli_refuses_bad_input_with_exit_2(tmp_path, args, message) -> None:
    video = write_video(
        tmp_path / "clip.mp4", render_scene(tiny_scene(frames=3), seed=0).frames, 25.0
    )
    (tmp_path / "bad.mp4").write_bytes(b"\x00" * 100)
    args = [a.format(video=video, bad=tmp_path / "bad.mp4") for a in args]
    result = _cli(*args)
    assert result.returncode == 2
    assert message in result.stderr


def test_an_error_mid_clip_keeps_the_frames_tracked_so_far() -> None:
    from core import TrackingError

    scene = render_scene(tiny_scene(frames=10), seed=0)
    frames = list(scene.frames[:6]) + [np.zeros((5, 5, 3), np.uint8)]  # a frame of the wrong size

    class Source:
        info = ArraySource(scene.frames).info

        def __iter__(self):
            return iter(frames)

    with pytest.raises(TrackingError, match="frame must be 160x120") as caught:
        track_frames(Source(), preset_params("default"), init_xywh=tuple(scene.track(1)[0][2:6]))
    partial = caught.value.partial_results
    assert partial["complete"] is False and partial["frames_done"] == 6


def test_a_prediction_far_off_the_frame_still_searches_inside_it() -> None:
    scene = render_scene(tiny_scene(frames=6), seed=0)
    tracker = Tracker(
        make_params({"predict_motion": True}, preset="paper"),
        frame_size=(160, 120),
        init_xywh=tuple(scene.track(1)[0][2:6]),
    )
    tracker.update(scene.frames[0])
    tracker.tracks[0].velocity = np.array([5000.0, -5000.0])  # as after a wild jump
    update = tracker.update(scene.frames[1])
    x, y, w, h = update.swarms[0].search_xywh
    assert w > 0 and h > 0 and 0 <= x < 160 and 0 <= y < 120


# A target that leaves the frame ---------------------------------------------------------


def _leaving_clip(width: int = 160, height: int = 120, frames: int = 30) -> np.ndarray:
    """A red 20x24 block moving 3 px per frame to the right from x = 100, out of the frame."""
    background = np.random.default_rng(0).integers(60, 200, (height, width, 3), dtype=np.uint8)
    clip = np.repeat(background[None], frames, axis=0)
    for index in range(frames):
        x = 100 + 3 * index
        clip[index, 50:74, min(x, width) : min(x + 20, width)] = (30, 40, 220)
    return clip


class _StubTrack:
    def __init__(self, box_xywh, tracked=True) -> None:
        self.track_id, self.fitness, self.tracked = 1, 0.8, tracked
        self._box = np.asarray(box_xywh, dtype=np.float64)

    def box_xywh(self) -> np.ndarray:
        return self._box


def test_a_box_clipped_below_min_visible_px_is_reported_lost() -> None:
    from core.tracker import track_output

    p = preset_params("default")
    assert p.min_visible_px == 2.0
    inside = track_output(_StubTrack([630.0, 100.0, 20.0, 26.6]), (640, 480), p)
    assert inside.state == "tracked" and inside.box_xywh == pytest.approx(
        (630.0, 100.0, 10.0, 26.6)
    )
    # The box: slid off the right edge, clipped to [640, 103.6, 0, 26.6].
    gone = track_output(_StubTrack([645.0, 103.6, 20.0, 26.6]), (640, 480), p)
    assert gone.state == "lost" and gone.box_xywh == pytest.approx((640.0, 103.6, 0.0, 26.6))
    sliver = track_output(_StubTrack([638.5, 100.0, 20.0, 26.6]), (640, 480), p)
    assert sliver.state == "lost" and sliver.box_xywh[2] == pytest.approx(1.5)
    assert (
        track_output(_StubTrack([10.0, -25.0, 20.0, 26.0]), (640, 480), p).state == "lost"
    )  # 1 px high
    assert (
        track_output(_StubTrack([10.0, 10.0, 20.0, 26.0], tracked=False), (640, 480), p).state
        == "lost"
    )
    # 0 turns the check off (the earlier behaviour).
    off = make_params({"min_visible_px": 0})
    assert track_output(_StubTrack([645.0, 103.6, 20.0, 26.6]), (640, 480), off).state == "tracked"
    with pytest.raises(ParamError, match=r"min_visible_px must be float in \[0, 200\]"):
        make_params({"min_visible_px": -1})


def test_a_target_leaving_the_frame_is_lost_once_too_little_of_it_is_inside() -> None:
    clip = _leaving_clip()
    # The paper's preset follows the block to the edge: its last tracked windows there are
    # 5.7 and 4.0 px wide (measured), tracked with min_visible_px 0, lost with 6.
    base = preset_params("paper")
    before = track_frames(
        ArraySource(clip), base.replace({"min_visible_px": 0}), init_xywh=(100, 50, 20, 24)
    )
    after = track_frames(
        ArraySource(clip), base.replace({"min_visible_px": 6}), init_xywh=(100, 50, 20, 24)
    )
    thin = [
        f["frame"]
        for f in before["frames"]
        for t in f["tracks"]
        if t["state"] == "tracked" and t["box"][2] < 6
    ]
    assert thin, "the clip no longer drives the window to the edge"
    for old, new in zip(before["frames"], after["frames"], strict=True):
        for a, b in zip(old["tracks"], new["tracks"], strict=True):
            assert (
                a["box"] == b["box"] and a["fitness"] == b["fitness"]
            )  # tracking itself is unchanged
            want = "lost" if old["frame"] in thin else a["state"]
            assert b["state"] == want
    assert after["tracks"] == [{"id": 1, "first_frame": 0, "last_frame": min(thin) - 1}]
    # The default preset, on the default parameters: no tracked box is ever under 2 px.
    doc = track_frames(ArraySource(clip), preset_params("default"), init_xywh=(100, 50, 20, 24))
    boxes = [t for f in doc["frames"] for t in f["tracks"]]
    assert all(min(t["box"][2:]) >= 2 for t in boxes if t["state"] == "tracked")
    assert boxes[-1]["state"] == "lost"


def test_a_boxed_target_is_searched_in_the_first_frames_light() -> None:
    rng = np.random.default_rng(0)
    first = rng.integers(20, 80, (60, 80, 3)).astype(np.uint8)  # dusk
    tracker = Tracker(make_params({}), frame_size=(80, 60), init_xywh=(10, 10, 20, 20))
    assert tracker._light_normalised(first) is first  # the reference
    dimmed = (first * 0.75).astype(np.uint8)  # a cloud
    back = tracker._light_normalised(dimmed).astype(int)
    assert np.abs(back - first.astype(int)).mean() < 2.0
    slight = (first * 0.97).astype(np.uint8)  # within light_tolerance: as it is
    assert tracker._light_normalised(slight) is slight
    switched = (first * 3).astype(np.uint8)  # lights on, past light_gain_max: a new scene
    assert tracker._light_normalised(switched) is switched


def _locked_share_off_and_on(
    setting: str,
    flag: str,
    *,
    frames: int,
    values: tuple[object, object] = (False, True),
    base: dict[str, object] | None = None,
) -> dict[bool, float]:
    """The locked share of a boxed target on a 320x240 render of a generated setting (seed
    0), with the parameter `flag` at values[0] (key False, off) and values[1] (True, on), the
    others at the default or `base`."""
    from core.synth import GENERATED_SETTINGS

    spec = GENERATED_SETTINGS[setting].spec(0, width=320, height=240, frames=frames)
    scene = render_scene(spec, seed=0)
    truth = _truth(scene)
    locked = {}
    for on in (False, True):
        params = make_params({**(base or {}), flag: values[on]})
        doc = track_frames(ArraySource(scene.frames), params, init_xywh=tuple(truth[0][0]))
        locked[on] = _locked_share(doc, truth)
    return locked


def test_a_target_passing_behind_a_tree_under_a_cloud_is_found_again() -> None:
    locked = _locked_share_off_and_on("tree_cloud", "light_normalise", frames=100)
    assert locked[True] >= 0.9 and locked[True] > locked[False]


def test_a_target_seen_through_the_gaps_of_a_fence_stays_locked() -> None:
    # Pickets hide about half of every cue, under relative_threshold; scaled by the share of
    # object pixels a window shows, the half-hidden target still counts (measured 0.47 -> 0.69).
    locked = _locked_share_off_and_on("fence_rising_light", "hidden_visible_threshold", frames=150)
    assert locked[True] >= locked[False] + 0.1, locked


def test_a_dancer_changing_its_pose_stays_locked_when_its_colours_are_all_there() -> None:
    # Its arms and knees change the look, so every match falls under relative_threshold for
    # frames on end while its box shows all of its colours; taken as hidden, it was lost after
    # hidden_recent_frames without a confident match. A changed look coasts on (measured
    # 0.59 -> 1.0; learn_share 0.9 instead, before look_change_share: 0.80 -> 0.96). The
    # change cue of the first frames puts this render's box elsewhere (0.83 -> 1.0): measured
    # without it.
    locked = _locked_share_off_and_on(
        "grey_dancer",
        "look_change_share",
        frames=100,
        values=(0.0, 0.9),
        base={"start_motion_frames": 0},
    )
    assert locked[True] >= 0.9 and locked[True] >= locked[False] + 0.2, locked


def test_a_target_tracked_through_a_fence_keeps_the_lowered_threshold() -> None:
    # Taken under the lowered threshold, the next frame's match was judged by the plain one
    # and rejected: lost every other frame behind the fence (locked 0.73 at 640x480).
    locked = _locked_share_off_and_on("fence_rising_light", "hidden_visible_carry", frames=150)
    assert locked[True] >= 0.9 and locked[True] >= locked[False] + 0.1, locked
