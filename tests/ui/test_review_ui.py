"""Reviewing results in the web UI like a video analyst: headless Chromium (Playwright) against
a real `psotrack serve` process, on a generated clip with exact ground truth.

The keyboard player (frame after Right, Shift+Right, Left, D/F, Home/End, Space), the
address reopening the same job, frame and track, the timeline (a click at a known x goes to
that frame), a correction re-tracked from a drawn box (the new job starts at frame N with
that very box) kept and downloaded merged, and every export download parsed.

Screenshots go to artifacts/screenshots/ (gitignored).
"""

from __future__ import annotations

import io
import json
import time
import zipfile
from collections.abc import Iterator
from pathlib import Path
from xml.etree import ElementTree as ET

import httpx
import numpy as np
import pytest
from support import BROWSER_MARKS, SHOTS, serving, wait_job

from core.exports import merge_correction
from core.synth import render_scene, tiny_scene, write_video

W, H, FRAMES = 320, 240, 40
CORRECT_AT = 15

pytestmark = BROWSER_MARKS

sync_api = pytest.importorskip(
    "playwright.sync_api", reason="the playwright package is not installed"
)
expect = sync_api.expect


@pytest.fixture(scope="module")
def gt() -> np.ndarray:
    return render_scene(tiny_scene(W, H, FRAMES), seed=5).gt


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    with serving(tmp_path_factory.mktemp("data"), "--no-demo") as base:
        yield base


def _wait_done(base: str, job_id: str) -> dict:
    with httpx.Client(base_url=base) as client:
        job = wait_job(client, job_id, 30.0, interval_s=0.05)
    assert job["status"] == "done", job
    return job


@pytest.fixture(scope="module")
def job(server: str, gt: np.ndarray, tmp_path_factory: pytest.TempPathFactory) -> dict:
    """A finished single-target job on the uploaded clip: {job_id, video_id, doc}."""
    spec = tiny_scene(W, H, FRAMES)
    path = write_video(
        tmp_path_factory.mktemp("clip") / "mover.mp4", render_scene(spec, seed=5).frames, spec.fps
    )
    video = httpx.post(
        f"{server}/api/videos", files={"file": (path.name, path.read_bytes(), "video/mp4")}
    ).json()
    init = [float(v) for v in gt[gt[:, 0] == 0][0][2:6]]
    job_id = httpx.post(
        f"{server}/api/jobs", json={"video_id": video["video_id"], "init": init}
    ).json()["job_id"]
    _wait_done(server, job_id)
    return {
        "job_id": job_id,
        "video_id": video["video_id"],
        "doc": httpx.get(f"{server}/api/jobs/{job_id}/results").json(),
    }


@pytest.fixture
def open_page(browser, server: str):
    contexts, errors = [], []

    def opener(hash_: str = ""):
        context = browser.new_context(
            viewport={"width": 1280, "height": 900}, accept_downloads=True
        )
        contexts.append(context)
        page = context.new_page()
        page.on("pageerror", lambda error: errors.append(str(error)))
        page.set_default_timeout(15_000)
        page.goto(f"{server}/{hash_}")
        return page

    yield opener
    for context in contexts:
        context.close()
    assert not errors, f"JavaScript errors on the page: {errors}"


def _shot(page, name: str, selector: str = "#results") -> None:
    SHOTS.mkdir(parents=True, exist_ok=True)
    page.locator(selector).screenshot(path=str(SHOTS / name))


def _at(page, frame: int) -> None:
    """The frame shown (the picture drawn) is `frame`."""
    page.wait_for_selector(f"#frame-canvas[data-frame='{frame}']")
    expect(page.locator("#frame-label")).to_have_text(f"frame {frame} / {FRAMES - 1}")


def _stable_box(page, selector: str) -> dict:
    """The element's box once scrolling and layout have settled: the same for half a second
    (on a loaded machine panels still fill in and move it after a shorter quiet spell)."""
    previous, same = None, 0
    for _ in range(200):
        box = page.locator(selector).bounding_box()
        same = same + 1 if box == previous else 0
        if same >= 5:
            return box
        previous = box
        page.wait_for_timeout(100)
    raise AssertionError(f"{selector} keeps moving")


