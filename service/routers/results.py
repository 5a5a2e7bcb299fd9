"""What a finished case computed: ``/metrics`` (JSON or CSV), ``/analysis``, ``/frames``."""

from __future__ import annotations

from typing import Any, Literal

from fastapi import APIRouter, Request, Response
from fastapi.concurrency import run_in_threadpool

from service import results_view, schemas
from service.deps import CaseDep, CaseId, SettingsDep, StoreDep, find_case, results_of
from service.problems import NO_RESULTS, NOT_FOUND, declared, not_found
from service.views import PREFIX, metrics_csv

router = APIRouter(prefix=PREFIX, tags=["results"])


@router.get(
    "/cases/{case_id}/metrics",
    operation_id="getCaseMetrics",
    response_model=schemas.Metrics,
    responses={
        **NOT_FOUND,
        **NO_RESULTS,
        200: {"content": {"text/csv": {}}, "description": "The /metrics series (JSON or CSV)."},
    },
    summary="The metric series (time, z_max, z_min, sum_abs_dz, broken_bonds, force_x/y/z), JSON or CSV",
)
def case_metrics(
    case_id: CaseId,
    store: StoreDep,
    settings: SettingsDep,
    request: Request,
    format: Literal["json", "csv"] | None = None,
) -> Any:
    case = find_case(store, case_id)
    series, units = results_view.metrics_with_units(results_of(case, settings))
    want_csv = format == "csv" or (format is None and "text/csv" in request.headers.get("accept", ""))
    if want_csv:
        return Response(
            metrics_csv(series, units),
            media_type="text/csv",
            headers={"Content-Disposition": f'attachment; filename="{case.id}-metrics.csv"'},
        )
    return schemas.Metrics(case_id=case.id, units=units, series=series)


@router.get(
    "/cases/{case_id}/analysis",
    operation_id="getCaseAnalysis",
    response_model=schemas.Analysis,
    responses={**NOT_FOUND, **NO_RESULTS},
    summary="Loads on the cone (simulated, ISO 19906, Ralston), pile geometry, slabs, events",
)
def case_analysis(case: CaseDep, settings: SettingsDep) -> schemas.Analysis:
    from engine.results import read_analysis

    return schemas.Analysis(case_id=case.id, **read_analysis(results_of(case, settings)))


NO_FRAME: dict[int | str, dict[str, Any]] = {404: declared("No such case (or no such frame).")}


@router.get(
    "/cases/{case_id}/frames",
    operation_id="listCaseFrames",
    summary="The particle frames of a finished case: their times and steps",
    responses={**NO_FRAME, **NO_RESULTS},
)
async def list_frames(case: CaseDep, settings: SettingsDep) -> Any:
    return await run_in_threadpool(results_view.frame_list, results_of(case, settings, "frames"))


@router.get(
    "/cases/{case_id}/frames/{k}",
    operation_id="getCaseFrame",
    summary="One particle frame (positions, radius, bond_count, fragment, the cone) for the 3D view",
    responses={**NO_FRAME, **NO_RESULTS},
)
async def get_frame(case_id: CaseId, k: int, store: StoreDep, settings: SettingsDep) -> Any:
    case = await run_in_threadpool(find_case, store, case_id)  # after k is validated (422 first)
    frame = await run_in_threadpool(results_view.frame, results_of(case, settings, "frames"), k)
    if frame is None:
        raise not_found(f"case {case.id} has no frame {k}", field="path.k")
    return frame
