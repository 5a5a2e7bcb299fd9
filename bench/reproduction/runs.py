"""bench_reproduction's run folders (one Member each, read through engine.results) and the quantities taken
from them: window means and maxima, values at a time, ensemble means."""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from engine import metrics
from engine import results as rs
from engine.results import Results
from engine.spec import derive

# --- runs ------------------------------------------------------------------------------------------


@dataclass
class Member:
    """One run folder, read from its results.h5 (or why it could not be)."""

    preset: str
    folder: Path
    status: str  # "ok", "partial", "no results", "missing"
    note: str = ""
    spec: dict[str, Any] = field(default_factory=dict)
    summary: dict[str, Any] = field(default_factory=dict)
    m: dict[str, NDArray[np.float64]] = field(default_factory=dict)  # /metrics series
    f: dict[str, NDArray[np.float64]] = field(default_factory=dict)  # per-frame series
    z_f: float = float("nan")
    dt_s: float = float("nan")
    n: int = 0
    d: float = float("nan")
    first_contact_s: float = float("nan")
    mean_fx_n: float = float("nan")
    peak_fx_n: float = float("nan")
    user_cpu_s: float = float("nan")  # from RUNS/NAME.log when /usr/bin/time wrote one

    @property
    def usable(self) -> bool:
        return self.status in ("ok", "partial") and len(self.m.get("time", [])) > 1

    @property
    def t_end(self) -> float:
        return float(self.m["time"][-1]) if self.usable else 0.0

    def height(self) -> NDArray[np.float64]:
        return self.m["z_max"] - self.z_f

    def depth(self) -> NDArray[np.float64]:
        return self.z_f - self.m["z_min"]

    def fragment_sizes_at(self, t: float) -> tuple[float, NDArray[np.int64]]:
        """Fragment sizes (particles, largest first) at the last frame at or before ``t``, and its time."""
        times = self.f["time"]
        k = int(np.searchsorted(times, t + 1e-9, side="right")) - 1
        k = max(k, 0)
        labels = Results(self.folder / "results.h5").frame(k).fragment
        return float(times[k]), metrics.fragment_sizes(labels)


def _json(path: Path) -> dict[str, Any]:
    try:
        return dict(json.loads(path.read_text()))
    except (OSError, ValueError):
        return {}


def load_member(presetname: str, folder: Path, allow_mismatch: bool) -> Member:
    mem = Member(presetname, folder, "missing")
    if not folder.is_dir():
        mem.note = "no run folder"
        return mem
    mem.spec = _json(folder / "spec.json")
    mem.summary = _json(folder / "summary.json")
    mem.user_cpu_s = _user_cpu(folder.parent / f"{folder.name}.log")
    named = str(mem.spec.get("preset") or mem.spec.get("name") or "?")
    if named.upper() != presetname and not allow_mismatch:
        mem.status = "missing"
        mem.note = f"spec.json names preset {named}, not {presetname}"
        return mem
    if named.upper() != presetname:
        mem.note = f"spec.json names {named} (used as {presetname} with --allow-mismatch)"
    path = folder / "results.h5"
    if not path.is_file():
        mem.status = "no results"
        mem.note = _progress_note(folder, mem.spec)
        return mem
    try:
        with Results(path) as r:
            mem.m = r.metrics().values
            info = r.info
            mem.z_f, mem.dt_s, mem.n = info.z_max_0_m, info.dt_s, info.particles
            mem.d = r.particles().diameter_m
            mem.f = {k: np.asarray(v, dtype=np.float64) for k, v in r.frame_metrics().values.items()}
            slabs = r.slabs()
            if slabs:
                for k in ("count", "largest_size"):
                    mem.f["slab_" + k] = np.asarray(slabs[k], dtype=np.float64)
                dist = np.asarray(slabs["size_distribution"], dtype=np.float64)
                off = mem.n - mem.f["largest_fragment"]  # particles broken off the parent sheet
                with np.errstate(invalid="ignore", divide="ignore"):
                    mem.f["single_share"] = np.where(off > 0, dist[:, 0] / off, np.nan)
            loads = r.loads()
            if loads is not None:
                mem.mean_fx_n = loads.horizontal.get("mean_n", math.nan)
                mem.peak_fx_n = loads.horizontal.get("peak_n", math.nan)
            # stored in /loads, or by the same rule for a file without it; NaN where it never touched
            t0 = r.first_contact_s
            mem.first_contact_s = t0 if math.isfinite(t0) else math.nan
    except (OSError, KeyError, ValueError) as exc:
        mem.status = "no results"
        mem.note = f"results.h5 unreadable ({exc})"
        return mem
    if not mem.summary:
        mem.status = "partial"
        mem.note = "no summary.json (a run that stopped; results.h5 holds what was written)"
    elif mem.summary.get("stopped"):
        mem.status = "partial"
        mem.note = "stopped before its end"
    else:
        mem.status = "ok"
    return mem


def _user_cpu(log: Path) -> float:
    """User CPU seconds from a ``/usr/bin/time -f "%e s wall %U user ..."`` line, if the log has one."""
    try:
        found = re.findall(r"([\d.]+) s wall ([\d.]+) user", log.read_text(errors="replace"))
    except OSError:
        return float("nan")
    return float(found[-1][1]) if found else float("nan")


def _progress_note(folder: Path, spec: dict[str, Any]) -> str:
    """How far a run without results.h5 has got, from its metrics files (running, or stopped)."""
    table = rs.metrics_table(folder)  # the engine's reader of metrics.K.txt
    if not len(table) or not spec:
        return "no results.h5 and no metrics yet"
    try:
        from engine.spec import parse_spec

        dt = derive(parse_spec(spec)).dt_s
    except Exception:  # noqa: BLE001 - only a progress note
        return "no results.h5 yet (running or stopped)"
    t = float(table[-1, 0]) * dt
    asked = spec["numerics"]["duration_s"]
    return f"no results.h5 yet (running or stopped): metrics reach t = {t:.1f} s of {asked:g} s"


