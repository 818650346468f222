"""Studies of psotrack's own settings over typed clips: the particles x iterations sweep, the
ablation of each departure from the paper, and per-seed runs of any setting.

A single-target setting is run once per seed (one swarm draw says little on a short clip):
its scores are the means over the seeds and its ms/frame the fastest run, the least
disturbed by other load on the machine. Multi-target runs use the setting's own seed.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..params import TrackerParams, preset_params
from .clips import MultiClip, SingleClip
from .runs import run_multi, run_single
from .trackers import psotrack_spec

log = logging.getLogger(__name__)

SWEEP_PARTICLES = (10, 20, 40)
SWEEP_ITERATIONS = (5, 10, 15)
NAN = float("nan")


def error_text(error: Exception) -> str:
    """One line naming the exception (OpenCV's messages span lines)."""
    return f"{type(error).__name__}: {' '.join(str(error).split())}"


def finite_mean(values: Iterable[float]) -> float:
    """Mean of the finite values (a failed run is NaN and is left out); NaN if none."""
    finite = [v for v in values if np.isfinite(v)]
    return float(np.mean(finite)) if finite else NAN


def _number(value: Any) -> float:
    """A float, NaN for a missing value (report.json stores NaN as null)."""
    return NAN if value is None else float(value)


@dataclass(frozen=True)
class SeededScores:
    """One setting on one single-target clip over `seeds`: mean scores, the spread of AUC
    over the seeds, the fastest run's ms/frame."""

    success_auc: float
    success_auc_sd: float
    precision_20px: float
    lock_rate: float
    ms_per_frame: float
    seeds: tuple[int, ...]

    def to_dict(self) -> dict[str, Any]:
        return {**dataclasses.asdict(self), "seeds": list(self.seeds)}

    @staticmethod
    def from_dict(d: Mapping[str, Any]) -> SeededScores:
        return SeededScores(
            _number(d.get("success_auc")),
            _number(d.get("success_auc_sd")),
            _number(d.get("precision_20px")),
            _number(d.get("lock_rate")),
            _number(d.get("ms_per_frame")),
            tuple(d.get("seeds") or ()),
        )


def seeded_single(params: TrackerParams, seeds: Sequence[int], clip: SingleClip) -> SeededScores:
    """psotrack with `params` on `clip` once per seed."""
    scores, times = [], []
    for seed in seeds:
        spec = psotrack_spec("psotrack", params.replace({"seed": seed}))
        run = run_single(spec, clip)
        scores.append(run.scores(clip))
        times.append(run.ms_per_frame)
    auc = [s.success_auc for s in scores]
    return SeededScores(
        success_auc=float(np.mean(auc)),
        success_auc_sd=float(np.std(auc)),
        precision_20px=float(np.mean([s.precision_20px for s in scores])),
        lock_rate=float(np.mean([s.lock_rate for s in scores])),
        ms_per_frame=float(min(times)),
        seeds=tuple(seeds),
    )


# ---------------------------------------------------------------------------------------------
# The sweep


@dataclass(frozen=True)
class SweepRow:
    """psotrack:default with `particles` and `iterations` on one clip; `error` if it failed."""

    sequence: str
    particles: int
    iterations: int
    scores: SeededScores | None
    error: str | None = None

    def to_dict(self) -> dict[str, Any]:
        head: dict[str, Any] = {
            "sequence": self.sequence,
            "particles": self.particles,
            "iterations": self.iterations,
        }
        if self.scores is not None:
            return {**head, **self.scores.to_dict()}
        return {
            **head,
            "success_auc": NAN,
            "precision_20px": NAN,
            "lock_rate": NAN,
            "ms_per_frame": NAN,
            "error": self.error,
        }

    @staticmethod
    def from_dict(d: Mapping[str, Any]) -> SweepRow:
        failed = "error" in d
        return SweepRow(
            str(d["sequence"]),
            int(d["particles"]),
            int(d["iterations"]),
            None if failed else SeededScores.from_dict(d),
            str(d["error"]) if failed else None,
        )


def sweep_grid(particles: Sequence[int], iterations: Sequence[int]) -> list[tuple[int, int]]:
    return [(n, t) for n in particles for t in iterations]


def sweep(
    clips: Sequence[SingleClip],
    *,
    particles: Sequence[int] = SWEEP_PARTICLES,
    iterations: Sequence[int] = SWEEP_ITERATIONS,
    seeds: Sequence[int] = (0, 1, 2),
    progress: bool = False,
) -> list[SweepRow]:
    """psotrack:default over particles x iterations on each clip."""
    from tqdm import tqdm

    base = preset_params("default")
    grid = sweep_grid(particles, iterations)
    rows = []
    with tqdm(total=len(grid) * len(clips), disable=not progress, unit="run", desc="sweep") as bar:
        for clip in clips:
            for n, t in grid:
                params = base.replace({"particles": n, "iterations": t})
                try:
                    rows.append(SweepRow(clip.name, n, t, seeded_single(params, seeds, clip)))
                except Exception as error:  # one broken setting must not lose the others
                    log.exception(
                        "psotrack:default+particles=%d+iterations=%d on %s failed", n, t, clip.name
                    )
                    rows.append(SweepRow(clip.name, n, t, None, error_text(error)))
                bar.update()
    return rows


# ---------------------------------------------------------------------------------------------
# The ablation


def ablation_configs(fields: Iterable[str] | None = None) -> list[tuple[str, TrackerParams]]:
    """`paper`, `paper` with each field that differs from `default` switched alone, `default`.

    fields: only these of the differing fields (None = all of them).
    """
    paper, default = preset_params("paper"), preset_params("default")
    wanted = None if fields is None else set(fields)
    configs = [("paper", paper)]
    for f in dataclasses.fields(TrackerParams):
        if wanted is not None and f.name not in wanted:
            continue
        if getattr(paper, f.name) != getattr(default, f.name):
            value = getattr(default, f.name)
            configs.append((f"paper+{f.name}={value}", paper.replace({f.name: value})))
    configs.append(("default", default))
    return configs


@dataclass(frozen=True)
class MultiCell:
    """One setting's multi-target scores on one clip (seed 0)."""

    mota: float
    idf1: float
    hota: float
    ms_per_frame: float

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @staticmethod
    def from_dict(d: Mapping[str, Any]) -> MultiCell:
        return MultiCell(
            _number(d.get("mota")),
            _number(d.get("idf1")),
            _number(d.get("hota")),
            _number(d.get("ms_per_frame")),
        )


@dataclass(frozen=True)
class FailedCell:
    """A run of the ablation that raised; its scores count as missing."""

    error: str
    section: str  # "single" or "multi"

    def to_dict(self) -> dict[str, Any]:
        metrics = (
            ("success_auc", "precision_20px")
            if self.section == "single"
            else (
                "mota",
                "idf1",
                "hota",
            )
        )
        return {**dict.fromkeys(metrics, NAN), "ms_per_frame": NAN, "error": self.error}

    # What the means read of a failed cell.
    success_auc = mota = idf1 = ms_per_frame = NAN


@dataclass(frozen=True)
class AblationRow:
    """One configuration on every clip of the ablation."""

    config: str
    single: dict[str, SeededScores | FailedCell] = field(default_factory=dict)
    multi: dict[str, MultiCell | FailedCell] = field(default_factory=dict)

    @property
    def mean_success_auc(self) -> float:
        return finite_mean(v.success_auc for v in self.single.values())

    @property
    def mean_mota(self) -> float:
        return finite_mean(v.mota for v in self.multi.values())

    @property
    def mean_idf1(self) -> float:
        return finite_mean(v.idf1 for v in self.multi.values())

    @property
    def single_ms_per_frame(self) -> float:
        return finite_mean(v.ms_per_frame for v in self.single.values())

    @property
    def multi_ms_per_frame(self) -> float:
        return finite_mean(v.ms_per_frame for v in self.multi.values())

    @property
    def mean_ms_per_frame(self) -> float:
        cells = [*self.single.values(), *self.multi.values()]
        return finite_mean(v.ms_per_frame for v in cells)

    def failures(self) -> list[tuple[str, str]]:
        """(clip, error) of each failed run."""
        cells = [*self.single.items(), *self.multi.items()]
        return [(name, c.error) for name, c in cells if isinstance(c, FailedCell)]

    def to_dict(self) -> dict[str, Any]:
        return {
            "config": self.config,
            "single": {k: v.to_dict() for k, v in self.single.items()},
            "multi": {k: v.to_dict() for k, v in self.multi.items()},
            "mean_success_auc": self.mean_success_auc,
            "mean_mota": self.mean_mota,
            "mean_idf1": self.mean_idf1,
            "mean_ms_per_frame": self.mean_ms_per_frame,
            "single_ms_per_frame": self.single_ms_per_frame,
            "multi_ms_per_frame": self.multi_ms_per_frame,
        }

    @staticmethod
    def from_dict(d: Mapping[str, Any]) -> AblationRow:
        single: dict[str, SeededScores | FailedCell] = {
            k: FailedCell(v["error"], "single") if "error" in v else SeededScores.from_dict(v)
            for k, v in d.get("single", {}).items()
        }
        multi: dict[str, MultiCell | FailedCell] = {
            k: FailedCell(v["error"], "multi") if "error" in v else MultiCell.from_dict(v)
            for k, v in d.get("multi", {}).items()
        }
        return AblationRow(str(d["config"]), single, multi)


@dataclass(frozen=True)
class Ablation:
    """Rows in the order of `ablation_configs`, over the named clips."""

    seeds: tuple[int, ...]
    single_sequences: tuple[str, ...]
    multi_sequences: tuple[str, ...]
    rows: tuple[AblationRow, ...]

    def to_dict(self) -> dict[str, Any]:
        return {
            "seeds": list(self.seeds),
            "single_sequences": list(self.single_sequences),
            "multi_sequences": list(self.multi_sequences),
            "rows": [r.to_dict() for r in self.rows],
        }

    @staticmethod
    def from_dict(d: Mapping[str, Any]) -> Ablation:
        return Ablation(
            tuple(d.get("seeds") or ()),
            tuple(d.get("single_sequences") or ()),
            tuple(d.get("multi_sequences") or ()),
            tuple(AblationRow.from_dict(r) for r in d.get("rows", [])),
        )


def ablation(
    single_clips: Sequence[SingleClip],
    multi_clips: Sequence[MultiClip],
    *,
    fields: Iterable[str] | None = None,
    seeds: Sequence[int] = (0,),
    progress: bool = False,
) -> Ablation:
    """Each single departure from the paper, scored on every single- and multi-target clip."""
    from tqdm import tqdm

    configs = ablation_configs(fields)
    rows = []
    total = len(configs) * (len(single_clips) + len(multi_clips))
    with tqdm(total=total, disable=not progress, unit="run", desc="ablation") as bar:
        for label, params in configs:
            row = AblationRow(label)
            for clip in single_clips:
                try:
                    row.single[clip.name] = seeded_single(params, seeds, clip)
                except Exception as error:  # one broken setting must not lose the others
                    log.exception("ablation %s on %s failed", label, clip.name)
                    row.single[clip.name] = FailedCell(error_text(error), "single")
                bar.update()
            for mclip in multi_clips:
                try:
                    run = run_multi(psotrack_spec(label, params), mclip)
                    m = run.scores(mclip)
                    row.multi[mclip.name] = MultiCell(m.mota, m.idf1, m.hota, run.ms_per_frame)
                except Exception as error:
                    log.exception("ablation %s on %s failed", label, mclip.name)
                    row.multi[mclip.name] = FailedCell(error_text(error), "multi")
                bar.update()
            rows.append(row)
    return Ablation(
        tuple(seeds),
        tuple(c.name for c in single_clips),
        tuple(c.name for c in multi_clips),
        tuple(rows),
    )