def _play_stats(page, play: int) -> dict:
    """The player's statistics of its `play`-th play, from the frame canvas's data-play-stats
    (written when a play stops)."""
    page.wait_for_function(
        "n => { const s = document.getElementById('frame-canvas').dataset.playStats;"
        " return s && JSON.parse(s).play === n; }",
        arg=play,
    )
    return json.loads(page.get_attribute("#frame-canvas", "data-play-stats"))


def _open(open_page, job: dict, hash_: str = ""):
    page = open_page(hash_ or f"#job={job['job_id']}")
    _at(page, 0 if not hash_ else int(hash_.split("frame=")[1].split("&")[0]))
    page.click("#results-title")  # keys go to the page, not to a control
    return page


# Tests ---------------------------------------------------------------------------------


def test_keyboard_player(open_page, job: dict) -> None:
    page = _open(open_page, job)
    for key, frame in (
        ("ArrowRight", 1),
        ("Shift+ArrowRight", 11),
        ("ArrowLeft", 10),
        ("f", 11),
        ("d", 10),
        ("Shift+ArrowLeft", 0),
        ("ArrowLeft", 0),
    ):
        page.keyboard.press(key)
        _at(page, frame)
    # Home / End: the selected track's first and last frame (Down selects the first track).
    page.keyboard.press("ArrowDown")
    expect(page.locator("#track-legend li.selected")).to_have_attribute("data-track-id", "1")
    page.keyboard.press("End")
    _at(page, FRAMES - 1)
    page.keyboard.press("Home")
    _at(page, 0)
    # The frame-number box.
    page.fill("#frame-number", "23")
    page.press("#frame-number", "Enter")
    _at(page, 23)
    # Space plays at the clip's rate, Space again pauses.
    page.click("#results-title")
    page.keyboard.press("Home")
    page.keyboard.press("Space")
    expect(page.locator("#play-toggle")).to_have_attribute("aria-pressed", "true")
    page.wait_for_timeout(600)
    page.keyboard.press("Space")
    expect(page.locator("#play-toggle")).to_have_attribute("aria-pressed", "false")
    stats = _play_stats(page, play=1)
    shown = stats["frame"]
    assert 5 <= shown <= 25, shown  # about 0.6 s at 25 fps
    # Every frame drawn in turn (none skipped); at most one stall (a loaded machine).
    assert stats["drawn"] == shown and stats["stalls"] <= 1, json.dumps(stats)
    _at(page, shown)
    # The panel of the selected track.
    doc = job["doc"]
    expect(page.locator("[data-stat=first]")).to_have_text("0")
    expect(page.locator("[data-stat=last]")).to_have_text(str(FRAMES - 1))
    lost = sum(1 for f in doc["frames"] for t in f["tracks"] if t["state"] == "lost")
    expect(page.locator("[data-stat=lost]")).to_have_text(str(lost))
    fitness = [
        t["fitness"] for f in doc["frames"][1:] for t in f["tracks"] if t["state"] == "tracked"
    ]
    expect(page.locator("[data-stat=min]")).to_have_text(f"{min(fitness):.3f}")
    _shot(page, "review-1-player.png")


def test_fitness_filter_hides_weak_boxes(open_page, job: dict) -> None:
    page = _open(open_page, job, f"#job={job['job_id']}&frame=12&track=1")
    fitness = next(t["fitness"] for t in job["doc"]["frames"][12]["tracks"])
    assert "track 1 tracked" in page.get_attribute("#frame-canvas", "aria-label")
    page.eval_on_selector(
        "#fitness-filter",
        f"s => {{ s.value = {fitness + 0.01}; s.dispatchEvent(new Event('input')); }}",
    )
    page.wait_for_selector("#frame-canvas[data-hidden='1']")
    assert "track 1" not in page.get_attribute("#frame-canvas", "aria-label")
    page.eval_on_selector(
        "#fitness-filter",
        f"s => {{ s.value = {fitness - 0.01}; s.dispatchEvent(new Event('input')); }}",
    )
    page.wait_for_selector("#frame-canvas[data-hidden='0']")


