"""The job event bus: whatever changes about a job is published once, to every subscriber
(the viewer, and status watchers), with what changed in the event itself, so that nobody
polls the runner for it."""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

from .model import Job

log = logging.getLogger(__name__)

# "status": queued, started, paused / resumed, ended (job holds the job then);
# "params": parameters posted (from the job's next frame on; `params` the full set in force);
# "applied": the worker applied a change from `frame` on (`params` what changed).
EventKind = Literal["status", "params", "applied"]


@dataclass(frozen=True)
class JobEvent:
    kind: EventKind
    job_id: str
    job: Job | None = None
    params: dict[str, Any] | None = None
    frame: int | None = None


EventCallback = Callable[[JobEvent], None]


class EventBus:
    """Publish-subscribe of JobEvents; callbacks run on the publishing thread, and one that
    raises is logged and does not disturb the others (nor the publisher)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._subscribers: dict[int, EventCallback] = {}
        self._next = 0

    def subscribe(self, callback: EventCallback) -> Callable[[], None]:
        """Call `callback(event)` for every event; returns the function that unsubscribes."""
        with self._lock:
            token = self._next
            self._next += 1
            self._subscribers[token] = callback

        def unsubscribe() -> None:
            with self._lock:
                self._subscribers.pop(token, None)

        return unsubscribe

    @property
    def active(self) -> bool:
        with self._lock:
            return bool(self._subscribers)

    def publish(self, event: JobEvent) -> None:
        with self._lock:
            callbacks = list(self._subscribers.values())
        for callback in callbacks:
            try:
                callback(event)
            except Exception:
                log.exception("job event subscriber failed (%s of %s)", event.kind, event.job_id)
