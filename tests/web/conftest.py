"""A real stack for the viewer's browser tests: Redis on a free port, one Celery prefork worker, the API
(with the viewer at /ui) on uvicorn, SQLite in a temporary data dir; and headless Debian chromium."""

from __future__ import annotations

import os
import shutil
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import pytest

from jobs import local
from jobs.settings import Settings, load_settings
from service.local import ApiServer

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--enable-unsafe-swiftshader",
]


@dataclass
class WebStack:
    settings: Settings
    url: str
    http: httpx.Client
    shots: Path


@pytest.fixture(scope="session")
def web_stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[WebStack]:
    if not (local.REPO / "web" / "node_modules" / "three").is_dir():
        pytest.skip("web/node_modules is missing: run scripts/setup.sh (npm ci in web/)")
    if shutil.which("redis-server") is None:
        pytest.skip("redis-server is not installed")
    from service.app import create_app

    data_dir = tmp_path_factory.mktemp("webstack")
    shots = Path(os.environ.get("RUBBLE_VIEWER_SHOTS") or tmp_path_factory.mktemp("viewer-shots"))
    shots.mkdir(parents=True, exist_ok=True)
    with local.redis_server() as redis_url:
        settings = load_settings(
            data_dir=data_dir,
            redis_url=redis_url,
            queue=f"rubble-web-{uuid.uuid4().hex[:8]}",
            heartbeat_s=0.3,
            stale_after_s=10.0,
            reap_interval_s=1.0,
        )
        app = create_app(settings)
        logs = data_dir / "logs"
        logs.mkdir()
        worker = local.WorkerProcess(local.worker_env(settings), "web1", logs / "web1.log")
        try:
            with (
                ApiServer(app) as api,
                httpx.Client(base_url=api.url + "/api/v1", timeout=30) as http,
            ):
                worker.wait_ready(app.state.celery)
                yield WebStack(settings, api.url, http, shots)
        finally:
            worker.stop()


@pytest.fixture(scope="session")
def browser() -> Iterator[Any]:
    sync_api = pytest.importorskip("playwright.sync_api")
    if not Path(CHROMIUM).exists():
        pytest.skip(f"{CHROMIUM} is missing (Debian package chromium)")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            yield b
        finally:
            b.close()


@pytest.fixture()
def page(browser: Any) -> Iterator[Any]:
    ctx = browser.new_context(viewport={"width": 1400, "height": 900})
    pg = ctx.new_page()
    errors: list[str] = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.errors = errors
    try:
        yield pg
    finally:
        ctx.close()