def test_address_reopens_the_same_view_and_timeline_seeks(open_page, job: dict) -> None:
    page = _open(open_page, job)
    # A click on the timeline at the middle of frame 27's cell, on track 1's row.
    page.locator("#timeline").scroll_into_view_if_needed()
    box = _stable_box(page, "#timeline")
    data = page.eval_on_selector("#timeline", "c => ({...c.dataset})")
    x0, x1, frames = float(data["x0"]), float(data["x1"]), int(data["frames"])
    assert frames == FRAMES
    y = float(data["rowTop"]) + float(data["rowHeight"]) / 2
    page.mouse.click(box["x"] + x0 + (27 + 0.5) * (x1 - x0) / frames, box["y"] + y)
    _at(page, 27)
    expect(page.locator("#track-legend li.selected")).to_have_attribute("data-track-id", "1")
    page.keyboard.press("Shift+ArrowRight")
    _at(page, 37)
    page.wait_for_function("location.hash.includes('frame=37')")
    url = page.url
    assert f"job={job['job_id']}" in url and "track=1" in url
    _shot(page, "review-2-timeline.png")

    # The address's grammar, and junk in it ignored.
    parsed = page.evaluate("""async () => {
        const m = await import('/static/js/urlstate.js');
        return [m.parseHash('#job=ab12&frame=7&track=3'),
                m.parseHash('#job=<x>&frame=-1&track=two'),
                m.formatHash({job: 'ab12', frame: 0, track: null})]; }""")
    assert parsed == [
        {"job": "ab12", "frame": 7, "track": 3},
        {"job": None, "frame": None, "track": None},
        "#job=ab12&frame=0",
    ]

    again = open_page(url[url.index("#") :])
    _at(again, 37)
    expect(again.locator("#track-legend li.selected")).to_have_attribute("data-track-id", "1")
    expect(again.locator("#track-panel-title")).to_contain_text("Track 1")


def test_exports_download_and_parse(open_page, job: dict) -> None:
    page = _open(open_page, job)
    doc = job["doc"]
    tracked = {
        (f["frame"], t["id"]): t["box"]
        for f in doc["frames"]
        for t in f["tracks"]
        if t["state"] == "tracked"
    }
    files = {}
    for link in ("mot", "cvat", "coco", "yolo"):
        with page.expect_download() as info:
            page.click(f"#download-{link}")
        files[link] = (info.value.suggested_filename, Path(info.value.path()).read_bytes())
    name, mot = files["mot"]
    assert name.endswith(".mot.txt")
    rows = [line.split(",") for line in mot.decode().splitlines()]
    assert {(int(r[0]) - 1, int(r[1])) for r in rows} == set(tracked)
    name, cvat = files["cvat"]
    assert name.endswith(".cvat.xml")
    boxes = {
        (int(b.get("frame")), int(t.get("id"))): b
        for t in ET.fromstring(cvat).iter("track")
        for b in t.iter("box")
    }
    for key, (x, y, w, h) in tracked.items():
        b = boxes[key]
        assert b.get("outside") == "0"
        assert [float(b.get(k)) for k in ("xtl", "ytl", "xbr", "ybr")] == pytest.approx(
            [x, y, x + w, y + h], abs=0.011
        )
    name, coco = files["coco"]
    assert name.endswith(".coco.json")
    assert len(json.loads(coco)["annotations"]) == len(tracked)
    name, yolo = files["yolo"]
    assert name.endswith(".yolo.zip")
    with zipfile.ZipFile(io.BytesIO(yolo)) as archive:
        lines = [
            line
            for n in archive.namelist()
            if n.startswith("labels/")
            for line in archive.read(n).decode().splitlines()
        ]
        ids = [
            line
            for n in archive.namelist()
            if n.startswith("ids/")
            for line in archive.read(n).decode().splitlines()
        ]
        jpegs = [n for n in archive.namelist() if n.startswith("images/")]
    # Ultralytics' 5 columns, the track ids beside them, and the frames.
    assert len(lines) == len(tracked) and all(len(line.split()) == 5 for line in lines)
    assert len(ids) == len(lines) and len(jpegs) == len(doc["frames"])


