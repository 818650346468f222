"""Health, the parameter catalogue and where the viewer listens."""

from __future__ import annotations

from fastapi import APIRouter, Request

from ..deps import viewer_relay_only
from ..models import HealthPublic, ParamsCatalog, ViewerPublic

router = APIRouter(tags=["meta"])


@router.get("/health")
def health(request: Request) -> HealthPublic:
    return HealthPublic(version=request.app.version)


@router.get("/params")
def params_catalog() -> ParamsCatalog:
    """Every tracker parameter: type, range or choices, meaning, and each preset's value."""
    return ParamsCatalog.build()


@router.get("/viewer")
def viewer(request: Request) -> ViewerPublic:
    """Whether the live viser viewer runs, and on which port of this host."""
    handle = getattr(request.app.state, "viewer", None)
    port = getattr(handle, "port", None) if handle is not None else None
    if handle is None:
        return ViewerPublic(enabled=False)
    if viewer_relay_only(request.app.state.settings):  # viser is on loopback: the relay
        return ViewerPublic(enabled=True, port=port, url=f"{request.base_url}viser/")
    url = f"{request.url.scheme}://{request.url.hostname}:{port}/" if port else None
    return ViewerPublic(enabled=True, port=port, url=url)
