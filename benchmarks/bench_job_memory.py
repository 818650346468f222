"""Peak memory of a local job's process (README.md#operations-and-security, `--job-memory-mb`).

Writes a clip of `--size` (default 4096x2160 and the largest accepted frame, 4096x4096) with
three moving boxes on a textured background, runs it as a local job (`LocalExecutor`, the
default preset, no memory limit) multi-target and single-target, samples the child's
/proc/PID/status while it runs and prints its VmPeak (address space, what RLIMIT_AS caps)
and VmHWM (resident), beside the limit the server derives from its default media limits:

    python benchmarks/bench_job_memory.py
    python benchmarks/bench_job_memory.py --size 1920x1080 --frames 40
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT)]

from core.params import TrackerParams  # noqa: E402
from server.executor.local import LocalExecutor  # noqa: E402
from server.executor.spec import JobSpec, VideoRef  # noqa: E402
from server.settings import Settings  # noqa: E402

BOX = (0.08, 0.12)  # a mover's width and height as fractions of the frame's


def write_clip(path: Path, width: int, height: int, frames: int) -> tuple[float, ...]:
    """Three coloured boxes crossing a textured background; returns mover 1's first box."""
    rng = np.random.default_rng(7)
    tile = rng.integers(60, 120, (height // 16 + 1, width // 16 + 1, 3), dtype=np.uint8)
    background = cv2.resize(tile, (width, height), interpolation=cv2.INTER_NEAREST)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 25.0, (width, height))
    bw, bh = int(BOX[0] * width), int(BOX[1] * height)
    colours = ((40, 40, 220), (220, 60, 40), (40, 200, 60))
    first: tuple[float, ...] = ()
    for t in range(frames):
        frame = background.copy()
        for k, colour in enumerate(colours):
            x = (
                int(0.1 * width + t * 0.6 * width / frames)
                if k != 1
                else int(0.8 * width - t * 0.5 * width / frames)
            )
            y = int((0.2 + 0.25 * k) * height)
            frame[y : y + bh, x : x + bw] = colour
            if t == 0 and k == 0:
                first = (float(x), float(y), float(bw), float(bh))
        writer.write(frame)
    writer.release()
    return first


def _status(pid: int) -> dict[str, int]:
    values: dict[str, int] = {}
    try:
        with open(f"/proc/{pid}/status") as handle:
            for line in handle:
                key, _, rest = line.partition(":")
                if key in ("VmPeak", "VmHWM"):
                    values[key] = int(rest.split()[0]) * 1024
    except OSError:
        pass
    return values


def measure(executor: LocalExecutor, clip: Path, init: tuple[float, ...] | None) -> dict[str, Any]:
    peak: dict[str, int] = {"VmPeak": 0, "VmHWM": 0}
    pid: list[int] = []
    done = threading.Event()

    def sample() -> None:
        while not done.is_set():
            if pid:
                for key, value in _status(pid[0]).items():
                    peak[key] = max(peak[key], value)
            time.sleep(0.02)

    def on_event(event: dict[str, Any]) -> None:
        if event.get("type") == "started":
            pid.append(int(event["pid"]))

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    spec = JobSpec(
        f"bench-{time.monotonic_ns()}",
        VideoRef(clip.name, path=str(clip)),
        TrackerParams().to_dict(),
        None if init is None else (init[0], init[1], init[2], init[3]),
        every_frame=True,
    )
    started = time.perf_counter()
    doc = executor.run(spec, on_event)
    done.set()
    sampler.join()
    return {**peak, "frames": doc["frames_done"], "s": time.perf_counter() - started}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--size", action="append", help="WxH (repeatable)")
    parser.add_argument("--frames", type=int, default=12)
    args = parser.parse_args()
    sizes = args.size or ["4096x2160", "4096x4096"]
    settings = Settings()
    executor = LocalExecutor(workers=1)
    executor.start()
    mib = 2**20
    print(
        f"limit the server derives (--job-memory-mb default): "
        f"{settings.job_address_space_bytes / mib:.0f} MiB"
    )
    print(
        f"{'clip':>10} {'mode':>7} {'frames':>6} {'VmPeak MiB':>10} {'VmHWM MiB':>9} "
        f"{'peak/px B':>9} {'s':>6}"
    )
    with tempfile.TemporaryDirectory() as tmp:
        for size in sizes:
            width, height = (int(v) for v in size.lower().split("x"))
            clip = Path(tmp) / f"clip_{width}x{height}.mp4"
            first = write_clip(clip, width, height, args.frames)
            for mode, init in (("multi", None), ("single", first)):
                row = measure(executor, clip, init)
                print(
                    f"{size:>10} {mode:>7} {row['frames']:>6} {row['VmPeak'] / mib:>10.0f} "
                    f"{row['VmHWM'] / mib:>9.0f} {row['VmPeak'] / (width * height):>9.1f} "
                    f"{row['s']:>6.1f}"
                )
    executor.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
