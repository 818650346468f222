"""Decoding untrusted media outside the server process, under limits and a memory budget.

An upload is probed in a child process (multiprocessing 'forkserver', cv2 preloaded) whose
address space is capped with RLIMIT_AS. The child first reads the container's claims
(`core.frames.probe_container`, no frame decoded) and sends them; the server checks them
against `MediaLimits` (422) and admits the decode against the `DecodeBudget` (503 +
Retry-After) before the child is told to decode. A child that crashes, runs out of memory or
overruns its time ends that request only.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import resource
import signal
import threading
from dataclasses import dataclass
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

from core.frames import ContainerInfo, VideoError, open_frames, probe_container

from .errors import BusyError, InvalidRequestError, NotAVideoError, ServerError
from .limits import MediaLimits

log = logging.getLogger(__name__)

# A decoder holds its own frame and OpenCV's BGR copy of it at least.
FRAMES_IN_FLIGHT = 2


def decode_cost_bytes(info: ContainerInfo) -> int:
    """Decoded bytes a decode of `info` holds at once: width x height x 3 x frames in flight."""
    return info.pixels * 3 * FRAMES_IN_FLIGHT


class DecodeBudget:
    """Decoded bytes admitted at once; a decode that does not fit is refused, not queued."""

    def __init__(self, capacity_bytes: int, *, retry_after_s: int) -> None:
        self.capacity_bytes = capacity_bytes
        self.retry_after_s = retry_after_s
        self._used = 0
        self._lock = threading.Lock()

    @property
    def used_bytes(self) -> int:
        with self._lock:
            return self._used

    @contextlib.contextmanager
    def admit(self, cost_bytes: int) -> Any:
        """Hold `cost_bytes` of the budget for the `with` block; BusyError (503) when they do not
        fit."""
        with self._lock:
            if self._used + cost_bytes > self.capacity_bytes:
                used = self._used
                raise BusyError(
                    f"decoding this video needs {cost_bytes / 2**20:.0f} MiB of the decode "
                    f"memory budget; {used / 2**20:.0f} of {self.capacity_bytes / 2**20:.0f} MiB "
                    f"are in use; retry in {self.retry_after_s} s",
                    retry_after_s=self.retry_after_s,
                )
            self._used += cost_bytes
        try:
            yield
        finally:
            with self._lock:
                self._used -= cost_bytes


@dataclass(frozen=True)
class ProbedVideo:
    """An upload's container claims and its decoded frame count."""

    frames: int
    width: int
    height: int
    fps: float
    codec: str


_context_lock = threading.Lock()
_context: Any = None


def _mp_context() -> Any:
    global _context  # one forkserver per process, started at first use (not at import)
    with _context_lock:
        if _context is None:
            context = multiprocessing.get_context("forkserver")
            # One forkserver serves the decoders and the job processes (server.executor.local),
            # whichever starts it: the job environment module first, before numpy.
            context.set_forkserver_preload(
                ["server.executor.child_env", "cv2", "numpy", "core.frames"]
            )
            _context = context
        return _context


