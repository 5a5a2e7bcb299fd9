"""Recovery: the cases of lost workers, and the messages the broker lost.

The API runs :func:`reap` every ``reap_interval_s`` (service/reaper.py). A running case whose
heartbeat is older than ``stale_after_s`` is resumed on another worker from its checkpoint (a new
attempt token), or ended with the reason; a queued case whose message the broker no longer holds is
sent again under the same token. Both go through :class:`jobs.store.CaseStore`'s guarded transitions,
so a case never runs twice.
"""

from __future__ import annotations

import datetime as dt
import logging
import time

from celery import Celery  # type: ignore[import-untyped]

from jobs import broker, slurm
from jobs.celery_app import BrokerError, held_by_workers, send_run
from jobs.db import Database, aware, utcnow
from jobs.procs import kill_processes_in
from jobs.settings import Settings
from jobs.status import Status
from jobs.store import CaseStore

log = logging.getLogger("rubble.jobs")

_last_scan: dict[tuple[str, str], float] = {}


def worker_reply_s(settings: Settings) -> float:
    """How long the reaper waits for the workers to say which suspect messages they hold: a broadcast
    waits this long whatever the answers, so it is short, and asked only when a message looks lost."""
    return min(5.0, settings.stale_after_s / 2)


def reap(db: Database, settings: Settings, celery: Celery, now: dt.datetime | None = None) -> list[str]:
    """Running cases whose heartbeat is stale: resume them on another worker, or end them with the reason.
    Returns the ids of the cases changed (including those whose lost message was sent again)."""
    now = now or utcnow()
    store = CaseStore(db)
    changed = []
    for c in store.stale(now - dt.timedelta(seconds=settings.stale_after_s)):
        # the Slurm executor's job first (its processes may be on other hosts), then what is left here
        job = slurm.cancel_recorded(settings.cases_dir / c.id)
        killed = kill_processes_in(settings.cases_dir / c.id)
        last = aware(c.heartbeat_at)
        silent = (now - last).total_seconds() if last else settings.stale_after_s
        lost = f"worker {c.worker} lost (no heartbeat for {silent:.0f} s)"
        if job:
            lost += f"; cancelled its Slurm job {job}"
        if killed:
            lost += f"; ended {killed} solver processes it left"
        if c.cancel_requested:
            status, done = Status.CANCELLED, store.lost(c.id, c.attempts, Status.CANCELLED, lost, now)
        else:
            status, done = resume_or_give_up(
                store, settings, celery, c.id, c.attempts, c.time_limit_s, lost, now
            )
        if done:
            log.warning("case %s: %s -> %s", c.id, lost, status)
            changed.append(c.id)
    changed += requeue_lost_messages(db, settings, celery, now)
    return changed


def resume_or_give_up(
    store: CaseStore,
    settings: Settings,
    celery: Celery,
    case_id: str,
    attempt: int,
    time_limit_s: float,
    why: str,
    now: dt.datetime | None = None,
) -> tuple[Status, bool]:
    """A running attempt that was lost (its worker, or its launcher's node): back to the queue to resume
    from its checkpoint under the next attempt, or failed with ``why`` once ``max_attempts`` are used.
    Returns the status it went to and whether this call moved it (the attempt was still held)."""
    if attempt < settings.max_attempts:
        note = f"{why}; resuming from its checkpoint (attempt {attempt + 1})"
        done = store.requeue(case_id, attempt, note)
        if done:
            send_again(store, settings, celery, case_id, attempt, time_limit_s)
        return Status.QUEUED, done
    reason = f"{why}; gave up after {attempt} attempts"
    return Status.FAILED, store.lost(case_id, attempt, Status.FAILED, reason, now or utcnow())


def send_again(
    store: CaseStore, settings: Settings, celery: Celery, case_id: str, token: int, limit_s: float
) -> bool:
    """Send a queued case's task (again). When the broker does not take it the case stays queued with no
    task id, and :func:`requeue_lost_messages` sends it once the broker answers."""
    try:
        task_id: str | None = send_run(celery, settings, case_id, token, limit_s)
    except BrokerError as exc:
        log.warning("case %s: %s; it stays queued and is sent again later", case_id, exc)
        task_id = None
    store.sent(case_id, token, task_id)
    return task_id is not None


def requeue_lost_messages(
    db: Database, settings: Settings, celery: Celery, now: dt.datetime | None = None, force: bool = False
) -> list[str]:
    """Queued cases whose task message the broker no longer holds: send it again (same attempt token).

    A Redis restarted without persistence (or flushed) loses its queue; a worker killed after it took a
    message but before it claimed the case leaves the message unacknowledged (redelivered only after
    the visibility timeout, a day or more). Both leave a case queued with nothing to run it. Every
    ``stale_after_s`` (``force``: now) this compares the queued cases older than that with the broker's
    messages, twice (a message a worker is taking is in neither place for a moment), asks the live
    workers which of the messages delivered that long ago and still unclaimed they hold, and sends the
    rest again. The claim is conditional on the attempt token, so a message that turns up later
    after all is skipped: a case never runs twice.
    """
    now = now or utcnow()
    key = (db.url, settings.queue)
    if not force and time.monotonic() - _last_scan.get(key, -1e18) < settings.stale_after_s:
        return []
    _last_scan[key] = time.monotonic()
    store = CaseStore(db)
    rows = store.queued(created_before=now - dt.timedelta(seconds=settings.stale_after_s))
    if not rows:
        return []
    suspects = {r.id: r.task_id for r in rows}
    try:
        for scan in range(2):
            waiting, delivered = broker.task_ids(settings)
            cutoff = now.timestamp() - settings.stale_after_s
            # lost: never sent, in neither place, or taken longer ago than stale_after_s and still
            # not claimed (and, below, held by no live worker: the consumer that took it is gone)
            suspects = {
                cid: tid
                for cid, tid in suspects.items()
                if tid is None or (tid not in waiting and delivered.get(tid, 0.0) < cutoff)
            }
            if not suspects:
                return []
            if scan == 0:
                time.sleep(0.5)
        # a message delivered and not claimed for that long is lost only if no live worker holds it: a
        # worker whose pool starts a fresh process per task can take seconds to claim on a busy host
        held = held_by_workers(celery, [t for t in suspects.values() if t], worker_reply_s(settings))
        suspects = {cid: tid for cid, tid in suspects.items() if tid not in held}
    except Exception as exc:  # the broker is down: the next pass tries again
        log.warning("could not read the broker's queue: %s", str(exc).splitlines()[0] if str(exc) else exc)
        _last_scan.pop(key, None)
        return []
    out = []
    for r in store.queued(ids=list(suspects)):
        if r.task_id != suspects.get(r.id):
            continue  # sent again meanwhile
        if send_again(store, settings, celery, r.id, r.attempts, r.time_limit_s):
            store.add_note(r.id, "the broker lost its task message; sent again")
            log.warning("case %s: the broker lost its task message; sent again", r.id)
            out.append(r.id)
    return out
