"""Evaluation: dataset readers, metrics, peer trackers and the runner behind `psotrack eval`."""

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
from .runner import EvalOptions, evaluate, parse_tracker, parse_trackers

__all__ = [
    "EvalOptions",
    "FramePrediction",
    "FrameTruth",
    "IouLinker",
    "MultiTargetScores",
    "PeerUnavailable",
    "Sequence",
    "SingleTargetScores",
    "evaluate",
    "find_sequences",
    "iou_matrix_xywh",
    "iou_xywh",
    "load_sequence",
    "make_peer",
    "parse_tracker",
    "parse_trackers",
    "peer_availability",
    "score_multi",
    "score_single",
]