class DecoderProcess:
    """Runs `probe` for one file in a child process; one instance per request."""

    def __init__(
        self,
        *,
        limits: MediaLimits,
        budget: DecodeBudget,
        timeout_s: float,
        fault_file: Path | None = None,
        address_space_bytes: int | None = None,
    ) -> None:
        self.limits = limits
        self.budget = budget
        self.timeout_s = timeout_s
        self.fault_file = fault_file
        # RLIMIT_AS of the child; sized from the limits unless given (tests).
        self.address_space_bytes = address_space_bytes or limits.address_space_bytes

    def probe(self, path: Path) -> ProbedVideo:
        """Check the container's claims, then decode every frame to count them.

        Raises InvalidRequestError (422) past a limit, BusyError (503) over the budget,
        NotAVideoError (415) for a file that does not decode or a decoder that crashes.
        """
        parent_end, child_end = _mp_context().Pipe()
        process = _mp_context().Process(
            target=_probe_child,
            name="psotrack-decode",
            daemon=True,
            args=(
                child_end,
                str(path),
                self.address_space_bytes,
                self.limits.max_frames,
                str(self.fault_file) if self.fault_file else None,
            ),
        )
        process.start()
        child_end.close()
        try:
            kind, value = self._receive(parent_end, process)
            if kind != "header":
                raise AssertionError(f"unexpected message {kind!r} from the decoder")
            info: ContainerInfo = value
            self.limits.check(info)
            with self.budget.admit(decode_cost_bytes(info)):
                parent_end.send("decode")
                kind, value = self._receive(parent_end, process)
            if kind != "frames":
                raise AssertionError(f"unexpected message {kind!r} from the decoder")
            if info.frames == 0 and value == 1:  # image2's claims: no count, one frame
                raise NotAVideoError(
                    f"not a decodable video: the upload is a single image "
                    f"({info.codec or 'unknown codec'}, {info.width}x{info.height})"
                )
            return ProbedVideo(int(value), info.width, info.height, info.fps, info.codec)
        finally:
            parent_end.close()
            process.join(timeout=1.0)
            if process.is_alive():
                process.kill()
                process.join()

    def _receive(self, connection: Connection, process: Any) -> tuple[str, Any]:
        if not connection.poll(self.timeout_s):
            process.kill()
            raise NotAVideoError(
                f"not a decodable video: the decoder did not finish within {self.timeout_s:g} s"
            )
        try:
            kind, value = connection.recv()
        except (EOFError, OSError):
            process.join(timeout=5.0)
            raise NotAVideoError(
                f"not a decodable video: the decoder {_death(process.exitcode)}"
            ) from None
        if kind == "error":
            raise NotAVideoError(f"not a decodable video: {value}")
        if kind == "limit":
            raise InvalidRequestError(value)
        if kind == "memory":
            raise NotAVideoError(
                f"not a decodable video: the decoder ran out of memory (its limit is "
                f"{self.address_space_bytes / 2**20:.0f} MiB of address space)"
            )
        return kind, value


def _death(exitcode: int | None) -> str:
    if exitcode is not None and exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        return f"crashed ({name})"
    return f"stopped without an answer (exit code {exitcode})"


def _probe_child(
    connection: Connection,
    path: str,
    address_space_bytes: int,
    max_frames: int,
    fault_file: str | None,
) -> None:
    """The child's side: cap the address space, send the header, decode when told to."""
    resource.setrlimit(resource.RLIMIT_AS, (address_space_bytes, address_space_bytes))
    if fault_file is not None and os.path.exists(fault_file):
        os.abort()  # test hook: a decoder that crashes on a crafted file
    try:
        try:
            info = probe_container(path)
        except VideoError as error:
            connection.send(("error", _without_path(str(error), path)))
            return
        connection.send(("header", info))
        if connection.recv() != "decode":
            return
        frames = 0
        for _ in open_frames(path):
            frames += 1
            if frames > max_frames:
                connection.send(
                    ("limit", f"video has more than {max_frames} frames, the most accepted")
                )
                return
        if frames == 0:
            connection.send(("error", f"no frame could be decoded{_within(address_space_bytes)}"))
            return
        connection.send(("frames", frames))
    except (EOFError, BrokenPipeError):  # the server gave up on this request
        return
    except VideoError as error:  # FFmpeg reports an allocation it was refused as a failed read
        connection.send(("error", _without_path(str(error), path) + _within(address_space_bytes)))
    except MemoryError:
        connection.send(("memory", None))
    except Exception as error:  # cv2.error for an allocation refused under RLIMIT_AS, among others
        text = str(error)
        if "memory" in text.lower() or "alloc" in text.lower():
            connection.send(("memory", None))
        else:
            connection.send(("error", f"the decoder failed: {_without_path(text, path)[:300]}"))


def _within(address_space_bytes: int) -> str:
    return f" within the decoder's {address_space_bytes / 2**20:.0f} MiB of address space"


def _without_path(text: str, path: str) -> str:
    return text.replace(f"{path}: ", "").replace(path, "the upload")


# Frames served to the player -----------------------------------------------------------

# Decoded frames a frame worker keeps per open reader (a player's slightly out-of-order
# prefetch is answered from them), in bytes; and readers it keeps open.
_FRAME_CACHE_BYTES = 64 * 2**20
_READERS_KEPT = 2


class DecoderCrashedError(ServerError):
    """A decoding child died (a crash, or killed over its memory or time limit)."""

    status_code = 502


