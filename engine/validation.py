"""Checks of a spec across its fields, before it runs: what each field's own limits cannot see.

Single fields are checked by the model (engine.spec); this module looks at their combinations: a
sheet of enough particles, a cone that fits, a time step the scene allows, where the run will end
(which needs the scene: engine.scene.build), and says each problem as an :class:`engine.spec.Issue`
with the field's path, the value and the limit.
"""

from __future__ import annotations

from engine.scene.build import run_end
from engine.spec import MIN_SHEET_PARTICLES, CaseSpec, Issue, derive


def validate(spec: CaseSpec) -> list[Issue]:
    """Checks across fields (single fields are checked by the model itself)."""
    issues: list[Issue] = []
    der = derive(spec)
    s, c = spec.sheet, spec.cone
    for field, extent in (("sheet.length_m", s.length_m), ("sheet.width_m", s.width_m)):
        if extent < MIN_SHEET_PARTICLES * der.diameter_m:
            issues.append(
                Issue(
                    field,
                    f"{extent:g} m is less than {MIN_SHEET_PARTICLES} particle diameters "
                    f"({MIN_SHEET_PARTICLES * der.diameter_m:.3g} m at d = {der.diameter_m:.3g} m)",
                    "error",
                )
            )
    if spec.particles.density_kg_m3 >= spec.water.density_kg_m3:
        # the sheet is placed at its floating height (also in a dry case, engine.scene.build)
        issues.append(
            Issue(
                "particles.density_kg_m3",
                f"{spec.particles.density_kg_m3:g} kg/m^3 must be below the water's "
                f"{spec.water.density_kg_m3:g} kg/m^3: the sheet must float",
                "error",
            )
        )
    side = (s.width_m - c.waterline_diameter_m) / 2
    if side < 2 * der.diameter_m:
        issues.append(
            Issue(
                "sheet.width_m",
                f"{s.width_m:g} m leaves {side:.3g} m of ice beside the {c.waterline_diameter_m:g} m cone; "
                f"need at least 2 particle diameters ({2 * der.diameter_m:.3g} m)",
                "error",
            )
        )
    elif side < 5.0:
        issues.append(
            Issue(
                "sheet.width_m",
                f"only {side:.3g} m of ice beside the cone: the side walls will matter",
                "warning",
            )
        )
    if s.jitter_m > 1e-4 * der.diameter_m:
        # two neighbours pushed together overlap by up to 2 jitter: their contact force must stay far
        # below the bonds' strength, or the perturbation itself breaks the sheet
        issues.append(
            Issue(
                "sheet.jitter_m",
                f"{s.jitter_m:g} m is more than 1e-4 of the particle diameter {der.diameter_m:.3g} m",
                "error",
            )
        )
    gap = spec.numerics.lattice_gap_d
    if gap > 0 and spec.bonds.enabled:
        # Two bonded neighbours first touch after closing the gap; by then the bond carries
        # k_n * gap * d of compressive stress, which must stay a small part of its strength.
        gap_stress = der.kn_pa_m * gap * der.diameter_m
        if gap_stress > 0.1 * spec.bonds.sigma_max_pa:
            issues.append(
                Issue(
                    "numerics.lattice_gap_d",
                    f"{gap:g} d: bonded neighbours would touch only at a bond stress of {gap_stress:.3g} Pa, "
                    f"more than 10 % of sigma_max ({spec.bonds.sigma_max_pa:.3g} Pa)",
                    "error",
                )
            )
    if c.upper_slope_deg is not None:
        if c.upper_slope_deg <= c.slope_deg:
            issues.append(
                Issue(
                    "cone.upper_slope_deg",
                    f"{c.upper_slope_deg} must be steeper than slope_deg {c.slope_deg}",
                    "error",
                )
            )
        if c.upper_start_m is None or not 0 <= c.upper_start_m < c.height_above_m:
            issues.append(
                Issue(
                    "cone.upper_start_m",
                    f"must lie in [0, {c.height_above_m}) m, got {c.upper_start_m}",
                    "error",
                )
            )
    travel = spec.motion.cone_speed_m_s * spec.numerics.duration_s
    if not any(i.severity == "error" for i in issues):
        # where the run ends comes from the scene (the cone's start)
        end = run_end(spec)
        if end.at_far_wall:
            issues.append(
                Issue(
                    "numerics.duration_s",
                    f"the cone would travel {travel:.3g} m: it reaches the far end of the {s.length_m:g} m "
                    f"sheet at t = {end.duration_s:.4g} s and the run will end there",
                    "warning",
                )
            )
    elif travel > s.length_m:
        issues.append(
            Issue(
                "numerics.duration_s",
                f"the cone travels {travel:.3g} m, more than the {s.length_m:g} m sheet",
                "warning",
            )
        )
    which = der.dt_governing
    if der.dt_s > der.dt_bounds_s[which]:
        issues.append(
            Issue(
                "numerics.dt_s",
                f"{der.dt_s:.3g} s is above the {which} critical step {der.dt_bounds_s[which]:.3g} s: "
                f"the run will likely go unstable and be stopped ('auto' gives {der.dt_auto_s:.3g} s)",
                "warning",
            )
        )
    else:
        for name, limit in der.dt_accuracy_s.items():
            if der.dt_s > limit * (1 + 1e-9):
                issues.append(
                    Issue(
                        "numerics.dt_s",
                        f"{der.dt_s:.3g} s is above the {name} accuracy limit {limit:.3g} s: stable, but "
                        "bonds break up to a step late and the rubble statistics depart from a fine "
                        f"step's ('auto' gives {der.dt_auto_s:.3g} s; docs/timestep.md)",
                        "warning",
                    )
                )
    if spec.numerics.output_interval_s < der.dt_s or spec.numerics.force_interval_s < der.dt_s:
        issues.append(
            Issue("numerics.output_interval_s", "output intervals must be at least one time step", "error")
        )
    return issues


# --- reading, overrides, canonical form ----------------------------------------------------------
