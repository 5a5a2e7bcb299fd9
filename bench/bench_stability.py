#!/usr/bin/env python3
"""Stability stress test of ``numerics.dt_s = "auto"`` (issue 6).

A randomized sweep (fixed ``--seed``) of small floating, bonded sheets (about 100-600 particles) pushed
by the moving cone, over Young's modulus E, the particle diameter d, the number of layers, the cone's
speed, the bonds' normal stiffness (a factor of E/d) and strength. For each scene the script runs the
same case at ``dt = f x auto`` for f on a ladder (1, 1.25, 1.5, ...) until the first run that the
run-time guards stop as a numerical instability (``engine.run.RunError`` whose reason
``engine.guards.is_instability`` recognises), then bisects once between the last stable and the first
unstable factor. The empirical limit is the smallest dt found unstable; the margin is limit / auto.
Target: "auto" is never unstable and is within 3x of the empirical limit.

Any other failure (a bad deck, a crash, a timeout) is recorded separately: it is a bug, not an
instability. Independently of the guards, every run that completes is compared with the f = 1 run of
its scene (broken bonds, the highest particle centre over the run, the peak cone force, the largest
bond stretch): a run the guards let through although it blew up would show there, and is flagged.

Writes ``stability.md``, ``stability.csv`` (one row per scene), ``stability.runs.csv`` (one row per
run) and ``stability.png`` into ``--out`` (default ``docs/benchmarks``).

Usage::

    .venv/bin/python bench/bench_stability.py [--scenes 16] [--seed 6] [--workers 1] [--out docs/benchmarks]
"""

from __future__ import annotations

import argparse
import csv
import math
import multiprocessing as mp
import os
import platform
import shutil
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from provenance import git_commit  # noqa: E402

from engine import guards, physics  # noqa: E402
from engine.run import RunError, run_case  # noqa: E402
from engine.scene.build import WATER_LEVEL_Z_M, sheet_particle_count  # noqa: E402
from engine.spec import AUTO_DT_SAFETY, CaseSpec, derive, parse_spec  # noqa: E402

LADDER = (1.0, 1.25, 1.5, 1.75, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0)
"""Multiples of the auto dt tried in turn until the first unstable run."""

BELOW = (0.75, 0.5, 0.35, 0.25)
"""Factors below auto, tried in turn only when auto itself is unstable, until one is stable."""

TARGET_MARGIN = 3.0

# Ranges of the randomized sweep (uniform, or log-uniform where marked).
E_RANGE_PA = (3e8, 5e9)  # log
D_RANGE_M = (0.3, 1.2)  # log
LAYERS = (1, 2, 3)
SPEED_RANGE_M_S = (0.2, 2.0)  # log
KN_FACTOR_RANGE = (0.3, 3.0)  # log, kn = factor x E / d
SIGMA_RANGE_PA = (3e4, 1e6)  # log
PARTICLES_RANGE = (120, 600)
GAP_TO_CONE_D = 0.05  # gap between the cone and the sheet, in diameters


@dataclass
class Scene:
    """One scene of the sweep: the parameters drawn and the case dict built from them."""

    index: int
    youngs_modulus_pa: float
    diameter_m: float
    layers: int
    cone_speed_m_s: float
    kn_factor: float
    sigma_max_pa: float
    particles_target: int
    spec: dict[str, Any] = field(repr=False)

    @property
    def name(self) -> str:
        return f"s{self.index:02d}"