class FrameWorker:
    """One long-lived child process that decodes frames and encodes them as JPEG, under
    RLIMIT_AS. Requests are served one at a time; a child that dies fails the request it was
    serving (502) and is started again for the next one. Thread-safe."""

    def __init__(
        self,
        *,
        limits: MediaLimits,
        budget: DecodeBudget,
        timeout_s: float,
        fault_file: Path | None = None,
    ) -> None:
        self.limits = limits
        self.budget = budget
        self.timeout_s = timeout_s
        self.fault_file = fault_file
        self.address_space_bytes = limits.address_space_bytes + _FRAME_CACHE_BYTES * _READERS_KEPT
        self._lock = threading.Lock()
        self._process: Any = None
        self._connection: Connection | None = None

    def jpeg(self, path: Path, index: int, *, width: int, height: int, quality: int) -> bytes:
        """Frame `index` of the video file at `path` (width x height, as probed) as JPEG bytes.

        Raises BusyError (503) over the decode budget, VideoError for a frame that does not
        decode, DecoderCrashedError (502) when the child dies or overruns `timeout_s`.
        """
        cost = width * height * 3 * FRAMES_IN_FLIGHT
        with self.budget.admit(cost), self._lock:
            connection, process = self._started()
            try:
                connection.send(("frame", str(path), index, quality))
                if not connection.poll(self.timeout_s):
                    process.kill()
                    raise DecoderCrashedError(
                        f"the frame decoder did not answer within {self.timeout_s:g} s"
                    )
                kind, value = connection.recv()
            except (EOFError, OSError):
                process.join(timeout=5.0)
                raise DecoderCrashedError(
                    f"the frame decoder {_death(process.exitcode)} on frame {index}; "
                    "it is restarted for the next request"
                ) from None
            except DecoderCrashedError:
                self._forget()
                raise
            if kind == "error":
                raise VideoError(value)
            if kind == "memory":
                raise DecoderCrashedError(
                    f"the frame decoder ran out of memory on frame {index} (its limit "
                    f"is {self.address_space_bytes / 2**20:.0f} MiB of address space)"
                )
            return bytes(value)

    def _started(self) -> tuple[Connection, Any]:
        if self._process is not None and not self._process.is_alive():
            self._forget()
        if self._process is None or self._connection is None:
            parent_end, child_end = _mp_context().Pipe()
            process = _mp_context().Process(
                target=_frame_child,
                name="psotrack-frames",
                daemon=True,
                args=(
                    child_end,
                    self.address_space_bytes,
                    str(self.fault_file) if self.fault_file else None,
                ),
            )
            process.start()
            child_end.close()
            self._process, self._connection = process, parent_end
        return self._connection, self._process

    def _forget(self) -> None:
        if self._connection is not None:
            self._connection.close()
        if self._process is not None:
            if self._process.is_alive():
                self._process.kill()
            self._process.join(timeout=5.0)
        self._process = self._connection = None

    def close(self) -> None:
        with self._lock:
            self._forget()


def _frame_child(connection: Connection, address_space_bytes: int, fault_file: str | None) -> None:
    """The frame worker's side: serve ("frame", path, index, quality) until the pipe closes."""
    import cv2

    from core.frames import FrameReader

    resource.setrlimit(resource.RLIMIT_AS, (address_space_bytes, address_space_bytes))
    readers: dict[tuple[str, int, int], FrameReader] = {}
    while True:
        try:
            _, path, index, quality = connection.recv()
        except (EOFError, OSError):
            break
        if fault_file is not None and os.path.exists(fault_file):
            os.abort()  # test hook: a decoder that crashes on a crafted file
        try:
            stat = os.stat(path)
            key = (path, stat.st_mtime_ns, stat.st_size)
            reader = readers.pop(key, None)
            if reader is None:
                info = probe_container(path)
                frame_bytes = max(1, info.pixels * 3)
                reader = FrameReader(path, keep=max(1, min(24, _FRAME_CACHE_BYTES // frame_bytes)))
            readers[key] = reader
            while len(readers) > _READERS_KEPT:
                readers.pop(next(iter(readers))).close()
            frame = reader.read(index)
            ok, encoded = cv2.imencode(".jpg", frame, [cv2.IMWRITE_JPEG_QUALITY, quality])
            if not ok:
                connection.send(("error", f"frame {index} cannot be encoded as JPEG"))
                continue
            connection.send(("jpeg", encoded.tobytes()))
        except (VideoError, OSError) as error:
            connection.send(("error", _without_path(str(error), path)))
        except MemoryError:
            readers.clear()
            connection.send(("memory", None))
        except Exception as error:  # cv2.error, among them allocations refused under RLIMIT_AS
            readers.clear()
            text = str(error)
            kind = "memory" if "memory" in text.lower() or "alloc" in text.lower() else "error"
            connection.send(
                (kind, None if kind == "memory" else f"the decoder failed: {text[:300]}")
            )
