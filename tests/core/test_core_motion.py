"""Motion detection on synthetic frames with known masks: shadows, a moving square, ghosts."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from core.motion import (
    MotionDetector,
    chroma,
    chroma_moving,
    global_gain,
    gradient_correlation,
    median_of,
    shadow_mask,
)
from core.params import PRESETS, ParamError, make_params

H, W = 120, 160


def textured(
    rng: np.random.Generator, shape: tuple[int, int], *, mean: float, spread: float
) -> np.ndarray:
    """A smooth random texture of one low-saturation grey-green, (H, W, 3) uint8."""
    noise = cv2.GaussianBlur(rng.normal(0.0, 1.0, shape).astype(np.float32), (0, 0), 1.5)
    noise /= noise.std() + 1e-6
    tint = np.array([0.9, 1.0, 0.95], np.float32)
    return np.clip((mean + spread * noise)[..., None] * tint, 0, 255).astype(np.uint8)


def shadow_args(**changes: float) -> dict[str, float]:
    p = make_params(changes)
    return dict(
        alpha=p.shadow_alpha,
        beta=p.shadow_beta,
        sat=p.shadow_sat,
        hue=p.shadow_hue,
        texture=p.shadow_texture,
        flat_grad=p.shadow_flat_grad,
        window_px=p.shadow_window_px,
    )


@pytest.fixture
def shadow_scene() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Background, frame, and the known shadow and person masks (bool)."""
    rng = np.random.default_rng(1)
    background = textured(rng, (H, W), mean=150, spread=25)
    frame = background.copy()
    shade = np.zeros((H, W), bool)
    shade[30:90, 10:60] = True  # a flat darkening: the background's texture at 60 %
    frame[shade] = (background[shade] * 0.6).astype(np.uint8)
    person = np.zeros((H, W), bool)
    person[20:100, 95:135] = True  # dark, unsaturated, with a texture of its own
    frame[person] = textured(rng, (H, W), mean=85, spread=20)[person]
    return background, frame, shade, person


def inner(mask: np.ndarray, px: int = 4) -> np.ndarray:
    """The mask without a border of `px` (windows there straddle the edge)."""
    return cv2.erode(mask.astype(np.uint8), np.ones((2 * px + 1,) * 2, np.uint8)) > 0


def test_shadow_test_removes_a_flat_darkening_and_keeps_a_dark_textured_person(shadow_scene):
    background, frame, shade, person = shadow_scene
    candidates = (shade | person).astype(np.uint8) * 255
    shadow = shadow_mask(frame, background, candidates, **shadow_args())
    assert shadow[inner(shade)].mean() > 0.95
    assert shadow[inner(person)].mean() < 0.05
    assert not shadow[~(shade | person)].any()  # only candidates are ever shadow


def test_colour_alone_deletes_the_dark_person_too(shadow_scene):
    # Why the texture test is there: the person passes Cucchiara's colour test.
    background, frame, shade, person = shadow_scene
    candidates = (shade | person).astype(np.uint8) * 255
    shadow = shadow_mask(frame, background, candidates, **shadow_args(shadow_texture=-1))
    assert shadow[inner(person)].mean() > 0.5


def test_gradient_correlation_is_one_under_a_scaling_and_where_both_are_flat():
    rng = np.random.default_rng(2)
    grey = cv2.cvtColor(textured(rng, (H, W), mean=120, spread=30), cv2.COLOR_BGR2GRAY)
    ncc = gradient_correlation((grey * 0.5).astype(np.uint8), grey, window_px=7, flat_grad=0.0)
    assert np.median(ncc) > 0.95
    flat = np.full((H, W), 90, np.uint8)
    assert np.all(gradient_correlation(flat, flat, window_px=7, flat_grad=1.0) == 1.0)
    other = cv2.cvtColor(textured(rng, (H, W), mean=120, spread=30), cv2.COLOR_BGR2GRAY)
    assert abs(np.median(gradient_correlation(other, grey, window_px=7, flat_grad=0.0))) < 0.3


