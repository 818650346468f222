"""report.md, report.json and PNG plots of an evaluation (an `EvaluationReport`, records.py)."""

from __future__ import annotations

import json
import logging
import math
from pathlib import Path
from typing import Any

import numpy as np

from .metrics import PRECISION_THRESHOLDS_PX, SUCCESS_THRESHOLDS
from .records import EvaluationReport, SequenceReport
from .splits import UNSPLIT, SplitMean, SplitSummary

log = logging.getLogger(__name__)


def _f(value: Any, digits: int = 3) -> str:
    if value is None:
        return "–"
    if isinstance(value, float):
        if math.isnan(value):
            return "–"
        return f"{value:.{digits}f}"
    return str(value)


def markdown_table(header: list[str], rows: list[list[str]]) -> list[str]:
    """A markdown table's lines."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return lines


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)


def _plots(report: EvaluationReport, out_dir: Path) -> list[str]:
    """OTB success/precision curves per single-target clip and speed-accuracy charts."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written: list[str] = []
    for seq in report.sequences:
        if not seq.single:
            continue
        fig, (ax_s, ax_p) = plt.subplots(1, 2, figsize=(11, 4.2))
        for name, s in sorted(seq.single.items(), key=lambda kv: -kv[1].scores.success_auc):
            ax_s.plot(
                SUCCESS_THRESHOLDS,
                s.scores.success_curve,
                label=f"{name} [{s.scores.success_auc:.3f}]",
            )
            ax_p.plot(
                PRECISION_THRESHOLDS_PX,
                s.scores.precision_curve,
                label=f"{name} [{s.scores.precision_20px:.3f}]",
            )
        ax_s.set(
            title=f"Success plot of OPE: {seq.name}",
            xlabel="overlap threshold (IoU >)",
            ylabel="success rate",
            xlim=(0, 1),
            ylim=(0, 1.02),
        )
        ax_p.set(
            title=f"Precision plot of OPE: {seq.name}",
            xlabel="location error threshold (px)",
            ylabel="precision",
            xlim=(0, 50),
            ylim=(0, 1.02),
        )
        ax_p.axvline(20, color="grey", lw=0.6, ls=":")
        for ax in (ax_s, ax_p):
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7, loc="lower left" if ax is ax_s else "lower right")
        fig.tight_layout()
        name = f"otb_{_safe(seq.name)}.png"
        fig.savefig(out_dir / name, dpi=110)
        plt.close(fig)
        written.append(name)
    for seq_name in sorted({r.sequence for r in report.sweep}):
        rows = [r for r in report.sweep if r.sequence == seq_name and r.scores is not None]
        fig, ax = plt.subplots(figsize=(6.4, 4.4))
        for particles in sorted({r.particles for r in rows}):
            sub = sorted((r for r in rows if r.particles == particles), key=lambda r: r.iterations)
            points = [(r.scores.ms_per_frame, r.scores.success_auc) for r in sub if r.scores]
            ax.plot(
                [p[0] for p in points], [p[1] for p in points], "o-", label=f"{particles} particles"
            )
            for r, point in zip(sub, points, strict=True):
                ax.annotate(
                    f"{r.iterations} it",
                    point,
                    fontsize=7,
                    xytext=(3, 3),
                    textcoords="offset points",
                )
        ax.set(
            title=f"psotrack speed vs accuracy: {seq_name}",
            xlabel="ms per frame (1 thread)",
            ylabel="success AUC",
        )
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        name = f"speed_accuracy_{_safe(seq_name)}.png"
        fig.savefig(out_dir / name, dpi=110)
        plt.close(fig)
        written.append(name)
    return written


_SECTION_TITLES = {"single": "Single target", "multi": "Multi target", "motion": "Motion detection"}
_METRIC_NAMES = {"success_auc": "AUC", "mota": "MOTA", "idf1": "IDF1", "f_measure": "F"}


