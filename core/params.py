"""The tracker's one validated parameter set, its presets, and a thread-safe feed of changes.

Every tunable of the algorithm lives in `TrackerParams`; `PARAM_SPECS` states each one's
type, range and meaning, and is the single place the CLI, the REST API and the viewer read
ranges from. Values are validated here and nowhere else.
"""

from __future__ import annotations

import dataclasses
import threading
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

Topology = Literal["global", "ring"]
FitnessKind = Literal["bhattacharyya", "centre_surround", "discriminative"]
SelectionKind = Literal["nearest_motion", "posterior"]
DetectorKind = Literal["running_average", "mog2", "knn"]
BackgroundInit = Literal["average", "median"]
BirthKind = Literal["motion", "detector", "both"]


class ParamError(ValueError):
    """An unknown parameter or a value outside its allowed range."""


@dataclass(frozen=True)
class ParamSpec:
    """Type, range and meaning of one parameter."""

    name: str
    kind: type
    description: str
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[str, ...] | None = None
    unit: str = ""

    def range_text(self) -> str:
        if self.choices is not None:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.kind is bool:
            return "true or false"
        if self.kind is int:
            return f"int in [{int(self.minimum or 0)}, {int(self.maximum or 0)}]"
        return f"float in [{self.minimum:g}, {self.maximum:g}]"

    def coerce(self, value: Any) -> Any:
        """Return `value` as this parameter's type, or raise ParamError naming the range."""
        bad = ParamError(f"{self.name} must be {self.range_text()}, got {value!r}")
        if self.choices is not None:
            if not isinstance(value, str) or value not in self.choices:
                raise bad
            return value
        if self.kind is bool:
            if isinstance(value, bool):
                return value
            if isinstance(value, str) and value.lower() in ("true", "false", "1", "0"):
                return value.lower() in ("true", "1")
            raise bad
        if isinstance(value, bool):
            raise bad
        try:
            if self.kind is int:
                if isinstance(value, float) and not value.is_integer():
                    raise bad
                number: float = int(value)
            else:
                number = float(value)
        except (TypeError, ValueError, OverflowError):
            raise bad from None
        if number != number or not (self.minimum <= number <= self.maximum):  # type: ignore[operator]
            raise bad
        return number