def draw_scenes(n: int, seed: int, duration_s: float) -> list[Scene]:
    """``n`` scenes drawn with ``seed``; every one a valid spec of ~PARTICLES_RANGE particles."""
    rng = np.random.default_rng(seed)

    def logu(lo: float, hi: float) -> float:
        return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))

    out = []
    for i in range(n):
        e = logu(*E_RANGE_PA)
        d = logu(*D_RANGE_M)
        layers = int(LAYERS[i % len(LAYERS)])  # every layer count equally often
        speed = logu(*SPEED_RANGE_M_S)
        kf = logu(*KN_FACTOR_RANGE)
        sigma = logu(*SIGMA_RANGE_PA)
        n_target = int(rng.integers(*PARTICLES_RANGE))
        width_d = float(rng.uniform(8.0, 12.0))
        per_layer = n_target / layers
        length_d = max(6.0, per_layer / (1.155 * width_d))
        thickness = physics.sheet_thickness(d, layers)
        width = width_d * d
        cone_d = max(0.6, 0.4 * width)
        gap = GAP_TO_CONE_D * d
        # long enough for the cone to close the gap and push about half a diameter into the ice
        duration = min(max(duration_s, (gap + 0.5 * d) / speed), 3.0 * duration_s)
        spec = {
            "name": f"stability-s{i:02d}",
            "sheet": {
                "length_m": round(length_d * d, 6),
                "width_m": round(width, 6),
                "thickness_m": thickness,
                "layers": layers,
                "gap_to_cone_m": gap,
            },
            "particles": {"youngs_modulus_pa": e},
            "cone": {
                "waterline_diameter_m": round(cone_d, 6),
                "depth_below_m": round(max(0.5 * cone_d, 1.5 * thickness), 6),
                "height_above_m": round(cone_d, 6),
                "upper_slope_deg": None,
                "upper_start_m": None,
            },
            "bonds": {"kn_pa_m": kf * e / d, "sigma_max_pa": sigma},
            "motion": {"cone_speed_m_s": speed},
            "numerics": {
                "dt_s": "auto",
                "duration_s": round(duration, 4),
                "output_interval_s": round(duration / 2, 6),
                "force_interval_s": 0.005,
            },
            "outputs": {"bond_frames": False},
        }
        parse_spec(spec)  # fail early on an invalid draw
        out.append(Scene(i, e, d, layers, speed, kf, sigma, n_target, spec))
    return out


# --- one run ---------------------------------------------------------------------------------------


@dataclass
class RunRow:
    scene: str
    factor: float
    dt_s: float
    status: str  # "stable", "unstable" or "error"
    reason: str
    wall_s: float
    steps: int
    broken: int = -1
    z_max_peak_m: float = math.nan
    force_peak_n: float = math.nan
    stretch_peak: float = math.nan
    first_contact_s: float = math.nan
    sanity: str = ""


def _read_table(path: Path) -> np.ndarray:
    rows = []
    if path.is_file():
        for ln in path.read_text().splitlines():
            w = ln.split()
            if w and w[0].isdigit():
                rows.append([float(x) for x in w])
    return np.array(rows) if rows else np.zeros((0, 10))


def is_instability(reason: str) -> bool:
    """Whether a RunError's reason is a guard's instability stop.

    ``guards.is_instability`` recognises the raw guard messages; ``run_case`` raises with the text
    ``guards.explain`` made of them, which starts "numerical instability:" and no longer matches its
    patterns (so ``guards.is_instability(str(RunError))`` is False for every guard stop). Both count.
    """
    return guards.is_instability(reason) or reason.startswith("numerical instability:")


def run_one(
    spec_dict: dict[str, Any], factor: float, dt_auto: float, folder: Path, timeout_s: float
) -> RunRow:
    """Run one scene at ``factor x auto``; the guards' verdict and what the run wrote."""
    spec_dict = {**spec_dict, "numerics": {**spec_dict["numerics"], "dt_s": factor * dt_auto}}
    spec = parse_spec(spec_dict)
    der = derive(spec)
    name = spec_dict["name"]
    status, reason = "stable", ""
    t0 = time.monotonic()
    try:
        run_case(spec, folder, timeout_s=timeout_s, collect=False)
    except RunError as exc:
        reason = str(exc)
        status = "unstable" if is_instability(reason) else "error"
    except Exception as exc:  # noqa: BLE001 - anything else is a bug to report, keep sweeping
        reason = f"{type(exc).__name__}: {exc}".splitlines()[0]
        status = "error"
    wall = time.monotonic() - t0
    row = RunRow(name, factor, der.dt_s, status, reason, wall, der.steps)
    metrics = _read_table(folder / "metrics.0.txt")  # step z_max z_min sum_abs_dz fx fy fz cone_x
    bonds = _read_table(folder / "bonds.txt")  # step time intact broken ... energy max_ratio max_stretch
    if len(metrics):
        row.z_max_peak_m = float(metrics[:, 1].max() - WATER_LEVEL_Z_M)
        force = np.linalg.norm(metrics[:, 4:7], axis=1)
        row.force_peak_n = float(force.max())
        touching = np.nonzero(force > 0)[0]
        if len(touching):
            row.first_contact_s = float(metrics[touching[0], 0] * der.dt_s)
    if len(bonds):
        row.broken = int(bonds[-1, 3])
        row.stretch_peak = float(bonds[:, 8].max())
    return row