def _split_rows(splits: SplitSummary, section: str) -> tuple[list[str], list[list[str]]]:
    """One table of a section's per-split means: a row per tracker, columns per split and metric,
    plus `x CSRT` columns in the splits where the reference ran."""
    metrics: dict[str, list[SplitMean]] = splits.means.get(section, {})
    order = [
        s for s in splits.order if any(r.split == s for rows in metrics.values() for r in rows)
    ]
    cells: dict[tuple[str, str, str], SplitMean] = {
        (r.tracker, r.split, metric): r for metric, rows in metrics.items() for r in rows
    }
    trackers = list(dict.fromkeys(r.tracker for rows in metrics.values() for r in rows))
    header = ["tracker"]
    columns: list[tuple[str, str, bool]] = []  # (split, metric, ratio column?)
    for split in order:
        count = max((cells[k].sequences for k in cells if k[1] == split), default=0)
        for metric in metrics:
            header.append(f"{split} {_METRIC_NAMES.get(metric, metric)} ({count} seq)")
            columns.append((split, metric, False))
            if any(cells[k].reference_ratio is not None for k in cells if k[1:] == (split, metric)):
                header.append(f"{split} x {splits.reference.upper()}")
                columns.append((split, metric, True))
    rows = []
    for tracker in trackers:
        row = [tracker]
        for split, metric, ratio in columns:
            cell = cells.get((tracker, split, metric))
            if cell is None:
                row.append("–")
            elif ratio:
                row.append(_f(cell.reference_ratio, 2))
            else:
                n = max(
                    (c.sequences for k, c in cells.items() if k[1:] == (split, metric)),
                    default=0,
                )
                row.append(
                    _f(cell.mean) + (f" ({cell.sequences} of {n})" if cell.sequences < n else "")
                )
        rows.append(row)
    return header, rows


def render_splits(splits: SplitSummary) -> list[str]:
    """The per-split means as markdown: which sequence is in which split, then a table per
    section."""
    if not splits.sequences:
        return []
    by_split: dict[str, list[str]] = {}
    for name, split in splits.sequences.items():
        by_split.setdefault(split, []).append(name)
    reference = splits.reference.upper()
    lines = [
        "## Splits: dev vs report",
        "",
        "Tune on **dev**, only report **report** (the split is read from the data folder's "
        f"README.md; sequences it does not name are `{UNSPLIT}`). Each cell is the mean over "
        'the split\'s sequences where the tracker has a score ("k of n" when it lacks some); '
        f"`x {reference}` is the tracker's mean divided by {reference}'s over the sequences "
        "where both ran.",
        "",
    ]
    for split in splits.order:
        lines.append(f"- {split}: {', '.join(sorted(by_split.get(split, [])))}")
    lines.append("")
    for section, title in _SECTION_TITLES.items():
        header, rows = _split_rows(splits, section)
        if rows:
            lines += [f"{title}:", ""] + markdown_table(header, rows) + [""]
    return lines


def summary_lines(splits: SplitSummary) -> list[str]:
    """A few lines for stderr: per split, each single-target tracker's mean AUC (x CSRT), best
    first, each multi-target tracker's mean MOTA / IDF1 and each motion detector's mean F,
    best first."""
    means = splits.means
    reference = splits.reference.upper()
    lines = []
    for split in splits.order:
        auc = sorted(
            (r for r in means.get("single", {}).get("success_auc", []) if r.split == split),
            key=lambda r: -r.mean,
        )
        if auc:
            n = max(r.sequences for r in auc)
            parts = [
                f"{r.tracker} {r.mean:.3f}"
                + (
                    f" ({r.reference_ratio:.2f}x {reference})"
                    if r.reference_ratio is not None and r.tracker != splits.reference
                    else ""
                )
                for r in auc
            ]
            lines.append(f"{split} mean AUC ({n} seq): " + ", ".join(parts))
        mota = {r.tracker: r for r in means.get("multi", {}).get("mota", []) if r.split == split}
        idf1 = {r.tracker: r for r in means.get("multi", {}).get("idf1", []) if r.split == split}
        if mota:
            n = max(r.sequences for r in mota.values())
            parts = [f"{t} {mota[t].mean:.3f}/{idf1[t].mean:.3f}" for t in mota if t in idf1]
            lines.append(f"{split} mean MOTA/IDF1 ({n} seq): " + ", ".join(parts))
        f_rows = sorted(
            (r for r in means.get("motion", {}).get("f_measure", []) if r.split == split),
            key=lambda r: -r.mean,
        )
        if f_rows:
            n = max(r.sequences for r in f_rows)
            lines.append(
                f"{split} mean motion F ({n} seq): "
                + ", ".join(f"{r.tracker} {r.mean:.3f}" for r in f_rows)
            )
    return lines


