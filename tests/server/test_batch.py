"""`psotrack batch`: one job per clip, results JSON per clip, resumable, a summary table;
on the local executor and on Dask (skipped without the `dask` extra)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from support import mover_clip, results_equal

from core import make_params, open_frames, track_frames
from server.batch_cmd import find_clips
from server.cli import main


@pytest.fixture(scope="module")
def clips(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("clips")
    for seed in range(3):
        mover_clip(root, seed=seed, name=f"clip{seed}.mp4")
    (root / "notes.txt").write_text("not a clip")
    return root


@pytest.mark.parametrize("engine", ["local", "dask"])
def test_batch_writes_one_result_per_clip_and_skips_them_next_time(
    engine: str, clips: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    if engine == "dask":
        pytest.importorskip("distributed")
    out = tmp_path / "out"
    args = [
        "batch",
        str(clips),
        "--out",
        str(out),
        "--engine",
        engine,
        "--set",
        "seed=3",
        "--quiet",
    ]
    assert main(args) == 0
    table = capsys.readouterr().out
    assert table.splitlines()[0].split() == ["clip", "frames", "tracks", "fps", "status"]
    assert sorted(p.name for p in out.iterdir()) == ["clip0.json", "clip1.json", "clip2.json"]
    for seed in range(3):
        doc = json.loads((out / f"clip{seed}.json").read_text())
        assert doc["complete"] is True and doc["video"]["name"] == f"clip{seed}.mp4"
        reference = track_frames(open_frames(clips / f"clip{seed}.mp4"), make_params({"seed": 3}))
        assert results_equal(doc, reference)
        assert f"clip{seed} " in table and "done" in table
    stamps = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}

    (out / "clip1.json").write_text(
        json.dumps({"complete": False})
    )  # an interrupted clip is redone
    del stamps["clip1.json"]
    assert main(args) == 0
    again = capsys.readouterr().out
    assert again.count("skipped") >= 2 and "2 skipped" in again and "1 done" in again
    assert {name: (out / name).stat().st_mtime_ns for name in stamps} == stamps
    assert json.loads((out / "clip1.json").read_text())["complete"] is True


def test_batch_takes_a_glob_and_reports_a_failing_clip(
    clips: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    broken = tmp_path / "in"
    broken.mkdir()
    (broken / "bad.mp4").write_bytes(b"\x00" * 4096)
    (broken / "good.mp4").write_bytes((clips / "clip0.mp4").read_bytes())
    out = tmp_path / "out"
    assert main(["batch", str(broken / "*.mp4"), "--out", str(out), "--quiet"]) == 1
    table = capsys.readouterr().out
    bad = next(line for line in table.splitlines() if line.startswith("bad"))
    assert "failed" in bad
    assert (out / "good.json").exists() and not (out / "bad.json").exists()


def test_batch_usage_errors_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["batch", str(tmp_path), "--quiet"]) == 2
    assert "no video files" in capsys.readouterr().err
    assert main(["batch", str(tmp_path), "--set", "particles=0"]) == 2
    assert "particles" in capsys.readouterr().err
    assert main(["batch", str(tmp_path), "--engine", "http://x"]) == 2
    assert "engine" in capsys.readouterr().err


def test_clip_names_keep_subfolders_apart(tmp_path: Path) -> None:
    for sub in ("a", "b"):
        (tmp_path / sub).mkdir()
        (tmp_path / sub / "video.mp4").write_bytes(b"")
    assert [c.name for c in find_clips(str(tmp_path))] == ["a__video", "b__video"]
