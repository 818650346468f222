"""The results page follows a live stream job in real headless Chromium: against a real
`psotrack serve` and the MJPEG camera fixture, the page opened on a stream job shows its
newest frames as they are tracked (the frame counter and the drawn picture's frame grow),
reads only the frames since its last read (`?since=`), keeps a bounded window, and shows
the stream's pause from the job list."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator
from typing import Any
from urllib.parse import parse_qs, urlsplit

import httpx
import pytest
from mjpeg_server import MjpegServer
from support import BROWSER_MARKS, SHOTS, serving, wait_until

pytestmark = BROWSER_MARKS

WINDOW = 60  # --stream-window-frames: small, so that the window moves within the test


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    data = tmp_path_factory.mktemp("stream-ui")
    with serving(
        data,
        "--no-demo",
        "--allow-stream-hosts",
        "localhost",
        "--stream-window-frames",
        str(WINDOW),
    ) as base:
        yield base


@contextlib.contextmanager
def stream_job_page(
    browser, server: str, camera: MjpegServer, name: str
) -> Iterator[tuple[str, Any, list[str]]]:
    """A stream job on the camera fixture and a page (not yet opened on it) with the page's
    errors collected: (job id, page, errors). The job is deleted afterwards."""
    url = f"http://localhost:{camera.port}/stream.mjpg"
    response = httpx.post(server + "/api/streams", json={"url": url, "name": name}, timeout=30)
    assert response.status_code == 201, response.text
    job_id = response.json()["job_id"]
    context = browser.new_context(viewport={"width": 1280, "height": 900})
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    page.set_default_timeout(20_000)
    try:
        yield job_id, page, errors
    finally:
        context.close()
        httpx.delete(f"{server}/api/jobs/{job_id}", timeout=30)


def test_results_page_follows_a_stream_job(browser, server: str, camera: MjpegServer) -> None:
    with stream_job_page(browser, server, camera, "gate") as (job_id, page, errors):
        since: list[int | None] = []

        def on_request(request) -> None:
            parts = urlsplit(request.url)
            if parts.path == f"/api/jobs/{job_id}/results":
                values = parse_qs(parts.query).get("since")
                since.append(int(values[0]) if values else None)

        page.on("request", on_request)
        page.goto(f"{server}/#job={job_id}")
        canvas = page.locator("#frame-canvas")
        label = page.locator("#frame-label")

        def shown() -> tuple[int, int]:
            """(the frame the counter names, the frame whose picture is drawn)."""
            text = label.text_content() or ""
            drawn = canvas.get_attribute("data-frame")
            return int(text.split()[1]), int(drawn) if drawn else -1

        first = wait_until(lambda: (s := shown())[1] > 0 and s, "a stream frame drawn", 20)
        time.sleep(2.0)  # about 50 frames from the camera at 25 fps
        later = wait_until(lambda: (s := shown())[1] > first[1] + 10 and s, "newer frames", 20)
        assert later[0] > first[0] + 10
        page.screenshot(path=str(SHOTS / "stream_results.png"))
        # The first read takes the window; every later one only the frames since the last.
        assert since[0] is None and len(since) >= 3
        assert all(s is not None for s in since[1:]) and since[1:] == sorted(since[1:])
        # The page keeps a bounded window: the server's, WINDOW frames.
        kept = page.evaluate(
            "async () => (await import('/static/js/store.js')).getState().review.doc.frames.length"
        )
        assert 0 < kept <= WINDOW
        summary = page.locator("#results-progress-text").text_content() or ""
        assert "frames tracked" in summary and "live stream" in summary
        note = page.locator("#results-note").text_content() or ""
        assert "Live stream" in note and "dropped" in note

        # Pause from the job list: the counter stops; resume: it goes on.
        row = page.locator(f"#job-list li[data-job-id='{job_id}']")
        row.get_by_role("button", name="Pause").click()
        wait_until(lambda: row.locator(".status").text_content() == "paused", "paused", 10)
        time.sleep(1.0)  # the last reads before the pause land
        held = shown()
        time.sleep(1.5)
        assert shown()[0] == held[0]
        row.get_by_role("button", name="Resume").click()
        wait_until(lambda: shown()[0] > held[0] + 5, "following again", 20)
        assert not errors, errors


def test_play_on_a_stream_crosses_its_dropped_frames(
    browser, server: str, camera: MjpegServer
) -> None:
    """Frames dropped while the job was paused have no picture; Play goes over them to the
    newest frame instead of waiting for one that never comes."""
    store = "(await import('/static/js/store.js')).getState()"
    with stream_job_page(browser, server, camera, "hall") as (job_id, page, errors):
        page.goto(f"{server}/#job={job_id}")
        canvas = page.locator("#frame-canvas")
        wait_until(lambda: int(canvas.get_attribute("data-frame") or -1) > 5, "a frame drawn", 20)
        # Paused for 1.5 s the camera's ~37 frames are dropped; then a few more are tracked.
        for action, seconds in (("pause", 1.5), ("resume", 1.0), ("pause", 1.5)):
            answer = httpx.post(f"{server}/api/jobs/{job_id}/{action}", timeout=30)
            assert answer.status_code == 200, answer.text
            time.sleep(seconds)
        numbers: list[int] = page.evaluate(
            f"async () => {store}.review.doc.frames.slice(-64).map((f) => f.frame)"
        )
        gaps = [(a, b) for a, b in zip(numbers, numbers[1:], strict=False) if b - a > 5]
        assert gaps, f"no dropped frames among {numbers}"
        before, after = gaps[-1]
        page.evaluate("async (i) => (await import('/static/js/review.js')).seek(i)", before)
        wait_until(lambda: canvas.get_attribute("data-frame") == str(before), "the seek", 10)
        page.locator("#play-toggle").click()
        wait_until(
            lambda: int(canvas.get_attribute("data-frame") or -1) >= after, "play over the gap", 10
        )
        note = page.locator("#results-note").text_content() or ""
        assert "did not arrive" not in note, note
        # Stepping back from past the gap lands on the frame before it, not on a dropped one.
        page.evaluate("async (i) => (await import('/static/js/review.js')).seek(i)", after)
        page.evaluate("async () => (await import('/static/js/review.js')).step(-1)")
        wait_until(lambda: canvas.get_attribute("data-frame") == str(before), "a step back", 10)
        assert not errors, errors
