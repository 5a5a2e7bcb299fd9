"""``rubble worker``: a Celery worker (prefork, one case at a time by default) on the configured queue."""

from __future__ import annotations

import sys
from collections.abc import Sequence

from jobs.settings import SettingsError, load_settings


def main(argv: Sequence[str] = ()) -> int:
    try:
        settings = load_settings()
    except SettingsError as exc:
        print("rubble worker: invalid settings:\n  " + str(exc).replace("\n", "\n  "), file=sys.stderr)
        return 2
    from jobs.db import migrate

    migrate(settings.db_url)
    from worker.app import app

    args = ["worker", "--pool", "prefork", "--concurrency", "1", "-Q", settings.queue, "--loglevel", "INFO"]
    app.worker_main([*args, *argv])
    return 0
