"""The synthetic scenes' ground truth agrees with their pixels, and the writers round-trip."""

from __future__ import annotations

import configparser
import dataclasses
import hashlib
from pathlib import Path

import cv2
import numpy as np
import pytest
from support import REPO

from core.synth import (
    _HEAD_BGR,
    GENERATED_SETTINGS,
    GT_COLUMNS,
    Distractor,
    Mover,
    Occluder,
    SceneSpec,
    dancer_mask,
    make_background,
    mot_gt_rows,
    occlusion_scene,
    render_scene,
    settings_in,
    three_movers_scene,
    tiny_scene,
    walker_mask,
    write_mot_gt,
    write_seqinfo,
    write_video,
)

RED, YELLOW, BLUE, PINK = (35, 35, 205), (35, 205, 235), (200, 95, 25), (120, 50, 235)
SAMPLES = REPO / "samples"


def colour_mask(frame: np.ndarray, *colours: tuple[int, int, int]) -> np.ndarray:
    """Pixels exactly equal to one of `colours` (scenes rendered with noise_sigma=0)."""
    mask = np.zeros(frame.shape[:2], bool)
    for c in colours:
        mask |= np.all(frame == np.array(c, np.uint8), axis=2)
    return mask


def box_mask(shape: tuple[int, ...], box: np.ndarray | tuple[float, ...]) -> np.ndarray:
    x, y, w, h = (int(v) for v in box)
    mask = np.zeros(shape[:2], bool)
    mask[y : y + h, x : x + w] = True
    return mask


def noiseless(spec: SceneSpec) -> SceneSpec:
    return dataclasses.replace(spec, noise_sigma=0.0)


def test_tiny_scene_mover_colours_fill_exactly_the_gt_box() -> None:
    spec = tiny_scene()
    body, patch = spec.movers[0].body_bgr, spec.movers[0].patch_bgr
    scene = render_scene(noiseless(spec), seed=0)
    assert scene.frames.shape == (30, 120, 160, 3) and scene.frames.dtype == np.uint8
    assert scene.gt.shape == (30, len(GT_COLUMNS))
    for t in range(30):
        (row,) = scene.gt_at(t)
        assert row[1] == 1 and row[6] == 1.0
        mask = colour_mask(scene.frames[t], body, patch)
        # Inside the box every pixel is the body or patch colour; outside, none is.
        np.testing.assert_array_equal(mask, box_mask(mask.shape, row[2:6]))


def test_tiny_scene_moves_at_constant_velocity() -> None:
    spec = tiny_scene()
    track = render_scene(noiseless(spec), seed=0).track(1)
    mover = spec.movers[0]
    centres = track[:, 2:4] + track[:, 4:6] / 2
    expected = np.array(mover.start_xy) + np.outer(np.arange(30), mover.velocity_px_per_frame)
    assert np.abs(centres - expected).max() <= 1.0  # whole-pixel boxes
    assert 1.0 <= np.hypot(*mover.velocity_px_per_frame) <= 6.0


def test_occluder_hides_the_mover_and_visibility_counts_pixels() -> None:
    # A 20x10 mover at x = 10 + 2t, y = 30; a 30-wide plate at x in [40, 70).
    mover = Mover(1, RED, YELLOW, (20, 10), (20, 35), (2.0, 0.0))
    plate = Occluder((40, 20, 30, 40), text_lines=("AB",))
    spec = SceneSpec(120, 80, 40, movers=(mover,), occluders=(plate,), noise_sigma=0.0)
    scene = render_scene(spec, seed=0)
    for t in range(40):
        (row,) = scene.gt_at(t)
        x0 = 10 + 2 * t
        assert tuple(row[2:6]) == (x0, 30, 20, 10)  # the box does not shrink behind the plate
        hidden_cols = max(0, min(x0 + 20, 70) - max(x0, 40))
        assert row[6] == pytest.approx((20 - hidden_cols) / 20)
        mask = colour_mask(scene.frames[t], RED, YELLOW)
        expected = box_mask(mask.shape, row[2:6]) & ~box_mask(mask.shape, plate.box_xywh)
        np.testing.assert_array_equal(mask, expected)
    vis = scene.track(1)[:, 6]
    assert vis[0] == 1.0 and vis[15] == 0.0  # x0 = 40: wholly behind the plate
    # Dark text is drawn on the plate, and stays inside it.
    plate_px = scene.frames[0][20:60, 40:70]
    assert (plate_px.max(axis=2) < 80).any()
    outside = ~box_mask(scene.frames[0].shape, plate.box_xywh)
    assert not (colour_mask(scene.frames[0], plate.text_bgr) & outside).any()


