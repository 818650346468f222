"""The viewer in real headless Chromium (Playwright): the frame renders with the chosen
window's colour on the ground-truth box, the controls are in the page, and moving a
slider in the page retunes the job. Runs on a paused job (a still scene)."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any
from urllib.parse import urlparse

import numpy as np
import pytest
from support import CHROMIUM, CHROMIUM_ARGS, SHOTS, make_settings

from core import make_params
from core.synth import render_scene, tiny_scene, write_video
from server.jobs import JobRunner
from server.library import Library
from server.store import Store
from server.viewer import Viewer
from server.viewer import scene as scene_mod

W, H, FRAMES, FPS = 320, 240, 40, 25.0
PAUSE_AT = 6  # the mover is still in the left half of the frame, clear of the GUI panel

try:
    import playwright.sync_api  # noqa: F401

    HAVE_PLAYWRIGHT = True
except ImportError:
    HAVE_PLAYWRIGHT = False

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not CHROMIUM.exists(), reason=f"{CHROMIUM} is missing"),
    pytest.mark.skipif(
        not HAVE_PLAYWRIGHT, reason="playwright is not installed (pip install -e .[test])"
    ),
]


def wait_until(predicate: Any, timeout_s: float = 15.0, what: str = "condition") -> Any:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value is not None and value is not False and not (isinstance(value, list) and not value):
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


@pytest.fixture(scope="module")
def scene() -> Any:
    return render_scene(tiny_scene(W, H, FRAMES), seed=5)


@pytest.fixture
def paused(tmp_path: Path, scene: Any) -> Iterator[tuple[Viewer, JobRunner, str, list]]:
    samples = tmp_path / "samples"
    (samples / "mover").mkdir(parents=True)
    write_video(samples / "mover" / "video.mp4", scene.frames, FPS)
    settings = make_settings(
        tmp_path, samples, viewer=True, viewer_port=0, default_sample="three_movers"
    )
    settings.data_dir.mkdir(parents=True)
    store = Store(settings.db_path, settings.results_dir)
    library = Library(settings, store)
    runner = JobRunner(settings, store, library)
    runner.start()
    viewer = Viewer(runner, library, port=0).start()
    x, y, w, h = scene.gt_at(0)[0, 2:6]
    job = runner.submit(
        library.sample("mover"), make_params({}), init_xywh=(x, y, w, h), pace_fps=10.0
    )
    seen: list = []
    wait_until(lambda: runner.get(job.job_id).status == "running" or None, what="job running")
    runner.subscribe(job.job_id, lambda update, frame: seen.append(update))
    wait_until(lambda: seen and seen[-1].index >= PAUSE_AT - 1, what="frames")
    runner.pause(job.job_id)
    wait_until(lambda: viewer.last_pushed is seen[-1] or None, what="the held frame shown")
    try:
        yield viewer, runner, job.job_id, seen
    finally:
        viewer.stop()
        runner.shutdown(timeout_s=5)
        store.close()


def green_mask(shot: np.ndarray) -> np.ndarray:
    """Pixels of the chosen box's colour as rendered. viser tone-maps line colours (the
    image plane is not), so (0, 255, 70) shows as about (147, 228, 118): match its hue,
    not its value. The clip's background and mover are never this green."""
    r, g, b = (shot[..., k].astype(int) for k in range(3))
    return (g >= 190) & (g - r >= 50) & (g - b >= 70)


def edge_coverage(mask: np.ndarray, rect: tuple[float, float, float, float], tol: float) -> float:
    """The smallest share, over the four edges of `rect` (screen x0, y0, x1, y1), of
    positions along the edge that have a mask pixel within `tol` px across it."""
    x0, y0, x1, y1 = (int(round(v)) for v in rect)
    t = int(np.ceil(tol))
    h, w = mask.shape
    shares = []
    for horizontal, fixed, lo, hi in (
        (True, y0, x0, x1),
        (True, y1, x0, x1),
        (False, x0, y0, y1),
        (False, x1, y0, y1),
    ):
        band = (
            mask[max(fixed - t, 0) : min(fixed + t + 1, h), lo + t : hi - t]
            if horizontal
            else mask[lo + t : hi - t, max(fixed - t, 0) : min(fixed + t + 1, w)].T
        )
        shares.append(float(band.any(axis=0).mean()) if band.size else 0.0)
    return min(shares)