def square_clip(
    rng: np.random.Generator, frames: int, box_at, colour=(250, 200, 250)
) -> tuple[list[np.ndarray], list]:
    """Noisy textured background with a square of `colour` (BGR) at box_at(t) = (x, y, side) or
    None."""
    background = textured(rng, (H, W), mean=120, spread=20).astype(np.float32)
    out, boxes = [], []
    for t in range(frames):
        frame = background + rng.normal(0, 2.0, background.shape).astype(np.float32)
        box = box_at(t)
        if box is not None:
            x, y, side = box
            frame[y : y + side, x : x + side] = colour
        out.append(np.clip(frame, 0, 255).astype(np.uint8))
        boxes.append(box)
    return out, boxes


@pytest.mark.parametrize(
    "changes", [{}, {"shadow_removal": True}, {"detector": "knn", "shadow_removal": True}]
)
def test_detector_finds_a_moving_square_within_a_few_px(changes):
    rng = np.random.default_rng(3)
    frames, boxes = square_clip(rng, 40, lambda t: (10 + 3 * t, 50, 20) if t >= 10 else None)
    detector = MotionDetector(make_params(changes))
    for t, frame in enumerate(frames):
        found = detector.apply(frame)
        if t >= 20:
            assert len(found) == 1, f"frame {t}: {found.boxes_xywh}"
            x, y, side = boxes[t]
            assert np.abs(found.boxes_xywh[0] - (x, y, side, side)).max() <= 3, f"frame {t}"
    assert detector.foreground_mask is not None and detector.changed_mask is not None


def test_the_papers_running_average_finds_the_square_with_a_trail():
    # Rate 0.05: a pixel the square covered for 7 frames keeps 30 % of it, so a trail follows.
    rng = np.random.default_rng(3)
    frames, boxes = square_clip(rng, 40, lambda t: (10 + 3 * t, 50, 20) if t >= 10 else None)
    detector = MotionDetector(make_params(preset="paper"))
    for t, frame in enumerate(frames):
        found = detector.apply(frame)
        if t >= 20:
            assert len(found) == 1, f"frame {t}: {found.boxes_xywh}"
            bx, by, bw, bh = found.boxes_xywh[0]
            x, y, side = boxes[t]
            assert abs(by - y) <= 3 and abs(bh - side) <= 3 and abs(bx + bw - (x + side)) <= 3, (
                f"frame {t}"
            )


def test_median_bootstrap_drops_an_object_that_moves_from_frame_1():
    rng = np.random.default_rng(4)
    # Present from frame 0 at x = 10, moving 3 px/frame: over 30 frames no pixel holds it half
    # the time.
    frames, _ = square_clip(rng, 80, lambda t: (10 + 3 * t, 50, 16) if 10 + 3 * t < W else None)
    params = make_params(
        {"detector": "knn", "bg_init": "median", "bg_init_frames": 30, "ghost_frames": 0}
    )
    detector = MotionDetector(params)
    for t, frame in enumerate(frames):
        found = detector.apply(frame)
        if t >= 30:
            left = [b for b in found.boxes_xywh if b[0] < 60]  # where it was in the first frames
            assert not left, f"frame {t}: ghost {left}"


def test_an_object_that_leaves_leaves_no_lasting_ghost():
    rng = np.random.default_rng(5)
    # Still from frame 0 until frame 40 (so it is in any first-frames background), then gone.
    frames, _ = square_clip(rng, 90, lambda t: (60, 40, 24) if t < 40 else None)
    params = make_params(
        {"detector": "knn", "bg_init": "median", "bg_init_frames": 30, "ghost_frames": 10}
    )
    detector = MotionDetector(params)
    ghost_frames = []
    for t, frame in enumerate(frames):
        if len(detector.apply(frame)):
            ghost_frames.append(t)
    assert all(t < 40 + params.ghost_frames + 3 for t in ghost_frames), ghost_frames


