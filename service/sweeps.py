"""Sweeps: a grid of overrides over a base case, or the reference's test matrix, as one case per point."""

from __future__ import annotations

import itertools
from typing import Any

from celery import Celery  # type: ignore[import-untyped]
from sqlalchemy import func, select

from engine.spec import CaseSpec, Issue, SpecError, parse_spec
from jobs.db import Case, Database, Sweep, SweepPoint, aware, utcnow
from jobs.settings import Settings
from jobs.status import ACTIVE, TERMINAL, Status
from service import rates, schemas
from service.cases import new_id, submit_spec
from service.problems import not_found
from service.specs import checked, resolve_spec

REFERENCE_MATRIX = ["T52", "T53", "T54", "T55", "T56", "T57", "T61", "T62", "T63", "T64", "T65", "T66"]
REFERENCE_MATRIX += ["T70", "T71"]
SENSITIVITY = ["T40", "T47"]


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
            checked(spec, rates.effective(settings, db))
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


def sweep_view(db: Database, sweep_id: str) -> schemas.Sweep:
    """A sweep's points with their cases' statuses, and its progress weighted by each case's estimate."""
    with db.session() as s:
        sw = s.get(Sweep, sweep_id)
        if sw is None:
            raise not_found(f"no sweep {sweep_id!r}", field="path.sweep_id")
        rows = s.execute(
            select(SweepPoint, Case)
            .join(Case, Case.id == SweepPoint.case_id)
            .where(SweepPoint.sweep_id == sweep_id)
            .order_by(SweepPoint.index)
        ).all()
    counts = {str(k): 0 for k in Status}
    points = []
    weight = done = 0.0
    eta = 0.0
    for pt, c in rows:
        counts[c.status] += 1
        w = float((c.estimate or {}).get("wall_s", 1.0)) or 1.0
        f = 1.0 if c.status in TERMINAL else c.fraction
        weight += w
        done += w * f
        if c.status in ACTIVE:
            eta += c.eta_s if (c.status == Status.RUNNING and c.eta_s is not None) else w * (1 - f)
        points.append(
            schemas.SweepPoint(index=pt.index, point=pt.point, case_id=c.id, status=c.status, fraction=f)
        )
    finished = all(p.status in TERMINAL for p in points)
    return schemas.Sweep(
        id=sw.id,
        name=sw.name,
        created_at=aware(sw.created_at),
        total=len(points),
        counts=counts,
        fraction=done / weight if weight else 1.0,
        eta_s=None if finished else eta,
        done=finished,
        points=points,
        links={"self": f"/api/v1/sweeps/{sw.id}", "cases": f"/api/v1/cases?sweep={sw.id}"},
    )


def sweep_list(db: Database, limit: int, offset: int) -> schemas.SweepList:
    """Sweeps, newest first, each with its cases' counts by status (one grouped query per page)."""
    with db.session() as s:
        total = s.scalar(select(func.count()).select_from(Sweep)) or 0
        page = s.scalars(
            select(Sweep).order_by(Sweep.created_at.desc(), Sweep.id).limit(limit).offset(offset)
        ).all()
        ids = [sw.id for sw in page]
        rows = s.execute(
            select(SweepPoint.sweep_id, Case.status, func.count())
            .join(Case, Case.id == SweepPoint.case_id)
            .where(SweepPoint.sweep_id.in_(ids))
            .group_by(SweepPoint.sweep_id, Case.status)
        ).all()
    counts: dict[str, dict[str, int]] = {i: {str(k): 0 for k in Status} for i in ids}
    for sweep_id, status, n in rows:
        counts[sweep_id][status] = int(n)
    items = [
        schemas.SweepSummary(
            id=sw.id,
            name=sw.name,
            created_at=aware(sw.created_at),
            total=sum(counts[sw.id].values()),
            counts=counts[sw.id],
            done=all(counts[sw.id][str(k)] == 0 for k in ACTIVE),
            links={"self": f"/api/v1/sweeps/{sw.id}", "cases": f"/api/v1/cases?sweep={sw.id}"},
        )
        for sw in page
    ]
    links = {"self": f"/api/v1/sweeps?limit={limit}&offset={offset}"}
    if offset + limit < total:
        links["next"] = f"/api/v1/sweeps?limit={limit}&offset={offset + limit}"
    if offset > 0:
        links["prev"] = f"/api/v1/sweeps?limit={limit}&offset={max(0, offset - limit)}"
    return schemas.SweepList(items=items, total=total, limit=limit, offset=offset, links=links)
