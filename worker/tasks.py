"""The run task: claim a queued case, run it with engine.run.run_case in its folder, record the outcome.

While the solver runs, a heartbeat thread writes the progress and a heartbeat to the database every
``heartbeat_s`` and reads the case's cancel flag; ``should_cancel`` returns that flag, and the engine then
ends the solver's whole process session. The claim and every later write carry the attempt number, so a
worker that was declared lost (and whose case was handed to another) cannot overwrite the new attempt.
"""

from __future__ import annotations

import errno
import logging
import os
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from engine.run import RunProgress, can_resume
from jobs.db import Database
from jobs.settings import Settings
from jobs.status import Status
from jobs.store import CaseStore, Progress
from worker import render  # registers the task rubble.render_case on the worker's app

log = logging.getLogger("rubble.worker")


def one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return (text[0] if text else type(exc).__name__)[:500]


def _size(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} TiB"


def _chain(exc: BaseException | None) -> list[BaseException]:
    out: list[BaseException] = []
    while exc is not None and exc not in out:
        out.append(exc)
        exc = exc.__cause__ or exc.__context__
    return out


def disk_full(folder: Path, exc: BaseException | None = None) -> str | None:
    """One line when the filesystem of ``folder`` is full (or ``exc`` is ENOSPC), else None.

    LIGGGHTS does not check its writes: on a full disk its dumps are cut short silently and the run
    fails later, reading them, with an unrelated message. So a failure is put down to the disk when the
    error says ENOSPC or when the disk has less than min(1 MiB, 2 %) left.
    """
    enospc = any(isinstance(e, OSError) and e.errno == errno.ENOSPC for e in _chain(exc))
    where = folder
    while not where.exists() and where != where.parent:
        where = where.parent
    try:
        st = os.statvfs(where)
    except OSError:
        return "no space left on the results disk" if enospc else None
    free, total = st.f_bavail * st.f_frsize, st.f_blocks * st.f_frsize
    if not enospc and free >= min(1 << 20, 0.02 * total):
        return None
    return (
        f"no space left on the results disk ({_size(free)} free of {_size(total)} at {where}); "
        "what the run wrote is kept in its folder"
    )


@dataclass
class Beat:
    """Progress shared between the run (writer) and the heartbeat thread (which flushes it)."""

    progress: RunProgress | None = None
    cancel: threading.Event = field(default_factory=threading.Event)
    lost: threading.Event = field(default_factory=threading.Event)
    stop: threading.Event = field(default_factory=threading.Event)


def _progress(p: RunProgress | None) -> Progress | None:
    if p is None:
        return None
    return Progress(
        fraction=p.fraction,
        step=p.step,
        total_steps=p.total_steps,
        sim_time_s=p.time_s,
        wall_s=p.wall_s,
        eta_s=p.eta_s,
    )


def heartbeat(store: CaseStore, case_id: str, attempt: int, beat: Beat, every_s: float) -> None:
    while not beat.stop.wait(every_s):
        try:
            answer = store.heartbeat(case_id, attempt, _progress(beat.progress))
            if not answer.ours:
                log.warning("case %s: attempt %d no longer ours; ending the run", case_id, attempt)
                beat.lost.set()
            if answer.cancel_requested:
                beat.cancel.set()
        except Exception:
            log.exception("heartbeat of case %s", case_id)


def launcher_for(settings: Settings, case_id: str, time_limit_s: float | None) -> list[str] | None:
    """The command the solver runs under: None for the local executor (engine's mpirun), else the
    Slurm executor's (jobs/slurm.py)."""
    if settings.executor == "slurm":
        from jobs import slurm

        return slurm.launcher(settings, case_id, time_limit_s)
    return None