def test_ghost_masking_lets_an_object_through_that_crosses_the_ghost():
    rng = np.random.default_rng(6)

    def box_at(t: int):
        if t < 40:
            return (60, 40, 24)  # baked in, then leaves at frame 40
        if t >= 70:
            return (20 + 2 * (t - 70), 42, 20)  # later crosses where it was
        return None

    frames, _ = square_clip(rng, 100, box_at)
    for t in range(70, 100):  # a different object: the first is still in KNN's model there
        x, y, side = box_at(t)
        frames[t][y : y + side, x : x + side] = (30, 160, 40)
    params = make_params(
        {"detector": "knn", "bg_init": "median", "bg_init_frames": 30, "ghost_frames": 10}
    )
    detector = MotionDetector(params)
    for t, frame in enumerate(frames):
        found = detector.apply(frame)
        if t in (85, 90, 95):
            assert len(found) >= 1, f"frame {t}: the crossing object was masked out"


def test_new_parameters_are_validated_and_the_paper_preset_keeps_its_detector():
    with pytest.raises(ParamError, match="shadow_alpha"):
        make_params({"shadow_alpha": 1.5})
    with pytest.raises(ParamError, match="bg_init"):
        make_params({"bg_init": "mode"})
    paper = PRESETS["paper"]
    assert (paper.detector, paper.bg_init, paper.shadow_removal, paper.ghost_frames) == (
        "running_average",
        "average",
        False,
        0,
    )


def test_global_gain_is_the_lights_change_not_a_movers() -> None:
    rng = np.random.default_rng(0)
    background = rng.integers(40, 220, (120, 160)).astype(np.float32)
    frame = background * 0.7
    frame[20:60, 30:80] = 255  # a bright mover on a fifth of the frame
    assert global_gain(frame.astype(np.uint8), background) == pytest.approx(0.7, abs=0.01)
    assert global_gain(np.zeros((8, 8), np.uint8), np.zeros((8, 8), np.float32)) == 1.0


@pytest.mark.parametrize("light", [{"light_ramp": 1.4}, {"light_ramp": 0.6}])
def test_light_compensation_keeps_a_changing_light_out_of_the_mask(light: dict) -> None:
    from core.synth import SceneSpec, render_scene

    scene = render_scene(SceneSpec(160, 120, 60, background_seed=4, **light), seed=0)
    foreground = {}
    for on in (False, True):
        detector = MotionDetector(make_params({"light_compensation": on}))
        masks = [detector.apply(frame).foreground_mask for frame in scene.frames]
        foreground[on] = max(np.count_nonzero(m) for m in masks) / masks[0].size
    assert foreground[False] > 0.05  # a 40 % light change outruns a 0.005 running average
    assert foreground[True] == 0.0


@pytest.mark.parametrize("size", [1, 2, 7, 8, 19199, 19200])
def test_median_of_is_numpys_median_to_the_last_bit(size: int) -> None:
    rng = np.random.default_rng(size)
    for _ in range(20):
        ratios = rng.integers(0, 256, size).astype(np.float32) / rng.integers(17, 256, size).astype(
            np.float32
        )
        assert median_of(ratios) == float(np.median(ratios))
    assert median_of(np.array([3.0, 1.0, 2.0, 10.0])) == 2.5


def test_chroma_moving_is_a_colour_change_apart_from_the_brightness() -> None:
    background = chroma(np.full((1, 3, 3), 100, np.uint8))
    image = chroma(np.array([[[130, 130, 130], [160, 40, 100], [100, 100, 100]]], np.uint8))
    # An even brightening is no colour change; (+60, -60, 0) around a mean of 0 is 60.
    assert chroma_moving(image, background, 59.5).tolist() == [[0, 255, 0]]
    assert chroma_moving(image, background, 60.5).tolist() == [[0, 0, 0]]


def test_chroma_difference_finds_a_colour_of_its_backgrounds_grey_level() -> None:
    # Grey 106 is the grey level of BGR (200, 80, 120) (0.114, 0.587, 0.299): the grey
    # difference is under 1, the colour change 200 - 133.3 = 66.7 > fg_threshold 25.
    background = np.full((H, W, 3), 106, np.uint8)
    frame = background.copy()
    frame[40:80, 60:100] = (200, 80, 120)
    found = {}
    for on in (False, True):
        detector = MotionDetector(make_params({"chroma_difference": on}))
        for _ in range(6):
            detector.apply(background)
        detections = detector.apply(frame)
        found[on] = [box.tolist() for box in detections.boxes_xywh]
    assert found[False] == []
    assert found[True] == [[60.0, 40.0, 40.0, 40.0]]