_SPECS: tuple[ParamSpec, ...] = (
    # The swarm (paper 4.3).
    ParamSpec("particles", int, "swarm size N", 1, 500),
    ParamSpec("iterations", int, "PSO iterations per frame", 1, 100),
    ParamSpec(
        "shift_px",
        float,
        "largest centre offset when the swarm is scattered around the last window",
        0,
        200,
        unit="px",
    ),
    ParamSpec("scale_pct", float, "largest size change at that scattering", 0, 90, unit="%"),
    ParamSpec("inertia", float, "w in eq. 1", 0, 1.5),
    ParamSpec("cognitive", float, "c1 in eq. 1", 0, 4),
    ParamSpec("social", float, "c2 in eq. 1", 0, 4),
    ParamSpec("topology", str, "neighbourhood that p_g is taken from", choices=("global", "ring")),
    ParamSpec(
        "velocity_clamp",
        float,
        "largest step per iteration, as a share of the search range",
        0.01,
        2,
    ),
    ParamSpec(
        "search_factor",
        float,
        "how far particles may move, as a multiple of shift_px and scale_pct",
        1,
        10,
    ),
    ParamSpec(
        "size_memory",
        float,
        "EMA rate of a track's reference size, which the search may always return to (0 = never)",
        0,
        1,
    ),
    ParamSpec("min_window_px", float, "smallest window side", 2, 200, unit="px"),
    ParamSpec(
        "min_visible_px",
        float,
        (
            "a box whose part inside the frame is narrower or lower than this is reported lost, "
            "not tracked (a target leaving the frame; 0 = off)"
        ),
        0,
        200,
        unit="px",
    ),
    ParamSpec(
        "size_reach_max",
        float,
        (
            "largest share by which a window may shrink or grow in one frame's hue search "
            "(scale_pct * search_factor is clamped to it)"
        ),
        0,
        0.99,
    ),
    ParamSpec(
        "aspect_change_max",
        float,
        (
            "hue search: largest change of a window's aspect ratio (w/h) from that of the box "
            "the track's model was taken from, as a share; a wider or taller window is scored "
            "and reported at that aspect with its area kept (0 = off)"
        ),
        0,
        10,
    ),
    ParamSpec(
        "area_change_max",
        float,
        (
            "hue search: a window's area stays within this factor (larger or smaller) of the "
            "area of the box the track's model was taken from; a window outside is scored and "
            "reported at that bound with its aspect kept (0 = off)"
        ),
        0,
        100,
    ),
    ParamSpec(
        "seed",
        int,
        "random seed; the same seed, video and parameters give the same results",
        0,
        2**32 - 1,
    ),
    # Appearance (paper 4.4).
    ParamSpec("hue_bins", int, "hue histogram bins (the paper's domain has 256 values)", 2, 256),
    ParamSpec("sat_min", int, "pixels less saturated than this have no reliable hue", 0, 255),
    ParamSpec("val_min", int, "pixels darker than this have no reliable hue", 0, 255),
    ParamSpec(
        "grey_bins",
        int,
        "brightness bins for pixels without reliable hue (0 = leave those pixels out)",
        0,
        64,
    ),
    ParamSpec(
        "fitness",
        str,
        (
            "fitness of a window: hue histograms (the paper's, optionally centre-surround), or "
            "the discriminative model (joint-colour object/surround likelihood, gradient cells, "
            "grey template) searched over (cx, cy, scale) with the aspect ratio held"
        ),
        choices=("bhattacharyya", "centre_surround", "discriminative"),
    ),
    ParamSpec(
        "surround_weight",
        float,
        "weight of the surround's similarity subtracted from the window's",
        0,
        2,
    ),
    ParamSpec(
        "surround_pct",
        float,
        "width of the surround ring, in percent of the window side",
        5,
        200,
        unit="%",
    ),
    ParamSpec(
        "motion_fitness",
        str,
        (
            "fitness of tracks born from motion detections (multi-target mode); `fitness` is that"
            " of a target given by its box"
        ),
        choices=("bhattacharyya", "centre_surround", "discriminative"),
    ),
    ParamSpec(
        "detector_fitness",
        str,
        "fitness of tracks born from the object detector's boxes (births='detector' or 'both')",
        choices=("bhattacharyya", "centre_surround", "discriminative"),
    ),
    ParamSpec(
        "detector_iterations",
        int,
        (
            "PSO iterations per frame of a track born from the object detector, whose boxes "
            "correct it every detector_every frames (0 = iterations)"
        ),
        0,
        100,
    ),
    ParamSpec(
        "detector_region_px_max",
        int,
        (
            "discriminative: region_px_max of a track born from the object detector, whose boxes "
            "correct it every detector_every frames (0 = region_px_max)"
        ),
        0,
        10_000_000,
        unit="px",
    ),
    ParamSpec(
        "detector_skip_search_iou",
        float,
        (
            "on a frame the HOG people detector runs on whole, a tracked detector-born track "
            "whose predicted box a detection overlaps this much (IoU) skips its search and moves "
            "onto the detection (0 = always search)"
        ),
        0,
        1,
    ),
    ParamSpec("rgb_bins", int, "discriminative: joint colour bins per RGB channel", 2, 32),
    ParamSpec(
        "likelihood_surround",
        float,
        (
            "discriminative: side of the surround the colour likelihood is learned against, as a "
            "multiple of the target's side"
        ),
        1.2,
        6,
    ),
    ParamSpec("gradient_bins", int, "discriminative: gradient orientation bins", 2, 36),
    ParamSpec(
        "gradient_cells",
        int,
        "discriminative: cells per side of a window's orientation-histogram grid",
        1,
        8,
    ),
    ParamSpec(
        "gradient_weight", float, "discriminative: weight of the gradient cue (0 = off)", 0, 5
    ),
    ParamSpec("template_px", int, "discriminative: width of the grey template", 4, 64, unit="px"),
    ParamSpec(
        "region_px_max",
        int,
        (
            "discriminative: a search region with more pixels is scored (colour and gradient "
            "cues) shrunk to this many, so a lost track's wide search costs what a tracked one's "
            "does (0 = never shrink)"
        ),
        0,
        10_000_000,
        unit="px",
    ),
    ParamSpec(
        "colour_full_resolution",
        bool,
        (
            "discriminative: the colour cue keeps a search region's full resolution when "
            "region_px_max shrinks the region for the gradient cue (its integral image costs "
            "less than shrinking it would)"
        ),
    ),
    ParamSpec(
        "gradient_target_px",
        float,
        (
            "discriminative: the gradient cue (the model's and the search region's) is computed "
            "at the scale where the target's size sqrt(w*h) is at most this (0 = full resolution)"
        ),
        0,
        1000,
        unit="px",
    ),
    ParamSpec(
        "template_weight",
        float,
        "discriminative: weight of the grey template's NCC (0 = off)",
        0,
        5,
    ),
    ParamSpec(
        "start_motion_frames",
        int,
        (
            "discriminative, a boxed target: for this many frames after its first box a window "
            "also scores its share of changed pixels less that of its ring (the user's box holds "
            "background and neighbours; what moves in it is the target; 0 = off)"
        ),
        0,
        100_000,
        unit="frames",
    ),
    ParamSpec(
        "start_motion_weight",
        float,
        "discriminative: weight of that changed-pixel cue",
        0,
        5,
    ),
    ParamSpec(
        "start_motion_level",
        int,
        "discriminative: grey-level difference from start_motion_lag frames before that counts "
        "as a changed pixel",
        1,
        255,
    ),
    ParamSpec(
        "start_motion_lag",
        int,
        "discriminative: frames between the two grey images whose difference is that cue",
        1,
        30,
        unit="frames",
    ),
    ParamSpec(
        "search_radius",
        float,
        (
            "discriminative: reach of the search around the predicted centre, as a multiple of "
            "the target's size sqrt(w*h)"
        ),
        0.05,
        10,
    ),
    ParamSpec(
        "scale_step_pct", float, "discriminative: largest scale change per frame", 0, 50, unit="%"
    ),
    ParamSpec(
        "scale_smoothing",
        float,
        "discriminative: share of the found scale change applied per frame",
        0,
        1,
    ),
    ParamSpec(
        "scale_fit_rate",
        float,
        (
            "discriminative: on a confident match the scale is re-fitted at the found centre to "
            "the object-likelihood map (the window, among scale_fit_steps per side within "
            "scale_step_pct, with the most likelihood above the level found on the first box's "
            "edge); this share of the fitted change is applied in place of the swarm's smoothed "
            "scale (0 = off)"
        ),
        0,
        1,
    ),
    ParamSpec(
        "scale_fit_steps",
        int,
        "discriminative: candidate scales per side of 1 in the scale fit, up to scale_step_pct",
        1,
        20,
    ),
    ParamSpec(
        "centre_fit_reach",
        float,
        (
            "discriminative: the found window's centre is re-fitted to the best appearance alone "
            "(the motion prior left out) on a grid within this share of the target's size "
            "sqrt(w*h) around the swarm's centre (0 = off)"
        ),
        0,
        2,
    ),
    ParamSpec(
        "centre_fit_steps",
        int,
        "discriminative: grid points per side of the centre fit, up to centre_fit_reach",
        1,
        20,
    ),
    ParamSpec(
        "centre_fit_rate",
        float,
        "discriminative: share of the centre fit's shift applied",
        0,
        1,
    ),
    ParamSpec(
        "motion_penalty",
        float,
        (
            "discriminative: weight of the motion prior d^2/r^2 (d from the predicted centre, r "
            "the search radius) in the swarm's posterior"
        ),
        0,
        20,
    ),
    ParamSpec(
        "motion_prior_back",
        float,
        (
            "discriminative: the motion prior is free on the segment from the predicted centre "
            "back by this multiple of the velocity (1: to the last centre; a target that slowed "
            "or stopped is not penalised; 0: the predicted point only)"
        ),
        0,
        5,
    ),
    ParamSpec(
        "motion_penalty_max",
        float,
        (
            "discriminative: the most a window loses for its motion (a truncated prior: a target "
            "that truly turned still wins on appearance)"
        ),
        0,
        20,
    ),
    ParamSpec("fitness_eps", float, "guard on D in F = 1/D (eq. 6) and in eq. 9", 1e-9, 0.5),
    ParamSpec(
        "fitness_threshold",
        float,
        "candidates below it are not passed to the Bayes filter",
        0,
        1000,
    ),
    ParamSpec(
        "relative_threshold",
        float,
        (
            "candidates whose similarity (1 - 1/F^2) is below this share of the track's typical "
            "one are not passed either"
        ),
        0,
        1,
    ),
    ParamSpec("fitness_memory", float, "EMA rate of a track's typical fitness", 0.001, 1),
    ParamSpec(
        "occlusion_area",
        float,
        (
            "a chosen window smaller than this share of the reference area is taken as a partly "
            "hidden target: the box keeps its size and predicted motion (0 = off)"
        ),
        0,
        1,
    ),
    ParamSpec(
        "background_weighting",
        bool,
        "down-weight model colours that also surround the target (Comaniciu et al. 2003)",
    ),
    ParamSpec(
        "model_mask",
        bool,
        "build a detected track's model from its moving pixels only, not its whole box",
    ),
    ParamSpec(
        "model_update", float, "share of the reference histogram replaced per tracked frame", 0, 1
    ),
    ParamSpec(
        "learning_rate",
        float,
        "discriminative: share of the target model replaced per confident frame",
        0,
        1,
    ),
    ParamSpec(
        "update_threshold",
        float,
        (
            "discriminative: a frame whose match is below this share of the track's typical one "
            "updates neither the model nor the typical match (a partly hidden target, or a "
            "look-alike)"
        ),
        0,
        1.5,
    ),
    ParamSpec(
        "learn_share",
        float,
        (
            "discriminative, a boxed target: a found match under update_threshold still updates "
            "the model when its box shows at least this share of the track's typical "
            "object-coloured pixels: the target is all there and only changed its look (a "
            "dancer's pose); a target partly hidden shows fewer (0 = off)"
        ),
        0,
        2,
    ),
    ParamSpec(
        "typical_drift",
        float,
        (
            "discriminative: EMA rate at which the typical match follows an accepted match under "
            "update_threshold of it (0 = held until a confident match; then a typical match set "
            "by the first frames, where the model fits itself best, is never reached again and "
            "the model freezes)"
        ),
        0,
        1,
    ),
    # Bayes filter (paper 4.5).
    ParamSpec(
        "selection", str, "how a candidate is chosen", choices=("nearest_motion", "posterior")
    ),
    ParamSpec(
        "motion_sigma_px",
        float,
        "spread of the motion prior in 'posterior' selection",
        0.5,
        200,
        unit="px",
    ),
    ParamSpec(
        "predict_motion",
        bool,
        "scatter the swarm around the motion-predicted window, not the last one",
    ),
    ParamSpec(
        "motion_smoothing", float, "weight of the newest shift in the target's motion vector", 0, 1
    ),
    # Loss and recovery (the paper's future work).
    ParamSpec("max_lost_frames", int, "a track lost this long ends", 0, 10000),
    ParamSpec("lost_search_growth", float, "search widening per lost frame", 1, 3),
    ParamSpec(
        "object_likelihood",
        float,
        (
            "discriminative: a pixel whose colour likelihood is above this counts as object when "
            "measuring how much of a target a box shows"
        ),
        0.5,
        1,
    ),
    ParamSpec(
        "light_normalise",
        bool,
        (
            "a boxed target: bring each frame back to the first frame's light (the median ratio "
            "of their grey levels) before it is searched, so the colour model learned in that "
            "light still matches under a cloud, at dusk or under a flickering lamp"
        ),
    ),
    ParamSpec(
        "light_tolerance",
        float,
        "light_normalise: a brightness change up to this share is left as it is",
        0,
        1,
    ),
    ParamSpec(
        "light_gain_max",
        float,
        (
            "light_normalise: a frame brighter or darker than the first by more than this factor "
            "is left as it is (the lights were switched: a new scene, not a cloud)"
        ),
        1,
        100,
    ),
    ParamSpec(
        "hidden_share",
        float,
        (
            "discriminative, a boxed target: with no candidate, a predicted box that still shows "
            "this share of the track's typical object pixels is the target partly hidden: the box"
            " keeps its predicted motion and stays tracked (0 = never)"
        ),
        0,
        1,
    ),
    ParamSpec(
        "hidden_visible_threshold",
        bool,
        (
            "discriminative, a boxed target partly hidden or lost up to hidden_recent_frames: a "
            "candidate's relative_threshold scales with its share of object pixels (a fence's "
            "gaps hide that part of every cue); under hidden_share it never counts"
        ),
    ),
    ParamSpec(
        "hidden_visible_carry",
        bool,
        (
            "discriminative, a boxed target: hidden_visible_threshold also applies while the "
            "track is tracked on a match it took under that lowered threshold (behind a fence "
            "the plain threshold rejected every other frame's match)"
        ),
    ),
    ParamSpec(
        "hidden_visible_pick",
        float,
        (
            "discriminative, with hidden_visible_threshold in use: only candidates showing at "
            "least this share of the most object pixels any candidate shows are picked from "
            "(0 = off)"
        ),
        0,
        1,
    ),
    ParamSpec(
        "uncertain_reach",
        float,
        (
            "discriminative, a tracked target: a match under update_threshold of its typical one "
            "is taken only within this multiple of the target's size sqrt(w*h) (plus "
            "uncertain_speed_reach times its speed) of the predicted centre while the predicted "
            "box still shows hidden_share of its typical "
            "object-coloured pixels (a look-alike crossing it is not followed; a confident "
            "match, or any once the target has left that box, goes anywhere; 0 = off)"
        ),
        0,
        5,
    ),
    ParamSpec(
        "uncertain_speed_reach",
        float,
        "discriminative: uncertain_reach's reach grows by this multiple of the target's speed",
        0,
        20,
    ),
    ParamSpec(
        "coasting_uncertain_reach",
        float,
        "discriminative: uncertain_reach for a track that coasted as partly hidden last frame",
        0,
        5,
    ),
    ParamSpec(
        "look_change_share",
        float,
        (
            "discriminative, a tracked target without a candidate: while its predicted box shows "
            "between this and 2 minus this times its typical share of object-coloured pixels and "
            "the swarm's best match is within uncertain_reach of it, its look changed (a pose), "
            "it is not hidden: it coasts on, tracked, past max_hidden_frames and "
            "hidden_recent_frames (0 = off)"
        ),
        0,
        1,
    ),
    ParamSpec(
        "max_hidden_frames",
        int,
        "discriminative: the most frames in a row a track is taken as partly hidden",
        0,
        10000,
    ),
    ParamSpec(
        "hidden_recent_frames",
        int,
        (
            "discriminative: a track is taken as partly hidden only within this many frames of "
            "its last confident match"
        ),
        0,
        10000,
    ),
    ParamSpec(
        "lost_seeds",
        int,
        (
            "discriminative: while lost, this many particles start at the grey template's best "
            "matches in the widened search (a re-detection)"
        ),
        0,
        500,
    ),
    ParamSpec(
        "lost_search_max", float, "widest search while lost, as a multiple of shift_px", 1, 50
    ),
    # Motion detection (paper 4.2).
    ParamSpec(
        "detector",
        str,
        (
            "background model: the paper's running average, OpenCV's MOG2, or OpenCV's KNN "
            "(Zivkovic 2006; its shadow label counts as background)"
        ),
        choices=("running_average", "mog2", "knn"),
    ),
    ParamSpec(
        "knn_history",
        int,
        "KNN: frames of history; a stopped object fades into the background over about this many",
        1,
        100000,
        unit="frames",
    ),
    ParamSpec(
        "knn_dist2_threshold",
        float,
        "KNN: squared colour distance within which a background sample matches a pixel",
        1,
        100000,
        unit="grey levels²",
    ),
    ParamSpec("bg_learning_rate", float, "running-average weight of each new frame", 0.0001, 1),
    ParamSpec(
        "light_compensation",
        bool,
        (
            "running average: scale the background by the scene's brightness change each frame "
            "(the median ratio of frame to background), so a cloud, a flickering lamp or dusk "
            "is not read as motion"
        ),
    ),
    ParamSpec(
        "bg_hold_tracks",
        bool,
        "do not learn the background inside tracked windows, so slow objects do not fade into it",
    ),
    ParamSpec(
        "bg_init_frames", int, "frames that build the background before detections count", 1, 1000
    ),
    ParamSpec(
        "bg_init",
        str,
        (
            "how those frames build it: their running mean (the paper), or their per-pixel "
            "median, so an object present from frame 1 that moves during them is not baked in"
        ),
        choices=("average", "median"),
    ),
    ParamSpec(
        "ghost_frames",
        int,
        (
            "a foreground blob that shows no frame-to-frame change this long is background "
            "uncovered (a ghost) or a stopped object, and is masked out until the model learns it"
            " (0 = never)"
        ),
        0,
        100000,
        unit="frames",
    ),
    ParamSpec(
        "ghost_change_share",
        float,
        (
            "share of a blob's pixels that must have changed over the last two frames for it to "
            "count as moving, not still"
        ),
        0,
        1,
    ),
    ParamSpec(
        "shadow_removal",
        bool,
        (
            "remove moving cast shadows: Cucchiara's HSV test (PAMI 2003) paired with a "
            "gradient-texture test, so a dark textured object is kept"
        ),
    ),
    ParamSpec("shadow_alpha", float, "shadow: lowest V/V_bg (how dark a shadow may be)", 0, 1),
    ParamSpec("shadow_beta", float, "shadow: highest V/V_bg (how faint a shadow may be)", 0, 1),
    ParamSpec(
        "shadow_sat", int, "shadow: largest |S - S_bg| (OpenCV 8-bit HSV)", 0, 255, unit="levels"
    ),
    ParamSpec(
        "shadow_hue",
        int,
        "shadow: largest hue difference (OpenCV hue, 0-179, circular)",
        0,
        90,
        unit="levels",
    ),
    ParamSpec(
        "shadow_texture",
        float,
        (
            "shadow: smallest normalised correlation of frame and background gradients in the "
            "window (a shadow keeps the background's texture)"
        ),
        -1,
        1,
    ),
    ParamSpec(
        "shadow_flat_grad",
        float,
        (
            "shadow: RMS gradient below which frame and background windows are both flat, so "
            "texture cannot contradict the shadow"
        ),
        0,
        1000,
        unit="levels/px",
    ),
    ParamSpec(
        "shadow_window_px",
        int,
        "shadow: side of the window the gradient correlation is taken over",
        1,
        51,
        unit="px",
    ),
    ParamSpec(
        "colour_difference",
        bool,
        "difference frames in colour (largest channel difference), not in grey level",
    ),
    ParamSpec(
        "chroma_difference",
        bool,
        (
            "with grey-level differencing, a pixel whose colour changed apart from its "
            "brightness (its largest channel's difference from the mean of the three) by more "
            "than fg_threshold is moving too: a colour on a background of its grey level"
        ),
    ),
    ParamSpec(
        "blur_px",
        int,
        "Gaussian blur before differencing, to ignore sensor noise (0 = none)",
        0,
        31,
        unit="px",
    ),
    ParamSpec("fg_threshold", int, "grey-level difference that counts as motion", 1, 255),
    ParamSpec("open_px", int, "morphological opening kernel (removes specks)", 0, 51, unit="px"),
    ParamSpec("close_px", int, "morphological closing kernel (fills holes)", 0, 51, unit="px"),
    ParamSpec("min_area_px", int, "smallest detection", 1, 1_000_000, unit="px"),
    ParamSpec(
        "births",
        str,
        (
            "what starts tracks in multi-target mode: moving blobs, an object detector (OpenCV's "
            "HOG people detector, or the boxes of a detections file), or both"
        ),
        choices=("motion", "detector", "both"),
    ),
    ParamSpec(
        "detector_every", int, "births from the HOG people detector: run it every N frames", 1, 1000
    ),
    ParamSpec(
        "detector_upscale",
        float,
        (
            "births from the HOG people detector: frame scale before detection (its window finds "
            "people about 100 px tall and taller)"
        ),
        0.5,
        4,
    ),
    ParamSpec(
        "detector_scale_step",
        float,
        (
            "births from the HOG people detector: ratio between the sizes of its image pyramid's "
            "levels (larger: fewer levels, faster, sizes sampled more coarsely)"
        ),
        1.01,
        2,
    ),
    ParamSpec(
        "detector_min_score",
        float,
        "births from the HOG people detector: lowest SVM score kept",
        -5,
        5,
    ),
    ParamSpec(
        "detector_box_width",
        float,
        (
            "births from the HOG people detector: share of the detector window's width kept as "
            "the person's box, centred (its window pads the person)"
        ),
        0.1,
        1,
    ),
    ParamSpec(
        "detector_box_height",
        float,
        (
            "births from the HOG people detector: share of the detector window's height kept as "
            "the person's box, centred"
        ),
        0.1,
        1,
    ),
    ParamSpec(
        "detector_max_misses",
        int,
        (
            "a track born from detections ends after this many detector runs in a row without a "
            "matching detection (0 = never)"
        ),
        0,
        1000,
    ),
    ParamSpec(
        "detection_match_iou",
        float,
        "a detection overlapping a track's box this much (IoU) belongs to it",
        0.01,
        1,
    ),
    ParamSpec(
        "detection_weight",
        float,
        "share of a matched detection's box a tracked box moves onto",
        0,
        1,
    ),
    ParamSpec(
        "detection_learning_rate",
        float,
        (
            "share of a fresh model, taken at the box a detection corrected, a detector-born "
            "track's model learns at each matching detection"
        ),
        0,
        1,
    ),
    ParamSpec(
        "detector_confirm_near",
        bool,
        (
            "births from the HOG people detector: between its full-frame runs, run it around the "
            "births not yet confirmed, so that they confirm in birth_frames frames"
        ),
    ),
    ParamSpec(
        "detector_confirm_margin",
        float,
        (
            "births from the HOG people detector: the region searched around a pending birth, "
            "its detector window grown by this share of its size on every side"
        ),
        0,
        2,
    ),
    ParamSpec(
        "detector_confirm_smallest",
        float,
        (
            "births from the HOG people detector: the smallest person looked for around a "
            "pending birth, as a share of its height"
        ),
        0.3,
        1,
    ),
    ParamSpec(
        "birth_link_iou",
        float,
        (
            "a motion detection overlapping a not yet confirmed birth of the previous frame this "
            "much (IoU) continues it"
        ),
        0.01,
        1,
    ),
    ParamSpec(
        "birth_frames",
        int,
        (
            "frames a detection must persist before it starts a track (detector runs, for "
            "detector births)"
        ),
        1,
        100,
    ),
    ParamSpec(
        "birth_motion_px",
        float,
        "a new detection must move this far over birth_frames (ghosts of the background do not)",
        0,
        1000,
        unit="px",
    ),
    ParamSpec(
        "birth_size_change",
        float,
        (
            "largest size change of a new detection between frames while it is confirmed "
            "(fragments of a half-detected object flicker)"
        ),
        0,
        10,
    ),
    ParamSpec(
        "birth_change_share",
        float,
        (
            "share of a new detection's pixels that must have changed over the last two frames "
            "(the uncovered background does not change)"
        ),
        0,
        1,
    ),
    ParamSpec(
        "birth_max_similarity",
        float,
        (
            "a detection whose colours match its surroundings this well (BC) is background "
            "uncovered, not an object (1 = no check)"
        ),
        0,
        1,
    ),
    ParamSpec(
        "reacquire_similarity",
        float,
        (
            "a new detection this similar (BC) to a lost track's model re-acquires that track "
            "instead of starting one (above 1 = never)"
        ),
        0,
        1.01,
    ),
    ParamSpec(
        "crossing_iou",
        float,
        (
            "two moving tracked tracks whose boxes overlap more than this are crossing: each "
            "keeps its velocity and picks by motion with crossing_motion_sigma_px (0 = off)"
        ),
        0,
        1,
    ),
    ParamSpec(
        "crossing_motion_sigma_px",
        float,
        "the Bayes pick's motion spread while crossing (see motion_sigma_px)",
        0.5,
        200,
        unit="px",
    ),
    ParamSpec(
        "lost_follow_similarity",
        float,
        (
            "a lost motion-born track follows a changing motion detection near it (within "
            "lost_follow_reach) this similar (BC) to its model: it moves there and its lost count "
            "starts again, so a person behind a fence keeps their id (above 1 = never)"
        ),
        0,
        1.01,
    ),
    ParamSpec(
        "lost_follow_reach",
        float,
        (
            "how far from a lost track's centre a detection it follows may be, in track sides "
            "(the longer of width and height), widened as its search is (lost_search_growth)"
        ),
        0,
        20,
    ),
    ParamSpec(
        "lost_follow_found",
        bool,
        "a lost track following a detection (lost_follow_similarity) is tracked there again",
    ),
    ParamSpec(
        "match_margin_pct",
        float,
        "detections within this margin around a track's window belong to it",
        0,
        200,
        unit="%",
    ),
    ParamSpec(
        "distinct_share",
        float,
        (
            "a new track keeps only moving pixels whose colour bin is rarer than this around the "
            "detection, so uncovered background (ghosts) is cut off (0 = keep all)"
        ),
        0,
        1,
    ),
    ParamSpec(
        "birth_extent_reach",
        float,
        (
            "a new motion-born track's box grows to the pixels of its distinct colours connected "
            "to it within this many times its longer side around it (an object there since the "
            "first frames is in the background model and shows only slivers of motion; 0 = off)"
        ),
        0,
        5,
    ),
    ParamSpec(
        "birth_extent_min_share",
        float,
        "birth_extent_reach: a colour bin is the object's if it holds this share of its pixels",
        0.001,
        1,
    ),
    ParamSpec(
        "birth_extent_better",
        bool,
        (
            "birth_extent_reach: the grown box is taken only if it stands out from its "
            "surroundings better than the moving part does (a whole object does; a part grown "
            "onto background of like colours does not)"
        ),
    ),
    ParamSpec(
        "birth_extent_wait",
        int,
        (
            "birth_extent_reach: a birth whose grown box does not stand out waits up to this many "
            "frames for a better view, then starts from its moving part"
        ),
        0,
        1000,
    ),
    ParamSpec(
        "birth_changed_box",
        bool,
        (
            "a new motion-born track not grown by birth_extent_reach, and a young track "
            "settling, take the box of their detection's pixels that changed over the last two "
            "frames, not of its distinct colours' (those cut off the ghost, and also the body "
            "of an object in its surroundings' colours; an object's moving edges bracket all "
            "of it, a ghost never changes)"
        ),
    ),
    ParamSpec(
        "settle_frames",
        int,
        (
            "for this many frames after its birth a track adopts a larger detection around it (a "
            "fuller view of the object) with a new model"
        ),
        0,
        1000,
    ),
    ParamSpec(
        "settle_area_factor",
        float,
        (
            "a detection around a young track is adopted only when its distinct part is more than"
            " this many times the track's area"
        ),
        1,
        10,
    ),
    ParamSpec(
        "max_still_frames",
        int,
        (
            "a detected track whose window shows no motion this long ends: it is background (0 = "
            "never)"
        ),
        0,
        100000,
    ),
    ParamSpec(
        "still_coverage", float, "share of moving pixels below which a window shows no motion", 0, 1
    ),
    ParamSpec(
        "ghost_track_frames",
        int,
        (
            "a motion-born track whose window shows no frame-to-frame change (below "
            "birth_change_share) this many frames in a row while young is uncovered background "
            "(a ghost) and ends (0 = never)"
        ),
        0,
        1000,
        unit="frames",
    ),
    ParamSpec(
        "ghost_check_frames",
        int,
        (
            "how long after its birth a track is young for ghost_track_frames: an object that "
            "stops later is not a ghost"
        ),
        0,
        100000,
        unit="frames",
    ),
    ParamSpec(
        "ghost_travel",
        float,
        (
            "a young motion-born track that has travelled more than this many times its size "
            "sqrt(w*h) from where it was born is an object that stopped, never ended as a ghost "
            "(uncovered background stays where it is; 0 = off)"
        ),
        0,
        100,
    ),
    ParamSpec(
        "border_px",
        int,
        "a track whose window leaves the frame by more than this ends",
        0,
        1000,
        unit="px",
    ),
    ParamSpec(
        "duplicate_iou",
        float,
        "two tracks overlapping more than this are one object: the younger ends",
        0.05,
        1,
    ),
    ParamSpec(
        "duplicate_speed_share",
        float,
        (
            "two overlapping tracks are one object only if their velocities differ by at most "
            "this share of the faster one's speed plus duplicate_speed_floor: two people "
            "crossing move apart, two tracks on one object together (0 = any overlap is a "
            "duplicate)"
        ),
        0,
        10,
    ),
    ParamSpec(
        "duplicate_speed_floor",
        float,
        (
            "px a frame two overlapping tracks' velocities may always differ by and still be one "
            "object (young tracks' velocities are still settling)"
        ),
        0,
        100,
    ),
)
PARAM_SPECS: dict[str, ParamSpec] = {spec.name: spec for spec in _SPECS}


