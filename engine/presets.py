"""The presets: the reference's test matrix (Table 2) and the sensitivity cases of its text, and the
field cases (engine.field_cases: CB-... names), as case specs.

Every reference preset keeps the reference's protocol: dt = 1e-5 s and the simulated time of Table 2.
Values the table leaves implicit follow Table 1 (the spec's defaults). Interpretations where the
reference is open:

- "~1 m" three-layer sheets: h = 1 m, so d = h / (1 + 2 sqrt(2/3)) = 0.3798 m (Table 2 prints 0.38).
- 52 deg cones: the Confederation Bridge profile, 78 deg above 4 m over the waterline (the knee height is
  not given; 4 m is our assumption), 11 m above and 4 m below the waterline, 14 m across at the waterline.
- 30 deg cones: a single 30 deg slope from 4 m below the waterline; with a 14 m waterline diameter the
  faces meet 4.04 m above the waterline, below the 7.48 m Table 1 gives, so the cone ends there (a
  small flat top); see engine/scene/cone.py.
- Table 2 prints k_n as 2.63e4 and 2e4 N/m^3 for the 0.38 m and 0.5 m sheets where E/d gives 2.63e9 and
  2e9: the formula wins (the spec leaves k_n unset, so it is E/d).
- T40 and T47 (Figures 9 and 10) are T61 with sigma_max = tau_max = 8e4 and 1e5 Pa.
"""

from __future__ import annotations

from typing import Any

from engine.field_cases import FIELD_CASES, SHEET_WIDTH_M
from engine.spec import CaseSpec, parse_spec
from engine.table2 import REFERENCE_BREAK_TEST, REFERENCE_DT_S, TABLE_2


def _cone(slope_deg: float) -> dict[str, Any]:
    if slope_deg == 52:
        return {"slope_deg": 52.0, "upper_slope_deg": 78.0, "upper_start_m": 4.0, "height_above_m": 11.0}
    return {
        "slope_deg": float(slope_deg),
        "upper_slope_deg": None,
        "upper_start_m": None,
        "height_above_m": 7.48,
    }


def reference_names() -> list[str]:
    """The reference's cases (Table 2 and the sensitivity cases), in Table 2's order."""
    return list(TABLE_2)


def field_names() -> list[str]:
    """The field cases (engine.field_cases), thinnest, weakest and slowest first."""
    return list(FIELD_CASES)


def preset_names() -> list[str]:
    """Every preset: the reference's cases, then the field cases."""
    return reference_names() + field_names()


def kind(name: str) -> str:
    """``"reference"`` or ``"field"``."""
    return "field" if name.upper() in FIELD_CASES else "reference"


def preset(name: str) -> CaseSpec:
    """The spec of a preset, e.g. ``preset("T61")`` or ``preset("CB100-F05-V05")``."""
    key = name.upper()
    if key in FIELD_CASES:
        return _field(key)
    if key not in TABLE_2:
        raise KeyError(f"unknown preset {name!r}; known: {', '.join(preset_names())}")
    row = TABLE_2[key]
    data: dict[str, Any] = {
        "name": key,
        "preset": key,
        "sheet": {
            "length_m": row.length_m,
            "width_m": row.width_m,
            "thickness_m": row.thickness_m,
            "layers": row.layers,
        },
        "bonds": {"enabled": row.sigma_max_pa is not None, "sigma_max_pa": row.sigma_max_pa or 9e4},
        "cone": _cone(row.slope_deg),
        "numerics": {
            "dt_s": REFERENCE_DT_S,
            "duration_s": row.duration_s,
            "break_test": REFERENCE_BREAK_TEST,
        },
    }
    return parse_spec(data)


def _field(key: str) -> CaseSpec:
    """A field case's spec: the default numerics (auto dt, midstep), and its flexural strength for the
    analytic loads."""
    c = FIELD_CASES[key]
    data: dict[str, Any] = {
        "name": key,
        "preset": key,
        "sheet": {
            "length_m": c.sheet_length_m,
            "width_m": SHEET_WIDTH_M,
            "thickness_m": c.thickness_m,
            "layers": c.layers,
        },
        "bonds": {"enabled": True, "sigma_max_pa": c.sigma_max_pa},
        "cone": _cone(c.slope_deg),
        "motion": {"cone_speed_m_s": c.cone_speed_m_s},
        "numerics": {"duration_s": c.duration_s},
        "analysis": {"flexural_strength_pa": c.flexural_strength_pa},
    }
    return parse_spec(data)


def note(name: str) -> str:
    """What sets a case apart: a sensitivity case's note, a field case's calibration ("" for the cases
    of Table 2)."""
    key = name.upper()
    if key in FIELD_CASES:
        c = FIELD_CASES[key]
        return (
            f"field: sigma_f = {c.flexural_strength_pa / 1e6:g} MPa, {c.cone_speed_m_s:g} m/s, "
            f"{c.cone_text} cone, {c.travel_m:g} m of travel"
        )
    return TABLE_2[key].note


def describe(name: str) -> str:
    """One line on the case: its sheet, bonds, cone and simulated time (and its note, if any)."""
    key = name.upper()
    if key in FIELD_CASES:
        return FIELD_CASES[key].describe()
    row = TABLE_2[key]
    layers = f"{row.layers} layer" + ("s" if row.layers > 1 else "")
    bonds = f"bonded, sigma_max = {row.sigma_max_pa:.3g} Pa" if row.sigma_max_pa else "unbonded"
    cone = "52/78 deg (Confederation Bridge)" if row.slope_deg == 52 else f"{row.slope_deg:g} deg"
    text = (
        f"{key}: {row.length_m:g} x {row.width_m:g} m sheet, h = {row.thickness_m:g} m in {layers}, "
        f"{bonds}; {cone} cone at 0.5 m/s; {row.duration_s:g} s"
    )
    return f"{text}. {row.note}" if row.note else text
