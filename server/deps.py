"""FastAPI dependencies: the long-lived objects the lifespan put on `app.state`, and auth."""

from __future__ import annotations

import hmac
from typing import Annotated

from fastapi import Depends, HTTPException, Request

from .jobs import JobRunner
from .library import Library
from .settings import Settings, is_loopback
from .store import Store


def get_settings(request: Request) -> Settings:
    return request.app.state.settings


def get_store(request: Request) -> Store:
    return request.app.state.store


def get_library(request: Request) -> Library:
    return request.app.state.library


def get_runner(request: Request) -> JobRunner:
    return request.app.state.runner


SettingsDep = Annotated[Settings, Depends(get_settings)]
StoreDep = Annotated[Store, Depends(get_store)]
LibraryDep = Annotated[Library, Depends(get_library)]
RunnerDep = Annotated[JobRunner, Depends(get_runner)]


def require_token(request: Request, settings: SettingsDep) -> None:
    """With a token configured, every /api request must send `Authorization: Bearer <token>`."""
    if not settings.token:
        return
    scheme, _, given = request.headers.get("authorization", "").partition(" ")
    if scheme.lower() != "bearer" or not hmac.compare_digest(
        given.strip().encode(), settings.token.encode()
    ):
        raise HTTPException(
            status_code=401,
            headers={"WWW-Authenticate": "Bearer"},
            detail="missing or wrong token: send 'Authorization: Bearer <token>'",
        )


def viewer_relay_only(settings: Settings) -> bool:
    """viser's own port cannot check a token. With a token and a non-loopback host, viser
    listens on 127.0.0.1 only and other machines reach it through the token-checked relay
    at /viser/ on the API's port."""
    return bool(settings.token) and not is_loopback(settings.host)
