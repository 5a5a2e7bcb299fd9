"""The case lifecycle: every change of a case's status, as one named transition each.

The API submits, cancels and deletes; a worker claims, beats, finishes; the reaper requeues or ends
the cases of lost workers; a revoked task cancels. Each transition is one conditional UPDATE (never
read-then-write: a worker may claim a case between a read and a write), and those a worker makes on a
case it holds carry the attempt token (``Case.attempts``) it claimed it with, so a worker that was
declared lost, and whose case went to another, cannot overwrite the newer attempt. A transition that
did not apply says so (False or None) and changes nothing.

::

    submit ──> queued ──claim──> running ──finish──> succeeded | failed | cancelled
                 │  ^              │  │
          cancel │  └──requeue─────┘  └──lost (reap) / revoked──> failed | cancelled
                 v
             cancelled
"""

from __future__ import annotations

import datetime as dt
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from sqlalchemy import ColumnElement, and_, func, select, update

from jobs.db import Case, Database, utcnow
from jobs.status import ACTIVE, TERMINAL, Status


@dataclass(frozen=True)
class Progress:
    """What a running case reports with each heartbeat (engine.run.RunProgress's fields, in SI units)."""

    fraction: float
    step: int
    total_steps: int
    sim_time_s: float
    wall_s: float | None
    eta_s: float | None


@dataclass(frozen=True)
class Beat:
    """The answer to a heartbeat: whether the case is still this attempt's, and whether to cancel."""

    ours: bool
    cancel_requested: bool


@dataclass(frozen=True)
class Stale:
    """A running case whose heartbeat is older than the cut-off (a worker that may be lost)."""

    id: str
    attempts: int
    worker: str | None
    cancel_requested: bool
    time_limit_s: float
    heartbeat_at: dt.datetime | None


@dataclass(frozen=True)
class Unsent:
    """A queued case and the task id it was last sent under (None: never sent)."""

    id: str
    task_id: str | None
    attempts: int
    time_limit_s: float


def held(case_id: str, attempt: int) -> ColumnElement[bool]:
    """The case is running under this attempt: the guard of every write a worker makes."""
    return and_(Case.id == case_id, Case.status == Status.RUNNING.value, Case.attempts == attempt)


def _rows(result: Any) -> int:
    return int(result.rowcount)


