"""The web UI end to end: real headless Chromium (Playwright, sync API) against a real
`psotrack serve` process, on a generated clip whose boxes are known exactly.

What a first-time user does: upload a clip through the page, see it listed, start a job
with an initial box drawn on the first frame, watch it finish, scrub to a frame and see
the box drawn where the object is, download the results. Refused uploads (not a video,
too large) and refused parameters show the server's own message.

Screenshots of each main view go to artifacts/screenshots/ (gitignored).
"""

from __future__ import annotations

import base64
import json
import re
from collections.abc import Iterator
from pathlib import Path

import cv2
import httpx
import numpy as np
import pytest
from support import BROWSER_MARKS, SHOTS, serving

from core.synth import render_scene, tiny_scene, write_video

W, H, FRAMES = 320, 240, 40
MAX_UPLOAD_MB = 1  # small, so that a 413 is cheap to provoke
CHECK_FRAME = 21

pytestmark = BROWSER_MARKS

sync_api = pytest.importorskip(
    "playwright.sync_api", reason="the playwright package is not installed"
)


# Fixtures ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, np.ndarray]:
    """A 320x240, 40-frame clip of one mover and its exact ground truth rows."""
    spec = tiny_scene(W, H, FRAMES)
    scene = render_scene(spec, seed=5)
    path = write_video(tmp_path_factory.mktemp("clip") / "mover.mp4", scene.frames, spec.fps)
    return path, scene.gt


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    with serving(
        tmp_path_factory.mktemp("data"), "--no-demo", "--max-upload-mb", str(MAX_UPLOAD_MB)
    ) as base:
        yield base


@pytest.fixture
def page(browser, server: str):
    context = browser.new_context(viewport={"width": 1280, "height": 800}, accept_downloads=True)
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    page.set_default_timeout(15_000)
    page.goto(server + "/")
    page.wait_for_selector("#video-rows tr[data-video-id]")  # the samples are listed
    yield page
    context.close()
    assert not errors, f"JavaScript errors on the page: {errors}"


def _shot(page, name: str) -> None:
    SHOTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(SHOTS / name), full_page=True)


