"""GET /api/events against a real `psotrack serve`: a job's status, progress and parameter
changes arrive as Server-Sent Events; clients that never read do not hold anything up; the
stream count is capped; the bearer token is required as on every /api route. And, in
process, the hand-over from the publishing thread to a client's bounded queue."""

from __future__ import annotations

import asyncio
import contextlib
import json
import socket
import threading
import time
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import httpx
import pytest
from support import (
    assert_error,
    free_port,
    serve,
    serving,
    stop,
    wait_job,
    wait_ready,
    wait_until,
)

from server.errors import BusyError
from server.jobs import EventBus, JobEvent
from server.routers import events as events_router

PACE_FPS = 50  # three_movers has 150 frames: a 3 s job


class EventReader:
    """Reads an event stream on a thread: `events` gets (receive time, kind, data) tuples;
    `ended` is set when the stream ends, with `error` what broke it, if anything."""

    def __init__(self, base: str, path: str = "/api/events", **headers: str) -> None:
        self.events: list[tuple[float, str, Any]] = []
        self.comments: list[str] = []
        self.status: int | None = None
        self.content_type = ""
        self.ended = threading.Event()
        self.error: BaseException | None = None
        self._socket: socket.socket | None = None
        self._client = httpx.Client(base_url=base, timeout=httpx.Timeout(5, read=60))
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._read, args=(path, headers), daemon=True)
        self._thread.start()
        wait_until(
            lambda: self.status is not None or self.ended.is_set(), "the event stream to answer"
        )

    def _read(self, path: str, headers: dict[str, str]) -> None:
        try:
            self._read_stream(path, headers)
        except (httpx.HTTPError, OSError) as error:
            if not self._stop.is_set():  # closed by close(): expected
                self.error = error
        finally:
            self.ended.set()

    def _read_stream(self, path: str, headers: dict[str, str]) -> None:
        with self._client.stream("GET", path, headers=headers) as response:
            self.content_type = response.headers.get("content-type", "")
            self._socket = response.extensions["network_stream"].get_extra_info("socket")
            self.status = response.status_code
            kind = ""
            for line in response.iter_lines():
                if self._stop.is_set():
                    return
                if line.startswith("event: "):
                    kind = line[len("event: ") :]
                elif line.startswith("data: "):
                    self.events.append((time.monotonic(), kind, json.loads(line[len("data: ") :])))
                elif line.startswith(":"):
                    self.comments.append(line)

    def of(self, job_id: str, kind: str | None = None) -> list[tuple[float, str, Any]]:
        return [
            e
            for e in list(self.events)
            if e[2].get("job_id") == job_id and (kind is None or e[1] == kind)
        ]

    def close(self) -> None:
        """Disconnect, as a client that goes away does (closing the httpx client would not
        end a stream that another thread reads), and fail on what broke the stream."""
        self._stop.set()
        if self._socket is not None and not self.ended.is_set():
            with contextlib.suppress(OSError):
                self._socket.shutdown(socket.SHUT_RDWR)
        self._thread.join(5)
        self._client.close()
        assert self.ended.is_set(), "the stream did not end"
        assert self.error is None, f"the stream broke: {self.error!r}"


def _statuses(reader: EventReader, job_id: str) -> list[str]:
    seen: list[str] = []
    for _, _, job in reader.of(job_id, "status"):
        if not seen or seen[-1] != job["status"]:
            seen.append(job["status"])
    return seen


