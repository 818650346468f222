"""Limits on what an uploaded video may claim (checked from its container, before decoding)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from .errors import InvalidRequestError

if TYPE_CHECKING:
    from core.frames import ContainerInfo

# Address space a decoding child needs before any frame: Python, numpy, OpenCV and FFmpeg
# mapped, thread stacks (measured: about 560 MB of VmSize after `import cv2`, 680 MB after a
# 4096x4096 frame).
CHILD_BASE_ADDRESS_SPACE = 1024 * 2**20
# The decoders' own reference frames and scratch buffers, as a multiple of one BGR frame.
DECODER_FRAME_OVERHEAD = 4
# A tracking job's working memory beyond its decoder's, as a multiple of one BGR frame of the
# largest accepted size: the tracker's float images, masks and swarm scratch. Measured
# (benchmarks/bench_job_memory.py, default preset, 12 frames): VmPeak of a job's process is
# 606 MiB at 320x240 and 1228 MiB at 4096x4096 multi-target (939 single-target), about 39 bytes
# (13 frames) per pixel with the decoder's, 9 frames beyond it; 16 leaves a margin of 7 frames
# (about 1.8x the measured beyond-decoder growth), and the 1 GiB base 400 MiB over the measured.
TRACKER_FRAME_OVERHEAD = 16


@dataclass(frozen=True)
class MediaLimits:
    """What an upload may claim. max_pixels: width x height of one frame; max_duration_s:
    frames / fps (an fps of 0 or above max_fps is refused, since the duration is then unknown)."""

    max_width: int
    max_height: int
    max_pixels: int
    max_frames: int
    max_duration_s: float
    max_fps: float = 1000.0
    max_bit_depth: int = 10

    def check(self, info: ContainerInfo) -> None:
        """Raise InvalidRequestError (422) naming the first limit `info` exceeds."""
        if info.width > self.max_width or info.height > self.max_height:
            raise InvalidRequestError(
                f"video is {info.width}x{info.height}; the largest accepted is "
                f"{self.max_width}x{self.max_height}"
            )
        if info.pixels > self.max_pixels:
            raise InvalidRequestError(
                f"video frames have {info.pixels} pixels ({info.width}x{info.height}); "
                f"the most accepted is {self.max_pixels}"
            )
        if info.frames > self.max_frames:
            raise InvalidRequestError(
                f"video has {info.frames} frames by its container's count; more "
                f"than {self.max_frames} frames are not accepted"
            )
        if not 0 < info.fps <= self.max_fps:
            raise InvalidRequestError(
                f"video frame rate must be in (0, {self.max_fps:g}] fps, the "
                f"container states {info.fps:g}"
            )
        if info.bit_depth > self.max_bit_depth:
            raise InvalidRequestError(
                f"video has {info.bit_depth}-bit samples; the deepest accepted is "
                f"{self.max_bit_depth} bits (its decoder's buffers grow with the depth)"
            )
        duration_s = info.frames / info.fps
        if duration_s > self.max_duration_s:
            raise InvalidRequestError(
                f"video lasts {duration_s:.0f} s ({info.frames} frames at "
                f"{info.fps:g} fps); the longest accepted is {self.max_duration_s:.0f} s"
            )

    @property
    def address_space_bytes(self) -> int:
        """RLIMIT_AS for a decoding child: its base plus the largest accepted frame's buffers."""
        return CHILD_BASE_ADDRESS_SPACE + self.max_pixels * 3 * DECODER_FRAME_OVERHEAD

    @property
    def job_address_space_bytes(self) -> int:
        """RLIMIT_AS for a local job's process: a decoding child's, plus the tracker's working
        memory for the largest accepted frame (the default of `--job-memory-mb`)."""
        return self.address_space_bytes + self.max_pixels * 3 * TRACKER_FRAME_OVERHEAD
