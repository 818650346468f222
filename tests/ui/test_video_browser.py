"""Annotated MP4s in real headless Chromium (Debian's, its own FFmpeg).

`psotrack track clip.mp4 --video out.mp4` (a generated clip) plays in a <video> element;
the web UI offers "Download annotated MP4" beside the other downloads (disabled while the
job runs, progress while it renders) and plays the video inline instead of the frames.
"""

from __future__ import annotations

import functools
import subprocess
import sys
import threading
from collections.abc import Iterator
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import cv2
import httpx
import pytest
from support import BROWSER_MARKS, REPO, SHOTS, movers_clip, serving, wait_job

FRAMES, FPS = 150, 25.0  # the three_movers sample the server test tracks
# The CLI's clip: three movers, 2 s at 25 fps (a third of the sample's frames and pixels).
CLI_W, CLI_H, CLI_FRAMES = 320, 240, 50

pytestmark = BROWSER_MARKS

# Draws the <video>'s current frame to a canvas and returns [mean, max] of its RGB values.
_FRAME_STATS = """(video) => {
  const canvas = document.createElement('canvas');
  canvas.width = video.videoWidth; canvas.height = video.videoHeight;
  const ctx = canvas.getContext('2d');
  ctx.drawImage(video, 0, 0);
  const data = ctx.getImageData(0, 0, canvas.width, canvas.height).data;
  let sum = 0, max = 0;
  for (let i = 0; i < data.length; i += 4) {
    const v = data[i] + data[i + 1] + data[i + 2];
    sum += v; if (v > max) max = v;
  }
  return [sum / (3 * data.length / 4), max / 3];
}"""

_SEEK = """async ([video, t]) => {
  await new Promise((resolve) => { video.addEventListener('seeked', resolve, { once: true });
                                   video.currentTime = t; });
  return video.currentTime;
}"""


@pytest.fixture(scope="module")
def cli_video(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("cli")
    clip, _ = movers_clip(folder, CLI_W, CLI_H, CLI_FRAMES, fps=FPS, name="clip.mp4")
    out = folder / "out.mp4"
    result = subprocess.run(
        [sys.executable, "-m", "server.cli", "track", str(clip), "--video", str(out), "--quiet"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    return out


@pytest.fixture(scope="module")
def static_server(cli_video: Path) -> Iterator[str]:
    """The CLI's output folder over HTTP (a canvas may read a video of its own origin)."""
    (cli_video.parent / "play.html").write_text(
        '<!doctype html><video id="v" src="out.mp4" muted preload="auto"></video>'
    )
    handler = functools.partial(SimpleHTTPRequestHandler, directory=str(cli_video.parent))
    httpd = ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{httpd.server_address[1]}"
    finally:
        httpd.shutdown()
        httpd.server_close()


def test_cli_video_plays_in_a_video_element(browser, static_server: str) -> None:
    page = browser.new_page()
    try:
        page.goto(f"{static_server}/play.html")
        page.wait_for_function("document.getElementById('v').readyState >= 2", timeout=15_000)
        video = page.query_selector("#v")
        assert page.evaluate("(v) => v.canPlayType('video/mp4; codecs=\"avc1.640028\"')", video)
        duration = page.evaluate("(v) => v.duration", video)
        assert duration == pytest.approx(CLI_FRAMES / FPS, abs=0.05)
        assert page.evaluate("(v) => [v.videoWidth, v.videoHeight]", video) == [CLI_W, CLI_H]
        # It plays (this static server has no Range support, so no seeking here; the API's
        # video is seeked in the test below).
        page.evaluate("(v) => v.play()", video)
        page.wait_for_function("document.getElementById('v').currentTime > 0.5")
        mean, brightest = page.evaluate(_FRAME_STATS, video)
        assert mean > 40 and brightest > 200, f"a black frame: mean {mean}, max {brightest}"
    finally:
        page.close()


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    with serving(tmp_path_factory.mktemp("data"), "--no-demo") as base:
        yield base


def test_results_page_downloads_and_plays_the_annotated_mp4(
    browser, server: str, tmp_path: Path
) -> None:
    with httpx.Client(base_url=server, timeout=30) as client:
        answer = client.post("/api/jobs", json={"sample": "three_movers", "pace_fps": 50})
        assert answer.status_code == 201, answer.text
        job_id = answer.json()["job_id"]
        wait_job(client, job_id, statuses=("running",))
    context = browser.new_context(viewport={"width": 1280, "height": 900}, accept_downloads=True)
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    page.set_default_timeout(20_000)
    try:
        page.goto(f"{server}/#job={job_id}")
        link = page.locator("#download-video")
        page.wait_for_function(
            "document.getElementById('video-status').textContent.includes('once the job has ended')"
        )
        assert link.get_attribute("aria-disabled") == "true"
        assert page.locator("#video-play").is_disabled()
        # The link is beside the other downloads.
        assert (
            page.locator(
                ".downloads #download-video + *, .downloads #download-yolo + #download-video"
            ).count()
            >= 1
        )

        # Once the job is done the poll enables it, with nothing rendered yet.
        page.wait_for_function(
            "document.getElementById('video-status').dataset.state === 'none'", timeout=30_000
        )
        assert link.get_attribute("aria-disabled") is None
        page.evaluate(
            """() => { window.videoStates = [];
              new MutationObserver(() => window.videoStates.push(
                document.getElementById('video-status').dataset.state + ':' +
                document.getElementById('video-progress').hidden))
              .observe(document.getElementById('video-status'), { childList: true, subtree: true,
                                                                 characterData: true }); }"""
        )
        with page.expect_download(timeout=60_000) as download:
            link.click()
        saved = tmp_path / "annotated.mp4"
        download.value.save_as(saved)
        assert download.value.suggested_filename == f"psotrack-{job_id[:8]}.mp4"
        states = page.evaluate("window.videoStates")
        # The progress bar showed while it was queued or rendered (a render that ends between two
        # progress polls is seen only as queued).
        assert {"queued:false", "rendering:false"} & set(states), states
        assert states[-1] == "ready:true", states
        capture = cv2.VideoCapture(str(saved))
        count = 0
        while capture.read()[0]:
            count += 1
        assert count == FRAMES and capture.get(cv2.CAP_PROP_FPS) == FPS
        SHOTS.mkdir(parents=True, exist_ok=True)

        # Inline: the <video> replaces the frame player, and seeks (Range requests).
        page.click("#video-play")
        page.wait_for_function(
            "document.getElementById('annotated-player').readyState >= 2", timeout=15_000
        )
        video = page.query_selector("#annotated-player")
        assert page.locator("#frame-canvas").is_hidden()
        assert page.evaluate("(v) => v.duration", video) == pytest.approx(FRAMES / FPS, abs=0.05)
        assert page.evaluate(_SEEK, [video, 4.0]) == pytest.approx(4.0, abs=0.05)
        mean, _ = page.evaluate(_FRAME_STATS, video)
        assert mean > 40
        page.screenshot(path=str(SHOTS / "annotated_video_inline.png"), full_page=True)
        page.click("#annotated-player-back")
        assert page.locator("#frame-canvas").is_visible()
        assert page.locator("#annotated-player-wrap").is_hidden()

        # Other options are another video, not rendered yet.
        page.check("#video-swarm")
        page.wait_for_function("document.getElementById('video-status').dataset.state === 'none'")
        assert "swarm=true" in (link.get_attribute("href") or "")
    finally:
        context.close()
    assert not errors, f"JavaScript errors on the page: {errors}"
