"""GET /api/events: the job event bus as Server-Sent Events, so clients need not poll.

The bus calls back on the job's worker thread; each event is encoded there, handed to the
event loop with `call_soon_threadsafe`, and put into the client's bounded queue. A client
that does not keep up loses what is queued and gets one `resync` (re-read `GET /api/jobs`)
instead: the publisher never waits for a client, and nothing grows without bound.
Progress is not a bus event (it changes every frame): the stream reads live jobs'
progress itself, at most every PROGRESS_S, and sends it only when it moved.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import threading
from collections.abc import AsyncIterator, Callable
from typing import Annotated, Any

from fastapi import APIRouter, Depends, Query, Request
from fastapi.responses import StreamingResponse
from starlette.concurrency import run_in_threadpool
from starlette.types import Receive, Scope, Send

from ..deps import RunnerDep
from ..errors import BusyError, NotFoundError
from ..jobs import Job, JobEvent, JobRunner
from ..models import ErrorBody, JobPublic
from ..store import FINAL_STATUSES

router = APIRouter(tags=["events"])

HEARTBEAT_S = 15.0  # a comment line this often keeps proxies from closing an idle stream
PROGRESS_S = 0.25  # at most 4 progress events per second per job
QUEUE_MAX = 256  # messages buffered for one client before it is sent `resync` instead
RETRY_MS = 3000  # EventSource reconnects after this long when the stream breaks
# Streams open at once, as a share of --max-connections (each holds a connection for good).
STREAMS_SHARE = 4
STREAMS_RETRY_AFTER_S = 10

_RESYNC = "event: resync\ndata: {}\n\n"


class EventStreams:
    """The open event streams, counted against their cap (a share of the connection limit),
    and ended together when the server stops."""

    def __init__(self, max_connections: int) -> None:
        self.limit = max(1, max_connections // STREAMS_SHARE)
        self._open: set[_Client] = set()
        self._stopping = False
        self._lock = threading.Lock()

    def take(self, client: _Client) -> None:
        with self._lock:
            if self._stopping:
                raise BusyError(
                    "the server is stopping; reconnect to it once it is back",
                    retry_after_s=STREAMS_RETRY_AFTER_S,
                )
            if len(self._open) >= self.limit:
                raise BusyError(
                    f"{len(self._open)} event streams are open, the most the server keeps "
                    f"(a quarter of --max-connections); poll GET /api/jobs instead",
                    retry_after_s=STREAMS_RETRY_AFTER_S,
                )
            self._open.add(client)

    def give(self, client: _Client) -> None:
        with self._lock:
            self._open.discard(client)

    def end_all(self) -> None:
        """End every open stream and refuse new ones: the server is stopping. uvicorn's
        graceful shutdown waits for responses to finish, and a stream never would (it would
        be cut off after the graceful timeout, mid-message). Call on the event loop."""
        with self._lock:
            self._stopping = True
            clients = list(self._open)
        for client in clients:
            client.end()


def get_event_streams(request: Request) -> EventStreams:
    return request.app.state.event_streams


EventStreamsDep = Annotated[EventStreams, Depends(get_event_streams)]


def _message(kind: str, data: dict[str, Any]) -> str:
    return f"event: {kind}\ndata: {json.dumps(data, separators=(',', ':'))}\n\n"


def _job_message(kind: str, job: Job) -> str:
    return f"event: {kind}\ndata: {JobPublic.of(job).model_dump_json()}\n\n"


def _encode(event: JobEvent) -> str | None:
    if event.kind == "status" and event.job is not None:
        return _job_message("status", event.job)
    if event.kind == "params":
        return _message("params", {"job_id": event.job_id, "params": event.params or {}})
    if event.kind == "applied":
        return _message(
            "applied", {"job_id": event.job_id, "frame": event.frame, "params": event.params or {}}
        )
    return None


_END = ("", None)  # queued last by `_Client.end`: the stream ends there


class _Client:
    """One stream's queue, fed on the event loop."""

    def __init__(self) -> None:
        self.queue: asyncio.Queue[tuple[str, Job | None]] = asyncio.Queue(QUEUE_MAX)
        self.ended = False

    def offer(self, message: str, job: Job | None) -> None:
        if self.ended:
            return
        try:
            self.queue.put_nowait((message, job))
        except asyncio.QueueFull:  # too slow: what it missed is replaced by one resync
            while not self.queue.empty():
                self.queue.get_nowait()
            self.queue.put_nowait((_RESYNC, None))

    def end(self) -> None:
        """End the stream after what is queued (or at once, if it is full)."""
        if not self.ended:
            self.ended = True
            if self.queue.full():
                while not self.queue.empty():
                    self.queue.get_nowait()
            self.queue.put_nowait(_END)


