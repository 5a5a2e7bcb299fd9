"""``/presets``: the reference's cases and the examples, with their specs."""

from __future__ import annotations

from fastapi import APIRouter

from engine import presets
from service import schemas
from service.views import PREFIX

router = APIRouter(prefix=PREFIX, tags=["presets"])


@router.get(
    "/presets", operation_id="listPresets", response_model=list[schemas.Preset], summary="The presets"
)
def list_presets() -> list[schemas.Preset]:
    return [
        schemas.Preset(
            name=n, description=presets.describe(n), spec=presets.preset(n).model_dump(mode="json")
        )
        for n in presets.preset_names()
    ]
