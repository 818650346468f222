"""uvicorn's h11 protocol with a deadline for each request head.

uvicorn closes a keep-alive connection that stays idle after a response, but not one that
never sends a complete request head (it waits forever). A few hundred such connections
(slowloris) would hold every slot of `limit_concurrency`, so that everyone else gets 503.
Here a connection is closed when no complete head arrived `head_timeout_s` after it
opened or after its last response. Request bodies are not affected (a slow upload is fine).
"""

from __future__ import annotations

import asyncio
from typing import Any

from uvicorn.protocols.http.h11_impl import H11Protocol


class HeadTimeoutH11Protocol(H11Protocol):
    head_timeout_s: float = 10.0
    _head_deadline: asyncio.TimerHandle | None = None

    def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
        super().connection_made(transport)
        self._arm_head_deadline()

    def on_response_complete(self) -> None:
        super().on_response_complete()
        self._arm_head_deadline()

    def handle_websocket_upgrade(self, event: Any) -> None:
        self._cancel_head_deadline()  # the connection now belongs to the websocket protocol
        super().handle_websocket_upgrade(event)

    def connection_lost(self, exc: Exception | None) -> None:
        self._cancel_head_deadline()
        super().connection_lost(exc)

    def _arm_head_deadline(self) -> None:
        self._cancel_head_deadline()
        if self.transport.is_closing():
            return
        self._head_deadline = self.loop.call_later(self.head_timeout_s, self._on_head_deadline)

    def _cancel_head_deadline(self) -> None:
        deadline = self._head_deadline
        if deadline is not None:
            deadline.cancel()
            self._head_deadline = None

    def _on_head_deadline(self) -> None:
        self._head_deadline = None
        # uvicorn starts a cycle for every request head it has parsed; one still answering
        # (a long upload, a slow job call) is not cut off, and re-arms when it completes.
        in_request = self.cycle is not None and not self.cycle.response_complete
        if not in_request and not self.transport.is_closing():
            self.transport.close()


def head_timeout_protocol(head_timeout_s: float) -> type[HeadTimeoutH11Protocol]:
    """The protocol class for uvicorn's `http=` with this deadline."""
    attributes: dict[str, Any] = {"head_timeout_s": float(head_timeout_s)}
    return type("HeadTimeoutH11Protocol", (HeadTimeoutH11Protocol,), attributes)
