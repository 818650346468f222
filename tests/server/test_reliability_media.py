"""Hostile media (README.md#operations-and-security) against a real `psotrack serve`: decompression
bombs, broken and lying containers, a crashing decoder, the decode memory budget.

Every file is generated here, in tmp folders. Each refusal is a 4xx/503 with a detail, and the
server answers /api/health afterwards.
"""

from __future__ import annotations

import contextlib
import struct
import threading
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import cv2
import httpx
import numpy as np
import pytest
from support import assert_error, serving

from core.frames import ContainerInfo
from server.decoding import DecodeBudget, decode_cost_bytes
from server.errors import BusyError, InvalidRequestError
from server.limits import MediaLimits

BOMB_W, BOMB_H = 16000, 12000
RSS_BOUND_BYTES = 600 * 2**20


def write_mjpg(path: Path, frames: int = 10, *, w: int = 64, h: int = 48) -> Path:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (w, h))
    for i in range(frames):
        writer.write(np.full((h, w, 3), (i * 20) % 256, np.uint8))
    writer.release()
    return path


def patched_avi(
    clip: bytes,
    *,
    rate: int | None = None,
    scale: int | None = None,
    length: int | None = None,
    us_per_frame: int | None = None,
) -> bytes:
    """An AVI with its header's frame rate (strh dwRate / dwScale, avih dwMicroSecPerFrame) or
    frame count (strh dwLength, avih dwTotalFrames) overwritten: a container that lies."""
    data = bytearray(clip)
    avih, strh = data.find(b"avih"), data.find(b"strh")
    for value, offset in (
        (us_per_frame, avih + 8),
        (length, avih + 24),
        (scale, strh + 28),
        (rate, strh + 32),
        (length, strh + 40),
    ):
        if value is not None:
            struct.pack_into("<I", data, offset, value)
    return bytes(data)