def test_image_border_clips_the_box_and_lowers_visibility() -> None:
    # Enters from the left: full box x = -30 + 3t, 30 wide.
    mover = Mover(1, RED, YELLOW, (30, 20), (-25, 40), (3.0, 0.0), first_frame=2)
    spec = SceneSpec(100, 80, 25, movers=(mover,), noise_sigma=0.0)
    scene = render_scene(spec, seed=0)
    assert len(scene.gt_at(0)) == 0 and len(scene.gt_at(2)) == 0  # not alive / wholly outside
    partly = 0
    for t in range(3, 25):
        x0 = -40 + 3 * (t - 2)
        inside = min(x0 + 30, 100) - max(x0, 0)
        if inside <= 0:
            assert len(scene.gt_at(t)) == 0
            continue
        (row,) = scene.gt_at(t)
        assert tuple(row[2:6]) == (max(x0, 0), 30, inside, 20)
        assert row[6] == pytest.approx(inside / 30)
        partly += inside < 30
    assert partly >= 5


def test_a_later_mover_covers_an_earlier_one() -> None:
    below = Mover(1, RED, YELLOW, (20, 20), (30, 30))
    above = Mover(2, BLUE, PINK, (20, 20), (40, 30))  # overlaps the right half of mover 1
    scene = render_scene(SceneSpec(80, 60, 1, movers=(below, above), noise_sigma=0.0), seed=0)
    rows = {int(r[1]): r for r in scene.gt_at(0)}
    assert rows[1][6] == pytest.approx(0.5) and rows[2][6] == 1.0
    assert colour_mask(scene.frames[0], RED, YELLOW).sum() == 200


def test_size_change_and_last_frame() -> None:
    mover = Mover(1, RED, YELLOW, (20, 40), (50, 50), size_change_pct=50.0, last_frame=10)
    track = render_scene(SceneSpec(120, 120, 20, movers=(mover,), noise_sigma=0.0), seed=0).track(1)
    assert track[:, 0].tolist() == list(range(11))
    assert tuple(track[0, 4:6]) == (20, 40) and tuple(track[-1, 4:6]) == (30, 60)


def test_occlusion_scene_hides_the_target_mid_clip() -> None:
    spec = occlusion_scene(320, 240, 60)  # a smaller version keeps the story
    assert len(spec.movers) == 1 and len(spec.occluders) == 1
    vis = render_scene(noiseless(spec), seed=0).track(1)[:, 6]
    assert len(vis) == 60
    assert vis[:10].min() == 1.0 and vis[-10:].min() == 1.0
    hidden = np.flatnonzero(vis == 0.0)
    assert len(hidden) >= 3 and 20 <= hidden.mean() <= 40


def test_three_movers_scene_story() -> None:
    spec = three_movers_scene()
    assert [m.mover_id for m in spec.movers] == [1, 2, 3]
    assert len({m.body_bgr for m in spec.movers}) == 3
    for m in spec.movers:
        assert 30 <= max(m.size_wh) <= 90 and 2 <= np.hypot(*m.velocity_px_per_frame) <= 6
    scene = render_scene(noiseless(three_movers_scene(320, 240, 60)), seed=0)
    min_vis = {i: scene.track(i)[:, 6].min() for i in (1, 2, 3)}
    assert min_vis[1] == 0.0 and min_vis[2] == 1.0  # only mover 1 goes behind the plate


def test_background_does_not_share_the_movers_hues() -> None:
    spec = three_movers_scene(320, 240, 1)
    plain = render_scene(dataclasses.replace(spec, movers=(), occluders=(), distractors=()), seed=0)
    assert plain.frames[0].std() > 8  # textured, not flat
    hsv = cv2.cvtColor(plain.frames[0], cv2.COLOR_BGR2HSV).reshape(-1, 3).astype(int)
    assert hsv[:, 1].max() < 128  # no strongly saturated background pixel
    coloured = hsv[hsv[:, 1] >= 30]
    for m in spec.movers:
        for bgr in (m.body_bgr, m.patch_bgr):
            hue = int(cv2.cvtColor(np.uint8([[bgr]]), cv2.COLOR_BGR2HSV)[0, 0, 0])
            gap = np.minimum(np.abs(coloured[:, 0] - hue), 180 - np.abs(coloured[:, 0] - hue))
            assert (gap <= 10).mean() < 0.01, (m.mover_id, bgr)  # 20 degrees either side


def test_noise_is_fresh_per_frame_and_seeded() -> None:
    spec = dataclasses.replace(tiny_scene(), movers=(), noise_sigma=3.0)
    a, b = render_scene(spec, seed=1), render_scene(spec, seed=1)
    np.testing.assert_array_equal(a.frames, b.frames)
    diff = a.frames[1].astype(float) - a.frames[0].astype(float)
    assert diff.std() == pytest.approx(3.0 * np.sqrt(2), rel=0.1)
    c = render_scene(spec, seed=2)
    assert not np.array_equal(a.frames, c.frames)


def test_distractors_are_drawn_under_movers() -> None:
    spot = Distractor((20, 20, 30, 30), (200, 190, 30))
    mover = Mover(1, RED, YELLOW, (10, 10), (35, 35))
    frame = render_scene(
        SceneSpec(80, 60, 1, movers=(mover,), distractors=(spot,), noise_sigma=0), seed=0
    ).frames[0]
    assert colour_mask(frame, spot.bgr).sum() == 30 * 30 - 100


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"width": 4}, "width"),
        ({"frames": 0}, "frames"),
        ({"fps": 0.0}, "fps"),
        ({"noise_sigma": -1.0}, "noise_sigma"),
    ],
)
def test_scene_spec_errors_name_the_parameter(kwargs: dict[str, float], name: str) -> None:
    base = {"width": 64, "height": 48, "frames": 5}
    with pytest.raises(ValueError, match=name):
        SceneSpec(**(base | kwargs))  # type: ignore[arg-type]


