"""A case's files: ``/artifacts`` (the top of its run folder) and ``/previews`` (the images the renderer
wrote to its ``previews/`` folder), each with ETag, Range and 304 (service/artifacts.py)."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request, Response

from service import artifacts, schemas
from service.deps import CaseDep, SettingsDep, case_folder
from service.problems import NOT_FOUND, ProblemError, declared, not_found
from service.views import PREFIX

router = APIRouter(prefix=PREFIX, tags=["artifacts"])

FILE_RESPONSES: dict[int | str, dict[str, Any]] = {
    206: {"description": "A byte range of the file"},
    304: {"description": "Not modified (If-None-Match)"},
    416: declared("The range is outside the file."),
}
PREVIEW_SUFFIXES = (".png", ".gif", ".jpg", ".jpeg", ".webp")


@router.get(
    "/cases/{case_id}/artifacts",
    operation_id="listArtifacts",
    response_model=schemas.ArtifactList,
    responses=NOT_FOUND,
    summary="The files of a case's run folder (results.h5, in.case, logs, cone.stl, ...)",
)
def list_artifacts(case: CaseDep, settings: SettingsDep) -> schemas.ArtifactList:
    items = [
        schemas.Artifact(
            name=p.name,
            size=p.stat().st_size,
            modified=artifacts.modified_of(p),
            etag=artifacts.etag_of(p),
            href=f"{PREFIX}/cases/{case.id}/artifacts/{p.name}",
            description=artifacts.describe(p.name),
        )
        for p in artifacts.listing(case_folder(settings, case.id))
    ]
    return schemas.ArtifactList(items=items)


@router.get(
    "/cases/{case_id}/artifacts/{name}",
    operation_id="getArtifact",
    responses={
        200: {"description": "The file", "content": {"application/octet-stream": {}}},
        **FILE_RESPONSES,
        **NOT_FOUND,
    },
    summary="One file of the run folder, with ETag, Range and 304; `log` is the newest log",
)
def get_artifact(case: CaseDep, name: str, request: Request, settings: SettingsDep) -> Response:
    try:
        path = artifacts.resolve(case_folder(settings, case.id), name)
    except artifacts.ArtifactError as exc:
        raise ProblemError(exc.status, "Not found", exc.detail, field="path.name") from None
    return artifacts.serve(request, path)


@router.get(
    "/cases/{case_id}/previews",
    operation_id="listCasePreviews",
    summary="The preview images of a case (its previews/ folder): name, size, modified, ETag, href",
    responses={404: declared("No such case.")},
)
def list_previews(case: CaseDep, settings: SettingsDep) -> Any:
    folder = case_folder(settings, case.id) / "previews"
    items = [
        {
            "name": p.name,
            "size": p.stat().st_size,
            "modified": artifacts.modified_of(p).isoformat(),
            "etag": artifacts.etag_of(p),
            "href": f"{PREFIX}/cases/{case.id}/previews/{p.name}",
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
        **FILE_RESPONSES,
        404: declared("No such case (or no such preview)."),
    },
)
def get_preview(case: CaseDep, name: str, request: Request, settings: SettingsDep) -> Response:
    folder = case_folder(settings, case.id) / "previews"
    if name in artifacts.ALIASES or not name.lower().endswith(PREVIEW_SUFFIXES):
        raise not_found(f"no preview {name!r}", field="path.name")
    try:
        path = artifacts.resolve(folder, name)
    except artifacts.ArtifactError as exc:
        raise ProblemError(exc.status, "Not found", exc.detail, field="path.name") from None
    return artifacts.serve(request, path)


# HEAD: the headers a GET would give (size, ETag, range), no body; one operation in the document
router.add_api_route(
    "/cases/{case_id}/artifacts/{name}", get_artifact, methods=["HEAD"], include_in_schema=False
)
router.add_api_route(
    "/cases/{case_id}/previews/{name}", get_preview, methods=["HEAD"], include_in_schema=False
)
