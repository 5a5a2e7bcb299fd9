"""``/presets``: the reference's cases and the examples, with their specs; ``/spec-schema``: the spec's
JSON Schema (each field's type, limits, unit-suffixed name, description and fixed choices), which the
viewer's form is built from."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from engine import presets
from engine.spec import json_schema
from service import schemas
from service.views import PREFIX

router = APIRouter(prefix=PREFIX, tags=["presets"])


@router.get(
    "/presets", operation_id="listPresets", response_model=list[schemas.Preset], summary="The presets"
)
def list_presets() -> list[schemas.Preset]:
    return [
        schemas.Preset(
            name=n,
            kind=presets.kind(n),
            description=presets.describe(n),
            spec=presets.preset(n).model_dump(mode="json"),
        )
        for n in presets.preset_names()
    ]


@router.get(
    "/spec-schema",
    operation_id="getSpecSchema",
    summary="The case spec's JSON Schema: fields, types, limits, descriptions, fixed choices",
)
def spec_schema() -> dict[str, Any]:
    return json_schema()
