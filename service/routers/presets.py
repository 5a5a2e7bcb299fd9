"""``/presets``: the reference's cases and the examples, with their specs; ``/spec-schema``: the spec's
JSON Schema (each field's type, limits, unit-suffixed name, description and fixed choices), which the
viewer's form is built from; ``/final-metrics``: how a person reads each key of a case's
final_metrics, which the viewer's tables are headed with (open: the viewer reads it as it loads,
before a token is typed)."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from engine import presets
from engine.results import FINAL_METRIC_LABELS
from engine.spec import json_schema
from service import schemas
from service.views import PREFIX

router = APIRouter(prefix=PREFIX, tags=["presets"])
open_router = APIRouter(prefix=PREFIX, tags=["presets"])
"""Routes open when reads need a token: vocabulary the viewer needs before a token is typed."""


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


@open_router.get(
    "/final-metrics",
    operation_id="listFinalMetrics",
    response_model=dict[str, str],
    summary="Each key of a case's final_metrics and its label with the unit, e.g. z_max_m: z_max (m)",
)
def final_metric_labels() -> dict[str, str]:
    return dict(FINAL_METRIC_LABELS)
