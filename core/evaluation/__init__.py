"""Evaluation: dataset readers, metrics, tracker adapters, studies and the runner behind
`psotrack eval`."""

from .clips import MultiClip, SingleClip
from .datasets import FrameTruth, Sequence, find_sequences, load_sequence
from .metrics import (
    FramePrediction,
    MultiTargetScores,
    SingleTargetScores,
    iou_matrix_xywh,
    iou_xywh,
    score_multi,
    score_single,
)
from .peers import IouLinker, PeerUnavailable, make_peer, peer_availability
from .protocols import MaskDetector, MultiTracker, SingleTracker
from .records import EvaluationReport
from .runner import EvalOptions, evaluate
from .runs import run_motion, run_multi, run_single
from .trackers import TrackerSpec, parse_tracker, parse_trackers

__all__ = [
    "EvalOptions",
    "EvaluationReport",
    "FramePrediction",
    "FrameTruth",
    "IouLinker",
    "MaskDetector",
    "MultiClip",
    "MultiTargetScores",
    "MultiTracker",
    "PeerUnavailable",
    "Sequence",
    "SingleClip",
    "SingleTargetScores",
    "SingleTracker",
    "TrackerSpec",
    "evaluate",
    "find_sequences",
    "iou_matrix_xywh",
    "iou_xywh",
    "load_sequence",
    "make_peer",
    "parse_tracker",
    "parse_trackers",
    "peer_availability",
    "run_motion",
    "run_multi",
    "run_single",
    "score_multi",
    "score_single",
]
