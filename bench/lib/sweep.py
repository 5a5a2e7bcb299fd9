"""The stability sweep's scenes, runs and verdicts, shared by bench_stability (the sweep),
bench_stability_confirm (ensembles at chosen factors) and bench_scene_dt (one scene's dt ladder).

A scene is drawn from :data:`RANGES` (:func:`draw_scenes`), built into a case dict (:func:`scene_spec`),
run at a factor of its auto time step (:func:`run_one`, a :class:`RunRow`), and judged against its
reference runs (:func:`departure`). SI units.
"""

from __future__ import annotations

import math
import shutil
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from engine import guards, physics
from engine.run import RunError, run_case
from engine.spec import derive, parse_spec

LADDER = (1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0)
"""Multiples of the auto dt tried in turn until the first run that fails."""

BISECT_BELOW = 4.0
"""Bisect once between the last passing and the first failing f where that f is at most this."""

REFERENCE_FACTOR = 0.25
"""The reference runs' dt, in units of auto."""

SEEDS = (1, 2)
"""``sheet.seed`` of the two reference runs; the ladder runs use the first."""

JITTER_M = 1e-5
"""``sheet.jitter_m`` of every run: the perturbation the seeds draw."""

TARGET_MARGIN = 1.5
"""Every scene's margin (first failing dt / auto) must be at least this."""

MAX_AUTO_STEPS = 12_800
"""A run lasts at most this many auto steps (the reference four times as many): seconds per run.
12,800 steps at 32 steps per bond period are the 8,000 of the sweep at 20 (every scene's auto is set
by that limit): the same scenes, the same simulated time, as in the sweep before auto was lowered."""

SCATTER_K = 3.0
"""A run departs when it differs from the reference mean by more than SCATTER_K x the two reference
runs' spread (and more than the metric's floor, :func:`departure`)."""

# The ranges of the sweep: (low, high, "log" or "lin").
RANGES: dict[str, tuple[float, float, str]] = {
    "youngs_modulus_pa": (3e8, 1e10, "log"),
    "diameter_m": (0.3, 1.2, "log"),
    "kn_factor": (0.3, 3.0, "log"),  # kn = kt = factor x E / d
    "sigma_max_pa": (3e4, 1e6, "log"),
    "tau_max_pa": (3e4, 1e6, "log"),
    "cone_speed_m_s": (0.1, 2.0, "log"),
    "slope_deg": (30.0, 70.0, "lin"),
    "friction": (0.0, 0.9, "lin"),
    "cone_friction": (0.0, 0.9, "lin"),
    "restitution": (0.01, 0.9, "log"),
    "cone_restitution": (0.01, 0.9, "log"),
    "ice_density_kg_m3": (800.0, 950.0, "lin"),
    "water_density_kg_m3": (1000.0, 1030.0, "lin"),
}
LAYERS = (1, 2, 3, 4)
WATER_ON_FRACTION = 0.75
CORNER_EVERY = 4
"""Scene i is a corner of the parameter box when i % CORNER_EVERY == 0."""
PARTICLES_RANGE = (80, 250)
GAP_TO_CONE_D = 0.02


@dataclass
class Scene:
    """One scene of the sweep: what was drawn; its case dict is built where it runs (a worker)."""

    index: int
    params: dict[str, float]
    layers: int
    water: bool
    corner: bool
    n_target: int

    @property
    def name(self) -> str:
        return f"s{self.index:03d}"

    @cached_property
    def spec(self) -> dict[str, Any]:
        """The case dict (its duration needs the auto dt: a lattice eigenvalue, ~0.3 s a scene)."""
        return scene_spec(self.index, self.params, self.layers, self.water, self.n_target)


def _draw_params(rng: np.random.Generator, corner: bool) -> dict[str, float]:
    out = {}
    for key, (lo, hi, scale) in RANGES.items():
        if corner:
            out[key] = hi if rng.random() < 0.5 else lo
        elif scale == "log":
            out[key] = float(math.exp(rng.uniform(math.log(lo), math.log(hi))))
        else:
            out[key] = float(rng.uniform(lo, hi))
    return out


