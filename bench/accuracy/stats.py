"""bench_accuracy's statistics: window means and peaks of a run's series, ensembles of seeds and their
errors against the reference ensemble."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from bench.accuracy.runs import (
    METRICS,
    WINDOW_KEYS,
    Record,
    Setting,
)

# --- statistics -------------------------------------------------------------------------------------


@dataclass
class Series:
    t: np.ndarray
    values: dict[str, np.ndarray]
    t_break_s: float
    broken_bonds: np.ndarray
    t_contact_s: float = math.nan
    """When the ice first touched the cone (engine.loads.in_contact), NaN if it never did."""


def read_series(path: str) -> Series:
    from engine.results import Results

    with Results(path) as r:
        m = r.metrics()
        t = np.asarray(m["time"], dtype=float)
        values = {
            "z_max": np.asarray(m["z_max"], dtype=float),
            "z_min": np.asarray(m["z_min"], dtype=float),
            "sum_abs_dz": np.asarray(m["sum_abs_dz"], dtype=float),
            "force_h": np.hypot(np.asarray(m["force_x"]), np.asarray(m["force_y"])),
        }
        broken = np.asarray(m["broken_bonds"], dtype=float)
        t_break = r.bonds().first_break_s
        tc = r.first_contact_s
        t_contact = tc if math.isfinite(tc) else math.nan
    return Series(t, values, t_break, broken, t_contact)


def windows_for(t_contact: float, t_end: float, width: float) -> list[tuple[float, float]]:
    n = int(math.floor((t_end - t_contact) / width + 1e-9))
    return [(t_contact + k * width, t_contact + (k + 1) * width) for k in range(n)]


def window_stats(s: Series, windows: list[tuple[float, float]]) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for m in METRICS:
        means, peaks = [], []
        for a, b in windows:
            sel = (s.t >= a - 1e-9) & (s.t < b - 1e-9)
            v = s.values[m][sel]
            if len(v) == 0:
                means.append(math.nan)
                peaks.append(math.nan)
                continue
            means.append(float(v.mean()))
            peaks.append(float(v.min() if m == "z_min" else v.max()))
        out[f"{m}_mean"], out[f"{m}_peak"] = np.array(means), np.array(peaks)
    return out


def metric_ranges(s: Series, t0: float, t1: float) -> dict[str, float]:
    sel = (s.t >= t0 - 1e-9) & (s.t < t1 - 1e-9)
    return {m: float(np.ptp(s.values[m][sel])) for m in METRICS}


def mean_se(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard error over the members (axis 0); SE is nan for one member."""
    mean = np.mean(x, axis=0)
    if x.shape[0] < 2:
        return mean, np.full_like(mean, math.nan, dtype=float)
    return mean, np.std(x, axis=0, ddof=1) / math.sqrt(x.shape[0])


@dataclass
class Comparison:
    """A setting's ensemble against the reference's, one statistic set (windows or the whole window)."""

    errors: dict[str, float] = field(default_factory=dict)  # largest over the windows
    floors: dict[str, float] = field(default_factory=dict)  # largest over the windows
    ratios: dict[str, float] = field(default_factory=dict)  # largest error / max(floor, target)
    window_errors: list[float] = field(default_factory=list)  # per window, largest over the statistics

    def worst_ratio(self) -> float:
        vals = [v for v in self.ratios.values() if math.isfinite(v)]
        return max(vals) if len(vals) == len(self.ratios) and vals else math.nan

    def within(self) -> bool:
        return bool(self.ratios) and all(math.isfinite(v) and v <= 1 + 1e-12 for v in self.ratios.values())

    def max_error(self) -> float:
        return max((v for v in self.errors.values() if math.isfinite(v)), default=math.nan)


