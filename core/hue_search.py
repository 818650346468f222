"""The paper's window search (hue fitnesses): a particle swarm over (cx, cy, w, h) windows
scattered around the predicted one, hue-histogram fitness F = 1/sqrt(1 - s) (eq. 5-6), and the
Bayes filter's pick among the personal bests that pass the thresholds (eq. 9). Pure functions
of the frame, one track's state and the parameters; the tracker holds the state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .appearance import (
    BinScheme,
    IntegralHistogram,
    bin_image,
    fitness_from_similarity,
    histogram,
    normalise,
    window_similarity,
    windows_to_xyxy,
)
from .bayes import select_candidate
from .boxes import cxcywh_to_xywh
from .params import TrackerParams
from .pso import PsoSettings, run_pso
from .types import SearchResult, SwarmTrace, TrackFix, TrackLike


def bin_scheme(params: TrackerParams) -> BinScheme:
    return BinScheme(params.hue_bins, params.sat_min, params.val_min, params.grey_bins)


def similarity_of(fitness: np.ndarray) -> np.ndarray:
    """The similarity s behind a fitness F = 1 / sqrt(1 - s) (eq. 5-6): thresholds relative to a
    track's typical match are taken on s, which is linear in histogram overlap, not on F."""
    return 1.0 - 1.0 / np.maximum(np.asarray(fitness, dtype=np.float64), 1e-9) ** 2


def reference_model(
    patch_bgr: np.ndarray,
    mask: np.ndarray | None,
    scheme: BinScheme,
    surround_bgr: np.ndarray | None = None,
    inner_xyxy: tuple[int, int, int, int] | None = None,
) -> np.ndarray:
    """Normalised histogram of a target's reference patch (only its masked pixels if given).

    With `surround_bgr` (a larger patch holding the target at `inner_xyxy`), colours that are
    common around the target are down-weighted by min(1, o*/o_u), o the surround's histogram
    and o* its smallest non-zero bin (the background-weighted histogram of Comaniciu et al.).
    """
    bins = bin_image(patch_bgr, scheme)
    counts = histogram(bins, scheme.n_bins, mask)
    if mask is not None and counts.sum() == 0:
        counts = histogram(bins, scheme.n_bins)
    if surround_bgr is not None and inner_xyxy is not None:
        surround_bins = bin_image(surround_bgr, scheme)
        x1, y1, x2, y2 = inner_xyxy
        ring_mask = np.ones(surround_bins.shape, np.uint8)
        ring_mask[y1:y2, x1:x2] = 0
        ring = normalise(histogram(surround_bins, scheme.n_bins, ring_mask))
        if ring.max() > 0:
            floor = ring[ring > 0].min()
            weights = np.minimum(
                1.0, np.divide(floor, ring, out=np.ones_like(ring), where=ring > 0)
            )
            weighted = counts * weights
            if weighted.sum() > 0:
                counts = weighted
    return normalise(counts)


def hue_model(
    frame_bgr: np.ndarray,
    box_xyxy: tuple[int, int, int, int],
    mask: np.ndarray | None,
    params: TrackerParams,
) -> np.ndarray:
    """A track's reference histogram from the box `box_xyxy` of a frame (its `mask` pixels if
    given), background-weighted against the surround ring when the parameters say so."""
    height, width = frame_bgr.shape[:2]
    p = params
    x1, y1, x2, y2 = box_xyxy
    patch = frame_bgr[y1:y2, x1:x2]
    if not p.background_weighting:
        return reference_model(patch, mask, bin_scheme(p))
    margin_x = int(round((x2 - x1) * p.surround_pct / 100.0))
    margin_y = int(round((y2 - y1) * p.surround_pct / 100.0))
    sx1, sy1 = max(0, x1 - margin_x), max(0, y1 - margin_y)
    sx2, sy2 = min(width, x2 + margin_x), min(height, y2 + margin_y)
    return reference_model(
        patch,
        mask,
        bin_scheme(p),
        frame_bgr[sy1:sy2, sx1:sx2],
        (x1 - sx1, y1 - sy1, x2 - sx1, y2 - sy1),
    )


def surround_weight_of(params: TrackerParams, fitness_kind: str) -> float:
    """The surround ring's weight in a window's fitness: only 'centre_surround' has one."""
    return params.surround_weight if fitness_kind == "centre_surround" else 0.0


