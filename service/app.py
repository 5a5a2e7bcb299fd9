"""The REST API (FastAPI) under /api/v1: cases, their progress, metrics and files, sweeps, presets, health.

``create_app(settings)`` builds the app: it migrates the database, connects a Celery client to the
broker and starts the reaper thread (lost workers -> resume or fail). Errors are RFC 9457 problem
details (``application/problem+json``); every operation has a stable ``operationId``.
"""

from __future__ import annotations

import asyncio
import csv
import datetime as dt
import io
import logging
import re
import threading
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Annotated, Any, Literal

from celery import Celery  # type: ignore[import-untyped]
from fastapi import APIRouter, Depends, FastAPI, Query, Request, Response
from fastapi import Path as PathParam
from fastapi.concurrency import run_in_threadpool
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, RedirectResponse, StreamingResponse
from fastapi.staticfiles import StaticFiles
from pydantic import BeforeValidator
from sqlalchemy import func, select, text
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.routing import Match

from engine import __version__, presets
from engine.spec import SpecError
from service import artifacts, cases, frames, problems, schemas, security
from service.db import ACTIVE, TERMINAL, Case, Database, Sweep, SweepPoint, aware, migrate
from service.settings import Settings, load_settings
from worker.celery_app import make_celery

log = logging.getLogger("rubble.service")

PREFIX = "/api/v1"
PROBLEM_TYPE = "application/problem+json"


class ProblemError(Exception):
    def __init__(
        self,
        status: int,
        title: str,
        detail: str | None = None,
        errors: list[schemas.FieldError] | None = None,
        field: str | None = None,
        headers: dict[str, str] | None = None,
    ) -> None:
        super().__init__(detail or title)
        if errors is None and field is not None:
            errors = [schemas.FieldError(field=field, message=detail or title)]
        self.status, self.title, self.detail, self.errors = status, title, detail, errors
        self.headers = headers


def problem_response(
    request: Request,
    status: int,
    title: str,
    detail: str | None = None,
    errors: list[schemas.FieldError] | None = None,
    headers: dict[str, str] | None = None,
) -> JSONResponse:
    body = schemas.Problem(
        title=title, status=status, detail=detail, instance=request.url.path, errors=errors
    )
    return JSONResponse(
        body.model_dump(exclude_none=True), status_code=status, media_type=PROBLEM_TYPE, headers=headers
    )


def _problem(description: str) -> dict[str, Any]:
    return {
        "description": description,
        "model": schemas.Problem,
        "content": {PROBLEM_TYPE: {"schema": {"$ref": "#/components/schemas/Problem"}}},
    }


NOT_FOUND: dict[int | str, dict[str, Any]] = {404: _problem("No such case.")}
INVALID: dict[int | str, dict[str, Any]] = {
    422: _problem("The request or the spec is invalid; `errors` lists each field with its path.")
}
UNAVAILABLE: dict[int | str, dict[str, Any]] = {503: _problem("The broker or the database is unreachable.")}
TOO_LARGE: dict[int | str, dict[str, Any]] = {
    413: _problem("The request body exceeds RUBBLE_MAX_BODY_BYTES (refused before it is read).")
}
WRITE: dict[int | str, dict[str, Any]] = {
    401: _problem("An API token is needed (the service has tokens) or the one given is not valid."),
}
NOT_OWNER: dict[int | str, dict[str, Any]] = {403: _problem("The case belongs to another API token.")}
# The operations that change something: they need a token when the service has tokens.
WRITE_OPERATIONS = ("createCase", "cancelCase", "deleteCase", "createSweep")
OPEN_OPERATIONS = ("getHealth",)


# --- parameters and access ------------------------------------------------------------------------


def _iso_only(v: Any) -> Any:
    """A date-time query value is ISO 8601 text (pydantic would also read 0.5 as a Unix time)."""
    if isinstance(v, str) and not ISO_DATE.match(v):
        raise ValueError("expected an ISO 8601 date-time, e.g. 2026-01-31T12:00:00Z")
    return v


