"""The tracker: the state the pure stages work on, and their order per frame.

detection (core/motion.py's MotionDetector, or an object detector's boxes) -> search per
track (core/hue_search.py: the paper's hue PSO and Bayes pick; core/search.py: the
discriminative search) -> lifecycle (core/lifecycle.py: corrections from detections,
settling, ends, births). The stages return decisions and new values; only this module
writes them into the tracks, and it holds the random generator, the pending births and the
object detector.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .boxes import clip_xywh, cxcywh_to_xywh, xywh_to_cxcywh
from .hue_search import (
    bin_scheme,
    blend_hue_model,
    hue_fitness_here,
    hue_fix,
    hue_model,
    run_hue_search,
    typical_after,
)
from .lifecycle import (
    MotionBirth,
    PendingBirth,
    assign_detections,
    crossing_ids,
    detector_births,
    followed_box,
    motion_births,
    settlement,
    still_frames_after,
    tracks_to_end,
    unchanged_frames_after,
)
from .motion import MotionDetector, changed_pixels, global_gain
from .params import TrackerParams
from .people import detect_people, detect_people_near, people_hog
from .search import (
    FrameFeatures,
    discriminative_fix,
    discriminative_search,
    frame_features,
    model_settings,
    partly_hidden_fix,
    pick_discriminative,
    predicted_centre,
    predicted_fix,
)
from .target_model import TargetModel, blend_models, build_model, edge_likelihood
from .types import Detections, FrameUpdate, SwarmTrace, TrackFix, TrackLike, TrackOutput, TrackState


@dataclass
class _Track:
    """Mutable state of one track. centre, size, velocity: (2,) pixels (per frame)."""

    track_id: int
    centre: np.ndarray
    size: np.ndarray
    velocity: np.ndarray
    model: np.ndarray
    reference_bgr: np.ndarray  # the frame the model was taken from
    reference_box: tuple[int, int, int, int]  # xyxy in that frame
    reference_mask: np.ndarray | None
    first_frame: int
    last_centre: np.ndarray
    reference_size: np.ndarray
    first_centre: np.ndarray  # where it was born
    lost_frames: int = 0
    fitness: float = 0.0
    typical_fitness: float = 0.0
    still_frames: int = 0
    unchanged_frames: int = 0  # young, motion-born: frames in a row without change
    tracked: bool = True
    target_model: TargetModel | None = None  # the discriminative fitness's model
    from_detector: bool = False  # born from an object detector: standing still is no reason to end
    detector_misses: int = 0  # detector runs in a row without a matching detection
    hidden_frames: int = 0  # frames in a row taken as partly hidden (discriminative)
    since_confident: int = 0  # frames since the last confident match (discriminative)
    typical_share: float = 0.0  # typical share of object pixels in the box (discriminative)
    edge_likelihood: float = 0.0  # P(object | colour) on the first box's edge (the scale fit's)

    def box_xywh(self) -> np.ndarray:
        return cxcywh_to_xywh(np.concatenate([self.centre, self.size]))


def track_output(track: TrackLike, frame_wh: tuple[int, int], params: TrackerParams) -> TrackOutput:
    """What a track reports in a frame: its box clipped to the frame, as annotations are, and
    `lost` when that part is narrower or lower than `min_visible_px` (a target sliding off
    the edge is not a tracked box of zero width). Reporting only: the track's own state,
    and so the search, is not changed."""
    box = clip_xywh(track.box_xywh(), *frame_wh)
    visible = bool(box[2] >= params.min_visible_px and box[3] >= params.min_visible_px)
    state: TrackState = "tracked" if track.tracked and visible else "lost"
    return TrackOutput(
        track.track_id,
        (float(box[0]), float(box[1]), float(box[2]), float(box[3])),
        float(min(track.fitness, 1.0 / params.fitness_eps)),
        state,
    )


def _took_lowered_match(track: _Track, params: TrackerParams) -> bool:
    """A tracked track whose last match was under relative_threshold of its typical one: it
    was accepted only through hidden_visible_threshold (the target still behind the fence)."""
    return (
        track.tracked
        and track.typical_fitness > 0
        and track.fitness < params.relative_threshold * track.typical_fitness
    )


def detector_track_search(params: TrackerParams) -> TrackerParams:
    """The parameters of a detector-born track's search: `iterations` and `region_px_max`
    replaced by their detector_ values when those are set (the same object when not)."""
    changes: dict[str, int] = {}
    if params.detector_iterations > 0:
        changes["iterations"] = params.detector_iterations
    if params.detector_region_px_max > 0:
        changes["region_px_max"] = params.detector_region_px_max
    return params.replace(changes) if changes else params


class Tracker:
    """Tracks one target from `init_xywh`, or every moving object when it is None.

    `update(frame)` takes BGR frames in order; `set_params` applies new parameters from the
    next frame on (the random generator is seeded once, at construction).
    """

    def __init__(
        self,
        params: TrackerParams,
        *,
        frame_size: tuple[int, int],
        init_xywh: tuple[float, float, float, float] | None = None,
    ) -> None:
        self.params = params
        self._detector_search = detector_track_search(params)
        self._crossing_search: TrackerParams | None = None  # made on first use (_crossing_params)
        self.width, self.height = frame_size
        self.rng = np.random.default_rng(params.seed)
        self.single_target = init_xywh is not None
        self._init_xywh = None if init_xywh is None else np.asarray(init_xywh, dtype=np.float64)
        if self._init_xywh is not None and (self._init_xywh[2] < 1 or self._init_xywh[3] < 1):
            raise ValueError(
                f"init box must have width and height >= 1 px, got {list(init_xywh or ())}"
            )
        # births='detector' needs no motion masks (TUD every=5: IDF1 0.645 with them, 0.658
        # without, and a tenth of the time saved); built when births change to need them.
        self.detector: MotionDetector | None = None
        self._ensure_motion_detector()
        self.tracks: list[_Track] = []
        self._births: list[MotionBirth] = []
        self._next_id = 1
        self.frame_index = 0
        self.external_detections: Detections | None = None
        self._pending: list[PendingBirth] = []
        self._hog: cv2.HOGDescriptor | None = None
        self._light_reference: np.ndarray | None = None  # grey of the boxed target's first frame
        self._start_greys: list[np.ndarray] = []  # a boxed target's last frames, for `changed`
        self._changed: np.ndarray | None = None  # this frame's changed pixels (start_motion_*)

    def _fitness_kind(self, track: _Track | None = None, *, from_detector: bool = False) -> str:
        """The fitness of a track: one for a target the user boxed, one for tracks born from
        motion detections, one for tracks born from an object detector's boxes."""
        if self.single_target:
            return self.params.fitness
        if from_detector or (track is not None and track.from_detector):
            return self.params.detector_fitness
        return self.params.motion_fitness

    def set_params(self, params: TrackerParams) -> None:
        rebuild_models = (
            bin_scheme(params) != bin_scheme(self.params)
            or params.model_mask != self.params.model_mask
            or params.background_weighting != self.params.background_weighting
            or params.surround_pct != self.params.surround_pct
        )
        rebuild_target_models = model_settings(params) != model_settings(self.params)
        self.params = params
        self._detector_search = detector_track_search(params)
        self._crossing_search = None
        if self.detector is not None:
            self.detector.set_params(params)
        self._ensure_motion_detector()
        if rebuild_models:
            for track in self.tracks:
                mask = track.reference_mask if params.model_mask else None
                track.model = self._model_for(track.reference_bgr, track.reference_box, mask)
        for track in self.tracks:
            if self._fitness_kind(track) == "discriminative" and (
                track.target_model is None or rebuild_target_models
            ):
                x1, y1, x2, y2 = track.reference_box
                track.target_model = build_model(
                    track.reference_bgr,
                    np.array([x1, y1, x2 - x1, y2 - y1], float),
                    model_settings(params),
                )

    def _ensure_motion_detector(self) -> None:
        """A motion detector in multi-target mode whenever births use motion."""
        if self.detector is None and not self.single_target and self.params.births != "detector":
            self.detector = MotionDetector(self.params)

    # -- lifecycle ---------------------------------------------------------------------------

    def _model_for(
        self, frame: np.ndarray, box_xyxy: tuple[int, int, int, int], mask: np.ndarray | None
    ) -> np.ndarray:
        return hue_model(frame, box_xyxy, mask, self.params)

    def _start_track(
        self,
        frame: np.ndarray,
        box_xywh: np.ndarray,
        mask: np.ndarray | None,
        *,
        from_detector: bool = False,
    ) -> None:
        x, y, w, h = box_xywh
        x1, y1 = int(max(0, np.floor(x))), int(max(0, np.floor(y)))
        x2, y2 = int(min(self.width, np.ceil(x + w))), int(min(self.height, np.ceil(y + h)))
        if x2 - x1 < 1 or y2 - y1 < 1:
            return
        patch_mask = None if mask is None else mask[y1:y2, x1:x2].copy()
        use_mask = patch_mask if self.params.model_mask else None
        centre = xywh_to_cxcywh(np.asarray(box_xywh, dtype=np.float64))
        target_model = (
            build_model(frame, np.asarray(box_xywh, dtype=np.float64), model_settings(self.params))
            if self._fitness_kind(from_detector=from_detector) == "discriminative"
            else None
        )
        self.tracks.append(
            _Track(
                track_id=self._next_id,
                centre=centre[:2].copy(),
                size=centre[2:].copy(),
                velocity=np.zeros(2),
                model=self._model_for(frame, (x1, y1, x2, y2), use_mask),
                reference_bgr=frame,
                reference_box=(x1, y1, x2, y2),
                reference_mask=patch_mask,
                first_frame=self.frame_index,
                last_centre=centre[:2].copy(),
                reference_size=centre[2:].copy(),
                first_centre=centre[:2].copy(),
                fitness=0.0,
                target_model=target_model,
                from_detector=from_detector,
                edge_likelihood=0.0
                if target_model is None or self.params.scale_fit_rate <= 0
                else edge_likelihood(
                    frame,
                    np.asarray(box_xywh, dtype=np.float64),
                    target_model.colour_likelihood,
                    self.params.rgb_bins,
                    self.params.scale_step_pct / 100.0,
                ),
            )
        )
        self._next_id += 1

    def _motion_births(self, frame: np.ndarray, detections: Detections) -> None:
        """Births, and re-acquisitions of lost tracks, from this frame's motion detections."""
        step = motion_births(frame, detections, self.tracks, self._births, self.params)
        for index, box in step.followed:
            self._follow_lost(self.tracks[index], box)
        for index, box in step.reacquired:
            track = self.tracks[index]
            track.centre = xywh_to_cxcywh(box)[:2].copy()
            track.velocity = np.zeros(2)
        for box, mask in step.starts:
            self._start_track(frame, box, mask)
        self._births = step.pending

    def _follow_lost(self, track: _Track, box_xywh: np.ndarray) -> None:
        """A lost track moves onto the motion detection it follows: seen there now (its lost
        count starts again), at the smoothed shift per frame since it was last seen. With
        `lost_follow_found` it is tracked again (reports its box); without, it stays lost until
        its search finds it."""
        centre = xywh_to_cxcywh(box_xywh)[:2]
        shift = (centre - track.last_centre) / max(track.lost_frames, 1)
        smoothing = self.params.motion_smoothing
        track.velocity = smoothing * shift + (1 - smoothing) * track.velocity
        track.centre, track.last_centre = centre.copy(), centre.copy()
        track.lost_frames = 0
        track.tracked = self.params.lost_follow_found

    def _settle(self, frame: np.ndarray, detections: Detections) -> None:
        """Young tracks adopt a larger detection around them (see lifecycle.settlement)."""
        p = self.params
        for track in self.tracks:
            found = settlement(frame, detections, track, self.frame_index, p)
            if found is None:
                continue
            centre = xywh_to_cxcywh(found.box_xywh)
            track.centre, track.size = centre[:2].copy(), centre[2:].copy()
            track.reference_size, track.last_centre = centre[2:].copy(), centre[:2].copy()
            track.reference_bgr, track.reference_box, track.reference_mask = (
                frame,
                found.box_xyxy,
                found.patch_mask,
            )
            track.model = self._model_for(
                frame, found.box_xyxy, found.patch_mask if p.model_mask else None
            )

    def _count_still(self, detections: Detections) -> None:
        mask, changed = detections.foreground_mask, detections.changed_mask
        for track in self.tracks:
            if mask is not None and self.params.max_still_frames:
                track.still_frames = still_frames_after(mask, track, self.params)
            if changed is not None and self.params.ghost_track_frames:
                track.unchanged_frames = unchanged_frames_after(
                    changed, track, self.frame_index, self.params
                )

    def _search_params(self, track: _Track) -> TrackerParams:
        """The parameters a track searches with: detector-born tracks' own search effort
        (detector_track_search), the tracker's parameters for every other track."""
        return self._detector_search if track.from_detector else self.params

    def _crossing_params(self) -> TrackerParams:
        """The parameters of a crossing motion-born track's search (crossing_ids: never a
        detector-born one): the pick's motion spread is `crossing_motion_sigma_px`. Made once
        per parameter set, not per search (a replace validates every parameter, ~0.3 ms)."""
        if self._crossing_search is None:
            p = self.params
            self._crossing_search = p.replace({"motion_sigma_px": p.crossing_motion_sigma_px})
        return self._crossing_search

    def _fitness_here(self, track: _Track, frame: np.ndarray) -> float:
        """Fitness of a track's current window in this frame (its score on the frame it starts)."""
        p = self._search_params(track)  # scored as its searches will score it
        target_model = track.target_model
        if self._fitness_kind(track) == "discriminative" and target_model is not None:
            outcome = discriminative_search(
                frame, None, track, target_model, p, self.rng, start_only=True
            )
            return float(outcome.best_appearance[0])
        return hue_fitness_here(frame, track, p, fitness_kind=self._fitness_kind(track))

    # -- search ------------------------------------------------------------------------------

    def _detected_instead(self, people: np.ndarray | None) -> set[int]:
        """Ids of the tracks whose search this frame's detector boxes replace
        (`detector_skip_search_iou`): tracked, detector-born tracks whose predicted box a
        detection overlaps at least that much; _follow_detections then moves them onto it.
        Only on the HOG detector's full-frame runs: a detections file's boxes come every frame
        (searching never again was not measured)."""
        p = self.params
        if (
            people is None
            or self.external_detections is not None
            or p.detector_skip_search_iou <= 0
            or not len(people)
        ):
            return set()
        candidates = [t for t in self.tracks if t.tracked and t.from_detector]
        if not candidates:
            return set()
        predicted = np.array(
            [cxcywh_to_xywh(np.concatenate([predicted_centre(t, p), t.size])) for t in candidates]
        )
        link = assign_detections(predicted, people, min_iou=p.detector_skip_search_iou)
        return {candidates[int(ti)].track_id for ti, _ in link.pairs}

    def _shared_features(self, frame: np.ndarray, tracks: list[_Track]) -> FrameFeatures | None:
        """The frame's grey levels and colour bins, made once when two or more of `tracks` run the
        discriminative search (their regions span most of a 640x480 frame each: TUD-Stadtmitte's
        people are half its height); None for one track, whose region is smaller than the frame.
        The same values as each region converting its own pixels."""
        searching = sum(
            1
            for t in tracks
            if t.target_model is not None and self._fitness_kind(t) == "discriminative"
        )
        return frame_features(frame, self.params) if searching >= 2 else None

    def _search_and_fix(
        self,
        track: _Track,
        frame: np.ndarray,
        shared: FrameFeatures | None = None,
        *,
        crossing: bool = False,
    ) -> SwarmTrace:
        """One track's search in this frame, stored as its new state; returns the search's trace.
        shared: the frame's features when several tracks search it (_shared_features);
        crossing: it overlaps another moving track (crossing_ids): its pick weighs motion
        more and it keeps its velocity."""
        held = track.velocity.copy()
        trace = self._search_and_store(track, frame, shared, crossing=crossing)
        if crossing and track.tracked:
            # Two look-alikes overlapping: the picks settle on their union and the velocities
            # fall towards each other's; their motion before is what tells them apart.
            track.velocity = held
        return trace

    def _search_and_store(
        self, track: _Track, frame: np.ndarray, shared: FrameFeatures | None, *, crossing: bool
    ) -> SwarmTrace:
        p = self._crossing_params() if crossing else self._search_params(track)
        target_model = track.target_model
        if self._fitness_kind(track) == "discriminative" and target_model is not None:
            outcome = discriminative_search(
                frame,
                None if shared is None else shared.grey,
                track,
                target_model,
                p,
                self.rng,
                colour_bins=None if shared is None else shared.colour_bins,
                typical_share=track.typical_share,
                coasting=track.hidden_frames > 0,
                changed=self._changed,
            )
            # Only just lost: later, the widening search took a corner look-alike (tree_cloud).
            result = pick_discriminative(
                outcome,
                track,
                p,
                hidden=self.single_target
                and (
                    track.hidden_frames > 0
                    or 0 < track.lost_frames <= p.hidden_recent_frames
                    or (p.hidden_visible_carry and _took_lowered_match(track, p))
                ),
                typical_share=track.typical_share,
                fit_level=track.edge_likelihood,
            )
            # Only a boxed target coasts while partly hidden: detector-born tracks have their
            # detections (coasting them measured TUD-Stadtmitte IDF1 0.611 -> 0.528).
            hidden = (
                partly_hidden_fix(
                    track,
                    result,
                    outcome,
                    p,
                    hidden_frames=track.hidden_frames,
                    since_confident=track.since_confident,
                    typical_share=track.typical_share,
                )
                if self.single_target
                else None
            )
            fix = hidden if hidden is not None else discriminative_fix(track, result, p)
            track.hidden_frames = track.hidden_frames + 1 if hidden is not None else 0
            track.since_confident = 0 if fix.learn else track.since_confident + 1
            self._store(track, fix)
            box = np.concatenate([fix.centre, fix.size])[None]
            share = None  # the box's object-pixel share, measured when needed
            learn = fix.learn
            if (
                not learn
                and self.single_target
                and hidden is None
                and result.window_cxcywh is not None
                and p.learn_share > 0
                and track.typical_share > 0
            ):
                # A match fallen under update_threshold with all of the target's colours in
                # its box: the look changed (a pose), not a cover; learning it keeps the model
                # from freezing on the first frames' look.
                share = float(outcome.scorer.object_share(box)[0])
                learn = share >= p.learn_share * track.typical_share
            if learn and track.target_model is not None:
                if share is None:
                    share = float(outcome.scorer.object_share(box)[0])
                track.typical_share = typical_after(track.typical_share, share, p.fitness_memory)
                fresh = build_model(
                    frame,
                    track.box_xywh(),
                    model_settings(p),
                    grey=None if shared is None else shared.grey,
                    colour_bins=None if shared is None else shared.colour_bins,
                )
                track.target_model = blend_models(track.target_model, fresh, p.learning_rate)
        else:
            result = run_hue_search(
                frame,
                track,
                p,
                fitness_kind=self._fitness_kind(track),
                single_target=self.single_target,
                rng=self.rng,
            )
            fix = hue_fix(track, result, p, single_target=self.single_target)
            self._store(track, fix)
            if fix.learn and result.model_counts is not None:
                track.model = blend_hue_model(track.model, result.model_counts, p.model_update)
        return result.trace

    @staticmethod
    def _store(track: _Track, fix: TrackFix) -> None:
        track.centre, track.size, track.velocity = fix.centre, fix.size, fix.velocity
        track.last_centre, track.reference_size = fix.last_centre, fix.reference_size
        track.lost_frames, track.tracked = fix.lost_frames, fix.tracked
        track.fitness, track.typical_fitness = fix.fitness, fix.typical_fitness

    # -- per frame ---------------------------------------------------------------------------

    def update(self, frame_bgr: np.ndarray, detections: Detections | None = None) -> FrameUpdate:
        """Track one frame; returns every live track's state and the swarm traces.

        detections: boxes from an outside detector for this frame; used for births when
        params.births is 'detector' or 'both'.
        """
        self.external_detections = detections
        if frame_bgr.shape[:2] != (self.height, self.width):
            raise ValueError(
                f"frame must be {self.width}x{self.height}, got "
                f"{frame_bgr.shape[1]}x{frame_bgr.shape[0]}"
            )
        p = self.params
        detections = Detections.empty()
        if self.detector is not None:
            hold = (
                np.array([t.box_xywh() for t in self.tracks if t.tracked]).reshape(-1, 4)
                if p.bg_hold_tracks
                else None
            )
            detections = self.detector.apply(frame_bgr, hold)
        swarms: list[SwarmTrace] = []
        if self.single_target and p.light_normalise:
            frame_bgr = self._light_normalised(frame_bgr)
        self._changed = self._start_changed(frame_bgr)
        # The detector before the searches: a pure function of the frame (its place changes
        # nothing), and its boxes can stand in for some tracks' searches.
        people = self._object_detections(frame_bgr)
        if self._init_xywh is not None:
            self._start_track(frame_bgr, self._init_xywh, None)
            self._init_xywh = None
            if self.tracks:
                self.tracks[0].fitness = self._fitness_here(self.tracks[0], frame_bgr)
        else:
            detected = self._detected_instead(people)
            searching = [t for t in self.tracks if t.track_id not in detected]
            shared = self._shared_features(frame_bgr, searching)
            crossing = crossing_ids(self.tracks, p)
            swarms = [
                self._search_and_fix(track, frame_bgr, shared, crossing=track.track_id in crossing)
                for track in searching
            ]
            for track in self.tracks:
                if track.track_id in detected:
                    # _follow_detections then moves it onto the detection; its model learns.
                    self._store(track, predicted_fix(track, p, track.fitness))
                    track.hidden_frames = track.since_confident = 0
        if people is not None:
            self._follow_detections(frame_bgr, people)
        pending_found = None if people is not None else self._pending_detections(frame_bgr)
        if self.detector is not None:
            self._settle(frame_bgr, detections)
            self._count_still(detections)
        ended = self._end_tracks()
        if self.detector is not None and p.births != "detector":
            self._motion_births(frame_bgr, detections)
        if people is not None:
            self._births_from_detector(frame_bgr, people)
        elif pending_found is not None:
            self._births_from_detector(frame_bgr, pending_found)
        outputs = tuple(track_output(t, (self.width, self.height), p) for t in self.tracks)
        update = FrameUpdate(self.frame_index, outputs, tuple(swarms), detections, p, ended)
        self.frame_index += 1
        return update

    def _start_changed(self, frame_bgr: np.ndarray) -> np.ndarray | None:
        """The pixels changed since `start_motion_lag` frames before, in a boxed target's first
        `start_motion_frames` frames (None otherwise, and in the first `start_motion_lag`)."""
        p = self.params
        if not (
            self.single_target
            and p.fitness == "discriminative"
            and p.start_motion_weight > 0
            and self.frame_index < p.start_motion_frames
        ):
            self._start_greys = []
            return None
        grey = cv2.cvtColor(frame_bgr, cv2.COLOR_BGR2GRAY)
        earlier = self._start_greys
        changed = (
            changed_pixels(grey, earlier[-p.start_motion_lag], p.start_motion_level)
            if len(earlier) >= p.start_motion_lag
            else None
        )
        self._start_greys = [*earlier, grey][-p.start_motion_lag :]
        return changed

    def _light_normalised(self, frame_bgr: np.ndarray) -> np.ndarray:
        """The frame brought back to the light of the first frame when the scene's brightness
        changed since by more than `light_tolerance` and at most `light_gain_max` times (a
        cloud, dusk, a lamp): the colour model was learned in that light, and its joint
        colour bins shift with it."""
        step = 4
        # Rows first (a view OpenCV reads in place), then columns: the same grey levels as
        # converting frame_bgr[::step, ::step], which OpenCV would copy first (4x the cost).
        grey = cv2.cvtColor(frame_bgr[::step], cv2.COLOR_BGR2GRAY)[:, ::step]
        if self._light_reference is None or self._light_reference.shape != grey.shape:
            self._light_reference = grey.astype(np.float32)
            return frame_bgr
        gain = global_gain(grey, self._light_reference, step_px=1)
        p = self.params
        if (
            abs(gain - 1.0) <= p.light_tolerance
            or not 1.0 / p.light_gain_max <= gain <= p.light_gain_max
        ):
            # Beyond light_gain_max the light is a new scene (lights switched on: OTB Man's
            # frames brighten 5.6x); scaling back would crush the colours into a few bins.
            return frame_bgr
        return cv2.convertScaleAbs(frame_bgr, alpha=1.0 / gain)

    # -- births and corrections from an object detector -------------------------------------

    def _object_detections(self, frame: np.ndarray) -> np.ndarray | None:
        """This frame's object boxes (K, 4) when births use a detector and it ran: the
        caller's (a detections file) or OpenCV's HOG people detector every `detector_every`
        frames; None otherwise."""
        p = self.params
        if self.single_target or p.births == "motion":
            return None
        if self.external_detections is not None:
            return self.external_detections.boxes_xywh
        if self.frame_index % p.detector_every:
            return None
        if self._hog is None:
            self._hog = people_hog()
        return detect_people(
            frame,
            upscale=p.detector_upscale,
            scale_step=p.detector_scale_step,
            min_score=p.detector_min_score,
            hog=self._hog,
            box_share=(p.detector_box_width, p.detector_box_height),
        ).boxes_xywh

    def _pending_detections(self, frame: np.ndarray) -> np.ndarray | None:
        """Between full-frame HOG runs, people found only around the births still pending
        (`detector_confirm_near`), so that a birth takes `birth_frames` frames to confirm, not
        `birth_frames` runs; None when there is nothing to confirm or it is off."""
        p = self.params
        if (
            not p.detector_confirm_near
            or not self._pending
            or self.external_detections is not None
            or self.single_target
            or p.births == "motion"
        ):
            return None
        if self._hog is None:
            self._hog = people_hog()
        return detect_people_near(
            frame,
            np.array([b.box_xywh for b in self._pending]),
            margin=p.detector_confirm_margin,
            smallest=p.detector_confirm_smallest,
            scale_step=p.detector_scale_step,
            min_score=p.detector_min_score,
            hog=self._hog,
            box_share=(p.detector_box_width, p.detector_box_height),
        ).boxes_xywh

    def _follow_detections(self, frame: np.ndarray, boxes_xywh: np.ndarray) -> None:
        """Tracks matched by a detection move part way onto it (the detector's box fixes the
        swarm's drift in size); a lost track matched by one is found again there."""
        p = self.params
        for track in self.tracks:
            track.detector_misses += 1
        if not self.tracks or not len(boxes_xywh):
            return
        link = assign_detections(
            np.array([t.box_xywh() for t in self.tracks]), boxes_xywh, min_iou=p.detection_match_iou
        )
        for ti, di in link.pairs:
            track = self.tracks[int(ti)]
            track.centre, track.size = followed_box(track, boxes_xywh[int(di)], p)
            track.reference_size = track.size.copy()
            track.last_centre = track.centre.copy()
            if not track.tracked:
                track.tracked, track.lost_frames, track.velocity = True, 0, np.zeros(2)
            track.still_frames = 0
            track.detector_misses = 0
            if track.target_model is not None and p.detection_learning_rate > 0:
                # A detection says the box is on a person: learn from it, or the frozen model
                # of the birth frame falls below the lost threshold within a few frames while
                # the detector does not run (TUD every=5: IDF1 0.40 -> 0.60).
                fresh = build_model(frame, track.box_xywh(), model_settings(p))
                track.target_model = blend_models(
                    track.target_model, fresh, p.detection_learning_rate
                )

    def _births_from_detector(self, frame: np.ndarray, boxes_xywh: np.ndarray) -> None:
        """Detections that belong to no track and persist `birth_frames` detector runs (full
        frame, or the crops around pending births in between) start tracks (people who stand
        still from the first frame are never in a motion mask)."""
        self._pending, born = detector_births(self.tracks, self._pending, boxes_xywh, self.params)
        for box in born:
            self._start_track(frame, box, None, from_detector=True)
            if (
                self.tracks
                and self.tracks[-1].from_detector
                and self.tracks[-1].first_frame == self.frame_index
            ):
                # Its typical match is its score where it was born: starting from 0, the first
                # search's pick, whatever it is, would set a bar that nothing fails.
                track = self.tracks[-1]
                track.fitness = track.typical_fitness = self._fitness_here(track, frame)

    def _end_tracks(self) -> tuple[int, ...]:
        if self.single_target:
            return ()
        ended = tracks_to_end(self.tracks, self.params, (self.width, self.height))
        self.tracks = [t for t in self.tracks if t.track_id not in ended]
        return ended