@dataclass(frozen=True)
class HueBounds:
    """Where one frame's swarm searches.

    predicted: (2,) centre the swarm is scattered around, inside the bounds;
    lower, upper: (4,) bounds on (cx, cy, w, h); shift_px, scale: the scatter's spread in
    centre (pixels) and size (share); size_wh, reference_wh: (2,) the track's size and the
    reference size the search may return to.
    """

    predicted: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    shift_px: float
    scale: float
    size_wh: np.ndarray
    reference_wh: np.ndarray


def hue_bounds(
    track: TrackLike, params: TrackerParams, frame_wh: tuple[int, int], *, single_target: bool
) -> HueBounds:
    """The search range around where the track is expected, widened while it is lost."""
    p = params
    width, height = frame_wh
    widen = min(p.lost_search_growth**track.lost_frames, p.lost_search_max)
    shift_px = p.shift_px * widen
    scale = p.scale_pct / 100.0
    if p.predict_motion and (single_target or track.lost_frames <= p.max_lost_frames):
        predicted = track.centre + track.velocity
    else:
        predicted = track.centre.copy()
    # A prediction off the frame (a fast or lost track) searches from the nearest edge.
    predicted = np.clip(predicted, 0.0, [width - 1.0, height - 1.0])
    w, h = track.size
    # With size memory the search may always grow back to the reference size, so a window
    # that shrank onto the visible part of a partly hidden target can recover at once.
    w_ref, h_ref = track.reference_size if p.size_memory > 0 else track.size
    reach_px = max(shift_px * p.search_factor, 1.0)
    size_reach = min(scale * p.search_factor, p.size_reach_max)
    lower = np.array(
        [
            max(predicted[0] - reach_px, 0.0),
            max(predicted[1] - reach_px, 0.0),
            max(p.min_window_px, w * (1 - size_reach)),
            max(p.min_window_px, h * (1 - size_reach)),
        ]
    )
    upper = np.array(
        [
            min(predicted[0] + reach_px, width - 1.0),
            min(predicted[1] + reach_px, height - 1.0),
            max(min(max(w, w_ref) * (1 + size_reach), width), p.min_window_px),
            max(min(max(h, h_ref) * (1 + size_reach), height), p.min_window_px),
        ]
    )
    upper = np.maximum(upper, lower)
    predicted = np.clip(predicted, lower[:2], upper[:2])
    return HueBounds(
        predicted, lower, upper, shift_px, scale, np.array([w, h]), np.array([w_ref, h_ref])
    )


def held_shape(
    windows_cxcywh: np.ndarray,
    reference_box_xyxy: tuple[int, int, int, int],
    *,
    aspect_change_max: float,
    area_change_max: float,
) -> np.ndarray:
    """Windows (N, 4) brought within bounds of the reference box's shape: an aspect ratio w/h
    at most `aspect_change_max` (a share) from its own, keeping the window's area, and an
    area within a factor `area_change_max` of its own, keeping the window's aspect (0 = no
    bound). A hue histogram scores a window stretched over background or an occluder that
    shares the target's colours about as well as the target, so its shape is bounded."""
    if aspect_change_max <= 0 and area_change_max <= 0:
        return windows_cxcywh
    x1, y1, x2, y2 = reference_box_xyxy
    ref_w, ref_h = max(x2 - x1, 1), max(y2 - y1, 1)
    out = np.array(windows_cxcywh, dtype=np.float64, copy=True)
    w, h = out[:, 2], out[:, 3]
    aspect = w / np.maximum(h, 1e-9)
    if aspect_change_max > 0:
        ref_aspect = ref_w / ref_h
        aspect = np.clip(
            aspect, ref_aspect * (1 - aspect_change_max), ref_aspect * (1 + aspect_change_max)
        )
    area = w * h
    if area_change_max > 0:
        ref_area = float(ref_w * ref_h)
        area = np.clip(area, ref_area / area_change_max, ref_area * area_change_max)
    out[:, 2] = np.sqrt(area * aspect)
    out[:, 3] = np.sqrt(area / aspect)
    return out


def hue_search_region(
    bounds: HueBounds, grow: float, frame_wh: tuple[int, int]
) -> tuple[int, int, int, int]:
    """Pixels (xyxy) any window inside the bounds, grown by `grow` for its surround, can touch."""
    lower, upper = bounds.lower, bounds.upper
    rx1 = int(max(0, np.floor(lower[0] - upper[2] * grow / 2 - 1)))
    ry1 = int(max(0, np.floor(lower[1] - upper[3] * grow / 2 - 1)))
    rx2 = int(min(frame_wh[0], np.ceil(upper[0] + upper[2] * grow / 2 + 1)))
    ry2 = int(min(frame_wh[1], np.ceil(upper[1] + upper[3] * grow / 2 + 1)))
    return rx1, ry1, rx2, ry2


