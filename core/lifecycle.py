"""Track lifecycle: births, corrections and ends, as decisions the tracker applies.

From an object detector's boxes (births='detector' or 'both'): which detection belongs to
which track, and which unmatched detections have persisted long enough to start a track.
From motion detections (births='motion' or 'both'): which detections are new objects (they
persist, move, change and stand out from their surroundings), which re-acquire a lost track,
and which give a young track a fuller view of its object. Then which tracks end.

Pure functions of the frame, the detections (with the motion detector's masks), the tracks
(read, never written) and the parameters; the tracker holds the state.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .appearance import bhattacharyya
from .births import (
    changed_extent,
    colour_extent,
    distinct_part,
    share_set,
    surround_similarity,
)
from .boxes import cxcywh_to_xywh, iou_matrix_xywh, xywh_to_cxcywh
from .hue_search import bin_scheme, reference_model
from .params import TrackerParams
from .types import Detections, TrackLike


@dataclass(frozen=True)
class Assignment:
    """pairs: (M, 2) int rows of (track index, detection index), each IoU >= the minimum;
    unmatched: indices of detections that belong to no track."""

    pairs: np.ndarray
    unmatched: np.ndarray


def assign_detections(
    track_boxes_xywh: np.ndarray, detection_boxes_xywh: np.ndarray, *, min_iou: float
) -> Assignment:
    """One-to-one assignment of detections (K, 4) to tracks (T, 4) maximising total IoU
    (Hungarian method); a pair below `min_iou` is no match."""
    tracks = np.asarray(track_boxes_xywh, dtype=np.float64).reshape(-1, 4)
    dets = np.asarray(detection_boxes_xywh, dtype=np.float64).reshape(-1, 4)
    if len(tracks) == 0 or len(dets) == 0:
        return Assignment(np.zeros((0, 2), np.int64), np.arange(len(dets)))
    # Imported here: scipy.optimize costs half a second at start-up, and only detector
    # births need it.
    from scipy.optimize import linear_sum_assignment

    iou = iou_matrix_xywh(tracks, dets)
    rows, cols = linear_sum_assignment(-iou)
    keep = iou[rows, cols] >= min_iou
    pairs = np.stack([rows[keep], cols[keep]], axis=1).astype(np.int64)
    unmatched = np.setdiff1d(np.arange(len(dets)), pairs[:, 1])
    return Assignment(pairs, unmatched)


@dataclass(frozen=True)
class PendingBirth:
    """An unmatched detection seen on `hits` detector runs in a row, not yet a track."""

    box_xywh: np.ndarray
    hits: int


def confirm_births(
    pending: list[PendingBirth], detections_xywh: np.ndarray, *, min_iou: float, birth_hits: int
) -> tuple[list[PendingBirth], np.ndarray]:
    """Carry pending births over one detector run.

    Each unmatched detection (K, 4) continues the pending birth it overlaps best (IoU >=
    `min_iou`) or starts a new one; those reaching `birth_hits` are returned as boxes (B, 4)
    to start tracks from, the rest stay pending. A pending birth not seen again is dropped.
    """
    dets = np.asarray(detections_xywh, dtype=np.float64).reshape(-1, 4)
    previous = np.array([p.box_xywh for p in pending]).reshape(-1, 4)
    link = assign_detections(previous, dets, min_iou=min_iou)
    hits = np.ones(len(dets), np.int64)
    for old, new in link.pairs:
        hits[new] = pending[old].hits + 1
    born = hits >= birth_hits
    still = [PendingBirth(dets[i], int(hits[i])) for i in np.flatnonzero(~born)]
    return still, dets[born]


def detector_births(
    tracks: Sequence[TrackLike],
    pending: list[PendingBirth],
    boxes_xywh: np.ndarray,
    params: TrackerParams,
) -> tuple[list[PendingBirth], np.ndarray]:
    """Detections (K, 4) that belong to no track (its window grown by `match_margin_pct`)
    carried over one detector run: the births still pending, and the boxes (B, 4) to start
    tracks from (people who stand still from the first frame are never in a motion mask)."""
    p = params
    grow = 1.0 + 2.0 * p.match_margin_pct / 100.0
    track_boxes = np.array(
        [cxcywh_to_xywh(np.concatenate([t.centre, t.size * grow])) for t in tracks]
    )
    free = assign_detections(
        track_boxes.reshape(-1, 4), boxes_xywh, min_iou=p.detection_match_iou
    ).unmatched
    return confirm_births(
        pending, boxes_xywh[free], min_iou=p.detection_match_iou, birth_hits=p.birth_frames
    )


def followed_box(
    track: TrackLike, box_xywh: np.ndarray, params: TrackerParams
) -> tuple[np.ndarray, np.ndarray]:
    """A track matched by a detection moves part way (`detection_weight`) onto it, all the way
    when lost: its new centre and size (2,) each."""
    box = xywh_to_cxcywh(box_xywh)
    weight = params.detection_weight if track.tracked else 1.0
    return (1 - weight) * track.centre + weight * box[:2], (1 - weight) * track.size + weight * box[
        2:
    ]


# -- births from motion detections ---------------------------------------------------------


@dataclass(frozen=True)
class MotionBirth:
    """A motion detection seen in consecutive frames, not yet a track."""

    box_xywh: np.ndarray
    first_centre: np.ndarray
    frames: int = 1


@dataclass(frozen=True)
class MotionBirths:
    """One frame's motion-birth decisions.

    pending: the births carried to the next frame; reacquired: (track index, detection box
    xywh) in the order found, each lost track to move onto that detection (a later pair for
    the same track wins); starts: (box xywh, frame-sized 0/255 mask) of the tracks to start;
    followed: (track index, detection box xywh) of the lost tracks following a detection.
    """

    pending: list[MotionBirth]
    reacquired: list[tuple[int, np.ndarray]]
    starts: list[tuple[np.ndarray, np.ndarray]]
    followed: list[tuple[int, np.ndarray]] = field(default_factory=list)


def _contains(box_xywh: np.ndarray, point: np.ndarray) -> bool:
    return bool(
        box_xywh[0] <= point[0] <= box_xywh[0] + box_xywh[2]
        and box_xywh[1] <= point[1] <= box_xywh[1] + box_xywh[3]
    )


def changing(detections: Detections, box_xywh: np.ndarray, params: TrackerParams) -> bool:
    """Whether enough of a box's pixels changed over the last two frames (`birth_change_share`;
    true without a changed mask): uncovered background does not change."""
    changed = detections.changed_mask
    share = params.birth_change_share
    return changed is None or share <= 0 or share_set(changed, box_xywh) >= share


def stands_out(frame_bgr: np.ndarray, box_xywh: np.ndarray, params: TrackerParams) -> bool:
    """Whether a box's colours differ enough from its surroundings' (`birth_max_similarity`)."""
    p = params
    return (
        p.birth_max_similarity >= 1.0
        or surround_similarity(frame_bgr, box_xywh, bin_scheme(p), surround_pct=p.surround_pct)
        <= p.birth_max_similarity
    )


def distinct_box(
    frame_bgr: np.ndarray, detections: Detections, box_xywh: np.ndarray, params: TrackerParams
) -> tuple[np.ndarray, np.ndarray] | None:
    """A detection's box and moving-pixel mask, cut down to its distinctive colours (None when
    too few pixels are); raises RuntimeError without the detector's foreground mask."""
    p = params
    mask = detections.foreground_mask
    if mask is None:
        raise RuntimeError("distinct parts need the motion detector's foreground mask")
    if p.distinct_share <= 0:
        return box_xywh, mask
    return distinct_part(
        frame_bgr,
        box_xywh,
        mask,
        bin_scheme(p),
        surround_pct=p.surround_pct,
        rare_share=p.distinct_share,
        min_pixels=p.min_area_px // 2,
    )


