"""95 % intervals of ensemble means and of their ratios (Student's t), for the benchmarks' reports."""

from __future__ import annotations

import math

import numpy as np


def mean_ci(values: list[float]) -> tuple[float, float]:
    """Mean and the half-width of its 95 % interval (Student's t; NaN for one value)."""
    from scipy import stats

    x = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if x.size == 0:
        return math.nan, math.nan
    if x.size == 1:
        return float(x[0]), math.nan
    half = float(stats.t.ppf(0.975, x.size - 1) * x.std(ddof=1) / math.sqrt(x.size))
    return float(x.mean()), half


def ratio_ci(a: list[float], b: list[float]) -> tuple[float, float]:
    """The ratio of the means of ``a`` and ``b`` and the half-width of its 95 % interval (the two means'
    relative half-widths added in quadrature; NaN where either has one value)."""
    ma, ha = mean_ci(a)
    mb, hb = mean_ci(b)
    r = ma / mb if mb else math.nan
    return r, abs(r) * math.hypot(ha / ma, hb / mb) if ma and mb else math.nan
