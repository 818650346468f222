"""The one testing helper module, for the tests and the benchmarks: paths (the repository, the
shared real data, Chromium), free ports, a real `psotrack serve` subprocess, waiting, generated
clips, a percentile, and checks of results and errors.

pyproject.toml puts this folder on the tests' sys.path (pytest's `pythonpath`); the benchmarks
insert it themselves. Both import these as `from support import ...`.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import IO, Any

import httpx
import numpy as np
import pytest

from core.synth import Scene, render_scene, three_movers_scene, tiny_scene, write_video
from core.target_model import ModelSettings
from server.settings import Settings

REPO = Path(__file__).resolve().parents[1]
# The shared real data (README "Data"): $PSOTRACK_DATA, else ../shared/data beside the project
# root. Tests that read it are marked `real_data("<sequence folder>")`; conftest.py skips them,
# naming the folder, when it is absent.
DATA_ENV = "PSOTRACK_DATA"
SHARED_DATA = Path(os.environ.get(DATA_ENV) or REPO.parent / "shared" / "data")
SHOTS = REPO / "artifacts" / "screenshots"  # screenshots of the browser tests (gitignored)
CHROMIUM = Path("/usr/bin/chromium")  # Debian's; Playwright cannot download browsers here
# Without the background-networking flags Chromium tries to reach Google's hosts at start.
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
# The marks of a module of browser tests (`pytestmark = BROWSER_MARKS`): skipped, naming it,
# where Debian's chromium is missing.
BROWSER_MARKS = [
    pytest.mark.browser,
    pytest.mark.skipif(
        not CHROMIUM.is_file(),
        reason=f"{CHROMIUM} is missing: the browser tests need Debian's chromium",
    ),
]
TERMINAL_STATUSES = ("done", "failed", "cancelled")


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def serve(
    data_dir: Path,
    port: int,
    *extra: str,
    viewer_port: bool = True,
    viewer: bool = False,
    env: dict[str, str] | None = None,
    stdout: int | IO[Any] | None = subprocess.PIPE,
    stderr: int | IO[Any] | None = subprocess.PIPE,
    repo: Path = REPO,
) -> subprocess.Popen:
    """Start `psotrack serve --port port [--viewer-port <free>] --data-dir data_dir --no-viewer
    *extra`.

    The process runs from `repo` (this checkout unless given: a benchmark may measure another)
    with PSOTRACK_TOKEN empty unless `env` sets it (`env` is added to os.environ). `viewer_port`
    passes a free --viewer-port, `viewer` starts the viser viewer on it; stdout and stderr go
    where given (text)."""
    viewer = ["--viewer-port", str(free_port())] if viewer_port else []
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "server.cli",
            "serve",
            "--port",
            str(port),
            *viewer,
            "--data-dir",
            str(data_dir),
            *([] if viewer else ["--no-viewer"]),
            *extra,
        ],
        cwd=repo,
        env={**os.environ, "PYTHONPATH": str(repo), "PSOTRACK_TOKEN": "", **(env or {})},
        stdout=stdout,
        stderr=stderr,
        text=True,
    )


def wait_ready(
    process: subprocess.Popen,
    base: str,
    timeout_s: float = 30.0,
    *,
    interval_s: float = 0.1,
    log: Path | None = None,
) -> None:
    """Poll base/api/health until it answers 200; fail if the process exits first (showing its
    stderr, or the `log` file its output goes to) or after timeout_s."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if process.poll() is not None:
            if log is not None:
                output = log.read_text()
            else:
                output = process.stderr.read() if process.stderr is not None else ""
            raise AssertionError(f"psotrack serve exited {process.returncode}: {output}")
        try:
            if httpx.get(base + "/api/health", timeout=1).status_code == 200:
                return
        except httpx.TransportError:
            pass
        time.sleep(interval_s)
    raise AssertionError(f"psotrack serve did not answer /api/health within {timeout_s} s")


def stop(
    process: subprocess.Popen, timeout_s: float = 20.0, *, check: bool = True
) -> tuple[int, str | None]:
    """SIGINT the server and wait for it: (exit code, its stderr if piped). A server still running
    after timeout_s is killed, and then with `check` that is an AssertionError."""
    process.send_signal(signal.SIGINT)
    try:
        _, err = process.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        process.kill()
        _, err = process.communicate()
        if check:
            raise AssertionError(f"no clean exit within {timeout_s} s: {err}") from None
    return process.returncode, err


@contextlib.contextmanager
def serving(
    data_dir: Path,
    *extra: str,
    ready_s: float = 30.0,
    stop_s: float = 15.0,
    env: dict[str, str] | None = None,
    on_start: Callable[[subprocess.Popen], None] | None = None,
    viewer: bool = False,
) -> Iterator[str]:
    """A `psotrack serve` on a free port with its output in data_dir/serve.log: yields its base
    address, and stops it (SIGINT, killed after stop_s) afterwards. `env` is added to its
    environment; `on_start` is called with the process once it answers; `viewer` starts the
    viser viewer (on a free port, named by GET /api/viewer)."""
    port = free_port()
    log_path = data_dir / "serve.log"
    log = log_path.open("w")
    process = serve(
        data_dir, port, *extra, viewer=viewer, env=env, stdout=log, stderr=subprocess.STDOUT
    )
    base = f"http://127.0.0.1:{port}"
    try:
        wait_ready(process, base, ready_s, log=log_path)
        if on_start is not None:
            on_start(process)
        yield base
    finally:
        stop(process, stop_s, check=False)
        log.close()