def test_mover_errors_name_the_parameter() -> None:
    with pytest.raises(ValueError, match="mover_id"):
        Mover(0, RED, YELLOW, (10, 10), (5, 5))
    with pytest.raises(ValueError, match="body_bgr"):
        Mover(1, (0, 0, 300), YELLOW, (10, 10), (5, 5))
    with pytest.raises(ValueError, match="last_frame"):
        Mover(1, RED, YELLOW, (10, 10), (5, 5), first_frame=5, last_frame=2)
    twins = (Mover(1, RED, YELLOW, (10, 10), (5, 5)), Mover(1, BLUE, PINK, (10, 10), (5, 5)))
    with pytest.raises(ValueError, match="distinct"):
        SceneSpec(64, 48, 5, movers=twins)


def test_write_video_reads_back_with_frame_count_and_size(tmp_path: Path) -> None:
    scene = render_scene(tiny_scene(), seed=0)
    path = write_video(tmp_path / "clip.mp4", scene.frames, 25.0)
    capture = cv2.VideoCapture(str(path))
    decoded = []
    while True:
        ok, frame = capture.read()
        if not ok:
            break
        decoded.append(frame)
    capture.release()
    assert len(decoded) == 30
    assert decoded[0].shape == (120, 160, 3)
    # Lossy, but the same picture.
    assert np.abs(decoded[10].astype(float) - scene.frames[10]).mean() < 8


def test_write_mot_gt_parses_back_to_the_same_boxes(tmp_path: Path) -> None:
    mover = Mover(1, RED, YELLOW, (20, 10), (20, 35), (2.0, 0.0))
    other = Mover(2, BLUE, PINK, (12, 12), (90, 10), (0.0, 1.0), first_frame=3)
    plate = Occluder((40, 20, 30, 40))
    scene = render_scene(
        SceneSpec(120, 80, 40, movers=(mover, other), occluders=(plate,), noise_sigma=0.0), seed=0
    )
    path = write_mot_gt(tmp_path / "gt" / "gt.txt", scene)
    rows = np.loadtxt(path, delimiter=",", ndmin=2)
    assert rows.shape == (len(scene.gt), 9)
    np.testing.assert_array_equal(rows[:, 0], scene.gt[:, 0] + 1)  # frames from 1
    np.testing.assert_array_equal(rows[:, 1:6], scene.gt[:, 1:6])
    np.testing.assert_allclose(rows[:, 8], scene.gt[:, 6], atol=1e-5)
    np.testing.assert_array_equal(rows[:, 6], (scene.gt[:, 6] >= 0.25).astype(float))
    assert set(rows[:, 7]) == {1.0}
    assert (rows[:, 6] == 0).any() and (rows[:, 6] == 1).any()
    assert path.read_text().splitlines() == mot_gt_rows(scene)


def test_write_seqinfo(tmp_path: Path) -> None:
    spec = tiny_scene()
    path = write_seqinfo(tmp_path / "seqinfo.ini", "tiny", spec, im_dir="video.mp4", im_ext=".mp4")
    parser = configparser.ConfigParser()
    parser.read(path)
    seq = parser["Sequence"]
    assert seq["name"] == "tiny" and seq["imDir"] == "video.mp4" and seq["imExt"] == ".mp4"
    assert (int(seq["seqLength"]), int(seq["imWidth"]), int(seq["imHeight"])) == (30, 160, 120)
    assert float(seq["frameRate"]) == 25.0


def test_committed_samples_match_the_generator() -> None:
    # The ground truth does not depend on the noise, so a noiseless render is enough.
    for name, make in (("occlusion", occlusion_scene), ("three_movers", three_movers_scene)):
        folder = SAMPLES / name
        scene = render_scene(noiseless(make()), seed=0)
        assert (folder / "gt" / "gt.txt").read_text().splitlines() == mot_gt_rows(scene)
        capture = cv2.VideoCapture(str(folder / "video.mp4"))
        assert int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) == 150
        assert (
            int(capture.get(cv2.CAP_PROP_FRAME_WIDTH)),
            int(capture.get(cv2.CAP_PROP_FRAME_HEIGHT)),
        ) == (640, 480)
        capture.release()
    assert sum(p.stat().st_size for p in SAMPLES.rglob("*") if p.is_file()) < 2 * 1024 * 1024


# ---------------------------------------------------------------------------------------
# Generator variety and the generated settings

# sha256 prefixes of the renders before SceneSpec grew texture, shape, pattern and light
# fields: with their defaults, the original scenes must stay byte-identical.
ORIGINAL_RENDERS = {
    "occlusion_scene": (occlusion_scene, 1, "b53fc28df8058683", "c11c6a4efa48cfb2"),
    "tiny_scene": (tiny_scene, 0, "feeaa84e97771da6", "25d1548496d6a686"),
}
SMALL = {"width": 160, "height": 120}  # tests render the settings small: layouts are fractions


