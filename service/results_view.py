"""What the API reads from a finished case's results.h5: the metric series with units, the frames.

Frames are for the browser's 3D view: positions (flat x, y, z per particle, metres, z above the
waterline), radii, intact bonds per particle, fragment labels and the cone (axis position at the
waterline at that time and its geometry from the spec), rounded to float32 precision.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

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
    import h5py

    from engine.results import read_metrics

    series = {k: [float(x) for x in v] for k, v in read_metrics(path).items()}
    units: dict[str, str] = {}
    with h5py.File(path, "r") as h:
        for k, v in h["metrics"].items():
            if k in series and "units" in v.attrs:
                u = v.attrs["units"]
                units[k] = u.decode() if isinstance(u, bytes) else str(u)
    return series, units


def frame_list(path: Path) -> dict[str, Any]:
    import h5py

    with h5py.File(path, "r") as h:
        times = [float(t) for t in h["frames/time_s"][()]]
        steps = [int(s) for s in h["frames/step"][()]]
        n = int(h.attrs.get("particles", h["particles/id"].shape[0]))
    return {"count": len(times), "time_s": times, "step": steps, "particles": n}


def _cone_x(h: Any, t: float) -> float:
    ct = h["cone/time_s"][()]
    cx = h["cone/position_m"][:, 0]
    if len(ct) == 0:
        return 0.0
    return float(np.interp(t, ct, cx))


def frame(path: Path, k: int) -> dict[str, Any] | None:
    import h5py

    with h5py.File(path, "r") as h:
        nf = h["frames/time_s"].shape[0]
        if k < 0:
            k += nf
        if not 0 <= k < nf:
            return None
        t = float(h["frames/time_s"][k])
        pos = np.asarray(h["frames/position_m"][k], dtype=np.float32)
        radius = np.asarray(h["particles/radius_m"][()], dtype=np.float32)
        bond_count = np.asarray(h["frames/bond_count"][k], dtype=np.int64)
        fragment = np.asarray(h["frames/fragment"][k], dtype=np.int64)
        spec = json.loads(h.attrs["spec"])
        cone = {key: spec.get("cone", {}).get(key) for key in _CONE_KEYS}
        cone["position_m"] = [_cone_x(h, t), 0.0, 0.0]
    return {
        "index": k,
        "count": nf,
        "time_s": t,
        "particles": int(pos.shape[0]),
        "position_m": [round(float(v), 4) for v in pos.reshape(-1)],
        "radius_m": [round(float(v), 5) for v in radius],
        "bond_count": bond_count.tolist(),
        "fragment": fragment.tolist(),
        "fragments": int(len(np.unique(fragment))) if fragment.size else 0,
        "cone": cone,
    }
