"""The `default` preset's window search: a particle swarm over (cx, cy, s), the target's
aspect ratio held and its scale change bounded per frame, maximising the posterior
appearance(window) - min(motion_penalty * d^2 / r^2, motion_penalty_max): a Gaussian motion
prior in log form (d the distance from the predicted centre, r the search radius), truncated so
that a target that truly turned (a ball bouncing) can still win on appearance.
Pure functions; the tracker holds the state.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .boxes import cxcywh_to_xywh
from .hue_search import typical_after
from .params import Topology, TrackerParams
from .pso import PsoSettings, run_pso
from .target_model import ModelSettings, RegionScorer, TargetModel, colour_bin_image
from .types import SearchResult, SwarmTrace, TrackFix, TrackLike


@dataclass(frozen=True)
class UncertainGate:
    """`uncertain_reach`: while the window at the predicted centre shows `min_share` of object
    pixels, a match farther than `reach_px` from it counts only with an appearance of at least
    `sure_appearance`."""

    reach_px: float
    sure_appearance: float
    min_share: float


@dataclass(frozen=True)
class ScaleSearch:
    """How far and how the swarm searches (from TrackerParams; see params.py)."""

    particles: int
    iterations: int
    pso: tuple[float, float, float]  # inertia, cognitive, social
    velocity_clamp: float
    topology: Topology
    search_radius: float  # reach, as a multiple of the target's size sqrt(w * h)
    scale_step_pct: float
    motion_penalty: float
    motion_penalty_max: float
    widen: float  # growth of the reach while lost (1 when tracked)
    lost_travel_px: float = 0.0  # how far the target could have gone since it was lost
    prior_back_px: tuple[float, float] = (0.0, 0.0)  # the prior's free segment, from the prediction
    lost_seeds: int = 0  # particles started at the template's best matches while lost
    lost: bool = False
    gate: UncertainGate | None = None


@dataclass(frozen=True)
class SearchOutcome:
    """positions_xys: (T+1, N, 3) every particle at every iteration; fitness: (T+1, N) posterior;
    best_xys / best_fitness / best_appearance: (N, 3) / (N,) / (N,) personal bests;
    region_xyxy: the pixels the scorer was built over."""

    positions_xys: np.ndarray
    fitness: np.ndarray
    best_xys: np.ndarray
    best_fitness: np.ndarray
    best_appearance: np.ndarray
    region_xyxy: tuple[int, int, int, int]
    scorer: RegionScorer
    predicted_xy: np.ndarray  # where the search expected the target
    predicted_share: float  # the share of object pixels a window of the target's size shows there
    gate: UncertainGate | None = None  # the search's gate, when it was closed (see run_search)


@dataclass(frozen=True)
class FrameFeatures:
    """Per-pixel features of a whole frame, made once when several tracks search it (each
    track's region would otherwise convert its own pixels, and in a crowd the regions overlap):
    grey: (H, W) uint8 grey levels; colour_bins: (H, W) uint16 colour_bin_image."""

    grey: np.ndarray
    colour_bins: np.ndarray


def frame_features(frame_bgr: np.ndarray, params: TrackerParams) -> FrameFeatures:
    """The frame's FrameFeatures for the discriminative search of `params`."""
    return FrameFeatures(
        cv2.cvtColor(frame_bgr, cv2.COLOR_BGR2GRAY), colour_bin_image(frame_bgr, params.rgb_bins)
    )


def search_radius_px(size_wh: np.ndarray, search: ScaleSearch) -> float:
    """The reach of the search around the predicted centre: it follows the target's size, and
    while lost also the distance the target could have gone at its last speed."""
    reach = (
        search.search_radius * np.sqrt(size_wh[0] * size_wh[1]) * search.widen
        + search.lost_travel_px
    )
    return max(float(reach), 2.0)


def prior_distance2(
    xy: np.ndarray, predicted: np.ndarray, back_px: tuple[float, float]
) -> np.ndarray:
    """Squared distances (N,) of centres (N, 2) from the segment from `predicted` to
    `predicted + back_px`: where the motion prior puts no penalty (a point when back_px is 0)."""
    offset = xy - predicted
    # The tuple test first: this runs every swarm step, and the segment is off by default.
    if back_px == (0.0, 0.0):
        return (offset**2).sum(axis=1)
    back = np.asarray(back_px)
    length2 = float(back @ back)
    if length2 <= 0.0:
        return (offset**2).sum(axis=1)
    t = np.clip(offset @ back / length2, 0.0, 1.0)
    return ((offset - t[:, None] * back) ** 2).sum(axis=1)


def windows_of(xys: np.ndarray, size_wh: np.ndarray) -> np.ndarray:
    """(..., 3) swarm positions (cx, cy, s) as (..., 4) windows (cx, cy, w * s, h * s)."""
    return np.concatenate([xys[..., :2], xys[..., 2:3] * size_wh], axis=-1)


def search_region(
    predicted: np.ndarray,
    size_wh: np.ndarray,
    radius_px: float,
    scale_step: float,
    surround_pct: float,
    frame_wh: tuple[int, int],
) -> tuple[int, int, int, int]:
    """Pixels any window of the search (with its surround ring) can touch, inside the frame."""
    grow = (1.0 + scale_step) * (1.0 + 2.0 * surround_pct / 100.0)
    half = size_wh * grow / 2 + radius_px + 1
    x1 = int(max(0, np.floor(predicted[0] - half[0])))
    y1 = int(max(0, np.floor(predicted[1] - half[1])))
    x2 = int(min(frame_wh[0], np.ceil(predicted[0] + half[0])))
    y2 = int(min(frame_wh[1], np.ceil(predicted[1] + half[1])))
    return x1, y1, max(x2, x1 + 1), max(y2, y1 + 1)


def run_search(
    frame_bgr: np.ndarray,
    grey: np.ndarray | None,
    predicted: np.ndarray,
    size_wh: np.ndarray,
    model: TargetModel,
    model_settings: ModelSettings,
    search: ScaleSearch,
    rng: np.random.Generator,
    *,
    colour_bins: np.ndarray | None = None,
    changed: np.ndarray | None = None,
) -> SearchOutcome:
    """One frame's swarm search for one target predicted at `predicted` (cx, cy) of size `size_wh`
    (`grey`, `colour_bins`: the frame in grey levels and colour_bin_image if the caller has
    them, see FrameFeatures; otherwise the region is converted; `changed`: the frame's
    changed-pixel map when the change cue is on, see RegionScorer)."""
    height, width = frame_bgr.shape[:2]
    radius = search_radius_px(size_wh, search)
    step = search.scale_step_pct / 100.0
    region = search_region(
        predicted, size_wh, radius, step, model_settings.surround_pct, (width, height)
    )
    scorer = RegionScorer(
        frame_bgr,
        grey,
        region,
        model,
        model_settings,
        size_wh,
        colour_bins=colour_bins,
        changed=changed,
    )
    centre = np.clip(predicted, 0.0, [width - 1.0, height - 1.0])
    predicted_share = float(scorer.object_share(np.concatenate([predicted, size_wh])[None])[0])
    gate = search.gate
    if gate is not None and predicted_share < gate.min_share:
        gate = None  # the target has left the predicted box: any match may be taken
    lower = np.array([max(centre[0] - radius, 0.0), max(centre[1] - radius, 0.0), 1.0 - step])
    upper = np.array(
        [min(centre[0] + radius, width - 1.0), min(centre[1] + radius, height - 1.0), 1.0 + step]
    )
    upper = np.maximum(upper, lower)

    def posterior(xys: np.ndarray) -> np.ndarray:
        d2 = prior_distance2(xys[:, :2], centre, search.prior_back_px)
        penalty = np.minimum(search.motion_penalty * d2 / radius**2, search.motion_penalty_max)
        return scorer.appearance(windows_of(xys, size_wh)) - penalty

    n = search.particles
    start = rng.uniform(lower, upper, size=(n, 3))
    start[0] = [centre[0], centre[1], 1.0]  # the prediction itself is always tried
    if search.lost and search.lost_seeds > 0:
        # Lost: some particles start where the template matches best (a re-detection).
        peaks = scorer.template_peaks(min(search.lost_seeds, n - 1))
        if len(peaks):
            start[1 : 1 + len(peaks), :2] = np.clip(peaks, lower[:2], upper[:2])
            start[1 : 1 + len(peaks), 2] = 1.0
    inertia, cognitive, social = search.pso
    settings = PsoSettings(
        inertia=inertia,
        cognitive=cognitive,
        social=social,
        v_max=np.maximum(search.velocity_clamp * (upper - lower), 1e-6),
        lower=lower,
        upper=upper,
        topology=search.topology,
    )
    swarm, history, history_fitness = run_pso(start, posterior, settings, search.iterations, rng)
    best_appearance = scorer.appearance(windows_of(swarm.best_positions, size_wh))
    return SearchOutcome(
        history,
        history_fitness,
        swarm.best_positions,
        swarm.best_fitness,
        best_appearance,
        region,
        scorer,
        np.asarray(predicted, dtype=np.float64),
        predicted_share,
        gate,
    )


# -- from a track and the parameters to the search and back ------------------------------------


def model_settings(params: TrackerParams) -> ModelSettings:
    """The discriminative target model's settings."""
    return ModelSettings(
        params.rgb_bins,
        params.likelihood_surround,
        params.surround_pct,
        params.surround_weight,
        params.gradient_bins,
        params.gradient_cells,
        params.gradient_weight,
        params.template_px,
        params.template_weight,
        params.object_likelihood,
        params.region_px_max,
        params.colour_full_resolution,
        params.gradient_target_px,
        params.start_motion_weight,
    )


def predicted_centre(track: TrackLike, params: TrackerParams) -> np.ndarray:
    """Where a track is expected in this frame: moved on its velocity while tracked, where it
    was last seen while lost."""
    return (
        track.centre + track.velocity if (params.predict_motion and track.tracked) else track.centre
    )


def discriminative_search(
    frame_bgr: np.ndarray,
    grey: np.ndarray | None,
    track: TrackLike,
    target_model: TargetModel,
    params: TrackerParams,
    rng: np.random.Generator,
    *,
    start_only: bool = False,
    colour_bins: np.ndarray | None = None,
    typical_share: float = 0.0,
    coasting: bool = False,
    changed: np.ndarray | None = None,
) -> SearchOutcome:
    """The search around where the track is expected: moving on its velocity while tracked;
    where it was last seen, ever wider, while lost. `start_only` scores the prediction alone.
    `typical_share`, `coasting`: the track's typical share of object pixels, and whether it
    coasted as partly hidden last frame (its `uncertain_gate`); `changed`: see run_search."""
    p = params
    widen = min(p.lost_search_growth**track.lost_frames, p.lost_search_max)
    predicted = predicted_centre(track, p)
    search = ScaleSearch(
        particles=1 if start_only else p.particles,
        iterations=0 if start_only else p.iterations,
        pso=(p.inertia, p.cognitive, p.social),
        velocity_clamp=p.velocity_clamp,
        topology=p.topology,
        search_radius=p.search_radius,
        scale_step_pct=p.scale_step_pct,
        motion_penalty=p.motion_penalty,
        motion_penalty_max=p.motion_penalty_max,
        widen=widen,
        prior_back_px=(
            (-p.motion_prior_back * track.velocity[0], -p.motion_prior_back * track.velocity[1])
            if p.predict_motion and track.tracked
            else (0.0, 0.0)
        ),
        lost_travel_px=float(np.linalg.norm(track.velocity)) * track.lost_frames,
        lost_seeds=p.lost_seeds,
        lost=not track.tracked,
        gate=uncertain_gate(track, p, typical_share, coasting=coasting),
    )
    return run_search(
        frame_bgr,
        grey,
        predicted,
        track.size,
        target_model,
        model_settings(p),
        search,
        rng,
        colour_bins=colour_bins,
        changed=changed,
    )


def fitted_scale(
    scorer: RegionScorer,
    centre: np.ndarray,
    size_wh: np.ndarray,
    *,
    scale_step: float,
    steps: int,
    level: float,
) -> float:
    """The scale, among `steps` per side of 1 up to 1 +- `scale_step`, of the window at `centre`
    (aspect of `size_wh` held) with the most object likelihood above `level`. The swarm's
    fused score prefers the target's core (0.75-0.85 of its true size on OTB Crossing), so its
    scale can only be applied heavily smoothed and lags a target walking away or nearer."""
    # Nearest to 1 first, so that a tie (a flat map) keeps the scale.
    offsets = np.arange(-steps, steps + 1)
    scales = 1.0 + scale_step * offsets[np.argsort(np.abs(offsets), kind="stable")] / steps
    windows = np.column_stack(
        [np.repeat(centre[None, :2], len(scales), axis=0), np.outer(scales, size_wh)]
    )
    return float(scales[int(np.argmax(scorer.likelihood_excess(windows, level)))])


def fitted_centre(
    scorer: RegionScorer, centre: np.ndarray, size_wh: np.ndarray, *, reach_px: float, steps: int
) -> np.ndarray:
    """The centre, on a grid of `steps` per side up to +- `reach_px` around `centre`, of the
    window (size `size_wh`) with the best fused appearance, the motion prior left out. Near the
    optimum the appearance of a round target (VOT ball1) is flat to within the prior's slope
    over +-10 px, so the prior decides the centre: the box carried on past a ball that stopped."""
    offsets = np.arange(-steps, steps + 1) * (reach_px / steps)
    dx, dy = (grid.ravel() for grid in np.meshgrid(offsets, offsets))
    # Nearest to the centre first, so that a tie (a flat map) keeps it.
    order = np.argsort(dx**2 + dy**2, kind="stable")
    xy = centre[None, :2] + np.column_stack([dx[order], dy[order]])
    windows = np.column_stack([xy, np.repeat(size_wh[None], len(xy), axis=0)])
    return np.asarray(xy[int(np.argmax(scorer.appearance(windows)))])


def uncertain_gate(
    track: TrackLike, params: TrackerParams, typical_share: float, *, coasting: bool = False
) -> UncertainGate | None:
    """A tracked target's `uncertain_reach` gate: a look-alike crossing in front (OTB Walking2's
    man in black, 0.5 px a frame) matched under the confident level 0.7-0.86 sizes away while
    the target still showed where it was predicted, and the box followed him. A fast target's
    prediction is less sure (a kicked ball's blurred matches are uncertain too, 0.85 sizes off
    at 9 px a frame), so the reach grows with its speed. None: no gate."""
    p = params
    if p.uncertain_reach <= 0 or not track.tracked or track.typical_fitness <= 0:
        return None
    if typical_share <= 0:
        return None
    size_reach = p.coasting_uncertain_reach if coasting else p.uncertain_reach
    reach = size_reach * np.sqrt(track.size.prod()) + p.uncertain_speed_reach * np.hypot(
        *track.velocity
    )
    return UncertainGate(
        float(reach), p.update_threshold * track.typical_fitness, p.hidden_share * typical_share
    )


def pick_discriminative(
    outcome: SearchOutcome,
    track: TrackLike,
    params: TrackerParams,
    *,
    hidden: bool = False,
    typical_share: float = 0.0,
    fit_level: float = 0.0,
) -> SearchResult:
    """The best posterior among personal bests whose appearance is at least `relative_threshold`
    of the track's typical one (all of them before it has one), an uncertain one only near the
    prediction (`uncertain_reach`); its centre re-fitted to appearance alone
    (`centre_fit_reach`); its scale change smoothed, or re-fitted to the likelihood map
    (`scale_fit_rate`).
    `hidden` (the track partly hidden or lost) with `hidden_visible_threshold`: the threshold
    scales with a window's share of object pixels against `typical_share`, since an occluder
    with gaps (a fence) hides that part of every cue; windows under `hidden_share` never count.
    `fit_level` (> 0, with `scale_fit_rate`): the likelihood level of the scale fit."""
    p = params
    size = track.size
    typical = track.typical_fitness
    threshold = np.full(len(outcome.best_appearance), p.relative_threshold * typical)
    visible: np.ndarray | None = None
    if hidden and p.hidden_visible_threshold and typical_share > 0 and p.hidden_share > 0:
        windows = windows_of(outcome.best_xys, size)
        visible = outcome.scorer.object_share(windows) / typical_share
        threshold = np.where(
            visible >= p.hidden_share, threshold * np.minimum(visible, 1.0), np.inf
        )
    candidates = (
        np.flatnonzero(outcome.best_appearance >= threshold)
        if typical > 0
        else np.arange(len(outcome.best_appearance))
    )
    if visible is not None and p.hidden_visible_pick > 0 and len(candidates):
        # Mostly hidden, the template and gradient cues score the occluder's pattern: a window
        # lagging on an awning's stripes beat the one on the target's visible strip.
        most = float(visible[candidates].max())
        candidates = candidates[visible[candidates] >= p.hidden_visible_pick * most]
    gate = outcome.gate
    if gate is not None:
        # The search's uncertain_gate, closed: the target still shows where it was predicted.
        offset = outcome.best_xys[candidates, :2] - outcome.predicted_xy
        near = np.hypot(offset[:, 0], offset[:, 1]) <= gate.reach_px
        sure = outcome.best_appearance[candidates] >= gate.sure_appearance
        candidates = candidates[near | sure]
    chosen = int(candidates[np.argmax(outcome.best_fitness[candidates])]) if len(candidates) else -1
    rx1, ry1, rx2, ry2 = outcome.region_xyxy
    trace = SwarmTrace(
        track_id=track.track_id,
        positions_xywh=cxcywh_to_xywh(windows_of(outcome.positions_xys, size)),
        fitness=outcome.fitness,
        best_xywh=cxcywh_to_xywh(windows_of(outcome.best_xys, size)),
        best_fitness=outcome.best_fitness.copy(),
        candidates=candidates,
        chosen=chosen,
        search_xywh=(float(rx1), float(ry1), float(rx2 - rx1), float(ry2 - ry1)),
    )
    if chosen < 0:
        return SearchResult(trace, None, float(outcome.best_appearance.max()), np.zeros(2))
    best = outcome.best_xys[chosen].copy()
    # Every found match, not only a confident one: the ball's matches are mostly under
    # update_threshold (median 0.9 of the typical one), and gated so at 0.85 the fit gave
    # ball1 0.760 against 0.783 (seeds 0-5).
    if p.centre_fit_reach > 0:
        fitted_xy = fitted_centre(
            outcome.scorer,
            best,
            size * best[2],
            reach_px=p.centre_fit_reach * float(np.sqrt(size[0] * size[1])),
            steps=p.centre_fit_steps,
        )
        best[:2] += p.centre_fit_rate * (fitted_xy - best[:2])
    # Only a confident match is fitted: a passer-by crossing in front (OTB Walking2's man in
    # black) is object-coloured too, and a fitted box grew onto him and followed him (fitting
    # matches from 0.8 of the typical one: dev 0.759 -> 0.629, seeds 0-5).
    confident = typical <= 0 or outcome.best_appearance[chosen] >= p.update_threshold * typical
    if p.scale_fit_rate > 0 and fit_level > 0 and confident:
        fitted = fitted_scale(
            outcome.scorer,
            best[:2],
            size,
            scale_step=p.scale_step_pct / 100.0,
            steps=p.scale_fit_steps,
            level=fit_level,
        )
        scale = 1.0 + p.scale_fit_rate * (fitted - 1.0)
    else:
        scale = 1.0 + p.scale_smoothing * (best[2] - 1.0)
    window = np.concatenate([best[:2], size * scale])
    motion = (best[:2] - track.last_centre) / (track.lost_frames + 1)
    return SearchResult(trace, window, float(outcome.best_appearance[chosen]), motion)


def discriminative_fix(track: TrackLike, result: SearchResult, params: TrackerParams) -> TrackFix:
    """A track's state after its discriminative search. Lost: it stays where last seen (a target
    that turned is not where its old velocity points) and its model is frozen. Found: it moves
    onto the window; a match under `update_threshold` of its typical one (partly hidden, or a
    look-alike) updates not the model (`learn`), and the typical match only at the slow
    `typical_drift` rate."""
    p = params
    if result.window_cxcywh is None:
        return TrackFix(
            track.centre,
            track.size,
            track.velocity,
            track.last_centre,
            track.reference_size,
            track.lost_frames + 1,
            False,
            result.fitness,
            track.typical_fitness,
        )
    window = result.window_cxcywh
    centre, size = window[:2].copy(), window[2:].copy()
    uncertain = (
        track.typical_fitness > 0 and result.fitness < p.update_threshold * track.typical_fitness
    )
    velocity = p.motion_smoothing * result.motion + (1 - p.motion_smoothing) * track.velocity
    typical = typical_after(
        track.typical_fitness, result.fitness, p.typical_drift if uncertain else p.fitness_memory
    )
    return TrackFix(
        centre,
        size,
        velocity,
        centre.copy(),
        track.reference_size,
        0,
        True,
        result.fitness,
        typical,
        learn=not uncertain and p.learning_rate > 0,
    )


def partly_hidden_fix(
    track: TrackLike,
    result: SearchResult,
    outcome: SearchOutcome,
    params: TrackerParams,
    *,
    hidden_frames: int,
    since_confident: int,
    typical_share: float,
) -> TrackFix | None:
    """With no candidate, the target taken as partly hidden (behind an occluder or a passer-by)
    when its predicted box still shows at least `hidden_share` of its typical share of object
    pixels: the box moves on its predicted motion and stays tracked, learning nothing. Only for
    `max_hidden_frames` in a row, and only within `hidden_recent_frames` of a confident match
    (a track already drifting on a look-alike is lost instead), unless its look changed
    (`look_change_share`). None: not partly hidden."""
    p = params
    if (
        result.window_cxcywh is not None
        or not track.tracked
        or p.hidden_share <= 0
        or typical_share <= 0
    ):
        return None
    # The search's own measure at its prediction (discriminative_search: the track's).
    predicted, share = outcome.predicted_xy, outcome.predicted_share
    if share < p.hidden_share * typical_share:
        return None
    # A dancer's pose change put every match under the threshold for frames on end with all of
    # its colours in the predicted box and its best match there too: a changed look, not a
    # cover; it coasts as long as that. (A look-alike crossing in front, OTB Walking2's man in
    # black, fills the box with object colours too, but the best match is on him, away.)
    # Within as much above the typical share as under it: a box fuller of object colours than
    # the target ever showed is on something else (after the slide onto Walking2's man, the
    # box held 1.2 times the woman's typical share and coasted on him instead of being lost).
    changed_look = (
        p.look_change_share > 0
        and p.look_change_share * typical_share
        <= share
        <= (2 - p.look_change_share) * typical_share
    )
    if changed_look:
        best = outcome.best_xys[int(np.argmax(outcome.best_appearance)), :2]
        gate = outcome.gate
        changed_look = gate is not None and bool(np.hypot(*(best - predicted)) <= gate.reach_px)
    if not changed_look and (
        hidden_frames >= p.max_hidden_frames
        or (hidden_frames == 0 and since_confident > p.hidden_recent_frames)
    ):
        return None
    return predicted_fix(track, p, result.fitness)


def predicted_fix(track: TrackLike, params: TrackerParams, fitness: float) -> TrackFix:
    """A tracked track's state moved on its predicted motion without a match of its own (partly
    hidden, or a detection standing in for its search): tracked, with match `fitness`, its
    typical match and model unchanged."""
    predicted = predicted_centre(track, params)
    return TrackFix(
        predicted,
        track.size,
        track.velocity,
        predicted.copy(),
        track.reference_size,
        0,
        True,
        fitness,
        track.typical_fitness,
    )