_TYPE_TAG = re.compile(r"[\[\]]|^(str|int|float|bool|dict|list|none)$")
ISO_DATE = re.compile(r"^\d{4}-\d{2}-\d{2}([Tt ]|$)")
When = Annotated[dt.datetime, BeforeValidator(_iso_only)]
CaseId = Annotated[str, PathParam(pattern=schemas.ID_PATTERN, description="A case id (16 hex digits).")]
SweepId = Annotated[str, PathParam(pattern=schemas.ID_PATTERN, description="A sweep id.")]


def _caller(request: Request) -> security.Caller:
    access: security.Access = request.app.state.access
    try:
        return access.identify(request.headers.get("authorization"))
    except security.AccessError as exc:
        raise _access_problem(exc) from None


def _access_problem(exc: security.AccessError) -> ProblemError:
    title = "Unauthorized" if exc.status == 401 else "Forbidden"
    headers = {"WWW-Authenticate": 'Bearer realm="rubble"'} if exc.status == 401 else None
    return ProblemError(exc.status, title, exc.detail, field="header.Authorization", headers=headers)


CallerDep = Annotated[security.Caller, Depends(_caller)]


def _writer(request: Request, caller: CallerDep) -> security.Caller:
    try:
        request.app.state.access.require(caller, "this operation")
    except security.AccessError as exc:
        raise _access_problem(exc) from None
    return caller


def _reader(request: Request, caller: CallerDep) -> security.Caller:
    access: security.Access = request.app.state.access
    if access.read_requires_token:
        try:
            access.require(caller, "reading")
        except security.AccessError as exc:
            raise _access_problem(exc) from None
    return caller


Writer = Annotated[security.Caller, Depends(_writer)]
Reader = Annotated[security.Caller, Depends(_reader)]


# --- views --------------------------------------------------------------------------------------------


def case_links(case_id: str) -> dict[str, str]:
    base = f"{PREFIX}/cases/{case_id}"
    return {
        "self": base,
        "cancel": f"{base}/cancel",
        "events": f"{base}/events",
        "metrics": f"{base}/metrics",
        "artifacts": f"{base}/artifacts",
        "results": f"{base}/artifacts/results.h5",
    }


def case_view(c: Case, cached: bool = False, with_spec: bool = True) -> schemas.Case:
    est = schemas.Estimate(**c.estimate) if c.estimate else None
    return schemas.Case(
        id=c.id,
        name=c.name,
        preset=c.preset,
        status=c.status,
        spec_hash=c.spec_hash,
        created_at=aware(c.created_at),
        started_at=aware(c.started_at),
        finished_at=aware(c.finished_at),
        heartbeat_at=aware(c.heartbeat_at),
        worker=c.worker,
        attempts=c.attempts,
        cancel_requested=c.cancel_requested,
        progress=schemas.Progress(
            fraction=c.fraction,
            step=c.step,
            total_steps=c.total_steps,
            sim_time_s=c.sim_time_s,
            wall_s=c.wall_s,
            eta_s=c.eta_s,
        ),
        estimate=est,
        error=c.error,
        note=c.note,
        final_metrics=c.final_metrics,
        cached=cached,
        links=case_links(c.id),
        spec=c.spec if with_spec else None,
    )


def clean_field(path: str) -> str:
    """A field path without pydantic's union-branch tags: ``numerics.dt_s.float`` -> ``numerics.dt_s``."""
    parts, depth, cur = [], 0, ""
    for ch in path:
        depth += ch == "["
        depth -= ch == "]"
        if ch == "." and depth == 0:
            parts.append(cur)
            cur = ""
        else:
            cur += ch
    parts.append(cur)
    kept = [p for p in parts if not _TYPE_TAG.search(p) or re.fullmatch(r"\w+\[\d+\]", p)]
    return ".".join(kept) or "(root)"


def _spec_problem(exc: SpecError) -> ProblemError:
    errors: list[schemas.FieldError] = []
    for i in exc.issues:
        err = schemas.FieldError(field=clean_field(i.field or "(root)"), message=i.message)
        if i.severity == "error" and err not in errors:
            errors.append(err)
    return ProblemError(422, "Invalid case", "; ".join(f"{e.field}: {e.message}" for e in errors), errors)


# --- the app ----------------------------------------------------------------------------------------


