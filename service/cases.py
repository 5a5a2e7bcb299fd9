"""Cases: submission (or an identical case found), cancel and delete, through jobs.store.

No simulation runs here: a case is a row in the database (jobs.store) and a message to the Celery
queue (jobs.celery_app); the worker (``worker/``) runs it; lost workers are handled by jobs.recovery.
"""

from __future__ import annotations

import logging
import shutil
import uuid
from dataclasses import dataclass

from celery import Celery  # type: ignore[import-untyped]

from engine.spec import CaseSpec, spec_hash
from jobs.celery_app import BrokerError, send_run
from jobs.db import Case, Database, utcnow
from jobs.settings import Settings
from jobs.store import CaseStore
from service import rates, schemas
from service.specs import checked, resolve_spec

log = logging.getLogger("rubble.service")


def new_id() -> str:
    return uuid.uuid4().hex[:16]


# --- submission -------------------------------------------------------------------------------------


@dataclass
class Submitted:
    case: Case
    cached: bool


def submit_spec(
    db: Database, settings: Settings, celery: Celery, spec: CaseSpec, force: bool, owner: str | None = None
) -> Submitted:
    """Queue ``spec`` (or find an identical case); ``owner`` is the hash of the submitter's token."""
    est = checked(spec, rates.effective(settings, db))
    h = spec_hash(spec)

    def new_case() -> Case:
        return Case(
            id=new_id(),
            name=spec.name,
            preset=spec.preset,
            spec=spec.model_dump(mode="json"),
            spec_hash=h,
            created_at=utcnow(),
            attempts=0,
            cancel_requested=False,
            fraction=0.0,
            step=0,
            total_steps=est.steps,
            sim_time_s=0.0,
            estimate=est.model_dump(),
            time_limit_s=est.time_limit_s,
            owner=owner,
        )

    store = CaseStore(db)
    case, found = store.submit(new_case, h, reuse=not force)
    if found:
        return Submitted(case, True)
    try:
        task_id = send_run(celery, settings, case.id, 0, est.time_limit_s)
    except BrokerError as exc:
        store.not_sent(case.id, str(exc).splitlines()[0])
        raise
    fresh = store.sent(case.id, 0, task_id)
    return Submitted(fresh or case, False)


def submit(
    db: Database, settings: Settings, celery: Celery, req: schemas.CaseRequest, owner: str | None = None
) -> Submitted:
    return submit_spec(db, settings, celery, resolve_spec(req), req.force, owner)


# --- cancel, delete -------------------------------------------------------------------------------


def cancel(db: Database, celery: Celery, case_id: str) -> Case | None:
    """Ask a case to stop: a queued one is cancelled at once, a running one by its worker within seconds."""
    case, was_queued = CaseStore(db).cancel(case_id)
    if case is None:
        return None
    if case.task_id and was_queued:
        # Not terminate=True: that kills only the pool child and leaves mpirun; the worker's
        # should_cancel ends the solver's whole session instead.
        try:
            celery.control.revoke(case.task_id)
        except Exception as exc:  # the case is cancelled in the database either way
            log.warning("revoke of %s failed: %s", case.task_id, exc)
    return case


def delete(db: Database, settings: Settings, case_id: str) -> bool | None:
    """Delete a finished or queued-then-cancelled case and its folder; None if unknown, False if active."""
    done = CaseStore(db).delete(case_id)
    if done:
        shutil.rmtree(settings.cases_dir / case_id, ignore_errors=True)
    return done
