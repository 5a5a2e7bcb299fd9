"""``/sweeps``: submit a grid of cases (or the reference's matrix) and follow it."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Response
from fastapi.concurrency import run_in_threadpool

from service import schemas, sweeps
from service.deps import CeleryDep, DatabaseDep, SettingsDep, SweepId, Writer
from service.problems import INVALID, TOO_LARGE, UNAVAILABLE, WRITE, declared, submission_problems
from service.views import PREFIX

router = APIRouter(prefix=PREFIX, tags=["sweeps"])


@router.post(
    "/sweeps",
    operation_id="createSweep",
    status_code=202,
    response_model=schemas.Sweep,
    responses={**INVALID, **TOO_LARGE, **WRITE, **UNAVAILABLE},
    summary="Submit a parameter grid over a base case, or the reference's whole test matrix",
)
def create_sweep(
    body: schemas.SweepRequest,
    response: Response,
    caller: Writer,
    db: DatabaseDep,
    settings: SettingsDep,
    celery: CeleryDep,
) -> schemas.Sweep:
    with submission_problems():
        sweep_id = sweeps.submit_sweep(db, settings, celery, body, caller.owner)
    response.headers["Location"] = f"{PREFIX}/sweeps/{sweep_id}"
    return sweeps.sweep_view(db, sweep_id)


@router.get(
    "/sweeps",
    operation_id="listSweeps",
    response_model=schemas.SweepList,
    responses=INVALID,
    summary="List sweeps, newest first, with their cases' counts by status",
)
def list_sweeps(
    db: DatabaseDep,
    settings: SettingsDep,
    limit: Annotated[int, Query(ge=1, le=1_000_000)] = 50,
    offset: Annotated[int, Query(ge=0, le=1_000_000_000)] = 0,
) -> schemas.SweepList:
    return sweeps.sweep_list(db, min(limit, settings.page_limit), offset)


@router.get(
    "/sweeps/{sweep_id}",
    operation_id="getSweep",
    response_model=schemas.Sweep,
    responses={404: declared("No such sweep.")},
    summary="A sweep's points and aggregate progress",
)
async def read_sweep(sweep_id: SweepId, db: DatabaseDep) -> schemas.Sweep:
    return await run_in_threadpool(sweeps.sweep_view, db, sweep_id)