def sanity(row: RunRow, ref: RunRow, diameter_m: float) -> str:
    """Why a completed run at f > 1 does not look like the f = 1 run of its scene ('' if it does).

    Heuristic, deliberately loose (fracture is chaotic, so a different dt breaks different bonds):
    the highest centre more than one diameter above the reference's, more than twice its broken bonds
    plus 20, a peak cone force more than 5x, a bond stretched 10x more (and > 1e-3).
    """
    if row.status != "stable" or ref.status != "stable":
        return ""
    bad = []
    if row.z_max_peak_m > ref.z_max_peak_m + diameter_m:
        bad.append(f"z_max {row.z_max_peak_m:.3g} m vs {ref.z_max_peak_m:.3g} m")
    if row.broken > 2 * ref.broken + 20:
        bad.append(f"broken {row.broken} vs {ref.broken}")
    if row.force_peak_n > 5.0 * ref.force_peak_n and row.force_peak_n > 0:
        bad.append(f"peak force {row.force_peak_n:.3g} N vs {ref.force_peak_n:.3g} N")
    if row.stretch_peak > max(10.0 * ref.stretch_peak, 1e-3):
        bad.append(f"stretch {row.stretch_peak:.3g} vs {ref.stretch_peak:.3g}")
    return "; ".join(bad)


# --- one scene -------------------------------------------------------------------------------------


@dataclass
class SceneResult:
    scene: str
    particles: int
    layers: int
    diameter_m: float
    youngs_modulus_pa: float
    kn_factor: float
    sigma_max_pa: float
    cone_speed_m_s: float
    duration_s: float
    dt_auto_s: float
    governing: str
    critical_s: float
    bond_lattice_s: float
    hertz_contact_s: float
    combined_s: float  # bonds and contacts in parallel: 1 / sqrt(1/bond_lattice^2 + 1/hertz_contact^2)
    limit_factor: float  # smallest factor found unstable (nan: none up to the ladder's top)
    stable_factor: float  # largest factor found stable below it
    limit_dt_s: float
    margin: float
    auto_status: str
    auto_broken: int
    passed: bool
    flags: str
    errors: str
    wall_s: float
    runs: list[RunRow] = field(default_factory=list)


def reproducible(dt_s: float) -> float:
    """``dt_s`` rounded to 12 significant digits.

    The auto dt differs in its last bits from one Python process to the next (the lattice
    eigenvalue comes from ARPACK, ``eigsh`` without a fixed start vector), and at a marginal dt that
    is enough to change which bonds break; rounding makes a rerun of the sweep give the same table.
    """
    return float(f"{dt_s:.12g}")


def combined_bound(bounds: dict[str, float]) -> float:
    """The bonded lattice and the Hertz contacts act on the same particles in parallel, so their
    squared frequencies add: 1 / sqrt(1/dt_bond^2 + 1/dt_hertz^2) (a diagnostic, not what auto uses)."""
    inv = sum(1.0 / bounds[k] ** 2 for k in ("bond_lattice", "hertz_contact") if k in bounds)
    return 1.0 / math.sqrt(inv)


