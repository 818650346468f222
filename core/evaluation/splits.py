"""Dev / report splits of the real sequences, and per-split means of an evaluation's scores.

A data folder's README.md names each sequence folder's split in a markdown table whose
header has the columns `folder` and `split` (`| folder | split | what | ... |`); tune on
**dev**, only report **report**. A sequence that no README names (a generated clip) is
`unsplit`. Means are over the sequences of a split where the tracker has a score; a
tracker's ratio to CSRT is taken over the sequences where both ran, so a failed run does not
compare different sets of clips.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

log = logging.getLogger(__name__)

UNSPLIT = "unsplit"
SPLIT_ORDER = ("dev", "report")  # first in tables; other named splits follow, then UNSPLIT
README_NAME = "README.md"
REFERENCE_TRACKER = "csrt"

# Which score of each section is averaged: section -> (metric in a sequence entry, ...).
SECTION_METRICS: dict[str, tuple[str, ...]] = {
    "single": ("success_auc",),
    "multi": ("mota", "idf1"),
    "motion": ("f_measure",),
}


def _cell(text: str) -> str:
    """A table cell without markdown emphasis, code ticks or a folder's trailing slash."""
    return text.replace("**", "").replace("`", "").strip().rstrip("/").strip()


def _cells(line: str) -> list[str] | None:
    """The cells of a markdown table row, or None if `line` is not one."""
    line = line.strip()
    if not line.startswith("|"):
        return None
    return [_cell(c) for c in line.strip("|").split("|")]


def parse_split_table(markdown: str) -> dict[str, str]:
    """folder -> split from every markdown table whose header has `folder` and `split` columns.

    Cells lose `**`, backticks and a trailing `/`; splits are lower-cased. Rows with an empty
    folder or split cell are skipped; other tables and text are ignored.
    """
    splits: dict[str, str] = {}
    columns: tuple[int, int] | None = None
    for line in markdown.splitlines():
        cells = _cells(line)
        if cells is None:
            columns = None  # a table ends at the first line that is not a row
            continue
        names = [c.lower() for c in cells]
        if columns is None:
            if "folder" in names and "split" in names:
                columns = names.index("folder"), names.index("split")
            continue
        if all(set(c) <= set("-: ") for c in cells):
            continue  # the |---|---| rule under the header
        folder_at, split_at = columns
        if max(folder_at, split_at) >= len(cells):
            continue
        folder, split = cells[folder_at], cells[split_at].lower()
        if folder and split:
            splits[folder] = split
    return splits


def read_split_table(folder: Path) -> dict[str, str]:
    """The split table of `folder`/README.md; empty if there is none or it cannot be read."""
    readme = folder / README_NAME
    if not readme.is_file():
        return {}
    try:
        return parse_split_table(readme.read_text(encoding="utf-8", errors="replace"))
    except OSError as error:
        log.warning("%s: cannot read the split table: %s", readme, error)
        return {}


def sequence_split(path: Path) -> str:
    """The split of the sequence folder `path`: the README of its parent (or grandparent)
    names it, or the sub-folder of the grandparent that holds it; UNSPLIT if none does."""
    path = Path(path).resolve()
    for ancestor in list(path.parents)[:2]:
        table = read_split_table(ancestor)
        key = path.relative_to(ancestor).parts[0]
        if key in table:
            return table[key]
    return UNSPLIT


def split_order(splits: Iterable[str]) -> list[str]:
    """dev, report, other named splits alphabetically, then unsplit."""
    present = set(splits)
    named = [s for s in SPLIT_ORDER if s in present]
    others = sorted(present - set(SPLIT_ORDER) - {UNSPLIT})
    return named + others + ([UNSPLIT] if UNSPLIT in present else [])


@dataclass(frozen=True)
class SplitMean:
    """One tracker's mean of one metric over the sequences of one split.

    reference_ratio: mean over the sequences where both this tracker and the reference
    (CSRT) have a score, divided by the reference's mean over the same sequences; None
    where the reference did not run or scored 0.
    """

    split: str
    tracker: str
    metric: str
    mean: float
    sequences: int
    reference_ratio: float | None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _finite(value: Any) -> float | None:
    if value is None:
        return None
    number = float(value)
    return number if np.isfinite(number) else None