def detection_model(
    frame_bgr: np.ndarray, detections: Detections, box_xywh: np.ndarray, params: TrackerParams
) -> np.ndarray:
    """The hue histogram of a detection's moving pixels (all its pixels without a mask)."""
    x, y, w, h = (int(v) for v in box_xywh)
    foreground = detections.foreground_mask
    mask = None if foreground is None else foreground[y : y + h, x : x + w]
    return reference_model(frame_bgr[y : y + h, x : x + w], mask, bin_scheme(params))


def reacquired_track(
    frame_bgr: np.ndarray,
    detections: Detections,
    box_xywh: np.ndarray,
    tracks: Sequence[TrackLike],
    params: TrackerParams,
) -> int | None:
    """The index of the lost track whose model best matches a new, changing detection, if it
    matches at least `reacquire_similarity` (BC); None otherwise."""
    p = params
    lost = [i for i, t in enumerate(tracks) if not t.tracked]
    if not lost or p.reacquire_similarity > 1.0 or not changing(detections, box_xywh, p):
        return None
    observed = detection_model(frame_bgr, detections, box_xywh, p)
    similarity = np.array([float(bhattacharyya(observed, tracks[i].model)) for i in lost])
    best = int(np.argmax(similarity))
    if similarity[best] < p.reacquire_similarity:
        return None
    return lost[best]