class CaseStore:
    """The cases of one job database and their transitions (see the module's diagram)."""

    def __init__(self, db: Database) -> None:
        self.db = db

    # --- reads ------------------------------------------------------------------------------------

    def get(self, case_id: str) -> Case | None:
        with self.db.session() as s:
            return s.get(Case, case_id)

    def find_existing(self, spec_hash: str) -> Case | None:
        """The newest case with this spec hash that is queued, running or succeeded."""
        with self.db.session() as s:
            return _find_existing(s, spec_hash)

    def finished_runs(self, last: int = 200) -> list[tuple[dict[str, Any], dict[str, Any]]]:
        """The spec and the run summary of the newest succeeded cases, newest first (for the rates the
        estimate learns, service/rates.py)."""
        with self.db.session() as s:
            q = (
                select(Case.spec, Case.summary)
                .where(Case.status == Status.SUCCEEDED.value, Case.summary.is_not(None))
                .order_by(Case.finished_at.desc())
                .limit(last)
            )
            return [(dict(spec or {}), dict(summary or {})) for spec, summary in s.execute(q)]

    def stale(self, cutoff: dt.datetime) -> list[Stale]:
        """Running cases whose last heartbeat is before ``cutoff``."""
        with self.db.session() as s:
            rows = s.scalars(
                select(Case).where(and_(Case.status == Status.RUNNING.value, Case.heartbeat_at < cutoff))
            ).all()
            return [
                Stale(c.id, c.attempts, c.worker, c.cancel_requested, c.time_limit_s, c.heartbeat_at)
                for c in rows
            ]

    def queued(self, created_before: dt.datetime | None = None, ids: list[str] | None = None) -> list[Unsent]:
        """Queued cases not asked to cancel: those created before a time, or those of ``ids``."""
        conds: list[Any] = [Case.status == Status.QUEUED.value, Case.cancel_requested.is_(False)]
        if created_before is not None:
            conds.append(Case.created_at < created_before)
        if ids is not None:
            conds.append(Case.id.in_(ids))
        with self.db.session() as s:
            rows = s.execute(select(Case.id, Case.task_id, Case.attempts, Case.time_limit_s).where(*conds))
            return [Unsent(r.id, r.task_id, r.attempts, r.time_limit_s) for r in rows]

    # --- the API's transitions ----------------------------------------------------------------------

    def submit(self, make: Callable[[], Case], spec_hash: str, reuse: bool) -> tuple[Case, bool]:
        """Add the queued case ``make()`` builds, or (``reuse``) find an identical one: (case, found).

        One submission of a spec at a time (threads, API replicas): two identical requests racing must
        not both miss the existing case and both run, so the lookup is repeated under the spec's lock.
        """
        if reuse:  # most duplicates are found here, without waiting for a writer's lock
            existing = self.find_existing(spec_hash)
            if existing is not None:
                return existing, True
        with self.db.write(f"spec:{spec_hash}") as s:
            if reuse:
                existing = _find_existing(s, spec_hash)
                if existing is not None:
                    return existing, True
            case = make()
            case.status = Status.QUEUED.value
            s.add(case)
        return case, False

    def sent(self, case_id: str, token: int, task_id: str | None) -> Case | None:
        """Record the task id a queued case was sent under (None: the broker did not take it)."""
        with self.db.write() as s:
            s.execute(
                update(Case)
                .where(Case.id == case_id, Case.status == Status.QUEUED.value, Case.attempts == token)
                .values(task_id=task_id)
            )
            return s.get(Case, case_id)

    def not_sent(self, case_id: str, error: str) -> None:
        """A new case the broker refused: it fails at once with the broker's reason."""
        with self.db.session() as s:
            s.execute(
                update(Case)
                .where(Case.id == case_id, Case.status == Status.QUEUED.value)
                .values(status=Status.FAILED.value, error=error, finished_at=utcnow())
            )

    def cancel(self, case_id: str) -> tuple[Case | None, bool]:
        """Cancel a queued case at once, or ask a running one's worker to stop: (case, was_queued)."""
        with self.db.session() as s:
            was_queued = _rows(
                s.execute(
                    update(Case)
                    .where(Case.id == case_id, Case.status == Status.QUEUED.value)
                    .values(
                        status=Status.CANCELLED.value,
                        cancel_requested=True,
                        finished_at=utcnow(),
                        note="cancelled before it started",
                    )
                )
            )
            if not was_queued:
                s.execute(
                    update(Case)
                    .where(Case.id == case_id, Case.status == Status.RUNNING.value)
                    .values(cancel_requested=True)
                )
            return s.get(Case, case_id), bool(was_queued)

    def delete(self, case_id: str) -> bool | None:
        """Remove a case that is not active: True, False when it is active, None when unknown."""
        with self.db.session() as s:
            case = s.get(Case, case_id)
            if case is None:
                return None
            if case.status in ACTIVE:
                return False
            s.delete(case)
        return True

    def add_note(self, case_id: str, text: str) -> None:
        """Append a sentence to the case's note."""
        with self.db.session() as s:
            note = s.scalar(select(Case.note).where(Case.id == case_id))
            s.execute(update(Case).where(Case.id == case_id).values(note=f"{note}; {text}" if note else text))

    # --- a worker's transitions -------------------------------------------------------------------

    def claim(self, case_id: str, token: int, worker: str, task_id: str | None) -> Case | None:
        """Take a case queued under ``token``: it runs as attempt ``token + 1``; None if not queued so."""
        now = utcnow()
        with self.db.session() as s:
            claimed = s.execute(
                update(Case)
                .where(Case.id == case_id, Case.status == Status.QUEUED.value, Case.attempts == token)
                .values(
                    status=Status.RUNNING.value,
                    attempts=token + 1,
                    worker=worker,
                    task_id=task_id,
                    heartbeat_at=now,
                    started_at=func.coalesce(Case.started_at, now),
                )
            )
            return s.get(Case, case_id) if _rows(claimed) == 1 else None

    def heartbeat(self, case_id: str, attempt: int, progress: Progress | None) -> Beat:
        """Write the heartbeat (and the progress) of the attempt; read whether it is asked to cancel."""
        values: dict[str, Any] = {"heartbeat_at": utcnow()}
        if progress is not None:
            values.update(progress.__dict__)
        with self.db.session() as s:
            n = _rows(s.execute(update(Case).where(held(case_id, attempt)).values(**values)))
            cancel = bool(s.scalar(select(Case.cancel_requested).where(Case.id == case_id)))
        return Beat(ours=n == 1, cancel_requested=cancel)

    def finish(self, case_id: str, attempt: int, status: Status, **values: Any) -> bool:
        """End the attempt as ``status`` (a terminal one) with the outcome's fields (error, note, ...)."""
        if status not in TERMINAL:
            raise ValueError(f"finish takes a terminal status, not {status!r}")
        now = utcnow()
        values = {"finished_at": now, "heartbeat_at": now, **values, "status": status.value}
        with self.db.session() as s:
            return _rows(s.execute(update(Case).where(held(case_id, attempt)).values(**values))) == 1

    def revoked(self, case_id: str, note: str) -> bool:
        """The case's task was revoked (``celery control revoke``): an active case ends cancelled."""
        with self.db.session() as s:
            n = s.execute(
                update(Case)
                .where(Case.id == case_id, Case.status.in_([a.value for a in ACTIVE]))
                .values(status=Status.CANCELLED.value, cancel_requested=True, finished_at=utcnow(), note=note)
            )
            return _rows(n) == 1

    # --- the reaper's transitions ---------------------------------------------------------------------

    def requeue(self, case_id: str, attempt: int, note: str) -> bool:
        """A lost worker's case goes back to the queue (its next claim resumes from the checkpoint)."""
        with self.db.session() as s:
            n = s.execute(
                update(Case).where(held(case_id, attempt)).values(status=Status.QUEUED.value, note=note)
            )
            return _rows(n) == 1

    def lost(self, case_id: str, attempt: int, status: Status, reason: str, now: dt.datetime) -> bool:
        """A lost worker's case ends: cancelled (it was asked to; ``reason`` is the note) or failed
        (out of attempts; ``reason`` is the error). Its last heartbeat stays as it was."""
        if status not in (Status.CANCELLED, Status.FAILED):
            raise ValueError(f"a lost case ends cancelled or failed, not {status!r}")
        field = "note" if status == Status.CANCELLED else "error"
        values = {"status": status.value, "finished_at": now, field: reason}
        with self.db.session() as s:
            return _rows(s.execute(update(Case).where(held(case_id, attempt)).values(**values))) == 1


def _find_existing(s: Any, spec_hash: str) -> Case | None:
    q = (
        select(Case)
        .where(
            Case.spec_hash == spec_hash,
            Case.status.in_((Status.QUEUED.value, Status.RUNNING.value, Status.SUCCEEDED.value)),
        )
        .order_by(Case.created_at.desc())
        .limit(1)
    )
    return s.scalars(q).first()
