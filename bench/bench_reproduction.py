#!/usr/bin/env python3
"""The reproduction report: the reference's comparisons, checked against finished runs.

Reads the run folders under ``--runs`` (each written by ``rubble run PRESET --out RUNS/NAME``: results.h5,
summary.json, spec.json) and writes ``docs/reproduction.md`` plus figures under
``docs/images/reproduction/`` (into ``--out``). It runs no simulation.

Which folder is which preset: ``DEFAULT_RUNS`` below, changed with ``--run PRESET=NAME[,NAME...]``
(several names: an ensemble, e.g. perturbed copies with ``sheet.jitter_m`` and ``sheet.seed``). A preset
whose named folders do not exist takes every folder under ``--runs`` whose spec.json names that preset
and that holds a results.h5. A folder's spec.json must name the preset it is used for (``--allow-mismatch``
to use it anyway, for development).

Definitions (stated in the report too), after the reference's metrics, on particle centres, heights
relative to the waterline as in results.h5 (engine.metrics):

* floating level z_f = z_max(0), the highest centre of the floating sheet at t = 0 (the reference's
  z_mx^0, also the origin of its Σ|Δz|); results.h5 attribute ``z_max_0_m``;
* height H(t) = z_max(t) - z_f, depth D(t) = z_f - z_min(t);
* T of a comparison: the shortest simulated time among its runs (the last /metrics time);
* steady state: t in [T/2, T] (``--steady-from`` fraction); "early": from first contact (results.h5
  ``/loads`` ``first_contact_s``) for ``--early-s`` (10 s, 5 m of cone travel);
* ensembles: each quantity is the mean over the members; ratios are ratios of those means. The ratio is
  also given on the two halves of the steady-state window, as a sign of how settled a single run is.

Usage::

    .venv/bin/python bench/bench_reproduction.py --runs RUNS --out docs [--run T61=T61_auto_y2]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import re
import shlex
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from bench.lib.provenance import cpu_model  # noqa: E402
from engine import metrics  # noqa: E402
from engine import results as rs  # noqa: E402
from engine.presets import REFERENCE_DT_S, TABLE_2, preset  # noqa: E402
from engine.results import Results  # noqa: E402
from engine.spec import apply_overrides, derive  # noqa: E402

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


# --- checks ----------------------------------------------------------------------------------------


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


def missing_text(runs: dict[str, list[Member]], names: Sequence[str]) -> str:
    parts = []
    for n in names:
        if not usable(runs, n):
            ms = runs.get(n, [])
            note = "; ".join(f"{m.folder.name}: {m.note or m.status}" for m in ms) or "no folder mapped"
            parts.append(f"{n} not run ({note})")
    return "; ".join(parts)


def proviso(ctx: Ctx, names: Sequence[str], t: float) -> str:
    ref = min(TABLE_2[n].duration_s for n in names)
    out = []
    if t < 0.5 * ref:
        out.append(
            f"provisional: the comparison covers T = {t:.1f} s of the reference's {ref:g} s, so its "
            f"'steady state' window is t = {ctx.steady_from * t:.1f}–{t:.1f} s"
        )
    single = [n for n in names if len(usable(ctx.runs, n)) == 1]
    if single:
        out.append(
            "single runs (" + ", ".join(single) + "); perturbed repeats of a shortened T61 differ by "
            "5–46 % on 2 s window statistics (docs/benchmarks/accuracy.md)"
        )
    return "; ".join(out)


def range_verdict(r: float, lo: float, hi: float) -> str:
    if not math.isfinite(r):
        return "undetermined"
    if lo <= r <= hi:
        return "holds"
    if r > 1.0:
        return "partly"
    return "does not hold"


def _halves(ctx: Ctx, t: float) -> list[tuple[float, float]]:
    a = ctx.steady_from * t
    mid = 0.5 * (a + t)
    return [(a, mid), (mid, t)]


def check_ratio(
    ctx: Ctx,
    key: str,
    title: str,
    quote: str,
    unbonded: str,
    bonded: str,
    what: str,
    lo: float,
    hi: float,
    early: bool = False,
) -> Check:
    names = [unbonded, bonded]
    early_note = ""

    def series(m: Member) -> NDArray[np.float64]:
        return m.height() if what == "height" else m.depth()

    if early:
        computed = (
            f"largest {'H = z_max − z_f' if what == 'height' else 'D = z_f − z_min'} from first contact to "
            f"first contact + {ctx.early_s:g} s, {bonded} / {unbonded}; holds for a ratio in "
            f"[{lo:g}, {'∞' if math.isinf(hi) else f'{hi:g}'}]"
        )
    else:
        computed = (
            f"mean {'H = z_max − z_f' if what == 'height' else 'D = z_f − z_min'} over the steady state "
            f"(t ≥ {ctx.steady_from:g} T), {bonded} / {unbonded}; holds for a ratio in [{lo:g}, {hi:g}], "
            "partly when the bonded value is the larger but outside that range"
        )
    miss = missing_text(ctx.runs, names)
    if miss:
        return Check(key, title, quote, computed, "–", "not run", miss, names)
    ub, bo = usable(ctx.runs, unbonded), usable(ctx.runs, bonded)
    t = common_t([ub, bo])
    if early:

        def val(m: Member) -> float:
            t0 = m.first_contact_s if math.isfinite(m.first_contact_s) else 0.0
            return window_max(m, series(m), t0, min(t0 + ctx.early_s, t))

        u, uv = ens(ub, val)
        b, bv = ens(bo, val)
        r = ratio(b, u)
        cut = [m.preset for m in (*ub, *bo) if m.first_contact_s + ctx.early_s > t]
        if cut:
            early_note = f"the early window ends at T = {t:.1f} s for {', '.join(sorted(set(cut)))}"
        fig = (
            f"{bonded}: {fmt_ens(b, bv, 'm')}, {unbonded}: {fmt_ens(u, uv, 'm')}; ratio **{fmt(r)}** "
            f"(T = {t:.1f} s)"
        )
    else:
        a = ctx.steady_from * t
        u, uv = ens(ub, lambda m: window_mean(m, series(m), a, t))
        b, bv = ens(bo, lambda m: window_mean(m, series(m), a, t))
        r = ratio(b, u)
        halves = []
        for x, y in _halves(ctx, t):
            hu, _ = ens(ub, wmean(series, x, y))
            hb, _ = ens(bo, wmean(series, x, y))
            halves.append(fmt(ratio(hb, hu)))
        fig = (
            f"{bonded}: {fmt_ens(b, bv, 'm')}, {unbonded}: {fmt_ens(u, uv, 'm')}; ratio **{fmt(r)}** "
            f"(halves of the window: {halves[0]}, {halves[1]}; T = {t:.1f} s)"
        )
        if what == "height":  # the same ratio with heights from the waterline instead (not the verdict)
            wu, _ = ens(ub, wmean(lambda m: m.m["z_max"], a, t))
            wb, _ = ens(bo, wmean(lambda m: m.m["z_max"], a, t))
            fig += f"; from the waterline instead of z_f: {fmt(wb)} / {fmt(wu)} m = {fmt(ratio(wb, wu))}"
    verdict = range_verdict(r, lo, hi)
    if not math.isfinite(r):
        why = f"the {unbonded} value is ~0, so the ratio is not defined"
    else:
        why = ""
    pv = proviso(ctx, names, t)
    return Check(
        key, title, quote, computed, fig, verdict, "; ".join(x for x in (why, early_note, pv) if x), names
    )


def check_direction(ctx: Ctx, unbonded: str, bonded: str) -> Check:
    names = [unbonded, bonded]
    quote = (
        "In the case of an ice sheet composed of a single layer of particles (w = 1), bonding had a "
        "significant impact on rubbling by making the rubble pile more extreme in height/depth."
    )
    computed = (
        f"steady-state means of H, D and Σ|Δz| (t ≥ {ctx.steady_from:g} T): holds when {bonded} exceeds "
        f"{unbonded} in all three, partly in one or two"
    )
    key = f"extreme_{bonded}"
    title = f"Bonding makes the pile more extreme ({unbonded} vs {bonded})"
    miss = missing_text(ctx.runs, names)
    if miss:
        return Check(key, title, quote, computed, "–", "not run", miss, names)
    ub, bo = usable(ctx.runs, unbonded), usable(ctx.runs, bonded)
    t = common_t([ub, bo])
    a = ctx.steady_from * t
    rows, wins = [], 0
    for label, fn in (
        ("H", lambda m: m.height()),
        ("D", lambda m: m.depth()),
        ("Σ|Δz|", lambda m: m.m["sum_abs_dz"]),
    ):
        u, _ = ens(ub, wmean(fn, a, t))
        b, _ = ens(bo, wmean(fn, a, t))
        wins += int(b > u)
        rows.append(f"{label} {fmt(b)} vs {fmt(u)} m")
    verdict = "holds" if wins == 3 else ("partly" if wins else "does not hold")
    fig = f"{bonded} vs {unbonded}: " + ", ".join(rows) + f" (T = {t:.1f} s)"
    return Check(key, title, quote, computed, fig, verdict, proviso(ctx, names, t), names)


def check_three_layer(ctx: Ctx) -> list[Check]:
    ub_name, bo_name = "T54", "T63"
    names = [ub_name, bo_name]
    q_zmin = (
        "In the case of a 3-layer sheet (w = 3), bonding caused the maximum height of the rubble pile to "
        "be 4 to 5 times higher, yet the minimum height (depth) was raised slightly (Figure 6)"
    )
    q_sum = "the values for Σ(|Δz|) were nearly identical in the bonded and unbonded case (Figure 7)"
    out = [
        check_ratio(
            ctx,
            "w3_zmax",
            "3-layer sheet: z_max 4 to 5 times higher with bonds (T54 vs T63)",
            q_zmin,
            ub_name,
            bo_name,
            "height",
            4.0,
            5.0,
        )
    ]
    c_min = (
        f"mean z_min over the steady state, {bo_name} − {ub_name}; holds when the bonded z_min is higher by "
        "less than a quarter of the unbonded depth D ('slightly'), partly when it is higher by more"
    )
    c_sum = (
        f"mean Σ|Δz| over the steady state, {bo_name} / {ub_name}; holds within ±10 % ('nearly "
        "identical'), partly within ±25 %"
    )
    miss = missing_text(ctx.runs, names)
    if miss:
        out.append(
            Check(
                "w3_zmin", "3-layer sheet: z_min raised slightly", q_zmin, c_min, "–", "not run", miss, names
            )
        )
        out.append(
            Check(
                "w3_sum", "3-layer sheet: Σ|Δz| nearly identical", q_sum, c_sum, "–", "not run", miss, names
            )
        )
        return out
    ub, bo = usable(ctx.runs, ub_name), usable(ctx.runs, bo_name)
    t = common_t([ub, bo])
    a = ctx.steady_from * t
    zu, _ = ens(ub, lambda m: window_mean(m, m.m["z_min"], a, t))
    zb, _ = ens(bo, lambda m: window_mean(m, m.m["z_min"], a, t))
    du, _ = ens(ub, lambda m: window_mean(m, m.depth(), a, t))
    raise_m = zb - zu
    if not math.isfinite(raise_m):
        v = "undetermined"
    elif raise_m <= 0:
        v = "does not hold"
    elif raise_m <= 0.25 * du:
        v = "holds"
    else:
        v = "partly"
    pv = proviso(ctx, names, t)
    out.append(
        Check(
            "w3_zmin",
            "3-layer sheet: z_min raised slightly",
            q_zmin,
            c_min,
            f"z_min {bo_name} {fmt(zb)} m, {ub_name} {fmt(zu)} m: raised by **{fmt(raise_m)} m** "
            f"(unbonded depth D {fmt(du)} m; T = {t:.1f} s)",
            v,
            pv,
            names,
        )
    )
    su, _ = ens(ub, lambda m: window_mean(m, m.m["sum_abs_dz"], a, t))
    sb, _ = ens(bo, lambda m: window_mean(m, m.m["sum_abs_dz"], a, t))
    r = ratio(sb, su)
    v = (
        "undetermined"
        if not math.isfinite(r)
        else ("holds" if abs(r - 1) <= 0.10 else ("partly" if abs(r - 1) <= 0.25 else "does not hold"))
    )
    out.append(
        Check(
            "w3_sum",
            "3-layer sheet: Σ|Δz| nearly identical",
            q_sum,
            c_sum,
            f"Σ|Δz| {bo_name} {fmt(sb)} m, {ub_name} {fmt(su)} m: ratio **{fmt(r)}** (T = {t:.1f} s)",
            v,
            pv,
            names,
        )
    )
    return out


def slab_volume(m: Member, sizes: NDArray[np.int64]) -> NDArray[np.float64]:
    return np.asarray(sizes, dtype=np.float64) * math.pi * m.d**3 / 6.0


def check_thickness(ctx: Ctx) -> Check:
    thick, thin = "T61", "T65"
    names = [thick, thin]
    quote = (
        "The ice in the thicker sheet broke into larger slabs which rode higher and were forced deeper, "
        "whereas the thinner sheet mostly broke into individual particles. (Conclusions: thicker ice leads "
        "to a rubble pile of greater height and depth.)"
    )
    computed = (
        f"means over the steady state (t ≥ {ctx.steady_from:g} T; particle frames for the first and last) "
        "of: the volume of the largest broken-off slab (engine.pile: fragments of ≥ 3 particles other than "
        "the parent sheet; particles × πd³/6), H, D, and the share of the broken-off particles that are "
        "single particles. Holds when all four go the reference's way (larger slab, higher, deeper, share > "
        "50 %), partly when some do"
    )
    title = "Thickness: 1 m (T61) vs 0.5 m (T65)"
    miss = missing_text(ctx.runs, names)
    if miss:
        return Check("thickness", title, quote, computed, "–", "not run", miss, names)
    a_runs, b_runs = usable(ctx.runs, thick), usable(ctx.runs, thin)
    t = common_t([a_runs, b_runs])
    a = ctx.steady_from * t
    vol_a, _ = ens(a_runs, lambda m: frame_mean(m, "slab_largest_size", a, t) * math.pi * m.d**3 / 6)
    vol_b, _ = ens(b_runs, lambda m: frame_mean(m, "slab_largest_size", a, t) * math.pi * m.d**3 / 6)
    h_a, _ = ens(a_runs, lambda m: window_mean(m, m.height(), a, t))
    h_b, _ = ens(b_runs, lambda m: window_mean(m, m.height(), a, t))
    d_a, _ = ens(a_runs, lambda m: window_mean(m, m.depth(), a, t))
    d_b, _ = ens(b_runs, lambda m: window_mean(m, m.depth(), a, t))
    s_a, _ = ens(a_runs, lambda m: frame_mean(m, "single_share", a, t))
    s_b, _ = ens(b_runs, lambda m: frame_mean(m, "single_share", a, t))
    tests = [vol_a > vol_b, h_a > h_b, d_a > d_b, s_b > 0.5]
    verdict = "holds" if all(tests) else ("partly" if any(tests) else "does not hold")
    fig = (
        f"largest slab {fmt(vol_a)} m³ ({thick}) vs {fmt(vol_b)} m³ ({thin}); H {fmt(h_a)} vs {fmt(h_b)} m; "
        f"D {fmt(d_a)} vs {fmt(d_b)} m; single particles among broken-off ones {pct(s_a)} vs "
        f"**{pct(s_b)}** (T = {t:.1f} s)"
    )
    return Check("thickness", title, quote, computed, fig, verdict, proviso(ctx, names, t), names)


def check_sigma(ctx: Ctx) -> Check:
    names = ["T40", "T61", "T47"]
    quote = (
        "Early simulations determined that σ_max and τ_max did not have a wide range with respect to "
        "effectively demonstrating flexural failure of the ice sheet. This sensitivity is illustrated in "
        "Figure 8 (flexural failure is realistic), Figure 9 (the ice is “weak”), and Figure 10 (the ice "
        "holds together, but is “springy”)."
    )
    computed = (
        "at T: bonds broken and fragments (connected pieces, loose particles included), and the parent "
        "sheet's share of the particles; holds when bonds broken and fragments both fall T40 (8e4 Pa) > "
        "T61 (9e4) > T47 (1e5) and T47 keeps the largest parent sheet, partly when some of these "
        "orderings hold"
    )
    title = "σ_max sensitivity: T40 / T61 / T47"
    miss = missing_text(ctx.runs, names)
    if miss:
        return Check("sigma", title, quote, computed, "–", "not run", miss, names)
    groups = [usable(ctx.runs, n) for n in names]
    t = common_t(groups)
    bb = [ens(g, lambda m: at_time(m, "broken_bonds", t))[0] for g in groups]
    fr = [ens(g, lambda m: frame_at(m, "fragments", t))[0] for g in groups]
    par = [ens(g, lambda m: frame_at(m, "largest_fragment", t) / m.n)[0] for g in groups]
    tests = [bb[0] > bb[1] > bb[2], fr[0] > fr[1] > fr[2], par[2] > max(par[0], par[1])]
    verdict = "holds" if all(tests) else ("partly" if any(tests) else "does not hold")
    fig = (
        "; ".join(
            f"{n}: {fmt(b, 4)} bonds broken, {fmt(f, 4)} fragments, parent sheet {fmt(100 * p, 3)} %"
            for n, b, f, p in zip(names, bb, fr, par)
        )
        + f" (T = {t:.1f} s)"
    )
    return Check("sigma", title, quote, computed, fig, verdict, proviso(ctx, names, t), names)


def check_slope(ctx: Ctx, steep: str, shallow: str) -> Check:
    names = [steep, shallow]
    quote = (
        "The cone angles used for the study were 52° and 30°. […] the 30° cone has been useful in the 3D "
        "context to understand the impact of an extreme design. (Abstract: past 2D work indicates that ice "
        "thickness and structure slope angle are dominant parameters.)"
    )
    computed = (
        f"steady-state means (t ≥ {ctx.steady_from:g} T) of H, D and Σ|Δz|, and the mean horizontal cone "
        "force from first contact (results.h5 /loads); the reference gives no figure for the slope, so no "
        "verdict"
    )
    title = f"Slope: 52° ({steep}) vs 30° ({shallow})"
    miss = missing_text(ctx.runs, names)
    if miss:
        return Check(f"slope_{steep}", title, quote, computed, "–", "not run", miss, names)
    g = [usable(ctx.runs, n) for n in names]
    t = common_t(g)
    a = ctx.steady_from * t
    parts = []
    for label, fn, unit in (
        ("H", lambda m: window_mean(m, m.height(), a, t), "m"),
        ("D", lambda m: window_mean(m, m.depth(), a, t), "m"),
        ("Σ|Δz|", lambda m: window_mean(m, m.m["sum_abs_dz"], a, t), "m"),
        ("mean F_x", lambda m: m.mean_fx_n / 1e3, "kN"),
    ):
        v = [ens(x, fn)[0] for x in g]
        parts.append(f"{label} {fmt(v[0])} vs {fmt(v[1])} {unit}")
    fig = f"{steep} vs {shallow}: " + ", ".join(parts) + f" (T = {t:.1f} s)"
    return Check(f"slope_{steep}", title, quote, computed, fig, "no verdict", proviso(ctx, names, t), names)


Q_STEADY = (
    "Notably, once a “steady-state” rubble pile developed, the height of the highest particle was 4 to 6 "
    "times higher in simulations using bonded particles."
)
Q_THICK = (
    "In the case of thicker ice, the earliest parts of the ice-cone interaction saw maximum heights greater "
    "than 10 times higher with bonded particles, and the lowest particles were about 1.5 to 2 times deeper "
    "in the “steady-state”."
)


def all_checks(ctx: Ctx) -> list[Check]:
    return [
        check_direction(ctx, "T52", "T61"),
        check_direction(ctx, "T56", "T65"),
        check_ratio(
            ctx,
            "steady_T61",
            "Steady-state z_max 4–6× with bonds, 1 m (T52 vs T61)",
            Q_STEADY,
            "T52",
            "T61",
            "height",
            4.0,
            6.0,
        ),
        check_ratio(
            ctx,
            "steady_T65",
            "Steady-state z_max 4–6× with bonds, 0.5 m (T56 vs T65)",
            Q_STEADY,
            "T56",
            "T65",
            "height",
            4.0,
            6.0,
        ),
        check_ratio(
            ctx,
            "early_T61",
            "Thicker ice, early: z_max > 10× with bonds (T52 vs T61)",
            Q_THICK,
            "T52",
            "T61",
            "height",
            10.0,
            math.inf,
            early=True,
        ),
        check_ratio(
            ctx,
            "deep_T61",
            "Thicker ice, steady state: z_min 1.5–2× deeper with bonds (T52 vs T61)",
            Q_THICK,
            "T52",
            "T61",
            "depth",
            1.5,
            2.0,
        ),
        *check_three_layer(ctx),
        check_thickness(ctx),
        check_sigma(ctx),
        check_slope(ctx, "T52", "T53"),
        check_slope(ctx, "T61", "T62"),
    ]


# --- figures ---------------------------------------------------------------------------------------


def _plot_members(
    ax: Any,
    runs: dict[str, list[Member]],
    name: str,
    fn: Callable[[Member], Any],
    style: str = "-",
    label_extra: str = "",
    x: str = "m",
) -> bool:
    ms = usable(runs, name)
    for i, m in enumerate(ms):
        t = m.m["time"] if x == "m" else m.f["time"]
        lab = (
            f"{name}{label_extra}" + (f" #{i + 1}" if len(ms) > 1 else "") if i == 0 or len(ms) > 1 else None
        )
        ax.plot(
            t, fn(m), style, color=COLOURS.get(name), lw=1.0, alpha=0.9 if len(ms) == 1 else 0.6, label=lab
        )
    return bool(ms)


def _finish(fig: Any, path: Path) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fig_zmax_zmin(runs: dict[str, list[Member]], names: Sequence[str], title: str, path: Path) -> bool:
    if not any(usable(runs, n) for n in names):
        return False
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for n in names:
        _plot_members(ax, runs, n, lambda m: m.m["z_max"], "-", " z_max")
        _plot_members(ax, runs, n, lambda m: m.m["z_min"], "--", " z_min")
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel("time t, s")
    ax.set_ylabel("particle centre height above waterline, m")
    ax.set_title(title)
    ax.legend(fontsize=8, ncol=2)
    ax.grid(alpha=0.3)
    _finish(fig, path)
    return True


def fig_sum(runs: dict[str, list[Member]], names: Sequence[str], title: str, path: Path) -> bool:
    if not any(usable(runs, n) for n in names):
        return False
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for n in names:
        _plot_members(ax, runs, n, lambda m: m.m["sum_abs_dz"])
    ax.set_xlabel("time t, s")
    ax.set_ylabel("Σ|z_p − z_max(0)|, m")
    ax.set_title(title)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    _finish(fig, path)
    return True


def fig_slope(runs: dict[str, list[Member]], path: Path) -> bool:
    pairs = [("T52", "T53"), ("T61", "T62")]
    if not any(usable(runs, n) for p in pairs for n in p):
        return False
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), sharey=True)
    for ax, (a, b) in zip(axes, pairs):
        for n in (a, b):
            _plot_members(ax, runs, n, lambda m: m.m["z_max"], "-", " z_max")
            _plot_members(ax, runs, n, lambda m: m.m["z_min"], "--", " z_min")
        ax.axhline(0, color="k", lw=0.5)
        ax.set_xlabel("time t, s")
        ax.set_title(f"{a} (52°) vs {b} (30°), {'unbonded' if a == 'T52' else 'bonded'}")
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
        else:
            ax.text(0.5, 0.5, "not run", transform=ax.transAxes, ha="center")
    axes[0].set_ylabel("particle centre height above waterline, m")
    _finish(fig, path)
    return True


def fig_sigma(runs: dict[str, list[Member]], path: Path) -> bool:
    names = ["T40", "T61", "T47"]
    if not any(usable(runs, n) for n in names):
        return False
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    lab = {"T40": " (8e4 Pa)", "T61": " (9e4 Pa)", "T47": " (1e5 Pa)"}
    for n in names:
        _plot_members(axes[0], runs, n, lambda m: m.m["z_max"], "-", lab[n])
        _plot_members(axes[1], runs, n, lambda m: m.m["broken_bonds"], "-", lab[n])
        _plot_members(axes[2], runs, n, lambda m: m.f["fragments"], "-", lab[n] + " fragments", x="f")
        _plot_members(
            axes[2],
            runs,
            n,
            lambda m: m.f.get("slab_largest_size", m.f["time"] * np.nan),
            ":",
            lab[n] + " largest slab",
            x="f",
        )
    axes[0].set_ylabel("z_max, m above waterline")
    axes[1].set_ylabel("bonds broken")
    axes[2].set_ylabel("fragments / largest slab, particles")
    axes[2].set_yscale("symlog", linthresh=10)
    for ax, t in zip(axes, ("highest particle", "bonds broken", "fragments and largest slab")):
        ax.set_xlabel("time t, s")
        ax.set_title(t)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    _finish(fig, path)
    return True


def fig_thickness(runs: dict[str, list[Member]], path: Path) -> bool:
    names = ["T61", "T65"]
    have = [n for n in names if usable(runs, n)]
    if not have:
        return False
    t_common = common_t([usable(runs, n) for n in have])
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    for n in names:
        _plot_members(axes[0], runs, n, lambda m: m.height(), "-", " H")
        _plot_members(axes[0], runs, n, lambda m: -m.depth(), "--", " −D")
    axes[0].axhline(0, color="k", lw=0.5)
    axes[0].set_xlabel("time t, s")
    axes[0].set_ylabel("z_max − z_f and z_min − z_f, m")
    axes[0].set_title("highest and lowest centre, from the floating level")
    axes[0].grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    edges = np.logspace(-2, 4, 25)
    width = 0.4
    for j, n in enumerate(have):
        m = usable(runs, n)[0]
        tf, sizes = m.fragment_sizes_at(t_common)
        pieces = slab_volume(m, sizes[1:])  # broken off: all but the parent sheet
        vol, _ = np.histogram(pieces, bins=edges, weights=pieces)
        centres = np.arange(len(vol)) + (j - 0.5) * width
        axes[1].bar(centres, vol, width=width, color=COLOURS[n], label=f"{n} (d = {m.d:g} m), t = {tf:.1f} s")
    ticks = np.arange(0, len(edges), 4)
    axes[1].set_xticks(ticks - 0.5)  # bin boundaries
    axes[1].set_xticklabels([f"{edges[k]:.2g}" for k in ticks])
    axes[1].set_xlabel("piece volume, m³ (log bins)")
    axes[1].set_ylabel("broken-off ice in pieces of that size, m³")
    axes[1].set_title("broken-off pieces by size (single particles at the left)")
    axes[1].legend(fontsize=8)
    axes[1].grid(alpha=0.3, axis="y")
    _finish(fig, path)
    return True


def fig_snapshots(runs: dict[str, list[Member]], names: Sequence[str], title: str, path: Path) -> bool:
    """Top and side views near the cone at the comparison's T (like the reference's Figures 8-13):
    the parent sheet grey, broken-off pieces coloured by piece, single particles black."""
    have = [n for n in names if usable(runs, n)]
    if not have:
        return False
    t = common_t([usable(runs, n) for n in have])
    fig, axes = plt.subplots(len(have), 2, figsize=(13, 3.6 * len(have)), squeeze=False)
    cmap = plt.get_cmap("tab20")
    palette = [cmap(i) for i in range(20) if i not in (14, 15)]  # no greys: grey is the parent sheet
    for row, n in zip(axes, have):
        m = usable(runs, n)[0]
        k = max(int(np.searchsorted(m.f["time"], t + 1e-9, side="right")) - 1, 0)
        with Results(m.folder / "results.h5") as h:
            frame = h.frame(k)
            pos, lab, tf = frame.position_m, frame.fragment, frame.time_s
            cx = h.cone().axis_x_at(tf)
        counts = np.bincount(lab)
        parent = int(np.argmax(counts))
        colour = np.array([palette[int(x) % len(palette)] for x in lab])
        colour[lab == parent] = (0.75, 0.75, 0.75, 1.0)
        colour[counts[lab] == 1] = (0.0, 0.0, 0.0, 1.0)
        near = (pos[:, 0] > cx - 25) & (pos[:, 0] < cx + 30)
        r_wl = 0.5 * float(m.spec.get("cone", {}).get("waterline_diameter_m", 14.0))
        s_pt = max(2.0, 8.0 * m.d)
        ax = row[0]
        ax.scatter(pos[near, 0], pos[near, 1], s=s_pt, c=colour[near], linewidths=0)
        ax.add_patch(plt.Circle((cx, 0.0), r_wl, fill=False, color="tab:orange", lw=1.5))
        ax.set_aspect("equal")
        ax.set_xlabel("x, m (cone travels +x)")
        ax.set_ylabel("y, m")
        ax.set_title(f"{n} top view, t = {tf:.1f} s (grey: parent sheet; black: single particles)")
        ax = row[1]
        band = near & (np.abs(pos[:, 1]) < r_wl + 5)
        ax.scatter(pos[band, 0], pos[band, 2], s=s_pt, c=colour[band], linewidths=0)
        ax.axhline(0, color="tab:blue", lw=0.6)
        ax.axvline(cx, color="tab:orange", lw=0.8, ls=":")
        ax.set_xlabel("x, m")
        ax.set_ylabel("z above waterline, m")
        ax.set_title(f"{n} side view, |y| < {r_wl + 5:.0f} m (dotted: cone axis)")
        ax.grid(alpha=0.3)
    fig.suptitle(title)
    _finish(fig, path)
    return True


def make_figures(runs: dict[str, list[Member]], out: Path) -> dict[str, str]:
    d = out / IMAGES
    d.mkdir(parents=True, exist_ok=True)
    made: dict[str, str] = {}
    jobs: list[tuple[str, Callable[[Path], bool]]] = [
        (
            "fig3_T52_T61.png",
            lambda p: fig_zmax_zmin(runs, ["T52", "T61"], "Fig. 3: z_max, z_min, T52 and T61", p),
        ),
        (
            "fig4_T56_T65.png",
            lambda p: fig_zmax_zmin(runs, ["T56", "T65"], "Fig. 4: z_max, z_min, T56 and T65", p),
        ),
        (
            "fig5_sum_abs_dz.png",
            lambda p: fig_sum(runs, ["T52", "T61", "T56", "T65"], "Fig. 5: Σ|Δz|, T52, T61, T56 and T65", p),
        ),
        (
            "fig6_T54_T63.png",
            lambda p: fig_zmax_zmin(runs, ["T54", "T63"], "Fig. 6: z_max, z_min, T54 and T63", p),
        ),
        (
            "fig7_sum_abs_dz_T54_T63.png",
            lambda p: fig_sum(runs, ["T54", "T63"], "Fig. 7: Σ|Δz|, T54 and T63", p),
        ),
        ("slope.png", lambda p: fig_slope(runs, p)),
        ("sigma_max.png", lambda p: fig_sigma(runs, p)),
        ("thickness_T61_T65.png", lambda p: fig_thickness(runs, p)),
        (
            "snap_sigma_T61_T40_T47.png",
            lambda p: fig_snapshots(runs, ["T61", "T40", "T47"], "Figs. 8-10: T61, T40, T47", p),
        ),
        ("snap_T61_T65.png", lambda p: fig_snapshots(runs, ["T61", "T65"], "Figs. 8 and 13: T61, T65", p)),
        ("snap_T54_T63.png", lambda p: fig_snapshots(runs, ["T54", "T63"], "Fig. 11: T54, T63", p)),
    ]
    for name, job in jobs:
        path = d / name
        if job(path):
            made[name] = str(IMAGES / name)
        elif path.exists():
            path.unlink()  # a figure of runs no longer there
    return made


# --- report ----------------------------------------------------------------------------------------


def command_for(m: Member) -> str:
    """The ``rubble run`` command that gives this folder's spec: the preset plus what differs from it."""
    try:
        base = preset(m.preset).model_dump()
    except KeyError:
        return "(not a preset)"
    overrides: list[str] = []
    duration = ranks = None

    def walk(a: Any, b: Any, path: str) -> None:
        nonlocal duration, ranks
        if isinstance(a, dict) and isinstance(b, dict):
            # A key the run's spec lacks is one added to the spec since: the run had its default.
            for k in sorted(b):
                walk(a.get(k), b[k], f"{path}.{k}" if path else k)
            return
        if a == b or path in ("name", "spec_version", "preset"):
            return
        if path == "numerics.duration_s":
            duration = b
        elif path == "numerics.ranks":
            ranks = b
        else:
            overrides.append(
                f"{path}={'null' if b is None else (b if isinstance(b, str) else json.dumps(b))}"
            )

    walk(base, m.spec, "")
    cmd = [".venv/bin/rubble", "run", m.preset] + [x for o in overrides for x in ("--set", o)]
    if duration is not None:
        cmd += ["--duration", f"{float(duration):g}"]
    if ranks is not None:
        cmd += ["--np", str(ranks)]
    cmd += ["--out", f"RUNS/{m.folder.name}"]  # RUNS: the folder the report was made from
    return shlex.join(cmd)


