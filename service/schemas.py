"""Request and response bodies of the REST API (pydantic); the case spec itself is engine.spec.CaseSpec."""

from __future__ import annotations

import datetime as dt
import re
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from engine.spec import PRESET_PATTERN as SPEC_PRESET_PATTERN
from jobs.status import Status  # a case's status as the API shows it; jobs.status is its home

# A case's or sweep's name: what engine.spec.CaseSpec.name allows (it reaches the deck's title).
NAME_PATTERN = r"^[A-Za-z0-9_.\- ]+$"
# Case and sweep ids are 16 hex digits (service.cases.new_id); path parameters are held to this shape.
ID_PATTERN = r"^[A-Za-z0-9_\-]{1,64}$"
PRESET_PATTERN = SPEC_PRESET_PATTERN.pattern  # engine.spec is its home
# An override in list form: a dotted path, '=', a value (read as YAML).
OVERRIDE_PATTERN = r"^ *[A-Za-z0-9_.]+ *=.*$"
OVERRIDE_PATH = r"[A-Za-z0-9_]+(\.[A-Za-z0-9_]+)*"


class FieldError(BaseModel):
    field: str = Field(description="Dotted path of the field, e.g. spec.sheet.length_m.")
    message: str


class Problem(BaseModel):
    """An error, as RFC 9457 problem details (media type application/problem+json)."""

    type: str = "about:blank"
    title: str
    status: int
    detail: str | None = None
    instance: str | None = None
    errors: list[FieldError] | None = Field(None, description="Each invalid field, for validation errors.")


class CaseRequest(BaseModel):
    """A case: a full ``spec``, or a ``preset`` name; ``overrides`` change either (dotted paths)."""

    model_config = ConfigDict(extra="forbid", strict=True)

    spec: dict[str, Any] | None = Field(
        None, description="A CaseSpec (GET /presets or rubble show for examples)."
    )
    preset: str | None = Field(None, description="A preset name, e.g. T61 (GET /presets).")
    overrides: dict[str, Any] | list[Annotated[str, Field(pattern=OVERRIDE_PATTERN)]] = Field(
        default_factory=dict,
        description="{'sheet.length_m': 20} or ['sheet.length_m=20']; applied after spec or preset.",
    )
    name: str | None = Field(
        None,
        max_length=80,
        pattern=r"^[A-Za-z0-9_.\- ]*$",
        description="The case's name (not part of its identity); empty: the spec's or preset's.",
    )
    force: bool = Field(False, description="Run again even when an identical case exists.")

    @field_validator("overrides")
    @classmethod
    def _overrides_parse(cls, v: dict[str, Any] | list[str]) -> dict[str, Any] | list[str]:
        """Each override has a dotted path (and, as ``PATH=VALUE``, a value that reads as YAML)."""
        if isinstance(v, dict):
            for path in v:
                if not re.fullmatch(OVERRIDE_PATH, path):
                    raise ValueError(f"{path!r} is not a dotted path such as sheet.length_m")
        if isinstance(v, list):
            from engine.spec import SpecError, read_yaml

            for i, item in enumerate(v):
                path, eq, raw = item.partition("=")
                if not eq or not path.strip():
                    raise ValueError(
                        f"overrides[{i}] {item!r}: an override is PATH=VALUE, e.g. sheet.length_m=2"
                    )
                try:
                    read_yaml(raw)
                except SpecError as exc:
                    first = exc.issues[0].message
                    raise ValueError(f"overrides[{i}] {item!r}: the value does not read ({first})") from None
        return v


class Estimate(BaseModel):
    particles: int
    bonds: int
    steps: int
    ranks: int
    dt_s: float
    particle_steps: float
    rate_particle_steps_per_s_per_rank: float
    wall_s: float = Field(description="Estimated wall time, s (particle-steps / (rate x ranks)).")
    time_limit_s: float = Field(description="The run is ended after this long.")


class Issue(BaseModel):
    field: str
    message: str
    severity: Literal["error", "warning"]


class ValidationReport(BaseModel):
    valid: bool
    errors: list[Issue]
    warnings: list[Issue]
    spec: dict[str, Any] | None = None
    derived: dict[str, Any] | None = None
    spec_hash: str | None = None
    estimate: Estimate | None = None


