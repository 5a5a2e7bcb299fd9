"""From a request to a spec that may run: overrides, the estimate, the service's limits, validation.

The estimate is engine.cost's at the service's throughput (``Settings.bonded_rate`` / ``unbonded_rate``
particle-steps per second per rank).
"""

from __future__ import annotations

import dataclasses
import threading
from typing import Any

from engine import cost as engine_cost
from engine import presets
from engine.spec import (
    CaseSpec,
    Issue,
    SpecError,
    apply_overrides,
    derive,
    parse_spec,
    set_field,
    spec_hash,
)
from engine.validation import validate
from jobs.settings import Settings
from service import schemas


def _set_paths(data: dict[str, Any], overrides: dict[str, Any]) -> list[Issue]:
    issues = []
    for path, value in overrides.items():
        if path == "preset":  # the label would change and the physics not: the grid/request says it
            issues.append(
                Issue(
                    path,
                    "the preset is not an override: name it as the request's 'preset' "
                    "(or as a sweep grid over 'preset', or use matrix)",
                    "error",
                )
            )
            continue
        problem = set_field(data, path, value)
        if problem is not None:
            issues.append(problem)
    return issues


def resolve_spec(req: schemas.CaseRequest, extra: dict[str, Any] | None = None) -> CaseSpec:
    """The spec a request describes; raises SpecError listing every problem with its field path."""
    if (req.spec is None) == (req.preset is None):
        raise SpecError([Issue("(root)", "give exactly one of 'spec' and 'preset'", "error")])
    if req.preset is not None:
        try:
            spec = presets.preset(req.preset)
        except KeyError as exc:
            raise SpecError([Issue("preset", str(exc.args[0]), "error")]) from None
    else:
        assert req.spec is not None
        spec = parse_spec(req.spec)
    data = spec.model_dump(mode="json")
    overrides = dict(req.overrides) if isinstance(req.overrides, dict) else {}
    overrides.update(extra or {})
    issues = _set_paths(data, overrides)
    if req.name:
        data["name"] = req.name
    if issues:
        raise SpecError(issues)
    spec = parse_spec(data)
    if isinstance(req.overrides, list) and req.overrides:
        spec = apply_overrides(spec, list(req.overrides))
    return spec


def estimate(spec: CaseSpec, settings: Settings, valid: bool = True) -> schemas.Estimate:
    """The case's cost at the service's rates (engine.cost.estimate) and the run's time limit."""
    cost = engine_cost.estimate(spec, valid, settings.bonded_rate, settings.unbonded_rate)
    limit = min(settings.max_run_wall_s, max(settings.min_run_wall_s, settings.budget_factor * cost.wall_s))
    return schemas.Estimate(**dataclasses.asdict(cost), time_limit_s=limit)


def cost_issues(spec: CaseSpec, est: schemas.Estimate) -> list[Issue]:
    """The warnings of engine.cost (a long run, a fixed step far below auto) at the service's rate."""
    env = "RUBBLE_BONDED_RATE" if spec.bonds.enabled else "RUBBLE_UNBONDED_RATE"
    rate = f"{est.rate_particle_steps_per_s_per_rank:.2g} particle-steps/s per rank ({env})"
    return engine_cost.cost_issues(spec, est, rate)


def limit_issues(spec: CaseSpec, est: schemas.Estimate, settings: Settings) -> list[Issue]:
    out = []
    if est.particles > settings.max_particles:
        out.append(
            Issue(
                "sheet.length_m",
                f"{est.particles} particles exceed the limit of {settings.max_particles}",
                "error",
            )
        )
    if est.ranks > settings.max_ranks:
        out.append(
            Issue("numerics.ranks", f"{est.ranks} ranks exceed the limit of {settings.max_ranks}", "error")
        )
    if est.wall_s > settings.max_run_wall_s:
        out.append(
            Issue(
                "numerics.duration_s",
                f"estimated {est.wall_s:.0f} s of wall time exceeds the limit of "
                f"{settings.max_run_wall_s:.0f} s (RUBBLE_MAX_RUN_WALL_S)",
                "error",
            )
        )
    out += _more_limits(spec, est, settings)
    return out


def _more_limits(spec: CaseSpec, est: schemas.Estimate, settings: Settings) -> list[Issue]:
    """Bonds, steps, simulated time, frames and the spec's strings (service.security)."""
    from service.security import spec_string_issues

    n = spec.numerics
    frames = int(n.duration_s / n.output_interval_s + 1e-9) + 1
    checks = [
        ("sheet.length_m", est.bonds, settings.max_bonds, "bonds", "RUBBLE_MAX_BONDS"),
        ("numerics.duration_s", est.steps, settings.max_steps, "time steps", "RUBBLE_MAX_STEPS"),
        ("numerics.duration_s", n.duration_s, settings.max_duration_s, "s of simulated time",
         "RUBBLE_MAX_DURATION_S"),
        ("numerics.output_interval_s", frames, settings.max_frames, "particle frames", "RUBBLE_MAX_FRAMES"),
    ]  # fmt: skip
    out = [
        Issue(field, f"{value:g} {what} exceed the limit of {limit:g} ({env})", "error")
        for field, value, limit, what, env in checks
        if value > limit
    ]
    return out + spec_string_issues(spec)


def _issue(i: Issue) -> schemas.Issue:
    return schemas.Issue(field=i.field, message=i.message, severity=i.severity)


# The checks and the estimate are CPU work under the GIL, and some of it is cached on first use (the
# contact damping number for a restitution: an ODE solve, engine.physics). Without this lock a burst of
# requests on a fresh API all computed it at once, each as slowly as all together (docs/reliability.md);
# one at a time costs nothing more (the GIL allows one at a time anyway).
_SPEC_WORK = threading.Lock()


def validation_report(req: schemas.CaseRequest, settings: Settings) -> schemas.ValidationReport:
    try:
        spec = resolve_spec(req)
    except SpecError as exc:
        return schemas.ValidationReport(valid=False, errors=[_issue(i) for i in exc.issues], warnings=[])
    with _SPEC_WORK:
        issues = validate(spec)
        est = estimate(spec, settings, valid=not any(i.severity == "error" for i in issues))
    issues += limit_issues(spec, est, settings) + cost_issues(spec, est)
    errors = [_issue(i) for i in issues if i.severity == "error"]
    return schemas.ValidationReport(
        valid=not errors,
        errors=errors,
        warnings=[_issue(i) for i in issues if i.severity == "warning"],
        spec=spec.model_dump(mode="json"),
        derived=derive(spec).as_dict(),
        spec_hash=spec_hash(spec),
        estimate=est,
    )


def checked(spec: CaseSpec, settings: Settings) -> schemas.Estimate:
    """The estimate of a spec that may run; raises SpecError with its errors otherwise."""
    with _SPEC_WORK:
        issues = [i for i in validate(spec) if i.severity == "error"]
        est = estimate(spec, settings, valid=not issues)
    issues += limit_issues(spec, est, settings)
    if issues:
        raise SpecError(issues)
    return est
