"""The FastAPI application: `create_app(settings)`.

The lifespan owns the long-lived objects: the SQLite store, the video library, the job
runner and (when enabled) the viser viewer. Routers only validate, call them, and let
the handlers below turn domain errors into HTTP status codes with `{"detail": "..."}`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import tomllib
from collections.abc import AsyncIterator
from importlib import metadata
from typing import Any

from fastapi import Depends, FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import HTMLResponse, JSONResponse
from fastapi.staticfiles import StaticFiles
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.routing import Match
from swagger_ui_bundle import swagger_ui_path

from core.frames import VideoError
from core.params import ParamError, make_params

from .deps import require_token, viewer_relay_only
from .errors import NotFoundError, ServerError
from .jobs import JobRunner
from .library import Library
from .models import ErrorBody
from .routers import events, exports, jobs, meta, samples, streams, ui, video, videos
from .routers import viewer as viewer_relay
from .settings import REPO_DIR, Settings
from .store import Store
from .streams.jobs import StreamJobs
from .video_render import VideoRenders

log = logging.getLogger(__name__)


def package_version() -> str:
    try:
        return metadata.version("psotrack")
    except metadata.PackageNotFoundError:
        try:
            with open(REPO_DIR / "pyproject.toml", "rb") as handle:
                return str(tomllib.load(handle)["project"]["version"])
        except (OSError, KeyError, tomllib.TOMLDecodeError):
            return "unknown"


def _start_demo(settings: Settings, library: Library, runner: JobRunner, *, loop: bool) -> None:
    """Track the default sample so that a first visit shows a live (or finished) job."""
    try:
        entry = library.sample(settings.default_sample)
    except NotFoundError as error:
        log.warning("no demo job: %s", error)
        return
    # Paced at the clip's own rate so it can be watched; while a viewer shows it, it loops.
    job = runner.submit(entry, make_params({}), pace_fps=entry.fps, loop=loop)
    log.info("demo job %s on sample %s", job.job_id, entry.name)


def _start_viewer(settings: Settings, runner: JobRunner, library: Library) -> Any:
    """The viser viewer (server/viewer, built separately): `start_viewer(settings, runner,
    library)` returns a handle with `stop()` and `port`. A missing viewer is not fatal."""
    try:
        from .viewer import start_viewer
    except ImportError as error:
        log.warning("viewer not available: %s", error)
        return None
    if viewer_relay_only(settings):
        settings = dataclasses.replace(settings, host="127.0.0.1")
    return start_viewer(settings, runner, library)


def create_app(settings: Settings) -> FastAPI:
    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        store = Store(settings.db_path, settings.results_dir)
        interrupted = store.recover_interrupted()
        if interrupted:
            log.warning("marked %d job(s) interrupted by the last stop as failed", len(interrupted))
        library = Library(settings, store)
        leftovers = store.remove_stale_temp_files() + library.remove_orphan_files()
        runner = JobRunner(settings, store, library)
        leftovers += runner.remove_orphan_detections()
        if leftovers:
            log.warning(
                "removed %d file(s) left by an interrupted write or upload: %s",
                len(leftovers),
                ", ".join(sorted(leftovers)),
            )
        runner.start(interrupted=interrupted)  # the executor stops their orphaned attempts
        app.state.settings, app.state.store = settings, store
        app.state.library, app.state.runner = library, runner
        app.state.streams = StreamJobs(settings, runner)
        app.state.viewer = None
        app.state.video_renders = VideoRenders(settings.results_dir)
        try:
            if settings.viewer:
                app.state.viewer = _start_viewer(settings, runner, library)
            if settings.demo:
                _start_demo(settings, library, runner, loop=app.state.viewer is not None)
            yield
        finally:
            app.state.video_renders.close()
            app.state.streams.shutdown()
            runner.shutdown()  # the producer first, then the viewer that shows it
            if app.state.viewer is not None:
                try:
                    app.state.viewer.stop()
                except Exception:
                    log.exception("stopping the viewer failed")
            library.close()
            store.close()

    app = FastAPI(
        title="psotrack",
        version=package_version(),
        summary="Bayes-based object tracking boosted by particle swarm optimisation",
        lifespan=lifespan,
        docs_url=None,  # served below from the packaged Swagger UI: the default loads it from a CDN
    )
    # Reachable before the lifespan has run (e.g. by dependencies in tests).
    app.state.settings = settings
    app.state.event_streams = events.EventStreams(settings.max_connections)
    _add_error_handlers(app)
    _document_errors_as_sent(app)
    api = [Depends(require_token)]
    for router in (
        meta.router,
        samples.router,
        videos.router,
        jobs.router,
        events.router,
        streams.router,
        exports.router,
        video.router,
    ):
        app.include_router(router, prefix="/api", dependencies=api)
    app.include_router(ui.router)
    app.include_router(viewer_relay.router)  # /viser/ page and websocket relay to the viewer
    if settings.static_dir.is_dir():
        app.mount("/static", StaticFiles(directory=settings.static_dir), name="static")
    _add_offline_docs(app)
    return app


def _add_offline_docs(app: FastAPI) -> None:
    """Swagger UI at /docs from the swagger-ui-bundle package, so the docs work offline."""
    app.mount("/docs-assets", StaticFiles(directory=swagger_ui_path), name="docs-assets")

    @app.get("/docs", include_in_schema=False)
    def docs() -> HTMLResponse:
        return get_swagger_ui_html(
            openapi_url=app.openapi_url or "/openapi.json",
            title=f"{app.title} API",
            swagger_js_url="/docs-assets/swagger-ui-bundle.js",
            swagger_css_url="/docs-assets/swagger-ui.css",
            swagger_favicon_url="/docs-assets/favicon-32x32.png",
        )


def _document_errors_as_sent(app: FastAPI) -> None:
    """Make the OpenAPI document describe the error bodies the handlers below send: every
    4xx/5xx is JSON `{"detail": "..."}` (FastAPI would document its own 422 list of
    objects, and a text/plain or image route's errors as text or images)."""
    generate = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is not None:
            return app.openapi_schema
        schema = generate()
        components = schema.setdefault("components", {}).setdefault("schemas", {})
        components.setdefault("ErrorBody", ErrorBody.model_json_schema())
        error_content = {"application/json": {"schema": {"$ref": "#/components/schemas/ErrorBody"}}}
        for path_item in schema.get("paths", {}).values():
            for operation in path_item.values():
                if "requestBody" in operation:  # Starlette's answer to a body it cannot decode
                    operation.setdefault("responses", {}).setdefault(
                        "400", {"description": "the request body cannot be parsed"}
                    )
                for code, response in operation.get("responses", {}).items():
                    if code[:1] in ("4", "5"):
                        response["content"] = dict(error_content)
        for unused in ("HTTPValidationError", "ValidationError"):
            components.pop(unused, None)
        return schema

    app.openapi = openapi  # type: ignore[method-assign]


def _allowed_methods(request: Request) -> str:
    """Every method some route serves at this path (Starlette names only the first route's)."""
    allowed = [
        method
        for method in ("GET", "HEAD", "POST", "PUT", "PATCH", "DELETE")
        if any(
            route.matches({**request.scope, "method": method})[0] == Match.FULL
            for route in request.app.router.routes
        )
    ]
    return ", ".join(allowed)


def _validation_message(error: RequestValidationError) -> str:
    parts = []
    for item in error.errors():
        loc = [str(p) for p in item.get("loc", ())]
        if loc and loc[0] == "body":
            loc = loc[1:]
        where = ".".join(loc) or "request body"
        message = str(item.get("msg", "invalid"))
        message = message.removeprefix("Value error, ")
        parts.append(f"{where}: {message}")
    return "; ".join(parts) or "invalid request"


def _add_error_handlers(app: FastAPI) -> None:
    def detail(status: int, message: str, headers: dict[str, str] | None = None) -> JSONResponse:
        return JSONResponse({"detail": message}, status_code=status, headers=headers)

    @app.exception_handler(ServerError)
    async def server_error(_: Request, error: ServerError) -> JSONResponse:
        retry_after = getattr(error, "retry_after_s", None)
        return detail(
            error.status_code,
            str(error),
            {"Retry-After": str(retry_after)} if retry_after is not None else None,
        )

    @app.exception_handler(ParamError)
    async def param_error(_: Request, error: ParamError) -> JSONResponse:
        return detail(422, str(error))

    @app.exception_handler(VideoError)
    async def video_error(_: Request, error: VideoError) -> JSONResponse:
        return detail(422, str(error))

    @app.exception_handler(RequestValidationError)
    async def validation_error(_: Request, error: RequestValidationError) -> JSONResponse:
        return detail(422, _validation_message(error))

    @app.exception_handler(StarletteHTTPException)
    async def http_error(request: Request, error: StarletteHTTPException) -> JSONResponse:
        headers = getattr(error, "headers", None)
        if error.status_code == 405:
            headers = {**(headers or {}), "Allow": _allowed_methods(request)}
        return detail(error.status_code, str(error.detail), headers)

    @app.exception_handler(Exception)
    async def unexpected(_: Request, error: Exception) -> JSONResponse:
        log.exception("unhandled error")
        return detail(500, f"internal server error ({type(error).__name__})")
