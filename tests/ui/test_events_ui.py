"""The web UI follows jobs through the server's event stream (GET /api/events) in real
headless Chromium: while a job runs the page hardly polls GET /api/jobs, yet shows its
progress and its end; when the stream cannot be had, it polls as before."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path
from urllib.parse import urlsplit

import httpx
import pytest
from support import BROWSER_MARKS, free_port, serve, serving, stop, wait_until

pytestmark = BROWSER_MARKS

sync_api = pytest.importorskip(
    "playwright.sync_api", reason="the playwright package is not installed"
)

PACE_FPS = 40  # three_movers' 150 frames in about 4 s
# Polling, an idle page learns of a job started elsewhere at its next poll (IDLE_MS, 5 s):
# slower, so that it still runs for a while after.
POLLED_PACE_FPS = 20


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    with serving(tmp_path_factory.mktemp("data"), "--no-demo") as base:
        yield base


def _follow(
    browser, server: str, *, block_stream: bool, token: str = "", pace_fps: float = PACE_FPS
) -> dict:
    """Open the page, start a paced job from outside it, and watch the page show it to the
    end: the GET /api/jobs polls sent meanwhile, and the frame counts the row showed."""
    context = browser.new_context(viewport={"width": 1280, "height": 800})
    if token:  # as the page's token form keeps it
        context.add_init_script(f"sessionStorage.setItem('psotrack-token', {token!r})")
    page = context.new_page()
    errors: list[str] = []
    polls: list[float] = []
    streams: list[str] = []
    page.on("pageerror", lambda error: errors.append(str(error)))

    def on_request(request) -> None:
        path = urlsplit(request.url).path
        if path == "/api/jobs" and request.method == "GET":
            polls.append(time.monotonic())
        elif path == "/api/events":
            streams.append(request.url)

    page.on("request", on_request)
    if block_stream:
        page.route("**/api/events*", lambda route: route.abort())
    try:
        page.set_default_timeout(20_000)
        page.goto(server + "/")
        page.wait_for_selector("#video-rows tr[data-video-id]")
        time.sleep(1.0)  # the stream opens, the first polls are answered
        response = httpx.post(
            server + "/api/jobs",
            json={"sample": "three_movers", "pace_fps": pace_fps},
            headers={"Authorization": f"Bearer {token}"} if token else {},
        )
        assert response.status_code == 201
        job_id = response.json()["job_id"]
        started = time.monotonic()
        row = page.locator(f"#job-list li[data-job-id='{job_id}']")
        shown: set[str] = set()
        appeared = None
        while not (row.count() and row.get_attribute("data-status") == "done"):
            if row.count():
                appeared = appeared or time.monotonic()
                shown.add(row.locator(".job-numbers").inner_text().split(" / ")[0])
            assert time.monotonic() - started < 30, "the page never showed the job done"
            time.sleep(0.1)
        ended = time.monotonic()
        numbers = row.locator(".job-numbers").inner_text()
    finally:
        context.close()
    assert not errors, f"JavaScript errors on the page: {errors}"
    return {
        "polls": [t for t in polls if started <= t <= ended],
        "seconds": ended - started,
        "appeared_s": (appeared or ended) - started,
        "polls_listed": [t for t in polls if (appeared or ended) <= t <= ended],
        "listed_s": ended - (appeared or ended),
        "shown": shown,
        "numbers": numbers,
        "streams": streams,
    }


def test_the_page_follows_a_job_from_the_event_stream(browser, server: str) -> None:
    seen = _follow(browser, server, block_stream=False)
    assert seen["streams"], "the page did not open /api/events"
    # The stream told the page: with it open the page polls only every 10 s, so a page that
    # learnt of jobs by polling would show it 0-10 s later. A bound generous enough for a
    # loaded machine; that it follows from the stream is the poll count below.
    assert seen["appeared_s"] < 5.0
    assert seen["seconds"] > 3  # the job ran long enough for 400 ms polls to show
    assert len(seen["polls"]) <= 2, (
        f"{len(seen['polls'])} polls of /api/jobs in {seen['seconds']:.1f} s"
    )
    assert seen["numbers"].startswith("150 / 150 frames")
    assert len(seen["shown"]) >= 4, f"progress shown: {sorted(seen['shown'])}"


def test_without_the_stream_the_page_polls(browser, server: str) -> None:
    seen = _follow(browser, server, block_stream=True, pace_fps=POLLED_PACE_FPS)
    assert seen["numbers"].startswith("150 / 150 frames")
    _assert_polled(seen)


def _assert_polled(seen: dict) -> None:
    """Once the page lists the running job, it polls at ACTIVE_MS (400 ms): twice a second
    when idle, at least once a second on a loaded machine (the next poll waits for the answer),
    far above the 10 s safety poll. (An idle page learns of a job started elsewhere at its
    next IDLE_MS poll.)"""
    polls, seconds = len(seen["polls_listed"]), seen["listed_s"]
    assert polls >= seconds - 1, f"{polls} polls in the {seconds:.1f} s the job was listed"
    assert len(seen["shown"]) >= 2, f"progress shown: {sorted(seen['shown'])}"


def test_with_a_token_the_page_polls_and_opens_no_stream(browser, tmp_path: Path) -> None:
    """EventSource cannot send the bearer token: with one set the page polls instead."""
    port = free_port()
    base = f"http://127.0.0.1:{port}"
    process = serve(tmp_path, port, "--no-demo", viewer_port=False, env={"PSOTRACK_TOKEN": "s3"})
    try:
        wait_until(lambda: _answers(base + "/api/health"), "the server to answer", 30)
        seen = _follow(browser, base, block_stream=False, token="s3", pace_fps=POLLED_PACE_FPS)
    finally:
        stop(process, check=False)
    assert not seen["streams"]
    assert seen["numbers"].startswith("150 / 150 frames")
    _assert_polled(seen)


def _answers(url: str) -> httpx.Response | None:
    try:
        return httpx.get(url, timeout=1)
    except httpx.TransportError:
        return None