def sweep_scene(scene: Scene, workdir: Path, timeout_s: float, bisect: bool, keep: bool) -> SceneResult:
    t0 = time.monotonic()
    spec: CaseSpec = parse_spec(scene.spec)
    der = derive(spec)
    auto = reproducible(der.dt_auto_s)
    runs: list[RunRow] = []

    def attempt(f: float) -> RunRow:
        folder = workdir / f"{scene.name}_f{f:.4g}"
        row = run_one(scene.spec, f, auto, folder, timeout_s)
        if not keep:
            shutil.rmtree(folder, ignore_errors=True)
        runs.append(row)
        print(
            f"  {scene.name} f={f:<6.4g} dt={row.dt_s:.4g} {row.status:<8} {row.wall_s:6.1f} s "
            f"broken={row.broken} zmax={row.z_max_peak_m:.3g} {row.reason[:110]}",
            flush=True,
        )
        return row

    stable_f, unstable_f = math.nan, math.nan
    for f in LADDER:
        if f * auto > 0.1:  # the spec's upper limit on dt
            break
        row = attempt(f)
        if row.status == "unstable":
            unstable_f = f
            break
        if row.status == "stable":
            stable_f = f
        # an error: neither; try the next factor
    if unstable_f == 1.0:
        # "auto" itself went unstable: step down to find where the scene is stable
        for f in BELOW:
            row = attempt(f)
            if row.status == "stable":
                stable_f = f
                break
            if row.status == "unstable":
                unstable_f = f
    if bisect and math.isfinite(unstable_f) and math.isfinite(stable_f):
        mid = 0.5 * (stable_f + unstable_f)
        row = attempt(mid)
        if row.status == "unstable":
            unstable_f = mid
        elif row.status == "stable":
            stable_f = mid
    # the reference of the cross-check: the auto run, or the smallest stable dt if auto was unstable
    ref = next((r for r in runs if r.factor == 1.0), runs[0])
    if ref.status != "stable":
        ref = min((r for r in runs if r.status == "stable"), key=lambda r: r.factor, default=ref)
    for r in runs:
        if r is not ref:
            r.sanity = sanity(r, ref, der.diameter_m)
    limit_dt = unstable_f * auto if math.isfinite(unstable_f) else math.nan
    margin = unstable_f if math.isfinite(unstable_f) else math.inf
    flags = "; ".join(f"f={r.factor:.4g}: {r.sanity}" for r in runs if r.sanity)
    errors = "; ".join(f"f={r.factor:.4g}: {r.reason}" for r in runs if r.status == "error")
    auto_run = next((r for r in runs if r.factor == 1.0), runs[0])
    passed = auto_run.status == "stable" and margin <= TARGET_MARGIN
    bounds = der.dt_bounds_s
    return SceneResult(
        scene=scene.name,
        particles=sheet_particle_count(spec),
        layers=scene.layers,
        diameter_m=der.diameter_m,
        youngs_modulus_pa=scene.youngs_modulus_pa,
        kn_factor=scene.kn_factor,
        sigma_max_pa=scene.sigma_max_pa,
        cone_speed_m_s=scene.cone_speed_m_s,
        duration_s=spec.numerics.duration_s,
        dt_auto_s=auto,
        governing=der.dt_governing,
        critical_s=bounds[der.dt_governing],
        bond_lattice_s=bounds.get("bond_lattice", math.nan),
        hertz_contact_s=bounds["hertz_contact"],
        combined_s=combined_bound(bounds),
        limit_factor=unstable_f,
        stable_factor=stable_f,
        limit_dt_s=limit_dt,
        margin=margin,
        auto_status=auto_run.status,
        auto_broken=auto_run.broken,
        passed=passed,
        flags=flags,
        errors=errors,
        wall_s=time.monotonic() - t0,
        runs=runs,
    )


def _worker(args: tuple[Scene, str, float, bool, bool]) -> SceneResult:
    scene, workdir, timeout_s, bisect, keep = args
    return sweep_scene(scene, Path(workdir), timeout_s, bisect, keep)


# --- report ----------------------------------------------------------------------------------------

SCENE_COLUMNS = [
    "scene",
    "particles",
    "layers",
    "diameter_m",
    "youngs_modulus_pa",
    "kn_factor",
    "sigma_max_pa",
    "cone_speed_m_s",
    "duration_s",
    "dt_auto_s",
    "governing",
    "critical_s",
    "bond_lattice_s",
    "hertz_contact_s",
    "combined_s",
    "stable_factor",
    "limit_factor",
    "limit_dt_s",
    "margin",
    "auto_status",
    "auto_broken",
    "passed",
    "flags",
    "errors",
    "wall_s",
]


