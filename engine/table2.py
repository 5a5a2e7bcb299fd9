"""The reference's Table 2 (its test matrix, row by row) and its protocol (dt, the break test).

Its own module, below engine.spec and engine.presets: the spec checks a preset's name against it and
the presets build their specs from it.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Row:
    length_m: float
    width_m: float
    thickness_m: float
    layers: int
    sigma_max_pa: float | None  # None: no bonding
    slope_deg: float
    duration_s: float
    note: str = ""


# Reference Table 2, column by column.
TABLE_2: dict[str, Row] = {
    "T52": Row(100, 50, 1.0, 1, None, 52, 100),
    "T53": Row(100, 50, 1.0, 1, None, 30, 100),
    "T54": Row(50, 40, 1.0, 3, None, 52, 50),
    "T55": Row(50, 40, 1.0, 3, None, 30, 50),
    "T56": Row(100, 50, 0.5, 1, None, 52, 100),
    "T57": Row(100, 50, 0.5, 1, None, 30, 100),
    "T61": Row(100, 50, 1.0, 1, 9e4, 52, 100),
    "T62": Row(100, 50, 1.0, 1, 9e4, 30, 100),
    "T63": Row(50, 40, 1.0, 3, 1e5, 52, 50),
    "T64": Row(50, 40, 1.0, 3, 1e5, 30, 50),
    "T65": Row(100, 50, 0.5, 1, 9e4, 52, 100),
    "T66": Row(100, 50, 0.5, 1, 9e4, 30, 100),
    "T70": Row(100, 50, 1.0, 1, 6e4, 30, 100),
    "T71": Row(100, 50, 0.5, 1, 6e4, 30, 100),
    # Sensitivity cases of the text (Figures 9 and 10).
    "T40": Row(100, 50, 1.0, 1, 8e4, 52, 100, "T61 with sigma_max = 8e4 Pa ('weak' ice, Fig. 9)"),
    "T47": Row(100, 50, 1.0, 1, 1e5, 52, 100, "T61 with sigma_max = 1e5 Pa ('springy' ice, Fig. 10)"),
}

REFERENCE_DT_S = 1e-5
REFERENCE_BREAK_TEST = "step"
"""The reference's protocol: dt = 1e-5 s and a bond's break test on each step's state (new specs take
'auto' and 'midstep'; docs/timestep.md, "Accuracy")."""