def _subscribe(runner: JobRunner, client: _Client, job_id: str | None) -> Callable[[], None]:
    loop = asyncio.get_running_loop()

    def on_event(event: JobEvent) -> None:  # on the publishing thread
        if job_id is not None and event.job_id != job_id:
            return
        message = _encode(event)
        if message is None:
            return
        with contextlib.suppress(RuntimeError):  # the loop has closed (the server stopped)
            loop.call_soon_threadsafe(client.offer, message, event.job)

    return runner.events.subscribe(on_event)


async def _stream(
    runner: JobRunner, client: _Client, close: Callable[[], None], first: list[Job]
) -> AsyncIterator[str]:
    try:
        yield f"retry: {RETRY_MS}\n\n"
        live: dict[str, Job] = {}  # job_id -> the job as last sent, while queued or running
        for job in first:
            yield _job_message("status", job)
            if job.status not in FINAL_STATUSES:
                live[job.job_id] = job
        loop = asyncio.get_running_loop()
        next_heartbeat = loop.time() + HEARTBEAT_S
        next_progress = loop.time() + PROGRESS_S
        while True:
            now = loop.time()
            timeout = min(next_heartbeat, next_progress if live else next_heartbeat) - now
            item: tuple[str, Job | None] | None = None
            with contextlib.suppress(TimeoutError):
                item = await asyncio.wait_for(client.queue.get(), max(0.0, timeout))
            if item is _END:
                return
            if item is not None:
                message, changed = item
                if changed is not None:
                    if changed.status not in FINAL_STATUSES:
                        live[changed.job_id] = changed
                    else:
                        live.pop(changed.job_id, None)
                yield message
                next_heartbeat = loop.time() + HEARTBEAT_S
            now = loop.time()
            if live and now >= next_progress:
                next_progress = now + PROGRESS_S
                for progress in await run_in_threadpool(_progress, runner, live):
                    yield progress
            if now >= next_heartbeat:
                yield ": heartbeat\n\n"
                next_heartbeat = now + HEARTBEAT_S
    finally:
        close()


def _progress(runner: JobRunner, live: dict[str, Job]) -> list[str]:
    """`progress` messages of the running jobs whose frames moved since last sent, and a
    `status` for a job whose status differs from the one last sent (an event published just
    before the stream read its first state comes after that state); updates `live`."""
    messages = []
    for job_id, last in list(live.items()):
        try:
            job = runner.get(job_id)
        except NotFoundError:
            live.pop(job_id, None)
            continue
        if job.status != last.status:
            messages.append(_job_message("status", job))
        elif job.status == "running" and (job.frames_done, job.passes) != (
            last.frames_done,
            last.passes,
        ):
            messages.append(_job_message("progress", job))
        else:
            continue
        if job.status in FINAL_STATUSES:
            live.pop(job_id, None)
        else:
            live[job_id] = job
    return messages


