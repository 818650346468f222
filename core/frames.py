"""Frame sources: video files, folders of images, in-memory arrays.

This is the only module that opens `cv2.VideoCapture`. Every source yields BGR uint8
frames of shape (H, W, 3) and knows its `VideoInfo`.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import cv2
import numpy as np

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp")


# Files treated as videos (lower-case suffixes): the library, batches and the evaluation.
VIDEO_SUFFIXES = (
    ".mp4",
    ".avi",
    ".mov",
    ".mkv",
    ".webm",
    ".m4v",
    ".mpg",
    ".mpeg",
    ".wmv",
    ".ogv",
    ".flv",
    ".mjpeg",
    ".mjpg",
    ".y4m",
)


class VideoError(ValueError):
    """A path that is not a readable video or frame folder, or a frame that cannot be read."""


@dataclass(frozen=True)
class VideoInfo:
    """What is known of a clip before decoding it all. `frames` is 0 when unknown."""

    name: str
    frames: int
    width: int
    height: int
    fps: float

    def to_dict(self) -> dict[str, object]:
        return {
            "name": self.name,
            "frames": self.frames,
            "width": self.width,
            "height": self.height,
            "fps": self.fps,
        }


@dataclass(frozen=True)
class ContainerInfo:
    """What a video file's container claims, read without decoding a frame.

    `frames` is the container's frame count (0 when it has none, and it may lie); `fps` is
    as stored (0 or absurd values are possible); `codec` is the FourCC text ('MJPG', 'avc1').
    """

    width: int
    height: int
    frames: int
    fps: float
    codec: str
    bit_depth: int = 8  # bits per colour sample of the decoded pixel format

    @property
    def pixels(self) -> int:
        return self.width * self.height


def probe_container(path: str | Path) -> ContainerInfo:
    """The container's claims about the video file at `path`, without decoding a frame.

    Opening a capture reads the headers only (measured on a 16000x12000 MJPG bomb: RSS grows by
    about 6 MB at open and by 1.4 GB at the first `read`), so limits can be checked here before
    any frame buffer is allocated. Raises VideoError for a file FFmpeg cannot open or whose
    frame size is not stated.
    """
    path = Path(path)
    if not path.is_file():
        raise VideoError(f"{path}: no such file")
    capture = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    try:
        if not capture.isOpened():
            raise VideoError(
                f"{path}: not a readable video (FFmpeg cannot open its container or codec)"
            )
        width = int(capture.get(cv2.CAP_PROP_FRAME_WIDTH) or 0)
        height = int(capture.get(cv2.CAP_PROP_FRAME_HEIGHT) or 0)
        frames = int(capture.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        fps = float(capture.get(cv2.CAP_PROP_FPS) or 0.0)
        fourcc = int(capture.get(cv2.CAP_PROP_FOURCC) or 0)
        pixel_format = int(capture.get(cv2.CAP_PROP_CODEC_PIXEL_FORMAT) or 0)
    finally:
        capture.release()
    if width <= 0 or height <= 0:
        raise VideoError(f"{path}: not a readable video (the container states no frame size)")
    codec = "".join(chr((fourcc >> (8 * i)) & 0xFF) for i in range(4)).strip("\x00 ")
    codec = codec if codec.isprintable() else f"0x{fourcc:08x}"
    return ContainerInfo(
        width,
        height,
        max(frames, 0),
        fps if fps == fps else 0.0,
        codec,
        pixel_format_bit_depth(pixel_format),
    )


def pixel_format_bit_depth(tag: int) -> int:
    """Bits per colour sample of the pixel format FFmpeg decodes to, from its raw-video tag
    (OpenCV's CAP_PROP_CODEC_PIXEL_FORMAT; libavcodec/raw.c). Planar YUV and GBR formats above
    8 bits are tagged 'Y'/'G', a plane-count digit, a layout byte and the depth ('Y3' 11 10 is
    yuv420p10); packed RGB 'RGB'/'BGR' plus the bits per pixel (48 is rgb48). Anything else
    ('I420', 'NV12', 'YUY2', 0 when unknown) is 8 bits."""
    raw = tag.to_bytes(4, "little") if 0 <= tag < 2**32 else b""
    if (
        len(raw) == 4
        and raw[:1] in (b"Y", b"G")
        and raw[1:2].isdigit()
        and raw[3] in (9, 10, 12, 14, 16)
    ):
        return raw[3]
    if len(raw) == 4 and raw[:3] in (b"RGB", b"BGR", b"RBA", b"BRA") and raw[3] in (48, 64):
        return 16
    return 8


class FrameSource(Protocol):
    info: VideoInfo

    def __iter__(self) -> Iterator[np.ndarray]: ...

    def read(self, index: int) -> np.ndarray: ...


class ArraySource:
    """Frames held in memory, for tests and generated clips."""

    def __init__(
        self, frames: Sequence[np.ndarray] | np.ndarray, *, fps: float = 25.0, name: str = "frames"
    ) -> None:
        if len(frames) == 0:
            raise VideoError(f"{name}: no frames")
        first = np.asarray(frames[0])
        if first.ndim != 3 or first.shape[2] != 3 or first.dtype != np.uint8:
            raise VideoError(
                f"{name}: frames must be uint8 (H, W, 3), got {first.dtype} {first.shape}"
            )
        self._frames = frames
        self.info = VideoInfo(name, len(frames), first.shape[1], first.shape[0], float(fps))

    def __iter__(self) -> Iterator[np.ndarray]:
        for frame in self._frames:
            yield np.asarray(frame)

    def read(self, index: int) -> np.ndarray:
        _check_index(self.info, index)
        return np.asarray(self._frames[index])


class ImageFolderSource:
    """Sorted image files of a folder (an OTB `img/` folder, a MOT `img1/`, a CDnet `input/`)."""

    def __init__(self, folder: str | Path, *, fps: float = 25.0) -> None:
        folder = Path(folder)
        self._paths = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not self._paths:
            raise VideoError(f"{folder}: no image files ({', '.join(IMAGE_SUFFIXES)})")
        first = self._load(self._paths[0])
        self.info = VideoInfo(
            folder.name if folder.name not in ("img", "img1", "input") else folder.parent.name,
            len(self._paths),
            first.shape[1],
            first.shape[0],
            float(fps),
        )

    @staticmethod
    def _load(path: Path) -> np.ndarray:
        image = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if image is None:
            raise VideoError(f"{path}: not a readable image")
        return image

    def __iter__(self) -> Iterator[np.ndarray]:
        for path in self._paths:
            yield self._load(path)

    def read(self, index: int) -> np.ndarray:
        _check_index(self.info, index)
        return self._load(self._paths[index])


class VideoFileSource:
    """A video file decoded by OpenCV's FFmpeg backend."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise VideoError(f"{self.path}: no such file")
        capture = self._open()
        ok, frame = capture.read()
        if not ok or frame is None:
            capture.release()
            raise VideoError(f"{self.path}: not a readable video (no frame could be decoded)")
        count = int(capture.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        fps = float(capture.get(cv2.CAP_PROP_FPS) or 0.0)
        fps = fps if 0 < fps < 1000 else 25.0
        self.info = VideoInfo(self.path.name, max(count, 0), frame.shape[1], frame.shape[0], fps)
        # The first iteration goes on from here: opening the file again (and starting its
        # decoder threads) cost a `psotrack track` process about 5 ms of CPU.
        self._opened: tuple[cv2.VideoCapture, np.ndarray] | None = (capture, frame)

    def _open(self) -> cv2.VideoCapture:
        capture = cv2.VideoCapture(str(self.path), cv2.CAP_FFMPEG)
        if not capture.isOpened():
            capture.release()
            raise VideoError(f"{self.path}: not a readable video")
        return capture

    def __iter__(self) -> Iterator[np.ndarray]:
        opened, self._opened = self._opened, None
        if opened is None:
            capture = self._open()
        else:
            capture, first = opened
        try:
            if opened is not None:
                yield first
            while True:
                ok, frame = capture.read()
                if not ok or frame is None:
                    return
                yield frame
        finally:
            capture.release()

    def close(self) -> None:
        """Release the capture kept open for the first iteration (if it never ran)."""
        opened, self._opened = self._opened, None
        if opened is not None:
            opened[0].release()

    def read(self, index: int) -> np.ndarray:
        if index < 0 or (self.info.frames and index >= self.info.frames):
            raise VideoError(f"frame index must be in [0, {self.info.frames - 1}], got {index}")
        capture = self._open()
        try:
            # Seeking can land off target with some codecs; then decode forward from the start.
            capture.set(cv2.CAP_PROP_POS_FRAMES, index)
            position = int(capture.get(cv2.CAP_PROP_POS_FRAMES))
            if position != index:
                capture.set(cv2.CAP_PROP_POS_FRAMES, 0)
                position = 0
            frame = None
            for _ in range(index - position + 1):
                ok, frame = capture.read()
                if not ok:
                    frame = None
                    break
            if frame is None:
                raise VideoError(f"{self.path}: frame {index} cannot be decoded")
            return frame
        finally:
            capture.release()


class FrameReader:
    """Frames of a video file by index, cheap when they are asked for roughly in order (a
    player's prefetch): the capture stays open where it stopped, a frame a little ahead is
    reached by decoding forward (the frames passed are kept), and the last `keep` decoded
    frames answer requests that arrive slightly out of order. Anything else seeks as
    `VideoFileSource.read` does. Thread-safe; `close()` releases the capture."""

    def __init__(self, path: str | Path, *, keep: int = 24, max_forward: int = 48) -> None:
        import threading
        from collections import OrderedDict

        self._source = VideoFileSource(path)
        self._source.close()  # reads open their own capture, where they seek
        self.info = self._source.info
        self._lock = threading.Lock()
        self._capture: cv2.VideoCapture | None = None
        self._next = 0  # index of the frame the open capture decodes next
        self._recent: OrderedDict[int, np.ndarray] = OrderedDict()
        self._keep = keep
        self._max_forward = max_forward

    def read(self, index: int) -> np.ndarray:
        if index < 0 or (self.info.frames and index >= self.info.frames):
            raise VideoError(f"frame index must be in [0, {self.info.frames - 1}], got {index}")
        with self._lock:
            hit = self._recent.get(index)
            if hit is not None:
                self._recent.move_to_end(index)
                return hit
            if self._capture is None or not 0 <= index - self._next <= self._max_forward:
                self._reopen_at(index)
            while self._next <= index:
                ok, frame = self._capture.read() if self._capture is not None else (False, None)
                if not ok or frame is None:
                    self.close_locked()
                    raise VideoError(f"{self._source.path}: frame {index} cannot be decoded")
                self._remember(self._next, frame)
                self._next += 1
            return self._recent[index]

    def _reopen_at(self, index: int) -> None:
        self.close_locked()
        capture = self._source._open()
        capture.set(cv2.CAP_PROP_POS_FRAMES, index)
        position = int(capture.get(cv2.CAP_PROP_POS_FRAMES))
        if position != index:  # seeking landed off target: decode forward from the start
            capture.set(cv2.CAP_PROP_POS_FRAMES, 0)
            position = 0
        self._capture, self._next = capture, position

    def _remember(self, index: int, frame: np.ndarray) -> None:
        self._recent[index] = frame
        self._recent.move_to_end(index)
        while len(self._recent) > self._keep:
            self._recent.popitem(last=False)

    def close_locked(self) -> None:
        if self._capture is not None:
            self._capture.release()
            self._capture = None

    def close(self) -> None:
        with self._lock:
            self.close_locked()
            self._recent.clear()


def count_frames(source: FrameSource) -> int:
    """Decode the whole clip to count its frames (containers sometimes misreport them)."""
    return sum(1 for _ in source)


def _check_index(info: VideoInfo, index: int) -> None:
    if not 0 <= index < info.frames:
        raise VideoError(f"frame index must be in [0, {info.frames - 1}], got {index}")


def open_frames(path: str | Path, *, fps: float = 25.0) -> FrameSource:
    """A video file or a folder of image files; raises VideoError naming what is wrong."""
    path = Path(path)
    if path.is_dir():
        img = path / "img"
        return ImageFolderSource(img if img.is_dir() else path, fps=fps)
    if not path.exists():
        raise VideoError(f"{path}: no such file or folder")
    return VideoFileSource(path)