def _sha(array: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(array).tobytes()).hexdigest()[:16]


@pytest.mark.parametrize("name", sorted(ORIGINAL_RENDERS))
def test_default_fields_render_the_original_scenes_byte_identical(name: str) -> None:
    make, seed, frames_sha, gt_sha = ORIGINAL_RENDERS[name]
    scene = render_scene(make(), seed=seed)
    assert (_sha(scene.frames), _sha(scene.gt)) == (frames_sha, gt_sha)


def test_settings_split_into_tuning_and_held_out() -> None:
    held_out = settings_in("held_out")
    assert sum(g.kind == "occlusion" for g in held_out) >= 4
    assert sum(g.kind == "multi" for g in held_out) >= 2
    assert settings_in("tuning") and len(settings_in("all")) == len(GENERATED_SETTINGS)
    assert {g.name for g in held_out}.isdisjoint(g.name for g in settings_in("tuning"))
    with pytest.raises(ValueError, match="split must be"):
        settings_in("test")  # type: ignore[arg-type]


@pytest.mark.parametrize("name", sorted(GENERATED_SETTINGS))
def test_every_setting_renders_with_boxes_inside_the_frame(name: str) -> None:
    setting = GENERATED_SETTINGS[name]
    spec = setting.spec(0, **SMALL, frames=40)
    scene = render_scene(noiseless(spec), seed=0)
    x, y, w, h = scene.gt[:, 2:6].T
    assert (x >= 0).all() and (y >= 0).all() and (w >= 1).all() and (h >= 1).all()
    assert (x + w <= spec.width).all() and (y + h <= spec.height).all()
    assert len(np.unique(scene.gt[:, 1])) == (len(spec.movers) if setting.kind == "multi" else 1)
    # Seeds give different renders of the same design.
    other = setting.spec(1, **SMALL, frames=40)
    assert other.background_seed != spec.background_seed
    assert setting.spec(0, **SMALL, frames=40) == spec