@dataclass(frozen=True)
class TrackerParams:
    """All tunables of the tracker; construct through `make_params` to validate."""

    particles: int = 24
    iterations: int = 12
    shift_px: float = 15.0
    scale_pct: float = 20.0
    inertia: float = 0.7298
    cognitive: float = 1.49618
    social: float = 1.49618
    topology: Topology = "global"
    velocity_clamp: float = 0.5
    search_factor: float = 2.0
    size_memory: float = 0.05
    min_window_px: float = 6.0
    min_visible_px: float = 2.0
    size_reach_max: float = 0.95
    # Generated tuning multi clips, IDF1 mean/worst: 0.686/0.27 -> 0.739/0.26 (aspect 0.25), ->
    # 0.746/0.47 (+ area), -> 0.759/0.59 (+ ghost_travel), -> 0.774/0.66 (+ light_compensation),
    # -> 0.805/0.65 (aspect 0.5: 0.25 swapped two ids on three_movers, IDF1 0.79 against 0.93).
    aspect_change_max: float = 0.5
    area_change_max: float = 2.0
    seed: int = 0
    hue_bins: int = 16
    sat_min: int = 60
    val_min: int = 40
    grey_bins: int = 4
    fitness: FitnessKind = "discriminative"
    motion_fitness: FitnessKind = "centre_surround"
    # TUD-Stadtmitte, births=detector every=1: IDF1 0.19 with centre_surround, 0.26 with this.
    detector_fitness: FitnessKind = "discriminative"
    # TUD every=5, seeds 0-5 (detector_upscale 0.8 as well): IDF1 0.634 -> 0.625 and MOTA
    # 0.605 -> 0.597 with these two (iterations 12, region_px_max 100000 before), CPU ms/frame
    # about 0.85x; iterations 6 alone: IDF1 0.598 (seeds 0-3); region 50000: IDF1 0.616.
    detector_iterations: int = 8
    detector_region_px_max: int = 60_000
    # On top of the above, seeds 0-5: IDF1 0.625 -> 0.625, MOTA 0.597 -> 0.601, CPU 0.89x (same
    # run); 0.6: IDF1 0.615, 0.5: 0.606 (a looser match moves tracks onto poorer boxes).
    detector_skip_search_iou: float = 0.7
    surround_weight: float = 0.5
    surround_pct: float = 50.0
    rgb_bins: int = 16
    likelihood_surround: float = 2.0
    gradient_bins: int = 9
    gradient_cells: int = 3
    gradient_weight: float = 1.0
    template_px: int = 24
    region_px_max: int = 100_000
    # Speed knobs, off: each costs TUD-Stadtmitte tracks. On, bench_multi8 seeds 0-2 CPU fps
    # 19.3 -> 20.6 (same run); TUD HOG births seeds 0-5 IDF1 0.632 -> 0.615, MOTA 0.605 ->
    # 0.596; dev seeds 0-5 0.762 -> 0.762.
    colour_full_resolution: bool = False
    # 40: dev seeds 0-5 0.762 -> 0.770 (Walking2 0.677 -> 0.711), 28: 0.736, 20: 0.722;
    # TUD seeds 0-5 IDF1 0.632 -> 0.616 (40), 0.605 (64), 0.616 (90); bench_multi8 CPU fps
    # 19.3 -> 21.0 (40). Both knobs: 22.4 fps, TUD IDF1 0.595 (seeds 6-11: 0.616 -> 0.580).
    gradient_target_px: float = 0.0
    template_weight: float = 0.5
    # The people of dev TUD-Stadtmitte as single-target clips (bench_mot_people.py, seeds 0-3)
    # AUC 0.276 -> 0.391 (CSRT 0.431): a box drawn over a walker and a man standing beside him
    # stayed on the man. Dev seeds 0-3 0.762 -> 0.762, 0-5 0.762 -> 0.759; generated tuning
    # single-target 0.851 -> 0.849. A narrow peak: 15 or 30 frames give TUD 0.365 / 0.363,
    # weight 0.75 0.357 (README).
    start_motion_frames: int = 20
    start_motion_weight: float = 0.5
    start_motion_level: int = 15
    start_motion_lag: int = 2
    search_radius: float = 1.0
    scale_step_pct: float = 3.0
    scale_smoothing: float = 0.2
    # Dev seeds 0-5 0.732 -> 0.745, generated tuning single-target 0.780 -> 0.824 (README).
    scale_fit_rate: float = 0.5
    scale_fit_steps: int = 3
    # Dev seeds 0-5 0.750 -> 0.759 with uncertain_reach on (ball1 0.748 -> 0.783, Walking2
    # 0.666 -> 0.667); before it 0.745 -> 0.750. Generated tuning single-target 0.837 -> 0.841
    # (seed 0; grey_dancer +0.04, fence_rising_light -0.01); reach 0.1: Man 0.843 -> 0.822.
    centre_fit_reach: float = 0.2
    centre_fit_steps: int = 5
    centre_fit_rate: float = 1.0
    motion_penalty: float = 3.0
    motion_penalty_max: float = 0.3
    motion_prior_back: float = 0.0
    fitness_eps: float = 1e-3
    fitness_threshold: float = 1.2
    relative_threshold: float = 0.75
    fitness_memory: float = 0.1
    occlusion_area: float = 0.6
    background_weighting: bool = False
    model_mask: bool = True
    model_update: float = 0.0
    learning_rate: float = 0.04
    update_threshold: float = 0.95
    learn_share: float = 0.0
    typical_drift: float = 0.0
    selection: SelectionKind = "posterior"
    motion_sigma_px: float = 10.0
    predict_motion: bool = True
    motion_smoothing: float = 0.5
    max_lost_frames: int = 40
    lost_search_growth: float = 1.05
    lost_search_max: float = 5.0
    lost_seeds: int = 4
    object_likelihood: float = 0.6
    hidden_share: float = 0.15  # tuning occlusion lock 0.763 -> 0.777 (0.25 before)
    # Generated tuning single-target AUC mean 0.724 -> 0.761 (fence 0.506 -> 0.646), worst 0.376
    # -> 0.458, lock mean 0.802 -> 0.843; dev AUC 0.747 -> 0.747 (seeds 0-2).
    hidden_visible_threshold: bool = True
    hidden_visible_carry: bool = True
    # awning_flicker lock 0.87 -> 0.88 (0.91 at 0.7, 0.93 at 0.8, but there dev Walking2
    # 0.683 -> 0.679); dev 0.747 -> 0.747, the other generated tuning clips unchanged.
    hidden_visible_pick: float = 0.6
    # Dev AUC (seeds 0-5) 0.745 -> 0.750 (Walking2 0.649 -> 0.666: the hop onto the man in
    # black blocked in 2 of 6 seeds; 0.5 sizes: 0.643); without the speed term ball1 0.748 ->
    # 0.694 (speed x3: 0.734); generated tuning single-target 0.836 -> 0.837, only grey_dancer
    # moved (0.583/0.522 -> 0.587/0.538).
    uncertain_reach: float = 0.3
    uncertain_speed_reach: float = 5.0
    # Dev seeds 0-5 0.759 -> 0.762 (Walking2 0.668 -> 0.677: the first match after coasting
    # behind the man in black was taken at the reach's edge, on him, and the velocity followed;
    # 0.15: 0.759, 0: 0.761); generated tuning single-target 0.849 -> 0.851 (worst 0.678 -> 0.703).
    coasting_uncertain_reach: float = 0.05
    # Generated tuning single-target AUC 0.841 -> 0.849, lock 0.939 -> 0.951 (grey_dancer
    # 0.622/0.596 -> 0.728/0.678, no other clip moved); dev seeds 0-5 0.759 -> 0.759. Without
    # the upper bound or the best-match test Walking2 fell 0.667 -> 0.49.
    look_change_share: float = 0.9
    max_hidden_frames: int = 30
    hidden_recent_frames: int = 8
    detector: DetectorKind = "running_average"
    knn_history: int = 500
    knn_dist2_threshold: float = 400.0
    # 0.005, not 0.02: passing cars left trails in the faster average (CDnet highway F 0.742 ->
    # 0.820, pedestrians 0.882 -> 0.955, step 5; three_movers IDF1 0.872 -> 0.890).
    bg_learning_rate: float = 0.005
    light_compensation: bool = True
    # Generated tuning occlusion clips, lock mean: 0.725 -> 0.763; dev AUC 0.747 -> 0.747.
    light_normalise: bool = True
    light_tolerance: float = 0.05
    light_gain_max: float = 2.0
    bg_hold_tracks: bool = False
    bg_init_frames: int = 5
    # Median start and ghost masking: no gain measured on three_movers (IDF1 0.879 with a
    # 5-frame median, 0.815 with 10, ghost_frames=30 unchanged) or CDnet, so off.
    bg_init: BackgroundInit = "average"
    ghost_frames: int = 0
    ghost_change_share: float = 0.02
    # Off with the running average (CDnet F 0.818 -> 0.816 highway, 0.957 -> 0.951 pedestrians,
    # step 10); on with detector='knn' it is the best mask found (0.953 / 0.944, step 5).
    shadow_removal: bool = False
    shadow_alpha: float = 0.4
    shadow_beta: float = 0.95
    shadow_sat: int = 40
    shadow_hue: int = 48
    shadow_texture: float = 0.5
    shadow_flat_grad: float = 4.0
    shadow_window_px: int = 7
    colour_difference: bool = False
    # Generated tuning multi clips (12 settings x seeds 0-3, with birth_changed_box), IDF1 mean
    # / worst: 0.788 / 0.63 -> 0.864 / 0.69 (magenta, green and striped movers of the road's grey
    # level were born late or never: four_movers_s3 0.71 -> 0.97); colour_difference instead:
    # 0.886 / 0.69, but TUD-Stadtmitte motion births IDF1 (seeds 0-5) 0.101 -> 0.038 (people
    # merge into one blob), with this 0.088.
    chroma_difference: bool = True
    blur_px: int = 5
    fg_threshold: int = 25
    open_px: int = 3
    close_px: int = 7
    min_area_px: int = 150
    births: BirthKind = "motion"
    detector_every: int = 5
    # 0.8, not 1: the pyramid's full-size levels (people under ~125 px tall) go: HOG 0.55x the
    # time, TUD every=5 seeds 0-5 IDF1 0.635 -> 0.634, MOTA 0.580 -> 0.605 (fewer false boxes).
    detector_upscale: float = 0.8
    # 1.1, not OpenCV's 1.05: about 0.6 of the time, TUD every=5 IDF1 0.625 -> 0.628 (seeds 0-2).
    detector_scale_step: float = 1.1
    detector_min_score: float = 0.0
    # HOG boxes on TUD-Stadtmitte: median 195 px tall with peopledetect.py's shrink (0.7 x 0.9)
    # against gt's 155; centred 0.56 x 0.78 doubles their precision at IoU 0.5 (FP 280 -> 76,
    # TP 522 -> 726 over 179 frames).
    detector_box_width: float = 0.56
    detector_box_height: float = 0.78
    # Tracking by detection: without it a track that lost its person coasts on the swarm's best
    # look-alike (TUD every=1: FP 292 with 0, 42-56 with 3 over seeds 0-2).
    detector_max_misses: int = 3
    detection_match_iou: float = 0.3
    detection_weight: float = 0.5
    detection_learning_rate: float = 0.1
    detector_confirm_near: bool = True
    detector_confirm_margin: float = 0.25
    detector_confirm_smallest: float = 0.85
    birth_link_iou: float = 0.3
    birth_frames: int = 3
    birth_motion_px: float = 3.0
    birth_size_change: float = 10.0
    birth_change_share: float = 0.03
    birth_max_similarity: float = 0.8
    reacquire_similarity: float = 0.7
    # Generated tuning multi clips, renders 0-3, with lost_follow: IDF1 0.888 -> 0.889 (six
    # settings; 0.1: 0.887) and lookalike_crossings 0.394 -> 0.400 (another render of it, 0.445
    # -> 0.518: the velocities of two look-alikes crossing head-on fell towards each other's
    # and the duplicate rule ended one); sigma 1.5 / 6 / 10 there: 0.493 / 0.497 / 0.466 (0.518
    # at 3). Holding position and size too (coasting through the crossing): 0.425, dropped; at
    # most 10 / 20 frames in a row (so that the duplicate rule can end one that followed the
    # other's person): 0.397 / 0.390, dropped.
    crossing_iou: float = 0.01
    crossing_motion_sigma_px: float = 3.0
    # Generated tuning multi clips (6 settings x renders 0-3) IDF1 mean 0.872 -> 0.888, worst
    # 0.688 -> 0.726 (stop_and_go s0-s3 0.838/0.797/0.852/0.688 -> 0.909/0.869/0.944/0.764: a
    # mover behind the low fence was lost 60 frames, ended, reborn; striped_pause_park_s3
    # 0.797 -> 0.892; three_movers_tree -0.01 to -0.02); 0.5: 0.881 (before the size check),
    # 0.3: 0.888; lost_follow_found off (followed, but no box until the search finds it):
    # stop_and_go s0/s1/s3 0.860/0.818/0.706. samples/three_movers 0.966 -> 0.962. TUD-Stadtmitte
    # motion births (seeds 0-5, with crossing_iou) IDF1 0.088 -> 0.090, MOTA -0.018 -> -0.013.
    # Births from the HOG detector and single-target tracks are unaffected (golden_tracks).
    lost_follow_similarity: float = 0.4
    # With ghost_track_frames 16, tuning multi / lookalike_crossings IDF1 at reach 0.5 / 1 / 1.5
    # / 2: 0.891 / 0.891 / 0.891 / 0.894 (six_movers_flicker_s1 0.80 -> 0.88) and - / 0.502 /
    # 0.478 / 0.478 (s3 0.35 -> 0.25).
    lost_follow_reach: float = 1.0
    lost_follow_found: bool = True
    match_margin_pct: float = 25.0
    distinct_share: float = 0.1
    # Generated tuning multi clips (12, seeds 0 1, eval of the MP4s), IDF1 mean / worst, MOTA:
    # 0.765 / 0.656, 0.582 -> 0.807 / 0.668, 0.674 (slow_plaza 0.66 / 0.67 -> 0.90 / 0.90);
    # waiting 5 frames for a grown box that stands out cost four_movers_s1 0.78 -> 0.50, so 0.
    # TUD-Stadtmitte motion births IDF1 seeds 0-2 0.095 / 0.046 / 0.112 -> 0.075 / 0.044 / 0.062.
    birth_extent_reach: float = 1.0
    birth_extent_min_share: float = 0.05
    birth_extent_better: bool = True
    birth_extent_wait: int = 0
    # Generated tuning multi clips (seeds 0-3) IDF1 mean 0.782 -> 0.788 alone, 0.864 with
    # chroma_difference (0.806 with colour_difference alone -> 0.886 with it: births and settling
    # no longer take the ghost of a mover there from frame 1, fp_part_big 692 -> 147);
    # TUD-Stadtmitte motion births IDF1 (seeds 0-5) 0.064 -> 0.101.
    birth_changed_box: bool = True
    settle_frames: int = 30
    settle_area_factor: float = 1.3
    max_still_frames: int = 40
    still_coverage: float = 0.02
    # Young motion-born tracks on background uncovered by an object present from frame 1 (tuning
    # clips: four_movers_s1 IDF1 0.64 -> 0.76, the others unchanged; samples unchanged). 16, not
    # 8: a mover coming slowly down from the top edge (1-1.6 px/frame) changes only at its lower
    # edge, under birth_change_share, and was ended every ~10 frames and reborn
    # (lookalike_crossings renders 0-3 IDF1 0.400 -> 0.502, s1 0.522 -> 0.640); the six other
    # tuning multi settings 0.889 -> 0.891 (12: 0.891, lookalike 0.490); TUD-Stadtmitte motion
    # births seeds 0-5 IDF1 0.090 -> 0.089; samples/three_movers unchanged.
    ghost_track_frames: int = 16
    ghost_check_frames: int = 30
    ghost_travel: float = 1.0
    border_px: int = 0
    duplicate_iou: float = 0.5
    # Generated tuning multi clips (6 settings x renders 0-3) IDF1 0.864 -> 0.872 (only
    # six_movers_flicker moved: s0 0.837 -> 0.923, s3 0.809 -> 0.900, two walkers crossing);
    # TUD-Stadtmitte, HOG births every 5th frame, seeds 0-5: IDF1 0.628 -> 0.632, MOTA 0.590 ->
    # 0.605 (seed 0: 0.618 / 0.602 -> 0.625 / 0.595); motion births unchanged. 1.0: 0.868.
    duplicate_speed_share: float = 0.5
    duplicate_speed_floor: float = 1.0

    def __post_init__(self) -> None:
        for spec in _SPECS:
            object.__setattr__(self, spec.name, spec.coerce(getattr(self, spec.name)))

    def replace(self, changes: Mapping[str, Any]) -> TrackerParams:
        """A copy with `changes` applied; raises ParamError (and changes nothing) if any is bad."""
        return make_params(changes, base=self)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def make_params(
    changes: Mapping[str, Any] | None = None,
    *,
    base: TrackerParams | None = None,
    preset: str | None = None,
) -> TrackerParams:
    """Validated parameters: `base` (or `preset`, default 'default') with `changes` applied.

    Raises ParamError naming the first unknown name or out-of-range value.
    """
    if base is None:
        base = preset_params(preset or "default")
    changes = dict(changes or {})
    unknown = sorted(set(changes) - set(PARAM_SPECS))
    if unknown:
        raise ParamError(f"unknown parameter {unknown[0]!r}; known: {', '.join(PARAM_SPECS)}")
    coerced = {name: PARAM_SPECS[name].coerce(value) for name, value in changes.items()}
    return dataclasses.replace(base, **coerced)


