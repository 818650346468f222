"""Playback of a job's frames in the web UI, in headless Chromium against a real `psotrack serve`.

    python benchmarks/bench_player.py [--seconds 4] [--frames 300] [--rates 15,25,50] [--repeats 1]

For a generated 640x480 clip encoded at each rate, a finished job is opened at
`#job=...&frame=0` and played (Space) for --seconds, twice: "cold" (nothing fetched yet)
and "warm" (the same frames again, from the browser's cache). The page's player counts the
frames it actually draws (published on the frame canvas as `data-play-stats` when a play stops;
the page is driven only through its DOM: Home, Space). Prints a table: frames drawn
per second against the clip's rate, stalls (gaps over two frame intervals), the worst gap,
and, as context, the server's time to serve one JPEG frame (sequential GETs). With
--repeats N each row is the best of N plays (fewest stalls, then most frames), as the
numbers depend on what else the machine is doing (its load average is printed).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO), str(REPO / "tests")]  # run from a checkout; tests/support.py

from support import CHROMIUM, CHROMIUM_ARGS, free_port, serve, stop, wait_ready  # noqa: E402

from core.synth import occlusion_scene, render_scene, write_video  # noqa: E402


def start_server(data_dir: Path, with_viewer: bool) -> tuple[subprocess.Popen, str]:
    port = free_port()
    # With the viewer: the start-up demo loops and the page shows the viser viewer (software
    # WebGL here) beside the player, as on a first visit; without: the player alone.
    process = serve(
        data_dir,
        port,
        *([] if with_viewer else ["--no-demo"]),
        viewer_port=with_viewer,
        viewer=with_viewer,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    base = f"http://127.0.0.1:{port}"
    wait_ready(process, base)
    return process, base


def finished_job(base: str, path: Path, init: list[float]) -> tuple[str, str]:
    video = httpx.post(
        f"{base}/api/videos",
        files={"file": (path.name, path.read_bytes(), "video/mp4")},
        timeout=120,
    ).json()
    job_id = httpx.post(
        f"{base}/api/jobs", json={"video_id": video["video_id"], "init": init}
    ).json()["job_id"]
    while httpx.get(f"{base}/api/jobs/{job_id}").json()["status"] in ("queued", "running"):
        time.sleep(0.1)
    return video["video_id"], job_id


def jpeg_ms(base: str, video_id: str, frames: int) -> float:
    times = []
    with httpx.Client() as client:
        for index in range(0, frames, max(1, frames // 40)):
            started = time.perf_counter()
            client.get(f"{base}/api/videos/{video_id}/frames/{index}").raise_for_status()
            times.append(1000 * (time.perf_counter() - started))
    return statistics.median(times)


def play(page, seconds: float, number: int) -> dict:
    """The `number`-th play of this page: from frame 0 for `seconds`, then its stats."""
    page.click("#results-title")  # keys go to the page, not to a control
    page.keyboard.press("Home")
    page.wait_for_selector("#frame-canvas[data-frame='0']")
    page.keyboard.press("Space")
    page.wait_for_timeout(int(seconds * 1000))
    page.keyboard.press("Space")
    page.wait_for_function(
        "n => { const s = document.getElementById('frame-canvas').dataset.playStats;"
        " return s && JSON.parse(s).play === n; }",
        arg=number,
    )
    return json.loads(page.get_attribute("#frame-canvas", "data-play-stats"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=4.0, help="play time per run")
    parser.add_argument("--frames", type=int, default=300, help="frames of the generated clip")
    parser.add_argument(
        "--rates", default="15,25,50", help="clip frame rates to try (comma separated)"
    )
    parser.add_argument("--repeats", type=int, default=1, help="plays per row; the best is shown")
    parser.add_argument(
        "--with-viewer",
        action="store_true",
        help="serve the looping demo and the viewer (its iframe renders beside the player)",
    )
    args = parser.parse_args()
    from playwright.sync_api import sync_playwright

    spec = occlusion_scene(640, 480, args.frames)
    scene = render_scene(spec, seed=3)
    init = [float(v) for v in scene.gt[scene.gt[:, 0] == 0][0][2:6]]
    rows = []
    with tempfile.TemporaryDirectory() as tmp, sync_playwright() as playwright:
        process, base = start_server(Path(tmp) / "data", args.with_viewer)
        browser = playwright.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        try:
            for rate in (float(r) for r in args.rates.split(",")):
                path = write_video(Path(tmp) / f"clip{rate:g}.mp4", scene.frames, rate)
                video_id, job_id = finished_job(base, path, init)
                serve_ms = jpeg_ms(base, video_id, args.frames)
                seconds = min(
                    args.seconds, (args.frames - 10) / rate
                )  # do not run off the clip's end
                plays: dict[str, list[dict]] = {"cold": [], "warm": []}
                for _ in range(args.repeats):  # a fresh browser context (empty cache) each time
                    # With the viewer, a window tall enough to show it on screen beside the player
                    # (an iframe out of view is not loaded, or not drawn).
                    tall = 2600 if args.with_viewer else 900
                    context = browser.new_context(viewport={"width": 1280, "height": tall})
                    page = context.new_page()
                    page.goto(f"{base}/#job={job_id}&frame=0")
                    page.wait_for_selector("#frame-canvas[data-frame='0']", timeout=30_000)
                    if args.with_viewer:
                        page.wait_for_selector("#viewer-frame-wrap iframe", state="visible")
                        page.wait_for_timeout(4000)  # the viser client loads and starts drawing
                    plays["cold"].append(play(page, seconds, 1))
                    plays["warm"].append(play(page, seconds, 2))  # the same frames, from the cache
                    context.close()
                for label, runs in plays.items():
                    best = min(runs, key=lambda s: (s["stalls"], -s["drawn"]))
                    rows.append((rate, label, best, serve_ms))
        finally:
            browser.close()
            stop(process, 15, check=False)

    load = ", ".join(f"{v:.1f}" for v in os.getloadavg())
    print(
        f"Playback of a 640x480 job in headless Chromium (frames drawn by the page's player); "
        f"{os.cpu_count()} CPUs, load average {load}, best of {args.repeats}"
        f"{', demo looping and viewer shown' if args.with_viewer else ''}"
    )
    print()
    print(
        "| clip fps | run  | frames drawn | over s | drawn fps | drawn / clip "
        "| stalls (> 2 intervals) | worst gap ms | page draw ms | JPEG ms (server, median) |"
    )
    print("|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for rate, label, s, serve_ms in rows:
        print(
            f"| {rate:g} | {label} | {s['drawn']} | {s['seconds']:.2f} | {s['fps']:.1f} "
            f"| {s['fps'] / rate:.2f} | "
            f"{s['stalls']} | {s['worstGapMs']} | {s['drawMs']:.1f} | {serve_ms:.1f} |"
        )


if __name__ == "__main__":
    main()
