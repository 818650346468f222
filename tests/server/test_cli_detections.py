"""`psotrack track VIDEO --detections det.txt`: the file is read, its boxes reach the tracker,
and a bad file or a file given with --init exits 2 naming the file and line."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from support import detection_lines, mover_clip

from core.boxes import iou_xywh

FRAMES = 12


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "server.cli", *args], capture_output=True, text=True
    )


@pytest.fixture(scope="module")
def clip(tmp_path_factory) -> tuple[Path, Path]:
    """A generated clip and a det.txt holding its mover's true boxes (frames from 1)."""
    folder = tmp_path_factory.mktemp("clip")
    video, scene = mover_clip(folder, frames=FRAMES, seed=0, name="clip.mp4")
    det = folder / "det.txt"
    det.write_text("\n".join(detection_lines(scene)) + "\n")
    return video, det


def test_track_with_a_detections_file_runs_and_says_how_many_boxes(clip, tmp_path) -> None:
    video, det = clip
    out = tmp_path / "r.json"
    result = _cli(
        "track",
        str(video),
        "--detections",
        str(det),
        "--json",
        str(out),
        "--quiet",
        "--set",
        "particles=10",
        "--set",
        "iterations=3",
        "--set",
        "births=detector",
    )
    assert result.returncode == 0, result.stderr
    boxes = len(det.read_text().splitlines())
    assert f"{FRAMES} frames" in result.stdout and f"{boxes} boxes from {det}" in result.stdout
    doc = json.loads(out.read_text())
    assert doc["complete"] and doc["frames_done"] == FRAMES
    # The file's boxes are the mover's true boxes: a track is born from them after birth_frames
    # (3) detector runs and follows the mover from then on.
    truth = {
        int(line.split(",")[0]) - 1: [float(v) for v in line.split(",")[2:6]]
        for line in det.read_text().splitlines()
    }
    tracked = {
        f["frame"]: [t for t in f["tracks"] if t["state"] == "tracked"] for f in doc["frames"]
    }
    assert all(not tracked[i] for i in range(2))
    for index in range(3, FRAMES):
        assert len(tracked[index]) == 1, index
        assert iou_xywh(np.array(tracked[index][0]["box"]), np.array(truth[index])) >= 0.5, index


def test_detections_without_detector_births_are_refused(clip) -> None:
    video, det = clip
    result = _cli("track", str(video), "--detections", str(det), "--quiet")
    assert result.returncode == 2
    assert "births=detector" in result.stderr and str(det) in result.stderr


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (
            "1,-1,10,10,5,5,0.9\n2,-1,10,10,5\n",
            "bad.txt, line 2: expected 6, 7 or 10 comma-separated values",
        ),
        (
            "1,-1,10,10,5,5,0.9\n\n\n3,-1,10,10,-5,5,0.9\n",
            "bad.txt, line 4: box width and height must be > 0",
        ),
        ("0,-1,10,10,5,5,0.9\n", "bad.txt, line 1: frame must be a whole number >= 1"),
        (
            f"{FRAMES + 5},-1,10,10,5,5,0.9\n",
            f"has boxes on frame {FRAMES + 5} but clip.mp4 has {FRAMES} frames",
        ),
    ],
)
def test_a_bad_detections_file_exits_2_naming_the_file_and_line(
    clip, tmp_path, content, message
) -> None:
    video, _ = clip
    bad = tmp_path / "bad.txt"
    bad.write_text(content)
    result = _cli("track", str(video), "--detections", str(bad), "--quiet")
    assert result.returncode == 2
    assert str(bad) in result.stderr and message in result.stderr
    assert "Traceback" not in result.stderr


def test_a_missing_detections_file_exits_2(clip, tmp_path) -> None:
    video, _ = clip
    result = _cli("track", str(video), "--detections", str(tmp_path / "none.txt"), "--quiet")
    assert result.returncode == 2
    assert "none.txt" in result.stderr and "cannot read it" in result.stderr


def test_detections_with_init_are_refused(clip) -> None:
    video, det = clip
    result = _cli("track", str(video), "--detections", str(det), "--init", "10,10,20,20", "--quiet")
    assert result.returncode == 2
    assert "--init" in result.stderr and "--detections" in result.stderr
