"""Rewrite the results tables of README.md and docs/evaluation/report.md from committed reports.

Each table sits between `<!-- tables:begin NAME -->` and `<!-- tables:end -->` and is built
only from the report files under docs/evaluation/ (the report.json that `psotrack eval`
writes), so a number in a table is always one of a report's:

    python benchmarks/update_docs_tables.py           # rewrite every table
    python benchmarks/update_docs_tables.py --check   # exit 1 naming each table that differs

After a new evaluation, put its report.json (and, for the real data, its plots) in place of
the committed one and run this, e.g. for the real data:

    benchmarks/eval_shared_data.sh /tmp/eval
    cp /tmp/eval/report.json /tmp/eval/*.png docs/evaluation/
    python benchmarks/update_docs_tables.py

Text outside the markers (what a table shows, the conclusions drawn from it) is not touched.
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from core.evaluation.records import EvaluationReport, SequenceReport, SingleResult  # noqa: E402
from core.evaluation.report import markdown_table, read_report, render_markdown  # noqa: E402

DOCUMENTS = ("README.md", "docs/evaluation/report.md")
# Report files, relative to the project root: the name tables refer to them by.
REPORTS = {
    # benchmarks/eval_shared_data.sh: the shared data's annotated sequences and the samples
    "real": "docs/evaluation/report.json",
    # benchmarks/bench_generated.py then psotrack eval DIR/tuning DIR/held_out, every peer
    "generated": "docs/evaluation/generated.json",
}
BLOCK = re.compile(
    r"(<!-- tables:begin (?P<name>[\w-]+) -->\n)(?P<body>.*?)(<!-- tables:end -->)", re.S
)

# How sequences and trackers are named in the README (dict order is row order); a sequence
# or tracker a report has but these do not name is shown under its own name.
SEQUENCE_LABELS = {
    "otb_crossing": "OTB Crossing",
    "otb_walking2": "OTB Walking2",
    "otb_man": "OTB Man",
    "vot2015_ball1": "VOT2015 ball1",
    "otb_walking": "OTB Walking",
    "otb_dancer2": "OTB Dancer2",
    "occlusion": "samples/occlusion (wholly hidden 26 frames)",
}
SINGLE_TRACKERS = {
    "psotrack:default": "psotrack:default",
    "psotrack:paper": "psotrack:paper",
    "csrt": "CSRT",
    "mil": "MIL",
    "meanshift": "meanShift",
    "kcf": "KCF",
}
MULTI_SEQUENCE = "TUD-Stadtmitte"
MULTI_TRACKERS = {
    "psotrack:default+births=detector+detector_every=1": (
        "psotrack:default + births=detector, HOG every frame"
    ),
    "psotrack:default+births=detector+detector_every=5": (
        "psotrack:default + births=detector, HOG every 5th frame"
    ),
    "hog-linker": "HOG + greedy IoU linker (peer `hog-linker`)",
    "psotrack:default": "psotrack:default (births from motion)",
    "psotrack:paper": "psotrack:paper",
}
# Not our measurement: the published number the multi-target table is read against.
PUBLISHED_MULTI = ("published CEM on MOT15's public detections", "0.564", "0.645", "7", "", "", "")
MOTION_SEQUENCES = {
    "cdnet2014_highway": "highway",
    "cdnet2014_pedestrians": "pedestrians",
}
MOTION_TRACKERS = {
    "psotrack:default": "psotrack:default",
    "psotrack:paper": "psotrack:paper",
    "knn": "OpenCV KNN",
    "mog2": "OpenCV MOG2",
}
SAMPLE_MULTI = ("three_movers", "occlusion")
GENERATED_VARIES = {
    "pole": "a pole narrower than the target; coarse low-contrast background",
    "small_in_large": "a 24×16 target in a 960×540 frame",
    "dark_pedestrian": "an upright dark, unsaturated body on grey",
    "light_ramp": "brightness falls to 0.55 over the clip",
    "striped_low_wall": "a striped body behind a low brick wall",
    "crossing_lookalikes": "two red movers crossing, one in front",
    "five_movers_dusk": "5 movers, a pole, light falling to 0.6",
    "text_plate": "the original text-plate occlusion, jittered",
    "fast_mover": "10 px/frame",
    "growing_bar": "grows 2.2× behind a bar",
    "bricks_fine_texture": "fine high-contrast texture, brick plate",
    "small_walker_pole": "a ~20×60 walker in 768×576, look-alike passers-by, a pole, JPEG",
    "far_walkers_tree": "a ~14×44 walker going away beside a look-alike, a trunk, JPEG",
    "four_movers": "4 movers, striped, growing, late",
    "three_movers_tree": "3 movers (dark, olive, stopping), a tree, light rising",
    "six_movers_flicker": "6 movers, a lamp post, flickering light",
    "stop_and_go": "4 movers, two stopping, a fence, a passing cloud",
    "slow_plaza": "4 tall movers, two there from frame 1 creeping 0.5 px/frame; fine grey, JPEG",
    "striped_pause_park": "4 movers, two striped, one standing 45 frames; coarse, light rising",
    "lookalike_crossings": "5 upright movers in like clothes crossing head-on and at angles",
    "fence_rising_light": "a picket fence off the bottom edge, light rising",
    "awning_flicker": "a striped awning off the top edge, flickering light",
    "tree_cloud": "wholly behind a tree's crown, a passing cloud",
    "grey_dancer": "greyscale; a dancer swinging arms and knees (width ±30 %), camera drift ~10 px",
    "grey_walkers": "greyscale; a walker among look-alike passers-by, one crossing in front; shake",
    "drift_occluder": "the text-plate crossing with ~10 px camera drift",
}
# The goals a held-out generated setting is bold for: locked in >= 90 % of frames, IDF1 0.8.
LOCK_GOAL = 0.9
IDF1_GOAL = 0.8


def _f(value: float | None, digits: int = 3) -> str:
    """A number as the tables print it: fixed decimals, a true minus sign, – for none."""
    if value is None or value != value:
        return ""
    return f"{value:.{digits}f}".replace("-", "−")


def _bold_best(cells: list[str], values: Sequence[float | None]) -> list[str]:
    """Bold the cell(s) holding the highest value."""
    finite = [v for v in values if v is not None and v == v]
    if not finite:
        return cells
    best = max(finite)
    return [f"**{c}**" if v == best else c for c, v in zip(cells, values, strict=True)]


def _ordered(
    sequences: Sequence[SequenceReport], labels: Mapping[str, str]
) -> list[SequenceReport]:
    by_name = {s.name: s for s in sequences}
    known = [by_name[n] for n in labels if n in by_name]
    return known + [s for s in sequences if s.name not in labels]


@dataclass(frozen=True)
class Reports:
    """The loaded report files by their REPORTS name."""

    by_name: Mapping[str, EvaluationReport]

    def __getitem__(self, name: str) -> EvaluationReport:
        return self.by_name[name]


# ---------------------------------------------------------------------------------------------
# The tables


def single_target_table(reports: Reports) -> list[str]:
    """Per-sequence success AUC of the chosen trackers from the first box, split means after
    each split's sequences, and psotrack:default's ratio to CSRT."""
    report = reports["real"]
    trackers = [t for t in SINGLE_TRACKERS if any(t in s.single for s in report.sequences)]
    header = ["sequence", "split", *(SINGLE_TRACKERS[t] for t in trackers), "default ÷ CSRT"]
    means = {
        (r.split, r.tracker): r
        for r in report.splits.means.get("single", {}).get("success_auc", [])
    }
    rows: list[list[str]] = []
    sequences = [s for s in _ordered(report.sequences, SEQUENCE_LABELS) if s.single]
    for split in report.splits.order:
        in_split = [s for s in sequences if s.split == split]
        for seq in in_split:
            values = [
                seq.single[t].scores.success_auc if t in seq.single else None for t in trackers
            ]
            cells = _bold_best([_f(v) for v in values], values)
            default, csrt = seq.single.get("psotrack:default"), seq.single.get("csrt")
            ratio = (
                _f(default.scores.success_auc / csrt.scores.success_auc, 2)
                if default and csrt and csrt.scores.success_auc > 0
                else ""
            )
            rows.append([SEQUENCE_LABELS.get(seq.name, seq.name), split, *cells, ratio])
        if len(in_split) > 1:
            values = [means[split, t].mean if (split, t) in means else None for t in trackers]
            cells = _bold_best([_f(v) for v in values], values)
            ratio_mean = means.get((split, "psotrack:default"))
            ratio = (
                _f(ratio_mean.reference_ratio, 2)
                if ratio_mean and ratio_mean.reference_ratio is not None
                else ""
            )
            rows.append([f"**{split} mean**", "", *cells, ratio])
    return markdown_table(header, rows)


def multi_target_table(reports: Reports) -> list[str]:
    """TUD-Stadtmitte without a start box: the chosen trackers by MOTA, then the published
    reference."""
    seq = next(s for s in reports["real"].sequences if s.name == MULTI_SEQUENCE)
    results = sorted(
        ((t, seq.multi[t]) for t in MULTI_TRACKERS if t in seq.multi),
        key=lambda kv: -kv[1].scores.mota,
    )
    best_mota = max(r.scores.mota for _, r in results)
    best_idf1 = max(r.scores.idf1 for _, r in results)
    rows = []
    for tracker, r in results:
        m = r.scores
        mota, idf1 = _f(m.mota), _f(m.idf1)
        rows.append(
            [
                MULTI_TRACKERS[tracker],
                f"**{mota}**" if m.mota == best_mota else mota,
                f"**{idf1}**" if m.idf1 == best_idf1 else idf1,
                str(m.id_switches),
                str(m.false_positives),
                str(m.misses),
                f"{r.ms_per_frame:.0f}",
            ]
        )
    rows.append(list(PUBLISHED_MULTI))
    return markdown_table(["tracker", "MOTA", "IDF1", "IDSW", "FP", "FN", "ms/frame"], rows)


def motion_table(reports: Reports) -> list[str]:
    """F of each mask detector in the temporal ROI of each CDnet sequence."""
    report = reports["real"]
    rows = []
    for seq in _ordered([s for s in report.sequences if s.motion], MOTION_SEQUENCES):
        values = [
            seq.motion[t].scores.f_measure if t in seq.motion else None for t in MOTION_TRACKERS
        ]
        label = f"{MOTION_SEQUENCES.get(seq.name, seq.name)} ({seq.split})"
        rows.append([label, *_bold_best([_f(v) for v in values], values)])
    return markdown_table(["sequence", *MOTION_TRACKERS.values()], rows)


def sample_multi_table(reports: Reports) -> list[str]:
    """psotrack:default with motion births on the generated samples."""
    by_name = {s.name: s for s in reports["real"].sequences}
    rows = []
    for name in SAMPLE_MULTI:
        result = by_name[name].multi.get("psotrack:default") if name in by_name else None
        if result is not None:
            m = result.scores
            rows.append([name, _f(m.mota), _f(m.idf1), str(m.id_switches)])
    return markdown_table(["sample", "MOTA", "IDF1", "IDSW"], rows)


def generated_table(reports: Reports) -> list[str]:
    """Generated settings, seeds side by side: single-target AUC and lock of psotrack:default
    and CSRT, multi-mover IDF1 of psotrack.
    Bold: a held-out setting that meets its goal on every seed (lock, IDF1)."""
    peers = {s.name: s for s in reports["generated"].sequences}
    settings: dict[str, list[SequenceReport]] = {}
    for seq in reports["generated"].sequences:  # named SETTING_sSEED
        settings.setdefault(seq.name.rpartition("_s")[0], []).append(seq)
    order = [s for s in GENERATED_VARIES if s in settings]
    order += sorted(s for s in settings if s not in GENERATED_VARIES)
    rows = []
    for setting in order:
        seeds = sorted(settings[setting], key=lambda s: s.name)
        split = seeds[0].split
        single = all(s.single for s in seeds)

        def per_seed(
            values: list[float | None], goal: float | None = None, split: str = split
        ) -> str:
            if any(v is None for v in values):
                return ""
            text = " / ".join(_f(v, 2) for v in values)
            met = goal is not None and split == "held_out" and all(v >= goal for v in values)  # type: ignore[operator]
            return f"**{text}**" if met else text

        def result(seq: SequenceReport | None, tracker: str) -> SingleResult | None:
            return None if seq is None else seq.single.get(tracker)

        own = [result(s, "psotrack:default") for s in seeds]
        csrt = [result(peers.get(s.name), "csrt") for s in seeds]
        cells = ["", "", "", "", ""]
        if single:
            cells = [
                per_seed([r.scores.success_auc if r else None for r in own]),
                per_seed([r.scores.lock_rate if r else None for r in own], LOCK_GOAL),
                per_seed([r.scores.success_auc if r else None for r in csrt]),
                per_seed([r.scores.lock_rate if r else None for r in csrt]),
                "",
            ]
        else:
            idf1 = [
                s.multi["psotrack:default"].scores.idf1 if "psotrack:default" in s.multi else None
                for s in seeds
            ]
            cells[4] = per_seed(idf1, IDF1_GOAL)
        rows.append([setting, split, GENERATED_VARIES.get(setting, ""), *cells])
    # Each split's mean single-target AUC over its settings and seeds.
    own_means = _split_means(reports["generated"], "psotrack:default")
    csrt_means = _split_means(reports["generated"], "csrt")
    for split in [s for s in reports["generated"].splits.order if s in own_means]:
        last = max(i for i, row in enumerate(rows) if row[1] == split)
        mean_row = [f"**{split} mean**", "", "", _f(own_means[split]), ""]
        mean_row += [_f(csrt_means.get(split)), "", ""]
        rows.insert(last + 1, mean_row)
    header = ["setting", "split", "what it varies", "psotrack:default AUC", "lock"]
    header += ["CSRT AUC", "CSRT lock", "IDF1"]
    return markdown_table(header, rows)


def _split_means(report: EvaluationReport, tracker: str) -> dict[str, float]:
    """split -> `tracker`'s mean success AUC over the split's sequences."""
    rows = report.splits.means.get("single", {}).get("success_auc", [])
    return {r.split: r.mean for r in rows if r.tracker == tracker}


def _demoted(markdown: str) -> list[str]:
    """A whole report.md one heading level down, without its title, inside another page."""
    lines = markdown.splitlines()[1:]  # "# psotrack evaluation"
    return [("#" + line) if line.startswith("#") else line for line in lines]


def real_report(reports: Reports) -> list[str]:
    """report.md of the real-data run."""
    return _demoted(render_markdown(reports["real"]))


def generated_report(reports: Reports) -> list[str]:
    """report.md of the generated clips' run with every peer; its plots are not kept."""
    return _demoted(render_markdown(dataclasses.replace(reports["generated"], plots=[])))


