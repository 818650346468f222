"""Security defaults and limits (README.md#operations-and-security): loopback unless a token is set,
the token on every API route and on the viewer, no CORS, samples by name only, no outbound traffic
(viser's share tunnel neutralised), upload concurrency, uvicorn's connection / keep-alive /
head-size limits. Traffic goes to 127.0.0.1 only."""

from __future__ import annotations

import asyncio
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from support import make_settings, mover_clip

from server.app import create_app
from server.cli import build_parser
from server.serve_cmd import run_serve, uvicorn_config
from server.settings import Settings

W, H, FRAMES = 96, 72, 20


@pytest.fixture(scope="module")
def samples_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("samples")
    mover_clip(root / "mover", W, H, FRAMES, seed=4, name="video.mp4")
    return root


@pytest.fixture
def settings(tmp_path: Path, samples_dir: Path) -> Settings:
    return make_settings(tmp_path, samples_dir, workers=1)


def detail(response, status: int) -> str:
    assert response.status_code == status, response.text
    return response.json()["detail"]


# Defaults -------------------------------------------------------------------------------


def test_defaults_are_loopback_and_no_token() -> None:
    settings = Settings()
    assert (settings.host, settings.token) == ("127.0.0.1", None)
    args = build_parser().parse_args(["serve"])
    assert args.host == "127.0.0.1"


@pytest.mark.parametrize("host", ["0.0.0.0", "::", "192.0.2.10", "example.org"])
def test_any_non_loopback_host_needs_a_token(
    tmp_path: Path, capsys, monkeypatch, host: str
) -> None:
    monkeypatch.delenv("PSOTRACK_TOKEN", raising=False)
    args = build_parser().parse_args(
        ["serve", "--host", host, "--data-dir", str(tmp_path), "--no-viewer"]
    )
    assert run_serve(args) == 2
    err = capsys.readouterr().err
    assert "needs an access token" in err and host in err
    assert not (tmp_path / "psotrack.sqlite3").exists()  # refused before anything started


def test_no_cors_headers_by_default(client: TestClient) -> None:
    origin = {"Origin": "http://evil.example"}
    preflight = client.options(
        "/api/jobs", headers={**origin, "Access-Control-Request-Method": "POST"}
    )
    assert preflight.status_code == 405
    for response in (
        preflight,
        client.get("/api/jobs", headers=origin),
        client.post("/api/jobs", json={"sample": "nope"}, headers=origin),
    ):
        assert not [h for h in response.headers if h.lower().startswith("access-control-")], (
            response.headers
        )


def test_the_token_guards_every_api_operation(tmp_path: Path, samples_dir: Path) -> None:
    with TestClient(
        create_app(make_settings(tmp_path, samples_dir, workers=1, token="t0k"))
    ) as client:
        paths = client.get("/openapi.json").json()["paths"]
        operations = [
            (method, path)
            for path, item in paths.items()
            if path.startswith("/api/")
            for method in item
        ]
        assert len(operations) >= 15
        for method, path in operations:
            url = (
                path.replace("{job_id}", "x")
                .replace("{video_id}", "x")
                .replace("{index}", "0")
                .replace("{name}", "x")
            )
            for headers in ({}, {"Authorization": "Bearer wrong"}, {"Authorization": "Basic t0k"}):
                response = client.request(method.upper(), url, headers=headers)
                assert "token" in detail(response, 401), (method, path)
                assert response.headers["www-authenticate"] == "Bearer"
        assert client.get("/api/health", headers={"Authorization": "Bearer t0k"}).status_code == 200
        assert client.get("/openapi.json").status_code == 200  # the schema is public; no data in it