def scatter(
    bounds: HueBounds, particles: int, *, size_memory: float, rng: np.random.Generator
) -> np.ndarray:
    """(N, 4) starting windows (cx, cy, w, h): uniform offsets of up to shift_px and scale
    around the prediction; particle 0 is the prediction itself, particle 1 (with size
    memory) the prediction at the reference size."""
    n = particles
    predicted = bounds.predicted
    w, h = bounds.size_wh
    spread = np.array([bounds.shift_px, bounds.shift_px, bounds.scale, bounds.scale])
    offsets = rng.uniform(-1.0, 1.0, size=(n, 4)) * spread
    start = np.empty((n, 4))
    start[:, :2] = predicted + offsets[:, :2]
    start[:, 2:] = np.array([w, h]) * (1.0 + offsets[:, 2:])
    start[0] = [predicted[0], predicted[1], w, h]  # the prediction itself is always tried
    if size_memory > 0 and n > 1:
        start[1] = [predicted[0], predicted[1], bounds.reference_wh[0], bounds.reference_wh[1]]
    return start


@dataclass(frozen=True)
class HuePick:
    """candidates: indices of the personal bests that passed; chosen: the picked one's index
    or -1; motion: (C, 2) each candidate's shift per frame since the track was last seen;
    pick: the chosen one's row in `candidates` / `motion`, or -1."""

    candidates: np.ndarray
    chosen: int
    motion: np.ndarray
    pick: int


def select_hue_candidate(
    best_positions: np.ndarray, best_fitness: np.ndarray, track: TrackLike, params: TrackerParams
) -> HuePick:
    """The Bayes filter's pick (eq. 9) among personal bests (N, 4) / (N,) that pass the
    absolute and the relative (to the track's typical similarity) thresholds."""
    p = params
    candidates = np.flatnonzero(
        (best_fitness >= p.fitness_threshold)
        & (
            similarity_of(best_fitness)
            >= p.relative_threshold * similarity_of(np.array(track.typical_fitness))
        )
    )
    frames_since = track.lost_frames + 1
    motion = (best_positions[candidates, :2] - track.last_centre) / frames_since
    pick = select_candidate(
        motion,
        best_fitness[candidates],
        np.zeros(2),
        track.velocity,
        method=p.selection,
        eps=p.fitness_eps,
        motion_sigma_px=p.motion_sigma_px,
    )
    chosen = int(candidates[pick]) if pick >= 0 else -1
    return HuePick(candidates, chosen, motion, pick)


def run_hue_search(
    frame_bgr: np.ndarray,
    track: TrackLike,
    params: TrackerParams,
    *,
    fitness_kind: str,
    single_target: bool,
    rng: np.random.Generator,
) -> SearchResult:
    """One frame's hue search for one track: bounds, scatter, PSO (eq. 1-2), pick (eq. 9)."""
    p = params
    height, width = frame_bgr.shape[:2]
    bounds = hue_bounds(track, p, (width, height), single_target=single_target)
    surround = surround_weight_of(p, fitness_kind)
    grow = 1.0 + 2.0 * p.surround_pct / 100.0 if surround > 0 else 1.0
    rx1, ry1, rx2, ry2 = hue_search_region(bounds, grow, (width, height))
    scheme = bin_scheme(p)
    integral = IntegralHistogram(
        bin_image(frame_bgr[ry1:ry2, rx1:rx2], scheme), scheme.n_bins, (rx1, ry1)
    )
    model = track.model
    reference_box = track.reference_box
    shape_bounds = {
        "aspect_change_max": p.aspect_change_max,
        "area_change_max": p.area_change_max,
    }

    def fitness_fn(windows: np.ndarray) -> np.ndarray:
        windows = held_shape(windows, reference_box, **shape_bounds)
        similarity = window_similarity(
            integral, windows, model, surround_weight=surround, surround_pct=p.surround_pct
        )
        return fitness_from_similarity(similarity, p.fitness_eps)

    start = scatter(bounds, p.particles, size_memory=p.size_memory, rng=rng)
    settings = PsoSettings(
        inertia=p.inertia,
        cognitive=p.cognitive,
        social=p.social,
        v_max=np.maximum(p.velocity_clamp * (bounds.upper - bounds.lower), 1e-6),
        lower=bounds.lower,
        upper=bounds.upper,
        topology=p.topology,
    )
    swarm, history, history_fitness = run_pso(start, fitness_fn, settings, p.iterations, rng)
    choice = select_hue_candidate(swarm.best_positions, swarm.best_fitness, track, p)
    chosen = choice.chosen
    trace = SwarmTrace(
        track_id=track.track_id,
        positions_xywh=cxcywh_to_xywh(history),
        fitness=history_fitness,
        best_xywh=cxcywh_to_xywh(swarm.best_positions),
        best_fitness=swarm.best_fitness.copy(),
        candidates=choice.candidates,
        chosen=chosen,
        search_xywh=(float(rx1), float(ry1), float(rx2 - rx1), float(ry2 - ry1)),
    )
    if chosen < 0:
        return SearchResult(trace, None, float(swarm.best_fitness.max()), np.zeros(2))
    window = held_shape(swarm.best_positions[chosen][None], reference_box, **shape_bounds)[0]
    counts = integral.counts(windows_to_xyxy(window[None]))[0] if p.model_update > 0 else None
    return SearchResult(
        trace, window, float(swarm.best_fitness[chosen]), choice.motion[choice.pick], counts
    )


