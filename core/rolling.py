"""The results of a live job: the last `window_frames` frames, kept in chunks, so that a job
with no end holds a bounded amount of memory.

`RollingResults` is the results document of SPEC for a stream: `frames` holds the window
(oldest first), `tracks` the spans of the tracks seen in it, `param_changes` the settings in
force at the window's first frame and the changes since, `gaps` the stream's gaps that
overlap the window. `document(since=N)` gives only the frames numbered N or later, for
clients that follow along (`next_since` is what to ask next).
"""

from __future__ import annotations

import bisect
import threading
from collections import deque
from collections.abc import Mapping
from typing import Any

from .params import TrackerParams
from .streams import StreamGap, StreamStats
from .types import FrameUpdate

DEFAULT_CHUNK_FRAMES = 256


class _Chunk:
    __slots__ = ("frames", "numbers")

    def __init__(self) -> None:
        self.numbers: list[int] = []
        self.frames: list[dict[str, Any]] = []


class RollingResults:
    """Per-frame results of a live job, bounded to the last `window_frames` frames.

    Frames are added in increasing frame numbers (with holes where the stream dropped
    frames). Memory holds at most `window_frames + chunk_frames` frames: whole chunks are
    let go once the window has moved past them. Thread-safe: the job's thread adds while
    HTTP threads read `document()`.
    """

    def __init__(
        self,
        video: Mapping[str, Any],
        params: TrackerParams,
        init_xywh: tuple[float, float, float, float] | None = None,
        *,
        window_frames: int,
        chunk_frames: int = DEFAULT_CHUNK_FRAMES,
    ) -> None:
        if window_frames < 1:
            raise ValueError(f"window_frames must be at least 1, got {window_frames}")
        if chunk_frames < 1:
            raise ValueError(f"chunk_frames must be at least 1, got {chunk_frames}")
        self.video = dict(video)
        self.window_frames = window_frames
        self.chunk_frames = chunk_frames
        self.init_xywh = None if init_xywh is None else [float(v) for v in init_xywh]
        self._lock = threading.Lock()
        self._chunks: deque[_Chunk] = deque()
        self._kept = 0  # frames in the chunks (>= the window once it is full)
        self.frames_done = 0  # frames added over the job's life
        self._base_params = params.to_dict()  # in force at the window's first frame
        self._base_frame = 0
        self._changes: list[dict[str, Any]] = []  # after the window's first frame
        self._spans: dict[int, list[int]] = {}
        self._gaps: deque[StreamGap] = deque()
        self.gaps_total = 0
        self.seconds = 0.0  # time spent tracking, for `timing`
        self.stream: dict[str, Any] = {}

    # Writing (the job's thread) ----------------------------------------------------------

    def add(self, update: FrameUpdate, *, seconds: float = 0.0) -> None:
        frame = {"frame": update.index, "tracks": [t.to_dict() for t in update.tracks]}
        with self._lock:
            last = self._last_number()
            if last is not None and update.index <= last:
                raise ValueError(
                    f"frames must be added in increasing numbers: {update.index} after {last}"
                )
            if not self._chunks or len(self._chunks[-1].numbers) >= self.chunk_frames:
                self._chunks.append(_Chunk())
            chunk = self._chunks[-1]
            chunk.numbers.append(update.index)
            chunk.frames.append(frame)
            self._kept += 1
            self.frames_done += 1
            self.seconds += seconds
            for track in update.tracks:
                if track.state == "tracked":
                    span = self._spans.setdefault(track.track_id, [update.index, update.index])
                    span[1] = update.index
            self._evict()

    def record_change(self, frame: int, old: TrackerParams, new: TrackerParams) -> dict[str, Any]:
        """Record the parameters that differ from `frame` on; returns them (empty: none)."""
        old_d, new_d = old.to_dict(), new.to_dict()
        changed = {k: v for k, v in new_d.items() if old_d[k] != v}
        if changed:
            with self._lock:
                self._changes.append({"frame": frame, "params": changed})
        return changed

    def add_gap(self, gap: StreamGap) -> None:
        with self._lock:
            self._gaps.append(gap)
            self.gaps_total += 1

    def set_stream(self, stats: StreamStats, *, url: str) -> None:
        """The source's counters, shown under `stream` in the document."""
        with self._lock:
            self.stream = {
                "url": url,
                "connected": stats.connected,
                "received_frames": stats.received,
                "dropped_frames": stats.dropped,
                "reconnects": stats.reconnects,
                "fps": round(stats.fps, 2),
                "last_error": stats.last_error,
            }
            if stats.fps:  # as the stream states it, or as measured (MJPEG states none)
                self.video["fps"] = round(stats.fps, 2)

    def _last_number(self) -> int | None:
        return self._chunks[-1].numbers[-1] if self._chunks and self._chunks[-1].numbers else None

    def _evict(self) -> None:
        """Let whole chunks go once the window no longer reaches into them."""
        evicted = False
        while self._chunks and self._kept - len(self._chunks[0].numbers) >= self.window_frames:
            self._kept -= len(self._chunks.popleft().numbers)
            evicted = True
        if not evicted:
            return
        start = self._chunks[0].numbers[0]
        # Settings changed before the window's first frame fold into the settings in force.
        while self._changes and self._changes[0]["frame"] <= start:
            self._base_params.update(self._changes.pop(0)["params"])
        self._base_frame = start
        self._spans = {tid: span for tid, span in self._spans.items() if span[1] >= start}
        while self._gaps and self._gaps[0].to_frame < start:
            self._gaps.popleft()

    # Reading (any thread) ----------------------------------------------------------------

    def window(self) -> tuple[int | None, int | None]:
        """(first, last) frame numbers in the window; (None, None) before the first frame."""
        with self._lock:
            first = self._first_in_window()
            return first, self._last_number()

    def _first_in_window(self) -> int | None:
        if not self._chunks:
            return None
        skip = max(0, self._kept - self.window_frames)  # the excess in the oldest chunk
        return self._chunks[0].numbers[skip]

    def frames_since(self, since: int | None = None) -> list[dict[str, Any]]:
        """The window's frames numbered `since` or later (all of it for None), oldest first."""
        with self._lock:
            return self._frames_since(since)

    def _frames_since(self, since: int | None) -> list[dict[str, Any]]:
        out: list[dict[str, Any]] = []
        skip = max(0, self._kept - self.window_frames)
        chunks = list(self._chunks)
        begin = 0
        if since is not None:
            # The last chunk whose first number is <= since holds the first frame asked for.
            firsts = [c.numbers[0] for c in chunks]
            begin = max(0, bisect.bisect_right(firsts, since) - 1)
        for i in range(begin, len(chunks)):
            chunk = chunks[i]
            start = skip if i == 0 else 0
            if since is not None:
                start = max(start, bisect.bisect_left(chunk.numbers, since))
            out.extend(chunk.frames[start:])
        return out

    def document(
        self, *, since: int | None = None, complete: bool = False, stopped_reason: str | None = None
    ) -> dict[str, Any]:
        """The results document of the window (frames from `since` on, when given)."""
        with self._lock:
            first = self._first_in_window()
            last = self._last_number()
            frames = self._frames_since(since)
            # The settings in force at the window's first frame, then the changes after it.
            base = dict(self._base_params)
            later = []
            for change in self._changes:
                if first is not None and change["frame"] <= first:
                    base.update(change["params"])
                else:
                    later.append({"frame": change["frame"], "params": dict(change["params"])})
            base_frame = first if first is not None else self._base_frame
            changes = [{"frame": base_frame, "params": base}, *later]
            ms = 1000.0 * self.seconds / self.frames_done if self.frames_done else 0.0
            doc: dict[str, Any] = {
                "video": dict(self.video),
                "params": dict(base),
                "init": self.init_xywh,
                "param_changes": changes,
                "frames": frames,
                "tracks": [
                    {"id": tid, "first_frame": a, "last_frame": b}
                    for tid, (a, b) in sorted(self._spans.items())
                ],
                "timing": {
                    "frames_per_second": round(1000.0 / ms, 2) if ms > 0 else 0.0,
                    "ms_per_frame": round(ms, 3),
                },
                "frames_done": self.frames_done,
                "complete": complete,
                "live": True,
                "window": {
                    "frames": self.window_frames,
                    "first_frame": first,
                    "last_frame": last,
                },
                "since": since,
                "next_since": (last + 1) if last is not None else (since or 0),
                "gaps": [g.to_dict() for g in self._gaps if first is None or g.to_frame >= first],
                "gaps_total": self.gaps_total,
                "stream": dict(self.stream),
            }
        if stopped_reason:
            doc["stopped_reason"] = stopped_reason
        return doc
