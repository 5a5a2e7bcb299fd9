"""``/cases``: submit, validate, list, read, cancel, delete and follow cases."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator
from typing import Annotated, Any

from fastapi import APIRouter, Query, Request, Response
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import StreamingResponse
from sqlalchemy import func, select

from jobs.db import Case, SweepPoint
from jobs.status import TERMINAL, Status
from service import cases, rates, schemas, specs
from service.deps import (
    CaseDep,
    CaseId,
    CeleryDep,
    DatabaseDep,
    OwnedCase,
    SettingsDep,
    StoreDep,
    When,
    Writer,
    find_case,
    utc,
)
from service.problems import (
    INVALID,
    NOT_FOUND,
    NOT_OWNER,
    TOO_LARGE,
    UNAVAILABLE,
    WRITE,
    ProblemError,
    clean_field,
    declared,
    not_found,
    submission_problems,
)
from service.views import PREFIX, case_view

router = APIRouter(prefix=PREFIX, tags=["cases"])


@router.post(
    "/cases",
    operation_id="createCase",
    status_code=202,
    response_model=schemas.Case,
    responses={
        200: {"description": "An identical case exists (`cached`: true).", "model": schemas.Case},
        **INVALID,
        **TOO_LARGE,
        **WRITE,
        **UNAVAILABLE,
    },
    summary="Submit a case (a spec, or a preset with overrides)",
)
def create_case(
    body: schemas.CaseRequest,
    response: Response,
    caller: Writer,
    db: DatabaseDep,
    settings: SettingsDep,
    celery: CeleryDep,
) -> schemas.Case:
    with submission_problems():
        sub = cases.submit(db, settings, celery, body, caller.owner)
    response.headers["Location"] = f"{PREFIX}/cases/{sub.case.id}"
    if sub.cached:
        response.status_code = 200
    return case_view(sub.case, cached=sub.cached)


@router.post(
    "/cases:validate",
    operation_id="validateCase",
    response_model=schemas.ValidationReport,
    responses={**INVALID, **TOO_LARGE},
    summary="Validate a case and estimate its cost, without running it",
)
def validate_case(
    body: schemas.CaseRequest, settings: SettingsDep, db: DatabaseDep
) -> schemas.ValidationReport:
    report = specs.validation_report(body, rates.effective(settings, db))
    for issue in report.errors + report.warnings:
        issue.field = clean_field(issue.field)
    return report


@router.get(
    "/cases",
    operation_id="listCases",
    response_model=schemas.CaseList,
    responses=INVALID,
    summary="List cases, newest first",
)
def list_cases(
    db: DatabaseDep,
    settings: SettingsDep,
    status: Annotated[list[schemas.Status] | None, Query()] = None,
    preset: Annotated[str | None, Query(pattern=schemas.PRESET_PATTERN)] = None,
    sweep: Annotated[str | None, Query(pattern=schemas.ID_PATTERN)] = None,
    created_after: When | None = None,
    created_before: When | None = None,
    limit: Annotated[int, Query(ge=1, le=1_000_000)] = 50,
    offset: Annotated[int, Query(ge=0, le=1_000_000_000)] = 0,
) -> schemas.CaseList:
    limit = min(limit, settings.page_limit)
    conds: list[Any] = []
    if status:
        conds.append(Case.status.in_([s.value for s in status]))
    if preset:
        conds.append(Case.preset == preset.upper())
    if sweep:
        conds.append(Case.id.in_(select(SweepPoint.case_id).where(SweepPoint.sweep_id == sweep)))
    if created_after:
        conds.append(Case.created_at >= utc(created_after, "query.created_after"))
    if created_before:
        conds.append(Case.created_at < utc(created_before, "query.created_before"))
    with db.session() as s:
        total = s.scalar(select(func.count()).select_from(Case).where(*conds)) or 0
        rows = s.scalars(
            select(Case).where(*conds).order_by(Case.created_at.desc(), Case.id).limit(limit).offset(offset)
        ).all()
    links = {"self": f"{PREFIX}/cases?limit={limit}&offset={offset}"}
    if offset + limit < total:
        links["next"] = f"{PREFIX}/cases?limit={limit}&offset={offset + limit}"
    if offset > 0:
        links["prev"] = f"{PREFIX}/cases?limit={limit}&offset={max(0, offset - limit)}"
    return schemas.CaseList(
        items=[case_view(c, with_spec=False) for c in rows],
        total=total,
        limit=limit,
        offset=offset,
        links=links,
    )


@router.get(
    "/cases/{case_id}",
    operation_id="getCase",
    response_model=schemas.Case,
    responses=NOT_FOUND,
    summary="A case: spec, status, progress, ETA, timestamps, attempts, final metrics, links",
)
def read_case(case: CaseDep) -> schemas.Case:
    return case_view(case)


@router.post(
    "/cases/{case_id}/cancel",
    operation_id="cancelCase",
    status_code=202,
    response_model=schemas.Case,
    responses={**NOT_FOUND, **WRITE, **NOT_OWNER, 409: declared("The case has already finished.")},
    summary="Cancel a case (queued: at once; running: its solver ends within seconds)",
)
def cancel_case(case: OwnedCase, db: DatabaseDep, celery: CeleryDep) -> schemas.Case:
    if case.status in (Status.SUCCEEDED, Status.FAILED):
        raise ProblemError(409, "Already finished", f"case {case.id} has {case.status}", field="path.case_id")
    out = cases.cancel(db, celery, case.id)
    assert out is not None
    return case_view(out)


@router.delete(
    "/cases/{case_id}",
    operation_id="deleteCase",
    status_code=204,
    responses={
        **NOT_FOUND,
        **WRITE,
        **NOT_OWNER,
        409: declared("The case is queued or running: cancel it first."),
    },
    summary="Delete a finished case and its files",
)
def delete_case(case: OwnedCase, db: DatabaseDep, settings: SettingsDep) -> Response:
    done = cases.delete(db, settings, case.id)
    if done is None:
        raise not_found(f"no case {case.id!r}")
    if not done:
        raise ProblemError(
            409, "Case active", f"case {case.id} is queued or running: cancel it first", field="path.case_id"
        )
    return Response(status_code=204)


@router.get(
    "/cases/{case_id}/events",
    operation_id="streamCaseEvents",
    responses={**NOT_FOUND, 200: {"description": "Server-sent events", "content": {"text/event-stream": {}}}},
    summary="Follow a case live: server-sent `progress` events, then one `end` event",
)
async def case_events(
    case_id: CaseId,
    request: Request,
    store: StoreDep,
    interval: Annotated[float, Query(ge=0.1, le=10.0, description="Poll period, s.")] = 0.5,
) -> StreamingResponse:
    await run_in_threadpool(find_case, store, case_id)  # 404 before the stream starts

    async def stream() -> AsyncIterator[str]:
        last = ""
        idle = 0.0
        yield "retry: 2000\n\n"
        while True:
            c = await run_in_threadpool(store.get, case_id)
            if c is None:  # deleted while followed
                return
            data = case_view(c, with_spec=False).model_dump_json()
            if data != last:
                last, idle = data, 0.0
                yield f"event: progress\ndata: {data}\n\n"
            if c.status in TERMINAL:
                yield f"event: end\ndata: {data}\n\n"
                return
            if await request.is_disconnected():
                return
            await asyncio.sleep(interval)
            idle += interval
            if idle >= 15:
                idle = 0.0
                yield ": keep-alive\n\n"

    return StreamingResponse(stream(), media_type="text/event-stream", headers={"Cache-Control": "no-cache"})
