"""A run's metric series for the benchmarks, read through engine.results (never h5py directly).

Times in s, heights in m above the waterline, forces in N (the ice's on the cone), as results.h5.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from engine.results import Results

WINDOW_METRICS = ("z_max", "z_min", "sum_abs_dz", "force_x")
"""The series bench_performance and bench_far_field_t61 compare over a window."""


def first_contact(results_h5: Path | str, never: float = 0.0) -> float:
    """When the ice first touched the cone, s (engine.loads.in_contact, as the run stored it);
    ``never`` where it did not."""
    t = Results(results_h5).first_contact_s
    return t if math.isfinite(t) else never


def window_means(
    results_h5: Path | str, t0: float, t1: float, names: Sequence[str] = WINDOW_METRICS
) -> dict[str, float]:
    """The mean of each of ``names`` over the metrics rows at ``t0 <= t <= t1``."""
    w = Results(results_h5).metrics().window(t0, t1)
    return {m: float(np.mean(w[m])) for m in names}


def last_metrics_time(folder: Path) -> float | None:
    """The last metrics row's time of a run folder's results.h5, s; None without one (or unreadable:
    a failed run's partial file may be)."""
    h5 = folder / "results.h5"
    if not h5.is_file():
        return None
    try:
        t = Results(h5).metrics().time
        return float(t[-1]) if len(t) else None
    except Exception:  # noqa: BLE001 - partial results of a failed run may be unreadable
        return None
