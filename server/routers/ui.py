"""The web UI: `static/index.html` at `/` (a pointer to the API docs until it exists)."""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import FileResponse, HTMLResponse, Response

from ..deps import SettingsDep

router = APIRouter(include_in_schema=False)

_PLACEHOLDER = """<!doctype html><html><head><meta charset="utf-8"><title>psotrack</title></head>
<body><h1>psotrack</h1><p>The web UI is not installed. The REST API is documented at
<a href="/docs">/docs</a>; jobs are listed at <a href="/api/jobs">/api/jobs</a>.</p>
</body></html>"""


@router.get("/")
def index(settings: SettingsDep) -> Response:
    page = settings.static_dir / "index.html"
    if page.is_file():
        return FileResponse(page, media_type="text/html", headers={"Cache-Control": "no-cache"})
    return HTMLResponse(_PLACEHOLDER)
