"""What the API does with cases and sweeps: specs from requests, estimates, submission, cancel, reaping.

No simulation runs here: a case is a row in the database and a message to the Celery queue; the
worker (``worker/``) runs it. The estimate uses a documented throughput (``Settings.bonded_rate`` /
``unbonded_rate`` particle-steps per second per rank).
"""

from __future__ import annotations

import contextlib
import datetime as dt
import itertools
import json
import logging
import shutil
import threading
import time
import uuid
from dataclasses import dataclass
from typing import Any

from celery import Celery  # type: ignore[import-untyped]
from sqlalchemy import and_, select, update
from sqlalchemy.orm import Session

from engine import presets
from engine.scene.build import run_end
from engine.scene.counts import case_counts
from engine.spec import (
    CaseSpec,
    Issue,
    SpecError,
    apply_overrides,
    derive,
    parse_spec,
    ranks_for,
    spec_hash,
    validate,
)
from service import schemas
from service.db import ACTIVE, TERMINAL, Case, Database, Sweep, SweepPoint, aware, utcnow
from service.procs import kill_processes_in
from service.settings import Settings
from worker.celery_app import TASK_NAME

log = logging.getLogger("rubble.service")

REFERENCE_MATRIX = ["T52", "T53", "T54", "T55", "T56", "T57", "T61", "T62", "T63", "T64", "T65", "T66"]
REFERENCE_MATRIX += ["T70", "T71"]
SENSITIVITY = ["T40", "T47"]
START_OVERHEAD_S = 5.0  # scene, deck, MPI start and results collection of a small case, s


class BrokerError(RuntimeError):
    """The broker could not take the case."""


def new_id() -> str:
    return uuid.uuid4().hex[:16]


# --- specs --------------------------------------------------------------------------------------------


def _set_paths(data: dict[str, Any], overrides: dict[str, Any]) -> list[Issue]:
    issues = []
    for path, value in overrides.items():
        if path == "preset":  # the label would change and the physics not: the grid/request says it
            issues.append(
                Issue(
                    path,
                    "the preset is not an override: name it as the request's 'preset' "
                    "(or as a sweep grid over 'preset', or use matrix)",
                    "error",
                )
            )
            continue
        keys = path.split(".")
        node: Any = data
        for k in keys[:-1]:
            node = node.get(k) if isinstance(node, dict) else None
        if not isinstance(node, dict) or keys[-1] not in node:
            issues.append(Issue(path, "no such field", "error"))
            continue
        node[keys[-1]] = value
    return issues


def resolve_spec(req: schemas.CaseRequest, extra: dict[str, Any] | None = None) -> CaseSpec:
    """The spec a request describes; raises SpecError listing every problem with its field path."""
    if (req.spec is None) == (req.preset is None):
        raise SpecError([Issue("(root)", "give exactly one of 'spec' and 'preset'", "error")])
    if req.preset is not None:
        try:
            spec = presets.preset(req.preset)
        except KeyError as exc:
            raise SpecError([Issue("preset", str(exc.args[0]), "error")]) from None
    else:
        assert req.spec is not None
        spec = parse_spec(req.spec)
    data = spec.model_dump(mode="json")
    overrides = dict(req.overrides) if isinstance(req.overrides, dict) else {}
    overrides.update(extra or {})
    issues = _set_paths(data, overrides)
    if req.name:
        data["name"] = req.name
    if issues:
        raise SpecError(issues)
    spec = parse_spec(data)
    if isinstance(req.overrides, list) and req.overrides:
        spec = apply_overrides(spec, list(req.overrides))
    return spec