def image_rect(shot: np.ndarray, background: np.ndarray) -> tuple[float, float, float]:
    """Screen (left, top, pixels per frame pixel) of the frame, found from its height
    (the flat view fits the height) and its left edge on the middle row."""
    differs = np.abs(shot[..., :3].astype(int) - background).max(axis=-1) > 12
    rows = np.flatnonzero(differs[:, : shot.shape[1] // 4].any(axis=1))
    top, bottom = rows.min(), rows.max() + 1
    middle = (top + bottom) // 2
    left = np.flatnonzero(differs[middle])[0]
    return float(left), float(top), (bottom - top) / H


def test_viewer_renders_the_chosen_box_and_its_slider_retunes_the_job(
    paused: tuple, scene: Any
) -> None:
    from playwright.sync_api import sync_playwright

    viewer, runner, job_id, seen = paused
    held = seen[-1]
    (track,) = held.tracks
    SHOTS.mkdir(parents=True, exist_ok=True)
    assert scene_mod.track_colour(track.track_id) == (0, 255, 70)  # what green_mask finds
    requests: list[str] = []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 720})
            page.on("request", lambda request: requests.append(request.url))
            page.goto(viewer.url)

            def screenshot() -> np.ndarray:
                import cv2

                png = page.screenshot()
                return cv2.cvtColor(
                    cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB
                )

            def rendered() -> np.ndarray | None:
                page.evaluate(
                    "document.querySelectorAll('.mantine-Notification-closeButton')"
                    ".forEach(b => b.click())"
                )
                shot = screenshot()
                # The texture decodes asynchronously: wait for the box and the frame behind it.
                frame_shown = (
                    np.abs(
                        shot[shot.shape[0] // 2, shot.shape[1] // 3].astype(int)
                        - shot[shot.shape[0] // 2, 2]
                    ).max()
                    > 12
                )
                return shot if frame_shown and green_mask(shot).sum() > 200 else None

            wait_until(rendered, 30.0, "the frame with the chosen box rendered")
            time.sleep(0.5)
            shot = screenshot()
            page.screenshot(path=str(SHOTS / "viewer_browser.png"))

            # The chosen window's colour lies along the four edges of the track's box, and so
            # of the ground-truth box (the tracker is within a few px of it on this clip).
            left, top, scale = image_rect(shot, shot[shot.shape[0] // 2, 2].astype(int))
            mask = green_mask(shot)

            def to_screen(box: Any) -> tuple[float, float, float, float]:
                x, y, w, h = box
                return (
                    left + x * scale,
                    top + y * scale,
                    left + (x + w) * scale,
                    top + (y + h) * scale,
                )

            drawn = edge_coverage(mask, to_screen(track.box_xywh), 1.0 * scale + 4)
            assert drawn > 0.8, drawn
            on_truth = edge_coverage(
                mask, to_screen(scene.gt_at(held.index)[0, 2:6]), 4.0 * scale + 4
            )
            assert on_truth > 0.8, on_truth
            gx, gy, gw, gh = scene.gt_at(held.index)[0, 2:6]
            elsewhere = edge_coverage(
                mask, to_screen((gx + 2 * gw, gy + 2 * gh, gw, gh)), 4.0 * scale + 4
            )
            assert elsewhere < 0.3, elsewhere  # the check can fail
            assert mask.sum() < 0.02 * mask.size  # an outline, not a fill

            # The controls are in the page.
            text = page.evaluate("document.body.innerText").replace("\u200b", "")
            for label in (
                "particles",
                "iterations",
                "shift_px",
                "scale_pct",
                "inertia",
                "cognitive",
                "social",
                "fitness_threshold",
                "Play",
                "Pause",
                "Step one frame",
                "Restart",
                "Stream fps",
                "Clip",
                "Running job",
                "Preset",
                "3-D swarm",
            ):
                assert label in text, label

            # Moving the shift_px slider with the keyboard (step 0.5) retunes the job.
            thumb = page.locator('[role="slider"][aria-valuemax="200"]')
            assert thumb.get_attribute("aria-valuenow") == "15"
            thumb.focus()
            for _ in range(10):
                page.keyboard.press("ArrowRight")
            wait_until(
                lambda: runner.get(job_id).params["shift_px"] == 20.0 or None,
                10.0,
                "shift_px posted",
            )
            runner.step(job_id)
            assert seen[-1].index == held.index + 1 and seen[-1].params.shift_px == 20.0
        finally:
            browser.close()
    outside = [
        u
        for u in requests
        if urlparse(u).scheme not in ("data", "blob")
        and urlparse(u).hostname not in ("127.0.0.1", "localhost")
    ]
    assert outside == []