@pytest.mark.parametrize(
    "name", sorted(g.name for g in settings_in("all") if g.kind == "occlusion")
)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_occlusion_settings_hide_the_target_then_show_it_again(name: str, seed: int) -> None:
    setting = GENERATED_SETTINGS[name]
    frames = min(setting.frames, 60)
    spec = setting.spec(seed, width=setting.width // 4, height=setting.height // 4, frames=frames)
    track = render_scene(noiseless(spec), seed=0).track(1)
    vis = track[:, 6]
    assert len(track) == frames and vis[0] == 1.0  # the tracker starts on a whole target
    low = int(vis.argmin())
    assert vis[low] <= setting.hidden_to + 0.05  # a few pixels' slack at a quarter size
    assert vis[low] < 0.5
    assert (vis[low:] == 1.0).any()  # visible again after


def test_crossing_movers_boxes_overlap_and_look_alike() -> None:
    spec = GENERATED_SETTINGS["crossing_lookalikes"].spec(0, **SMALL, frames=60)
    scene = render_scene(noiseless(spec), seed=0)
    overlaps = 0
    for t in range(spec.frames):
        a, b = scene.gt_at(t)[:, 2:6]
        ix = min(a[0] + a[2], b[0] + b[2]) - max(a[0], b[0])
        iy = min(a[1] + a[3], b[1] + b[3]) - max(a[1], b[1])
        overlaps += ix > 0 and iy > 0
    assert overlaps >= 3
    first, second = spec.movers
    assert np.abs(np.subtract(first.body_bgr, second.body_bgr)).max() <= 40  # both red bodies


def test_light_ramp_scales_mean_brightness_by_the_promised_factor() -> None:
    setting = GENERATED_SETTINGS["light_ramp"]
    spec = setting.spec(0, **SMALL, frames=30)
    assert spec.light_ramp == pytest.approx(0.55)
    frames = render_scene(noiseless(spec), seed=0).frames.astype(np.float64)
    assert frames[-1].mean() / frames[0].mean() == pytest.approx(0.55, rel=0.03)
    # Linear in between, and the ground truth does not depend on the light.
    assert frames[15].mean() / frames[0].mean() == pytest.approx(spec.light_gain(15), rel=0.03)
    flat = dataclasses.replace(spec, light_ramp=1.0)
    np.testing.assert_array_equal(
        render_scene(noiseless(flat), seed=0).gt, render_scene(noiseless(spec), seed=0).gt
    )


def test_growing_setting_grows_and_the_fast_one_is_fast() -> None:
    track = render_scene(noiseless(GENERATED_SETTINGS["growing_bar"].spec(0)), seed=0).track(1)
    assert track[-1, 4] / track[0, 4] == pytest.approx(2.2, rel=0.05)
    fast = GENERATED_SETTINGS["fast_mover"].spec(0).movers[0]
    assert np.hypot(*fast.velocity_px_per_frame) >= 9.0


def test_striped_mover_and_occluder_styles_draw_what_they_say() -> None:
    stripes = Mover(1, RED, YELLOW, (20, 16), (40, 30), pattern="stripes", stripe_px=4)
    bar = Occluder((70, 0, 10, 80), plate_bgr=(90, 90, 90), style="plain")
    wall = Occluder(
        (90, 40, 30, 60),
        plate_bgr=(90, 110, 150),
        text_bgr=(200, 200, 200),
        style="bricks",
        brick_px=6,
    )
    spec = SceneSpec(120, 80, 1, movers=(stripes,), occluders=(bar, wall), noise_sigma=0.0)
    frame = render_scene(spec, seed=0).frames[0]
    # Rows 22-25 body, 26-29 patch, 30-33 body, 34-37 patch.
    assert (
        colour_mask(frame[22:26, 30:50], RED).all()
        and colour_mask(frame[26:30, 30:50], YELLOW).all()
    )
    assert colour_mask(frame[34:38, 30:50], YELLOW).all()
    assert colour_mask(frame[:, 70:80], (90, 90, 90)).all()  # a plain bar, no text
    wall_px = frame[40:80, 90:120]
    assert (
        colour_mask(wall_px, (200, 200, 200)).any() and colour_mask(wall_px, (90, 110, 150)).any()
    )
    assert colour_mask(
        frame[40:41, 90:120], (200, 200, 200)
    ).all()  # a mortar line tops each brick row


def test_background_texture_fields() -> None:
    coarse = make_background(160, 120, seed=3, block_px=48, luma_range=(0.9, 1.1)).astype(float)
    fine = make_background(160, 120, seed=3, block_px=4, luma_range=(0.4, 1.6)).astype(float)
    assert coarse.std() < fine.std()
    assert np.abs(np.diff(coarse, axis=1)).mean() < np.abs(np.diff(fine, axis=1)).mean()
    grey = make_background(160, 120, seed=3, palette="grey").astype(int)
    assert np.abs(grey[..., 0] - grey[..., 2]).max() <= 1  # no hue


@pytest.mark.parametrize(
    ("cls", "kwargs", "name"),
    [
        (SceneSpec, {"width": 64, "height": 64, "frames": 2, "bg_block_px": 2}, "bg_block_px"),
        (
            SceneSpec,
            {"width": 64, "height": 64, "frames": 2, "bg_luma_range": (1.2, 0.8)},
            "bg_luma_range",
        ),
        (SceneSpec, {"width": 64, "height": 64, "frames": 2, "bg_palette": "pink"}, "bg_palette"),
        (SceneSpec, {"width": 64, "height": 64, "frames": 2, "light_ramp": 0.0}, "light_ramp"),
        (
            Mover,
            {
                "mover_id": 1,
                "body_bgr": RED,
                "patch_bgr": YELLOW,
                "size_wh": (4, 4),
                "start_xy": (0, 0),
                "pattern": "dots",
            },
            "pattern",
        ),
        (
            Mover,
            {
                "mover_id": 1,
                "body_bgr": RED,
                "patch_bgr": YELLOW,
                "size_wh": (4, 4),
                "start_xy": (0, 0),
                "stripe_px": 0,
            },
            "stripe_px",
        ),
        (Occluder, {"box_xywh": (0, 0, 4, 4), "style": "glass"}, "style"),
        (Occluder, {"box_xywh": (0, 0, 4, 4), "brick_px": 1}, "brick_px"),
    ],
)
def test_new_fields_are_validated_with_the_parameter_name(
    cls: type, kwargs: dict, name: str
) -> None:
    with pytest.raises(ValueError, match=name):
        cls(**kwargs)


def test_setting_seed_must_be_non_negative() -> None:
    with pytest.raises(ValueError, match="seed"):
        GENERATED_SETTINGS["pole"].spec(-1)


def test_bench_generated_writes_mot_folders_the_evaluator_splits(tmp_path: Path) -> None:
    import importlib.util

    from core.evaluation.datasets import load_sequence
    from core.evaluation.splits import sequence_split

    module_path = REPO / "benchmarks" / "bench_generated.py"
    module_spec = importlib.util.spec_from_file_location("bench_generated", module_path)
    assert module_spec is not None and module_spec.loader is not None
    bench = importlib.util.module_from_spec(module_spec)
    module_spec.loader.exec_module(bench)
    folder = bench.write_setting(GENERATED_SETTINGS["pole"], 3, tmp_path, frames=6)
    bench.write_readme(tmp_path)
    assert folder == tmp_path / "held_out" / "pole_s3"
    sequence = load_sequence(folder)
    assert (sequence.kind, sequence.frame_count, sequence.name) == ("multi", 6, "pole_s3")
    assert sequence_split(folder) == "held_out"


def test_walker_mask_parts_reach_every_side_of_the_box_at_any_stride() -> None:
    w, h = 20, 56  # head 8 rows x 10 px; torso rows 8-28 (round(0.52 * 56) = 29); legs 8 px wide
    apart, together = walker_mask(w, h, 1.0), walker_mask(w, h, 0.0)
    for labels in (apart, together):
        assert (labels[0] > 0).any() and (labels[-1] > 0).any()  # top and bottom rows
        assert (labels[:, 0] > 0).any() and (labels[:, -1] > 0).any()  # left and right
        np.testing.assert_array_equal(labels[:8, 5:15], 1)
        assert not labels[:8, :5].any() and not labels[:8, 15:].any()
        np.testing.assert_array_equal(labels[8:29], 2)
    # Apart: the legs at the box's sides, a 4 px gap of background between them.
    np.testing.assert_array_equal(apart[29:, :8], 3)
    np.testing.assert_array_equal(apart[29:, 12:], 3)
    assert not apart[29:, 8:12].any()
    # Together: both legs in the middle 16 columns, background at the bottom corners.
    np.testing.assert_array_equal(together[29:, 2:18], 3)
    assert not together[29:, :2].any() and not together[29:, 18:].any()


def test_a_walker_fills_its_gt_box_and_a_passer_by_has_no_rows() -> None:
    walker = Mover(
        1, BLUE, YELLOW, (12, 36), (40, 60), (2.0, 0.0), (0.0, 1.0), 8.0, pattern="walker"
    )
    passer = Mover(2, RED, PINK, (12, 36), (120, 40), (-2.0, 0.0), pattern="walker", in_truth=False)
    spec = SceneSpec(160, 120, 12, movers=(passer, walker), noise_sigma=0.0)
    scene = render_scene(spec, seed=0)
    assert set(scene.gt[:, 1]) == {1}  # the passer-by is drawn but has no ground truth
    for t in range(spec.frames):
        frame = scene.frames[t]
        (row,) = scene.gt_at(t)
        ours = colour_mask(frame, BLUE, YELLOW, _HEAD_BGR)
        ours[:, 90:] = False  # the passer-by (x >= 92) has the same head colour
        ys, xs = np.nonzero(ours)
        drawn = (xs.min(), ys.min(), xs.max() - xs.min() + 1, ys.max() - ys.min() + 1)
        assert drawn == tuple(row[2:6].astype(int))
        assert row[6] == 1.0  # whole, although the background shows between its legs
        assert colour_mask(frame, RED, PINK).sum() > 0


@pytest.mark.parametrize("name", ["small_walker_pole", "far_walkers_tree"])
def test_small_walker_settings_are_deterministic_and_the_box_is_where_the_target_is(
    name: str,
) -> None:
    setting = GENERATED_SETTINGS[name]
    assert setting.split == "tuning" and (setting.width, setting.height) == (768, 576)
    spec = setting.spec(2, frames=40)
    assert spec == setting.spec(2, frames=40) and spec != setting.spec(3, frames=40)
    np.testing.assert_array_equal(
        render_scene(spec, seed=2).frames[::13], render_scene(spec, seed=2).frames[::13]
    )
    target = spec.movers[-1]
    assert target.mover_id == 1 and target.pattern == "walker" and target.in_truth
    assert 12 <= target.size_wh[0] <= 24 and 38 <= target.size_wh[1] <= 66  # small and upright
    assert spec.jpeg_quality > 0 and spec.blur_sigma_px > 0
    # The target's pixels are what differs from the same scene without it: their extent is
    # the gt box whenever the target is wholly visible.
    plain = dataclasses.replace(spec, noise_sigma=0.0, blur_sigma_px=0.0, jpeg_quality=0)
    scene = render_scene(plain, seed=0)
    without = render_scene(dataclasses.replace(plain, movers=spec.movers[:-1]), seed=0)
    checked = 0
    for row in scene.track(1):
        if row[6] < 1.0:
            continue
        t = int(row[0])
        ys, xs = np.nonzero(np.any(scene.frames[t] != without.frames[t], axis=2))
        drawn = (xs.min(), ys.min(), xs.max() - xs.min() + 1, ys.max() - ys.min() + 1)
        assert drawn == tuple(row[2:6].astype(int))
        checked += 1
    assert checked >= 20


def test_blur_and_jpeg_change_the_pixels_not_the_truth() -> None:
    spec = dataclasses.replace(tiny_scene(), noise_sigma=0.0)
    clean = render_scene(spec, seed=0)
    soft = render_scene(dataclasses.replace(spec, blur_sigma_px=1.0, jpeg_quality=40), seed=0)
    np.testing.assert_array_equal(clean.gt, soft.gt)
    difference = np.abs(clean.frames.astype(int) - soft.frames.astype(int))
    assert 0 < difference.mean() < 10
    with pytest.raises(ValueError, match="blur_sigma_px"):
        dataclasses.replace(spec, blur_sigma_px=-1.0)
    with pytest.raises(ValueError, match="jpeg_quality"):
        dataclasses.replace(spec, jpeg_quality=101)


@pytest.mark.parametrize("name", sorted(GENERATED_SETTINGS))
def test_every_setting_draws_its_movers_exactly_in_their_gt_boxes(name: str) -> None:
    # Against the same scene rendered without movers (same light, no noise): the pixels that
    # differ are the movers' visible pixels, so they lie in the gt boxes and each box holds
    # as many as its visibility says (a box no other box overlaps). Blur and JPEG spread pixels
    # and passers-by have no rows by design, so both are left out here (tested on their own);
    # a walker or dancer fills only part of its box (exact extents: the figure tests below).
    # A moving camera shifts the empty scene's background alike.
    spec = noiseless(GENERATED_SETTINGS[name].spec(1, **SMALL, frames=40))
    spec = dataclasses.replace(
        spec, blur_sigma_px=0.0, jpeg_quality=0, movers=tuple(m for m in spec.movers if m.in_truth)
    )
    scene = render_scene(spec, seed=0)
    empty = render_scene(dataclasses.replace(spec, movers=()), seed=0)
    full = {m.mover_id: m for m in spec.movers}
    checked = 0
    for t in range(0, spec.frames, 3):
        drawn = np.any(scene.frames[t] != empty.frames[t], axis=2)
        rows = scene.gt_at(t)
        in_boxes = np.zeros(drawn.shape, bool)
        for row in rows:
            in_boxes |= box_mask(drawn.shape, row[2:6])
        assert not (drawn & ~in_boxes).any(), f"frame {t}: mover pixels outside every gt box"
        for i, row in enumerate(rows):
            others = [r for j, r in enumerate(rows) if j != i]
            mask = box_mask(drawn.shape, row[2:6])
            if any((mask & box_mask(drawn.shape, r[2:6])).any() for r in others):
                continue
            box = full[int(row[1])].box_at(t, spec.frames)
            assert box is not None
            count = np.count_nonzero(drawn & mask)
            if full[int(row[1])].pattern in ("walker", "dancer"):  # fills part of its box
                assert (count > 0) == (row[6] > 0) and count <= box[2] * box[3]
            else:
                assert count == round(row[6] * box[2] * box[3])
            checked += 1
    assert checked >= spec.frames // 3


def test_a_pausing_mover_stands_still_then_goes_on_where_it_stopped() -> None:
    mover = Mover(1, RED, YELLOW, (10, 8), (20, 30), (2.0, 1.0), pause_at=5, pause_frames=4)
    boxes = [mover.box_at(t, 20) for t in range(20)]
    assert boxes[5] == boxes[6] == boxes[9]  # still from s = 5 for 4 frames
    x5, x10 = boxes[5][0], boxes[10][0]
    assert x10 - x5 == 2  # one step on after the pause, at the same speed
    with pytest.raises(ValueError, match="pause_at"):
        Mover(1, RED, YELLOW, (10, 8), (20, 30), pause_frames=-1)


def test_light_flicker_and_cloud_follow_light_gain() -> None:
    spec = SceneSpec(
        64, 48, 40, noise_sigma=0.0, light_flicker=0.2, light_flicker_period_frames=20.0
    )
    frames = render_scene(spec, seed=0).frames.astype(np.float64)
    assert spec.light_gain(5) == pytest.approx(1.2) and spec.light_gain(15) == pytest.approx(0.8)
    for t in (5, 15, 25):
        assert frames[t].mean() / frames[0].mean() == pytest.approx(spec.light_gain(t), rel=0.02)
    cloud = GENERATED_SETTINGS["tree_cloud"].spec(0)
    gains = [cloud.light_gain(t) for t in range(cloud.frames)]
    assert gains[0] == pytest.approx(1.0) and gains[-1] == pytest.approx(1.0, abs=1e-9)
    assert min(gains) == pytest.approx(0.75, abs=0.01)  # dims, then passes
    rising = GENERATED_SETTINGS["fence_rising_light"].spec(0)
    assert rising.light_gain(rising.frames - 1) == pytest.approx(1.35)
    with pytest.raises(ValueError, match="light_flicker_period_frames"):
        SceneSpec(64, 48, 4, light_flicker=0.1)


def test_open_occluders_let_the_mover_show_between_their_parts() -> None:
    # A fence hides the mover behind its pickets only; what is between them stays visible.
    fence = Occluder((0, 20, 60, 40), plate_bgr=(200, 200, 200), style="fence", brick_px=6)
    mover = Mover(1, RED, RED, (40, 20), (30, 40))
    spec = SceneSpec(60, 60, 1, movers=(mover,), occluders=(fence,), noise_sigma=0.0)
    scene = render_scene(spec, seed=0)
    frame, vis = scene.frames[0], scene.gt[0, 6]
    assert 0.2 < vis < 0.6
    assert colour_mask(frame, RED).sum() == round(vis * 40 * 20)
    tree = Occluder((0, 0, 60, 60), style="tree")
    crown_only = render_scene(
        dataclasses.replace(spec, occluders=(tree,), movers=(Mover(1, RED, RED, (6, 4), (3, 3)),)),
        seed=0,
    )
    assert crown_only.gt[0, 6] == 1.0  # the crown is an ellipse: its corner shows the mover


# ---------------------------------------------------------------------------------------
# Greyscale, a deforming figure and a moving camera

CAMERA_SETTINGS = ["grey_dancer", "grey_walkers", "drift_occluder"]


def test_dancer_mask_deforms_by_a_fifth_or_more_with_its_feet_on_the_floor() -> None:
    w = h = 120
    widths, heights = [], []
    for phase in np.linspace(0, 4 * np.pi, 48):
        labels, (x0, y0) = dancer_mask(w, h, float(phase))
        assert set(np.unique(labels)) == {0, 1, 2, 3}  # background, skin, torso, legs
        assert y0 + labels.shape[0] == h  # the feet stay on the canvas's bottom row
        assert x0 >= 0 and x0 + labels.shape[1] <= w
        # Cropped to the figure: every side of the box touches it.
        assert labels[0].any() and labels[-1].any() and labels[:, 0].any() and labels[:, -1].any()
        widths.append(labels.shape[1])
        heights.append(labels.shape[0])
    assert max(widths) / min(widths) >= 1.4  # +-20 % or more around the middle
    assert max(heights) / min(heights) >= 1.08  # the knees bend
    with pytest.raises(ValueError, match="pattern"):
        Mover(1, RED, YELLOW, (10, 10), (5, 5), pattern="robot")  # type: ignore[arg-type]


@pytest.mark.parametrize("name", CAMERA_SETTINGS)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_camera_settings_box_is_exactly_the_drawn_target_in_the_shifted_picture(
    name: str, seed: int
) -> None:
    # The target's pixels are what differs from the same scene (same camera path) without it:
    # whenever it is wholly visible their extent is the gt box, although the camera moved.
    setting = GENERATED_SETTINGS[name]
    assert setting.split == "tuning" and setting.kind in ("single", "occlusion")
    spec = setting.spec(seed, frames=60)
    camera = spec.camera_offsets_px()
    assert 2.5 <= np.hypot(camera[:, 0], camera[:, 1]).max() <= 11.0  # drifts a few to ~10 px
    assert not np.allclose(camera, np.round(camera))  # sub-pixel
    plain = dataclasses.replace(spec, noise_sigma=0.0, blur_sigma_px=0.0, jpeg_quality=0)
    scene = render_scene(plain, seed=0)
    without = render_scene(
        dataclasses.replace(plain, movers=tuple(m for m in spec.movers if m.mover_id != 1)),
        seed=0,
    )
    checked = 0
    for row in scene.track(1)[::3]:
        if row[6] < 1.0:
            continue
        t = int(row[0])
        ys, xs = np.nonzero(np.any(scene.frames[t] != without.frames[t], axis=2))
        drawn = (xs.min(), ys.min(), xs.max() - xs.min() + 1, ys.max() - ys.min() + 1)
        assert drawn == tuple(row[2:6].astype(int)), f"frame {t}"
        checked += 1
    assert checked >= 8


def test_the_camera_shifts_the_background_by_its_sub_pixel_offset() -> None:
    spec = SceneSpec(
        160,
        120,
        40,
        noise_sigma=0.0,
        bg_block_px=6,
        camera_drift_px=6.0,
        camera_jitter_px=0.5,
        camera_seed=7,
    )
    camera = spec.camera_offsets_px()
    assert np.hypot(*(camera - camera[0]).T).max() > 4.0
    frames = render_scene(spec, seed=0).frames
    first = cv2.cvtColor(frames[0], cv2.COLOR_BGR2GRAY).astype(np.float32)

    def error(now: np.ndarray, shift: np.ndarray) -> float:
        """Mean grey difference of `now` from frame 0 moved by `shift`, inside a 15 px border."""
        moved = cv2.warpAffine(first, np.float32([[1, 0, shift[0]], [0, 1, shift[1]]]), (160, 120))
        return float(np.abs(moved - now)[15:-15, 15:-15].mean())

    for t in (10, 25, 39):
        now = cv2.cvtColor(frames[t], cv2.COLOR_BGR2GRAY).astype(np.float32)
        expected = camera[t] - camera[0]
        at_expected = error(now, expected)
        assert at_expected < 1.5
        for step in ((0.4, 0), (-0.4, 0), (0, 0.4), (0, -0.4)):  # a sub-pixel minimum there
            assert error(now, expected + np.array(step)) > at_expected, (t, step)
    still = SceneSpec(160, 120, 5)
    assert not still.camera_offsets_px().any()
    with pytest.raises(ValueError, match="camera_drift_px"):
        SceneSpec(64, 48, 4, camera_drift_px=-1.0)
    with pytest.raises(ValueError, match="camera_jitter_px"):
        SceneSpec(64, 48, 4, camera_jitter_px=9.0)


def test_greyscale_frames_have_three_equal_channels_after_noise_and_jpeg() -> None:
    spec = dataclasses.replace(tiny_scene(), greyscale=True, jpeg_quality=50, blur_sigma_px=0.8)
    frames = render_scene(spec, seed=3).frames
    np.testing.assert_array_equal(frames[..., 0], frames[..., 1])
    np.testing.assert_array_equal(frames[..., 0], frames[..., 2])
    colour = render_scene(dataclasses.replace(spec, greyscale=False), seed=3)
    np.testing.assert_array_equal(render_scene(spec, seed=3).gt, colour.gt)  # truth unchanged
    assert (colour.frames[..., 0] != colour.frames[..., 2]).any()
