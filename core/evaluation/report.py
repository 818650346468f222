"""report.md, report.json and PNG plots of an evaluation (see runner.evaluate)."""

from __future__ import annotations

import json
import logging
import math
from pathlib import Path
from typing import Any

import numpy as np

from .metrics import PRECISION_THRESHOLDS_PX, SUCCESS_THRESHOLDS
from .splits import UNSPLIT

log = logging.getLogger(__name__)


def _f(value: Any, digits: int = 3) -> str:
    if value is None:
        return "–"
    if isinstance(value, float):
        if math.isnan(value):
            return "–"
        return f"{value:.{digits}f}"
    return str(value)


def _num(value: Any) -> float:
    """A float, NaN for a missing value (report.json stores NaN as null)."""
    return float("nan") if value is None else float(value)


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return lines


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)


def _plots(report: dict[str, Any], out_dir: Path) -> list[str]:
    """OTB success/precision curves per single-target clip and speed-accuracy charts."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written: list[str] = []
    for seq in report["sequences"]:
        single = seq.get("single") or {}
        if not single:
            continue
        fig, (ax_s, ax_p) = plt.subplots(1, 2, figsize=(11, 4.2))
        for name, s in sorted(single.items(), key=lambda kv: -kv[1]["success_auc"]):
            ax_s.plot(
                SUCCESS_THRESHOLDS, s["success_curve"], label=f"{name} [{s['success_auc']:.3f}]"
            )
            ax_p.plot(
                PRECISION_THRESHOLDS_PX,
                s["precision_curve"],
                label=f"{name} [{s['precision_20px']:.3f}]",
            )
        ax_s.set(
            title=f"Success plot of OPE: {seq['name']}",
            xlabel="overlap threshold (IoU >)",
            ylabel="success rate",
            xlim=(0, 1),
            ylim=(0, 1.02),
        )
        ax_p.set(
            title=f"Precision plot of OPE: {seq['name']}",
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
        name = f"otb_{_safe(seq['name'])}.png"
        fig.savefig(out_dir / name, dpi=110)
        plt.close(fig)
        written.append(name)
    sweep = report.get("sweep") or []
    for seq_name in sorted({r["sequence"] for r in sweep}):
        rows = [r for r in sweep if r["sequence"] == seq_name and "error" not in r]
        fig, ax = plt.subplots(figsize=(6.4, 4.4))
        for particles in sorted({r["particles"] for r in rows}):
            sub = sorted(
                (r for r in rows if r["particles"] == particles), key=lambda r: r["iterations"]
            )
            ax.plot(
                [r["ms_per_frame"] for r in sub],
                [r["success_auc"] for r in sub],
                "o-",
                label=f"{particles} particles",
            )
            for r in sub:
                ax.annotate(
                    f"{r['iterations']} it",
                    (r["ms_per_frame"], r["success_auc"]),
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


def _split_rows(splits: dict[str, Any], section: str) -> tuple[list[str], list[list[str]]]:
    """One table of a section's per-split means: a row per tracker, columns per split and metric,
    plus `x CSRT` columns in the splits where the reference ran."""
    metrics: dict[str, list[dict[str, Any]]] = splits.get("means", {}).get(section, {})
    order = [
        s
        for s in splits.get("order", [])
        if any(r["split"] == s for rows in metrics.values() for r in rows)
    ]
    reference = splits.get("reference", "csrt")
    cells: dict[tuple[str, str, str], dict[str, Any]] = {
        (r["tracker"], r["split"], metric): r for metric, rows in metrics.items() for r in rows
    }
    trackers = list(dict.fromkeys(r["tracker"] for rows in metrics.values() for r in rows))
    header = ["tracker"]
    columns: list[tuple[str, str, bool]] = []  # (split, metric, ratio column?)
    for split in order:
        count = max((cells[k]["sequences"] for k in cells if k[1] == split), default=0)
        for metric in metrics:
            header.append(f"{split} {_METRIC_NAMES.get(metric, metric)} ({count} seq)")
            columns.append((split, metric, False))
            if any(
                cells[k]["reference_ratio"] is not None for k in cells if k[1:] == (split, metric)
            ):
                header.append(f"{split} x {reference.upper()}")
                columns.append((split, metric, True))
    rows = []
    for tracker in trackers:
        row = [tracker]
        for split, metric, ratio in columns:
            cell = cells.get((tracker, split, metric))
            if cell is None:
                row.append("–")
            elif ratio:
                row.append(_f(cell["reference_ratio"], 2))
            else:
                n = max(
                    (c["sequences"] for k, c in cells.items() if k[1:] == (split, metric)),
                    default=0,
                )
                row.append(
                    _f(cell["mean"])
                    + (f" ({cell['sequences']} of {n})" if cell["sequences"] < n else "")
                )
        rows.append(row)
    return header, rows


def render_splits(splits: dict[str, Any]) -> list[str]:
    """The per-split means as markdown: which sequence is in which split, then a table per
    section."""
    if not splits or not splits.get("sequences"):
        return []
    by_split: dict[str, list[str]] = {}
    for name, split in splits["sequences"].items():
        by_split.setdefault(split, []).append(name)
    lines = [
        "## Splits: dev vs report",
        "",
        "Tune on **dev**, only report **report** (the split is read from the data folder's "
        f"README.md; sequences it does not name are `{UNSPLIT}`). Each cell is the mean over the "
        "split's sequences "
        'where the tracker has a score ("k of n" when it lacks some); '
        f"`x {splits.get('reference', 'csrt').upper()}` is the tracker's mean divided by "
        f"{splits.get('reference', 'csrt').upper()}'s over the sequences where both ran.",
        "",
    ]
    for split in splits.get("order", []):
        lines.append(f"- {split}: {', '.join(sorted(by_split.get(split, [])))}")
    lines.append("")
    for section, title in _SECTION_TITLES.items():
        header, rows = _split_rows(splits, section)
        if rows:
            lines += [f"{title}:", ""] + _table(header, rows) + [""]
    return lines


def summary_lines(splits: dict[str, Any]) -> list[str]:
    """A few lines for stderr: per split, each single-target tracker's mean AUC (x CSRT), best
    first, each multi-target tracker's mean MOTA / IDF1 and each motion detector's mean F, best
    first."""
    means = splits.get("means", {})
    reference = splits.get("reference", "csrt").upper()
    lines = []
    for split in splits.get("order", []):
        auc = sorted(
            (r for r in means.get("single", {}).get("success_auc", []) if r["split"] == split),
            key=lambda r: -r["mean"],
        )
        if auc:
            n = max(r["sequences"] for r in auc)
            parts = [
                f"{r['tracker']} {r['mean']:.3f}"
                + (
                    f" ({r['reference_ratio']:.2f}x {reference})"
                    if r["reference_ratio"] is not None and r["tracker"] != splits.get("reference")
                    else ""
                )
                for r in auc
            ]
            lines.append(f"{split} mean AUC ({n} seq): " + ", ".join(parts))
        mota = {
            r["tracker"]: r for r in means.get("multi", {}).get("mota", []) if r["split"] == split
        }
        idf1 = {
            r["tracker"]: r for r in means.get("multi", {}).get("idf1", []) if r["split"] == split
        }
        if mota:
            n = max(r["sequences"] for r in mota.values())
            parts = [f"{t} {mota[t]['mean']:.3f}/{idf1[t]['mean']:.3f}" for t in mota if t in idf1]
            lines.append(f"{split} mean MOTA/IDF1 ({n} seq): " + ", ".join(parts))
        f_rows = sorted(
            (r for r in means.get("motion", {}).get("f_measure", []) if r["split"] == split),
            key=lambda r: -r["mean"],
        )
        if f_rows:
            n = max(r["sequences"] for r in f_rows)
            lines.append(
                f"{split} mean motion F ({n} seq): "
                + ", ".join(f"{r['tracker']} {r['mean']:.3f}" for r in f_rows)
            )
    return lines


def render_markdown(report: dict[str, Any]) -> str:
    """The human-readable report."""
    env = report.get("environment", {})
    lines = [
        "# psotrack evaluation",
        "",
        f"Generated {report.get('generated_at', '')}; Python {env.get('python')}, "
        f"NumPy {env.get('numpy')}, "
        f"OpenCV {env.get('opencv')} ({env.get('opencv_threads')} thread(s)); "
        f"contrib trackers {'available' if env.get('contrib_trackers') else 'not installed'}.",
        "",
        "Single target: OTB one-pass evaluation from the first scored gt box. AUC = mean of the "
        "success curve (IoU > t, t = 0..1 in 21 steps); P@20 = share of frames with centre error "
        "<= 20 px; lock = share with IoU >= 0.5; no box = share of frames without a tracked box "
        "(IoU 0 there). OTB's strict '>' makes 20/21 = 0.952 the highest AUC possible. "
        "Multi target: CLEAR-MOT via py-motmetrics (match at IoU >= 0.5), MOTP as mean IoU of "
        "matches, HOTA as in TrackEval. Motion: CDnet pixel counts in the temporal and spatial "
        "ROI; shadow (50) counts as background, 85/170 are not evaluated; `knn` and `mog2` are "
        "OpenCV's subtractors with their defaults and raw masks (their shadow label 127 is "
        "background), psotrack rows are its cleaned detector mask. ms/frame is wall-clock per "
        "frame of the tracker alone (frames are decoded beforehand).",
        "",
    ]
    for note in report.get("notes", []):
        lines.append(f"- {note}")
    if report.get("notes"):
        lines.append("")
    lines += render_splits(report.get("splits") or {})
    for seq in report["sequences"]:
        lines += [
            f"## {seq['name']} ({seq.get('split', UNSPLIT)}; {seq['layout']}, {seq['kind']}, "
            f"{seq.get('frames_used', seq['frames'])} frames)",
            "",
        ]
        for note in seq.get("notes", []):
            lines.append(f"- {note}")
        if seq.get("start"):
            lines.append(
                f"- start box (frame {seq['start']['frame']}): "
                f"{[round(v, 1) for v in seq['start']['box']]}"
            )
        if seq.get("temporal_roi"):
            first, last = seq["temporal_roi"]
            lines.append(f"- temporal ROI: frames {first}-{last} (0-based)")
        lines.append("")
        if seq.get("single"):
            rows = [
                [
                    name,
                    _f(s["success_auc"]),
                    _f(s["precision_20px"]),
                    _f(s["lock_rate"]),
                    _f(s["mean_iou"]),
                    _f(s.get("no_box_rate")),
                    _f(s["ms_per_frame"], 1),
                ]
                for name, s in sorted(seq["single"].items(), key=lambda kv: -kv[1]["success_auc"])
            ]
            lines += ["Single target:", ""]
            lines += _table(
                ["tracker", "AUC", "P@20", "lock", "mean IoU", "no box", "ms/frame"], rows
            ) + [""]
        if seq.get("multi"):
            rows = [
                [
                    name,
                    _f(m["mota"]),
                    _f(m["motp_iou"]),
                    _f(m["idf1"]),
                    _f(m["hota"]),
                    str(m["id_switches"]),
                    str(m["false_positives"]),
                    str(m["misses"]),
                    f"{m['mostly_tracked']}/{m['partially_tracked']}/{m['mostly_lost']}",
                    _f(m["ms_per_frame"], 1),
                ]
                for name, m in sorted(seq["multi"].items(), key=lambda kv: -kv[1]["mota"])
            ]
            lines += ["Multi target:", ""]
            lines += _table(
                [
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
                ],
                rows,
            ) + [""]
        if seq.get("motion"):
            rows = [
                [
                    name,
                    _f(m["precision"]),
                    _f(m["recall"]),
                    _f(m["f_measure"]),
                    _f(m["specificity"]),
                    _f(m["pwc"], 2),
                    str(m["shadow_fp"]),
                    str(m["frames_scored"]),
                    _f(m["ms_per_frame"], 2),
                ]
                for name, m in seq["motion"].items()
            ]
            lines += ["Motion detection (foreground masks):", ""]
            lines += _table(
                [
                    "detector of",
                    "precision",
                    "recall",
                    "F",
                    "specificity",
                    "PWC %",
                    "shadow FP px",
                    "frames",
                    "ms/frame",
                ],
                rows,
            ) + [""]
        for name, why in seq.get("skipped", {}).items():
            lines.append(f"- {name}: {why}")
        if seq.get("skipped"):
            lines.append("")
    sweep = report.get("sweep") or []
    if sweep:
        seeds: list[int] = next((r["seeds"] for r in sweep if "seeds" in r), [])
        lines += [
            "## Speed vs accuracy (psotrack:default, particles x iterations)",
            "",
            f"AUC, P@20 and lock are means over seeds {seeds} (sd = spread of AUC over them); "
            "ms/frame is the fastest of those runs.",
            "",
        ]
        rows = [
            [
                r["sequence"],
                str(r["particles"]),
                str(r["iterations"]),
                _f(r["success_auc"]),
                _f(r.get("success_auc_sd")),
                _f(r["precision_20px"]),
                _f(r["lock_rate"]),
                _f(r["ms_per_frame"], 1) + (f" (failed: {r['error']})" if "error" in r else ""),
            ]
            for r in sweep
        ]
        lines += _table(
            ["sequence", "particles", "iterations", "AUC", "sd", "P@20", "lock", "ms/frame"], rows
        ) + [""]
    ablation = report.get("ablation")
    if ablation:
        singles, multis = ablation["single_sequences"], ablation["multi_sequences"]
        header = ["config"] + [f"AUC {s}" for s in singles] + ["mean AUC"]
        header += [f"MOTA / IDF1 {m}" for m in multis] + ["ms/frame single", "ms/frame multi"]
        paper_row = ablation["rows"][0]
        rows = []
        failures: list[str] = []
        for row in ablation["rows"]:
            cells = [row["config"]] + [_f(row["single"][s]["success_auc"]) for s in singles]
            mean, base = _num(row["mean_success_auc"]), _num(paper_row["mean_success_auc"])
            delta = f" ({mean - base:+.3f})" if math.isfinite(mean - base) else ""
            cells.append(f"{_f(mean)}{delta}" if singles else "–")
            cells += [
                f"{_f(row['multi'][m]['mota'])} / {_f(row['multi'][m]['idf1'])}" for m in multis
            ]
            cells += [_f(row.get("single_ms_per_frame"), 1), _f(row.get("multi_ms_per_frame"), 1)]
            rows.append(cells)
            for where, result in [*row["single"].items(), *row["multi"].items()]:
                if "error" in result:
                    failures.append(f"- `{row['config']}` on {where} failed: {result['error']}")
        lines += [
            "## Ablation: each departure from the paper alone",
            "",
            "Rows: preset `paper`, then `paper` with one field set to its `default` value, then "
            f"`default`. Single-target AUC is the mean over seeds {ablation.get('seeds')}; "
            "multi-target runs use seed 0. The bracket is the change in mean AUC against `paper`. "
            "ms/frame: mean over the single-target clips (fastest seed each) and over the "
            "multi-target clips.",
            "",
        ]
        lines += _table(header, rows) + [""]
        if failures:
            lines += failures + [""]
    if report.get("plots"):
        lines += ["## Plots", ""] + [f"- ![{p}]({p})" for p in report["plots"]] + [""]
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


def write_report(report: dict[str, Any], out_dir: Path) -> None:
    """Write plots, report.json and report.md into `out_dir` (created if needed)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    try:
        report["plots"] = _plots(report, out_dir)
    except Exception:  # plots are a nicety; the numbers must still be written
        log.exception("plotting failed")
        report["plots"] = []
    (out_dir / "report.json").write_text(json.dumps(_jsonable(report), indent=1))
    (out_dir / "report.md").write_text(render_markdown(report))