class Reaper:
    """A thread that finds running cases whose worker went silent (see service.cases.reap)."""

    def __init__(self, db: Database, settings: Settings, celery: Celery) -> None:
        self.db, self.settings, self.celery = db, settings, celery
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.loop, name="rubble-reaper", daemon=True)

    def loop(self) -> None:
        while not self.stop.wait(self.settings.reap_interval_s):
            try:
                cases.reap(self.db, self.settings, self.celery)
            except Exception:
                log.exception("reaper")


def create_app(
    settings: Settings | None = None, celery: Celery | None = None, reaper: bool = True
) -> FastAPI:
    settings = settings or load_settings()
    settings.cases_dir.mkdir(parents=True, exist_ok=True)
    migrate(settings.db_url)
    db = Database(settings.db_url)
    celery = celery or make_celery(settings)
    reaper_thread = Reaper(db, settings, celery) if reaper else None
    access = security.Access(settings.tokens, settings.read_requires_token)

    @asynccontextmanager
    async def lifespan(_: FastAPI) -> AsyncIterator[None]:
        if reaper_thread:
            reaper_thread.thread.start()
        yield
        if reaper_thread:
            reaper_thread.stop.set()
            reaper_thread.thread.join(timeout=10)
        db.dispose()

    app = FastAPI(
        title="rubble",
        version=__version__,
        description="Bonded-sphere ice sheets breaking against a bridge-pier cone (LIGGGHTS DEM).",
        lifespan=lifespan,
        openapi_url=f"{PREFIX}/openapi.json",
        docs_url=f"{PREFIX}/docs",
        redoc_url=None,
    )
    app.state.settings, app.state.db, app.state.celery = settings, db, celery
    app.state.access = access

    async def too_large(scope: Any, receive: Any, send: Any, detail: str) -> None:
        request = Request(scope, receive)
        errors = [schemas.FieldError(field="(body)", message=detail)]
        await problem_response(request, 413, "Request body too large", detail, errors)(scope, receive, send)

    app.add_middleware(security.BodyLimit, max_bytes=settings.max_body_bytes, respond=too_large)
    app.add_middleware(problems.CatchAll)  # outermost of ours: whatever escapes is still a problem

    @app.exception_handler(ProblemError)
    async def _problem_error(request: Request, exc: ProblemError) -> JSONResponse:
        return problem_response(request, exc.status, exc.title, exc.detail, exc.errors, exc.headers)

    @app.exception_handler(RequestValidationError)
    async def _invalid(request: Request, exc: RequestValidationError) -> JSONResponse:
        errors: list[schemas.FieldError] = []
        for e in exc.errors():
            # union branches show up in the location as type tags ('dict[str,any]', 'list[...]'): drop them
            loc = [str(x) for x in e.get("loc", ()) if not _TYPE_TAG.search(str(x))]
            if loc and loc[0] in ("body", "query", "path", "header"):
                loc = loc[1:] if loc[0] == "body" else loc
            field = "(body)" if e.get("type") == "json_invalid" else ".".join(loc) or "(body)"
            err = schemas.FieldError(field=field, message=e.get("msg", "invalid"))
            if err not in errors:
                errors.append(err)
        detail = "; ".join(f"{e.field}: {e.message}" for e in errors)
        return problem_response(request, 422, "Invalid request", detail, errors)

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        status, detail = exc.status_code, str(exc.detail)
        headers = dict(exc.headers or {})
        field = "(path)"
        if status == 400:  # a body FastAPI could not read at all (not UTF-8, cut short)
            status, detail, field = 422, "the request body could not be read as JSON", "(body)"
        elif status == 405:
            allowed = _allowed_methods(app, request.url.path) or [
                m.strip() for m in headers.get("Allow", "").split(",") if m.strip()
            ]
            headers["Allow"] = ", ".join(allowed)
            detail = f"{request.method} is not allowed here; allowed: {', '.join(allowed)}"
            field = "(method)"
        elif status == 413:
            field = "(body)"
        title = {
            404: "Not found",
            405: "Method not allowed",
            413: "Request body too large",
            422: "Invalid request",
        }.get(status, "Error")
        errors = [schemas.FieldError(field=field, message=detail)]
        return problem_response(request, status, title, detail, errors, headers or None)

    api = APIRouter(prefix=PREFIX)
    open_api = APIRouter(prefix=PREFIX)  # what stays open when reads need a token: health

    def get_case(case_id: str) -> Case:
        with db.session() as s:
            c = s.get(Case, case_id)
        if c is None:
            raise ProblemError(404, "Not found", f"no case {case_id!r}", field="path.case_id")
        return c

    def owned_case(case_id: str, caller: security.Caller) -> Case:
        c = get_case(case_id)
        if not access.may_change(caller, c.owner):
            raise _access_problem(security.AccessError(403, f"case {case_id} belongs to another API token"))
        return c

    @api.post(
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
    def create_case(body: schemas.CaseRequest, response: Response, caller: Writer) -> schemas.Case:
        try:
            sub = cases.submit(db, settings, celery, body, caller.owner)
        except SpecError as exc:
            raise _spec_problem(exc) from None
        except cases.BrokerError as exc:
            raise ProblemError(503, "Broker unavailable", str(exc).splitlines()[0]) from None
        response.headers["Location"] = f"{PREFIX}/cases/{sub.case.id}"
        if sub.cached:
            response.status_code = 200
        return case_view(sub.case, cached=sub.cached)

    @api.post(
        "/cases:validate",
        operation_id="validateCase",
        response_model=schemas.ValidationReport,
        responses={**INVALID, **TOO_LARGE},
        summary="Validate a case and estimate its cost, without running it",
    )
    def validate_case(body: schemas.CaseRequest) -> schemas.ValidationReport:
        report = cases.validation_report(body, settings)
        for issue in report.errors + report.warnings:
            issue.field = clean_field(issue.field)
        return report

    @api.get(
        "/cases",
        operation_id="listCases",
        response_model=schemas.CaseList,
        responses=INVALID,
        summary="List cases, newest first",
    )
    def list_cases(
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
            conds.append(Case.status.in_(status))
        if preset:
            conds.append(Case.preset == preset.upper())
        if sweep:
            conds.append(Case.id.in_(select(SweepPoint.case_id).where(SweepPoint.sweep_id == sweep)))
        if created_after:
            conds.append(Case.created_at >= _utc(created_after, "query.created_after"))
        if created_before:
            conds.append(Case.created_at < _utc(created_before, "query.created_before"))
        with db.session() as s:
            total = s.scalar(select(func.count()).select_from(Case).where(*conds)) or 0
            rows = s.scalars(
                select(Case)
                .where(*conds)
                .order_by(Case.created_at.desc(), Case.id)
                .limit(limit)
                .offset(offset)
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

    @api.get(
        "/cases/{case_id}",
        operation_id="getCase",
        response_model=schemas.Case,
        responses=NOT_FOUND,
        summary="A case: spec, status, progress, ETA, timestamps, attempts, final metrics, links",
    )
    def read_case(case_id: CaseId) -> schemas.Case:
        return case_view(get_case(case_id))

    @api.post(
        "/cases/{case_id}/cancel",
        operation_id="cancelCase",
        status_code=202,
        response_model=schemas.Case,
        responses={**NOT_FOUND, **WRITE, **NOT_OWNER, 409: _problem("The case has already finished.")},
        summary="Cancel a case (queued: at once; running: its solver ends within seconds)",
    )
    def cancel_case(case_id: CaseId, caller: Writer) -> schemas.Case:
        c = owned_case(case_id, caller)
        if c.status in ("succeeded", "failed"):
            raise ProblemError(
                409, "Already finished", f"case {case_id} has {c.status}", field="path.case_id"
            )
        out = cases.cancel(db, celery, case_id)
        assert out is not None
        return case_view(out)

    @api.delete(
        "/cases/{case_id}",
        operation_id="deleteCase",
        status_code=204,
        responses={
            **NOT_FOUND,
            **WRITE,
            **NOT_OWNER,
            409: _problem("The case is queued or running: cancel it first."),
        },
        summary="Delete a finished case and its files",
    )
    def delete_case(case_id: CaseId, caller: Writer) -> Response:
        owned_case(case_id, caller)
        done = cases.delete(db, settings, case_id)
        if done is None:
            raise ProblemError(404, "Not found", f"no case {case_id!r}", field="path.case_id")
        if not done:
            raise ProblemError(
                409,
                "Case active",
                f"case {case_id} is queued or running: cancel it first",
                field="path.case_id",
            )
        return Response(status_code=204)

    @api.get(
        "/cases/{case_id}/events",
        operation_id="streamCaseEvents",
        responses={
            **NOT_FOUND,
            200: {"description": "Server-sent events", "content": {"text/event-stream": {}}},
        },
        summary="Follow a case live: server-sent `progress` events, then one `end` event",
    )
    async def case_events(
        case_id: CaseId,
        request: Request,
        interval: Annotated[float, Query(ge=0.1, le=10.0, description="Poll period, s.")] = 0.5,
    ) -> StreamingResponse:
        await run_in_threadpool(get_case, case_id)

        async def stream() -> AsyncIterator[str]:
            last = ""
            idle = 0.0
            yield "retry: 2000\n\n"
            while True:
                c = await run_in_threadpool(get_case, case_id)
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

        return StreamingResponse(
            stream(), media_type="text/event-stream", headers={"Cache-Control": "no-cache"}
        )

    def results_of(case_id: str) -> Path:
        c = get_case(case_id)
        path = settings.cases_dir / case_id / "results.h5"
        if c.status != "succeeded" or not path.is_file():
            raise ProblemError(
                409,
                "No results yet",
                f"case {case_id} is {c.status}; metrics come when it succeeds",
                field="path.case_id",
            )
        return path

    @api.get(
        "/cases/{case_id}/metrics",
        operation_id="getCaseMetrics",
        response_model=schemas.Metrics,
        responses={
            **NOT_FOUND,
            409: _problem("The case has not succeeded (yet)."),
            200: {"content": {"text/csv": {}}, "description": "The /metrics series (JSON or CSV)."},
        },
        summary="The metric series (time, z_max, z_min, sum_abs_dz, broken_bonds, force_x/y/z), JSON or CSV",
    )
    def case_metrics(case_id: CaseId, request: Request, format: Literal["json", "csv"] | None = None) -> Any:
        path = results_of(case_id)
        series, units = _read_metrics(path)
        want_csv = format == "csv" or (format is None and "text/csv" in request.headers.get("accept", ""))
        if want_csv:
            names = ["time"] + [k for k in series if k != "time"]
            buf = io.StringIO()
            w = csv.writer(buf, lineterminator="\n")
            w.writerow([f"{n} ({units.get(n, '')})" if units.get(n) else n for n in names])
            for row in zip(*(series[n] for n in names)):
                w.writerow([repr(float(v)) for v in row])
            return Response(
                buf.getvalue(),
                media_type="text/csv",
                headers={"Content-Disposition": f'attachment; filename="{case_id}-metrics.csv"'},
            )
        return schemas.Metrics(case_id=case_id, units=units, series=series)

    @api.get(
        "/cases/{case_id}/analysis",
        operation_id="getCaseAnalysis",
        response_model=schemas.Analysis,
        responses={**NOT_FOUND, 409: _problem("The case has not succeeded (yet).")},
        summary="Loads on the cone (simulated, ISO 19906, Ralston), pile geometry, slabs, events",
    )
    def case_analysis(case_id: CaseId) -> schemas.Analysis:
        from engine.results import read_analysis

        return schemas.Analysis(case_id=case_id, **read_analysis(results_of(case_id)))

    @api.get(
        "/cases/{case_id}/artifacts",
        operation_id="listArtifacts",
        response_model=schemas.ArtifactList,
        responses=NOT_FOUND,
        summary="The files of a case's run folder (results.h5, in.case, logs, cone.stl, ...)",
    )
    def list_artifacts(case_id: CaseId) -> schemas.ArtifactList:
        get_case(case_id)
        folder = settings.cases_dir / case_id
        items = [
            schemas.Artifact(
                name=p.name,
                size=p.stat().st_size,
                modified=artifacts.modified_of(p),
                etag=artifacts.etag_of(p),
                href=f"{PREFIX}/cases/{case_id}/artifacts/{p.name}",
            )
            for p in artifacts.listing(folder)
        ]
        return schemas.ArtifactList(items=items)

    @api.get(
        "/cases/{case_id}/artifacts/{name}",
        operation_id="getArtifact",
        responses={
            200: {"description": "The file", "content": {"application/octet-stream": {}}},
            206: {"description": "A byte range of the file"},
            304: {"description": "Not modified (If-None-Match)"},
            416: _problem("The range is outside the file."),
            **NOT_FOUND,
        },
        summary="One file of the run folder, with ETag, Range and 304; `log` is the newest log",
    )
    def get_artifact(case_id: CaseId, name: str, request: Request) -> Response:
        get_case(case_id)
        try:
            path = artifacts.resolve(settings.cases_dir / case_id, name)
        except artifacts.ArtifactError as exc:
            raise ProblemError(exc.status, "Not found", exc.detail, field="path.name") from None
        return artifacts.serve(request, path)

    # HEAD: the headers a GET would give (size, ETag, range), no body; one operation in the document
    api.add_api_route(
        "/cases/{case_id}/artifacts/{name}", get_artifact, methods=["HEAD"], include_in_schema=False
    )

    @api.post(
        "/sweeps",
        operation_id="createSweep",
        status_code=202,
        response_model=schemas.Sweep,
        responses={**INVALID, **TOO_LARGE, **WRITE, **UNAVAILABLE},
        summary="Submit a parameter grid over a base case, or the reference's whole test matrix",
    )
    def create_sweep(body: schemas.SweepRequest, response: Response, caller: Writer) -> schemas.Sweep:
        try:
            sweep_id = cases.submit_sweep(db, settings, celery, body, caller.owner)
        except SpecError as exc:
            raise _spec_problem(exc) from None
        except cases.BrokerError as exc:
            raise ProblemError(503, "Broker unavailable", str(exc).splitlines()[0]) from None
        response.headers["Location"] = f"{PREFIX}/sweeps/{sweep_id}"
        return sweep_view(sweep_id)

    def sweep_view(sweep_id: str) -> schemas.Sweep:
        with db.session() as s:
            sw = s.get(Sweep, sweep_id)
            if sw is None:
                raise ProblemError(404, "Not found", f"no sweep {sweep_id!r}", field="path.sweep_id")
            rows = s.execute(
                select(SweepPoint, Case)
                .join(Case, Case.id == SweepPoint.case_id)
                .where(SweepPoint.sweep_id == sweep_id)
                .order_by(SweepPoint.index)
            ).all()
        counts = {k: 0 for k in ("queued", "running", "succeeded", "failed", "cancelled")}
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
                eta += c.eta_s if (c.status == "running" and c.eta_s is not None) else w * (1 - f)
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
            links={"self": f"{PREFIX}/sweeps/{sw.id}", "cases": f"{PREFIX}/cases?sweep={sw.id}"},
        )

    @api.get(
        "/sweeps/{sweep_id}",
        operation_id="getSweep",
        response_model=schemas.Sweep,
        responses={404: _problem("No such sweep.")},
        summary="A sweep's points and aggregate progress",
    )
    def read_sweep(sweep_id: SweepId) -> schemas.Sweep:
        return sweep_view(sweep_id)

    @api.get(
        "/presets", operation_id="listPresets", response_model=list[schemas.Preset], summary="The presets"
    )
    def list_presets() -> list[schemas.Preset]:
        return [
            schemas.Preset(
                name=n, description=presets.describe(n), spec=presets.preset(n).model_dump(mode="json")
            )
            for n in presets.preset_names()
        ]

    @open_api.get(
        "/health",
        operation_id="getHealth",
        response_model=schemas.Health,
        responses={503: {"description": "The database or the broker is down", "model": schemas.Health}},
        summary="Database, broker and the workers seen",
    )
    def health() -> JSONResponse:
        try:
            with db.session() as s:
                s.execute(text("SELECT 1"))
            db_state = "ok"
        except Exception as exc:
            db_state = f"error: {str(exc).splitlines()[0]}"
        workers: list[str] = []
        try:
            import redis

            redis.Redis.from_url(settings.redis_url, socket_timeout=2, socket_connect_timeout=2).ping()
            broker = "ok"
            # the workers that consume this service's queue (a ping would also count other queues')
            replies = celery.control.inspect(timeout=1.0).active_queues() or {}
            workers = sorted(
                n for n, qs in replies.items() if any(q.get("name") == settings.queue for q in qs)
            )
        except Exception as exc:
            broker = f"error: {str(exc).splitlines()[0]}"
        ok = db_state == "ok" and broker == "ok"
        body = schemas.Health(
            status="ok" if ok and workers else "degraded",
            database=db_state,
            broker=broker,
            workers=workers,
            version=__version__,
        )
        return JSONResponse(body.model_dump(), status_code=200 if ok else 503)

    app.include_router(api, dependencies=[Depends(_reader)])
    app.include_router(open_api)
    app.include_router(frames.router, dependencies=[Depends(_reader)])
    # the browser viewer (docs/viewer.md): web/ with its npm libraries in web/node_modules, at /ui
    # (next to the package in a checkout; in the working directory for a non-editable install)
    web_dirs = (Path(__file__).resolve().parent.parent / "web", Path("web"))
    web_dir = next((d for d in web_dirs if (d / "index.html").is_file()), None)
    if web_dir is not None:
        app.mount("/ui", StaticFiles(directory=web_dir, html=True), name="ui")
        app.add_api_route("/", lambda: RedirectResponse("/ui/"), include_in_schema=False)

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            from fastapi.openapi.utils import get_openapi

            doc = get_openapi(
                title=app.title, version=app.version, description=app.description, routes=app.routes
            )
            _problem_only(doc, access)
            app.openapi_schema = doc
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]
    return app


def _problem_only(doc: dict[str, Any], access: security.Access) -> None:
    """Error responses are problem+json only; the bearer scheme where the service has tokens.

    FastAPI adds application/json next to a `model` and its own 422 (HTTPValidationError) to every
    operation with parameters; the handlers answer problem+json, so the document says that.
    """
    problem = {"schema": {"$ref": "#/components/schemas/Problem"}}
    for path in doc["paths"].values():
        for op in path.values():
            responses = op.get("responses", {})
            for code, resp in responses.items():
                content = resp.get("content", {})
                if code == "422":
                    resp["content"] = {PROBLEM_TYPE: problem}
                    resp["description"] = INVALID[422]["description"]
                elif PROBLEM_TYPE in content:
                    content.pop("application/json", None)
            op_id = op.get("operationId")
            needs = op_id in WRITE_OPERATIONS or (access.read_requires_token and op_id not in OPEN_OPERATIONS)
            if access.enabled and needs:
                op["security"] = [{"bearerToken": []}]
                responses.setdefault("401", {"description": WRITE[401]["description"], "content": {}})
                responses["401"]["content"] = {PROBLEM_TYPE: problem}
            elif "401" in responses:
                del responses["401"]  # no tokens: nothing answers 401
    schemas_ = doc.setdefault("components", {}).setdefault("schemas", {})
    for name in ("HTTPValidationError", "ValidationError"):
        schemas_.pop(name, None)
    if access.enabled:
        doc["components"]["securitySchemes"] = {
            "bearerToken": {"type": "http", "scheme": "bearer", "description": "An API token."}
        }


_METHODS = ("DELETE", "GET", "HEAD", "PATCH", "POST", "PUT")


def _allowed_methods(app: FastAPI, path: str) -> list[str]:
    """The methods some route fully matches at ``path`` (for the Allow header of a 405), asked of the
    router itself: HEAD only where a route serves it (artifacts and previews), so Allow never names a
    method that answers 405."""

    def served(method: str) -> bool:
        scope = {"type": "http", "path": path, "method": method, "root_path": "", "headers": []}
        return any(route.matches(scope)[0] == Match.FULL for route in app.router.routes)

    return [m for m in _METHODS if served(m)]


def _utc(t: dt.datetime, field: str) -> dt.datetime:
    """Times are stored in UTC (SQLite keeps no offset): compare in UTC."""
    try:
        return t.astimezone(dt.UTC) if t.tzinfo else t.replace(tzinfo=dt.UTC)
    except (OverflowError, ValueError):
        raise ProblemError(422, "Invalid request", f"{t.isoformat()} is out of range", field=field) from None


def _read_metrics(path: Path) -> tuple[dict[str, list[float]], dict[str, str]]:
    import h5py

    from engine.results import read_metrics

    series = {k: [float(x) for x in v] for k, v in read_metrics(path).items()}
    units: dict[str, str] = {}
    with h5py.File(path, "r") as h:
        for k, v in h["metrics"].items():
            if k in series and "units" in v.attrs:
                u = v.attrs["units"]
                units[k] = u.decode() if isinstance(u, bytes) else str(u)
    return series, units