_PREAMBLE = (
    "Single target: OTB one-pass evaluation from the first scored gt box. AUC = mean of the "
    "success curve (IoU > t, t = 0..1 in 21 steps); P@20 = share of frames with centre error "
    "<= 20 px; lock = share with IoU >= 0.5; no box = share of frames without a tracked box "
    "(IoU 0 there). OTB's strict '>' makes 20/21 = 0.952 the highest AUC possible. "
    "Multi target: CLEAR-MOT via py-motmetrics (match at IoU >= 0.5), MOTP as mean IoU of "
    "matches, HOTA as in TrackEval. Motion: CDnet pixel counts in the temporal and spatial ROI; "
    "shadow (50) counts as background, 85/170 are not evaluated; `knn` and `mog2` are OpenCV's "
    "subtractors with their defaults and raw masks (their shadow label 127 is background), "
    "psotrack rows are its cleaned detector mask. ms/frame is wall-clock per frame of the "
    "tracker alone (frames are decoded beforehand)."
)


def render_sequence(seq: SequenceReport) -> list[str]:
    """One sequence's section: its notes, then a table per kind of result."""
    lines = [
        f"## {seq.name} ({seq.split}; {seq.layout}, {seq.kind}, "
        f"{seq.frames_used if seq.frames_used is not None else seq.frames} frames)",
        "",
    ]
    for note in seq.notes:
        lines.append(f"- {note}")
    if seq.start is not None:
        lines.append(
            f"- start box (frame {seq.start.frame}): {[round(v, 1) for v in seq.start.box]}"
        )
    if seq.temporal_roi:
        first, last = seq.temporal_roi
        lines.append(f"- temporal ROI: frames {first}-{last} (0-based)")
    lines.append("")
    if seq.single:
        rows = [
            [
                name,
                _f(r.scores.success_auc),
                _f(r.scores.precision_20px),
                _f(r.scores.lock_rate),
                _f(r.scores.mean_iou),
                _f(r.scores.no_box_rate),
                _f(r.ms_per_frame, 1),
            ]
            for name, r in sorted(seq.single.items(), key=lambda kv: -kv[1].scores.success_auc)
        ]
        lines += ["Single target:", ""]
        header = ["tracker", "AUC", "P@20", "lock", "mean IoU", "no box", "ms/frame"]
        lines += markdown_table(header, rows) + [""]
    if seq.multi:
        rows = []
        for name, r in sorted(seq.multi.items(), key=lambda kv: -kv[1].scores.mota):
            m = r.scores
            rows.append(
                [
                    name,
                    _f(m.mota),
                    _f(m.motp_iou),
                    _f(m.idf1),
                    _f(m.hota),
                    str(m.id_switches),
                    str(m.false_positives),
                    str(m.misses),
                    f"{m.mostly_tracked}/{m.partially_tracked}/{m.mostly_lost}",
                    _f(r.ms_per_frame, 1),
                ]
            )
        lines += ["Multi target:", ""]
        header = [
            "tracker",
            "MOTA",
            "MOTP (IoU)",
            "IDF1",
            "HOTA",
            "IDSW",
            "FP",
            "FN",
            "MT/PT/ML",
            "ms/frame",
        ]
        lines += markdown_table(header, rows) + [""]
    if seq.motion:
        rows = [
            [
                name,
                _f(r.scores.precision),
                _f(r.scores.recall),
                _f(r.scores.f_measure),
                _f(r.scores.specificity),
                _f(r.scores.pwc, 2),
                str(r.scores.shadow_fp),
                str(r.scores.frames_scored),
                _f(r.ms_per_frame, 2),
            ]
            for name, r in seq.motion.items()
        ]
        lines += ["Motion detection (foreground masks):", ""]
        header = [
            "detector of",
            "precision",
            "recall",
            "F",
            "specificity",
            "PWC %",
            "shadow FP px",
            "frames",
            "ms/frame",
        ]
        lines += markdown_table(header, rows) + [""]
    for name, why in seq.skipped.items():
        lines.append(f"- {name}: {why}")
    if seq.skipped:
        lines.append("")
    return lines


