"""Playback of a job's frames in the web UI, in headless Chromium against a real `psotrack serve`.

    python benchmarks/bench_player.py [--seconds 4] [--frames 300] [--rates 25,50,100] [--repeats 1]

For a generated 640x480 clip encoded at each rate, a finished job is opened at
`#job=...&frame=0` and played (Space) for --seconds, twice: "cold" (nothing fetched yet)
and "warm" (the same frames again, from the browser's cache). The page's player counts the
frames it actually draws (`window.psotrackPlayer.stats()`). Prints a table: frames drawn
per second against the clip's rate, stalls (gaps over two frame intervals), the worst gap,
and, as context, the server's time to serve one JPEG frame (sequential GETs). With
--repeats N each row is the best of N plays (fewest stalls, then most frames), as the
numbers depend on what else the machine is doing (its load average is printed).
"""

from __future__ import annotations

import argparse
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


def start_server(data_dir: Path) -> tuple[subprocess.Popen, str]:
    port = free_port()
    process = serve(
        data_dir,
        port,
        "--no-demo",
        viewer_port=False,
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


def play(page, seconds: float) -> dict:
    page.evaluate("window.psotrackPlayer.seek(0)")
    page.wait_for_selector("#frame-canvas[data-frame='0']")
    page.click("#results-title")
    page.keyboard.press("Space")
    page.wait_for_timeout(int(seconds * 1000))
    stats = page.evaluate("window.psotrackPlayer.stats()")
    page.keyboard.press("Space")
    return stats


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=4.0, help="play time per run")
    parser.add_argument("--frames", type=int, default=300, help="frames of the generated clip")
    parser.add_argument(
        "--rates", default="25,50,100", help="clip frame rates to try (comma separated)"
    )
    parser.add_argument("--repeats", type=int, default=1, help="plays per row; the best is shown")
    args = parser.parse_args()
    from playwright.sync_api import sync_playwright

    spec = occlusion_scene(640, 480, args.frames)
    scene = render_scene(spec, seed=3)
    init = [float(v) for v in scene.gt[scene.gt[:, 0] == 0][0][2:6]]
    rows = []
    with tempfile.TemporaryDirectory() as tmp, sync_playwright() as playwright:
        process, base = start_server(Path(tmp) / "data")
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
                    context = browser.new_context(viewport={"width": 1280, "height": 900})
                    page = context.new_page()
                    page.goto(f"{base}/#job={job_id}&frame=0")
                    page.wait_for_selector("#frame-canvas[data-frame='0']", timeout=30_000)
                    plays["cold"].append(play(page, seconds))
                    plays["warm"].append(play(page, seconds))  # the same frames, from the cache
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