def split_means(
    entries: Iterable[Mapping[str, Any]],
    section: str,
    metric: str,
    *,
    reference: str = REFERENCE_TRACKER,
) -> list[SplitMean]:
    """Per split and tracker, the mean of `entries[i][section][tracker][metric]`.

    entries: report sequence entries, each with `split` and a `section` dict of scores.
    """
    scores: dict[str, dict[str, dict[str, float]]] = {}  # split -> tracker -> sequence -> value
    for entry in entries:
        split = entry.get("split", UNSPLIT)
        for tracker, result in (entry.get(section) or {}).items():
            value = _finite(result.get(metric))
            if value is not None:
                scores.setdefault(split, {}).setdefault(tracker, {})[entry["name"]] = value
    out: list[SplitMean] = []
    for split in split_order(scores):
        by_tracker = scores[split]
        ref = by_tracker.get(reference, {})
        for tracker, values in by_tracker.items():
            shared = sorted(set(values) & set(ref))
            ref_mean = float(np.mean([ref[s] for s in shared])) if shared else 0.0
            ratio = (
                (float(np.mean([values[s] for s in shared])) / ref_mean) if ref_mean > 0 else None
            )
            out.append(
                SplitMean(
                    split,
                    tracker,
                    metric,
                    float(np.mean(list(values.values()))),
                    len(values),
                    ratio,
                )
            )
    return out


@dataclass(frozen=True)
class SplitSummary:
    """The per-split means of an evaluation (report.json's `splits`).

    order: the splits present, in table order; sequences: sequence name -> split;
    counts: split -> number of sequences; means: section -> metric -> one SplitMean per
    split and tracker.
    """

    reference: str = REFERENCE_TRACKER
    order: tuple[str, ...] = ()
    sequences: dict[str, str] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    means: dict[str, dict[str, list[SplitMean]]] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "reference": self.reference,
            "order": list(self.order),
            "sequences": dict(self.sequences),
            "counts": dict(self.counts),
            "means": {
                section: {metric: [r.to_dict() for r in rows] for metric, rows in metrics.items()}
                for section, metrics in self.means.items()
            },
        }

    @staticmethod
    def from_dict(d: Mapping[str, Any]) -> SplitSummary:
        means = {
            section: {
                metric: [
                    SplitMean(
                        str(r["split"]),
                        str(r["tracker"]),
                        str(r["metric"]),
                        float("nan") if r["mean"] is None else float(r["mean"]),
                        int(r["sequences"]),
                        None if r["reference_ratio"] is None else float(r["reference_ratio"]),
                    )
                    for r in rows
                ]
                for metric, rows in metrics.items()
            }
            for section, metrics in (d.get("means") or {}).items()
        }
        return SplitSummary(
            str(d.get("reference", REFERENCE_TRACKER)),
            tuple(d.get("order") or ()),
            dict(d.get("sequences") or {}),
            dict(d.get("counts") or {}),
            means,
        )


def split_summary(
    entries: Iterable[Mapping[str, Any]], *, reference: str = REFERENCE_TRACKER
) -> SplitSummary:
    """Per-split means of report.json's sequence entries (each with `name`, `split` and a
    dict of scores per section)."""
    entries = list(entries)
    sequences = {str(e["name"]): str(e.get("split", UNSPLIT)) for e in entries}
    counts = {s: sum(v == s for v in sequences.values()) for s in split_order(sequences.values())}
    means: dict[str, dict[str, list[SplitMean]]] = {}
    for section, metrics in SECTION_METRICS.items():
        for metric in metrics:
            rows = split_means(entries, section, metric, reference=reference)
            if rows:
                means.setdefault(section, {})[metric] = rows
    return SplitSummary(reference, tuple(counts), sequences, counts, means)