def hue_fitness_here(
    frame_bgr: np.ndarray, track: TrackLike, params: TrackerParams, *, fitness_kind: str
) -> float:
    """Fitness of a track's current window in this frame (its score on the frame it starts)."""
    p = params
    height, width = frame_bgr.shape[:2]
    window = np.concatenate([track.centre, track.size])[None]
    surround = surround_weight_of(p, fitness_kind)
    grow = 1.0 + 2.0 * p.surround_pct / 100.0 if surround > 0 else 1.0
    x1, y1, x2, y2 = windows_to_xyxy(window * np.array([1.0, 1.0, grow, grow]))[0]
    x1, y1 = max(0, int(x1) - 1), max(0, int(y1) - 1)
    x2, y2 = min(width, int(x2) + 1), min(height, int(y2) + 1)
    scheme = bin_scheme(p)
    integral = IntegralHistogram(
        bin_image(frame_bgr[y1:y2, x1:x2], scheme), scheme.n_bins, (x1, y1)
    )
    similarity = window_similarity(
        integral, window, track.model, surround_weight=surround, surround_pct=p.surround_pct
    )
    return float(fitness_from_similarity(similarity, p.fitness_eps)[0])


def typical_after(typical_fitness: float, fitness: float, memory: float) -> float:
    """A track's typical fitness after a match: its EMA (rate `memory`), the match itself at
    first."""
    return fitness if typical_fitness == 0 else (1 - memory) * typical_fitness + memory * fitness


def hue_fix(
    track: TrackLike, result: SearchResult, params: TrackerParams, *, single_target: bool
) -> TrackFix:
    """A track's state after its hue search: lost (coasting on its velocity while it may) when
    nothing passed; on the chosen window otherwise, keeping its size and predicted motion when
    the window holds under `occlusion_area` of the reference area (a partly hidden target).
    `learn` says the window's histogram counts are there to update the model with."""
    p = params
    if result.window_cxcywh is None:
        lost_frames = track.lost_frames + 1
        keeps_moving = p.predict_motion and (
            single_target is False or lost_frames <= p.max_lost_frames
        )
        centre = track.centre + track.velocity if keeps_moving else track.centre
        return TrackFix(
            centre,
            track.size,
            track.velocity,
            track.last_centre,
            track.reference_size,
            lost_frames,
            False,
            result.fitness,
            track.typical_fitness,
        )
    window = result.window_cxcywh
    area_share = float(np.prod(window[2:]) / max(np.prod(track.reference_size), 1e-9))
    velocity, reference_size = track.velocity, track.reference_size
    if area_share < p.occlusion_area:
        # Only part of the target is in view (behind an occluder or the frame's edge): the
        # window fits the visible part, so keep the target's size and predicted motion.
        centre = track.centre + (track.velocity if p.predict_motion else 0.0)
        size = track.reference_size.copy()
    else:
        centre, size = window[:2], window[2:]
        velocity = p.motion_smoothing * result.motion + (1 - p.motion_smoothing) * track.velocity
        reference_size = (1 - p.size_memory) * track.reference_size + p.size_memory * size
    learn = result.model_counts is not None and bool(result.model_counts.sum() > 0)
    return TrackFix(
        centre,
        size,
        velocity,
        centre.copy(),
        reference_size,
        0,
        True,
        result.fitness,
        typical_after(track.typical_fitness, result.fitness, p.fitness_memory),
        learn,
    )


def blend_hue_model(model: np.ndarray, counts: np.ndarray, rate: float) -> np.ndarray:
    """The reference histogram with share `rate` replaced by the chosen window's (normalised)
    counts."""
    return (1 - rate) * model + rate * normalise(counts)
