"""`psotrack serve`: build the settings once, check the ports, run uvicorn with the app.

Exit codes: 0 after a clean stop (Ctrl-C / SIGTERM), 1 when the app fails to start,
2 for a usage problem (a non-loopback host without a token, a port in use, a data
folder that cannot be created).
"""

from __future__ import annotations

import argparse
import errno
import logging
import os
import signal
import socket
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .exits import EXIT_FAILED, EXIT_OK, fail
from .settings import Settings, default_data_dir, is_loopback

if TYPE_CHECKING:
    import uvicorn

    from .routers.events import EventStreams

TOKEN_ENV = "PSOTRACK_TOKEN"
# Test hook (tests/server/test_reliability_media.py): while the file it names exists, decoding
# children abort, as a decoder crashing on a crafted file would.
DECODE_FAULT_ENV = "PSOTRACK_DECODE_FAULT_FILE"

log = logging.getLogger("psotrack.serve")


class _Stop(Exception):
    """SIGTERM outside uvicorn's own signal handling."""


def _bind(host: str, port: int) -> socket.socket:
    """A listening socket on host:port (raises OSError, e.g. EADDRINUSE)."""
    family, kind, proto, _, address = socket.getaddrinfo(
        host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE
    )[0]
    sock = socket.socket(family, kind, proto)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        if family == socket.AF_INET6:
            sock.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_V6ONLY, 1)
        sock.bind(address)
        sock.listen(2048)
        sock.set_inheritable(True)
    except BaseException:
        sock.close()
        raise
    return sock


def _port_problem(host: str, port: int, what: str, flag: str, error: OSError) -> str:
    if error.errno == errno.EADDRINUSE:
        return (
            f"{what} port {port} on {host} is already in use; stop the other server or choose "
            f"another with {flag}"
        )
    if error.errno == errno.EACCES:
        return (
            f"{what} port {port} on {host} needs privileges; choose a port above 1023 with {flag}"
        )
    return f"cannot listen on {host}:{port} for the {what}: {error.strerror or error}"


def _engine_unreachable(address: str, timeout_s: float = 5.0) -> str | None:
    """Why the Dask scheduler at `address` cannot be reached, or None if it accepts a connection."""
    host, _, port = address.partition("://")[2].rpartition(":")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s).close()
    except OSError as error:
        return (
            f"cannot reach the Dask scheduler at {address}: {error.strerror or error}; "
            "start one with `dask scheduler --host 127.0.0.1` or choose --engine local"
        )
    return None


def build_settings(
    args: argparse.Namespace, environ: dict[str, str] | os._Environ[str]
) -> Settings:
    token = args.token or environ.get(TOKEN_ENV) or None
    data_dir = (
        Path(args.data_dir).expanduser() if args.data_dir else default_data_dir(dict(environ))
    )
    width, sep, height = args.max_video_size.lower().partition("x")
    if not sep or not width.isdigit() or not height.isdigit():
        raise ValueError(f"--max-video-size must be WIDTHxHEIGHT, got {args.max_video_size!r}")
    if args.job_memory_mb is not None and args.job_memory_mb < 0:
        raise ValueError(
            f"--job-memory-mb must be 0 (no limit) or positive, got {args.job_memory_mb:g}"
        )
    fault_file = environ.get(DECODE_FAULT_ENV) or None
    return Settings(
        host=args.host,
        port=args.port,
        viewer_port=args.viewer_port,
        data_dir=data_dir,
        workers=args.workers,
        max_upload_bytes=max(1, int(args.max_upload_mb * 1024 * 1024)),
        max_detections_bytes=max(1, int(args.max_detections_mb * 1024 * 1024)),
        token=token,
        demo=not args.no_demo,
        viewer=not args.no_viewer,
        engine=args.engine,
        max_live_jobs=args.max_jobs,
        max_attempts=args.max_attempts,
        shared_dir=Path(args.shared_dir).expanduser() if args.shared_dir else None,
        inline_video_max_bytes=max(0, int(args.inline_max_mb * 1024 * 1024)),
        max_video_width=int(width),
        max_video_height=int(height),
        max_video_pixels=args.max_video_pixels,
        max_video_frames=args.max_video_frames,
        max_video_duration_s=args.max_video_duration_s,
        max_video_bit_depth=args.max_video_bit_depth,
        decode_memory_bytes=max(1, int(args.decode_memory_mb * 1024 * 1024)),
        job_memory_bytes=None if args.job_memory_mb is None else int(args.job_memory_mb * 2**20),
        decode_fault_file=Path(fault_file) if fault_file else None,
        allow_stream_hosts=tuple(
            entry
            for value in args.allow_stream_hosts
            for entry in value.split(",")
            if entry.strip()
        ),
        stream_window_frames=args.stream_window_frames,
        max_streams=args.max_streams,
    )