def scene_spec(index: int, p: dict[str, float], layers: int, water: bool, n_target: int) -> dict[str, Any]:
    """The case dict of one scene: a short, narrow sheet just off a cone of the drawn slope."""
    d = p["diameter_m"]
    e = p["youngs_modulus_pa"]
    width_d = 8.0
    length_d = max(5.0, n_target / layers / (1.155 * width_d))
    thickness = physics.sheet_thickness(d, layers)
    width = width_d * d
    cone_d = max(0.6, 0.4 * width)
    gap = GAP_TO_CONE_D * d
    spec: dict[str, Any] = {
        "name": f"stability-s{index:03d}",
        "sheet": {
            "length_m": round(length_d * d, 6),
            "width_m": round(width, 6),
            "thickness_m": thickness,
            "layers": layers,
            "gap_to_cone_m": gap,
            "jitter_m": JITTER_M,
        },
        "particles": {
            "youngs_modulus_pa": e,
            "density_kg_m3": p["ice_density_kg_m3"],
            "friction": p["friction"],
            "restitution": p["restitution"],
        },
        "cone": {
            "slope_deg": p["slope_deg"],
            "waterline_diameter_m": round(cone_d, 6),
            "depth_below_m": round(max(0.5 * cone_d, 1.5 * thickness), 6),
            "height_above_m": round(cone_d, 6),
            "upper_slope_deg": None,
            "upper_start_m": None,
            "friction": p["cone_friction"],
            "restitution": p["cone_restitution"],
        },
        "water": {"enabled": water, "density_kg_m3": p["water_density_kg_m3"]},
        "bonds": {
            "kn_pa_m": p["kn_factor"] * e / d,
            "kt_pa_m": p["kn_factor"] * e / d,
            "sigma_max_pa": p["sigma_max_pa"],
            "tau_max_pa": p["tau_max_pa"],
        },
        "motion": {"cone_speed_m_s": p["cone_speed_m_s"]},
        "numerics": {"dt_s": "auto", "duration_s": 1.0},
        "outputs": {"bond_frames": False},
    }
    # long enough to close the gap and push half a diameter into the ice, at most MAX_AUTO_STEPS
    auto = reproducible(derive(parse_spec(spec)).dt_auto_s)
    duration = min((gap + 0.5 * d) / p["cone_speed_m_s"], MAX_AUTO_STEPS * auto)
    spec["numerics"].update(
        duration_s=float(f"{duration:.6g}"),
        output_interval_s=float(f"{duration / 10:.6g}"),  # also the kinetic energy's samples
        force_interval_s=max(1e-5, float(f"{duration / 50:.6g}")),
    )
    return spec


