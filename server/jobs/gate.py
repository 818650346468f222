"""The playback gate of one job: pause, step and pace, applied between its frames.

The job's worker sends each frame and, while the gate holds the job, waits after it until
`wait` returns (the backend then lets it go). The gate lives in the server, so pause, step
and pace act from the worker's next frame whatever process the job runs in."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

# A wait at the gate shorter than this keeps the compute slot (a pace of 25 fps with
# 10 ms frames waits 30 ms: long enough to give the slot back).
SLOT_KEEP_S = 0.01
_POLL_S = 0.2  # how often a held job checks whether its worker died


class PlaybackGate:
    """Pause / step / pace state of one job, guarded by the job's condition `cond`.

    pause_after: pause once this frame is tracked (a replay to a frame), or None.
    frames_seen: frames tracked over all passes (step waits on it).
    parked: the worker is held by a pause now.
    settled: the worker has been parked since the pause was asked (so no frame of before
        the pause is still on its way); a step keeps it.
    """

    def __init__(
        self, cond: threading.Condition, *, pace_fps: float, pause_after: int | None
    ) -> None:
        self.cond = cond
        self.pace_fps = pace_fps
        self.pause_after = pause_after
        self.paused = False
        self.step_credits = 0
        self.parked = False
        self.settled = False
        self.frames_seen = 0
        self.last_release = time.monotonic()
        self.parked_s = 0.0  # time held since the last frame (does not count in its rate)

    @property
    def held(self) -> bool:
        """Paused, and no frame tracked before the pause is still to come (what clients
        see as `paused`)."""
        return self.paused and self.settled

    @property
    def holds(self) -> bool:
        """Whether the worker must wait after each frame for the gate's word."""
        return self.paused or self.pace_fps > 0 or self.pause_after is not None

    # Control (any thread) -----------------------------------------------------------------

    def pause(self) -> None:
        with self.cond:
            if not self.paused:
                self.settled = False
            self.paused = True
            self.step_credits = 0
            self.cond.notify_all()

    def resume(self) -> None:
        with self.cond:
            self.paused = False
            self.step_credits = 0
            self.cond.notify_all()

    def step(self) -> int:
        """Let one more frame through (pausing if not paused); the frames_seen to wait for."""
        with self.cond:
            if not self.paused:
                self.settled = False
            self.paused = True
            self.step_credits += 1
            self.cond.notify_all()
            return self.frames_seen + 1

    def set_pace(self, pace_fps: float) -> None:
        with self.cond:
            self.pace_fps = pace_fps
            self.cond.notify_all()

    def wait_parked(self, done: Callable[[], bool], wait_s: float) -> None:
        with self.cond:
            self.cond.wait_for(lambda: self.parked or done(), wait_s)

    def wait_stepped(self, target: int, done: Callable[[], bool], wait_s: float) -> None:
        with self.cond:
            self.cond.wait_for(
                lambda: (self.frames_seen >= target and self.parked) or done(), wait_s
            )

    # The job's thread ---------------------------------------------------------------------

    def frame_seen(self, index: int) -> None:
        """A frame was tracked (call with `cond` held)."""
        self.frames_seen += 1
        if self.pause_after == index:
            self.settled = self.settled and self.paused
            self.paused = True
            self.step_credits = 0
        self.cond.notify_all()

    def wait(self, over: Callable[[], bool], give_slot: Callable[[], None]) -> None:
        """Hold after a frame: pacing, then pause until resumed or stepped, or `over()`.
        `give_slot()` is called once the wait is longer than SLOT_KEEP_S."""
        parked_at = time.monotonic()
        with self.cond:
            while not over():
                if self.paused and self.step_credits == 0:
                    if not self.parked:
                        self.parked = self.settled = True
                        parked_at = time.monotonic()
                        self.cond.notify_all()
                    give_slot()
                    self.cond.wait(_POLL_S)
                    continue
                delay = (
                    self.last_release + 1.0 / self.pace_fps - time.monotonic()
                    if self.pace_fps > 0 and not self.paused
                    else 0.0
                )
                if delay <= 0:
                    break
                if delay > SLOT_KEEP_S:
                    give_slot()
                self.cond.wait(min(delay, _POLL_S))
            if self.parked:
                self.parked = False
                self.parked_s += time.monotonic() - parked_at
            if self.paused and self.step_credits > 0:
                self.step_credits -= 1

    def released(self, waited_s: float = 0.0) -> None:
        """The worker goes on now; `waited_s` more was spent held (waiting for a slot)."""
        with self.cond:
            self.parked_s += waited_s
            self.last_release = time.monotonic()
