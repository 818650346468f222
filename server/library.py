"""The videos the server can track: uploaded clips (in the store) and the project's samples.

Samples are the folders under `samples/` that hold a video file; they are addressed by
name only (video id `sample:<name>`), never by a client-supplied path. Uploads live in
`data_dir/videos/<video_id><ext>`; the client's file name is kept only as a label.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import uuid
from dataclasses import dataclass
from pathlib import Path

import cv2
from starlette.requests import Request

from core.frames import VIDEO_SUFFIXES, FrameSource, VideoError, open_frames

from .decoding import DecodeBudget, DecoderProcess, FrameWorker
from .errors import BusyError, ConflictError, InvalidRequestError, NotFoundError
from .settings import Settings
from .store import Store, VideoRecord, utc_now
from .uploads import display_name, drain_body, receive_upload

log = logging.getLogger(__name__)

SAMPLE_PREFIX = "sample:"


@dataclass(frozen=True)
class VideoEntry:
    """One trackable clip. `frames` is the decoded count, not the container's claim."""

    video_id: str
    name: str
    frames: int
    width: int
    height: int
    fps: float
    sample: bool
    path: Path
    size_bytes: int
    created_at: str | None = None
    has_ground_truth: bool = False


@dataclass(frozen=True)
class _Probe:
    frames: int
    width: int
    height: int
    fps: float