def draw_scenes(n: int, seed: int) -> list[Scene]:
    """``n`` scenes drawn with ``seed`` (``Scene.spec`` validates each where it is built)."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        corner = i % CORNER_EVERY == 0
        p = _draw_params(rng, corner)
        layers = int(rng.choice([LAYERS[0], LAYERS[-1]]) if corner else rng.choice(LAYERS))
        water = bool(rng.random() < WATER_ON_FRACTION)
        n_target = int(rng.integers(*PARTICLES_RANGE))
        out.append(Scene(i, p, layers, water, corner, n_target))
    return out


def reproducible(dt_s: float) -> float:
    """``dt_s`` to 12 significant digits (ARPACK's lattice eigenvalue differs in its last bits)."""
    return float(f"{dt_s:.12g}")


# --- one run ---------------------------------------------------------------------------------------


@dataclass
class RunRow:
    scene: str
    factor: float
    seed: int
    dt_s: float
    status: str  # "pass", "unstable" (a guard stopped it), "departs" (cross-check), "error"
    reason: str
    wall_s: float
    steps: int
    broken: float = math.nan
    z_max_peak_m: float = math.nan
    ke_peak_j: float = math.nan
    force_peak_n: float = math.nan
    guards: bool = True
    margin: float = math.nan  # the scene's, repeated on each of its rows
    auto_status: str = ""  # the scene's


def _numeric_rows(path: Path) -> np.ndarray:
    rows = []
    if path.is_file():
        for ln in path.read_text().splitlines():
            w = ln.split()
            if w and w[0].isdigit():
                rows.append([float(x) for x in w])
    return np.array(rows) if rows else np.zeros((0, 10))


def kinetic_energy_peak(log: Path) -> float:
    """The largest ``ke`` of the thermo lines in a LIGGGHTS log (nan where there are none)."""
    peak, inside = math.nan, False
    if not log.is_file():
        return peak
    for ln in log.read_text(errors="replace").splitlines():
        w = ln.split()
        if w[:3] == ["Step", "Atoms", "KinEng"]:
            inside = True
        elif inside and len(w) == 3 and w[0].isdigit():
            ke = float(w[2])
            peak = ke if math.isnan(peak) else max(peak, ke)
        else:
            inside = False
    return peak


def is_instability(reason: str) -> bool:
    """A RunError's reason that is a guard's instability stop (raw, or as ``guards.explain`` words it)."""
    return guards.is_instability(reason) or reason.startswith(guards.INSTABILITY_PREFIX)


@contextmanager
def guards_off() -> Iterator[None]:
    """The run-time guards out of the way (this process): limits no run reaches, no break monitor."""
    limits, check = guards.limits_for, guards.BreakMonitor.check
    guards.limits_for = lambda *a, **k: guards.GuardLimits(1e30, 1e300, every=10**9, max_stretch=1e30)
    guards.BreakMonitor.check = lambda self: None  # type: ignore[method-assign]
    try:
        yield
    finally:
        guards.limits_for = limits
        guards.BreakMonitor.check = check  # type: ignore[method-assign]


def run_one(
    spec_dict: dict[str, Any], factor: float, seed: int, dt_auto: float, folder: Path, timeout_s: float
) -> RunRow:
    """Run one scene at ``factor`` x auto with ``sheet.seed = seed``; the guards' verdict and the metrics."""
    spec_dict = {
        **spec_dict,
        "sheet": {**spec_dict["sheet"], "seed": seed},
        "numerics": {**spec_dict["numerics"], "dt_s": reproducible(factor * dt_auto)},
    }
    spec = parse_spec(spec_dict)
    der = derive(spec)
    status, reason = "pass", ""
    t0 = time.monotonic()
    try:
        run_case(spec, folder, timeout_s=timeout_s, collect=False)
    except RunError as exc:
        reason = str(exc)
        status = "unstable" if is_instability(reason) else "error"
    except Exception as exc:  # noqa: BLE001 - anything else is a bug to report, keep sweeping
        reason = f"{type(exc).__name__}: {exc}".splitlines()[0]
        status = "error"
    row = RunRow(spec_dict["name"], factor, seed, der.dt_s, status, reason, time.monotonic() - t0, der.steps)
    metrics = _numeric_rows(folder / "metrics.0.txt")  # step z_max z_min sum_abs_dz fx fy fz cone_x
    bonds = _numeric_rows(folder / "bonds.txt")  # step time intact broken ...
    if len(metrics):
        row.z_max_peak_m = float(metrics[:, 1].max())
        row.force_peak_n = float(np.linalg.norm(metrics[:, 4:7], axis=1).max())
    if len(bonds):
        row.broken = float(bonds[-1, 3])
    row.ke_peak_j = kinetic_energy_peak(folder / "log.in.case")
    return row


CROSS_CHECK: tuple[tuple[str, str, Callable[[float, float], float]], ...] = (
    ("broken", "broken bonds", lambda mean, d: 10.0 + 0.25 * abs(mean)),
    ("z_max_peak_m", "z_max peak", lambda mean, d: 0.25 * d),
    ("ke_peak_j", "KE peak", lambda mean, d: 0.5 * abs(mean)),
)
"""The metrics a run is compared on (RunRow field, label) and each one's floor (of the reference mean
and the diameter d, m): a difference below it never counts, standing in for a scatter the reference
runs happen not to show (bench_stability_confirm.py uses the same)."""


def departure(row: RunRow, refs: list[RunRow], diameter_m: float) -> str:
    """Why a completed run departs from the reference runs ('' where it does not).

    Per metric of :data:`CROSS_CHECK`: |run - mean(ref)| > max(SCATTER_K x spread(ref), floor): broken
    bonds 10 + 25 % of the reference's, the highest particle centre a quarter diameter, the largest
    kinetic energy 50 % of the reference's.
    """
    bad = []
    for key, label, floor in CROSS_CHECK:
        ref = np.array([getattr(r, key) for r in refs], dtype=float)
        x = float(getattr(row, key))
        if not np.all(np.isfinite(ref)):
            continue
        if not math.isfinite(x):
            bad.append(f"{label} not recorded")
            continue
        mean, spread = float(ref.mean()), float(ref.max() - ref.min())
        tol = max(SCATTER_K * spread, floor(mean, diameter_m))
        if abs(x - mean) > tol:
            bad.append(f"{label} {x:.4g} vs {mean:.4g} +- {tol:.3g}")
    return "; ".join(bad)


# --- one scene -------------------------------------------------------------------------------------


SE_K = 3.0
"""A difference of ensemble means counts when above this many standard errors (and the floor)."""

ENSEMBLE_METRICS = CROSS_CHECK


def run_job(job: tuple[dict[str, Any], float, int, float, str, float]) -> tuple[str, float, int, RunRow]:
    """One run of a sweep job ``(case dict, factor, seed, auto dt, workdir, timeout)`` in a worker, its
    folder removed after: (scene name, factor, seed, row)."""
    spec, factor, seed, auto, workdir, timeout = job
    folder = Path(workdir) / f"{spec['name']}_f{factor:.4g}_seed{seed}"
    row = run_one(spec, factor, seed, auto, folder, timeout)
    shutil.rmtree(folder, ignore_errors=True)
    return spec["name"], factor, seed, row


def compare_ensembles(ref: list[RunRow], got: list[RunRow], diameter_m: float) -> tuple[str, list[str]]:
    """The verdict of one setting's ensemble against the reference's, and the metrics that depart."""
    if any(r.status != "pass" for r in got):
        bad = next(r for r in got if r.status != "pass")
        return "unstable", [bad.reason[:200]]
    why = []
    for key, label, floor in ENSEMBLE_METRICS:
        a = np.array([getattr(r, key) for r in ref], dtype=float)
        b = np.array([getattr(r, key) for r in got], dtype=float)
        diff = float(b.mean() - a.mean())
        se = math.sqrt(a.var(ddof=1) / a.size + b.var(ddof=1) / b.size)
        if abs(diff) > max(SE_K * se, floor(float(a.mean()), diameter_m)):
            why.append(f"{label} {b.mean():.4g} vs {a.mean():.4g} (SE {se:.2g})")
    return ("departs" if why else "pass"), why
