"""What the API shows of a finished case's results.h5 (read with engine.results): metrics, frames.

Frames are for the browser's 3D view: positions (flat x, y, z per particle, metres, z above the
waterline), radii, intact bonds per particle, fragment labels and the cone (axis position at the
waterline at that time and its geometry from the spec), rounded to float32 precision.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from engine.results import Results, read_metrics_with_units

_CONE_KEYS = (
    "slope_deg",
    "upper_slope_deg",
    "upper_start_m",
    "waterline_diameter_m",
    "depth_below_m",
    "height_above_m",
    "facets",
    "meets",
)


def metrics_with_units(path: Path) -> tuple[dict[str, list[float]], dict[str, str]]:
    """The /metrics series of results.h5 ({name: values}) and their units ({name: unit})."""
    return read_metrics_with_units(path)


def frame_list(path: Path) -> dict[str, Any]:
    """The frames' times (s) and steps, and the particle count."""
    with Results(path) as r:
        times, steps, n = r.frame_times(), r.frame_steps(), r.info.particles
    return {
        "count": len(times),
        "time_s": [float(t) for t in times],
        "step": [int(s) for s in steps],
        "particles": n,
    }


def frame(path: Path, k: int) -> dict[str, Any] | None:
    """Frame ``k`` for the 3D view (negative: from the end), or None when there is no such frame."""
    with Results(path) as r:
        try:
            fr = r.frame(k)
        except IndexError:
            return None
        nf = r.frame_count
        pos = np.asarray(fr.position_m, dtype=np.float32)
        radius = np.asarray(r.particles().radius_m, dtype=np.float32)
        bond_count = np.asarray(fr.bond_count, dtype=np.int64)
        fragment = np.asarray(fr.fragment, dtype=np.int64)
        cone = {key: r.spec.get("cone", {}).get(key) for key in _CONE_KEYS}
        cone["position_m"] = [r.cone().axis_x_at(fr.time_s), 0.0, 0.0]
    return {
        "index": fr.index,
        "count": nf,
        "time_s": fr.time_s,
        "particles": int(pos.shape[0]),
        "position_m": [round(float(v), 4) for v in pos.reshape(-1)],
        "radius_m": [round(float(v), 5) for v in radius],
        "bond_count": bond_count.tolist(),
        "fragment": fragment.tolist(),
        "fragments": int(len(np.unique(fragment))) if fragment.size else 0,
        "cone": cone,
    }