class Progress(BaseModel):
    fraction: float
    step: int
    total_steps: int
    sim_time_s: float
    wall_s: float | None
    eta_s: float | None


class Case(BaseModel):
    id: str
    name: str
    preset: str | None
    status: Status
    spec_hash: str
    created_at: dt.datetime
    started_at: dt.datetime | None
    finished_at: dt.datetime | None
    heartbeat_at: dt.datetime | None
    worker: str | None
    attempts: int
    cancel_requested: bool
    progress: Progress
    estimate: Estimate | None
    error: str | None = Field(description="Why it failed, one line.")
    note: str | None = Field(description="What happened on the way (a resume, a cancel).")
    final_metrics: dict[str, float] | None
    cached: bool = Field(False, description="True when a submission returned this existing case.")
    links: dict[str, str]
    spec: dict[str, Any] | None = None


class CaseList(BaseModel):
    items: list[Case]
    total: int
    limit: int
    offset: int
    links: dict[str, str]


class Artifact(BaseModel):
    name: str
    size: int
    modified: dt.datetime
    etag: str
    href: str
    description: str = Field("", description="What the file holds.")


class ArtifactList(BaseModel):
    items: list[Artifact]


class Metrics(BaseModel):
    case_id: str
    units: dict[str, str]
    series: dict[str, list[float]]


class Analysis(BaseModel):
    """Loads on the cone, pile geometry, slabs and formation events of a case (engine.results.read_analysis;
    SI units, docs/results.md). Missing values (NaN) are null."""

    case_id: str
    loads: dict[str, Any]
    pile: dict[str, Any]
    slabs: dict[str, Any]
    events: list[dict[str, Any]]


class SweepRequest(BaseModel):
    """A grid over a base case (every combination of ``grid``'s values), or the reference's test matrix."""

    model_config = ConfigDict(extra="forbid", strict=True)

    name: str = Field("sweep", min_length=1, max_length=80, pattern=NAME_PATTERN)
    base: CaseRequest | None = Field(None, description="The case every point starts from.")
    grid: dict[str, list[Any]] = Field(default_factory=dict, description="Dotted path -> values.")
    matrix: Literal["reference", "reference+sensitivity"] | None = Field(
        None,
        description="'reference': every case of Table 2 (T52-T71); '+sensitivity' adds T40 and T47. "
        "base.overrides apply to each (e.g. a shorter duration).",
    )
    force: bool = False

    @field_validator("grid")
    @classmethod
    def _grid_has_values(cls, v: dict[str, list[Any]]) -> dict[str, list[Any]]:
        """Each path of the grid has at least one value (an empty list would make a sweep of no cases)."""
        for path, values in v.items():
            if not values:
                raise ValueError(f"grid[{path!r}] has no values: give at least one")
        return v


class SweepPoint(BaseModel):
    index: int
    point: dict[str, Any]
    case_id: str
    status: Status
    fraction: float


class Sweep(BaseModel):
    id: str
    name: str
    created_at: dt.datetime
    total: int
    counts: dict[str, int]
    fraction: float = Field(description="Done fraction, weighted by each case's estimated wall time.")
    eta_s: float | None
    done: bool
    points: list[SweepPoint]
    links: dict[str, str]


class SweepSummary(BaseModel):
    """A sweep in a list: its size and its cases' counts by status, without the points."""

    id: str
    name: str
    created_at: dt.datetime
    total: int
    counts: dict[str, int]
    done: bool
    links: dict[str, str]


class SweepList(BaseModel):
    items: list[SweepSummary]
    total: int
    limit: int
    offset: int
    links: dict[str, str]


class Preset(BaseModel):
    name: str
    kind: Literal["reference", "field"] = Field(
        description="reference: a case of the reference's Table 2 (its protocol); field: a field case "
        "(Confederation Bridge cone, calibrated field strength; docs/loads.md)."
    )
    description: str
    spec: dict[str, Any]


class Health(BaseModel):
    status: Literal["ok", "degraded"]
    database: str
    broker: str
    workers: list[str]
    version: str
