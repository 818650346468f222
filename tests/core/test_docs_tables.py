"""The results tables of README.md and docs/evaluation/ are those of the committed reports."""

from __future__ import annotations

import copy
import importlib.util
import json
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

from core.evaluation.records import EvaluationReport

ROOT = Path(__file__).resolve().parents[2]


def _script() -> ModuleType:
    path = ROOT / "benchmarks" / "update_docs_tables.py"
    spec = importlib.util.spec_from_file_location("update_docs_tables", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def tables() -> ModuleType:
    return _script()


def _raw_reports(tables: ModuleType) -> dict[str, dict[str, Any]]:
    return {
        name: json.loads((ROOT / path).read_text(encoding="utf-8"))
        for name, path in tables.REPORTS.items()
    }


def _reports(tables: ModuleType, raw: dict[str, dict[str, Any]]) -> Any:
    return tables.Reports({name: EvaluationReport.from_dict(d) for name, d in raw.items()})


def test_every_marked_table_matches_its_report(tables: ModuleType) -> None:
    assert tables.stale_tables(ROOT) == [], (
        "run `python benchmarks/update_docs_tables.py` after changing a report"
    )
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    for name in ("single-target", "generated", "multi-target", "sample-multi", "motion"):
        assert f"<!-- tables:begin {name} -->" in readme, name


def test_a_changed_number_in_a_report_makes_its_tables_stale(tables: ModuleType) -> None:
    raw = _raw_reports(tables)
    changed = copy.deepcopy(raw)
    crossing = next(s for s in changed["real"]["sequences"] if s["name"] == "otb_crossing")
    crossing["single"]["csrt"]["success_auc"] = 0.5
    stale = tables.stale_tables(ROOT, _reports(tables, changed))
    # The per-sequence table of the README and the whole report in docs/evaluation; the split
    # means are stored in the report, so they keep their numbers.
    assert stale == ["README.md: single-target", "docs/evaluation/report.md: real-report"]
    readme, names = tables.rewrite(
        (ROOT / "README.md").read_text(encoding="utf-8"), _reports(tables, changed)
    )
    assert names == ["single-target"]
    row = next(line for line in readme.splitlines() if line.startswith("| OTB Crossing |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    # sequence, split, psotrack:default, psotrack:paper, CSRT, ..., default / CSRT
    ours = crossing["single"]["psotrack:default"]["success_auc"]
    assert cells[4] == "0.500" and cells[-1] == f"{ours / 0.5:.2f}"


def test_generated_table_takes_psotrack_and_csrt_from_the_generated_run(
    tables: ModuleType,
) -> None:
    raw = _raw_reports(tables)
    pole = next(s for s in raw["generated"]["sequences"] if s["name"] == "pole_s0")
    lines = tables.generated_table(_reports(tables, raw))
    row = next(line for line in lines if line.startswith("| pole |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    own = pole["single"]["psotrack:default"]["success_auc"]
    csrt = pole["single"]["csrt"]["success_auc"]
    assert cells[3].startswith(f"{own:.2f} / ") and cells[5].startswith(f"{csrt:.2f} / ")


def test_an_unknown_table_name_is_refused(tables: ModuleType) -> None:
    text = "<!-- tables:begin no-such-table -->\n| x |\n<!-- tables:end -->\n"
    with pytest.raises(ValueError, match="unknown table 'no-such-table'"):
        tables.rewrite(text, tables.load_reports(ROOT), where="X.md")
