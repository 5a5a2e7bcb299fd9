"""The worker's Celery app (``celery -A worker.app worker``, or ``rubble worker``).

Settings come from the environment (jobs.settings); the database is opened lazily in each pool
process (after the fork). A revoked task (``celery control revoke``, with or without ``--terminate``)
ends the case as cancelled and ends every solver process left in its folder.
"""

from __future__ import annotations

import logging
import socket
from typing import Any

from celery.signals import task_revoked  # type: ignore[import-untyped]
from celery.worker.request import Request  # type: ignore[import-untyped]

from jobs.celery_app import TASK_NAME, make_celery
from jobs.db import Database
from jobs.settings import load_settings
from jobs.store import CaseStore
from worker import tasks

log = logging.getLogger("rubble.worker")

settings = load_settings()
app = make_celery(settings)
_db: Database | None = None


def database() -> Database:
    global _db
    if _db is None:
        _db = Database(settings.db_url)
    return _db


class RunRequest(Request):
    """The run task's request. Under the Slurm executor the case's time limit is the job's (``sbatch
    --time``), which starts when the job does; Celery's limit in the message, counted from when the task
    starts, would also count the time the job waits in Slurm's queue, and so is dropped."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        if settings.executor == "slurm":
            self.time_limits = (None, None)


@app.task(name=TASK_NAME, bind=True, Request=RunRequest)
def run_case_task(self: Any, case_id: str, token: int) -> str:
    hostname = self.request.hostname or socket.gethostname()
    return tasks.run(database(), settings, case_id, int(token), hostname, self.request.id, app)


@task_revoked.connect
def _on_revoked(request: Any = None, terminated: bool = False, signum: Any = None, **_: Any) -> None:
    """Runs in the worker's main process: mark the case cancelled and end its solver session."""
    from jobs.procs import kill_processes_in
    from jobs.slurm import cancel_recorded

    args = list(getattr(request, "args", None) or [])
    if not args:
        return
    case_id = str(args[0])
    cancel_recorded(settings.cases_dir / case_id)  # the Slurm executor's job, if it has one
    killed = kill_processes_in(settings.cases_dir / case_id)
    how = f"revoked (signal {signum})" if terminated else "revoked"
    CaseStore(database()).revoked(case_id, f"task {how}; ended {killed} solver processes")
    log.info("case %s: %s", case_id, how)