def _listening_addresses(port: int) -> set[str]:
    """Local addresses with a socket listening on `port` (from /proc/net/tcp, tcp6)."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            local, state = line.split()[1], line.split()[3]
            address, port_hex = local.rsplit(":", 1)
            if state == "0A" and int(port_hex, 16) == port:  # 0A: LISTEN
                found.add(address)
    return found


def test_viewer_with_a_token_listens_on_loopback_and_is_reached_through_the_relay(
    tmp_path: Path, samples_dir: Path
) -> None:
    """viser cannot check a token itself; with one set and a public host it must not be
    reachable from other machines, only through /viser/ which checks the token."""
    if not Path("/proc/net/tcp").exists():
        pytest.skip("needs /proc/net/tcp")
    settings = make_settings(
        tmp_path, samples_dir, workers=1, host="0.0.0.0", token="s3cret", viewer=True, viewer_port=0
    )
    with TestClient(create_app(settings)) as client:
        viewer = client.app.state.viewer
        assert viewer is not None
        assert _listening_addresses(viewer.port) == {"0100007F"}  # 127.0.0.1 only
        info = client.get("/api/viewer", headers={"Authorization": "Bearer s3cret"}).json()
        assert info["enabled"] is True and info["url"].endswith("/viser/")
        assert detail(client.get("/viser/"), 401).startswith("missing or wrong token")
        assert client.get("/viser/?token=wrong").status_code == 401
        assert client.get("/viser/?token=s3cret").status_code == 200


def test_samples_are_resolved_by_name_only(client: TestClient, samples_dir: Path) -> None:
    assert [s["name"] for s in client.get("/api/samples").json()] == ["mover"]
    hostile = [
        "../mover",
        "mover/../mover",
        "..",
        ".",
        "/etc/passwd",
        str(samples_dir / "mover"),
        "mover/video.mp4",
        "..%2F..%2Fetc",
        "mover\x00",
    ]
    for name in hostile:
        assert "no sample named" in detail(client.post("/api/jobs", json={"sample": name}), 404), (
            name
        )
        assert detail(client.post("/api/jobs", json={"video_id": f"sample:{name}"}), 404)
    assert client.get("/api/samples/..%2Fmover").status_code == 404
    assert client.get("/api/samples/%2E%2E").status_code == 404
    assert client.get("/api/jobs").json() == []


def test_viser_share_tunnel_is_neutralised(tmp_path: Path, samples_dir: Path, monkeypatch) -> None:
    """No outbound traffic: neither a direct call nor a client's ShareUrlRequest opens the
    tunnel to share.viser.studio, and no socket connects anywhere but loopback."""
    import viser._tunnel
    from viser_client import ViserProtocolClient

    tunnels: list[object] = []
    outbound: list[object] = []

    def no_tunnel(self, *args, **kwargs) -> None:
        tunnels.append(args)
        raise AssertionError("the share tunnel was opened")

    real_connect, real_connect_ex = socket.socket.connect, socket.socket.connect_ex

    def checked(real):
        def connect(sock, address):
            host = address[0] if isinstance(address, tuple) else ""
            if isinstance(address, tuple) and host not in ("127.0.0.1", "::1", "localhost"):
                outbound.append(address)
                raise OSError("outbound connection refused by the test")
            return real(sock, address)

        return connect

    monkeypatch.setattr(viser._tunnel.ViserTunnel, "__init__", no_tunnel)
    monkeypatch.setattr(socket.socket, "connect", checked(real_connect))
    monkeypatch.setattr(socket.socket, "connect_ex", checked(real_connect_ex))
    settings = make_settings(
        tmp_path, samples_dir, workers=1, viewer=True, viewer_port=0, demo=True
    )
    with TestClient(create_app(settings)) as client:
        viewer = client.app.state.viewer
        assert viewer.server.request_share_url() is None
        protocol = ViserProtocolClient(f"ws://127.0.0.1:{viewer.port}/")
        try:
            assert protocol.replay_done.wait(10)
            protocol._send({"type": "ShareUrlRequest"})
            time.sleep(0.5)  # the request is handled on viser's thread pool
            assert viewer.server.request_share_url() is None
        finally:
            protocol.close()
    assert tunnels == [] and outbound == []


# Limits -------------------------------------------------------------------------------


def test_uploads_beyond_the_concurrency_limit_get_503_with_retry_after(
    tmp_path: Path, samples_dir: Path
) -> None:
    settings = make_settings(
        tmp_path, samples_dir, workers=1, max_concurrent_uploads=1, upload_retry_after_s=7
    )
    app = create_app(settings)
    clip = (samples_dir / "mover" / "video.mp4").read_bytes()
    boundary = b"limitb"
    body = (
        b"--"
        + boundary
        + b'\r\nContent-Disposition: form-data; name="file"; filename="c.mp4"\r\n\r\n'
        + clip
        + b"\r\n--"
        + boundary
        + b"--\r\n"
    )
    headers = [
        (b"content-type", b"multipart/form-data; boundary=" + boundary),
        (b"host", b"127.0.0.1"),
    ]

    def scope() -> dict:
        return {
            "type": "http",
            "asgi": {"version": "3.0"},
            "http_version": "1.1",
            "method": "POST",
            "scheme": "http",
            "path": "/api/videos",
            "raw_path": b"/api/videos",
            "query_string": b"",
            "root_path": "",
            "headers": headers,
            "client": ("127.0.0.1", 1),
            "server": ("127.0.0.1", 80),
            "state": {},
        }

    async def call(receive) -> tuple[int, dict, bytes]:
        sent: list[dict] = []

        async def send(message: dict) -> None:
            sent.append(message)

        await app(scope(), receive, send)
        start = next(m for m in sent if m["type"] == "http.response.start")
        return (
            start["status"],
            {k.decode(): v.decode() for k, v in start["headers"]},
            b"".join(m.get("body", b"") for m in sent if m["type"] == "http.response.body"),
        )

    async def main() -> tuple:
        async with app.router.lifespan_context(app):
            release = asyncio.Event()
            first_started = asyncio.Event()
            sent_first = 0

            async def slow_receive() -> dict:  # the first upload stalls half-way
                nonlocal sent_first
                sent_first += 1
                if sent_first == 1:
                    first_started.set()
                    return {
                        "type": "http.request",
                        "body": body[: len(body) // 2],
                        "more_body": True,
                    }
                await release.wait()
                return {"type": "http.request", "body": body[len(body) // 2 :], "more_body": False}

            chunks = [body[i : i + 4096] for i in range(0, len(body), 4096)]
            pulled = 0

            async def quick_receive() -> dict:
                nonlocal pulled
                pulled += 1
                return {
                    "type": "http.request",
                    "body": chunks[pulled - 1],
                    "more_body": pulled < len(chunks),
                }

            first = asyncio.create_task(call(slow_receive))
            await first_started.wait()
            second = await call(quick_receive)
            drained = pulled
            release.set()
            return await first, second, drained, len(chunks)

    first, second, drained, total = asyncio.run(main())
    assert first[0] == 201, first
    status, response_headers, text = second
    assert status == 503 and response_headers["retry-after"] == "7", second
    assert b"uploads are in progress" in text and b"retry in 7 s" in text
    assert drained == total  # the body was read to its end, so the client sees the answer
    assert len(list(settings.videos_dir.iterdir())) == 1  # only the accepted clip


@pytest.fixture
def live_uvicorn(tmp_path: Path, samples_dir: Path, request) -> Iterator[tuple[int, Settings]]:
    """uvicorn with serve_cmd's configuration, in a thread, on 127.0.0.1."""
    import uvicorn

    settings = make_settings(
        tmp_path,
        samples_dir,
        workers=1,
        max_connections=4,
        keep_alive_s=1,
        max_request_head_bytes=8192,
        request_head_timeout_s=1.0,
        **getattr(request, "param", {}),
    )
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    sock.listen(64)
    port = sock.getsockname()[1]
    server = uvicorn.Server(uvicorn_config(create_app(settings), settings, port=port))
    server.install_signal_handlers = lambda: None  # type: ignore[method-assign]
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    deadline = time.monotonic() + 20
    while not server.started:
        assert time.monotonic() < deadline and thread.is_alive(), "uvicorn did not start"
        time.sleep(0.02)
    try:
        yield port, settings
    finally:
        server.should_exit = True
        thread.join(15)
        sock.close()


