"""A real stack for the end-to-end tests: Redis on its own port, two Celery prefork worker processes,
the API on uvicorn (HTTP on loopback), SQLite in a temporary data dir. Short heartbeats so that a lost
worker is noticed within seconds."""

from __future__ import annotations

import uuid
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx
import pytest

from jobs import local
from jobs.settings import Settings, load_settings
from service.local import ApiServer

LIVENESS = {"heartbeat_s": 0.5, "stale_after_s": 4.0, "reap_interval_s": 0.5}


@dataclass
class Stack:
    settings: Settings
    env: dict[str, str]
    api: ApiServer
    http: httpx.Client
    celery: Any
    logs: Path
    workers: list[local.WorkerProcess] = field(default_factory=list)

    def start_worker(self, name: str) -> local.WorkerProcess:
        w = local.WorkerProcess(self.env, name, self.logs / f"{name}.log")
        self.workers.append(w)
        w.wait_ready(self.celery)
        return w


@pytest.fixture(scope="session")
def redis_url() -> Iterator[str]:
    with local.redis_server() as url:
        yield url


def make_stack(
    data_dir: Path, redis_url: str, database_url: str | None, workers: list[str], **settings_: Any
) -> Iterator[Stack]:
    from jobs.db import migrate
    from service.app import create_app

    queue = f"rubble-test-{uuid.uuid4().hex[:8]}"
    settings = load_settings(
        data_dir=data_dir,
        database_url=database_url,
        redis_url=redis_url,
        queue=queue,
        **LIVENESS,
        **settings_,
    )
    migrate(settings.db_url)
    app = create_app(settings)
    logs = data_dir / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    with ApiServer(app) as api, httpx.Client(base_url=api.url + "/api/v1", timeout=30) as http:
        stack = Stack(settings, local.worker_env(settings), api, http, app.state.celery, logs)
        try:
            for name in workers:
                stack.start_worker(name)
            yield stack
        finally:
            for w in stack.workers:
                w.stop()


@pytest.fixture(scope="session")
def stack(tmp_path_factory: pytest.TempPathFactory, redis_url: str) -> Iterator[Stack]:
    yield from make_stack(tmp_path_factory.mktemp("stack"), redis_url, None, ["w1", "w2"])


@pytest.fixture(scope="session")
def stack_factory() -> Any:
    """make_stack(data_dir, redis_url, database_url, worker_names): a generator yielding a Stack."""
    return make_stack