def estimate(spec: CaseSpec, settings: Settings, valid: bool = True) -> schemas.Estimate:
    """Particles, bonds, steps and the wall time from the documented rate; the run's time limit.

    ``valid``: whether ``engine.spec.validate`` found no error. Only then is the run's end placed (it
    builds a piece of the sheet and the cone, which a spec with errors may not allow); otherwise the
    steps are the spec's duration's."""
    der = derive(spec)
    # fewer steps than the spec's where the cone reaches the far end of the sheet
    steps = run_end(spec).steps if valid else der.steps
    particles, bonds = case_counts(spec)  # closed form: nothing is built, whatever the sheet's size
    rate = settings.bonded_rate if spec.bonds.enabled else settings.unbonded_rate
    ranks = ranks_for(spec, particles)
    work = float(particles) * steps
    wall = START_OVERHEAD_S + work / (rate * ranks)
    limit = min(settings.max_run_wall_s, max(settings.min_run_wall_s, settings.budget_factor * wall))
    return schemas.Estimate(
        particles=particles,
        bonds=bonds,
        steps=steps,
        ranks=ranks,
        dt_s=der.dt_s,
        particle_steps=work,
        rate_particle_steps_per_s_per_rank=rate,
        wall_s=wall,
        time_limit_s=limit,
    )


def limit_issues(spec: CaseSpec, est: schemas.Estimate, settings: Settings) -> list[Issue]:
    out = []
    if est.particles > settings.max_particles:
        out.append(
            Issue(
                "sheet.length_m",
                f"{est.particles} particles exceed the limit of {settings.max_particles}",
                "error",
            )
        )
    if est.ranks > settings.max_ranks:
        out.append(
            Issue("numerics.ranks", f"{est.ranks} ranks exceed the limit of {settings.max_ranks}", "error")
        )
    if est.wall_s > settings.max_run_wall_s:
        out.append(
            Issue(
                "numerics.duration_s",
                f"estimated {est.wall_s:.0f} s of wall time exceeds the limit of "
                f"{settings.max_run_wall_s:.0f} s (RUBBLE_MAX_RUN_WALL_S)",
                "error",
            )
        )
    out += _more_limits(spec, est, settings)
    return out


def _more_limits(spec: CaseSpec, est: schemas.Estimate, settings: Settings) -> list[Issue]:
    """Bonds, steps, simulated time, frames and the spec's strings (service.security)."""
    from service.security import spec_string_issues

    n = spec.numerics
    frames = int(n.duration_s / n.output_interval_s + 1e-9) + 1
    checks = [
        ("sheet.length_m", est.bonds, settings.max_bonds, "bonds", "RUBBLE_MAX_BONDS"),
        ("numerics.duration_s", est.steps, settings.max_steps, "time steps", "RUBBLE_MAX_STEPS"),
        ("numerics.duration_s", n.duration_s, settings.max_duration_s, "s of simulated time",
         "RUBBLE_MAX_DURATION_S"),
        ("numerics.output_interval_s", frames, settings.max_frames, "particle frames", "RUBBLE_MAX_FRAMES"),
    ]  # fmt: skip
    out = [
        Issue(field, f"{value:g} {what} exceed the limit of {limit:g} ({env})", "error")
        for field, value, limit, what, env in checks
        if value > limit
    ]
    return out + spec_string_issues(spec)


def _issue(i: Issue) -> schemas.Issue:
    return schemas.Issue(field=i.field, message=i.message, severity=i.severity)


# The checks and the estimate are CPU work under the GIL, and some of it is cached on first use (the
# contact damping number for a restitution: ~1 s of ODE solving, engine.physics). Without this lock a
# burst of requests on a fresh API all computed it at once: 50 concurrent submissions took 36-41 s
# each instead of about 1 s for the first and milliseconds for the rest. One at a time costs nothing
# more (the GIL allows one at a time anyway).
_SPEC_WORK = threading.Lock()


def validation_report(req: schemas.CaseRequest, settings: Settings) -> schemas.ValidationReport:
    try:
        spec = resolve_spec(req)
    except SpecError as exc:
        return schemas.ValidationReport(valid=False, errors=[_issue(i) for i in exc.issues], warnings=[])
    with _SPEC_WORK:
        issues = validate(spec)
        est = estimate(spec, settings, valid=not any(i.severity == "error" for i in issues))
    issues += limit_issues(spec, est, settings)
    errors = [_issue(i) for i in issues if i.severity == "error"]
    return schemas.ValidationReport(
        valid=not errors,
        errors=errors,
        warnings=[_issue(i) for i in issues if i.severity == "warning"],
        spec=spec.model_dump(mode="json"),
        derived=derive(spec).as_dict(),
        spec_hash=spec_hash(spec),
        estimate=est,
    )