def write_csv(results: list[SceneResult], out: Path) -> None:
    with (out / "stability.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(SCENE_COLUMNS)
        for r in results:
            d = asdict(r)
            w.writerow([_fmt_csv(d[c]) for c in SCENE_COLUMNS])
    run_cols = list(RunRow.__dataclass_fields__)
    with (out / "stability.runs.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(run_cols)
        for r in results:
            for run in r.runs:
                d = asdict(run)
                w.writerow([_fmt_csv(d[c]) for c in run_cols])


def read_csv(out: Path) -> list[SceneResult]:
    """The results back from ``stability.csv`` and ``stability.runs.csv`` (for --replot)."""

    def conv(cls: type, row: dict[str, str]) -> Any:
        kw: dict[str, Any] = {}
        for name, f in cls.__dataclass_fields__.items():
            if name not in row:
                continue
            v, t = row[name], str(f.type)
            if t == "float":
                kw[name] = float(v)
            elif t == "int":
                kw[name] = int(v)
            elif t == "bool":
                kw[name] = v == "True"
            else:
                kw[name] = v
        return cls(**kw)

    with (out / "stability.runs.csv").open() as f:
        runs = [conv(RunRow, row) for row in csv.DictReader(f)]
    with (out / "stability.csv").open() as f:
        results = [conv(SceneResult, row) for row in csv.DictReader(f)]
    for r in results:
        r.runs = [run for run in runs if run.scene == f"stability-{r.scene}"]
    return results


def _fmt_csv(v: Any) -> Any:
    if isinstance(v, float):
        return f"{v:.6g}"
    return v


def plot(results: list[SceneResult], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2, ax3) = plt.subplots(1, 3, figsize=(17, 5))
    colors = {1: "tab:blue", 2: "tab:orange", 3: "tab:green"}
    for r in results:
        for run in r.runs:
            marker = {"stable": "o", "unstable": "x", "error": "s"}[run.status]
            face = colors[r.layers] if run.status != "stable" or not run.sanity else "red"
            ax1.scatter(
                int(r.scene[1:]),
                run.factor,
                marker=marker,
                c=face if marker == "x" else "none",
                edgecolors=face if marker != "x" else None,
                s=40,
            )
    ax1.axhline(1.0, color="k", lw=0.8)
    ax1.axhline(TARGET_MARGIN, color="r", lw=0.8, ls="--", label=f"target: limit <= {TARGET_MARGIN:g} x auto")
    ax1.axhline(
        1.0 / AUTO_DT_SAFETY, color="grey", lw=0.8, ls=":", label="governing critical bound (auto / 0.5)"
    )
    ax1.set_xlabel("scene index")
    ax1.set_ylabel("dt / auto dt")
    ax1.set_title("runs: o stable, x unstable (guard stopped), square other error")
    for layers, c in colors.items():
        ax1.scatter([], [], marker="o", edgecolors=c, c="none", label=f"{layers} layer(s)")
    ax1.legend(fontsize=8, loc="upper left")
    ax1.set_yscale("log")
    ax1.set_yticks([0.25, 0.5, 0.75, 1, 1.5, 2, 3, 4, 6, 8])
    ax1.get_yaxis().set_major_formatter(matplotlib.ticker.ScalarFormatter())
    ax1.get_yaxis().set_minor_formatter(matplotlib.ticker.NullFormatter())

    for r in results:
        if not math.isfinite(r.limit_dt_s):
            continue
        ax2.scatter(
            r.critical_s,
            r.limit_dt_s,
            c=colors[r.layers],
            marker="o" if r.governing == "bond_lattice" else "^",
        )
    lims = [min(r.dt_auto_s for r in results) * 0.7, max(r.dt_auto_s for r in results) * 8]
    x = np.array(lims)
    ax2.plot(x, x, "k-", lw=0.8, label="limit = governing bound")
    ax2.plot(x, AUTO_SAFETY * x, "k:", lw=0.8, label="auto = 0.5 x bound")
    ax2.plot(x, TARGET_MARGIN * AUTO_SAFETY * x, "r--", lw=0.8, label="3 x auto")
    ax2.scatter([], [], c="k", marker="o", label="bond_lattice governs")
    ax2.scatter([], [], c="k", marker="^", label="hertz_contact governs")
    ax2.set_xscale("log")
    ax2.set_yscale("log")
    ax2.set_xlabel("governing critical bound, s")
    ax2.set_ylabel("empirical limit (first unstable dt), s")
    ax2.set_title("empirical limit vs predicted bound")
    ax2.legend(fontsize=8)

    for r in results:
        x = r.combined_s / r.critical_s
        if math.isfinite(r.limit_factor):
            lo = r.stable_factor * AUTO_SAFETY if math.isfinite(r.stable_factor) else 0.0
            hi = r.limit_factor * AUTO_SAFETY
            ax3.plot([x, x], [lo, hi], c=colors[r.layers], lw=2, alpha=0.6)
            ax3.scatter(x, hi, c=colors[r.layers], marker="x")
    ax3.plot([0.6, 1.05], [0.6, 1.05], "k-", lw=0.8, label="limit = combined bound")
    ax3.axhline(AUTO_SAFETY, color="k", ls=":", lw=0.8, label="auto")
    ax3.set_xlabel("combined bound / governing bound  (1/sqrt(1/bond^2 + 1/hertz^2))")
    ax3.set_ylabel("dt / governing bound: last stable (bar) to first unstable (x)")
    ax3.set_title("bonds and contacts in parallel")
    ax3.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "stability.png", dpi=120)
    plt.close(fig)


AUTO_SAFETY = AUTO_DT_SAFETY


def _shown_args(argv: list[str]) -> list[str]:
    """The command line for the report, without --out and --note (where it ran, not what)."""
    out, skip = [], False
    for a in argv:
        if skip:
            skip = False
        elif a in ("--out", "--note"):
            skip = True
        elif not a.startswith(("--out=", "--note=")):
            out.append(a)
    return out


def _engine_note() -> str:
    """Which engine ran: the repository's commit and whether engine/ had local changes."""
    commit = git_commit("engine")
    if commit == "unknown":
        return "engine commit unknown (not a git checkout)"
    changed = " with local changes in engine/" if commit.endswith("-dirty") else ""
    return f"engine at commit {commit.removesuffix('-dirty')}{changed}"


def write_md(
    results: list[SceneResult], out: Path, argv: list[str], wall_s: float, workers: int, note: str
) -> None:
    n = len(results)
    auto_ok = sum(r.auto_status == "stable" for r in results)
    within = sum(r.margin <= TARGET_MARGIN for r in results)
    passed = sum(r.passed for r in results)
    margins = [r.margin for r in results if math.isfinite(r.margin)]
    runs = [run for r in results for run in r.runs]
    n_err = sum(run.status == "error" for run in runs)
    n_flag = sum(bool(run.sanity) for run in runs)
    lines = [
        '# Stability stress test of dt = "auto"',
        "",
        "Issue 6: a randomized sweep of small bonded sheets against the moving cone, each run at",
        "dt = f x auto on a ladder of f until the run-time guards first stop it as an instability, then one",
        'bisection. Target: "auto" never unstable and within 3x of the empirical limit.',
        "",
        f"**Result: {passed}/{n} scenes pass.** Auto stable in {auto_ok}/{n}; empirical limit within "
        f"{TARGET_MARGIN:g}x of auto in {within}/{n}"
        + (
            f"; margins {min(margins):.3g}-{max(margins):.3g} (median {np.median(margins):.3g})"
            if margins
            else ""
        )
        + f". {len(runs)} runs, {n_err} failed for a reason other than an instability, {n_flag} completed "
        "runs flagged by the physical cross-check.",
        "",
        "## How to run",
        "",
        "```",
        " ".join([".venv/bin/python bench/bench_stability.py", *argv]),
        "```",
        "",
        f"This table: {n} scenes, {len(runs)} runs, {wall_s / 60:.1f} min wall with {workers} worker(s) on "
        f"{platform.machine()} ({os.cpu_count()} cores shared with other work), {platform.python_version()}; "
        f"`AUTO_DT_SAFETY` = {AUTO_SAFETY:g}; {note}.",
        "",
        "## Scenes",
        "",
        "Each scene is a floating HCP sheet (water, buoyancy, drag and gravity on, as in a real case) of",
        "about 120-600 particles in 1, 2 or 3 layers, its front "
        f"{GAP_TO_CONE_D:g} d from a 52 deg cone moving at the",
        "drawn speed; E (log-uniform 0.3-5 GPa), d (0.3-1.2 m), kn = (0.3-3) E/d (kt = kn),",
        "sigma_max = tau_max (3e4-1e6 Pa), cone speed (0.2-2 m/s). A run lasts `duration` (at least",
        "long enough for the cone to push half a diameter into the ice). Ladder of f: "
        + ", ".join(f"{f:g}" for f in LADDER)
        + ", then one",
        "bisection between the last stable and the first unstable f; where auto itself is unstable, f = "
        + ", ".join(f"{f:g}" for f in BELOW),
        "in turn until one is stable. The sheets are short (6-20 d), so the far-end wall is close behind",
        "them: the cone soon compresses the ice against it, a harsher load than in a long sheet.",
        "",
        "Columns: `auto` the auto dt; `governs` the smallest critical bound (auto = 0.5 x it); `stable f`",
        "the largest f that ran through; `limit f` the smallest f the guards stopped (the empirical",
        "limit is limit f x auto, so the margin is limit f); `pass`: auto stable and margin <= 3;",
        "`comb f`: the bond_lattice and hertz_contact bounds combined as springs in parallel,",
        "1/sqrt(1/dt_bond^2 + 1/dt_hertz^2), in units of auto (a diagnostic, not what auto uses).",
        "",
        "| scene | N | layers | d m | E GPa | kn/(E/d) | sigma kPa | v m/s | auto s | governs "
        "| comb f | stable f | limit f | limit dt s | margin | auto broken | pass |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        lines.append(
            f"| {r.scene} | {r.particles} | {r.layers} | {r.diameter_m:.3g} | "
            f"{r.youngs_modulus_pa / 1e9:.3g} | "
            f"{r.kn_factor:.2f} | {r.sigma_max_pa / 1e3:.3g} | {r.cone_speed_m_s:.2f} | {r.dt_auto_s:.3g} | "
            f"{r.governing} | {r.combined_s / r.dt_auto_s:.3g} | {r.stable_factor:.3g} | "
            f"{r.limit_factor:.3g} | {r.limit_dt_s:.3g} | "
            f"{r.margin:.3g} | {r.auto_broken} | {'yes' if r.passed else '**no**'} |"
        )
    lines += [
        "",
        "![stability](stability.png)",
        "",
        "Left: every run (o ran through, x stopped by a guard as unstable, square another failure; red o:",
        "a run that completed but fails the cross-check). Right: the empirical limit against the governing",
        "bound.",
        "",
        "## Why the runs stopped",
        "",
        "The guard's reason of each scene's first unstable run (engine.guards):",
        "",
    ]
    for r in results:
        first = next(
            (run for run in r.runs if run.status == "unstable" and run.factor == r.limit_factor), None
        )
        if first is not None:
            lines.append(f"- {r.scene} (f = {first.factor:.4g}): {first.reason}")
        else:
            lines.append(f"- {r.scene}: no unstable run up to f = {max(run.factor for run in r.runs):.4g}")
    lines += [
        "",
        "## Cross-check of the runs called stable",
        "",
        "Independently of the guards, every completed run is compared with its scene's f = 1 run (or, where",
        "that was unstable, the smallest stable f): flagged when its highest particle centre over the run",
        "is more than one diameter above the reference's, it broke more than 2x + 20 the bonds, its peak",
        "cone force is over 5x, or its largest bond stretch is over 10x (and above 1e-3). Fracture is",
        "chaotic, so moderate differences are expected.",
        "",
    ]
    flagged = [(r, run) for r in results for run in r.runs if run.sanity]
    if flagged:
        for r, run in flagged:
            lines.append(f"- {r.scene} f = {run.factor:.4g}: {run.sanity}")
    else:
        lines.append("No completed run was flagged.")
    lines += ["", "## Other failures", ""]
    errs = [(r, run) for r in results for run in r.runs if run.status == "error"]
    if errs:
        for r, run in errs:
            lines.append(f"- {r.scene} f = {run.factor:.4g}: {run.reason}")
    else:
        lines.append("None: every run either completed or was stopped by a guard as an instability.")
    lines += [
        "",
        "Per-scene data: `stability.csv`; every run (status, reason, wall time, broken bonds, peak z_max,",
        "peak cone force, peak bond stretch): `stability.runs.csv`.",
        "",
    ]
    (out / "stability.md").write_text("\n".join(lines))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenes", type=int, default=20, help="number of random scenes (default 20)")
    ap.add_argument("--seed", type=int, default=6, help="seed of the draw (default 6)")
    ap.add_argument("--duration", type=float, default=0.8, help="simulated s per run, at least (default 0.8)")
    ap.add_argument("--workers", type=int, default=1, help="scenes run in parallel (default 1)")
    ap.add_argument("--timeout", type=float, default=900.0, help="wall s per run before it is ended")
    ap.add_argument("--no-bisect", action="store_true", help="skip the bisection after the ladder")
    ap.add_argument("--only", nargs="*", default=None, help="run only these scenes (e.g. s03 s07)")
    ap.add_argument("--keep", type=Path, default=None, help="keep the run folders here")
    ap.add_argument("--list", action="store_true", help="print the scenes and their auto dt, run nothing")
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "benchmarks")
    ap.add_argument("--note", default="", help="a line for the report (e.g. which engine commit ran)")
    ap.add_argument("--replot", action="store_true", help="redraw stability.png from the CSVs in --out")
    args = ap.parse_args()
    if args.replot:
        plot(read_csv(args.out), args.out)
        return 0

    scenes = draw_scenes(args.scenes, args.seed, args.duration)
    if args.only:
        scenes = [s for s in scenes if s.name in args.only]
    for s in scenes:
        spec = parse_spec(s.spec)
        der = derive(spec)
        print(
            f"{s.name}: N={sheet_particle_count(spec)} layers={s.layers} d={der.diameter_m:.3g} "
            f"E={s.youngs_modulus_pa:.3g} kn={s.kn_factor:.2f}E/d sigma={s.sigma_max_pa:.3g} "
            f"v={s.cone_speed_m_s:.2f} T={spec.numerics.duration_s:g} auto={der.dt_auto_s:.4g} "
            f"({der.dt_governing}) steps={der.steps}",
            flush=True,
        )
    if args.list:
        return 0
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="rubble-stability-") as tmp:
        workdir = args.keep or Path(tmp)
        workdir.mkdir(parents=True, exist_ok=True)
        jobs = [(s, str(workdir), args.timeout, not args.no_bisect, args.keep is not None) for s in scenes]
        if args.workers > 1:
            with mp.get_context("spawn").Pool(args.workers) as pool:
                results = pool.map(_worker, jobs, chunksize=1)
        else:
            results = [_worker(j) for j in jobs]
    wall = time.monotonic() - t0
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(results, args.out)
    plot(results, args.out)
    argv = _shown_args(sys.argv[1:])
    write_md(results, args.out, argv, wall, args.workers, args.note or _engine_note())
    for r in results:
        print(
            f"{r.scene}: auto={r.dt_auto_s:.4g} ({r.governing}) stable f={r.stable_factor:.3g} "
            f"limit f={r.limit_factor:.3g} margin={r.margin:.3g} pass={r.passed} {r.wall_s:.0f} s"
        )
    print(f"wall {wall:.0f} s; wrote {args.out}/stability.md, .csv, _runs.csv, .png")
    return 0 if all(r.passed for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