class Library:
    def __init__(self, settings: Settings, store: Store) -> None:
        self._settings = settings
        self._store = store
        self._lock = threading.Lock()
        self._sample_cache: dict[Path, tuple[tuple[int, int], _Probe]] = {}
        self._uploads_in_progress = 0
        self.decode_budget = DecodeBudget(
            settings.decode_memory_bytes, retry_after_s=settings.upload_retry_after_s
        )
        # Frames of video files are decoded in this child process (started at first use).
        self._frame_worker = FrameWorker(
            limits=settings.media_limits,
            budget=self.decode_budget,
            timeout_s=settings.decode_timeout_s,
            fault_file=settings.decode_fault_file,
        )
        settings.videos_dir.mkdir(parents=True, exist_ok=True)

    def remove_orphan_files(self) -> list[str]:
        """Delete files in the videos folder that no stored video owns: partial uploads
        (`.part`) and clips renamed into place but never recorded, both left by a process
        killed mid-upload. Call at start-up only, before uploads are served; their names."""
        owned = {Path(record.filename).name for record in self._store.list_videos()}
        removed = []
        for path in self._settings.videos_dir.iterdir():
            if path.is_file() and path.name not in owned:
                with contextlib.suppress(FileNotFoundError):
                    path.unlink()
                    removed.append(path.name)
        return removed

    # Samples --------------------------------------------------------------------------

    def _sample_files(self) -> dict[str, Path]:
        root = self._settings.samples_dir
        found: dict[str, Path] = {}
        if not root.is_dir():
            return found
        for folder in sorted(
            p for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")
        ):
            preferred = [folder / f"video{suffix}" for suffix in VIDEO_SUFFIXES]
            others = sorted(p for p in folder.iterdir() if p.suffix.lower() in VIDEO_SUFFIXES)
            video = next((p for p in preferred + others if p.is_file()), None)
            if video is not None:
                found[folder.name] = video
        return found

    def _probe_sample(self, path: Path) -> _Probe | None:
        stat = path.stat()
        key = (stat.st_mtime_ns, stat.st_size)
        with self._lock:
            cached = self._sample_cache.get(path)
        if cached and cached[0] == key:
            return cached[1]
        try:
            probe = _probe(path, max_frames=None)
        except VideoError as error:
            log.warning("sample %s is not readable: %s", path, error)
            return None
        with self._lock:
            self._sample_cache[path] = (key, probe)
        return probe

    def samples(self) -> list[VideoEntry]:
        entries = []
        for name, path in self._sample_files().items():
            probe = self._probe_sample(path)
            if probe is not None:
                entries.append(self._sample_entry(name, path, probe))
        return entries

    def sample(self, name: str) -> VideoEntry:
        files = self._sample_files()
        path = files.get(name)
        probe = self._probe_sample(path) if path is not None else None
        if path is None or probe is None:
            known = ", ".join(files) or "none"
            raise NotFoundError(f"no sample named {name!r}; samples: {known}")
        return self._sample_entry(name, path, probe)

    @staticmethod
    def _sample_entry(name: str, path: Path, probe: _Probe) -> VideoEntry:
        return VideoEntry(
            video_id=SAMPLE_PREFIX + name,
            name=name,
            frames=probe.frames,
            width=probe.width,
            height=probe.height,
            fps=probe.fps,
            sample=True,
            path=path,
            size_bytes=path.stat().st_size,
            has_ground_truth=(path.parent / "gt" / "gt.txt").is_file(),
        )

    # Lookup ---------------------------------------------------------------------------

    def get(self, video_id: str) -> VideoEntry:
        if video_id.startswith(SAMPLE_PREFIX):
            try:
                return self.sample(video_id[len(SAMPLE_PREFIX) :])
            except NotFoundError:
                raise NotFoundError(f"no video with id {video_id!r}") from None
        record = self._store.get_video(video_id)
        if record is None:
            raise NotFoundError(f"no video with id {video_id!r}")
        return self._upload_entry(record)

    def all_videos(self) -> list[VideoEntry]:
        return [self._upload_entry(r) for r in self._store.list_videos()] + self.samples()

    def _upload_entry(self, record: VideoRecord) -> VideoEntry:
        return VideoEntry(
            video_id=record.video_id,
            name=record.name,
            frames=record.frames,
            width=record.width,
            height=record.height,
            fps=record.fps,
            sample=False,
            path=self._settings.videos_dir / Path(record.filename).name,
            size_bytes=record.size_bytes,
            created_at=record.created_at,
        )

    def delete(self, video_id: str) -> None:
        """Forget an uploaded video and delete its file (samples cannot be deleted)."""
        entry = self.get(video_id)
        if entry.sample:
            raise ConflictError(f"{video_id!r} is a sample; samples cannot be deleted")
        if self._store.delete_video(video_id):
            entry.path.unlink(missing_ok=True)

    def close(self) -> None:
        """Stop the frame worker (it holds the open readers)."""
        self._frame_worker.close()

    def open(self, entry: VideoEntry) -> FrameSource:
        return open_frames(entry.path)

    def frame_jpeg(self, video_id: str, index: int, *, quality: int = 85) -> bytes:
        """Frame `index` (0-based) of a video as JPEG bytes."""
        entry = self.get(video_id)
        if not 0 <= index < entry.frames:
            raise NotFoundError(f"frame index must be in [0, {entry.frames - 1}], got {index}")
        try:
            if entry.path.is_file():
                return self._frame_worker.jpeg(
                    entry.path, index, width=entry.width, height=entry.height, quality=quality
                )
            frame = self.open(entry).read(index)  # a folder of image files
        except VideoError as error:
            raise NotFoundError(
                f"frame {index} of {video_id!r} cannot be decoded: {error}"
            ) from None
        ok, encoded = cv2.imencode(".jpg", frame, [cv2.IMWRITE_JPEG_QUALITY, quality])
        if not ok:
            raise NotFoundError(f"frame {index} of {video_id!r} cannot be encoded as JPEG")
        return encoded.tobytes()

    # Uploads --------------------------------------------------------------------------

    async def receive(self, request: Request) -> VideoEntry:
        """Stream an upload to disk, check it decodes, record it (see `uploads.receive_upload`)."""
        from starlette.concurrency import run_in_threadpool

        settings = self._settings
        if self._uploads_in_progress >= settings.max_concurrent_uploads:
            await drain_body(request, max_bytes=settings.max_upload_bytes)
            raise BusyError(
                f"{self._uploads_in_progress} uploads are in progress, the most taken at "
                f"once; retry in {settings.upload_retry_after_s} s",
                retry_after_s=settings.upload_retry_after_s,
            )
        # Counted on the event loop's thread only, so no lock.
        self._uploads_in_progress += 1
        video_id = uuid.uuid4().hex
        part = settings.videos_dir / f"{video_id}.part"
        try:
            received = await receive_upload(request, part, max_bytes=settings.max_upload_bytes)
            return await run_in_threadpool(
                self._accept, video_id, received.path, received.client_name, received.size_bytes
            )
        finally:
            self._uploads_in_progress -= 1
            with contextlib.suppress(FileNotFoundError):
                part.unlink()

    def _accept(self, video_id: str, part: Path, client_name: str, size_bytes: int) -> VideoEntry:
        settings = self._settings
        decoder = DecoderProcess(
            limits=settings.media_limits,
            budget=self.decode_budget,
            timeout_s=settings.decode_timeout_s,
            fault_file=settings.decode_fault_file,
        )
        probe = decoder.probe(part)
        name = display_name(client_name)
        suffix = Path(name).suffix.lower()
        filename = video_id + (suffix if suffix in VIDEO_SUFFIXES else ".video")
        final = settings.videos_dir / filename
        part.replace(final)
        record = VideoRecord(
            video_id,
            name,
            filename,
            probe.frames,
            probe.width,
            probe.height,
            probe.fps,
            size_bytes,
            utc_now(),
        )
        try:
            self._store.add_video(record)
        except BaseException:
            final.unlink(missing_ok=True)
            raise
        log.info(
            "upload %s accepted: %s, %d frames %dx%d",
            video_id,
            name,
            probe.frames,
            probe.width,
            probe.height,
        )
        return self._upload_entry(record)


def _probe(path: Path, *, max_frames: int | None) -> _Probe:
    """Open `path` (a sample: trusted) and decode every frame to count them; raises VideoError
    (or InvalidRequestError past `max_frames`)."""
    source = open_frames(path)
    frames = 0
    for _ in source:
        frames += 1
        if max_frames is not None and frames > max_frames:
            raise InvalidRequestError(f"video has more than {max_frames} frames, the most accepted")
    if frames == 0:
        raise VideoError(f"{path}: no frame could be decoded")
    info = source.info
    return _Probe(frames, info.width, info.height, info.fps)
