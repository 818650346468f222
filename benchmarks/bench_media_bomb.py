"""Peak memory of a `psotrack serve` under concurrent decompression-bomb uploads
(README.md#operations-and-security).

Writes an MJPG AVI of flat 16000x12000 frames (a few MB that decode to 576 MB each), starts a
server from `--repo` (this checkout by default; pass an exported older commit to compare) on
127.0.0.1 with a tmp data folder, posts the bomb `--uploads` times at once, and prints every
answer, the server's VmHWM and the sampled peak RSS of the server plus its children:

    python benchmarks/bench_media_bomb.py --uploads 6 --frames 5
    git archive HEAD~1 | tar -x -C /tmp/before && \
        python benchmarks/bench_media_bomb.py --repo /tmp/before
"""

from __future__ import annotations

import argparse
import contextlib
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import cv2
import httpx
import numpy as np
import psutil

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]  # run from a checkout; tests/support.py

from support import free_port, serve, wait_ready  # noqa: E402


def write_bomb(path: Path, frames: int, w: int = 16000, h: int = 12000) -> Path:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (w, h))
    frame = np.full((h, w, 3), (40, 90, 200), np.uint8)
    for _ in range(frames):
        writer.write(frame)
    writer.release()
    return path


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repo", default=str(ROOT), help="checkout whose server is measured")
    parser.add_argument("--uploads", type=int, default=6)
    parser.add_argument("--frames", type=int, default=5, help="16000x12000 frames in the bomb")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        bomb = write_bomb(Path(tmp) / "bomb.avi", args.frames)
        content = bomb.read_bytes()
        port = free_port()
        # The measured checkout's server (`--repo`), with its own code on PYTHONPATH.
        process = serve(
            Path(tmp) / "data",
            port,
            "--no-demo",
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            repo=Path(args.repo),
        )
        base = f"http://127.0.0.1:{port}"
        try:
            wait_ready(process, base)
            server = psutil.Process(process.pid)
            peak = [0]
            stop = threading.Event()

            def sample() -> None:
                while not stop.is_set():
                    total = 0
                    for child in [server, *server.children(recursive=True)]:
                        with contextlib.suppress(psutil.Error):
                            total += child.memory_info().rss
                    peak[0] = max(peak[0], total)
                    time.sleep(0.01)

            sampler = threading.Thread(target=sample, daemon=True)
            sampler.start()
            started = time.monotonic()
            with ThreadPoolExecutor(args.uploads) as pool:
                answers = list(
                    pool.map(
                        lambda i: httpx.post(
                            base + "/api/videos",
                            files={"file": (f"b{i}.avi", content)},
                            timeout=300,
                        ),
                        range(args.uploads),
                    )
                )
            elapsed_s = time.monotonic() - started
            stop.set()
            sampler.join()
            healthy = httpx.get(base + "/api/health", timeout=5).status_code == 200
            hwm_kb = next(
                int(line.split()[1])
                for line in Path(f"/proc/{process.pid}/status").read_text().splitlines()
                if line.startswith("VmHWM:")
            )
            print(
                f"bomb: {len(content) / 2**20:.1f} MiB, {args.frames} frames of 16000x12000; "
                f"{args.uploads} uploads at once in {elapsed_s:.1f} s"
            )
            for answer in answers:
                print(f"  {answer.status_code} {answer.json().get('detail', '')[:110]}")
            print(f"healthy after: {healthy}")
            print(
                f"server VmHWM: {hwm_kb / 1024:.0f} MiB; server + children peak RSS (sampled): "
                f"{peak[0] / 2**20:.0f} MiB"
            )
        finally:
            process.terminate()
            process.wait(timeout=20)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
