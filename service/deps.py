"""The API's dependencies (FastAPI ``Depends``, as ``Annotated`` types): what a route may ask for.

The settings, the job database, the case store and the Celery client live on ``app.state`` (set once
by :func:`service.app.create_app`); the caller comes from the Authorization header. ``Writer`` is the
one declaration that an operation changes something: it needs a token when the service has tokens,
and the OpenAPI document (service/openapi.py) says so for exactly the operations that ask for it.
"""

from __future__ import annotations

import datetime as dt
import re
from pathlib import Path
from typing import Annotated, Any

from celery import Celery  # type: ignore[import-untyped]
from fastapi import Depends, Request
from fastapi import Path as PathParam
from pydantic import BeforeValidator

from jobs.db import Case, Database
from jobs.settings import Settings
from jobs.status import Status
from jobs.store import CaseStore
from service import schemas, security
from service.problems import ProblemError, not_found

# --- what the app holds -----------------------------------------------------------------------------


def _settings(request: Request) -> Settings:
    settings: Settings = request.app.state.settings
    return settings


def _database(request: Request) -> Database:
    db: Database = request.app.state.db
    return db


def _celery(request: Request) -> Celery:
    return request.app.state.celery


def _access(request: Request) -> security.Access:
    access: security.Access = request.app.state.access
    return access


SettingsDep = Annotated[Settings, Depends(_settings)]
DatabaseDep = Annotated[Database, Depends(_database)]
CeleryDep = Annotated[Celery, Depends(_celery)]
AccessDep = Annotated[security.Access, Depends(_access)]


def _store(db: DatabaseDep) -> CaseStore:
    return CaseStore(db)


StoreDep = Annotated[CaseStore, Depends(_store)]

# --- path and query parameters ----------------------------------------------------------------------

ISO_DATE = re.compile(r"^\d{4}-\d{2}-\d{2}([Tt ]|$)")


def _iso_only(v: Any) -> Any:
    """A date-time query value is ISO 8601 text (pydantic would also read 0.5 as a Unix time)."""
    if isinstance(v, str) and not ISO_DATE.match(v):
        raise ValueError("expected an ISO 8601 date-time, e.g. 2026-01-31T12:00:00Z")
    return v


When = Annotated[dt.datetime, BeforeValidator(_iso_only)]
CaseId = Annotated[str, PathParam(pattern=schemas.ID_PATTERN, description="A case id (16 hex digits).")]
SweepId = Annotated[str, PathParam(pattern=schemas.ID_PATTERN, description="A sweep id.")]


def utc(t: dt.datetime, field: str) -> dt.datetime:
    """Times are stored in UTC (SQLite keeps no offset): compare in UTC."""
    try:
        return t.astimezone(dt.UTC) if t.tzinfo else t.replace(tzinfo=dt.UTC)
    except (OverflowError, ValueError):
        raise ProblemError(422, "Invalid request", f"{t.isoformat()} is out of range", field=field) from None


# --- who calls --------------------------------------------------------------------------------------


def access_problem(exc: security.AccessError) -> ProblemError:
    title = "Unauthorized" if exc.status == 401 else "Forbidden"
    headers = {"WWW-Authenticate": 'Bearer realm="rubble"'} if exc.status == 401 else None
    return ProblemError(exc.status, title, exc.detail, field="header.Authorization", headers=headers)


def _caller(request: Request, access: AccessDep) -> security.Caller:
    try:
        return access.identify(request.headers.get("authorization"))
    except security.AccessError as exc:
        raise access_problem(exc) from None


CallerDep = Annotated[security.Caller, Depends(_caller)]


def writer(access: AccessDep, caller: CallerDep) -> security.Caller:
    """The caller of an operation that changes something (a token is needed when there are tokens)."""
    try:
        access.require(caller, "this operation")
    except security.AccessError as exc:
        raise access_problem(exc) from None
    return caller


def reader(access: AccessDep, caller: CallerDep) -> security.Caller:
    """The caller of a read (a token is needed when RUBBLE_READ_REQUIRES_TOKEN is set)."""
    if access.read_requires_token:
        try:
            access.require(caller, "reading")
        except security.AccessError as exc:
            raise access_problem(exc) from None
    return caller


Writer = Annotated[security.Caller, Depends(writer)]
Reader = Annotated[security.Caller, Depends(reader)]

# --- the case a path names --------------------------------------------------------------------------


def find_case(store: CaseStore, case_id: str) -> Case:
    """The case, or a 404 problem. Routes with query parameters call it in their body rather than take
    CaseDep: a dependency's 404 would come before the 422 of a bad query parameter."""
    c = store.get(case_id)
    if c is None:
        raise not_found(f"no case {case_id!r}")
    return c


def _case(case_id: CaseId, store: StoreDep) -> Case:
    return find_case(store, case_id)


CaseDep = Annotated[Case, Depends(_case)]


def _owned_case(caller: Writer, case: CaseDep, access: AccessDep) -> Case:
    # the caller first: without a valid token the answer is 401 whether or not the case exists
    if not access.may_change(caller, case.owner):
        raise access_problem(security.AccessError(403, f"case {case.id} belongs to another API token"))
    return case


OwnedCase = Annotated[Case, Depends(_owned_case)]


def case_folder(settings: Settings, case_id: str) -> Path:
    return settings.cases_dir / case_id


def results_of(case: Case, settings: Settings, what: str = "metrics") -> Path:
    """The results.h5 of a case that succeeded; 409 otherwise (``what`` names what the caller wanted)."""
    path = case_folder(settings, case.id) / "results.h5"
    if case.status != Status.SUCCEEDED or not path.is_file():
        raise ProblemError(
            409,
            "No results yet",
            f"case {case.id} is {case.status}; {what} come when it succeeds",
            field="path.case_id",
        )
    return path