def test_correction_retracks_from_a_drawn_box(
    open_page, server: str, job: dict, gt: np.ndarray
) -> None:
    page = _open(open_page, job, f"#job={job['job_id']}&frame={CORRECT_AT}")
    page.select_option("#correct-track", label="a new track (id 2)")
    page.click("#correct-draw")
    expect(page.locator("#frame-canvas")).to_have_class("drawing")
    # Drag the mover's true box on frame N.
    _, _, gx, gy, gw, gh, _ = gt[gt[:, 0] == CORRECT_AT][0]
    rect = _stable_box(page, "#frame-canvas")
    sx, sy = rect["width"] / W, rect["height"] / H
    page.mouse.move(rect["x"] + gx * sx + 0.5, rect["y"] + gy * sy + 0.5)
    page.mouse.down()
    page.mouse.move(rect["x"] + (gx + gw / 2) * sx, rect["y"] + (gy + gh / 2) * sy, steps=3)
    page.mouse.move(rect["x"] + (gx + gw) * sx + 0.5, rect["y"] + (gy + gh) * sy + 0.5, steps=3)
    page.mouse.up()
    try:
        expect(page.locator("#correct-compare")).to_be_visible(timeout=30_000)
    except AssertionError:
        _shot(page, "debug.png")
        raise AssertionError(page.inner_text("#correct-message")) from None
    _at(page, CORRECT_AT)
    assert "new track 2 tracked" in page.get_attribute("#frame-canvas", "aria-label")
    _shot(page, "review-3-correction-compare.png")

    # The new job: from frame N, in single-target mode, its first box the drawn one.
    newest = max(httpx.get(f"{server}/api/jobs").json(), key=lambda j: j["created_at"])
    assert newest["job_id"] != job["job_id"] and newest["init"] is not None
    drawn = newest["init"]
    assert drawn == pytest.approx([gx, gy, gw, gh], abs=2)
    fresh = httpx.get(f"{server}/api/jobs/{newest['job_id']}/results").json()
    assert fresh["start_frame"] == CORRECT_AT and fresh["frames"][0]["frame"] == CORRECT_AT
    assert fresh["frames"][0]["tracks"][0]["box"] == drawn
    # The job list says what the new job is: a correction, of which job, from which frame.
    expect(page.locator(f"#job-list li[data-job-id='{newest['job_id']}'] .job-label")).to_have_text(
        f"correction of job {job['job_id'][:8]}: track 2 from frame {CORRECT_AT}"
    )
    # The controls sit beside the frame: Keep is on screen with the frame, not far below it.
    frame_box = page.locator("#frame-canvas").bounding_box()
    keep_box = page.locator("#correct-keep").bounding_box()
    assert 0 <= keep_box["y"] - (frame_box["y"] + frame_box["height"]) < 200, (frame_box, keep_box)

    # Keep it: two tracks now; Up / Down move between them; the merged download.
    expect(page.locator("#results-summary")).to_contain_text("· 1 track")
    page.click("#correct-keep")
    expect(page.locator("#track-legend li[data-track-id]")).to_have_count(2)
    expect(page.locator("#results-summary")).to_contain_text("· 2 tracks")  # counts what is shown
    page.click("#results-title")
    page.keyboard.press("ArrowDown")
    page.keyboard.press("ArrowDown")
    expect(page.locator("#track-legend li.selected")).to_have_attribute("data-track-id", "2")
    page.keyboard.press("Home")
    _at(page, CORRECT_AT)
    page.keyboard.press("ArrowUp")
    expect(page.locator("#track-legend li.selected")).to_have_attribute("data-track-id", "1")
    with page.expect_download() as info:
        page.click("#download-corrected")
    merged = json.loads(Path(info.value.path()).read_text())
    assert merged == merge_correction(job["doc"], fresh, track_id=2, from_frame=CORRECT_AT)
    with (
        page.expect_download() as info
    ):  # the merged results as CVAT XML, through POST /api/exports
        page.click("#download-corrected-cvat")
    assert info.value.suggested_filename.endswith("-corrected.cvat.xml")
    tracks = {
        t.get("id"): t for t in ET.fromstring(Path(info.value.path()).read_text()).iter("track")
    }
    assert sorted(tracks) == ["1", "2"] and tracks["2"].find("box").get("frame") == str(CORRECT_AT)
    _shot(page, "review-4-correction-kept.png")

    # The page remembers the choice (a new tab of the same browser profile).
    again = page.context.new_page()
    again.goto(page.url.split("#")[0] + f"#job={job['job_id']}&frame={CORRECT_AT + 1}")
    _at(again, CORRECT_AT + 1)
    expect(again.locator("#track-legend li[data-track-id]")).to_have_count(2, timeout=10_000)
    expect(again.locator("#correct-legend")).to_contain_text("Kept")

    # The server's merge, asked for another track: track 1's boxes are the original's before
    # the correction's frame and the correction run's (its track 1) from it on; track 2 as
    # it was; the correction is listed.
    served = httpx.get(
        f"{server}/api/jobs/{job['job_id']}/results",
        params={"corrected_by": newest["job_id"], "track_id": 1},
    ).json()
    fresh_boxes = {
        f["frame"]: [t["box"] for t in f["tracks"] if t["id"] == 1] for f in fresh["frames"]
    }
    for old_frame, new_frame in zip(job["doc"]["frames"], served["frames"], strict=True):
        n = old_frame["frame"]
        ones = [t["box"] for t in new_frame["tracks"] if t["id"] == 1]
        if n < CORRECT_AT:
            assert ones == [t["box"] for t in old_frame["tracks"] if t["id"] == 1], n
        else:
            assert ones == fresh_boxes.get(n, []), n
        twos = [t["box"] for t in new_frame["tracks"] if t["id"] == 2]
        assert twos == [t["box"] for t in old_frame["tracks"] if t["id"] == 2], n
    assert served["corrections"][-1] == {"track_id": 1, "from_frame": CORRECT_AT}
    unfit = httpx.get(
        f"{server}/api/jobs/{job['job_id']}/results", params={"corrected_by": newest["job_id"]}
    )
    assert unfit.status_code == 422 and "track_id" in unfit.json()["detail"]