def test_events_follow_a_job_from_queued_to_done(tmp_path: Path) -> None:
    with serving(tmp_path, "--no-demo") as base, httpx.Client(base_url=base) as client:
        assert_error(client.get("/api/events?job=nope"), 404, "nope")
        everything = EventReader(base)
        assert everything.status == 200
        assert everything.content_type.startswith("text/event-stream")
        job = client.post("/api/jobs", json={"sample": "three_movers", "pace_fps": PACE_FPS})
        assert job.status_code == 201
        job_id = job.json()["job_id"]
        one = EventReader(base, f"/api/events?job={job_id}")
        other = client.post("/api/jobs", json={"sample": "occlusion"}).json()["job_id"]

        wait_until(lambda: everything.of(job_id, "progress"), "a progress event", 15)
        patched = client.patch(f"/api/jobs/{job_id}/params", json={"particles": 31})
        assert patched.status_code == 200
        done = wait_job(client, job_id, 30)
        assert done["status"] == "done"
        wait_job(client, other, 30)
        wait_until(lambda: "done" in _statuses(everything, job_id), "the done event", 5)
        wait_until(lambda: "done" in _statuses(one, job_id), "the done event (?job=)", 5)

        assert _statuses(everything, job_id) == ["queued", "running", "done"]
        # The status event says what GET /api/jobs/{id} says, field for field.
        assert everything.of(job_id, "status")[-1][2] == client.get(f"/api/jobs/{job_id}").json()

        (params,) = everything.of(job_id, "params")
        assert params[2]["params"]["particles"] == 31
        assert params[2]["params"] == done["params"]  # the full set in force
        (applied,) = everything.of(job_id, "applied")
        assert applied[2]["params"] == {"particles": 31}
        assert 0 < applied[2]["frame"] < 150

        progress = everything.of(job_id, "progress")
        frames = [e[2]["frames_done"] for e in progress]
        assert frames == sorted(set(frames)) and frames[-1] <= 150
        running_at = everything.of(job_id, "status")[1][0]
        done_at = everything.of(job_id, "status")[-1][0]
        # At most 4 per second (PROGRESS_S), and not just one at the end.
        assert 3 <= len(progress) <= (done_at - running_at) / events_router.PROGRESS_S + 2

        # ?job= sends that job only, starting with its state when the stream opened.
        assert {e[2]["job_id"] for e in one.events} == {job_id}
        assert one.events[0][1] == "status"
        assert _statuses(one, job_id)[-1] == "done"
        assert one.of(job_id, "params") and one.of(job_id, "applied")
        assert _statuses(everything, other)[-1] == "done"
        everything.close()
        one.close()


