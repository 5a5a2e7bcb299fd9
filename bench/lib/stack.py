"""A whole rubble stack in one process tree for benchmarks that go through the service: the API over
HTTP and Celery workers, on a given Redis (jobs.local.redis_server) and data folder (SQLite inside).

A benchmark stopped by SIGTERM (``kill``, a batch system's limit) or Ctrl-C takes its stack down with
it: workers and the solvers they started, which run in sessions of their own and would otherwise go on
using the cores that the next benchmark's timings need."""

from __future__ import annotations

import signal
import threading
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any


@contextmanager
def stack(data: Path, redis_url: str, executor: str = "local", workers: int = 1) -> Iterator[Any]:
    """An ``httpx.Client`` on the API (``/api/v1``), with ``workers`` Celery workers (one case each) on
    the given executor; everything stops when the block ends, or when the process is sent SIGTERM."""
    import httpx

    from jobs import local
    from jobs.db import migrate
    from jobs.procs import kill_processes_in
    from jobs.settings import load_settings
    from service.app import create_app
    from service.local import ApiServer

    settings = load_settings(
        data_dir=data, redis_url=redis_url, queue=f"rubble-bench-{uuid.uuid4().hex[:8]}", executor=executor
    )
    migrate(settings.db_url)
    app = create_app(settings)
    procs = []
    previous = _exit_on_sigterm()
    try:
        with ApiServer(app) as api, httpx.Client(base_url=api.url + "/api/v1", timeout=30) as http:
            try:
                for k in range(workers):
                    w = local.WorkerProcess(local.worker_env(settings), f"b{k}", data / f"worker{k}.log")
                    procs.append(w)
                    w.wait_ready(app.state.celery)
                yield http
            finally:
                for w in procs:
                    w.stop(timeout_s=5)
                kill_processes_in(settings.cases_dir)  # the solvers left in any case folder
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _exit_on_sigterm() -> Any:
    """SIGTERM raises SystemExit (so that the stack's ``finally`` runs); returns the handler it
    replaced, or None off the main thread, where Python cannot set one."""
    if threading.current_thread() is not threading.main_thread():
        return None

    def handler(signum: int, _frame: Any) -> None:
        raise SystemExit(128 + signum)

    return signal.signal(signal.SIGTERM, handler)