# The paper as written: swarm around the last window (15 px, 20 %), 20 particles, 15 iterations,
# F = 1/D over every pixel's hue, and the candidate nearest in motion wins (eq. 9).
_PAPER = TrackerParams(
    particles=20,
    iterations=15,
    shift_px=15.0,
    scale_pct=20.0,
    topology="global",
    hue_bins=16,
    sat_min=0,
    val_min=0,
    grey_bins=0,
    fitness="bhattacharyya",
    motion_fitness="bhattacharyya",
    detector_fitness="bhattacharyya",
    detector_iterations=0,
    detector_region_px_max=0,
    colour_full_resolution=False,
    gradient_target_px=0.0,
    detector_skip_search_iou=0.0,
    detector_upscale=1.0,
    fitness_threshold=1.5,
    birth_max_similarity=1.0,
    birth_change_share=0.0,
    bg_hold_tracks=False,
    birth_size_change=10.0,
    reacquire_similarity=1.01,
    lost_follow_similarity=1.01,
    crossing_iou=0.0,
    match_margin_pct=0.0,
    settle_frames=0,
    birth_extent_reach=0.0,
    birth_changed_box=False,
    duplicate_speed_share=0.0,
    max_still_frames=0,
    ghost_track_frames=0,
    distinct_share=0.0,
    relative_threshold=0.0,
    occlusion_area=0.0,
    background_weighting=False,
    model_mask=False,
    model_update=0.0,
    selection="nearest_motion",
    predict_motion=False,
    motion_smoothing=1.0,
    size_memory=0.0,
    bg_learning_rate=0.05,
    colour_difference=False,
    chroma_difference=False,
    lost_search_growth=1.0,
    lost_search_max=1.0,
    aspect_change_max=0.0,
    area_change_max=0.0,
    ghost_travel=0.0,
    light_compensation=False,
    light_normalise=False,
    hidden_share=0.25,
    hidden_visible_threshold=False,
    hidden_visible_carry=False,
    hidden_visible_pick=0.0,
    uncertain_reach=0.0,
    coasting_uncertain_reach=0.0,
    look_change_share=0.0,
    start_motion_frames=0,
    scale_fit_rate=0.0,
    centre_fit_reach=0.0,
)
PRESETS: dict[str, TrackerParams] = {"default": TrackerParams(), "paper": _PAPER}