def _read_response(conn: socket.socket) -> bytes:
    """One whole HTTP response (head and Content-Length body): the body may come in a later
    segment than the head, and a test that then waits for the close must not read it instead."""
    data = b""
    while b"\r\n\r\n" not in data:
        chunk = conn.recv(65536)
        if not chunk:
            return data
        data += chunk
    head, _, body = data.partition(b"\r\n\r\n")
    length = next(
        (
            int(line.split(b":", 1)[1])
            for line in head.split(b"\r\n")
            if line.lower().startswith(b"content-length:")
        ),
        0,
    )
    while len(body) < length:
        chunk = conn.recv(65536)
        if not chunk:
            break
        body += chunk
    return head + b"\r\n\r\n" + body


def _request(port: int, head: bytes, timeout_s: float = 5.0) -> bytes:
    with socket.create_connection(("127.0.0.1", port), timeout=timeout_s) as conn:
        conn.sendall(head)
        return conn.recv(65536)


def test_uvicorn_limits_connections_keep_alive_and_head_size(
    live_uvicorn: tuple[int, Settings],
) -> None:
    port, settings = live_uvicorn
    ok = b"GET /api/health HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n"
    assert _request(port, ok).startswith(b"HTTP/1.1 200")

    # A request head that grows past the limit without ending is refused (h11 checks the
    # unparsed buffer: a complete head read in one go is parsed whatever its size).
    endless = b"GET /api/health HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Pad: " + b"a" * 20_000
    answer = _request(port, endless)
    assert answer.startswith(b"HTTP/1.1 400"), answer[:80]

    # An idle keep-alive connection is closed after keep_alive_s.
    with socket.create_connection(("127.0.0.1", port), timeout=5) as conn:
        conn.sendall(ok)
        assert _read_response(conn).startswith(b"HTTP/1.1 200")
        started = time.monotonic()
        assert conn.recv(1) == b""  # closed by the server
        assert time.monotonic() - started < settings.keep_alive_s + 2

    # A connection that never completes a request head is closed after request_head_timeout_s
    # (uvicorn alone waits forever), on a fresh connection and after a response alike.
    with (
        socket.create_connection(("127.0.0.1", port), timeout=5) as silent,
        socket.create_connection(("127.0.0.1", port), timeout=5) as partial,
        socket.create_connection(("127.0.0.1", port), timeout=5) as second,
    ):
        partial.sendall(b"GET /api/health HTTP/1.1\r\nHo")
        second.sendall(ok)
        assert _read_response(second).startswith(b"HTTP/1.1 200")
        second.sendall(b"GET /api/health HTTP/1.1\r\n")  # the next head, never finished
        started = time.monotonic()
        assert silent.recv(1) == b"" and partial.recv(1) == b"" and second.recv(1) == b""
        assert time.monotonic() - started < settings.request_head_timeout_s + 2

    # A request whose body takes longer than the head deadline is not cut off.
    with socket.create_connection(("127.0.0.1", port), timeout=10) as slow:
        body = b'{"sample": "nope"}'
        slow.sendall(
            b"POST /api/jobs HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
            b"Content-Length: %d\r\n\r\n" % len(body) + body[:5]
        )
        time.sleep(settings.request_head_timeout_s + 0.5)
        slow.sendall(body[5:])
        assert slow.recv(65536).startswith(b"HTTP/1.1 404")

    # More connections than max_connections at once: the extra request gets 503.
    held = []
    try:
        for _ in range(settings.max_connections):
            conn = socket.create_connection(("127.0.0.1", port), timeout=5)
            held.append(conn)
        time.sleep(0.2)
        assert _request(port, ok).startswith(b"HTTP/1.1 503")
    finally:
        for conn in held:
            conn.close()
    time.sleep(0.2)
    assert _request(port, ok).startswith(b"HTTP/1.1 200")


@pytest.mark.parametrize(
    "live_uvicorn", [{"viewer": True, "viewer_port": 0, "demo": True}], indirect=True
)
def test_the_head_deadline_leaves_websockets_alone(live_uvicorn: tuple[int, Settings]) -> None:
    """The viewer's relay websocket outlives request_head_timeout_s."""
    import viser
    from websockets.sync.client import connect

    port, settings = live_uvicorn
    with connect(
        f"ws://127.0.0.1:{port}/viser",
        subprotocols=[f"viser-v{viser.__version__}"],
        max_size=None,
        compression=None,
        open_timeout=10,
    ) as ws:
        ws.recv(timeout=10)
        time.sleep(settings.request_head_timeout_s + 1.0)
        pong = ws.ping()  # still open: the relay and viser answer a ping
        deadline = time.monotonic() + 10
        while not pong.is_set() and time.monotonic() < deadline:
            ws.recv(timeout=10)  # keep reading, or the client's queue stops it reading the pong
        assert pong.is_set()