def particles(name: str) -> int:
    """Particles of a preset's sheet (engine.scene.build.sheet_particle_count)."""
    from engine.scene.build import sheet_particle_count

    return sheet_particle_count(preset(name))


def estimate_cost(runs: dict[str, list[Member]], name: str) -> str:
    """Rough wall time of a not-run preset at auto dt, scaled by particles × steps from a finished run."""
    try:
        from engine.scene.build import sheet_particle_count

        spec = apply_overrides(preset(name), ["numerics.dt_s=auto"])
        der = derive(spec)
        n = sheet_particle_count(spec)
    except Exception as exc:  # noqa: BLE001 - an estimate only
        return f"(no estimate: {exc})"
    bonded = spec.bonds.enabled
    best = None
    for other, ms in runs.items():
        for m in ms:
            s = m.summary
            if not (m.status == "ok" and s.get("wall_s") and s.get("steps") and s.get("particles")):
                continue
            same = preset(other).bonds.enabled == bonded
            key = (same, s["steps"] * s["particles"])
            if best is None or key > best[0]:
                best = (key, m, s)
    est = f"{n} particles, {der.steps} steps at auto dt = {der.dt_s:.3g} s"
    if best is None:
        return est + "; no finished run to scale a wall time from"
    (same, _), m, s = best
    wall = s["wall_s"] * (n * der.steps) / (s["particles"] * s["steps"])
    caveats = []
    if not same:
        caveats.append(
            "the source run is bonded, and bonds cost more per step (docs/benchmarks/bond_cost.md): high"
            if not bonded
            else "the source run is unbonded; bonds cost more per step (docs/benchmarks/bond_cost.md): low"
        )
    if spec.sheet.layers > 1:
        caveats.append("a 3-layer sheet has more bonds and contacts per particle: low")
    if m.t_end < 0.5 * TABLE_2[m.preset].duration_s:
        caveats.append("the source run is short, with fewer contacts per step than a full run: low")
    return (
        f"{est}: about {wall / 3600:.1f} h on {s['ranks']} rank(s), scaled by particles × steps from "
        f"{m.preset} ({m.folder.name}: {s['wall_s']:.0f} s for {s['particles']} particles × "
        f"{s['steps']} steps, {m.t_end:.0f} s simulated)" + (f"; but {'; '.join(caveats)}" if caveats else "")
    )


