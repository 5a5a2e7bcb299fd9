"""A whole rubble stack in one process tree for benchmarks that go through the service: the API over
HTTP and Celery workers, on a given Redis (jobs.local.redis_server) and data folder (SQLite inside)."""

from __future__ import annotations

import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any


@contextmanager
def stack(data: Path, redis_url: str, executor: str = "local", workers: int = 1) -> Iterator[Any]:
    """An ``httpx.Client`` on the API (``/api/v1``), with ``workers`` Celery workers (one case each) on
    the given executor; everything stops when the block ends."""
    import httpx

    from jobs import local
    from jobs.db import migrate
    from jobs.settings import load_settings
    from service.app import create_app
    from service.local import ApiServer

    settings = load_settings(
        data_dir=data, redis_url=redis_url, queue=f"rubble-bench-{uuid.uuid4().hex[:8]}", executor=executor
    )
    migrate(settings.db_url)
    app = create_app(settings)
    procs = []
    with ApiServer(app) as api, httpx.Client(base_url=api.url + "/api/v1", timeout=30) as http:
        try:
            for k in range(workers):
                w = local.WorkerProcess(local.worker_env(settings), f"b{k}", data / f"worker{k}.log")
                procs.append(w)
                w.wait_ready(app.state.celery)
            yield http
        finally:
            for w in procs:
                w.stop()