def _canvas_pixels(page, selector: str) -> np.ndarray:
    """The canvas's own pixels (RGB), not a screenshot of the page."""
    url = page.eval_on_selector(selector, "c => c.toDataURL('image/png')")
    raw = np.frombuffer(base64.b64decode(url.split(",", 1)[1]), np.uint8)
    return cv2.cvtColor(cv2.imdecode(raw, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)


def _edge_coverage(
    mask: np.ndarray, box: tuple[float, float, float, float], band: int
) -> list[float]:
    """For each edge of box (left, right, top, bottom): the share of its length where a mask
    pixel lies within `band` pixels across the edge."""
    x, y, w, h = box
    hh, ww = mask.shape
    x0, y0, x1, y1 = round(x), round(y), round(x + w), round(y + h)
    shares = []
    for vertical, at, start, stop in (
        (True, x0, y0, y1),
        (True, x1, y0, y1),
        (False, y0, x0, x1),
        (False, y1, x0, x1),
    ):
        lo, hi = max(0, at - band), min((ww if vertical else hh) - 1, at + band)
        along = range(max(0, start), min(hh if vertical else ww, stop))
        hits = [
            bool(mask[i, lo : hi + 1].any()) if vertical else bool(mask[lo : hi + 1, i].any())
            for i in along
        ]
        shares.append(sum(hits) / max(1, len(hits)))
    return shares


# Tests ---------------------------------------------------------------------------------


def test_upload_track_and_browse_results(page, server: str, clip: tuple[Path, np.ndarray]) -> None:
    path, gt = clip
    # 1. Upload through the file input: the progress bar reaches 100 and the clip is listed.
    page.set_input_files("#file-input", str(path))
    page.wait_for_function("document.getElementById('upload-progress').value === 100")
    assert page.inner_text("#upload-percent") == "100%"
    page.wait_for_selector("#upload-message.ok")
    row = page.locator("#video-rows tr", has_text=path.name)
    sync_api.expect(row).to_contain_text(f"{FRAMES}")
    sync_api.expect(row).to_contain_text(f"{W}×{H}")
    assert (
        path.name in page.locator("#job-video option:checked").inner_text()
    )  # selected for tracking
    _shot(page, "1-upload-and-videos.png")

    # 2a. The initial box, drawn with the mouse on frame 0 (then typed exactly).
    _, _, gx, gy, gw, gh, _ = gt[gt[:, 0] == 0][0]
    page.wait_for_function("() => document.getElementById('init-canvas').width > 0")
    page.wait_for_timeout(200)  # the first frame is drawn
    page.locator("#init-canvas").scroll_into_view_if_needed()
    rect = page.locator("#init-canvas").bounding_box()
    sx, sy = rect["width"] / W, rect["height"] / H
    page.mouse.move(rect["x"] + gx * sx + 0.5, rect["y"] + gy * sy + 0.5)
    page.mouse.down()
    page.mouse.move(rect["x"] + (gx + gw / 2) * sx, rect["y"] + (gy + gh / 2) * sy, steps=3)
    page.mouse.move(rect["x"] + (gx + gw) * sx + 0.5, rect["y"] + (gy + gh) * sy + 0.5, steps=3)
    page.mouse.up()
    drawn = [float(page.input_value(f"#init-{k}")) for k in "xywh"]
    assert np.allclose(drawn, [gx, gy, gw, gh], atol=2), drawn
    for key, value in zip("xywh", (gx, gy, gw, gh), strict=True):
        page.fill(f"#init-{key}", str(int(value)))
    sync_api.expect(page.locator("#init-mode")).to_contain_text("track one object")

    # 2b. A parameter out of range: the server's 422 message shows next to the form and the field.
    page.click("#param-details > summary")
    page.fill("#param-particles", "0")
    page.click("#job-start")
    sync_api.expect(page.locator("#job-error")).to_contain_text("particles")
    sync_api.expect(page.locator("#job-error")).to_contain_text("[1, 500]")
    sync_api.expect(page.locator("#param-particles-error")).to_contain_text("particles")
    assert page.get_attribute("#param-particles", "aria-invalid") == "true"

    # 2c. A deliberately slow job (the largest swarm) to watch its progress, then cancel it.
    page.fill("#param-particles", "500")
    page.fill("#param-iterations", "100")
    page.click("#job-start")
    running = page.locator("#job-list li[data-status=running]")
    sync_api.expect(running).to_have_count(1)
    page.wait_for_function(
        "() => { const li = document.querySelector('#job-list li[data-status=running]');"
        " return li && li.querySelector('progress').value > 0; }",
        timeout=20_000,
    )
    sync_api.expect(running.locator(".job-numbers")).to_contain_text("fps")
    _shot(page, "2-job-progress.png")
    running.get_by_role("button", name="Cancel").click()
    sync_api.expect(page.locator("#job-list li[data-status=cancelled]")).to_have_count(1)

    # 2d. The real job: the preset's values back, the same box.
    page.click("#param-reset")
    # Renders are batched per animation frame: wait for the form, do not read it at once.
    sync_api.expect(page.locator("#param-particles")).to_have_value(
        page.evaluate(
            "fetch('/api/params').then(r => r.json()).then(c => String(c.params.find(p => p.name "
            "=== 'particles').presets.default))"
        )
    )
    page.click("#job-start")
    page.wait_for_selector("#job-list li[data-status=done]", timeout=30_000)
    sync_api.expect(page.locator("#results-note")).to_contain_text("Done")
    sync_api.expect(page.locator("#frame-label")).to_have_text(f"frame 0 / {FRAMES - 1}")

    # 4. Go to a chosen frame: slider, then Right twice, Prev once.
    page.eval_on_selector(
        "#frame-slider",
        f"s => {{ s.value = {CHECK_FRAME - 1}; s.dispatchEvent(new Event('input')); }}",
    )
    page.click("#results-title")  # focus outside the inputs, so the arrow keys step frames
    page.keyboard.press("ArrowRight")
    page.keyboard.press("ArrowRight")
    page.click("#frame-prev")
    page.wait_for_selector(f"#frame-canvas[data-frame='{CHECK_FRAME}']")
    sync_api.expect(page.locator("#frame-label")).to_have_text(
        f"frame {CHECK_FRAME} / {FRAMES - 1}"
    )
    assert "track 1 tracked" in page.get_attribute("#frame-canvas", "aria-label")
    page.locator("#results").scroll_into_view_if_needed()
    _shot(page, "3-results.png")

    # Download the JSON: it parses and has every frame.
    with page.expect_download() as info:
        page.click("#download-json")
    doc = json.loads(Path(info.value.path()).read_text())
    assert info.value.suggested_filename.endswith(".json")
    assert len(doc["frames"]) == FRAMES and doc["video"]["frames"] == FRAMES
    (tracked,) = [t for t in doc["frames"][CHECK_FRAME]["tracks"] if t["state"] == "tracked"]

    # The pixel test: the track's colour (from the legend) lies on the drawn box's edges,
    # on the ground-truth box's edges (within the tracker's error), and nowhere far away.
    colour = page.eval_on_selector(
        f"#track-legend li[data-track-id='{tracked['id']}'] .swatch",
        "s => getComputedStyle(s).backgroundColor",
    )
    rgb = np.array([int(c) for c in colour[colour.index("(") + 1 : -1].split(",")[:3]])
    pixels = _canvas_pixels(page, "#frame-canvas").astype(int)
    mask = np.abs(pixels - rgb).max(axis=2) <= 40
    scale = float(page.get_attribute("#frame-canvas", "data-scale"))
    assert abs(scale - pixels.shape[1] / W) < 1e-6
    drawn_box = [v * scale for v in tracked["box"]]
    _, _, gx, gy, gw, gh, _ = gt[gt[:, 0] == CHECK_FRAME][0]
    gt_box = [gx * scale, gy * scale, gw * scale, gh * scale]
    assert min(_edge_coverage(mask, drawn_box, band=2)) > 0.9, _edge_coverage(
        mask, drawn_box, band=2
    )
    tolerance = round(5 * scale)  # the tracker's box is within a few pixels of the truth
    assert min(_edge_coverage(mask, gt_box, band=tolerance)) > 0.8, _edge_coverage(
        mask, gt_box, band=tolerance
    )
    margin = round(12 * scale) + 20  # room for the id label above the box
    far = mask.copy()
    far[
        max(0, round(gt_box[1]) - margin) : round(gt_box[1] + gt_box[3]) + margin,
        max(0, round(gt_box[0]) - margin) : round(gt_box[0] + gt_box[2]) + margin,
    ] = False
    assert far.sum() == 0, f"{far.sum()} pixels of the box colour far from the object"
    # Away from the box, the canvas shows the frame itself (not blank).
    assert pixels[: pixels.shape[0] // 4, : pixels.shape[1] // 4].std() > 3

    # The plots are drawn (not left blank) and the parameter list is filled in.
    fitness = _canvas_pixels(page, "#fitness-plot").astype(int)
    assert (np.abs(fitness - rgb).max(axis=2) <= 40).sum() > 50
    sync_api.expect(page.locator("#param-changes li")).not_to_have_count(0)

    # A narrow window stacks the columns and stays usable.
    page.set_viewport_size({"width": 600, "height": 900})
    page.wait_for_timeout(250)
    boxes = [page.locator(s).bounding_box() for s in ("#videos", "#results")]
    assert boxes[1]["y"] > boxes[0]["y"] + boxes[0]["height"] - 1  # one column
    assert page.evaluate("document.documentElement.scrollWidth") <= 600
    _shot(page, "4-narrow.png")

    # An uploaded clip can be removed again (after a confirmation).
    page.once("dialog", lambda dialog: dialog.accept())
    page.get_by_role("button", name=f"Remove {path.name}").click()
    sync_api.expect(page.locator("#video-rows tr", has_text=path.name)).to_have_count(0)
    sync_api.expect(page.locator("#upload-message")).to_contain_text("Removed")


def test_every_control_is_labelled_and_dropping_a_file_uploads_it(
    page, clip: tuple[Path, np.ndarray]
) -> None:
    page.wait_for_selector("#param-particles", state="attached")  # the parameter form is built
    unlabelled = page.evaluate("""() => Array.from(
            document.querySelectorAll('input, select, textarea, button'))
        .filter(e => !(e.labels && e.labels.length) && !e.getAttribute('aria-label')
                     && !e.getAttribute('aria-labelledby') && !(e.textContent || '').trim())
        .map(e => e.outerHTML.slice(0, 80))""")
    assert unlabelled == []

    # Drop the clip on the page (a synthetic drop event carrying the file).
    path, _ = clip
    data = base64.b64encode(path.read_bytes()).decode()
    transfer = page.evaluate_handle(
        """([name, b64]) => {
        const bytes = Uint8Array.from(atob(b64), c => c.charCodeAt(0));
        const transfer = new DataTransfer();
        transfer.items.add(new File([bytes], name, {type: 'video/mp4'}));
        return transfer; }""",
        [f"dropped-{path.name}", data],
    )
    page.dispatch_event("#drop-zone", "dragenter", {"dataTransfer": transfer})
    sync_api.expect(page.locator("#drop-zone")).to_have_class(re.compile("dragging"))
    page.dispatch_event("#drop-zone", "drop", {"dataTransfer": transfer})
    sync_api.expect(page.locator("#upload-message.ok")).to_contain_text(f"dropped-{path.name}")
    sync_api.expect(page.locator("#video-rows tr", has_text=f"dropped-{path.name}")).to_have_count(
        1
    )
    sync_api.expect(page.locator("#drop-zone")).not_to_have_class(re.compile("dragging"))


def test_refused_uploads_show_the_servers_reason(page, server: str) -> None:
    junk = b"this is a text file, not a video\n" * 20
    expected = httpx.post(server + "/api/videos", files={"file": ("bad.mp4", junk, "video/mp4")})
    assert expected.status_code in (415, 422)
    page.set_input_files(
        "#file-input", {"name": "bad.mp4", "mimeType": "video/mp4", "buffer": junk}
    )
    message = page.locator("#upload-message.error")
    sync_api.expect(message).to_contain_text(expected.json()["detail"])
    sync_api.expect(message).to_contain_text("bad.mp4")
    assert page.locator("#video-rows tr", has_text="bad.mp4").count() == 0
    _shot(page, "5-refused-upload.png")

    big = b"\0" * (MAX_UPLOAD_MB * 1024 * 1024 + 200_000)
    too_large = httpx.post(server + "/api/videos", files={"file": ("big.mp4", big, "video/mp4")})
    assert too_large.status_code == 413
    page.set_input_files("#file-input", {"name": "big.mp4", "mimeType": "video/mp4", "buffer": big})
    sync_api.expect(page.locator("#upload-message.error")).to_contain_text(
        too_large.json()["detail"]
    )
    sync_api.expect(page.locator("#upload-message.error")).to_contain_text("big.mp4")