def checked(spec: CaseSpec, settings: Settings) -> schemas.Estimate:
    """The estimate of a spec that may run; raises SpecError with its errors otherwise."""
    with _SPEC_WORK:
        issues = [i for i in validate(spec) if i.severity == "error"]
        est = estimate(spec, settings, valid=not issues)
    issues += limit_issues(spec, est, settings)
    if issues:
        raise SpecError(issues)
    return est


# --- submission -------------------------------------------------------------------------------------


def find_existing(s: Session, h: str) -> Case | None:
    """The newest case with this spec hash that is queued, running or succeeded."""
    q = (
        select(Case)
        .where(Case.spec_hash == h, Case.status.in_(("queued", "running", "succeeded")))
        .order_by(Case.created_at.desc())
        .limit(1)
    )
    return s.scalars(q).first()


def enqueue(celery: Celery, settings: Settings, case_id: str, token: int, time_limit_s: float) -> str:
    """Send the run task; ``token`` is the case's attempts count the task must find (duplicates skip)."""
    task_id = uuid.uuid4().hex
    try:
        celery.send_task(
            TASK_NAME,
            args=[case_id, token],
            task_id=task_id,
            queue=settings.queue,
            soft_time_limit=time_limit_s + 60,
            time_limit=time_limit_s + 120,
            retry=True,
            retry_policy={"max_retries": 2, "interval_start": 0.2, "interval_step": 0.5, "interval_max": 1},
        )
    except Exception as exc:  # kombu raises OperationalError and friends
        raise BrokerError(f"the broker did not take the case: {exc}") from exc
    return task_id


@dataclass
class Submitted:
    case: Case
    cached: bool