def load_runs(root: Path, mapping: dict[str, list[str]], allow_mismatch: bool) -> dict[str, list[Member]]:
    out: dict[str, list[Member]] = {}
    for name, folders in mapping.items():
        members = [load_member(name, root / f, allow_mismatch) for f in folders]
        if not any(m.usable for m in members) and root.is_dir():
            found = []
            for sub in sorted(p for p in root.iterdir() if p.is_dir() and p.name not in folders):
                spec = _json(sub / "spec.json")
                if str(spec.get("preset", "")).upper() == name and (sub / "results.h5").is_file():
                    found.append(load_member(name, sub, allow_mismatch))
            if any(m.usable for m in found):
                members = found
        out[name] = members
    return out


def usable(runs: dict[str, list[Member]], name: str) -> list[Member]:
    return [m for m in runs.get(name, []) if m.usable]


# --- quantities ------------------------------------------------------------------------------------


def window_mean(mem: Member, series: NDArray[np.float64], a: float, b: float) -> float:
    t = mem.m["time"]
    sel = (t >= a) & (t <= b)
    return float(np.mean(series[sel])) if sel.any() else float("nan")


def wmean(fn: Callable[[Member], NDArray[np.float64]], a: float, b: float) -> Callable[[Member], float]:
    """A member's mean of ``fn(member)`` over [a, b]."""
    return lambda m: window_mean(m, fn(m), a, b)


def window_max(mem: Member, series: NDArray[np.float64], a: float, b: float) -> float:
    t = mem.m["time"]
    sel = (t >= a) & (t <= b)
    return float(np.max(series[sel])) if sel.any() else float("nan")


def frame_mean(mem: Member, key: str, a: float, b: float) -> float:
    t = mem.f["time"]
    sel = (t >= a) & (t <= b)
    v = mem.f.get(key)
    if v is None or not sel.any():
        return float("nan")
    return float(np.nanmean(v[sel])) if np.isfinite(v[sel]).any() else float("nan")


def at_time(mem: Member, key: str, t: float) -> float:
    """A /metrics series at the last sample at or before ``t``."""
    k = int(np.searchsorted(mem.m["time"], t + 1e-9, side="right")) - 1
    return float(mem.m[key][max(k, 0)])


def frame_at(mem: Member, key: str, t: float) -> float:
    k = int(np.searchsorted(mem.f["time"], t + 1e-9, side="right")) - 1
    return float(mem.f[key][max(k, 0)])


def ens(members: Sequence[Member], fn: Callable[[Member], float]) -> tuple[float, list[float]]:
    """Mean over the members of ``fn`` and the member values."""
    vals = [fn(m) for m in members]
    good = [v for v in vals if math.isfinite(v)]
    return (float(np.mean(good)) if good else float("nan")), vals


def fmt(v: float, digits: int = 3) -> str:
    if v is None or not math.isfinite(v):
        return "n/a"
    return f"{v:.{digits}g}"


def pct(v: float) -> str:
    return f"{100 * v:.0f} %" if math.isfinite(v) else "n/a"


def fmt_ens(mean: float, vals: list[float], unit: str = "", digits: int = 3) -> str:
    u = f" {unit}" if unit else ""
    if len(vals) > 1:
        lo, hi = min(vals), max(vals)
        return f"{fmt(mean, digits)}{u} (mean of {len(vals)}: {fmt(lo, digits)}–{fmt(hi, digits)})"
    return f"{fmt(mean, digits)}{u}"


def ratio(a: float, b: float, floor: float = 1e-6) -> float:
    if not (math.isfinite(a) and math.isfinite(b)) or abs(b) < floor:
        return float("nan")
    return a / b


def slab_volume(m: Member, sizes: NDArray[np.int64]) -> NDArray[np.float64]:
    return np.asarray(sizes, dtype=np.float64) * math.pi * m.d**3 / 6.0


@dataclass
class Check:
    key: str
    title: str
    quote: str
    computed: str  # what the figure is, in words
    figure: str  # our figure(s)
    verdict: str  # holds / partly / does not hold / not run / no verdict
    why: str = ""  # reasons, provisos
    runs: list[str] = field(default_factory=list)


@dataclass
class Ctx:
    runs: dict[str, list[Member]]
    steady_from: float
    early_s: float


def common_t(groups: Sequence[Sequence[Member]]) -> float:
    return min(min(m.t_end for m in g) for g in groups)


DEFAULT_RUNS: dict[str, list[str]] = {
    "T52": ["T52"],
    "T53": ["T53"],
    "T54": ["T54"],
    "T56": ["T56"],
    "T61": ["T61_auto_y2"],
    "T62": ["T62"],
    "T63": ["T63"],
    "T65": ["T65"],
    "T40": ["T40"],
    "T47": ["T47"],
}
"""Preset -> run folder names under --runs (several: an ensemble)."""

REFERENCE_WALL = {
    "T61": "T61 (5729 particles, 100 s) took 77171 s on one processor",
    "T63": "T63 (48048 particles, 50 s) took 868487 s on two processors",
}
IMAGES = Path("images/reproduction")
COLOURS = {
    "T52": "tab:blue",
    "T53": "tab:cyan",
    "T54": "tab:blue",
    "T56": "tab:gray",
    "T61": "tab:red",
    "T62": "tab:brown",
    "T63": "tab:red",
    "T65": "tab:orange",
    "T40": "tab:purple",
    "T47": "tab:green",
}
