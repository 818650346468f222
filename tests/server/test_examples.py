"""Every script in examples/ runs, on short clips, and does what it says: its output checked
against the samples' ground truth, the server's own records, or the same run in-process."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import httpx
import numpy as np
import pytest
from support import REPO, iou, mover_clip, results_equal, serving

from core import ArraySource, make_params, open_frames, track_frames

EXAMPLES = REPO / "examples"


def run_example(name: str, *args: str, timeout_s: float = 120.0) -> str:
    """Run examples/<name> as a user would (from the checkout); its stdout, failing on exit != 0."""
    done = subprocess.run(
        [sys.executable, str(EXAMPLES / name), *args],
        capture_output=True,
        text=True,
        timeout=timeout_s,
        env={**os.environ, "PYTHONPATH": str(REPO)},
    )
    assert done.returncode == 0, done.stdout + done.stderr
    return done.stdout


def gt_rows(sample: str) -> np.ndarray:
    """samples/<sample>/gt/gt.txt: (frame from 1, id, x, y, w, h, ...) rows."""
    return np.loadtxt(REPO / "samples" / sample / "gt" / "gt.txt", delimiter=",")


def test_every_example_has_a_test() -> None:
    names = sorted(p.name for p in EXAMPLES.glob("[0-9][0-9]_*.py"))
    assert names == [
        "00_track_a_clip.py",
        "01_multi_target.py",
        "02_rest_client.py",
        "03_retune_live.py",
        "04_batch_on_dask.py",
    ]


def test_00_tracks_the_occlusion_sample_on_its_ground_truth(tmp_path: Path) -> None:
    out = run_example("00_track_a_clip.py", "--frames", "20", "--json", str(tmp_path / "r.json"))
    assert "20 frames tracked from box 32,220,64,40" in out
    doc = json.loads((tmp_path / "r.json").read_text())
    truth = {int(r[0]) - 1: r[2:6] for r in gt_rows("occlusion") if r[1] == 1}
    boxes = [(f["frame"], f["tracks"][0]) for f in doc["frames"]]
    assert [frame for frame, _ in boxes] == list(range(20))
    assert all(t["state"] == "tracked" and iou(t["box"], truth[frame]) > 0.6 for frame, t in boxes)


def test_01_finds_the_movers_of_three_movers() -> None:
    out = run_example("01_multi_target.py", "--frames", "45")
    assert out.startswith(f"{REPO / 'samples' / 'three_movers' / 'video.mp4'}: 45 frames")
    last = [json.loads(b) for b in re.findall(r"last box (\[[^\]]*\])", out)]
    truth = {int(r[1]): r[2:6] for r in gt_rows("three_movers") if r[0] == 45}  # frame 44
    # Movers 1 and 2 are in the open from the start (3 enters from the right edge at frame 20
    # and is only just whole).
    for mover in (1, 2):
        assert max(iou(box, truth[mover]) for box in last) > 0.6, (mover, out)


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    with serving(tmp_path_factory.mktemp("data"), "--no-demo") as base:
        yield base


def test_02_uploads_tracks_and_fetches_results(server: str, tmp_path: Path) -> None:
    clip, scene = mover_clip(tmp_path, 160, 120, 24, seed=5)
    x, y, w, h = scene.gt_at(0)[0, 2:6]
    out = run_example(
        "02_rest_client.py", server, "--video", str(clip), "--init", f"{x},{y},{w},{h}"
    )
    assert "done: 24 frames" in out
    # The server's own records: the upload, and a done job whose results follow the mover.
    video_id = re.search(r"as (\S+)", out).group(1)
    jobs = [j for j in httpx.get(f"{server}/api/jobs").json() if j["video_id"] == video_id]
    assert [j["status"] for j in jobs] == ["done"]
    results = httpx.get(f"{server}/api/jobs/{jobs[0]['job_id']}/results").json()
    for frame in results["frames"]:
        assert iou(frame["tracks"][0]["box"], scene.gt_at(frame["frame"])[0, 2:6]) > 0.5


def test_03_retunes_a_running_job(server: str) -> None:
    out = run_example(
        "03_retune_live.py", server, "--set", "particles=40", "--pace", "100", "--after", "5"
    )
    job_id = re.search(r"job (\w+) on the occlusion sample", out).group(1)
    results = httpx.get(f"{server}/api/jobs/{job_id}/results").json()
    first, change = results["param_changes"]
    assert first["frame"] == 0 and first["params"]["particles"] != 40
    assert change["params"] == {"particles": 40} and 5 <= change["frame"] < 150
    assert f"from frame {change['frame']}: {{'particles': 40}}" in out


def test_04_gives_the_in_process_documents_on_dask(tmp_path: Path) -> None:
    pytest.importorskip("distributed")
    run_example("04_batch_on_dask.py", "--frames", "10", "--workers", "1", "--out", str(tmp_path))
    for name in ("occlusion", "three_movers"):
        source = open_frames(REPO / "samples" / name / "video.mp4")
        frames = [frame for _, frame in zip(range(10), source, strict=False)]
        reference = track_frames(
            ArraySource(frames, fps=25.0, name="video.mp4"), make_params({"seed": 0})
        )
        doc = json.loads((tmp_path / f"{name}.json").read_text())
        assert results_equal(doc, reference)
