"""Particle frames of a finished case for the browser's 3D view (read from results.h5 with h5py).

``GET /api/v1/cases/{id}/frames`` lists the frame times; ``GET /api/v1/cases/{id}/frames/{k}`` returns
one frame: positions (flat x, y, z per particle, metres, z above the waterline), radii, intact bonds per
particle, fragment labels and the cone (axis position at the waterline at that time and its geometry
from the spec). JSON, with positions rounded to float32 precision; ``k`` may be negative (-1: the last).

``GET /api/v1/cases/{id}/previews`` lists the images the renderer wrote to the case's ``previews/``
folder (PNG, GIF) and ``GET /api/v1/cases/{id}/previews/{name}`` serves one (ETag, Range, 304 as for
artifacts); the artifacts endpoints only serve the top of the case folder.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from fastapi import APIRouter, Request
from fastapi import Path as PathParam
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import JSONResponse

from service import artifacts, schemas
from service.db import Case

router = APIRouter(prefix="/api/v1")

_CONE_KEYS = (
    "slope_deg",
    "upper_slope_deg",
    "upper_start_m",
    "waterline_diameter_m",
    "depth_below_m",
    "height_above_m",
    "facets",
    "meets",
)


PROBLEM_TYPE = "application/problem+json"
CaseId = Annotated[str, PathParam(pattern=schemas.ID_PATTERN, description="A case id (16 hex digits).")]


def _declared(description: str) -> dict[str, Any]:
    return {
        "description": description,
        "content": {PROBLEM_TYPE: {"schema": {"$ref": "#/components/schemas/Problem"}}},
    }


NO_CASE: dict[int | str, dict[str, Any]] = {404: _declared("No such case (or no such frame or preview).")}
NO_RESULTS: dict[int | str, dict[str, Any]] = {409: _declared("The case has not succeeded (yet).")}


def _problem(
    request: Request, status: int, title: str, detail: str, field: str = "path.case_id"
) -> JSONResponse:
    body: dict[str, Any] = {"type": "about:blank", "title": title, "status": status, "detail": detail}
    body["instance"] = request.url.path
    body["errors"] = [{"field": field, "message": detail}]
    return JSONResponse(body, status_code=status, media_type=PROBLEM_TYPE)


def _case(request: Request, case_id: str) -> Case | None:
    with request.app.state.db.session() as s:
        c: Case | None = s.get(Case, case_id)
    return c


def _results(request: Request, case_id: str) -> Path | JSONResponse:
    c = _case(request, case_id)
    if c is None:
        return _problem(request, 404, "Not found", f"no case {case_id!r}")
    path = Path(request.app.state.settings.cases_dir) / case_id / "results.h5"
    if c.status != "succeeded" or not path.is_file():
        return _problem(
            request, 409, "No results yet", f"case {case_id} is {c.status}; frames come when it succeeds"
        )
    return path


def _list(path: Path) -> dict[str, Any]:
    import h5py

    with h5py.File(path, "r") as h:
        times = [float(t) for t in h["frames/time_s"][()]]
        steps = [int(s) for s in h["frames/step"][()]]
        n = int(h.attrs.get("particles", h["particles/id"].shape[0]))
    return {"count": len(times), "time_s": times, "step": steps, "particles": n}


def _cone_x(h: Any, t: float) -> float:
    ct = h["cone/time_s"][()]
    cx = h["cone/position_m"][:, 0]
    if len(ct) == 0:
        return 0.0
    return float(np.interp(t, ct, cx))


def _frame(path: Path, k: int) -> dict[str, Any] | None:
    import h5py

    with h5py.File(path, "r") as h:
        nf = h["frames/time_s"].shape[0]
        if k < 0:
            k += nf
        if not 0 <= k < nf:
            return None
        t = float(h["frames/time_s"][k])
        pos = np.asarray(h["frames/position_m"][k], dtype=np.float32)
        radius = np.asarray(h["particles/radius_m"][()], dtype=np.float32)
        bond_count = np.asarray(h["frames/bond_count"][k], dtype=np.int64)
        fragment = np.asarray(h["frames/fragment"][k], dtype=np.int64)
        spec = json.loads(h.attrs["spec"])
        cone = {key: spec.get("cone", {}).get(key) for key in _CONE_KEYS}
        cone["position_m"] = [_cone_x(h, t), 0.0, 0.0]
    return {
        "index": k,
        "count": nf,
        "time_s": t,
        "particles": int(pos.shape[0]),
        "position_m": [round(float(v), 4) for v in pos.reshape(-1)],
        "radius_m": [round(float(v), 5) for v in radius],
        "bond_count": bond_count.tolist(),
        "fragment": fragment.tolist(),
        "fragments": int(len(np.unique(fragment))) if fragment.size else 0,
        "cone": cone,
    }


@router.get(
    "/cases/{case_id}/frames",
    operation_id="listCaseFrames",
    summary="The particle frames of a finished case: their times and steps",
    responses={**NO_CASE, **NO_RESULTS},
)
async def list_frames(case_id: CaseId, request: Request) -> Any:
    path = await run_in_threadpool(_results, request, case_id)
    if isinstance(path, JSONResponse):
        return path
    return await run_in_threadpool(_list, path)


@router.get(
    "/cases/{case_id}/frames/{k}",
    operation_id="getCaseFrame",
    summary="One particle frame (positions, radius, bond_count, fragment, the cone) for the 3D view",
    responses={**NO_CASE, **NO_RESULTS},
)
async def get_frame(case_id: CaseId, k: int, request: Request) -> Any:
    path = await run_in_threadpool(_results, request, case_id)
    if isinstance(path, JSONResponse):
        return path
    frame = await run_in_threadpool(_frame, path, k)
    if frame is None:
        return _problem(request, 404, "Not found", f"case {case_id} has no frame {k}", "path.k")
    return frame


PREVIEW_SUFFIXES = (".png", ".gif", ".jpg", ".jpeg", ".webp")


@router.get(
    "/cases/{case_id}/previews",
    operation_id="listCasePreviews",
    summary="The preview images of a case (its previews/ folder): name, size, modified, ETag, href",
    responses=NO_CASE,
)
def list_previews(case_id: CaseId, request: Request) -> Any:
    if _case(request, case_id) is None:
        return _problem(request, 404, "Not found", f"no case {case_id!r}")
    folder = Path(request.app.state.settings.cases_dir) / case_id / "previews"
    items = [
        {
            "name": p.name,
            "size": p.stat().st_size,
            "modified": artifacts.modified_of(p).isoformat(),
            "etag": artifacts.etag_of(p),
            "href": f"/api/v1/cases/{case_id}/previews/{p.name}",
        }
        for p in artifacts.listing(folder)
        if p.suffix.lower() in PREVIEW_SUFFIXES
    ]
    return {"items": items}


@router.get(
    "/cases/{case_id}/previews/{name}",
    operation_id="getCasePreview",
    summary="One preview image of a case (ETag, Range, 304)",
    responses={
        200: {"description": "The image", "content": {"image/png": {}, "image/gif": {}}},
        206: {"description": "A byte range of the image"},
        304: {"description": "Not modified (If-None-Match)"},
        416: _declared("The range is outside the file."),
        **NO_CASE,
    },
)
def get_preview(case_id: CaseId, name: str, request: Request) -> Any:
    if _case(request, case_id) is None:
        return _problem(request, 404, "Not found", f"no case {case_id!r}")
    folder = Path(request.app.state.settings.cases_dir) / case_id / "previews"
    if name in artifacts.ALIASES or not name.lower().endswith(PREVIEW_SUFFIXES):
        return _problem(request, 404, "Not found", f"no preview {name!r}", "path.name")
    try:
        path = artifacts.resolve(folder, name)
    except artifacts.ArtifactError as exc:
        return _problem(request, exc.status, "Not found", exc.detail, "path.name")
    return artifacts.serve(request, path)


# HEAD: the headers a GET would give, no body (as for artifacts)
router.add_api_route(
    "/cases/{case_id}/previews/{name}", get_preview, methods=["HEAD"], include_in_schema=False
)