def uvicorn_config(app: Any, settings: Settings, *, port: int) -> uvicorn.Config:
    """uvicorn's settings for the app, with the limits of `settings`: connections at once
    (more are answered 503), idle keep-alive seconds, largest request head (more: 400),
    seconds to send a request head (then the connection is closed)."""
    import uvicorn

    from .http_protocol import head_timeout_protocol

    return uvicorn.Config(
        app,
        host=settings.host,
        port=port,
        lifespan="on",
        log_config=None,
        access_log=False,
        ws_max_size=64 * 1024 * 1024,
        timeout_graceful_shutdown=5,
        http=head_timeout_protocol(settings.request_head_timeout_s),
        limit_concurrency=settings.max_connections,
        timeout_keep_alive=settings.keep_alive_s,
        h11_max_incomplete_event_size=settings.max_request_head_bytes,
    )


def uvicorn_server(config: uvicorn.Config, event_streams: EventStreams) -> uvicorn.Server:
    """uvicorn's server, ending the open event streams first when it stops: its graceful
    shutdown waits for every response to finish, which a stream never does, so each Ctrl-C
    would wait out `timeout_graceful_shutdown` and cut the streams off mid-message."""
    import uvicorn

    class Server(uvicorn.Server):
        async def shutdown(self, sockets: list[socket.socket] | None = None) -> None:
            event_streams.end_all()
            await super().shutdown(sockets)

    return Server(config)


def run_serve(args: argparse.Namespace) -> int:
    try:
        settings = build_settings(args, os.environ)
    except ValueError as error:
        return fail("serve", str(error))
    if not is_loopback(settings.host) and not settings.token:
        return fail(
            "serve",
            f"listening on {settings.host} (not loopback) needs an access token: "
            f"pass --token TOKEN or set {TOKEN_ENV}; clients then send "
            "'Authorization: Bearer TOKEN'",
        )
    try:
        settings.data_dir.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        return fail(
            "serve", f"cannot create the data folder {settings.data_dir}: {error.strerror or error}"
        )

    if settings.engine not in ("local", "dask"):
        problem = _engine_unreachable(settings.engine)
        if problem:
            return fail("serve", problem)
    try:
        sock = _bind(settings.host, settings.port)
    except OSError as error:
        return fail("serve", _port_problem(settings.host, settings.port, "API", "--port", error))
    if settings.viewer and settings.viewer_port:
        # viser would silently move to the next free port; refuse instead.
        try:
            _bind(settings.host, settings.viewer_port).close()
        except OSError as error:
            sock.close()
            return fail(
                "serve",
                _port_problem(
                    settings.host, settings.viewer_port, "viewer", "--viewer-port", error
                ),
            )

    logging.basicConfig(
        level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s"
    )
    from .app import create_app

    app = create_app(settings)
    config = uvicorn_config(app, settings, port=sock.getsockname()[1])
    server = uvicorn_server(config, app.state.event_streams)

    def on_term(signum: int, frame: object) -> None:
        raise _Stop()

    previous = signal.signal(signal.SIGTERM, on_term)
    shown = "127.0.0.1" if settings.host in ("0.0.0.0", "::") else settings.host
    log.info(
        "psotrack %s: web UI http://%s:%d/  API docs http://%s:%d/docs  data %s",
        app.version,
        shown,
        config.port,
        shown,
        config.port,
        settings.data_dir,
    )
    try:
        # uvicorn handles SIGINT/SIGTERM itself (graceful shutdown, then the lifespan stops the
        # jobs and the viewer) and re-raises the signal afterwards; that lands here.
        server.run(sockets=[sock])
    except (KeyboardInterrupt, _Stop):
        pass
    finally:
        signal.signal(signal.SIGTERM, previous)
        sock.close()
    if not server.started:
        print("psotrack serve: the server failed to start (see the log above)", file=sys.stderr)
        return EXIT_FAILED
    log.info("psotrack stopped")
    return EXIT_OK