def _stalled_stream(port: int) -> socket.socket:
    """A client that asks for the event stream and never reads a byte of it."""
    sock = socket.socket()
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    sock.connect(("127.0.0.1", port))
    sock.sendall(b"GET /api/events HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
    sock.settimeout(10)
    return sock


def _probe(client: httpx.Client, path: str = "/api/events") -> httpx.Response:
    """Open a stream and close it at once: its status and headers (and an error's body)."""
    with client.stream("GET", path) as response:
        if response.status_code != 200:
            response.read()
        return response


def test_stalled_clients_hold_nothing_up_and_streams_are_capped(tmp_path: Path) -> None:
    with serving(tmp_path, "--no-demo") as base, httpx.Client(base_url=base) as client:
        port = int(base.rsplit(":", 1)[1])
        reader = EventReader(base)
        limit = 256 // events_router.STREAMS_SHARE  # the default --max-connections
        stalled = [_stalled_stream(port) for _ in range(limit - 1)]
        for sock in stalled:  # each stream open before the next request
            assert sock.recv(12, socket.MSG_PEEK) == b"HTTP/1.1 200"
        try:
            over = _probe(client)
            assert_error(over, 503, "event streams")
            assert over.headers["retry-after"] == str(events_router.STREAMS_RETRY_AFTER_S)

            job_id = client.post(
                "/api/jobs", json={"sample": "three_movers", "pace_fps": PACE_FPS}
            ).json()["job_id"]
            health_s, patch_s = [], []
            for i in range(100):  # every PATCH publishes to all 64 streams
                started = time.monotonic()
                client.patch(f"/api/jobs/{job_id}/params", json={"particles": 30 + i % 2})
                patch_s.append(time.monotonic() - started)
                started = time.monotonic()
                assert client.get("/api/health").status_code == 200
                health_s.append(time.monotonic() - started)
            assert wait_job(client, job_id, 30)["status"] == "done"
            wait_until(lambda: "done" in _statuses(reader, job_id), "the done event", 5)
            assert len(reader.of(job_id, "params")) == 100
            # A stall behind stalled clients would be the 60 s read timeout; 3 s is load margin.
            assert max(health_s) < 3.0, f"health took up to {max(health_s):.2f} s"
            assert max(patch_s) < 3.0, f"PATCH took up to {max(patch_s):.2f} s"
        finally:
            for sock in stalled:
                sock.close()
            reader.close()
        # Closed streams give their places back.
        wait_until(lambda: _probe(client).status_code == 200, "a stream to open again")


def _answers(url: str) -> httpx.Response | None:
    try:
        return httpx.get(url, timeout=1)
    except httpx.TransportError:
        return None


def test_events_need_the_token(tmp_path: Path) -> None:
    port = free_port()
    base = f"http://127.0.0.1:{port}"
    process = serve(tmp_path, port, "--no-demo", viewer_port=False, env={"PSOTRACK_TOKEN": "s3"})
    try:
        wait_until(lambda: _answers(base + "/api/health"), "the server to answer", 30)
        assert_error(httpx.get(base + "/api/events"), 401, "token")
        reader = EventReader(base, Authorization="Bearer s3")
        assert reader.status == 200
        reader.close()
    finally:
        stop(process, check=False)


def test_stopping_the_server_ends_its_event_streams(tmp_path: Path) -> None:
    """Ctrl-C with streams open, one job running: each stream ends as a response should (its
    last chunk sent), not cut off when uvicorn's graceful shutdown runs out of time waiting
    for responses that never end; the server exits cleanly."""
    port = free_port()
    base = f"http://127.0.0.1:{port}"
    process = serve(tmp_path, port, "--no-demo", viewer_port=False)
    try:
        wait_ready(process, base)
        job_id = httpx.post(
            base + "/api/jobs", json={"sample": "three_movers", "pace_fps": 10}
        ).json()["job_id"]
        everything = EventReader(base)
        one = EventReader(base, f"/api/events?job={job_id}")
        for reader in (everything, one):  # both streams busy when the server stops
            wait_until(lambda r=reader: r.of(job_id, "progress"), "a progress event", 15)
        assert not everything.ended.is_set() and not one.ended.is_set()
    finally:
        code, err = stop(process, check=False)
    assert code == 0, err
    for reader in (everything, one):
        assert reader.ended.wait(5), "the stream outlived the server"
        # httpx raises RemoteProtocolError for a stream cut off before its last chunk.
        assert reader.error is None, f"the stream broke: {reader.error!r}"
    assert "timeout graceful shutdown exceeded" not in (err or "")


def test_ending_the_streams_sends_what_is_queued_then_refuses_new_ones() -> None:
    """What the server does on stopping (EventStreams.end_all, on the event loop): each open
    stream sends what it has queued and ends, giving its place back; new ones get 503."""
    streams = events_router.EventStreams(256)

    async def stop_while_streaming() -> list[str]:
        client = events_router._Client()
        streams.take(client)
        runner: Any = SimpleNamespace(events=EventBus())
        body = events_router._stream(runner, client, lambda: streams.give(client), [])
        sent = [await anext(body)]  # retry:
        client.offer("event: resync\ndata: {}\n\n", None)
        streams.end_all()
        client.offer("event: late\ndata: {}\n\n", None)  # after the end: dropped
        sent += [message async for message in body]
        return sent

    sent = asyncio.run(asyncio.wait_for(stop_while_streaming(), 5))
    assert sent == [f"retry: {events_router.RETRY_MS}\n\n", "event: resync\ndata: {}\n\n"]
    with pytest.raises(BusyError, match="stopping"):
        streams.take(events_router._Client())
    assert not streams._open


def test_a_client_that_does_not_read_gets_resync_and_never_blocks_the_publisher() -> None:
    """The bus publishes on worker threads; a client whose queue is full loses what is
    queued for one `resync`, and the publisher goes on at once."""
    bus = EventBus()
    loop = asyncio.new_event_loop()
    thread = threading.Thread(target=loop.run_forever, daemon=True)
    thread.start()
    try:

        async def open_client() -> Any:
            client = events_router._Client()
            runner: Any = SimpleNamespace(events=bus)
            return client, events_router._subscribe(runner, client, None)

        client, unsubscribe = asyncio.run_coroutine_threadsafe(open_client(), loop).result(5)
        count = events_router.QUEUE_MAX * 10
        started = time.monotonic()
        for i in range(count):
            bus.publish(JobEvent("applied", "j", params={"particles": i}, frame=i))
        publish_s = time.monotonic() - started

        async def drain() -> list[str]:
            await asyncio.sleep(0)  # the handed-over calls run first
            return [client.queue.get_nowait()[0] for _ in range(client.queue.qsize())]

        queued = asyncio.run_coroutine_threadsafe(drain(), loop).result(5)
        unsubscribe()
        assert not bus.active
    finally:
        loop.call_soon_threadsafe(loop.stop)
        thread.join(5)
        loop.close()
    assert publish_s < 2.0
    assert 0 < len(queued) <= events_router.QUEUE_MAX
    resyncs = [i for i, message in enumerate(queued) if message.startswith("event: resync")]
    assert len(resyncs) == 1
    after = [json.loads(m.split("data: ", 1)[1])["frame"] for m in queued[resyncs[0] + 1 :]]
    # What follows the resync is the newest events, in order, up to the last one published.
    assert after == list(range(count - len(after), count))