TABLES: dict[str, Callable[[Reports], list[str]]] = {
    "single-target": single_target_table,
    "multi-target": multi_target_table,
    "motion": motion_table,
    "sample-multi": sample_multi_table,
    "generated": generated_table,
    "real-report": real_report,
    "generated-report": generated_report,
}


# ---------------------------------------------------------------------------------------------
# Rewriting


def load_reports(root: Path = ROOT) -> Reports:
    return Reports({name: read_report(root / path) for name, path in REPORTS.items()})


def rewrite(text: str, reports: Reports, *, where: str = "text") -> tuple[str, list[str]]:
    """`text` with every marked table regenerated, and the names of those that changed.

    ValueError for a marker naming no known table.
    """
    changed: list[str] = []

    def fill(match: re.Match[str]) -> str:
        name = match["name"]
        if name not in TABLES:
            raise ValueError(f"{where}: unknown table {name!r}; known: {', '.join(TABLES)}")
        body = "\n".join(TABLES[name](reports)).strip("\n") + "\n"
        if body != match["body"]:
            changed.append(name)
        return match.group(1) + body + match.group(4)

    return BLOCK.sub(fill, text), changed


def stale_tables(root: Path = ROOT, reports: Reports | None = None) -> list[str]:
    """`document: table` for each table that differs from what its report gives."""
    reports = reports or load_reports(root)
    stale = []
    for document in DOCUMENTS:
        _, changed = rewrite((root / document).read_text(encoding="utf-8"), reports, where=document)
        stale += [f"{document}: {name}" for name in changed]
    return stale


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--check", action="store_true", help="change nothing; exit 1 if any table is stale"
    )
    args = parser.parse_args(argv)
    reports = load_reports()
    if args.check:
        stale = stale_tables(ROOT, reports)
        for entry in stale:
            print(f"stale: {entry}", file=sys.stderr)
        return 1 if stale else 0
    for document in DOCUMENTS:
        path = ROOT / document
        text, changed = rewrite(path.read_text(encoding="utf-8"), reports, where=document)
        if changed:
            path.write_text(text, encoding="utf-8")
        print(f"{document}: {', '.join(changed) if changed else 'up to date'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