def render_sweep(report: EvaluationReport) -> list[str]:
    if not report.sweep:
        return []
    seeds = next((list(r.scores.seeds) for r in report.sweep if r.scores is not None), [])
    lines = [
        "## Speed vs accuracy (psotrack:default, particles x iterations)",
        "",
        f"AUC, P@20 and lock are means over seeds {seeds} (sd = spread of AUC over them); "
        "ms/frame is the fastest of those runs.",
        "",
    ]
    rows = []
    for r in report.sweep:
        s = r.scores
        rows.append(
            [
                r.sequence,
                str(r.particles),
                str(r.iterations),
                _f(s.success_auc if s else math.nan),
                _f(s.success_auc_sd if s else None),
                _f(s.precision_20px if s else math.nan),
                _f(s.lock_rate if s else math.nan),
                _f(s.ms_per_frame if s else math.nan, 1)
                + (f" (failed: {r.error})" if s is None else ""),
            ]
        )
    header = ["sequence", "particles", "iterations", "AUC", "sd", "P@20", "lock", "ms/frame"]
    return lines + markdown_table(header, rows) + [""]


def render_ablation(report: EvaluationReport) -> list[str]:
    ablation = report.ablation
    if not ablation or not ablation.rows:
        return []
    singles, multis = ablation.single_sequences, ablation.multi_sequences
    header = ["config"] + [f"AUC {s}" for s in singles] + ["mean AUC"]
    header += [f"MOTA / IDF1 {m}" for m in multis] + ["ms/frame single", "ms/frame multi"]
    base = ablation.rows[0].mean_success_auc
    rows = []
    failures: list[str] = []
    for row in ablation.rows:
        cells = [row.config] + [_f(row.single[s].success_auc) for s in singles]
        mean = row.mean_success_auc
        delta = f" ({mean - base:+.3f})" if math.isfinite(mean - base) else ""
        cells.append(f"{_f(mean)}{delta}" if singles else "–")
        cells += [f"{_f(row.multi[m].mota)} / {_f(row.multi[m].idf1)}" for m in multis]
        cells += [_f(row.single_ms_per_frame, 1), _f(row.multi_ms_per_frame, 1)]
        rows.append(cells)
        failures += [f"- `{row.config}` on {where} failed: {why}" for where, why in row.failures()]
    lines = [
        "## Ablation: each departure from the paper alone",
        "",
        "Rows: preset `paper`, then `paper` with one field set to its `default` value, then "
        f"`default`. Single-target AUC is the mean over seeds {list(ablation.seeds)}; "
        "multi-target runs use seed 0. The bracket is the change in mean AUC against `paper`. "
        "ms/frame: mean over the single-target clips (fastest seed each) and over the "
        "multi-target clips.",
        "",
    ]
    lines += markdown_table(header, rows) + [""]
    if failures:
        lines += failures + [""]
    return lines


def render_markdown(report: EvaluationReport) -> str:
    """The human-readable report."""
    env = report.environment
    lines = [
        "# psotrack evaluation",
        "",
        f"Generated {report.generated_at}; Python {env.python}, NumPy {env.numpy}, "
        f"OpenCV {env.opencv} ({env.opencv_threads} thread(s)); "
        f"contrib trackers {'available' if env.contrib_trackers else 'not installed'}.",
        "",
        _PREAMBLE,
        "",
    ]
    lines += [f"- {note}" for note in report.notes]
    if report.notes:
        lines.append("")
    lines += render_splits(report.splits)
    for seq in report.sequences:
        lines += render_sequence(seq)
    lines += render_sweep(report)
    lines += render_ablation(report)
    if report.plots:
        lines += ["## Plots", ""] + [f"- ![{p}]({p})" for p in report.plots] + [""]
    return "\n".join(lines)


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None  # JSON has no NaN/inf
    return value


def report_json(report: EvaluationReport) -> str:
    """report.json's text (NaN as null)."""
    return json.dumps(_jsonable(report.to_dict()), indent=1)


def read_report(path: str | Path) -> EvaluationReport:
    """A report.json written by `psotrack eval`."""
    return EvaluationReport.from_dict(json.loads(Path(path).read_text(encoding="utf-8")))


def write_report(report: EvaluationReport, out_dir: Path) -> None:
    """Write plots, report.json and report.md into `out_dir` (created if needed)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    try:
        report.plots = _plots(report, out_dir)
    except Exception:  # plots are a nicety; the numbers must still be written
        log.exception("plotting failed")
        report.plots = []
    (out_dir / "report.json").write_text(report_json(report))
    (out_dir / "report.md").write_text(render_markdown(report))
