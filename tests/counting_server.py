"""The HTTP server under the stream fixtures (tests/mjpeg_server.py, tests/hls_server.py): threaded,
counting the TCP connections it accepts, and able to cut every open one at once."""

from __future__ import annotations

import contextlib
import socket
import socketserver
import threading
from http.server import BaseHTTPRequestHandler
from typing import Self


class CountingServer:
    """Listens on host:port (0: a free port, kept across restarts). `accepts` counts accepted
    connections; `stop()` closes the listening socket and every open connection (a camera
    that goes away), `start()` listens again on the same port. Subclasses give `_handler()`."""

    def __init__(self, *, host: str, port: int) -> None:
        self.host = host
        self.port = port
        self.accepts = 0
        self._lock = threading.Lock()
        self._connections: set[socket.socket] = set()
        self._server: socketserver.ThreadingTCPServer | None = None
        self._thread: threading.Thread | None = None

    def _handler(self) -> type[BaseHTTPRequestHandler]:
        raise NotImplementedError

    def start(self) -> Self:
        owner = self

        class Server(socketserver.ThreadingTCPServer):
            allow_reuse_address = True
            daemon_threads = True

            def get_request(self) -> tuple[socket.socket, object]:
                request = super().get_request()
                with owner._lock:
                    owner.accepts += 1
                    owner._connections.add(request[0])
                return request

            def shutdown_request(self, request: object) -> None:
                with owner._lock:
                    owner._connections.discard(request)  # type: ignore[arg-type]
                super().shutdown_request(request)  # type: ignore[arg-type]

        self._server = Server((self.host, self.port), self._handler())
        self.port = self._server.server_address[1]
        self._thread = threading.Thread(target=self._server.serve_forever, daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop listening and cut every open connection."""
        server, self._server = self._server, None
        if server is None:
            return
        server.shutdown()
        server.server_close()
        with self._lock:
            connections = list(self._connections)
            self._connections.clear()
        for connection in connections:
            with contextlib.suppress(OSError):
                connection.shutdown(socket.SHUT_RDWR)
            connection.close()
        if self._thread is not None:
            self._thread.join(5)

    def __enter__(self) -> Self:
        return self.start()

    def __exit__(self, *_: object) -> None:
        self.stop()
