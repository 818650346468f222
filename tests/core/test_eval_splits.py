"""Dev / report splits: the README table parser, the lookup from a sequence folder, per-split
means."""

from __future__ import annotations

from pathlib import Path

import pytest

from core.evaluation.report import render_splits, summary_lines
from core.evaluation.splits import (
    UNSPLIT,
    parse_split_table,
    sequence_split,
    split_means,
    split_order,
    split_summary,
)

README = """# Real test data

| anchor | split |
| --- | --- |
| not a folder table | x |

Some text.

| folder | split | what | frames |
| --- | --- | --- | --- |
| `otb_crossing/` | dev | OTB "Crossing" | 120 JPEG |
| `otb_walking/` | **report** | OTB "Walking" | 412 JPEG |
| `sample_videos/` | demo | a clip | 252 (MP4) |
|  | dev | no folder |  |
| `short/` |
Not a row: the table ends here.
| `after_table/` | dev |
"""


def test_split_table_parser() -> None:
    assert parse_split_table(README) == {
        "otb_crossing": "dev",
        "otb_walking": "report",
        "sample_videos": "demo",
    }
    reordered = "| Split | Folder |\n|:--|--:|\n| Report | a/ |\n"
    assert parse_split_table(reordered) == {"a": "report"}  # column order and case do not matter
    assert parse_split_table("| folder | what |\n|---|---|\n| a | b |\n") == {}
    assert parse_split_table("") == {}


def test_sequence_split_from_the_parent_or_grandparent_readme(tmp_path: Path) -> None:
    (tmp_path / "README.md").write_text(README)
    for name in ("otb_crossing", "otb_walking", "generated", "sample_videos/inner"):
        (tmp_path / name).mkdir(parents=True)
    assert sequence_split(tmp_path / "otb_crossing") == "dev"
    assert sequence_split(tmp_path / "otb_walking") == "report"
    assert (
        sequence_split(tmp_path / "sample_videos" / "inner") == "demo"
    )  # named by its parent folder
    assert sequence_split(tmp_path / "generated") == UNSPLIT
    assert split_order(["unsplit", "report", "demo", "dev"]) == ["dev", "report", "demo", "unsplit"]


def _entry(name: str, split: str, single: dict[str, float | None]) -> dict[str, object]:
    return {
        "name": name,
        "split": split,
        "single": {t: {"success_auc": v} for t, v in single.items()},
    }


def test_split_means_and_ratio_to_csrt_over_shared_sequences() -> None:
    entries = [
        _entry("a", "dev", {"csrt": 0.8, "pso": 0.4}),
        _entry("b", "dev", {"csrt": 0.6, "pso": 0.6}),
        _entry("c", "dev", {"csrt": 0.9, "pso": None}),  # pso failed on c (NaN is stored as null)
        _entry("d", "report", {"pso": 0.5}),  # no CSRT in this split
        _entry("e", "unsplit", {"csrt": 0.5, "pso": 0.25}),
    ]
    rows = {(r.split, r.tracker): r for r in split_means(entries, "single", "success_auc")}
    assert list(rows) == [
        ("dev", "csrt"),
        ("dev", "pso"),
        ("report", "pso"),
        ("unsplit", "csrt"),
        ("unsplit", "pso"),
    ]
    assert (
        rows["dev", "csrt"].mean == pytest.approx(0.7667, abs=1e-4)
        and rows["dev", "csrt"].sequences == 3
    )
    assert rows["dev", "pso"].mean == pytest.approx(0.5) and rows["dev", "pso"].sequences == 2
    # pso / csrt on a and b only: 0.5 / 0.7, not 0.5 / 0.767.
    assert rows["dev", "pso"].reference_ratio == pytest.approx(0.5 / 0.7)
    assert rows["dev", "csrt"].reference_ratio == pytest.approx(1.0)
    assert rows["report", "pso"].reference_ratio is None
    assert rows["unsplit", "pso"].reference_ratio == pytest.approx(0.5)

    summary = split_summary(entries)
    assert summary.counts == {"dev": 3, "report": 1, "unsplit": 1}
    assert summary.sequences["d"] == "report" and "multi" not in summary.means
    text = "\n".join(render_splits(summary))
    assert (
        "| tracker | dev AUC (3 seq) | dev x CSRT | report AUC (1 seq) | unsplit AUC (1 seq) |"
        in text
    )
    assert "| pso | 0.500 (2 of 3) | 0.71 | 0.500 | 0.250 | 0.50 |" in text
    lines = summary_lines(summary)
    assert lines[0] == "dev mean AUC (3 seq): csrt 0.767, pso 0.500 (0.71x CSRT)"
    assert lines[1] == "report mean AUC (1 seq): pso 0.500"
    motion = split_summary(
        [
            {
                "name": "hw",
                "split": "dev",
                "motion": {"knn": {"f_measure": 0.8}, "mog2": {"f_measure": 0.7}},
            }
        ]
    )
    assert summary_lines(motion) == ["dev mean motion F (1 seq): knn 0.800, mog2 0.700"]