def run(
    db: Database,
    settings: Settings,
    case_id: str,
    token: int,
    hostname: str,
    task_id: str | None,
    celery: Any = None,
) -> str:
    """Run case ``case_id`` if it is queued with ``attempts == token``; returns what became of it.

    ``celery`` (the worker's app) sends the case again when the launcher lost its run for a reason of
    its own (a Slurm node failed): the next attempt resumes it from its checkpoint."""
    from engine import native
    from engine.run import RunError, run_case
    from engine.spec import SpecError, parse_spec

    store = CaseStore(db)
    case = store.claim(case_id, token, hostname, task_id)
    if case is None:
        log.info("case %s (token %d): not queued under this token; skipped", case_id, token)
        return "skipped"
    attempt = token + 1
    folder = settings.cases_dir / case_id
    resume = attempt > 1 and can_resume(folder)
    beat = Beat()
    if case.cancel_requested:
        beat.cancel.set()
    thread = threading.Thread(
        target=heartbeat,
        args=(store, case_id, attempt, beat, settings.heartbeat_s),
        name="rubble-heartbeat",
        daemon=True,
    )
    thread.start()

    def on_progress(p: RunProgress) -> None:
        beat.progress = p

    def should_cancel() -> bool:
        return beat.cancel.is_set() or beat.lost.is_set()

    values: dict[str, Any]
    t0 = time.monotonic()
    try:
        full = disk_full(folder)
        if full:  # before the run writes anything
            raise RunError(full)
        spec = parse_spec(case.spec)
        launcher = launcher_for(settings, case_id, case.time_limit_s)
        summary = run_case(
            spec,
            folder,
            on_progress=on_progress,
            should_cancel=should_cancel,
            resume=resume,
            # a batch job's limit is the scheduler's (it also waits in the queue, which is not run time)
            timeout_s=case.time_limit_s if launcher is None else None,
            launcher=launcher,
        )
        if summary.stopped:
            values = {
                "status": Status.CANCELLED,
                "note": "stopped by a STOP file in its folder (checkpoint kept)",
            }
        else:
            values = {
                "status": Status.SUCCEEDED,
                "fraction": 1.0,
                "step": summary.steps,
                "total_steps": summary.steps,
                "sim_time_s": summary.duration_s,
                "eta_s": 0.0,
                "final_metrics": summary.final_metrics,
                "summary": summary.as_dict(),
            }
            notes = [n for n in (case.note, summary.note) if n]  # summary.note: ended at the far wall
            if resume:
                notes.append(f"resumed from its checkpoint on {hostname}")
            if notes != [n for n in (case.note,) if n]:
                values["note"] = "; ".join(notes)
            full = disk_full(folder)
            if full:  # the solver's writes may have been cut short without an error
                values = {"status": Status.FAILED, "error": full}
    except (RunError, native.NativeError, SpecError) as exc:
        if beat.cancel.is_set():
            values = {"status": Status.CANCELLED, "note": "cancelled on request; the solver was ended"}
        elif isinstance(exc, RunError) and exc.resumable:
            values = {"status": Status.QUEUED, "note": one_line(exc)}
        else:
            values = {"status": Status.FAILED, "error": disk_full(folder, exc) or one_line(exc)}
    except BaseException as exc:  # SoftTimeLimitExceeded, a bug: record it, end what the run left
        from jobs.procs import kill_processes_in

        kill_processes_in(folder)
        full = disk_full(folder, exc)
        values = {"status": Status.FAILED, "error": full or f"{type(exc).__name__}: {one_line(exc)}"}
        if not isinstance(exc, Exception):
            raise
    finally:
        beat.stop.set()
        thread.join(timeout=10)
    if beat.lost.is_set() and not beat.cancel.is_set():
        return "lost"
    values.setdefault("wall_s", time.monotonic() - t0)
    status = Status(values.pop("status"))
    if status == Status.QUEUED and celery is not None:
        from jobs.recovery import resume_or_give_up

        why = str(values["note"])
        status, _ = resume_or_give_up(store, settings, celery, case_id, attempt, case.time_limit_s, why)
        log.warning("case %s: %s -> %s", case_id, why, status)
        return status.value
    if status == Status.QUEUED:  # no app to send it again with (a direct call): it fails with the reason
        status, values = Status.FAILED, {"error": values["note"], "wall_s": values["wall_s"]}
    store.finish(case_id, attempt, status, **values)
    log.info("case %s: %s", case_id, status)
    if status == Status.SUCCEEDED:
        try:  # previews and VTK files, a task of their own (worker/render.py); never fails the case
            render.enqueue_render(settings, case_id)
        except Exception:
            log.exception("case %s: render not queued", case_id)
    return status.value