@pytest.fixture(scope="session")
def bomb(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    """An MJPG AVI of one flat 16000x12000 frame: about 1.2 MB that decodes to 576 MB."""
    path = tmp_path_factory.mktemp("bomb") / "bomb.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (BOMB_W, BOMB_H))
    frame = np.full((BOMB_H, BOMB_W, 3), (40, 90, 200), np.uint8)
    writer.write(frame)
    writer.release()
    del frame
    data = path.read_bytes()
    assert len(data) < 3 * 2**20
    return data


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    return write_mjpg(tmp_path_factory.mktemp("clip") / "clip.avi").read_bytes()


@pytest.fixture(scope="module")
def fault_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("fault") / "abort-decoders"


@pytest.fixture(scope="module")
def base(tmp_path_factory: pytest.TempPathFactory, fault_file: Path) -> Iterator[str]:
    data = tmp_path_factory.mktemp("data")
    with serving(data, "--no-demo", env={"PSOTRACK_DECODE_FAULT_FILE": str(fault_file)}) as address:
        yield address


def upload(
    base: str, content: bytes, filename: str = "clip.avi", timeout_s: float = 60.0
) -> httpx.Response:
    return httpx.post(
        base + "/api/videos",
        files={"file": (filename, content, "video/x-msvideo")},
        timeout=timeout_s,
    )


def assert_healthy(base: str) -> None:
    assert httpx.get(base + "/api/health", timeout=5).status_code == 200


# Limits and budget, in-process --------------------------------------------------------


LIMITS = MediaLimits(
    max_width=4096, max_height=4096, max_pixels=4096 * 2160, max_frames=1000, max_duration_s=60.0
)


@pytest.mark.parametrize(
    ("info", "words"),
    [
        (ContainerInfo(16000, 12000, 5, 25.0, "MJPG"), ["16000x12000", "4096x4096"]),
        (ContainerInfo(4096, 4096, 5, 25.0, "MJPG"), ["16777216 pixels", str(4096 * 2160)]),
        (ContainerInfo(64, 48, 1001, 25.0, "MJPG"), ["1001 frames", "more than 1000 frames"]),
        (ContainerInfo(64, 48, 10, 0.0, "MJPG"), ["frame rate", "states 0"]),
        (ContainerInfo(64, 48, 10, 5000.0, "MJPG"), ["frame rate", "states 5000"]),
        (ContainerInfo(64, 48, 100, 1.0, "MJPG"), ["lasts 100 s", "longest accepted is 60 s"]),
    ],
)
def test_media_limits_name_the_claim_and_the_limit(info: ContainerInfo, words: list[str]) -> None:
    with pytest.raises(InvalidRequestError) as raised:
        LIMITS.check(info)
    for word in words:
        assert word in str(raised.value), (word, str(raised.value))


def test_media_limits_accept_a_clip_within_them() -> None:
    LIMITS.check(ContainerInfo(1920, 1080, 1000, 25.0, "avc1"))
    assert LIMITS.address_space_bytes > 4096 * 2160 * 3


def test_decode_budget_admits_by_bytes_and_releases() -> None:
    budget = DecodeBudget(10 * 2**20, retry_after_s=3)
    cost = decode_cost_bytes(ContainerInfo(1024, 1024, 1, 25.0, "MJPG"))  # 6 MiB
    with budget.admit(cost):
        assert budget.used_bytes == cost
        with pytest.raises(BusyError) as raised, budget.admit(cost):
            pass
        assert raised.value.retry_after_s == 3 and "decode memory budget" in str(raised.value)
    assert budget.used_bytes == 0
    with budget.admit(cost):
        pass


def test_a_decode_past_the_address_space_limit_ends_in_its_child(
    tmp_path: Path, bomb: bytes, clip: bytes
) -> None:
    # Limits that let the bomb's header through, and a child capped at 1 GiB: decoding its
    # 576 MB frame (about 2 GB of address space) fails in the child, and only there.
    from server.decoding import DecoderProcess
    from server.errors import NotAVideoError

    limits = MediaLimits(
        max_width=BOMB_W,
        max_height=BOMB_H,
        max_pixels=BOMB_W * BOMB_H,
        max_frames=10,
        max_duration_s=60.0,
    )
    budget = DecodeBudget(4 * 2**30, retry_after_s=1)
    decoder = DecoderProcess(limits=limits, budget=budget, timeout_s=60, address_space_bytes=2**30)
    (tmp_path / "bomb.avi").write_bytes(bomb)
    (tmp_path / "clip.avi").write_bytes(clip)
    with pytest.raises(NotAVideoError) as raised:
        decoder.probe(tmp_path / "bomb.avi")
    assert "not a decodable video" in str(raised.value) and "1024 MiB of address space" in str(
        raised.value
    )
    assert budget.used_bytes == 0
    assert decoder.probe(tmp_path / "clip.avi").frames == 10


# A real server -------------------------------------------------------------------------


def test_a_bomb_is_refused_from_its_header(base: str, bomb: bytes) -> None:
    assert_error(upload(base, bomb, "bomb.avi"), 422, f"{BOMB_W}x{BOMB_H}", "4096x4096")
    assert_healthy(base)


def test_a_bomb_whose_avi_header_lies_is_refused_with_its_real_size(base: str, bomb: bytes) -> None:
    # FFmpeg reads the size from the first JPEG's header (SOF), not from the AVI's.
    data = bytearray(bomb)
    avih, strf = data.find(b"avih"), data.find(b"strf")
    struct.pack_into("<II", data, avih + 40, 640, 480)
    struct.pack_into("<ii", data, strf + 12, 640, 480)
    assert_error(upload(base, bytes(data), "bomb.avi"), 422, f"{BOMB_W}x{BOMB_H}")
    assert_healthy(base)


def test_a_frame_that_grows_mid_clip_is_decoded_outside_the_server(
    tmp_path: Path, bomb: bytes
) -> None:
    # A raw MJPEG stream: three 64x48 JPEGs, the bomb's 16000x12000 JPEG, one more 64x48. The
    # header check sees 64x48; the big frame is decoded (about 300 MB) in the child, which OpenCV
    # scales to the first frame's size, so the clip is accepted, and the server never holds it.
    small = cv2.imencode(".jpg", np.full((48, 64, 3), 100, np.uint8))[1].tobytes()
    movi = bomb.find(b"movi")
    big = bomb[bomb.find(b"\xff\xd8", movi) : bomb.rfind(b"\xff\xd9") + 2]
    started: list[int] = []
    with serving(
        tmp_path, "--no-demo", on_start=lambda process: started.append(process.pid)
    ) as address:
        response = upload(address, small * 3 + big + small, "grow.mjpeg")
        assert response.status_code == 201, response.text
        assert (response.json()["width"], response.json()["height"], response.json()["frames"]) == (
            64,
            48,
            5,
        )
        assert _peak_rss_bytes(started[0]) < 300 * 2**20
        assert_healthy(address)


def _patched(clip: bytes, **fields: int) -> bytes:
    return patched_avi(clip, **fields)


@pytest.mark.parametrize(
    ("case", "status", "words"),
    [
        ("truncated", 415, ["not a decodable video"]),
        ("garbage", 415, ["not a decodable video"]),
        ("png_as_mp4", 415, ["single image", "64x48"]),
        ("absurd_fps", 422, ["frame rate", "states 2.14748e+09"]),
        ("glacial_fps", 422, ["lasts", "longest accepted"]),
        ("claims_2e9_frames", 422, ["2000000000 frames", "more than 100000 frames"]),
    ],
)
def test_hostile_files_are_refused_and_the_server_carries_on(
    base: str, clip: bytes, case: str, status: int, words: list[str]
) -> None:
    content = {
        "truncated": clip[: len(clip) // 3],
        "garbage": np.random.default_rng(16).integers(0, 256, 64 * 1024, dtype=np.uint8).tobytes(),
        "png_as_mp4": cv2.imencode(".png", np.zeros((48, 64, 3), np.uint8))[1].tobytes(),
        "absurd_fps": _patched(clip, rate=4_000_000_000, scale=1, us_per_frame=1),
        "glacial_fps": _patched(clip, rate=1, scale=100_000),
        "claims_2e9_frames": _patched(clip, length=2_000_000_000),
    }[case]
    assert_error(
        upload(base, content, "clip.mp4" if case == "png_as_mp4" else "clip.avi"), status, *words
    )
    assert_healthy(base)
    assert upload(base, clip).status_code == 201  # and the next good upload is accepted


def test_frames_beyond_the_containers_claim_are_counted_against_the_limit(
    tmp_path: Path, clip: bytes
) -> None:
    # The header says 3 frames, 10 decode; with --max-video-frames 5 the decode stops at the sixth.
    with serving(tmp_path, "--no-demo", "--max-video-frames", "5") as address:
        assert_error(upload(address, patched_avi(clip, length=3)), 422, "more than 5 frames")
        assert_healthy(address)


def test_a_claimed_frame_count_within_the_limit_is_replaced_by_the_decoded_one(
    base: str, clip: bytes
) -> None:
    response = upload(base, patched_avi(clip, length=50_000))
    assert response.status_code == 201, response.text
    assert response.json()["frames"] == 10


def test_an_unknown_codec_is_refused(base: str, clip: bytes) -> None:
    data = bytearray(clip)
    strh, strf = data.find(b"strh"), data.find(b"strf")
    data[strh + 12 : strh + 16] = b"ZZZZ"  # strh fccHandler
    data[strf + 24 : strf + 28] = b"ZZZZ"  # BITMAPINFOHEADER biCompression
    assert_error(upload(base, bytes(data)), 415, "not a decodable video", "container or codec")
    assert_healthy(base)


def test_a_zero_fps_header_is_read_as_ffmpegs_default(base: str, clip: bytes) -> None:
    response = upload(base, patched_avi(clip, rate=0, us_per_frame=0))
    assert response.status_code == 201, response.text
    assert response.json()["fps"] > 0 and response.json()["frames"] == 10


def test_a_crashing_decoder_ends_only_its_request(base: str, clip: bytes, fault_file: Path) -> None:
    fault_file.touch()
    try:
        assert_error(upload(base, clip), 415, "not a decodable video", "crashed", "SIGABRT")
        assert_healthy(base)
    finally:
        fault_file.unlink()
    response = upload(base, clip)
    assert response.status_code == 201, response.text
    video_id = response.json()["video_id"]
    assert httpx.get(f"{base}/api/videos/{video_id}/frames/0", timeout=10).status_code == 200


def test_a_crashing_frame_decoder_ends_only_its_request(
    base: str, clip: bytes, fault_file: Path
) -> None:
    response = upload(base, clip)
    assert response.status_code == 201, response.text
    frame = f"{base}/api/videos/{response.json()['video_id']}/frames/"
    assert httpx.get(frame + "1", timeout=10).status_code == 200
    fault_file.touch()
    try:
        assert_error(
            httpx.get(frame + "2", timeout=10), 502, "frame decoder crashed", "SIGABRT", "restarted"
        )
        assert_healthy(base)
    finally:
        fault_file.unlink()
    for index in (2, 3, 9):  # a new worker answers
        answer = httpx.get(frame + str(index), timeout=10)
        assert answer.status_code == 200 and answer.content[:2] == b"\xff\xd8"
    assert_error(httpx.get(frame + "10", timeout=10), 404, "frame index")


def test_decodes_over_the_memory_budget_get_503_with_retry_after(
    tmp_path: Path, clip: bytes
) -> None:
    # 64x48x3x2 bytes = 18 KiB per decode; a budget of 10 KiB admits none.
    with serving(tmp_path, "--no-demo", "--decode-memory-mb", "0.01") as address:
        response = upload(address, clip)
        assert_error(response, 503, "decode memory budget")
        assert int(response.headers["retry-after"]) >= 1
        assert_healthy(address)
        sample = httpx.get(address + "/api/samples", timeout=10).json()[0]
        frame = httpx.get(f"{address}/api/videos/{sample['video_id']}/frames/0", timeout=10)
        assert_error(frame, 503, "decode memory budget")
        assert "retry-after" in frame.headers


def _peak_rss_bytes(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) * 1024
    raise AssertionError("no VmHWM")


def test_six_concurrent_bombs_cost_the_server_little(tmp_path: Path, bomb: bytes) -> None:
    import psutil

    started: list[int] = []
    with serving(
        tmp_path, "--no-demo", on_start=lambda process: started.append(process.pid)
    ) as address:
        server = psutil.Process(started[0])
        peak_tree = [0]
        stop = threading.Event()

        def sample() -> None:  # RSS of the server plus its children (decoders, forkserver)
            while not stop.is_set():
                total = 0
                for process in [server, *server.children(recursive=True)]:
                    with contextlib.suppress(psutil.Error):
                        total += process.memory_info().rss
                peak_tree[0] = max(peak_tree[0], total)
                time.sleep(0.01)

        sampler = threading.Thread(target=sample, daemon=True)
        sampler.start()
        try:
            with ThreadPoolExecutor(6) as pool:
                answers = list(pool.map(lambda i: upload(address, bomb, f"bomb{i}.avi"), range(6)))
        finally:
            stop.set()
            sampler.join()
        for answer in answers:
            assert answer.status_code in (422, 503), answer.text
            assert answer.json()["detail"]
            if answer.status_code == 503:
                assert "retry-after" in answer.headers
        assert any(
            a.status_code == 422 and f"{BOMB_W}x{BOMB_H}" in a.json()["detail"] for a in answers
        )
        assert_healthy(address)
        assert _peak_rss_bytes(server.pid) < RSS_BOUND_BYTES
        assert peak_tree[0] < RSS_BOUND_BYTES, (
            f"server + children peaked at {peak_tree[0] / 2**20:.0f} MiB"
        )