def submit_spec(
    db: Database, settings: Settings, celery: Celery, spec: CaseSpec, force: bool, owner: str | None = None
) -> Submitted:
    """Queue ``spec`` (or find an identical case); ``owner`` is the hash of the submitter's token."""
    est = checked(spec, settings)
    h = spec_hash(spec)
    if not force:  # most duplicates are found here, without waiting for a writer's lock
        with db.session() as s:
            existing = find_existing(s, h)
            if existing is not None:
                return Submitted(existing, True)
    # One submission of a spec at a time (threads, API replicas): two identical requests racing must not
    # both miss the existing case and both run; so look again under the lock.
    with db.write(f"spec:{h}") as s:
        if not force:
            existing = find_existing(s, h)
            if existing is not None:
                return Submitted(existing, True)
        case = Case(
            id=new_id(),
            name=spec.name,
            preset=spec.preset,
            spec=spec.model_dump(mode="json"),
            spec_hash=h,
            status="queued",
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
        s.add(case)
    try:
        task_id = enqueue(celery, settings, case.id, 0, est.time_limit_s)
    except BrokerError as exc:
        with db.session() as s:
            s.execute(
                update(Case)
                .where(Case.id == case.id)
                .values(status="failed", error=str(exc).splitlines()[0], finished_at=utcnow())
            )
        raise
    with db.write() as s:
        s.execute(update(Case).where(Case.id == case.id).values(task_id=task_id))
        fresh = s.get(Case, case.id)
        assert fresh is not None
    return Submitted(fresh, False)


def submit(
    db: Database, settings: Settings, celery: Celery, req: schemas.CaseRequest, owner: str | None = None
) -> Submitted:
    return submit_spec(db, settings, celery, resolve_spec(req), req.force, owner)


def sweep_points(
    req: schemas.SweepRequest,
) -> list[tuple[dict[str, Any], schemas.CaseRequest, dict[str, Any]]]:
    """Every (point, base request, the point's overrides) of a sweep, in order."""
    if req.matrix is None and req.base is None:
        raise SpecError([Issue("base", "give a base case, or matrix: reference", "error")])
    keys = list(req.grid)
    if req.matrix is not None and "preset" in keys:
        raise SpecError(
            [
                Issue(
                    "grid.preset",
                    "the matrix gives the presets: a grid over 'preset' too is one too many",
                    "error",
                )
            ]
        )
    combos = list(itertools.product(*(req.grid[k] for k in keys))) if keys else [()]
    if req.matrix is not None:
        names = REFERENCE_MATRIX + (SENSITIVITY if req.matrix == "reference+sensitivity" else [])
        base = req.base or schemas.CaseRequest(preset="T61")
        bases = [({"preset": n}, base.model_copy(update={"preset": n, "spec": None})) for n in names]
    else:
        assert req.base is not None
        bases = [({}, req.base)]
    out = []
    for label, b in bases:
        for combo in combos:
            extra = dict(zip(keys, combo))
            base = b
            if "preset" in extra:  # a grid over presets: each point starts from its preset, physics too
                name = extra.pop("preset")
                if b.preset is None or not isinstance(name, str):
                    raise SpecError(
                        [
                            Issue(
                                "grid.preset",
                                "a grid over 'preset' needs a preset base and preset names",
                                "error",
                            )
                        ]
                    )
                base = b.model_copy(update={"preset": name})
            out.append(({**label, **dict(zip(keys, combo))}, base, extra))
    return out


def sweep_size(req: schemas.SweepRequest) -> int:
    """How many points a sweep has, without making them."""
    n = 1
    for values in req.grid.values():
        n *= len(values)
    if req.matrix is not None:
        n *= len(REFERENCE_MATRIX) + (len(SENSITIVITY) if req.matrix == "reference+sensitivity" else 0)
    return n


def submit_sweep(
    db: Database, settings: Settings, celery: Celery, req: schemas.SweepRequest, owner: str | None = None
) -> str:
    size = sweep_size(req)  # before the grid is expanded: a large product must not be built
    if size > settings.max_sweep_points:
        limit = settings.max_sweep_points
        raise SpecError(
            [Issue("grid", f"{size} points exceed the limit of {limit} (RUBBLE_MAX_SWEEP_POINTS)", "error")]
        )
    points = sweep_points(req)
    specs: list[CaseSpec] = []
    issues: list[Issue] = []
    for i, (point, base, extra) in enumerate(points):
        try:
            spec = resolve_spec(base, extra)
            label = point.get("preset", req.name)
            name = (f"{label}-{i}" if extra or not req.matrix else label)[:80]
            spec = parse_spec({**spec.model_dump(mode="json"), "name": name})
            checked(spec, settings)
            specs.append(spec)
        except SpecError as exc:
            issues += [
                Issue(f"points[{i}].{x.field}", f"{x.message} (point {point})", x.severity)
                for x in exc.issues
            ]
    if issues:
        raise SpecError(issues)
    sweep_id = new_id()
    with db.session() as s:
        s.add(Sweep(id=sweep_id, name=req.name, created_at=utcnow(), request=req.model_dump(mode="json")))
    for i, ((point, _, _), spec) in enumerate(zip(points, specs)):
        sub = submit_spec(db, settings, celery, spec, req.force, owner)
        with db.session() as s:
            s.add(SweepPoint(sweep_id=sweep_id, index=i, case_id=sub.case.id, point=point))
    return sweep_id


# --- cancel, delete -------------------------------------------------------------------------------


def cancel(db: Database, celery: Celery, case_id: str) -> Case | None:
    """Ask a case to stop: a queued one is cancelled at once, a running one by its worker within seconds.

    Conditional updates, not read-then-write: a worker may claim the case between the two.
    """
    with db.session() as s:
        was_queued = s.execute(
            update(Case)
            .where(Case.id == case_id, Case.status == "queued")
            .values(
                status="cancelled",
                cancel_requested=True,
                finished_at=utcnow(),
                note="cancelled before it started",
            )
        ).rowcount  # type: ignore[attr-defined]
        if not was_queued:
            s.execute(
                update(Case).where(Case.id == case_id, Case.status == "running").values(cancel_requested=True)
            )
        case = s.get(Case, case_id)
        if case is None:
            return None
        task_id = case.task_id
    if task_id and was_queued:
        # Not terminate=True: that kills only the pool child and leaves mpirun; the worker's
        # should_cancel ends the solver's whole session instead.
        try:
            celery.control.revoke(task_id)
        except Exception as exc:  # the case is cancelled in the database either way
            log.warning("revoke of %s failed: %s", task_id, exc)
    return case


def delete(db: Database, settings: Settings, case_id: str) -> bool | None:
    """Delete a finished or queued-then-cancelled case and its folder; None if unknown, False if active."""
    with db.session() as s:
        case = s.get(Case, case_id)
        if case is None:
            return None
        if case.status in ACTIVE:
            return False
        s.delete(case)
    shutil.rmtree(settings.cases_dir / case_id, ignore_errors=True)
    return True


# --- lost workers ---------------------------------------------------------------------------------


def reap(db: Database, settings: Settings, celery: Celery, now: dt.datetime | None = None) -> list[str]:
    """Running cases whose heartbeat is stale: resume them on another worker, or fail them with the reason."""
    now = now or utcnow()
    cutoff = now - dt.timedelta(seconds=settings.stale_after_s)
    with db.session() as s:
        stale = s.scalars(
            select(Case).where(and_(Case.status == "running", Case.heartbeat_at < cutoff))
        ).all()
        found = [
            (c.id, c.attempts, c.worker, c.cancel_requested, c.time_limit_s, c.heartbeat_at) for c in stale
        ]
    changed = []
    for case_id, attempts, worker, cancel_requested, limit_s, beat in found:
        folder = settings.cases_dir / case_id
        killed = kill_processes_in(folder)
        last = aware(beat)
        silent = (now - last).total_seconds() if last else settings.stale_after_s
        lost = f"worker {worker} lost (no heartbeat for {silent:.0f} s)"
        if killed:
            lost += f"; ended {killed} solver processes it left"
        guard = and_(Case.id == case_id, Case.status == "running", Case.attempts == attempts)
        if cancel_requested:
            values: dict[str, Any] = {"status": "cancelled", "finished_at": now, "note": lost}
        elif attempts < settings.max_attempts:
            values = {
                "status": "queued",
                "note": f"{lost}; resuming from its checkpoint (attempt {attempts + 1})",
            }
        else:
            values = {
                "status": "failed",
                "finished_at": now,
                "error": f"{lost}; gave up after {attempts} attempts",
            }
        with db.session() as s:
            if s.execute(update(Case).where(guard).values(**values)).rowcount != 1:  # type: ignore[attr-defined]
                continue
        if values["status"] == "queued":
            _send_again(db, settings, celery, case_id, attempts, limit_s)
        log.warning("case %s: %s -> %s", case_id, lost, values["status"])
        changed.append(case_id)
    changed += requeue_lost_messages(db, settings, celery, now)
    return changed


def _send_again(
    db: Database, settings: Settings, celery: Celery, case_id: str, token: int, limit_s: float
) -> bool:
    """Send a queued case's task (again). When the broker does not take it the case stays queued with no
    task id, and :func:`requeue_lost_messages` sends it once the broker answers."""
    try:
        task_id: str | None = enqueue(celery, settings, case_id, token, limit_s)
    except BrokerError as exc:
        log.warning("case %s: %s; it stays queued and is sent again later", case_id, exc)
        task_id = None
    with db.session() as s:
        s.execute(
            update(Case)
            .where(Case.id == case_id, Case.status == "queued", Case.attempts == token)
            .values(task_id=task_id)
        )
    return task_id is not None


# --- messages the broker lost ----------------------------------------------------------------------

_last_scan: dict[tuple[str, str], float] = {}
PRIORITY_SEP = "\x06\x16"  # kombu's Redis transport: queue + sep + priority for priorities above 0


def broker_task_ids(settings: Settings) -> tuple[set[str], dict[str, float]]:
    """The run queue's waiting task ids, and every delivered-but-unacknowledged id with its delivery time.

    Reads the Redis lists and the ``unacked`` hash of kombu's Redis transport (with ``task_acks_late``
    a running task stays in ``unacked`` until it ends). Raises on a broker that does not answer.
    """
    import redis

    r: Any = redis.Redis.from_url(settings.redis_url, socket_timeout=10, socket_connect_timeout=3)
    try:
        waiting: set[str] = set()
        for name in [settings.queue] + [f"{settings.queue}{PRIORITY_SEP}{p}" for p in range(1, 10)]:
            n = int(r.llen(name))
            for start in range(0, n, 1000):
                for raw in r.lrange(name, start, start + 999):
                    with contextlib.suppress(ValueError, KeyError, TypeError):
                        waiting.add(json.loads(raw)["headers"]["id"])
        when = {k.decode(): float(v) for k, v in r.zrange("unacked_index", 0, -1, withscores=True)}
        delivered: dict[str, float] = {}
        for tag, raw in r.hgetall("unacked").items():
            with contextlib.suppress(ValueError, KeyError, TypeError, IndexError):
                delivered[json.loads(raw)[0]["headers"]["id"]] = when.get(tag.decode(), 0.0)
        return waiting, delivered
    finally:
        r.close()


def requeue_lost_messages(
    db: Database, settings: Settings, celery: Celery, now: dt.datetime | None = None, force: bool = False
) -> list[str]:
    """Queued cases whose task message the broker no longer holds: send it again (same attempt token).

    A Redis restarted without persistence (or flushed) loses its queue; a worker killed after it took a
    message but before it claimed the case leaves the message unacknowledged (redelivered only after
    the visibility timeout, a day or more). Both leave a case queued with nothing to run it. Every
    ``stale_after_s`` (``force``: now) this compares the queued cases older than that with the broker's
    messages, twice (a message a worker is taking is in neither place for a moment), and sends the
    missing ones again. The claim is conditional on the attempt token, so a message that turns up later
    after all is skipped: a case never runs twice.
    """
    now = now or utcnow()
    key = (db.url, settings.queue)
    if not force and time.monotonic() - _last_scan.get(key, -1e18) < settings.stale_after_s:
        return []
    _last_scan[key] = time.monotonic()
    old = now - dt.timedelta(seconds=settings.stale_after_s)
    with db.session() as s:
        rows = s.execute(
            select(Case.id, Case.task_id).where(
                Case.status == "queued", Case.created_at < old, Case.cancel_requested.is_(False)
            )
        ).all()
    if not rows:
        return []
    suspects = {r.id: r.task_id for r in rows}
    try:
        for scan in range(2):
            waiting, delivered = broker_task_ids(settings)
            cutoff = now.timestamp() - settings.stale_after_s
            # lost: never sent, in neither place, or taken by a worker longer ago than stale_after_s
            # and still not claimed (that worker is gone)
            suspects = {
                cid: tid
                for cid, tid in suspects.items()
                if tid is None or (tid not in waiting and delivered.get(tid, 0.0) < cutoff)
            }
            if not suspects:
                return []
            if scan == 0:
                time.sleep(0.5)
    except Exception as exc:  # the broker is down: the next pass tries again
        log.warning("could not read the broker's queue: %s", str(exc).splitlines()[0] if str(exc) else exc)
        _last_scan.pop(key, None)
        return []
    out = []
    with db.session() as s:
        still = s.execute(
            select(Case.id, Case.task_id, Case.attempts, Case.time_limit_s).where(
                Case.id.in_(list(suspects)), Case.status == "queued", Case.cancel_requested.is_(False)
            )
        ).all()
    for r in still:
        if r.task_id != suspects.get(r.id):
            continue  # sent again meanwhile
        sent = _send_again(db, settings, celery, r.id, r.attempts, r.time_limit_s)
        if sent:
            with db.session() as s:
                s.execute(
                    update(Case)
                    .where(Case.id == r.id)
                    .values(note=_join(r.id, s, "the broker lost its task message; sent again"))
                )
            log.warning("case %s: the broker lost its task message; sent again", r.id)
            out.append(r.id)
    return out


def _join(case_id: str, s: Session, text: str) -> str:
    note = s.scalar(select(Case.note).where(Case.id == case_id))
    return f"{note}; {text}" if note else text


def is_terminal(status: str) -> bool:
    return status in TERMINAL