def preset_params(name: str) -> TrackerParams:
    """The named preset; raises ParamError for an unknown name."""
    if name not in PRESETS:
        raise ParamError(f"preset must be one of {', '.join(sorted(PRESETS))}, got {name!r}")
    return PRESETS[name]


def parse_assignment(text: str) -> tuple[str, Any]:
    """Split a CLI `NAME=VALUE` into its parts; the value is coerced by `make_params`."""
    name, sep, value = text.partition("=")
    name = name.strip()
    if not sep or not name:
        raise ParamError(f"expected NAME=VALUE, got {text!r}")
    if name not in PARAM_SPECS:
        raise ParamError(f"unknown parameter {name!r}; known: {', '.join(PARAM_SPECS)}")
    return name, value.strip()


class ParamFeed:
    """Parameter changes posted from any thread, taken by the tracking loop between frames.

    `post` validates at once (so a bad change is refused to its caller and nothing is
    half-applied); `take` returns the newest full parameter set, or None if nothing changed.
    """

    def __init__(self, params: TrackerParams) -> None:
        self._lock = threading.Lock()
        self._params = params
        self._changed = False

    def post(self, changes: Mapping[str, Any]) -> TrackerParams:
        with self._lock:
            self._params = self._params.replace(changes)
            self._changed = True
            return self._params

    def take(self) -> TrackerParams | None:
        with self._lock:
            if not self._changed:
                return None
            self._changed = False
            return self._params

    @property
    def current(self) -> TrackerParams:
        with self._lock:
            return self._params