_DESCRIPTION = f"""Server-Sent Events (`text/event-stream`) of every job, or of one with
`?job=ID` (404 for an unknown id). Each message is `event: KIND` and one `data:` line of JSON:

* `status`: the job as `GET /api/jobs/{{id}}` answers, on every status change (queued,
  running, paused or resumed, done / failed / cancelled). On connecting, one for each live
  (queued or running) job, or for the job asked for, whatever its status.
* `progress`: the same job JSON while it runs, when its frames moved; at most every
  {PROGRESS_S:g} s per job.
* `params`: `{{"job_id", "params"}}`, parameters posted (`PATCH /api/jobs/{{id}}/params`): the
  full set in force from the job's next frame.
* `applied`: `{{"job_id", "frame", "params"}}`, the change the worker applied from `frame` on.
* `resync`: the client fell more than {QUEUE_MAX} messages behind and missed some; re-read
  `GET /api/jobs`.

A comment (`: heartbeat`) comes every {HEARTBEAT_S:g} s. With a token configured the request
needs `Authorization: Bearer <token>` like every /api route (a browser's EventSource cannot
send it: poll instead). Streams count against `--max-connections`; beyond a quarter of it,
503 with Retry-After. When the server stops, the stream ends (after the messages queued)."""


def _event_kind(kind: str, data: dict[str, Any]) -> dict[str, Any]:
    """`data` of a `kind` event: a JSON string (contentMediaType) holding `data`."""
    return {
        "if": {"properties": {"event": {"const": kind}}},
        "then": {"properties": {"data": {"contentMediaType": "application/json", **data}}},
    }


_JOB_JSON = {"contentSchema": {"$ref": "#/components/schemas/JobPublic"}}
_PARAMS_JSON = {"type": "object", "required": ["job_id", "params"]}
# One event as the OpenAPI 3.1 `schema` of text/event-stream describes it (the `event` and
# `data` fields of the SSE message, `data` being the JSON of the description above).
_EVENT_SCHEMA: dict[str, Any] = {
    "type": "object",
    "required": ["event", "data"],
    "properties": {
        "event": {"enum": ["status", "progress", "params", "applied", "resync"]},
        "data": {"type": "string", "contentMediaType": "application/json"},
        "retry": {"type": "integer"},
    },
    "allOf": [
        _event_kind("status", _JOB_JSON),
        _event_kind("progress", _JOB_JSON),
        _event_kind("params", {"contentSchema": _PARAMS_JSON}),
        _event_kind(
            "applied",
            {"contentSchema": {**_PARAMS_JSON, "required": ["job_id", "frame", "params"]}},
        ),
        _event_kind("resync", {"contentSchema": {"type": "object", "maxProperties": 0}}),
    ],
}


@router.get(
    "/events",
    response_class=StreamingResponse,
    responses={
        200: {"content": {"text/event-stream": {"schema": _EVENT_SCHEMA}}},
        404: {"model": ErrorBody},
        503: {"model": ErrorBody},
    },
    description=_DESCRIPTION,
)
async def job_events(
    runner: RunnerDep,
    streams: EventStreamsDep,
    job: Annotated[str | None, Query(description="follow this job only")] = None,
) -> StreamingResponse:
    client = _Client()
    streams.take(client)
    # Subscribe before reading the first state, so that no change falls between the two.
    unsubscribe = _subscribe(runner, client, job)
    try:
        if job is not None:
            first = [await run_in_threadpool(runner.get, job)]
        else:
            first = await run_in_threadpool(runner.active_jobs)
    except BaseException:
        unsubscribe()
        streams.give(client)
        raise
    closed = False

    def close() -> None:
        nonlocal closed
        if not closed:
            closed = True
            unsubscribe()
            streams.give(client)

    return _EventResponse(_stream(runner, client, close, first), close)


class _EventResponse(StreamingResponse):
    """A stream that unsubscribes however it ends: the generator's own `finally` does not run
    when it is dropped before it started (a client gone before the first byte)."""

    def __init__(self, body: AsyncIterator[str], close: Callable[[], None]) -> None:
        super().__init__(
            body,
            media_type="text/event-stream",
            headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"},
        )
        self._close = close

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        try:
            await super().__call__(scope, receive, send)
        finally:
            self._close()
