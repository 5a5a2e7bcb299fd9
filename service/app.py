"""The REST API (FastAPI) under /api/v1: cases, their progress, metrics and files, sweeps, presets, health.

``create_app(settings)`` builds the app: it migrates the database, connects a Celery client to the
broker, puts both on ``app.state`` for the dependencies (service.deps), includes one router per
resource (service/routers) and starts the reaper thread (lost workers -> resume or fail). Errors are
RFC 9457 problem details (service.problems); every operation has a stable ``operationId``.
"""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

from celery import Celery  # type: ignore[import-untyped]
from fastapi import Depends, FastAPI, Request
from fastapi.responses import RedirectResponse
from fastapi.staticfiles import StaticFiles

from engine import __version__
from jobs.celery_app import make_celery
from jobs.db import Database, migrate
from jobs.settings import Settings, load_settings
from service import openapi, problems, schemas, security
from service.deps import reader
from service.reaper import Reaper
from service.routers import artifacts, cases, health, presets, results, sweeps

# the browser viewer (docs/viewer.md): web/ with its npm libraries in web/node_modules, at /ui
# (next to the package in a checkout; in the working directory for a non-editable install)
WEB_DIRS = (Path(__file__).resolve().parent.parent / "web", Path("web"))


def create_app(
    settings: Settings | None = None, celery: Celery | None = None, reaper: bool = True
) -> FastAPI:
    settings = settings or load_settings()
    settings.cases_dir.mkdir(parents=True, exist_ok=True)
    migrate(settings.db_url)
    db = Database(settings.db_url)
    celery = celery or make_celery(settings)
    reaper_thread = Reaper(db, settings, celery) if reaper else None
    access = security.Access(settings.tokens, settings.read_requires_token)

    @asynccontextmanager
    async def lifespan(_: FastAPI) -> AsyncIterator[None]:
        if reaper_thread:
            reaper_thread.start()
        yield
        if reaper_thread:
            reaper_thread.close()
        db.dispose()

    app = FastAPI(
        title="rubble",
        version=__version__,
        description="Bonded-sphere ice sheets breaking against a bridge-pier cone (LIGGGHTS DEM).",
        lifespan=lifespan,
        openapi_url="/api/v1/openapi.json",
        docs_url="/api/v1/docs",
        redoc_url=None,
    )
    app.state.settings, app.state.db, app.state.celery = settings, db, celery
    app.state.access = access

    async def too_large(scope: Any, receive: Any, send: Any, detail: str) -> None:
        request = Request(scope, receive)
        errors = [schemas.FieldError(field="(body)", message=detail)]
        await problems.response(request, 413, "Request body too large", detail, errors)(scope, receive, send)

    app.add_middleware(security.BodyLimit, max_bytes=settings.max_body_bytes, respond=too_large)
    problems.install(app)  # its catch-all middleware is the outermost of ours

    read_routers = (cases.router, results.router, artifacts.router, sweeps.router, presets.router)
    for router in read_routers:
        app.include_router(router, dependencies=[Depends(reader)])
    open_routers = (health.router, presets.open_router)  # health and the final metrics' labels
    for router in open_routers:
        app.include_router(router)  # open when reads need a token
    web_dir = next((d for d in WEB_DIRS if (d / "index.html").is_file()), None)
    if web_dir is not None:
        app.mount("/ui", StaticFiles(directory=web_dir, html=True), name="ui")
        app.add_api_route("/", lambda: RedirectResponse("/ui/"), include_in_schema=False)
    openapi.install(app, access, [*read_routers, *open_routers], open_routers)
    return app