def shared_mark(m: Member) -> str:
    """A dagger when a 1-rank run's wall time is over 1.5x its CPU time: it waited for a core."""
    wall, cpu = m.summary.get("wall_s"), m.user_cpu_s
    shared = m.summary.get("ranks") == 1 and wall and cpu and math.isfinite(cpu) and wall > 1.5 * cpu
    return " †" if shared else ""


def runs_table(runs: dict[str, list[Member]]) -> list[str]:
    lines = [
        "| preset | folder | status | particles | dt, s | simulated / asked / reference, s | ranks "
        "| wall, s | wall per simulated s | user CPU, s |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, ms in runs.items():
        for m in ms or [Member(name, Path("-"), "missing", "no folder mapped")]:
            s = m.summary
            ref = TABLE_2[name].duration_s
            if m.usable:
                wall = s.get("wall_s")
                lines.append(
                    f"| {name} | `{m.folder.name}` | {m.status}{' (' + m.note + ')' if m.note else ''} "
                    f"| {m.n} | "
                    f"{m.dt_s:.3g} | {m.t_end:.1f} / {s.get('duration_s', float('nan')):g} / {ref:g} | "
                    f"{s.get('ranks', '?')} | {fmt(wall, 4) if wall else 'n/a'}{shared_mark(m)} | "
                    f"{fmt(wall / m.t_end, 3) if wall and m.t_end else 'n/a'} | {fmt(m.user_cpu_s, 4)} |"
                )
            else:
                lines.append(
                    f"| {name} | `{m.folder.name}` | {m.status}: {m.note} | | | – / – / {ref:g} | | | | |"
                )
    return lines


def _portable(argv: list[str]) -> list[str]:
    """The report's own command line with the runs folder written ``RUNS`` (no machine's path)."""
    out: list[str] = []
    for i, a in enumerate(argv):
        if a.startswith("--runs="):
            a = "--runs=RUNS"
        elif i > 0 and argv[i - 1] == "--runs":
            a = "RUNS"
        out.append(a)
    return out


def write_report(
    runs: dict[str, list[Member]],
    checks: list[Check],
    figs: dict[str, str],
    ctx: Ctx,
    out: Path,
    argv: list[str],
) -> Path:
    L: list[str] = []
    L += [
        "# Reproduction of the reference's comparisons",
        "",
        "Generated by `bench/bench_reproduction.py` from the run folders; every number below comes from the "
        "runs' `results.h5`, `summary.json` and `spec.json`. Regenerate with (RUNS: the folder that holds "
        "the run folders, made by the commands at the end):",
        "",
        "```bash",
        shlex.join([".venv/bin/python", "bench/bench_reproduction.py", *_portable(argv)]),
        "```",
        "",
        "## Summary",
        "",
        "| comparison | verdict | our figure |",
        "|---|---|---|",
    ]
    for c in checks:
        esc = "\\|"
        L.append(
            f"| [{c.title.replace('|', esc)}](#{c.key}) | **{c.verdict}** | {c.figure.replace('|', esc)} |"
        )
    L += [
        "",
        "## Definitions",
        "",
        "As the reference (and `engine.metrics`): particle centres; heights relative to the waterline.",
        "",
        "- floating level z_f = z_max(0), the highest centre at t = 0 (the reference's z_mx^0, the origin of "
        "its Σ|Δz| = Σ_p |z_p − z_mx^0|);",
        '- height H = z_max − z_f; depth D = z_f − z_min; "n times higher" is a ratio of H, "n times '
        'deeper" a ratio of D (the reference does not say from which datum; the steady-state height '
        "ratios are also given from the waterline, for information);",
        "- T: the shortest simulated time among the runs compared (the last `/metrics/time`);",
        f"- steady state: t from {ctx.steady_from:g} T to T (the reference does not define it); early: from "
        f"first contact (the first non-zero cone force) for {ctx.early_s:g} s;",
        "- several runs of one preset (an ensemble) enter as the mean of their values; a ratio is the ratio "
        "of the means. For single runs the ratio is also given on the two halves of the steady-state window;",
        "- verdicts: **holds** (inside the reference's range), **partly** (the right direction, outside the "
        "range, or some of several parts), **does not hold**, **not run**, **no verdict** (the reference "
        "gives no figure).",
        "",
        "## Comparisons",
        "",
    ]
    fig_for = {
        "extreme_T61": ["fig3_T52_T61.png", "fig5_sum_abs_dz.png"],
        "extreme_T65": ["fig4_T56_T65.png"],
        "w3_zmax": ["fig6_T54_T63.png"],
        "w3_sum": ["fig7_sum_abs_dz_T54_T63.png"],
        "w3_zmin": ["snap_T54_T63.png"],
        "thickness": ["thickness_T61_T65.png", "snap_T61_T65.png"],
        "sigma": ["sigma_max.png", "snap_sigma_T61_T40_T47.png"],
        "slope_T52": ["slope.png"],
    }
    for c in checks:
        L += [
            f'<a id="{c.key}"></a>',
            f"### {c.title}",
            "",
            f"> {c.quote}",
            "",
            f"- computed: {c.computed}",
            f"- our figure: {c.figure}",
            f"- verdict: **{c.verdict}**" + (f" ({c.why})" if c.why else ""),
            "",
        ]
        for f in fig_for.get(c.key, []):
            if f in figs:
                L += [f"![{f}]({figs[f]})", ""]
    L += [
        "## Runs",
        "",
        *runs_table(runs),
        "",
        "† wall time over 1.5x the user CPU time on one rank: the run waited for a core (until 16:10 UTC on "
        "2026-12-12 OpenMPI bound every run to core 0, so runs side by side shared it; docs/performance.md). "
        "Its CPU time is the better measure of its cost.",
        "",
    ]
    L += [
        f"Machine: the summaries do not record the host; this report was generated on "
        f"{platform.node()}: {cpu_model()}, {os.cpu_count()} cores. "
        "The wall times are those in each `summary.json` (a resumed run's covers its last segment only); "
        "user CPU from `/usr/bin/time` in the run's log `RUNS/NAME.log` where there is one.",
        "",
        "Commands (from each folder's spec.json: the preset plus what differs from it):",
        "",
        "```bash",
    ]
    for ms in runs.values():
        for m in ms:
            if m.spec:
                L.append(command_for(m))
    L += ["```", ""]
    short = [
        (name, m)
        for name, ms in runs.items()
        for m in ms
        if m.usable and m.t_end < 0.999 * TABLE_2[name].duration_s and m.summary.get("wall_s")
    ]
    if short:
        L += [
            "Shortened runs, and what their full length would cost at their own rate (wall time per "
            "simulated second, which grows as the pile does, so these err low). They were cut to fit the "
            "session's machine time: 2 cores for about 3 hours, shared by every run and benchmark:",
            "",
        ]
        for name, m in short:
            ref_s = TABLE_2[name].duration_s
            rate = m.summary["wall_s"] / m.t_end
            L.append(
                f"- {name} (`{m.folder.name}`): {m.t_end:.0f} s of the reference's {ref_s:g} s; "
                f"{rate:.3g} s of wall per simulated s on {m.summary.get('ranks', '?')} rank(s), so about "
                f"{rate * ref_s / 3600:.1f} h for {ref_s:g} s."
            )
        L.append("")
    not_run = [n for n in runs if not usable(runs, n)]
    if not_run:
        L += ["Not run, and what a run would cost:", ""]
        for n in not_run:
            started = any(m.status == "no results" for m in runs.get(n, []))
            L.append(f"- {n}{' (started, not finished)' if started else ''}: {estimate_cost(runs, n)}.")
        L += [
            "",
            "For scale, the reference: " + "; ".join(REFERENCE_WALL.values()) + ".",
            "",
        ]
    dts = sorted({m.dt_s for ms in runs.values() for m in ms if m.usable})
    L += [
        "## What differs from the reference's protocol",
        "",
        f"- Time step: `numerics.dt_s=auto` ({', '.join(f'{x:.3g}' for x in dts) or 'n/a'} s here) "
        f"instead of the reference's {REFERENCE_DT_S:g} s. On T61's first 5 s, auto matched dt = 1e-5 s "
        "within 2.2 % on the window means with the same 80 bonds broken, 17× faster (README); on a "
        "shortened T61 sheet no setting, auto included, stayed within the spread of two perturbed "
        "repeats of the reference protocol itself (5–46 %), see `docs/timestep.md` and "
        "`docs/benchmarks/accuracy.md`.",
        "- Durations: runs shorter than Table 2's are marked above; their 'steady state' is the second "
        "half of what was simulated, which may still be the build-up.",
        "- Single runs: fracture after first contact is chaotic (perturbed repeats differ by 5–46 %), so a "
        "single run's ratio is one sample. The reference also shows single runs. Pass several folders per "
        "preset (`--run T61=a,b,c`, e.g. copies with `--set sheet.jitter_m=1e-5 --set sheet.seed=K`) to "
        "report ensemble means.",
        "- Geometry where the reference is open (the 52° cone's 78° knee at 4 m, the 30° cone's flat top at "
        "4.04 m, k_n = E/d where Table 2 prints 2.63e4 and 2e4): `engine/presets.py`, `docs/cases.md`.",
        f"- Particle counts: our HCP sheets hold {particles('T61'):,} particles for T61 (the reference: "
        f"5,729) and {particles('T63'):,} for the 3-layer sheets (T63: 48,048).",
        "",
    ]
    path = out / "reproduction.md"
    path.write_text("\n".join(L))
    return path


# --- main ------------------------------------------------------------------------------------------


def parse_mapping(items: list[str]) -> dict[str, list[str]]:
    mapping = {k: list(v) for k, v in DEFAULT_RUNS.items()}
    for item in items:
        if "=" not in item:
            raise SystemExit(f"--run wants PRESET=NAME[,NAME...], got {item!r}")
        k, v = item.split("=", 1)
        k = k.strip().upper()
        if k not in TABLE_2:
            raise SystemExit(f"--run: unknown preset {k}")
        mapping[k] = [x for x in v.split(",") if x]
    return mapping


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=Path, default=Path("/work/runs"), help="folder holding the run folders")
    ap.add_argument(
        "--out", type=Path, default=REPO / "docs", help="writes OUT/reproduction.md and OUT/images/"
    )
    ap.add_argument(
        "--run",
        action="append",
        default=[],
        metavar="PRESET=NAME[,NAME...]",
        help="run folder(s) of a preset under --runs (several: an ensemble)",
    )
    ap.add_argument("--steady-from", type=float, default=0.5, help="steady state: t >= this fraction of T")
    ap.add_argument("--early-s", type=float, default=10.0, help="'early' window after first contact, s")
    ap.add_argument(
        "--allow-mismatch",
        action="store_true",
        help="use a folder whose spec.json names another preset (development only)",
    )
    args = ap.parse_args(argv)
    raw = list(sys.argv[1:] if argv is None else argv)
    mapping = parse_mapping(args.run)
    runs = load_runs(args.runs, mapping, args.allow_mismatch)
    ctx = Ctx(runs, args.steady_from, args.early_s)
    args.out.mkdir(parents=True, exist_ok=True)
    figs = make_figures(runs, args.out)
    checks = all_checks(ctx)
    path = write_report(runs, checks, figs, ctx, args.out, raw)
    for c in checks:
        print(f"{c.verdict:>14}  {c.title}: {c.figure}")
    print(f"wrote {path} and {len(figs)} figure(s) under {args.out / IMAGES}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
