"""The typed report of an evaluation: what `evaluate()` returns and report.py renders.

`to_dict()` gives report.json's layout; `from_dict()` reads a report.json back (its NaN are
stored as null), so a stored report renders the same tables as a fresh one.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, TypeVar

from .datasets import Layout, SequenceKind
from .metrics import MotionScores, MultiTargetScores, SingleTargetScores
from .protocols import Box
from .splits import UNSPLIT, SplitSummary
from .studies import Ablation, SweepRow

_Scores = TypeVar("_Scores", SingleTargetScores, MultiTargetScores, MotionScores)


def _scores_from_dict(cls: type[_Scores], d: Mapping[str, Any]) -> _Scores:
    """A scores dataclass from its dict: null is NaN, lists are tuples."""
    values: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        value = d.get(f.name)
        if value is None:
            value = float("nan")
        elif isinstance(value, list):
            value = tuple(float("nan") if v is None else v for v in value)
        values[f.name] = value
    return cls(**values)


def _ms(d: Mapping[str, Any]) -> float:
    value = d.get("ms_per_frame")
    return float("nan") if value is None else float(value)


@dataclass(frozen=True)
class SingleResult:
    """A tracker's single-target scores on one sequence and its speed."""

    scores: SingleTargetScores
    ms_per_frame: float

    def to_dict(self) -> dict[str, Any]:
        return {**self.scores.to_dict(), "ms_per_frame": self.ms_per_frame}

    @staticmethod
    def from_dict(d: Mapping[str, Any]) -> SingleResult:
        return SingleResult(_scores_from_dict(SingleTargetScores, d), _ms(d))


@dataclass(frozen=True)
class MultiResult:
    """A tracker's multi-target scores on one sequence and its speed."""

    scores: MultiTargetScores
    ms_per_frame: float

    def to_dict(self) -> dict[str, Any]:
        return {**self.scores.to_dict(), "ms_per_frame": self.ms_per_frame}

    @staticmethod
    def from_dict(d: Mapping[str, Any]) -> MultiResult:
        return MultiResult(_scores_from_dict(MultiTargetScores, d), _ms(d))


@dataclass(frozen=True)
class MotionResult:
    """A detector's mask scores on one CDnet sequence and its speed."""

    scores: MotionScores
    ms_per_frame: float

    def to_dict(self) -> dict[str, Any]:
        return {**self.scores.to_dict(), "ms_per_frame": self.ms_per_frame}

    @staticmethod
    def from_dict(d: Mapping[str, Any]) -> MotionResult:
        return MotionResult(_scores_from_dict(MotionScores, d), _ms(d))


@dataclass(frozen=True)
class StartBox:
    """Where single-target trackers start: the first scored gt box (0-based frame)."""

    frame: int
    box: Box


@dataclass
class SequenceReport:
    """Every tracker's results on one sequence, and why any was skipped.

    frames: the clip's frame count; frames_used: the frames decoded and run (not for CDnet);
    temporal_roi: CDnet's scored frames (0-based, inclusive).
    """

    name: str
    kind: SequenceKind
    layout: Layout
    split: str
    path: str
    frames: int
    notes: list[str] = field(default_factory=list)
    single: dict[str, SingleResult] = field(default_factory=dict)
    multi: dict[str, MultiResult] = field(default_factory=dict)
    motion: dict[str, MotionResult] = field(default_factory=dict)
    skipped: dict[str, str] = field(default_factory=dict)
    temporal_roi: tuple[int, ...] | None = None
    frames_used: int | None = None
    start: StartBox | None = None

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {
            "name": self.name,
            "kind": self.kind,
            "layout": self.layout,
            "split": self.split,
            "path": self.path,
            "frames": self.frames,
            "notes": list(self.notes),
            "single": {k: v.to_dict() for k, v in self.single.items()},
            "multi": {k: v.to_dict() for k, v in self.multi.items()},
            "motion": {k: v.to_dict() for k, v in self.motion.items()},
            "skipped": dict(self.skipped),
        }
        if self.temporal_roi is not None:
            d["temporal_roi"] = list(self.temporal_roi)
        if self.frames_used is not None:
            d["frames_used"] = self.frames_used
        if self.start is not None:
            d["start"] = {"frame": self.start.frame, "box": list(self.start.box)}
        return d

    @staticmethod
    def from_dict(d: Mapping[str, Any]) -> SequenceReport:
        start = d.get("start")
        roi = d.get("temporal_roi")
        box = [float(v) for v in start["box"]] if start else []
        return SequenceReport(
            name=str(d["name"]),
            kind=d["kind"],
            layout=d["layout"],
            split=str(d.get("split", UNSPLIT)),
            path=str(d.get("path", "")),
            frames=int(d["frames"]),
            notes=list(d.get("notes", [])),
            single={k: SingleResult.from_dict(v) for k, v in (d.get("single") or {}).items()},
            multi={k: MultiResult.from_dict(v) for k, v in (d.get("multi") or {}).items()},
            motion={k: MotionResult.from_dict(v) for k, v in (d.get("motion") or {}).items()},
            skipped=dict(d.get("skipped") or {}),
            temporal_roi=None if roi is None else tuple(int(v) for v in roi),
            frames_used=None if d.get("frames_used") is None else int(d["frames_used"]),
            start=(
                StartBox(int(start["frame"]), (box[0], box[1], box[2], box[3])) if start else None
            ),
        )


@dataclass(frozen=True)
class Environment:
    """What the numbers were measured with."""

    python: str
    numpy: str
    opencv: str
    opencv_threads: int
    machine: str
    contrib_trackers: bool

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @staticmethod
    def from_dict(d: Mapping[str, Any]) -> Environment:
        return Environment(
            str(d.get("python")),
            str(d.get("numpy")),
            str(d.get("opencv")),
            int(d.get("opencv_threads") or 0),
            str(d.get("machine")),
            bool(d.get("contrib_trackers")),
        )


@dataclass
class EvaluationReport:
    """Everything `psotrack eval` measured, in report.json's order."""

    generated_at: str
    trackers: list[str]
    environment: Environment
    notes: list[str]
    splits: SplitSummary
    sequences: list[SequenceReport]
    sweep: list[SweepRow] = field(default_factory=list)
    ablation: Ablation | None = None
    plots: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {
            "generated_at": self.generated_at,
            "trackers": list(self.trackers),
            "environment": self.environment.to_dict(),
            "notes": list(self.notes),
            "splits": self.splits.to_dict(),
            "sequences": [s.to_dict() for s in self.sequences],
            "sweep": [r.to_dict() for r in self.sweep],
            "ablation": None if self.ablation is None else self.ablation.to_dict(),
            "plots": list(self.plots),
        }

    @staticmethod
    def from_dict(d: Mapping[str, Any]) -> EvaluationReport:
        ablation = d.get("ablation")
        return EvaluationReport(
            generated_at=str(d.get("generated_at", "")),
            trackers=list(d.get("trackers", [])),
            environment=Environment.from_dict(d.get("environment") or {}),
            notes=list(d.get("notes", [])),
            splits=SplitSummary.from_dict(d.get("splits") or {}),
            sequences=[SequenceReport.from_dict(s) for s in d.get("sequences", [])],
            sweep=[SweepRow.from_dict(r) for r in d.get("sweep") or []],
            ablation=None if not ablation else Ablation.from_dict(ablation),
            plots=list(d.get("plots", [])),
        )
