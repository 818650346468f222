"""`psotrack serve` as a real process: start it, drive it over HTTP, track a generated clip
against its known boxes, stop it with SIGINT, restart it on the same data folder."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest
from support import REPO, free_port, iou, mover_clip, serve, stop, wait_job, wait_ready

W, H, FRAMES = 320, 240, 40


def test_serve_track_stop_restart(tmp_path: Path) -> None:
    clip, scene = mover_clip(tmp_path, W, H, FRAMES, seed=7)
    gt = scene.track(1)[:, [0, 2, 3, 4, 5]]
    data_dir, port = tmp_path / "data", free_port()
    base = f"http://127.0.0.1:{port}"

    process = serve(data_dir, port)
    try:
        wait_ready(process, base)
        with httpx.Client(base_url=base, timeout=30) as client:
            jobs = client.get("/api/jobs").json()
            assert [j["sample"] for j in jobs] == ["three_movers"]  # the start-up demo

            with open(clip, "rb") as handle:
                response = client.post(
                    "/api/videos", files={"file": ("mover.mp4", handle, "video/mp4")}
                )
            assert response.status_code == 201, response.text
            video = response.json()
            assert (video["frames"], video["width"], video["height"]) == (FRAMES, W, H)

            response = client.post(
                "/api/jobs",
                json={"video_id": video["video_id"], "init": [float(v) for v in gt[0, 1:]]},
            )
            assert response.status_code == 201, response.text
            job_id = response.json()["job_id"]
            assert wait_job(client, job_id, 60.0, interval_s=0.1)["status"] == "done"
            doc = client.get(f"/api/jobs/{job_id}/results").json()
            mot = client.get(f"/api/jobs/{job_id}/results.mot").text

            hits = 0
            for frame in doc["frames"]:
                boxes = [t["box"] for t in frame["tracks"] if t["state"] == "tracked"]
                truth = gt[gt[:, 0] == frame["frame"]][0, 1:]
                hits += bool(boxes) and iou(boxes[0], truth) >= 0.5
            assert len(doc["frames"]) == FRAMES and hits >= 0.75 * FRAMES, hits

            # A job still running when the server stops: 5 fps over 40 frames takes 8 s.
            slow = client.post(
                "/api/jobs", json={"video_id": video["video_id"], "pace_fps": 5}
            ).json()
            while client.get(f"/api/jobs/{slow['job_id']}").json()["frames_done"] < 2:
                time.sleep(0.05)
            listed = client.get("/api/jobs").json()

        # A second server on the same port is refused, not moved elsewhere.
        clash = subprocess.run(
            [
                sys.executable,
                "-m",
                "server.cli",
                "serve",
                "--port",
                str(port),
                "--data-dir",
                str(tmp_path / "other"),
                "--no-viewer",
                "--no-demo",
            ],
            cwd=REPO,
            env={**os.environ, "PYTHONPATH": str(REPO)},
            capture_output=True,
            text=True,
            timeout=30,
        )
        assert clash.returncode == 2 and "already in use" in clash.stderr
    finally:
        if process.poll() is None:
            code, err = stop(process)
        else:
            code, err = process.returncode, process.stderr.read()
    assert code == 0, err
    assert "Traceback" not in err, err
    with pytest.raises(httpx.TransportError):
        httpx.get(base + "/api/health", timeout=1)

    process = serve(data_dir, port, "--no-demo")
    try:
        wait_ready(process, base)
        with httpx.Client(base_url=base, timeout=30) as client:
            relisted = {j["job_id"]: j for j in client.get("/api/jobs").json()}
            assert set(relisted) == {j["job_id"] for j in listed}
            assert relisted[job_id]["status"] == "done"
            stopped = relisted[slow["job_id"]]
            assert stopped["status"] == "failed" and stopped["error"] == "server stopped"
            partial = client.get(f"/api/jobs/{slow['job_id']}/results").json()
            assert partial["complete"] is False and 2 <= len(partial["frames"]) < FRAMES
            # The demo was running or done when the server stopped; never left 'running'.
            demo = next(j for j in relisted.values() if j["sample"] == "three_movers")
            assert demo["status"] == "done" or demo["error"] == "server stopped", demo
            assert client.get(f"/api/jobs/{job_id}/results").json() == doc
            assert client.get(f"/api/jobs/{job_id}/results.mot").text == mot
            assert client.get(f"/api/videos/{video['video_id']}").json()["frames"] == FRAMES
    finally:
        code, err = stop(process)
    assert code == 0, err


def test_non_loopback_host_needs_a_token(tmp_path: Path) -> None:
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "server.cli",
            "serve",
            "--host",
            "0.0.0.0",
            "--port",
            str(free_port()),
            "--data-dir",
            str(tmp_path),
            "--no-viewer",
            "--no-demo",
        ],
        cwd=REPO,
        env={**os.environ, "PYTHONPATH": str(REPO), "PSOTRACK_TOKEN": ""},
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert result.returncode == 2
    assert "token" in result.stderr and "PSOTRACK_TOKEN" in result.stderr


def test_token_from_the_environment_guards_the_api(tmp_path: Path) -> None:
    port = free_port()
    process = serve(
        tmp_path, port, "--no-demo", viewer_port=False, env={"PSOTRACK_TOKEN": "tok-123"}
    )
    base = f"http://127.0.0.1:{port}"
    response = None
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            try:
                response = httpx.get(base + "/api/health", timeout=1)
                break
            except httpx.TransportError:
                time.sleep(0.1)
        assert response is not None and response.status_code == 401
        ok = httpx.get(base + "/api/health", headers={"Authorization": "Bearer tok-123"}, timeout=5)
        assert ok.status_code == 200
    finally:
        code, err = stop(process)
    assert code == 0, err