def wait_until(
    predicate: Callable[[], Any],
    what: str = "condition",
    timeout_s: float = 10.0,
    *,
    interval_s: float = 0.02,
) -> Any:
    """The first truthy value of predicate(), polled every interval_s; fail after timeout_s."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(interval_s)
    raise AssertionError(f"timed out waiting for {what}")


def wait_job(
    client: Any,
    job_id: str,
    timeout_s: float = 30.0,
    *,
    statuses: tuple[str, ...] = TERMINAL_STATUSES,
    interval_s: float = 0.05,
) -> dict:
    """Poll GET /api/jobs/{job_id} on `client` (httpx.Client or TestClient) until its status is
    one of `statuses`; returns the job. Fails after timeout_s."""
    deadline = time.monotonic() + timeout_s
    job: dict = {}
    while time.monotonic() < deadline:
        job = client.get(f"/api/jobs/{job_id}").json()
        if job["status"] in statuses:
            return job
        time.sleep(interval_s)
    raise AssertionError(f"job {job_id} still {job.get('status')} after {timeout_s} s: {job}")


def make_settings(
    tmp_path: Path, samples_dir: Path, *, workers: int = 2, **changes: Any
) -> Settings:
    """In-process server settings in tmp_path (data/, no static UI) on samples_dir's "mover" sample,
    without demo job or viewer; `changes` override any of them."""
    base: dict[str, Any] = dict(
        data_dir=tmp_path / "data",
        samples_dir=samples_dir,
        static_dir=tmp_path / "no_static",
        demo=False,
        viewer=False,
        workers=workers,
        default_sample="mover",
    )
    base.update(changes)
    return Settings(**base)


def mover_clip(
    folder: Path,
    width: int = 160,
    height: int = 120,
    frames: int = 30,
    *,
    seed: int = 5,
    fps: float = 25.0,
    name: str = "mover.mp4",
) -> tuple[Path, Scene]:
    """One mover over a textured background (core.synth.tiny_scene) rendered with `seed`, written
    as folder/name: the path and the scene (its frames and the exact boxes, `scene.gt`)."""
    scene = render_scene(tiny_scene(width, height, frames), seed=seed)
    return write_video(folder / name, scene.frames, fps), scene


def movers_clip(
    folder: Path,
    width: int = 320,
    height: int = 240,
    frames: int = 240,
    *,
    seed: int = 5,
    fps: float = 25.0,
    name: str = "movers.mp4",
) -> tuple[Path, Scene]:
    """Three movers that cross (core.synth.three_movers_scene), as `mover_clip`; at 320x240 and
    240 frames about a second of tracking."""
    scene = render_scene(three_movers_scene(width, height, frames), seed=seed)
    return write_video(folder / name, scene.frames, fps), scene


def detection_lines(scene: Scene) -> list[str]:
    """The scene's true boxes as MOTChallenge det.txt lines (frame from 1, id -1, confidence
    0.9): a detector that is never wrong."""
    return [
        f"{int(t) + 1},-1,{x:.1f},{y:.1f},{w:.1f},{h:.1f},0.9,-1,-1,-1"
        for t, _mover, x, y, w, h, _vis in scene.gt
    ]


def sample_folder(root: Path, videos: Mapping[str, Path]) -> Path:
    """`root` as a samples folder the server reads (root/<name>/video.mp4, copied from each of
    `videos`)."""
    for name, video in videos.items():
        (root / name).mkdir(parents=True, exist_ok=True)
        shutil.copy(video, root / name / "video.mp4")
    return root


def percentile(values: Sequence[float], pct: float) -> float:
    """The `pct`-th percentile (pct in percent, 0-100) of `values`, as the nearest of them
    (nearest rank: the value at index round(pct/100 * (n - 1)) of the sorted values); NaN for
    no values."""
    if not 0 <= pct <= 100:
        raise ValueError(f"pct must be in [0, 100] (percent), got {pct}")
    if len(values) == 0:
        return float("nan")
    return float(np.percentile(values, pct, method="nearest"))


def results_equal(a: Mapping[str, Any], b: Mapping[str, Any]) -> bool:
    """Two results documents are the same run: equal but for their timing."""
    return {k: v for k, v in a.items() if k != "timing"} == {
        k: v for k, v in b.items() if k != "timing"
    }


def iou(a, b) -> float:
    """Intersection over union of two (x, y, w, h) boxes."""
    ax, ay, aw, ah = a
    bx, by, bw, bh = b
    ix = max(0.0, min(ax + aw, bx + bw) - max(ax, bx))
    iy = max(0.0, min(ay + ah, by + bh) - max(ay, by))
    inter = ix * iy
    return inter / (aw * ah + bw * bh - inter)


def assert_error(response, status: int, *words: str) -> str:
    """The response has `status` and a {"detail": str} body naming every word; returns the
    detail."""
    assert response.status_code == status, response.text
    body = response.json()
    assert set(body) == {"detail"} and isinstance(body["detail"], str), body
    for word in words:
        assert word in body["detail"], (word, body["detail"])
    return body["detail"]


# A small discriminative model (4 colour bins a channel, 2x2 gradient cells, a 16 px template)
# for the core's model and scale-fit tests.
SMALL_MODEL = ModelSettings(
    rgb_bins=4,
    likelihood_surround=2.0,
    surround_pct=50.0,
    surround_weight=0.5,
    gradient_bins=9,
    gradient_cells=2,
    gradient_weight=1.0,
    template_px=16,
    template_weight=0.5,
)
