"""The discriminative target model and its swarm search, against independent computations:
histograms counted pixel by pixel, gradients from numpy, NCC written out, a known optimum."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest
from support import SMALL_MODEL

from core.params import make_params
from core.search import ScaleSearch, frame_features, prior_distance2, run_search
from core.target_model import (
    RegionScorer,
    build_model,
    colour_bin_image,
    colour_likelihood,
    gradient_descriptors,
    orientation_integrals,
)
from core.tracker import Tracker, model_settings

SETTINGS = SMALL_MODEL
# A swarm search of the default's size without a motion prior: the appearance alone decides.
SEARCH = ScaleSearch(
    particles=24,
    iterations=12,
    pso=(0.7298, 1.49618, 1.49618),
    velocity_clamp=0.5,
    topology="global",
    search_radius=1.0,
    scale_step_pct=3.0,
    motion_penalty=0.0,
    motion_penalty_max=0.0,
    widen=1.0,
)


def _scene(seed: int = 0, target_xy: tuple[int, int] = (60, 40)) -> np.ndarray:
    """A grey textured frame with a red/blue striped 20x30 target at `target_xy`."""
    rng = np.random.default_rng(seed)
    frame = rng.integers(90, 140, size=(120, 160, 3), dtype=np.uint8)
    x, y = target_xy
    frame[y : y + 30, x : x + 20] = (30, 30, 200)
    frame[y + 5 : y + 30 : 10, x : x + 20] = (200, 60, 30)
    return frame


def test_colour_bins_are_joint_rgb_quantised() -> None:
    pixel = np.array([[[255, 0, 130]]], np.uint8)  # B, G, R
    # 4 bins per channel: B 255 -> 3, G 0 -> 0, R 130 -> 2; index (b * 4 + g) * 4 + r.
    assert colour_bin_image(pixel, 4)[0, 0] == (3 * 4 + 0) * 4 + 2


def test_colour_likelihood_is_object_over_surround_counts() -> None:
    frame = _scene()
    box = np.array([70.0, 55.0, 20.0, 30.0])  # cx, cy, w, h of the target at (60, 40)
    likelihood = colour_likelihood(frame, box, SETTINGS)
    # Counted pixel by pixel over the object box and the 2x surround (which holds it).
    bins = [
        (int(b) * 4 // 256 * 4 + int(g) * 4 // 256) * 4 + int(r) * 4 // 256
        for b, g, r in frame.reshape(-1, 3)
    ]
    bins_img = np.array(bins).reshape(frame.shape[:2])
    obj = np.bincount(bins_img[40:70, 60:80].ravel(), minlength=64)
    surround = np.bincount(bins_img[25:85, 50:90].ravel(), minlength=64)
    np.testing.assert_allclose(likelihood, (obj + 1) / (surround + 2), rtol=1e-6)
    red = (0 * 4 + 0) * 4 + 3  # (B 30, G 30, R 200)
    assert (
        likelihood[red] > 0.9 and likelihood[(2 * 4 + 2) * 4 + 2] < 0.1
    )  # target vs background grey


def test_orientation_integrals_match_a_direct_sum() -> None:
    rng = np.random.default_rng(1)
    grey = rng.integers(0, 255, size=(24, 32)).astype(np.uint8)
    integrals = orientation_integrals(grey, 9)
    gx = cv2.Sobel(grey, cv2.CV_64F, 1, 0, ksize=3)
    gy = cv2.Sobel(grey, cv2.CV_64F, 0, 1, ksize=3)
    magnitude = np.hypot(gx, gy)
    angle = np.mod(np.arctan2(gy, gx), np.pi)
    index = np.minimum((angle / np.pi * 9).astype(int), 8)
    y1, y2, x1, x2 = 3, 17, 5, 29
    for b in range(9):
        direct = magnitude[y1:y2, x1:x2][index[y1:y2, x1:x2] == b].sum()
        window = (
            integrals[b, y2, x2]
            - integrals[b, y1, x2]
            - integrals[b, y2, x1]
            + integrals[b, y1, x1]
        )
        assert window == pytest.approx(direct, rel=2e-3, abs=1.0)


def test_gradient_descriptor_is_unit_length_and_orders_cells() -> None:
    grey = np.zeros((40, 40), np.uint8)
    grey[:, 20:] = 200  # one vertical edge at x = 20
    integrals = orientation_integrals(grey, 9)
    desc = gradient_descriptors(integrals, np.array([[0, 0, 40, 40], [0, 0, 10, 40]]), 2)
    assert np.linalg.norm(desc[0]) == pytest.approx(1.0)
    assert not desc[1].any()  # a flat window has no gradients: all zero, not NaN
    # The edge is horizontal gradient (orientation bin 0), in every cell touching x = 20.
    assert desc[0].reshape(4, 9)[:, 1:].sum() == pytest.approx(0.0, abs=1e-9)


def test_template_score_is_the_ncc_of_the_window() -> None:
    frame = _scene()
    model = build_model(frame, np.array([60.0, 40.0, 20.0, 30.0]), SETTINGS)
    grey = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
    scorer = RegionScorer(frame, grey, (0, 0, 160, 120), model, SETTINGS, np.array([20.0, 30.0]))
    at_target = scorer.template(np.array([[70.0, 55.0, 20.0, 30.0]]))[0]
    away = scorer.template(np.array([[30.0, 60.0, 20.0, 30.0]]))[0]
    assert at_target == pytest.approx(1.0, abs=0.02) and away < 0.5


def test_appearance_peaks_on_the_target() -> None:
    frame = _scene()
    model = build_model(frame, np.array([60.0, 40.0, 20.0, 30.0]), SETTINGS)
    moved = _scene(seed=2, target_xy=(75, 50))
    grey = cv2.cvtColor(moved, cv2.COLOR_BGR2GRAY)
    scorer = RegionScorer(moved, grey, (0, 0, 160, 120), model, SETTINGS, np.array([20.0, 30.0]))
    xs, ys = np.meshgrid(np.arange(40, 121, 1.0), np.arange(30, 91, 1.0))
    windows = np.column_stack(
        [xs.ravel(), ys.ravel(), np.full(xs.size, 20.0), np.full(xs.size, 30.0)]
    )
    best = windows[np.argmax(scorer.appearance(windows))]
    assert abs(best[0] - 85) <= 1 and abs(best[1] - 65) <= 1  # the target's centre


def test_a_region_over_region_px_max_is_scored_shrunk_and_still_peaks_on_the_target() -> None:
    frame = _scene()
    model = build_model(frame, np.array([60.0, 40.0, 20.0, 30.0]), SETTINGS)
    moved = _scene(seed=2, target_xy=(75, 50))
    grey = cv2.cvtColor(moved, cv2.COLOR_BGR2GRAY)
    region = (0, 0, 160, 120)  # 19200 px
    shrunk = dataclasses.replace(SETTINGS, region_px_max=6000)
    scorer = RegionScorer(moved, grey, region, model, shrunk, np.array([20.0, 30.0]))
    # The colour cue's integral covers about region_px_max pixels, not the region's 19200.
    assert scorer._colour.size == pytest.approx(6000, rel=0.05)
    xs, ys = np.meshgrid(np.arange(40, 121, 1.0), np.arange(30, 91, 1.0))
    windows = np.column_stack(
        [xs.ravel(), ys.ravel(), np.full(xs.size, 20.0), np.full(xs.size, 30.0)]
    )
    best = windows[np.argmax(scorer.appearance(windows))]
    assert abs(best[0] - 85) <= 2 and abs(best[1] - 65) <= 2  # the target's centre
    # The colour share of a window on the target, counted at full resolution, is kept.
    full = RegionScorer(moved, grey, region, model, SETTINGS, np.array([20.0, 30.0]))
    on_target = np.array([[85.0, 65.0, 20.0, 30.0]])
    assert scorer.colour(on_target)[0] == pytest.approx(full.colour(on_target)[0], abs=0.05)


def test_colour_full_resolution_shrinks_the_gradient_cue_alone() -> None:
    frame = _scene()
    model = build_model(frame, np.array([60.0, 40.0, 20.0, 30.0]), SETTINGS)
    moved = _scene(seed=2, target_xy=(75, 50))
    grey = cv2.cvtColor(moved, cv2.COLOR_BGR2GRAY)
    region, wh = (0, 0, 160, 120), np.array([20.0, 30.0])
    shrunk = dataclasses.replace(SETTINGS, region_px_max=6000)
    both = RegionScorer(moved, grey, region, model, shrunk, wh)
    gradient_only = RegionScorer(
        moved, grey, region, model, dataclasses.replace(shrunk, colour_full_resolution=True), wh
    )
    unshrunk = RegionScorer(moved, grey, region, model, SETTINGS, wh)
    assert gradient_only._colour.shape == (121, 161)
    assert gradient_only._gradient.shape == both._gradient.shape
    xs, ys = np.meshgrid(np.arange(40, 121, 3.0), np.arange(30, 91, 3.0))
    windows = np.column_stack(
        [xs.ravel(), ys.ravel(), np.full(xs.size, 20.0), np.full(xs.size, 30.0)]
    )
    # The colour cue is the full-resolution one, the gradient cue the shrunk one, exactly.
    np.testing.assert_array_equal(gradient_only.colour(windows), unshrunk.colour(windows))
    np.testing.assert_array_equal(gradient_only.gradient(windows), both.gradient(windows))


def test_a_model_from_the_whole_frames_features_is_the_model_from_the_boxs_pixels() -> None:
    # The frame's grey levels and colour bins, made once for several tracks and cropped, give
    # each learned model bit for bit, for a box inside the frame and one at its edge.
    frame = _scene()
    features = frame_features(frame, make_params({"rgb_bins": SETTINGS.rgb_bins}))
    for box in (np.array([60.0, 40.0, 20.0, 30.0]), np.array([150.0, 100.0, 20.0, 30.0])):
        own = build_model(frame, box, SETTINGS)
        shared = build_model(
            frame, box, SETTINGS, grey=features.grey, colour_bins=features.colour_bins
        )
        assert np.array_equal(own.colour_likelihood, shared.colour_likelihood)
        assert np.array_equal(own.gradient, shared.gradient)
        assert np.array_equal(own.template, shared.template)


def _edge_texture(seed: int = 0) -> np.ndarray:
    """A 240x320 frame of random blocks 6 px wide: strong edges at every block side."""
    rng = np.random.default_rng(seed)
    blocks = rng.integers(0, 255, size=(40, 54, 3), dtype=np.uint8)
    return cv2.resize(blocks, (324, 240), interpolation=cv2.INTER_NEAREST)[:, :320].copy()


def test_gradient_target_px_scores_the_gradient_at_the_models_scale() -> None:
    frame = _edge_texture()
    box = np.array([100.0, 80.0, 48.0, 72.0])  # size sqrt(48 * 72) = 58.8 px
    coarse = dataclasses.replace(SETTINGS, gradient_target_px=20.0)
    wh = np.array([48.0, 72.0])
    full = RegionScorer(
        frame, None, (0, 0, 320, 240), build_model(frame, box, SETTINGS), SETTINGS, wh
    )
    model = build_model(frame, box, coarse)
    scorer = RegionScorer(frame, None, (0, 0, 320, 240), model, coarse, wh)
    # The gradient integrals cover the region at 20 / 58.8 of its side, the colour's all of it.
    scale = 20.0 / np.sqrt(48 * 72)
    assert scorer._gradient.shape[1:] == (round(240 * scale) + 1, round(320 * scale) + 1)
    assert scorer._colour.shape == (241, 321)
    # The model's own window matches its descriptor (cosine near 1, as at full resolution:
    # the model is shrunk with its surroundings, as the region is), and the same descriptor
    # computed directly on the shrunk grey region agrees.
    on_target = np.array([[124.0, 116.0, 48.0, 72.0]])
    assert scorer.gradient(on_target)[0] == pytest.approx(1.0, abs=0.05)
    assert full.gradient(on_target)[0] == pytest.approx(1.0, abs=0.01)
    grey = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
    small_wh = (round(320 * scale), round(240 * scale))
    small = cv2.resize(grey, small_wh, interpolation=cv2.INTER_AREA)
    fx, fy = small_wh[0] / 320, small_wh[1] / 240
    window = np.rint(np.array([[100 * fx, 80 * fy, 148 * fx, 152 * fy]])).astype(np.int64)
    direct = gradient_descriptors(orientation_integrals(small, 9), window, SETTINGS.gradient_cells)
    assert scorer.gradient(on_target)[0] == pytest.approx(float(direct[0] @ model.gradient))
    # Elsewhere on the texture the descriptor differs.
    away = np.array([[240.0, 60.0, 48.0, 72.0]])
    assert scorer.gradient(away)[0] < 0.9 * scorer.gradient(on_target)[0]


def test_swarm_search_finds_the_known_optimum_and_holds_the_aspect() -> None:
    frame = _scene()
    model = build_model(frame, np.array([60.0, 40.0, 20.0, 30.0]), SETTINGS)
    moved = _scene(seed=3, target_xy=(68, 46))
    search = SEARCH
    outcome = run_search(
        moved,
        cv2.cvtColor(moved, cv2.COLOR_BGR2GRAY),
        np.array([70.0, 55.0]),
        np.array([20.0, 30.0]),
        model,
        SETTINGS,
        search,
        np.random.default_rng(0),
    )
    best = outcome.best_xys[np.argmax(outcome.best_fitness)]
    assert abs(best[0] - 78) <= 1.5 and abs(best[1] - 61) <= 1.5
    assert 0.97 <= best[2] <= 1.03  # the scale moves at most scale_step_pct per frame
    assert outcome.positions_xys.shape == (13, 24, 3)


@pytest.mark.parametrize("region_px_max", [0, 1500])
def test_search_from_the_whole_frames_features_is_the_search_from_the_regions_pixels(
    region_px_max: int,
) -> None:
    # The frame's grey levels and colour bins made once (for several tracks) and cropped are
    # each region's own conversions: the same swarm, fitness and picks to the last bit, for a
    # region inside the frame, scored at full size or shrunk.
    frame = _scene()
    model = build_model(frame, np.array([60.0, 40.0, 20.0, 30.0]), SETTINGS)
    moved = _scene(seed=3, target_xy=(68, 46))
    settings = dataclasses.replace(SETTINGS, region_px_max=region_px_max)
    search = ScaleSearch(
        particles=12,
        iterations=4,
        pso=(0.7298, 1.49618, 1.49618),
        velocity_clamp=0.5,
        topology="global",
        search_radius=0.8,
        scale_step_pct=3.0,
        motion_penalty=3.0,
        motion_penalty_max=0.3,
        widen=1.0,
    )
    features = frame_features(moved, make_params({"rgb_bins": SETTINGS.rgb_bins}))
    assert features.colour_bins.shape == moved.shape[:2]
    outcomes = [
        run_search(
            moved,
            grey,
            np.array([72.0, 57.0]),
            np.array([20.0, 30.0]),
            model,
            settings,
            search,
            np.random.default_rng(5),
            colour_bins=bins,
        )
        for grey, bins in ((None, None), (features.grey, features.colour_bins))
    ]
    own, shared = outcomes
    x1, y1, x2, y2 = own.region_xyxy
    assert x1 > 0 and y1 > 0 and x2 < 160 and y2 < 120  # a crop, not the whole frame
    assert np.array_equal(own.positions_xys, shared.positions_xys)
    assert np.array_equal(own.fitness, shared.fitness)
    assert np.array_equal(own.best_appearance, shared.best_appearance)


def test_motion_prior_distance_is_to_the_segment_back_from_the_prediction() -> None:
    # Predicted at (10, 0), free back to the last centre (0, 0).
    centres = np.array([[5.0, 0.0], [5.0, 3.0], [15.0, 0.0], [-4.0, 0.0], [0.0, -2.0]])
    d2 = prior_distance2(centres, np.array([10.0, 0.0]), (-10.0, 0.0))
    np.testing.assert_allclose(d2, [0.0, 9.0, 25.0, 16.0, 4.0])
    # No segment: the squared distance from the prediction.
    point = prior_distance2(centres, np.array([10.0, 0.0]), (0.0, 0.0))
    np.testing.assert_allclose(point, [25.0, 34.0, 25.0, 196.0, 104.0])


def test_tracker_follows_a_target_and_is_lost_when_it_vanishes() -> None:
    params = make_params({})
    tracker = Tracker(params, frame_size=(160, 120), init_xywh=(60.0, 40.0, 20.0, 30.0))
    tracker.update(_scene(0, (60, 40)))
    for step in range(1, 8):
        update = tracker.update(_scene(step, (60 + 3 * step, 40 + step)))
    assert update.tracks[0].state == "tracked"
    x, y, w, h = update.tracks[0].box_xywh
    assert abs(x - 81) <= 2 and abs(y - 47) <= 2 and w / h == pytest.approx(20 / 30, rel=1e-6)
    blank = np.full((120, 160, 3), 115, np.uint8)
    assert tracker.update(blank).tracks[0].state == "lost"


def test_model_settings_come_from_the_parameters() -> None:
    p = make_params({"rgb_bins": 8, "template_px": 20})
    settings = model_settings(p)
    assert settings.rgb_bins == 8 and settings.template_px == 20
    with pytest.raises(ValueError, match="rgb_bins must be int in"):
        make_params({"rgb_bins": 40})


def test_the_change_cue_adds_the_windows_changed_share_less_its_rings() -> None:
    frame = _scene()
    model = build_model(frame, np.array([60.0, 40.0, 20.0, 30.0]), SETTINGS)
    grey = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
    changed = np.zeros((120, 160), np.float32)
    changed[40:70, 60:80] = 1.0  # the target's pixels changed, nothing else
    weighted = dataclasses.replace(SETTINGS, change_weight=0.5)
    region = (0, 0, 160, 120)
    wh = np.array([20.0, 30.0])
    plain = RegionScorer(frame, grey, region, model, weighted, wh)
    cued = RegionScorer(frame, grey, region, model, weighted, wh, changed=changed)
    windows = np.array(
        [[70.0, 55.0, 20.0, 30.0], [75.0, 55.0, 20.0, 30.0], [30.0, 60.0, 20.0, 30.0]]
    )
    ring = 1.0 + 2.0 * weighted.surround_pct / 100.0
    expected = []
    for cx, cy, w, h in windows:
        inner = changed[int(cy - h / 2) : int(cy + h / 2), int(cx - w / 2) : int(cx + w / 2)]
        y1, y2 = int(round(cy - h * ring / 2)), int(round(cy + h * ring / 2))
        x1, x2 = int(round(cx - w * ring / 2)), int(round(cx + w * ring / 2))
        outer = changed[max(y1, 0) : y2, max(x1, 0) : x2]
        ring_mean = (outer.sum() - inner.sum()) / (outer.size - inner.size)
        expected.append(0.5 * (inner.mean() - ring_mean))
    np.testing.assert_allclose(
        cued.appearance(windows) - plain.appearance(windows), expected, atol=1e-9
    )
    assert expected[0] == pytest.approx(0.5)  # the whole target changed, no ring pixel did


@pytest.mark.parametrize("moving_x", [40, 80])
def test_between_two_look_alikes_the_change_cue_takes_the_one_that_moved(moving_x: int) -> None:
    """The user's box held a still person beside the target (TUD-Stadtmitte): two identical
    targets either side of the prediction; the swarm takes the one whose pixels changed."""
    frame = np.full((120, 160, 3), 115, np.uint8)
    for x in (40, 80):
        frame[45:75, x : x + 20] = (30, 30, 200)
        frame[50:75:10, x : x + 20] = (200, 60, 30)
    model = build_model(frame, np.array([40.0, 45.0, 20.0, 30.0]), SETTINGS)
    changed = np.zeros((120, 160), np.float32)
    changed[45:75, moving_x : moving_x + 20] = 1.0
    search = SEARCH
    outcome = run_search(
        frame,
        cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY),
        np.array([70.0, 60.0]),  # halfway
        np.array([20.0, 30.0]),
        model,
        dataclasses.replace(SETTINGS, change_weight=0.5),
        search,
        np.random.default_rng(0),
        changed=changed,
    )
    best = outcome.best_xys[np.argmax(outcome.best_fitness)]
    assert abs(best[0] - (moving_x + 10)) <= 2 and abs(best[1] - 60) <= 2
