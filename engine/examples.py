"""Small example cases: quick to run (seconds of wall time), used by the tests and good for a first try.

``tiny_case()`` is a 14 m x 10 m one-layer bonded sheet (149 particles, 398 bonds) against a 4 m cone,
dt = 1e-4 s: about a second of wall time per simulated second on one rank.
"""

from __future__ import annotations

import copy
from typing import Any

TINY: dict[str, Any] = {
    "name": "tiny",
    "sheet": {"length_m": 14, "width_m": 10, "thickness_m": 1.0, "layers": 1, "gap_to_cone_m": 0.2},
    "cone": {
        "waterline_diameter_m": 4,
        "depth_below_m": 2,
        "height_above_m": 4,
        "upper_slope_deg": None,
        "upper_start_m": None,
    },
    "bonds": {"sigma_max_pa": 9.0e4},
    "numerics": {"dt_s": 1.0e-4, "duration_s": 1, "output_interval_s": 0.5, "force_interval_s": 0.01},
}


def tiny_case(duration_s: float = 1.0, **numerics: Any) -> dict[str, Any]:
    """The tiny case's spec (a dict for :func:`engine.spec.parse_spec`) with its numerics changed."""
    spec = copy.deepcopy(TINY)
    spec["numerics"].update(duration_s=duration_s, **numerics)
    return spec