@dataclass
class Ensemble:
    setting: Setting
    members: list[Record]
    status: str = "ok"  # ok when every member is
    dt_s: float = math.nan
    steps: int = 0
    wall_s: float = math.nan  # means over the members
    wall_se: float = math.nan
    cpu_s: float = math.nan
    cpu_se: float = math.nan
    t_break_mean: float = math.nan
    t_break_se: float = math.nan
    broken_end_mean: float = math.nan
    win_mean: dict[str, np.ndarray] = field(default_factory=dict)
    win_se: dict[str, np.ndarray] = field(default_factory=dict)
    whole_mean: dict[str, np.ndarray] = field(default_factory=dict)
    whole_se: dict[str, np.ndarray] = field(default_factory=dict)
    windows: Comparison = field(default_factory=Comparison)
    whole: Comparison = field(default_factory=Comparison)

    @property
    def label(self) -> str:
        return self.setting.label

    @property
    def kind(self) -> str:
        return self.setting.kind

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def time_s(self, primary: str) -> float:
        return float(getattr(self, primary))


def se_of(values: list[float]) -> float:
    return float(np.std(values, ddof=1) / math.sqrt(len(values))) if len(values) > 1 else math.nan


def build_ensemble(
    setting: Setting,
    members: list[Record],
    wins: list[tuple[float, float]],
    series: dict[tuple[str, int], Series],
) -> Ensemble:
    members = sorted(members, key=lambda r: r.seed)
    e = Ensemble(setting, members)
    e.dt_s, e.steps = members[0].dt_s, members[0].steps
    bad = [r for r in members if r.status != "ok" or not r.results]
    walls, cpus = [r.wall_s for r in members], [r.cpu_s for r in members]
    e.wall_s, e.wall_se = float(np.mean(walls)), se_of(walls)
    e.cpu_s, e.cpu_se = float(np.mean(cpus)), se_of(cpus)
    if bad:
        e.status = "unstable" if any(r.status == "unstable" for r in bad) else "failed"
        return e
    ss = [series[(r.label, r.seed)] for r in members]
    breaks = [s.t_break_s for s in ss]
    e.t_break_mean, e.t_break_se = float(np.mean(breaks)), se_of(breaks)
    e.broken_end_mean = float(np.mean([s.broken_bonds[-1] if len(s.broken_bonds) else math.nan for s in ss]))
    per = [window_stats(s, wins) for s in ss]
    whole = [window_stats(s, [(wins[0][0], wins[-1][1])]) for s in ss]
    for k in WINDOW_KEYS:
        e.win_mean[k], e.win_se[k] = mean_se(np.vstack([p[k] for p in per]))
        e.whole_mean[k], e.whole_se[k] = mean_se(np.vstack([p[k] for p in whole]))
    return e


def compare(
    mean: dict[str, np.ndarray],
    se: dict[str, np.ndarray],
    ref_mean: dict[str, np.ndarray],
    ref_se: dict[str, np.ndarray],
    ranges: dict[str, float],
    target: float,
) -> Comparison:
    """Window by window: error |mean - ref mean| / range, noise floor 2 sqrt(SE^2 + SE_ref^2) / range
    (0 where an SE is unknown, i.e. one member), ratio error / max(floor, target)."""
    c = Comparison()
    per_window = []
    for k in WINDOW_KEYS:
        rng = ranges[k.rsplit("_", 1)[0]]
        err = np.abs(mean[k] - ref_mean[k]) / rng
        floor = 2 * np.sqrt(se[k] ** 2 + ref_se[k] ** 2) / rng  # nan with one member
        ratio = err / np.maximum(np.nan_to_num(floor), target)
        finite = np.isfinite(err).all()
        c.errors[k] = float(err.max()) if finite else math.nan
        c.floors[k] = float(floor.max()) if np.isfinite(floor).all() else math.nan
        c.ratios[k] = float(ratio.max()) if finite else math.nan
        per_window.append(err)
    c.window_errors = [float(x) for x in np.max(np.vstack(per_window), axis=0)]
    return c


def compare_break(e: Ensemble, ref: Ensemble, scale: float, target: float, c: Comparison) -> None:
    err = abs(e.t_break_mean - ref.t_break_mean) / scale
    floor = 2 * math.sqrt(e.t_break_se**2 + ref.t_break_se**2) / scale  # nan with one member
    c.errors["t_break"], c.floors["t_break"] = err, floor
    c.ratios["t_break"] = err / max(float(np.nan_to_num(floor)), target) if math.isfinite(err) else math.nan