def unmatched_boxes(
    boxes_xywh: np.ndarray, tracks: Sequence[TrackLike], params: TrackerParams
) -> np.ndarray:
    """Detections (K, 4) touching no track's window (grown by `match_margin_pct`), not centred
    in one and holding no track's centre."""
    boxes = boxes_xywh
    if len(boxes) and tracks:
        grow = 1.0 + 2.0 * params.match_margin_pct / 100.0
        track_boxes = cxcywh_to_xywh(
            np.array([np.concatenate([t.centre, t.size * grow]) for t in tracks])
        )
        overlap = iou_matrix_xywh(boxes, track_boxes)
        centres = xywh_to_cxcywh(boxes)[:, :2]
        inside = np.array([[_contains(tb, c) for tb in track_boxes] for c in centres])
        track_in_det = np.array([[_contains(b, t.centre) for t in tracks] for b in boxes])
        unmatched = ~((overlap > 0.0) | inside | track_in_det).any(axis=1)
        boxes = boxes[unmatched]
    return boxes


def whole_object(
    frame_bgr: np.ndarray,
    distinct: tuple[np.ndarray, np.ndarray],
    tracks: Sequence[TrackLike],
    params: TrackerParams,
    *,
    waited: int,
) -> tuple[np.ndarray, np.ndarray] | None:
    """A new track's box and mask grown from its distinct moving pixels to the object those
    colours make up (`birth_extent_reach`, see births.colour_extent) when that is more than
    `settle_area_factor` times larger; the distinct part itself when it is not, when it
    reaches another track, or when it does not stand out and the birth has `waited` (frames
    past birth_frames) `birth_extent_wait` frames already; None to wait for a better view."""
    p = params
    if p.birth_extent_reach <= 0:
        return distinct

    scheme = bin_scheme(p)

    def similarity(box: np.ndarray) -> float:
        return surround_similarity(frame_bgr, box, scheme, surround_pct=p.surround_pct)

    found = colour_extent(
        frame_bgr,
        distinct[1],
        scheme,
        reach=p.birth_extent_reach,
        rare_share=p.distinct_share if p.distinct_share > 0 else 0.1,
        min_share=p.birth_extent_min_share,
        close_px=p.close_px,
    )
    # Only a real growth replaces the part: a detection that already holds its whole object
    # keeps its moving-pixel mask for the model.
    if (
        found is None
        or float(np.prod(found[0][2:])) <= p.settle_area_factor * float(np.prod(distinct[0][2:]))
        or not len(unmatched_boxes(found[0][None], tracks, p))
    ):
        return distinct
    if stands_out(frame_bgr, found[0], p) and (
        not p.birth_extent_better or similarity(found[0]) <= similarity(distinct[0])
    ):
        return found
    if p.birth_extent_better and stands_out(frame_bgr, distinct[0], p):
        return distinct
    # Grown onto background of like colours: a part with a ghost, or an object half in view.
    # A few frames on it may show better; then the part.
    return None if waited < p.birth_extent_wait else distinct


