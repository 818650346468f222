"""`psotrack track --quiet` tracks as without it, draws no bar and does not import tqdm (its
start-up cost); without --quiet the bar is on stderr."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from support import mover_clip

FRAMES = 8

# Runs the command in this process, then says whether tqdm was imported.
_RUN = r"""
import sys
from server.cli import main
code = main(sys.argv[1:])
print("tqdm imported:", "tqdm" in sys.modules)
sys.exit(code)
"""


def _track(video: Path, out: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    args = ["track", str(video), "--json", str(out), "--set", "particles=8"]
    args += ["--set", "iterations=3", *extra]
    return subprocess.run([sys.executable, "-c", _RUN, *args], capture_output=True, text=True)


def test_quiet_tracks_the_same_without_a_bar_or_tqdm(tmp_path) -> None:
    video, _ = mover_clip(tmp_path, frames=FRAMES, seed=0, name="clip.mp4")
    quiet, loud = _track(video, tmp_path / "q.json", "--quiet"), _track(video, tmp_path / "l.json")
    assert quiet.returncode == 0 and loud.returncode == 0, quiet.stderr + loud.stderr
    assert "tqdm imported: False" in quiet.stdout and "tqdm imported: True" in loud.stdout
    assert "frame/s" in loud.stderr or "frame]" in loud.stderr, loud.stderr
    assert "frame/s" not in quiet.stderr and "frame]" not in quiet.stderr
    frames = [json.loads((tmp_path / name).read_text())["frames"] for name in ("q.json", "l.json")]
    assert len(frames[0]) == FRAMES and frames[0] == frames[1]
