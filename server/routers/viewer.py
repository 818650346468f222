"""The live viewer through the API's own port (one origin, no second port to open):
GET /viser/ serves viser's single-file client, and the websocket at /viser relays to the
viser server. The client derives its websocket URL from the page URL without its query
and trailing slash, so http://host:8000/viser/ connects to ws://host:8000/viser.

With an access token configured, open /viser/?token=TOKEN once: the page sets a
same-origin cookie that the websocket then presents.
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
from pathlib import Path
from typing import Any

from fastapi import APIRouter, HTTPException, Request, WebSocket
from fastapi.responses import FileResponse, RedirectResponse, Response

router = APIRouter(include_in_schema=False)

TOKEN_COOKIE = "psotrack_viewer_token"
_MAX_FRAME = 64 * 1024 * 1024  # viser itself allows 50 MiB (get_render PNGs, uploads)


def _client_index() -> Path:
    import viser

    return Path(viser.__file__).parent / "client" / "build" / "index.html"


def _token_ok(settings: Any, given: str | None) -> bool:
    if not settings.token:
        return True
    return given is not None and hmac.compare_digest(given.encode(), settings.token.encode())


@router.get("/viser")
def viser_redirect() -> RedirectResponse:
    return RedirectResponse("/viser/")


@router.get("/viser/")
def viser_page(request: Request, token: str | None = None) -> Response:
    settings = request.app.state.settings
    viewer = getattr(request.app.state, "viewer", None)
    if viewer is None:
        raise HTTPException(
            404, "the live viewer is not running (the server was started with --no-viewer)"
        )
    if not _token_ok(settings, token or request.cookies.get(TOKEN_COOKIE)):
        raise HTTPException(401, "missing or wrong token: open /viser/?token=<token>")
    response = FileResponse(
        _client_index(), media_type="text/html", headers={"Cache-Control": "no-cache"}
    )
    if settings.token:
        response.set_cookie(
            TOKEN_COOKIE, settings.token, httponly=True, samesite="strict", path="/viser"
        )
    return response


@router.websocket("/viser")
async def viser_relay(websocket: WebSocket) -> None:
    from websockets.asyncio.client import connect
    from websockets.exceptions import ConnectionClosed

    settings = websocket.app.state.settings
    viewer = getattr(websocket.app.state, "viewer", None)
    if viewer is None or not _token_ok(settings, websocket.cookies.get(TOKEN_COOKIE)):
        await websocket.close(code=1008)
        return
    offered = [p for p in websocket.scope.get("subprotocols", []) if p.startswith("viser-v")]
    try:
        upstream = await connect(
            viewer.local_ws_url,
            subprotocols=offered or None,
            max_size=_MAX_FRAME,
            compression=None,
            open_timeout=10,
        )
    except (TimeoutError, OSError, ConnectionClosed):
        await websocket.close(code=1011)
        return
    await websocket.accept(subprotocol=upstream.subprotocol)

    async def down() -> None:
        async for message in upstream:
            if isinstance(message, bytes):
                await websocket.send_bytes(message)
            else:
                await websocket.send_text(message)

    async def up() -> None:
        while True:
            message = await websocket.receive()
            if message["type"] == "websocket.disconnect":
                return
            data = message.get("bytes")
            await upstream.send(data if data is not None else message.get("text", ""))

    tasks = [asyncio.create_task(down()), asyncio.create_task(up())]
    try:
        await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for task in tasks:
            task.cancel()
        for task in tasks:
            with contextlib.suppress(BaseException):
                await task
        await upstream.close()
        with contextlib.suppress(BaseException):
            await websocket.close()
