"""A local job's process runs under RLIMIT_AS (`--job-memory-mb`, README's security section): the
sizing from the media limits, the flag, and a real `psotrack serve` whose over-limit job fails
alone, naming the limit, while another job on the same server is tracked to its end."""

from __future__ import annotations

from pathlib import Path

import cv2
import httpx
import numpy as np
import pytest
from support import mover_clip, serving, wait_job

from server.cli import build_parser
from server.limits import MediaLimits
from server.serve_cmd import build_settings
from server.settings import Settings

MIB = 2**20
# VmPeak of a job's process on a 4096x4096 clip, default preset, multi-target (the larger of
# multi and single), measured with `python benchmarks/bench_job_memory.py`.
MEASURED_PEAK_4096x4096 = 1228 * MIB
# A job's process before its first frame (the forkserver's imports), same benchmark at 320x240.
MEASURED_PEAK_320x240 = 606 * MIB


def parse_serve_args(*argv: str):
    return build_parser().parse_args(["serve", *argv])


def limits(max_pixels: int) -> MediaLimits:
    return MediaLimits(
        max_width=4096, max_height=4096, max_pixels=max_pixels, max_frames=10, max_duration_s=10
    )


def test_the_job_limit_is_the_decoders_plus_the_trackers_frames() -> None:
    largest = limits(4096 * 4096)
    # 1 GiB of base, then 4 BGR frames for the decoder and 16 for the tracker: 20 x 48 MiB.
    assert largest.job_address_space_bytes == 1024 * MIB + 20 * 48 * MIB
    assert largest.job_address_space_bytes - largest.address_space_bytes == 16 * 48 * MIB
    # The margin over the measured peak of the largest accepted frame, and over a small clip's.
    assert largest.job_address_space_bytes >= 1.5 * MEASURED_PEAK_4096x4096
    assert limits(320 * 240).job_address_space_bytes >= 1.5 * MEASURED_PEAK_320x240
    # It follows the pixel limit: a quarter of the pixels, a quarter of the per-frame part.
    quarter = limits(2048 * 2048)
    assert quarter.job_address_space_bytes == 1024 * MIB + 20 * 12 * MIB


def test_the_flag_sets_overrides_or_removes_the_limit(tmp_path: Path) -> None:
    derived = build_settings(parse_serve_args("--data-dir", str(tmp_path)), {})
    assert derived.job_memory_bytes is None
    assert derived.job_address_space_bytes == derived.media_limits.job_address_space_bytes
    smaller = build_settings(
        parse_serve_args(
            "--data-dir",
            str(tmp_path),
            "--max-video-size",
            "1920x1080",
            "--max-video-pixels",
            str(1920 * 1080),
        ),
        {},
    )
    assert smaller.job_address_space_bytes == 1024 * MIB + 1920 * 1080 * 3 * 20
    given = build_settings(parse_serve_args("--job-memory-mb", "700"), {})
    assert given.job_address_space_bytes == 700 * MIB
    assert build_settings(parse_serve_args("--job-memory-mb", "0"), {}).job_address_space_bytes == 0
    with pytest.raises(ValueError, match="--job-memory-mb"):
        build_settings(parse_serve_args("--job-memory-mb", "-5"), {})
    with pytest.raises(ValueError, match="job_memory_bytes"):
        Settings(job_memory_bytes=-1)


def write_large_clip(path: Path, side: int = 4096, frames: int = 3) -> Path:
    """A few frames of the largest accepted size (flat, so the file stays small)."""
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 25.0, (side, side))
    frame = np.full((side, side, 3), 90, np.uint8)
    for i in range(frames):
        frame[200 + 40 * i : 600 + 40 * i, 300:700] = (30, 30, 220)
        writer.write(frame)
    writer.release()
    return path


# Between a small clip's peak (about 600 MiB, MEASURED_PEAK_320x240) and a 4096x4096 one's
# (about 1230 MiB): the large job must fail, the small one must not.
TIGHT_MB = 850


def test_a_job_over_its_memory_limit_fails_alone(tmp_path: Path) -> None:
    large = write_large_clip(tmp_path / "large.mp4")
    small, _ = mover_clip(tmp_path, frames=40)
    data = tmp_path / "data"
    data.mkdir()
    flags = ("--no-demo", "--workers", "2", "--job-memory-mb", str(TIGHT_MB))
    with serving(data, *flags) as base, httpx.Client(base_url=base, timeout=60) as client:
        ids = {}
        for name, path in (("large", large), ("small", small)):
            with path.open("rb") as handle:
                response = client.post(
                    "/api/videos", files={"file": (path.name, handle, "video/mp4")}
                )
            assert response.status_code == 201, response.text
            ids[name] = response.json()["video_id"]
        jobs = {
            name: client.post("/api/jobs", json={"video_id": video_id}).json()["job_id"]
            for name, video_id in ids.items()
        }
        over = wait_job(client, jobs["large"], 90)
        assert over["status"] == "failed", over
        assert "ran out of memory" in over["error"], over
        assert f"{TIGHT_MB} MiB" in over["error"] and "--job-memory-mb" in over["error"]
        assert str(data) not in over["error"]  # no server path in what clients see
        # It failed on its first frame: like any job that fails before one, it has no results
        # (409); one that fails later keeps its frames so far (the same path as a crash's).
        partial = client.get(f"/api/jobs/{jobs['large']}/results")
        if over["frames_done"] == 0:
            assert partial.status_code == 409, partial.text
        else:
            assert partial.json()["complete"] is False
        assert client.get("/api/health").status_code == 200

        under = wait_job(client, jobs["small"], 90)
        assert under["status"] == "done", under
        doc = client.get(f"/api/jobs/{jobs['small']}/results").json()
        assert doc["complete"] is True and len(doc["frames"]) == 40
        again = client.post("/api/jobs", json={"video_id": ids["small"]}).json()["job_id"]
        assert wait_job(client, again, 60)["status"] == "done"
        assert client.get("/api/health").status_code == 200
