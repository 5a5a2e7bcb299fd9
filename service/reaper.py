"""The API's reaper thread: every ``reap_interval_s`` it hands the cases of lost workers to
jobs.recovery.reap (resume from the checkpoint, or end with the reason)."""

from __future__ import annotations

import logging
import threading

from celery import Celery  # type: ignore[import-untyped]

from jobs.db import Database
from jobs.recovery import reap
from jobs.settings import Settings

log = logging.getLogger("rubble.service")


class Reaper:
    def __init__(self, db: Database, settings: Settings, celery: Celery) -> None:
        self.db, self.settings, self.celery = db, settings, celery
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.loop, name="rubble-reaper", daemon=True)

    def loop(self) -> None:
        while not self.stop.wait(self.settings.reap_interval_s):
            try:
                reap(self.db, self.settings, self.celery)
            except Exception:
                log.exception("reaper")

    def start(self) -> None:
        self.thread.start()

    def close(self) -> None:
        self.stop.set()
        self.thread.join(timeout=10)
