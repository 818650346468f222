"""A new user's first session in the web UI (issue 17's review-UI items), in headless Chromium
(Playwright) against a real `psotrack serve`, on a generated 15 fps clip.

A shared `#job=` link plays at the clip's own rate whatever the page learns first; the job form
paces a job at the clip's rate; a retune shows the value in force and lists the change at
once; two uploads of one file are told apart by their time and id; every refusal reads
"<what was tried> refused: <the server's detail>".
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from support import BROWSER_MARKS, serving, wait_job

from core.synth import render_scene, tiny_scene, write_video

W, H, FRAMES, FPS = 320, 240, 150, 15.0

pytestmark = BROWSER_MARKS

sync_api = pytest.importorskip(
    "playwright.sync_api", reason="the playwright package is not installed"
)
expect = sync_api.expect


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    with serving(tmp_path_factory.mktemp("data"), "--no-demo") as base:
        yield base


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    spec = tiny_scene(W, H, FRAMES)
    return write_video(
        tmp_path_factory.mktemp("clip") / "slow.mp4", render_scene(spec, seed=5).frames, FPS
    )


@pytest.fixture(scope="module")
def video(server: str, clip: Path) -> dict:
    answer = httpx.post(
        f"{server}/api/videos", files={"file": (clip.name, clip.read_bytes(), "video/mp4")}
    )
    assert answer.status_code == 201, answer.text
    assert answer.json()["fps"] == pytest.approx(FPS)
    return answer.json()


@pytest.fixture(scope="module")
def done_job(server: str, video: dict) -> str:
    job_id = httpx.post(f"{server}/api/jobs", json={"video_id": video["video_id"]}).json()["job_id"]
    with httpx.Client(base_url=server) as client:
        assert wait_job(client, job_id, 60.0, interval_s=0.05)["status"] == "done"
    return job_id


@pytest.fixture
def new_page(browser, server: str):
    contexts, errors = [], []

    def opener():
        context = browser.new_context(viewport={"width": 1280, "height": 900})
        contexts.append(context)
        page = context.new_page()
        page.on("pageerror", lambda error: errors.append(str(error)))
        page.set_default_timeout(15_000)
        return page

    yield opener
    for context in contexts:
        context.close()
    assert not errors, f"JavaScript errors on the page: {errors}"


def _play_stats(page, play: int) -> dict:
    page.wait_for_function(
        "n => { const s = document.getElementById('frame-canvas').dataset.playStats;"
        " return s && JSON.parse(s).play === n; }",
        arg=play,
    )
    return json.loads(page.get_attribute("#frame-canvas", "data-play-stats"))


@pytest.mark.parametrize("withheld", ["the video list", "every video's metadata"])
def test_a_shared_link_plays_at_the_clips_rate_whatever_arrives_first(
    new_page, server: str, done_job: str, withheld: str
) -> None:
    page = new_page()
    # The video list answers without the clip (as if it came late or the clip is not listed):
    # the rate must come from the video itself, or else from the job's results.
    page.route("**/api/videos", lambda route: route.fulfill(json=[]))
    if withheld == "every video's metadata":
        page.route("**/api/videos/*", lambda route: route.fulfill(status=503, json={"detail": "x"}))
    page.goto(f"{server}/#job={done_job}&frame=0")
    page.wait_for_selector("#frame-canvas[data-frame='0']")
    expect(page.locator("#frame-canvas")).to_have_attribute("data-fps", "15")
    expect(page.locator("#results-summary")).to_contain_text("15.0 fps")
    page.click("#results-title")
    page.keyboard.press("Space")
    expect(page.locator("#play-toggle")).to_have_attribute("aria-pressed", "true")
    page.wait_for_timeout(2500)
    page.keyboard.press("Space")
    stats = _play_stats(page, 1)
    assert stats["clipFps"] == FPS, stats
    # At 25 fps (the old fallback) 2.5 s would draw ~62 frames; at 15, ~37 (fewer on a
    # loaded machine: the player waits for a late frame rather than skip it).
    assert 20 <= stats["drawn"] <= 42 and stats["fps"] <= FPS * 1.1, json.dumps(stats)


def test_paced_job_from_the_form_and_retune_shows_the_value_in_force_at_once(
    new_page, server: str, video: dict
) -> None:
    page = new_page()
    page.goto(server + "/")
    page.wait_for_selector("#param-particles", state="attached")
    page.select_option("#job-video", video["video_id"])
    expect(page.locator("#job-pace-hint")).to_contain_text("15.0 fps")
    page.check("#job-pace")
    page.click("#job-start")
    expect(page.locator("#retune-form")).to_be_visible()
    newest = max(httpx.get(f"{server}/api/jobs").json(), key=lambda j: j["created_at"])
    job_id = newest["job_id"]
    assert newest["pace_fps"] == pytest.approx(FPS)  # "track at the clip's frame rate"
    expect(page.locator(f"#job-list li[data-job-id='{job_id}']")).to_contain_text("paced at 15.0")
    try:
        before = newest["params"]["particles"]
        page.select_option("#retune-name", "particles")
        expect(page.locator("#retune-range")).to_contain_text(f"Now: {before}.")

        # A refused value: the server's own detail, in the page's one refusal form.
        refused = httpx.patch(f"{server}/api/jobs/{job_id}/params", json={"particles": 9999})
        assert refused.status_code == 422
        page.fill("#retune-value", "9999")
        page.locator("#retune-form button[type=submit]").click()
        expect(page.locator("#retune-message.error")).to_have_text(
            f"Retuning particles refused: {refused.json()['detail']}"
        )
        assert page.get_attribute("#retune-value", "aria-invalid") == "true"

        # An accepted one: the value in force and the change are shown in the same render
        # as the confirmation, before any poll or results reload.
        page.fill("#retune-value", "40")
        page.locator("#retune-form button[type=submit]").click()
        expect(page.locator("#retune-message.ok")).to_contain_text("particles = 40")
        assert "Now: 40 (from the next frame on)." in page.inner_text("#retune-range")
        pending = page.locator("#param-changes li[data-pending='particles']")
        assert f"particles {before} → 40" in pending.inner_text()
        # The results then say the frame it applied from, and the pending line goes.
        expect(
            page.locator("#param-changes li")
            .filter(has_text=re.compile(r"^frame \d+: "))
            .filter(has_text=f"particles {before} → 40")
        ).to_have_count(1)
        expect(pending).to_have_count(0)
        expect(page.locator("#retune-range")).to_contain_text("Now: 40.")
    finally:
        httpx.delete(f"{server}/api/jobs/{job_id}")


def test_two_uploads_of_one_file_are_told_apart(new_page, server: str, clip: Path) -> None:
    ids = []
    for _ in range(2):
        answer = httpx.post(
            f"{server}/api/videos",
            files={"file": ("twin.mp4", clip.read_bytes(), "video/mp4")},
        )
        ids.append(answer.json()["video_id"])
    page = new_page()
    page.goto(server + "/")
    rows = page.locator("#video-rows tr", has_text="twin.mp4")
    expect(rows).to_have_count(2)
    for video_id in ids:
        row = page.locator(f"#video-rows tr[data-video-id='{video_id}']")
        expect(row).to_contain_text(f"id {video_id[:8]}")
        expect(row).to_contain_text("uploaded ")
    options = [
        page.locator(f"#job-video option[value='{video_id}']").inner_text() for video_id in ids
    ]
    assert options[0] != options[1] and all(v[:8] in o for v, o in zip(ids, options, strict=True))


def test_every_refusal_reads_what_was_tried_and_the_servers_detail(
    new_page, server: str, video: dict
) -> None:
    page = new_page()
    page.goto(server + "/")
    page.wait_for_selector("#param-particles", state="attached")
    junk = b"this is a text file, not a video\n" * 20
    expected = httpx.post(f"{server}/api/videos", files={"file": ("bad.mp4", junk, "video/mp4")})
    page.set_input_files(
        "#file-input", {"name": "bad.mp4", "mimeType": "video/mp4", "buffer": junk}
    )
    expect(page.locator("#upload-message.error")).to_have_text(
        f"Upload of bad.mp4 refused: {expected.json()['detail']}"
    )
    assert page.get_attribute("#upload-message", "role") == "alert"

    bad = httpx.post(
        f"{server}/api/jobs", json={"video_id": video["video_id"], "params": {"particles": 0}}
    )
    assert bad.status_code == 422
    page.select_option("#job-video", video["video_id"])
    page.click("#param-details > summary")
    page.fill("#param-particles", "0")
    page.click("#job-start")
    text = f"Starting the job refused: {bad.json()['detail']}"
    expect(page.locator("#job-error")).to_have_text(text)
    expect(page.locator("#param-particles-error")).to_have_text(text)


def test_a_looping_job_does_not_keep_the_page_polling_fast(
    new_page, server: str, video: dict
) -> None:
    job_id = httpx.post(
        f"{server}/api/jobs", json={"video_id": video["video_id"], "loop": True, "pace_fps": FPS}
    ).json()["job_id"]
    try:
        page = new_page()
        polls: list[str] = []
        page.on("request", lambda r: polls.append(r.url) if r.url.endswith("/api/jobs") else None)
        page.goto(f"{server}/#job={job_id}")
        expect(page.locator(f"#job-list li[data-job-id='{job_id}']")).to_contain_text("looping")
        page.wait_for_timeout(500)
        polls.clear()
        page.wait_for_timeout(6000)
        # The event stream follows it, with a safety poll every 10 s (polling, it would be
        # every 3 s while only looping jobs run; it was every 500 ms: 12 in 6 s).
        assert len(polls) <= 3, polls
    finally:
        httpx.delete(f"{server}/api/jobs/{job_id}")