def _runs(doc: dict) -> dict[int, list[tuple[str, int, int]]]:
    """Per track: (state, first, last) of each stretch of consecutive frames in one state."""
    runs: dict[int, list[list]] = {}
    for frame in doc["frames"]:
        for t in frame["tracks"]:
            track = runs.setdefault(t["id"], [])
            if track and track[-1][2] == frame["frame"] - 1 and track[-1][0] == t["state"]:
                track[-1][2] = frame["frame"]
            else:
                track.append([t["state"], frame["frame"], frame["frame"]])
    return {k: [tuple(r) for r in v] for k, v in runs.items()}


def test_timeline_draws_lost_stretches_and_parameter_changes(
    open_page, server: str, tmp_path_factory: pytest.TempPathFactory
) -> None:
    from core.synth import occlusion_scene

    spec = occlusion_scene(W, H, 60)  # the target passes wholly behind a text block
    scene = render_scene(spec, seed=3)
    path = write_video(tmp_path_factory.mktemp("occ") / "occlusion.mp4", scene.frames, spec.fps)
    video = httpx.post(
        f"{server}/api/videos", files={"file": (path.name, path.read_bytes(), "video/mp4")}
    ).json()
    init = [float(v) for v in scene.gt[scene.gt[:, 0] == 0][0][2:6]]
    job_id = httpx.post(
        f"{server}/api/jobs", json={"video_id": video["video_id"], "init": init, "pace_fps": 60}
    ).json()["job_id"]
    deadline = time.monotonic() + 20
    while httpx.get(f"{server}/api/jobs/{job_id}").json()["frames_done"] < 12:
        assert time.monotonic() < deadline
        time.sleep(0.02)
    assert (
        httpx.patch(f"{server}/api/jobs/{job_id}/params", json={"particles": 30}).status_code == 200
    )
    _wait_done(server, job_id)
    doc = httpx.get(f"{server}/api/jobs/{job_id}/results").json()
    changed = [c["frame"] for c in doc["param_changes"][1:]]
    assert changed

    page = open_page(f"#job={job_id}&frame=30&track=1")
    page.wait_for_selector("#frame-canvas[data-frame='30']")
    label = page.get_attribute("#timeline", "aria-label")
    words = "; ".join(
        f"track {tid}: " + ", ".join(f"{s} {a}–{b}" for s, a, b in runs)
        for tid, runs in _runs(doc).items()
    )
    assert words in label and f"parameters changed at frame {', '.join(map(str, changed))}" in label
    # The parameter change's tick (yellow) sits above its frame's cell.
    data = page.eval_on_selector("#timeline", "c => ({...c.dataset})")
    x0, x1, frames = float(data["x0"]), float(data["x1"]), int(data["frames"])
    ratio = page.evaluate("window.devicePixelRatio")
    x = round((x0 + (changed[0] + 0.5) * (x1 - x0) / frames) * ratio)
    pixel = page.evaluate(f"""() => Array.from(document.getElementById('timeline').getContext('2d')
        .getImageData({x}, {round(4 * ratio)}, 1, 1).data)""")
    assert pixel[0] > 200 and pixel[1] > 170 and pixel[2] < 120, pixel
    page.locator("#timeline").scroll_into_view_if_needed()
    _shot(page, "review-5-timeline-lost-and-changes.png", ".timeline-wrap")