def changed_box(
    detections: Detections,
    box_xywh: np.ndarray,
    part: tuple[np.ndarray, np.ndarray],
    params: TrackerParams,
) -> tuple[np.ndarray, np.ndarray]:
    """The box a birth or a settling track takes from a detection: the detection cut to the
    extent of its changing pixels (`birth_changed_box`, see births.changed_extent), with its
    distinct part's mask. The distinct colours cut off the ghost but also the body of an
    object in its surroundings' colours; its change does neither. The part itself when that
    is off or too little changed."""
    p = params
    changed = detections.changed_mask
    if not p.birth_changed_box or changed is None:
        return part
    box = changed_extent(changed, box_xywh, margin_px=p.close_px, min_pixels=p.min_area_px // 2)
    return part if box is None else (box, part[1])


def follow_reach_px(track: TrackLike, params: TrackerParams) -> float:
    """How far from a lost track's centre a detection it follows may be: `lost_follow_reach`
    times its longer side, widened with the frames it has been lost as its search is."""
    p = params
    widen = min(p.lost_search_growth**track.lost_frames, p.lost_search_max)
    return p.lost_follow_reach * float(max(track.size)) * widen


def _like_size(box_xywh: np.ndarray, track: TrackLike, params: TrackerParams) -> bool:
    """Whether a detection's area is within `area_change_max` times a track's (its search's
    bound on a window; true when that is off): a track grown over its surroundings follows
    no person (six_movers_flicker_s2: a 72x105 box on a 56x38 mover, reported for 100 frames
    instead of the person's rebirth)."""
    factor = params.area_change_max
    if factor <= 0:
        return True
    ratio = float(box_xywh[2] * box_xywh[3]) / max(float(np.prod(track.size)), 1.0)
    return 1.0 / factor <= ratio <= factor


def followed_detections(
    frame_bgr: np.ndarray,
    detections: Detections,
    tracks: Sequence[TrackLike],
    params: TrackerParams,
) -> list[tuple[int, np.ndarray]]:
    """(track index, detection box xywh) pairs, one to one: lost motion-born tracks and the
    changing detections they follow. A detection is a candidate for a lost track when it
    belongs to no tracked track, its centre is within `follow_reach_px` of the track's, its
    area is like the track's (_like_size) and its moving pixels' colours match the track's
    model at least `lost_follow_similarity` (BC); the most similar pairs are taken first.
    The search cannot confirm a person seen through a fence (its window's colours are half
    pickets) while their motion is plain."""
    p = params
    if p.lost_follow_similarity > 1.0 or not len(detections):
        return []
    lost = [i for i, t in enumerate(tracks) if not t.tracked and not t.from_detector]
    if not lost:
        return []
    tracked = [t for t in tracks if t.tracked]
    boxes = [
        box
        for box in unmatched_boxes(detections.boxes_xywh, tracked, p)
        if changing(detections, box, p)
    ]
    candidates: list[tuple[float, int, int]] = []
    for b, box in enumerate(boxes):
        centre = box[:2] + box[2:] / 2
        near = [
            i
            for i in lost
            if np.linalg.norm(centre - tracks[i].centre) <= follow_reach_px(tracks[i], p)
            and _like_size(box, tracks[i], p)
        ]
        if not near:
            continue
        observed = detection_model(frame_bgr, detections, box, p)
        for i in near:
            similarity = float(bhattacharyya(observed, tracks[i].model))
            if similarity >= p.lost_follow_similarity:
                candidates.append((similarity, i, b))
    pairs: list[tuple[int, np.ndarray]] = []
    taken_tracks: set[int] = set()
    taken_boxes: set[int] = set()
    for _, i, b in sorted(candidates, key=lambda c: (-c[0], c[1], c[2])):
        if i not in taken_tracks and b not in taken_boxes:
            taken_tracks.add(i)
            taken_boxes.add(b)
            pairs.append((i, boxes[b]))
    return pairs


def motion_births(
    frame_bgr: np.ndarray,
    detections: Detections,
    tracks: Sequence[TrackLike],
    pending: list[MotionBirth],
    params: TrackerParams,
) -> MotionBirths:
    """Unmatched detections that persist and move for `birth_frames` frames start tracks;
    one a lost track follows (followed_detections) is that track's, and a changing one
    that matches a lost track's model re-acquires that track instead."""
    p = params
    followed = followed_detections(frame_bgr, detections, tracks, p)
    following = {i for i, _ in followed}
    reacquired: list[tuple[int, np.ndarray]] = []
    fresh: list[np.ndarray] = []
    for box in unmatched_boxes(detections.boxes_xywh, tracks, p):
        if any(np.array_equal(box, seen) for _, seen in followed):
            continue
        index = reacquired_track(frame_bgr, detections, box, tracks, p)
        if index in following:
            index = None  # that track follows another detection: this one is someone else
        if index is None:
            fresh.append(box)
        else:
            reacquired.append((index, box))
    boxes = np.array(fresh).reshape(-1, 4)
    carried: list[MotionBirth] = []
    starts: list[tuple[np.ndarray, np.ndarray]] = []
    for box in boxes:
        centre = box[:2] + box[2:] / 2
        previous = None
        if pending:
            ious = iou_matrix_xywh(box, np.array([b.box_xywh for b in pending]))[0]
            if ious.max() >= p.birth_link_iou:
                previous = pending[int(np.argmax(ious))]
        steady = previous is not None and bool(
            np.all(
                np.abs(box[2:] / np.maximum(previous.box_xywh[2:], 1.0) - 1.0)
                <= p.birth_size_change
            )
        )
        birth = (
            MotionBirth(box, previous.first_centre, previous.frames + 1)
            if previous is not None and steady
            else MotionBirth(box, centre)
        )
        moved = float(np.linalg.norm(centre - birth.first_centre))
        if birth.frames >= p.birth_frames and moved >= p.birth_motion_px:
            distinct = distinct_box(frame_bgr, detections, box, p)
            if distinct is not None and changing(detections, distinct[0], p):
                whole = whole_object(
                    frame_bgr, distinct, tracks, p, waited=birth.frames - p.birth_frames
                )
                if whole is distinct:  # not grown by colour: its change may show more
                    whole = changed_box(detections, box, distinct, p)
                if whole is None:
                    carried.append(birth)
                elif stands_out(frame_bgr, whole[0], p):
                    starts.append(whole)
        else:
            carried.append(birth)
    return MotionBirths(carried, reacquired, starts, followed)


@dataclass(frozen=True)
class Settlement:
    """A larger detection a young track adopts: its box (xywh and whole-pixel xyxy) and the
    mask of its distinct pixels inside that box."""

    box_xywh: np.ndarray
    box_xyxy: tuple[int, int, int, int]
    patch_mask: np.ndarray


def settlement(
    frame_bgr: np.ndarray,
    detections: Detections,
    track: TrackLike,
    frame_index: int,
    params: TrackerParams,
) -> Settlement | None:
    """For `settle_frames` after its birth a tracked track adopts the largest detection around
    its centre whose distinct part is more than `settle_area_factor` times its area and stands
    out: a track born from a fragment of an object gets the whole object and its colours
    (with `birth_changed_box`, the detection's changing extent: not the ghost merged into it)."""
    p = params
    if not len(detections) or p.settle_frames == 0:
        return None
    if not track.tracked or frame_index - track.first_frame >= p.settle_frames:
        return None
    areas = detections.boxes_xywh[:, 2] * detections.boxes_xywh[:, 3]
    around = [i for i, box in enumerate(detections.boxes_xywh) if _contains(box, track.centre)]
    if not around:
        return None
    best = max(around, key=lambda i: areas[i])
    distinct = distinct_box(frame_bgr, detections, detections.boxes_xywh[best], p)
    if distinct is None:
        return None
    box, mask = changed_box(detections, detections.boxes_xywh[best], distinct, p)
    if box[2] * box[3] <= p.settle_area_factor * float(np.prod(track.size)) or not stands_out(
        frame_bgr, box, p
    ):
        return None
    x1, y1 = int(box[0]), int(box[1])
    x2, y2 = int(box[0] + box[2]), int(box[1] + box[3])
    return Settlement(box, (x1, y1, x2, y2), mask[y1:y2, x1:x2].copy())


# -- ends -------------------------------------------------------------------------------------


def still_frames_after(foreground_mask: np.ndarray, track: TrackLike, params: TrackerParams) -> int:
    """A track's count of frames in a row whose window shows no motion (`still_coverage`)."""
    moving = share_set(foreground_mask, track.box_xywh()) >= params.still_coverage
    return 0 if moving else track.still_frames + 1


def unchanged_frames_after(
    changed_mask: np.ndarray, track: TrackLike, frame_index: int, params: TrackerParams
) -> int:
    """A young motion-born track's count of frames in a row whose window shows no
    frame-to-frame change (`birth_change_share`); 0 for detector-born tracks, once the
    track is older than `ghost_check_frames`, and once it has travelled more than
    `ghost_travel` times its size from where it was born. A moving object changes at its
    edges every few frames, however slow; background uncovered by an object that was there
    from the first frame (a ghost of the background model) never does."""
    travelled = float(np.linalg.norm(track.centre - track.first_centre))
    if (
        track.from_detector
        or not track.tracked  # a lost track's window shows whatever hides the target
        or frame_index - track.first_frame > params.ghost_check_frames
        # It went somewhere: an object that stopped, not background it uncovered.
        or (params.ghost_travel > 0 and travelled > params.ghost_travel * _side(track.size))
    ):
        return 0
    unchanged = share_set(changed_mask, track.box_xywh()) < params.birth_change_share
    return track.unchanged_frames + 1 if unchanged else 0


def _side(size_wh: np.ndarray) -> float:
    return float(np.sqrt(max(size_wh[0] * size_wh[1], 1.0)))


def outside_frame(centre: np.ndarray, frame_wh: tuple[int, int], border_px: float) -> bool:
    """Whether a centre (2,) is more than `border_px` outside a width x height frame."""
    cx, cy = centre
    width, height = frame_wh
    return bool(
        cx < -border_px or cy < -border_px or cx > width + border_px or cy > height + border_px
    )


def tracks_to_end(
    tracks: Sequence[TrackLike], params: TrackerParams, frame_wh: tuple[int, int]
) -> tuple[int, ...]:
    """Ids (sorted) of the tracks that end this frame: lost too long, lost outside the frame,
    still too long or a ghost (motion-born), missed by the detector too often (detector-born),
    or the younger of two tracked ones overlapping more than `duplicate_iou`."""
    p = params
    ended: set[int] = set()
    for track in tracks:
        if (
            track.lost_frames > p.max_lost_frames
            or (not track.tracked and outside_frame(track.centre, frame_wh, p.border_px))
            or (
                p.max_still_frames
                and not track.from_detector
                and track.still_frames > p.max_still_frames
            )
            or (p.ghost_track_frames and track.unchanged_frames >= p.ghost_track_frames)
            or (
                p.detector_max_misses
                and track.from_detector
                and track.detector_misses >= p.detector_max_misses
            )
        ):
            ended.add(track.track_id)
    tracked = [t for t in tracks if t.tracked and t.track_id not in ended]
    if len(tracked) > 1:
        overlap = iou_matrix_xywh(
            np.array([t.box_xywh() for t in tracked]), np.array([t.box_xywh() for t in tracked])
        )
        for i in range(len(tracked)):
            for j in range(i + 1, len(tracked)):
                if overlap[i, j] > p.duplicate_iou and _move_together(tracked[i], tracked[j], p):
                    ended.add(max(tracked[i].track_id, tracked[j].track_id))
    return tuple(sorted(ended))


def _move_together(a: TrackLike, b: TrackLike, params: TrackerParams) -> bool:
    """Whether two overlapping tracks move alike (`duplicate_speed_share`): two tracks on one
    object do; two people crossing do not (the younger was ended at the crossing and the
    person reborn under a new id when they parted: six_movers_flicker_s0 f78-f86)."""
    share = params.duplicate_speed_share
    if share <= 0:
        return True
    difference = float(np.hypot(*(a.velocity - b.velocity)))
    faster = max(float(np.hypot(*a.velocity)), float(np.hypot(*b.velocity)))
    return difference <= share * faster + params.duplicate_speed_floor


def crossing_ids(tracks: Sequence[TrackLike], params: TrackerParams) -> set[int]:
    """Ids of the tracked motion-born tracks moving faster than `duplicate_speed_floor` whose
    box overlaps another such track's more than `crossing_iou` (empty when that is 0). A
    track that has not moved yet (just born) is never crossing: it learns its velocity, and
    the duplicate rule can still end it on an object another track holds. Detector-born
    tracks are told apart by their detections (TUD-Stadtmitte, HOG every 5th frame, seeds
    0-5, with them: IDF1 0.632 -> 0.632, MOTA 0.605 -> 0.601)."""
    p = params
    if p.crossing_iou <= 0:
        return set()
    moving = [
        t
        for t in tracks
        if t.tracked
        and not t.from_detector
        and float(np.hypot(*t.velocity)) > p.duplicate_speed_floor
    ]
    if len(moving) < 2:
        return set()
    boxes = np.array([t.box_xywh() for t in moving])
    overlap = iou_matrix_xywh(boxes, boxes)
    np.fill_diagonal(overlap, 0.0)
    return {moving[i].track_id for i in np.flatnonzero((overlap > p.crossing_iou).any(axis=1))}
