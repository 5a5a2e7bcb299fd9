#!/usr/bin/env python3
"""Energy check of the bonded lattice at dt = "auto" (issue 6).

A free, undamped bonded HCP sheet (no water, no gravity, no walls, no cone) starts with small random
velocities and spins and runs under ``fix nve/sphere`` with the native parallel bonds (damping 0,
strengths so high that nothing breaks). The lattice is built with its neighbours 2 % apart (centre
distance 1.02 d, below the bonds' cutoff of 1.1 d), so the Hertz contacts never touch: the only forces
are the bonds' and the total energy

    E = sum 1/2 m v^2 + sum 1/2 I w^2 + bond strain energy

(``compute ke``, ``compute erotate/sphere`` and the ``energy`` column of the bond statistics, the
elastic energy of the stored bond state, docs/native.md "Outputs") is a constant of the motion.
Velocity Verlet does not conserve it exactly: the error oscillates with an amplitude that shrinks as
dt^2 and should not grow (no drift) while dt is below the stable limit.

For each sheet (1 and 3 layers) the run is repeated at dt = f x auto (``engine.spec.derive`` of the
same sheet as a case: 0.5 x the smallest critical step or the bond_breaks accuracy limit, whichever is
smaller) over the same simulated time (``--steps``
steps of the auto dt), and reports

* ``max dev``: max |E - E0| / E0 over the run, E0 the initial (all kinetic) energy;
* ``offset``: the mean of E over the second half of the run / E0 - 1;
* ``drift``: the trend of E over the second half (a linear fit) times the run's duration, / E0.

Two starts: random velocities and spins on every particle (every mode excited, the worst case) and a
smooth mix of long waves.

Writes ``energy.md``, ``energy.csv`` and ``energy.png`` into ``--out`` (default ``docs/benchmarks``).

Usage::

    .venv/bin/python bench/bench_energy.py [--steps 20000] [--factors 0.1 0.25 ...] [--out docs/benchmarks]
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import platform
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench.lib.provenance import git_commit  # noqa: E402
from engine import deck as dk  # noqa: E402
from engine import native, physics, timestep  # noqa: E402
from engine.scene.datafile import box_around, write_granular_data  # noqa: E402
from engine.scene.hcp import hcp_sheet  # noqa: E402
from engine.spec import AUTO_DT_SAFETY, derive, parse_spec  # noqa: E402

FACTORS = (0.1, 0.25, 0.5, 1.0, 2.0, 4.0)
"""Multiples of auto, run on every sheet; :data:`CRITICAL_FRACTIONS` add the steps about the lattice's
critical step."""
CRITICAL_FRACTIONS = (0.6, 0.8, 0.9, 0.94, 1.0, 1.06)
"""Multiples of the sheet's ``bond_lattice`` critical step also run (as f = this x critical / auto,
rounded to 3 digits): where the sheet should first fail, whatever fraction of it auto is."""
GAP = 1.02  # centre distance / d: neighbours bonded (cutoff 1.1) but never in contact
V0_M_S = 1e-3  # rms of the initial velocity components
INITS = ("noise", "smooth")
"""Initial velocities: ``noise``, independent random velocities and spins for every particle (every
mode of the lattice, the highest included, gets its share: the worst case for Verlet's energy error);
``smooth``, a random mix of long waves (wavelengths of at least a quarter of the sheet) and no spins,
the kind of motion a rubbling sheet carries."""
TOLERANCE_DRIFT = 1e-3
"""Stated tolerance at auto: the secular drift of E over the run, |drift| / E0."""


@dataclass(frozen=True)
class Sheet:
    name: str
    layers: int
    length_m: float
    width_m: float
    thickness_m: float = 1.0
    youngs_modulus_pa: float = 1e9


SHEETS = (
    Sheet("1 layer, d = 1 m", 1, 14.0, 10.0),
    Sheet("3 layers, d = 0.38 m", 3, 6.0, 4.0),
)


@dataclass
class Row:
    sheet: str
    layers: int
    init: str
    particles: int
    bonds: int
    factor: float
    dt_s: float
    steps: int
    e0_j: float
    max_rel_dev: float  # max |E - E0| / E0 over the run
    offset_rel: float  # mean E over the second half / E0 - 1
    drift_rel: float  # trend of E over the second half (linear fit) x the run's duration / E0
    bond_share: float  # mean bond strain energy over the second half / E0 (equipartition: about 1/2)
    status: str
    wall_s: float


def initial_velocities(
    pos: np.ndarray, r: float, init: str, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    n = pos.shape[0]
    if init == "noise":
        v = rng.normal(0.0, V0_M_S, size=(n, 3))
        w = rng.normal(0.0, V0_M_S / r, size=(n, 3))
    elif init == "smooth":
        span = pos.max(axis=0) - pos.min(axis=0)
        x = (pos - pos.min(axis=0)) / np.maximum(span, 1e-9)
        v = np.zeros((n, 3))
        for _ in range(6):
            kx, ky = rng.integers(0, 5, size=2)
            phase = rng.uniform(0, 2 * np.pi, size=3)
            amp = rng.normal(0.0, 1.0, size=3)
            for c in range(3):
                v[:, c] += amp[c] * np.cos(np.pi * (kx * x[:, 0] + ky * x[:, 1]) + phase[c])
        v *= V0_M_S / np.sqrt((v * v).mean())
        w = np.zeros((n, 3))
    else:
        raise ValueError(f"unknown init {init!r}")
    v -= v.mean(axis=0)  # no net momentum: all of E0 is internal
    return v, w


def case_of(sheet: Sheet) -> dict:
    """The same sheet as a case spec (dry, for its auto dt): what "auto" means for this lattice."""
    return {
        "name": "energy",
        "sheet": {
            "length_m": sheet.length_m,
            "width_m": sheet.width_m + 20.0,  # room for the (unused) cone beside it
            "thickness_m": sheet.thickness_m,
            "layers": sheet.layers,
        },
        "particles": {"youngs_modulus_pa": sheet.youngs_modulus_pa},
        "water": {"enabled": False},
        "bonds": {"sigma_max_pa": 1e20, "tau_max_pa": 1e20, "damping": 0.0},
        "numerics": {"dt_s": "auto"},
    }


def write_deck(
    sheet: Sheet, init: str, dt_s: float, steps: int, every: int, folder: Path, seed: int
) -> tuple[int, int, float]:
    """The data file and the deck of one run; returns (particles, bonds, E0 in J).

    E0 is the initial kinetic energy (translation and rotation, I = 0.4 m r^2 as LIGGGHTS' spheres);
    the bonds form at step 0 unstrained, so it is the total energy."""
    spec = parse_spec(case_of(sheet))
    der = derive(spec)
    d, r = der.diameter_m, der.radius_m
    # the lattice of spheres GAP x d apart, with spheres of diameter d
    pos = hcp_sheet(sheet.length_m, sheet.width_m, layers=sheet.layers, diameter_m=GAP * d)
    n = pos.shape[0]
    m = physics.sphere_mass(d, spec.particles.density_kg_m3)
    rng = np.random.default_rng(seed)
    v, w = initial_velocities(pos, r, init, rng)
    box = box_around(pos, r, margin=2.0 * d)
    write_granular_data(folder / "sheet.data", pos, d, spec.particles.density_kg_m3, box, 1, 2, v, w)
    from scipy.spatial import cKDTree

    n_bonds = len(cKDTree(pos).query_pairs(1.1 * d))

    deck = dk.Deck(f"energy check: {sheet.name}, free undamped bonded sheet")
    dk.header(deck)
    dk.read_data(deck, "sheet.data")
    dk.neighbor(deck, 0.3 * d)
    dk.contact_model(deck, dk.ContactMaterial(youngs_modulus_pa=sheet.youngs_modulus_pa), r, 900.0, 1.0)
    dk.timestep(deck, dt_s)
    deck.add(
        "Integrate translation and rotation; no gravity, water or walls.", "fix integrate all nve/sphere"
    )
    dk.bonds(
        deck,
        dk.BondModel(
            kn_pa_m=der.kn_pa_m,
            kt_pa_m=der.kt_pa_m,
            sigma_max_pa=1e20,
            tau_max_pa=1e20,
            damping=0.0,
            max_stretch=0.5,
        ),
    )
    deck.add(
        "Kinetic energies every chunk (15 digits), next to the bond statistics' strain energy.",
        "compute kt all ke",
        "compute kr all erotate/sphere",
        "variable e_step equal step",
        "variable e_kt equal c_kt",
        "variable e_kr equal c_kr",
        f'fix energy all print {int(every)} "${{e_step}} ${{e_kt}} ${{e_kr}}" file energy.txt screen no '
        'title "step ke_trans ke_rot"',
        f"thermo {int(every) * 100}",
        "thermo_style custom step atoms c_kt c_kr",
        "thermo_modify lost error",
    )
    deck.add(
        "Run in chunks: the bond statistics after each.", f"rubble_run steps {int(steps)} every {int(every)}"
    )
    deck.write(folder / "in.energy")
    e0 = 0.5 * m * float((v * v).sum()) + 0.5 * 0.4 * m * r * r * float((w * w).sum())
    return n, n_bonds, e0


def _table(path: Path) -> np.ndarray:
    rows = []
    for ln in path.read_text().splitlines():
        w = ln.split()
        if w and w[0].isdigit():
            rows.append([float(x) for x in w])
    return np.array(rows)


def run_one(
    sheet: Sheet, init: str, factor: float, steps_auto: int, samples: int, seed: int, work: Path
) -> tuple[Row, np.ndarray]:
    """One run; the row and the (time s, (E - E0) / E0) trace."""
    der = derive(parse_spec(case_of(sheet)))
    # rounded: the auto dt differs in its last bits between processes (ARPACK's random start vector)
    dt = factor * float(f"{der.dt_auto_s:.12g}")
    steps = max(samples, int(round(steps_auto / factor)))
    every = max(1, steps // samples)
    steps = every * (steps // every)
    folder = work / f"L{sheet.layers}_{init}_f{factor:g}"
    folder.mkdir(parents=True, exist_ok=True)
    n, n_bonds, e0 = write_deck(sheet, init, dt, steps, every, folder, seed)
    t0 = time.monotonic()
    res = native.launch(folder / "in.energy", cwd=folder, log_name="log.energy", timeout_s=1800)
    wall = time.monotonic() - t0
    status = "ok" if res.ok else f"failed: {native.failure_reason(res)}"
    ke = _table(folder / "energy.txt") if (folder / "energy.txt").is_file() else np.zeros((0, 3))
    bonds = _table(folder / "bonds.txt") if (folder / "bonds.txt").is_file() else np.zeros((0, 9))
    kin = {int(row[0]): row[1] + row[2] for row in ke}
    strain_at = {int(row[0]): (row[6], row[3]) for row in bonds}
    common = sorted(set(kin) & set(strain_at))
    nan = math.nan
    if not common:
        row = Row(sheet.name, sheet.layers, init, n, n_bonds, factor, dt, steps, e0, nan, nan, nan, nan,
                  status if not res.ok else "no energy output", wall)  # fmt: skip
        return row, np.zeros((0, 2))
    # step 0: all kinetic (the bonds form unstrained), E0 from the data file's velocities
    st = np.array([0, *common], dtype=float)
    strain = np.array([0.0, *(strain_at[k][0] for k in common)])
    e = np.array([e0, *(kin[k] + strain_at[k][0] for k in common)])
    broken = max(strain_at[k][1] for k in common)
    t = st * dt
    half = t >= 0.5 * t[-1]
    slope = np.polyfit(t[half], e[half], 1)[0] if half.sum() > 2 else nan
    if res.ok and broken > 0:
        status = f"{int(broken)} bonds broke"
    if res.ok and common[-1] != steps:
        status = f"ended at step {common[-1]}"
    row = Row(
        sheet.name,
        sheet.layers,
        init,
        n,
        n_bonds,
        factor,
        dt,
        steps,
        e0,
        float(np.max(np.abs(e - e0)) / e0),
        float(e[half].mean() / e0 - 1.0),
        float(slope * t[-1] / e0),
        float(strain[half].mean() / e0),
        status,
        wall,
    )
    return row, np.c_[t, e / e0 - 1.0]


def plot(rows: list[Row], out: Path, traces: dict[str, np.ndarray]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2, ax3) = plt.subplots(1, 3, figsize=(17, 5))
    colors = {SHEETS[0].name: "tab:blue", SHEETS[1].name: "tab:green"}
    styles = {"noise": "-", "smooth": "--"}
    for sheet in SHEETS:
        c = colors[sheet.name]
        for init in INITS:
            rs = [r for r in rows if r.sheet == sheet.name and r.init == init and r.status == "ok"]
            if not rs:
                continue
            f = np.array([r.factor for r in rs])
            label = f"{sheet.name}, {init}"
            ax1.loglog(f, [r.max_rel_dev for r in rs], "o" + styles[init], c=c, label=label)
            ax2.loglog(f, [max(abs(r.drift_rel), 1e-12) for r in rs], "s" + styles[init], c=c, label=label)
            for r in rows:
                if r.sheet == sheet.name and r.init == init and r.status != "ok":
                    ax1.axvline(r.factor, c=c, ls=":", lw=1)
                    ax2.axvline(r.factor, c=c, ls=":", lw=1)
    ref = [r.max_rel_dev for r in rows if r.factor == 1.0 and r.status == "ok" and r.init == "noise"]
    if ref:
        f = np.array([0.1, 2.0])
        ax1.loglog(f, max(ref) * f**2, "k:", lw=0.8, label="~ dt^2")
    for ax in (ax1, ax2):
        ax.axvline(1.0, c="k", lw=0.8)
        ax.set_xlabel("dt / auto dt")
    ax2.axhline(TOLERANCE_DRIFT, c="r", ls="--", lw=0.8, label=f"tolerance {TOLERANCE_DRIFT:g}")
    ax1.set_ylabel("max |E - E0| / E0 over the run")
    ax1.set_title("energy error (bounded oscillation) vs dt")
    ax2.set_ylabel("|drift| / E0 (trend of the 2nd half x run time)")
    ax2.set_title("secular drift vs dt (dotted vertical: failed run)")
    ax1.legend(fontsize=7)
    ax2.legend(fontsize=7)
    for label, tr in traces.items():
        ax3.plot(tr[:, 0], tr[:, 1], lw=0.7, label=label)
    ax3.set_xlabel("time, s")
    ax3.set_ylabel("(E - E0) / E0")
    ax3.set_title("total energy over the run, noise start")
    ax3.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "energy.png", dpi=120)
    plt.close(fig)


def write_md(
    rows: list[Row],
    out: Path,
    argv: list[str],
    wall_s: float,
    steps_auto: int,
    note: str,
    critical_over_auto: dict[str, float],
) -> None:
    """energy.md; ``critical_over_auto``: each sheet's bond_lattice critical step / its auto."""
    auto_by_critical = math.pi / timestep.BOND_STEPS_PER_PERIOD
    critical_note = ", ".join(f"{v:.3g} x auto on the {k} sheet" for k, v in critical_over_auto.items())
    lines = [
        '# Energy check: an undamped bonded lattice at dt = "auto"',
        "",
        "A free bonded HCP sheet (no water, gravity, walls or cone; bond damping 0; strengths 1e20 Pa so no",
        f"bond breaks; neighbours {GAP:g} d apart so contacts never touch) starts moving and runs under",
        "`fix nve/sphere` with the native parallel bonds. Total energy E = translational + rotational",
        "kinetic energy + bond strain energy (the bond statistics' `energy`); E0 is the initial kinetic",
        "energy (the bonds form unstrained). Two starts: `noise`, independent random velocities (rms "
        f"{V0_M_S:g} m/s",
        f"per component) and spins (rms {V0_M_S:g}/r rad/s) on every particle, which puts energy into every",
        "mode including the highest (the worst case); `smooth`, a random mix of long waves (wavelengths of",
        "a quarter of the sheet or more, no spins). Each run covers the same simulated time, "
        f"{steps_auto} steps",
        "of the auto dt; dt = f x auto, auto as `engine.spec.derive` gives it for the same sheet as a",
        f"(dry) case: {AUTO_DT_SAFETY:g} x the smallest critical step, or the `bond_breaks` accuracy limit",
        f"where that is smaller (it is, for bonded sheets: pi / {timestep.BOND_STEPS_PER_PERIOD} = "
        f"{auto_by_critical:.3g} of the bonds-and-contacts critical step).",
        "",
        "Measures: `max dev` = max |E - E0| / E0 over the run (velocity Verlet's bounded energy",
        "oscillation, which shrinks as dt^2); `offset` = mean E over the second half / E0 - 1; `drift` = the",
        "trend of E over the second half (linear fit) times the run's duration, / E0 (a secular gain or",
        "loss; zero for a conservative, stable integration).",
        "",
    ]
    at_auto = [r for r in rows if r.factor == 1.0]
    if at_auto:
        worst_drift = max(abs(r.drift_rel) for r in at_auto)
        ok = all(r.status == "ok" for r in at_auto) and worst_drift < TOLERANCE_DRIFT
        dev = {
            init: max((r.max_rel_dev for r in at_auto if r.init == init), default=math.nan) for init in INITS
        }
        lines += [
            f"**At auto: |drift| / E0 <= {worst_drift:.1e} over {steps_auto} steps (tolerance "
            f"{TOLERANCE_DRIFT:g}: {'met' if ok else 'NOT met'}); the bounded oscillation "
            "max |E - E0| / E0 is " + ", ".join(f"{dev[i]:.2g} ({i} start)" for i in INITS) + ".**",
            "",
        ]
    unstable = sorted({r.factor for r in rows if r.status != "ok"})
    if unstable:
        lines += [f"Runs that failed: f = {', '.join(f'{f:g}' for f in unstable)} (see the table).", ""]
    lines += [
        "## How to run",
        "",
        "```",
        " ".join([".venv/bin/python bench/bench_energy.py", *argv]),
        "```",
        "",
        f"{wall_s:.0f} s wall on {platform.machine()} ({os.cpu_count()} cores shared with other work), "
        f"one rank; {note}.",
        "",
        "| sheet | start | N | bonds | f | dt s | steps | E0 J | max dev | offset | drift | strain/E0 | "
        "status | wall s |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        head = (
            f"| {r.sheet} | {r.init} | {r.particles} | {r.bonds} | {r.factor:g} | {r.dt_s:.3g} | {r.steps} | "
        )
        if r.status == "ok":
            lines.append(
                head + f"{r.e0_j:.3g} | {r.max_rel_dev:.2e} | {r.offset_rel:+.2e} | {r.drift_rel:+.2e} | "
                f"{r.bond_share:.2f} | ok | {r.wall_s:.1f} |"
            )
        else:
            status = r.status.replace("failed: LIGGGHTS: rubble_bonds: ", "stopped: ").split(" (")[0]
            status = status.split(": unstable time step")[0].replace("|", "/")
            lines.append(head + f"{r.e0_j:.3g} | - | - | - | - | {status} | {r.wall_s:.1f} |")
    lines += [
        "",
        "`strain/E0`: mean bond strain energy over the second half of the run as a fraction of E0 (about",
        "one half once the kinetic energy has spread over the lattice's modes).",
        "",
        "![energy](energy.png)",
        "",
        "Left: the bounded oscillation against dt (dotted black: dt^2 through the noise start at auto).",
        "Middle: the secular drift (below about 1e-4 it is at the level of the fit's noise: the",
        "oscillation averaged over the samples). Right: E(t) for the noise start at f = 0.5, 1 and 2.",
        "Dotted verticals: runs that failed. The bonded lattice's own critical step (the `bond_lattice`",
        f"bound) is {critical_note}: where these sheets should first fail.",
        "",
    ]
    (out / "energy.md").write_text("\n".join(lines))


def factors_for(critical_over_auto: float) -> list[float]:
    """:data:`FACTORS`, then the multiples of auto at :data:`CRITICAL_FRACTIONS` of the critical step."""
    near = [float(f"{c * critical_over_auto:.3g}") for c in CRITICAL_FRACTIONS]
    return sorted({*FACTORS, *near})


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=20000, help="steps at the auto dt (the run's length)")
    ap.add_argument("--samples", type=int, default=500, help="energy samples per run")
    ap.add_argument(
        "--factors", type=float, nargs="*", default=None, help="default: FACTORS and the critical's"
    )
    ap.add_argument("--seed", type=int, default=6)
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "benchmarks")
    ap.add_argument("--note", default="", help="a line for the report (e.g. which engine commit ran)")
    args = ap.parse_args()
    commit = git_commit()  # before the outputs in docs/ are rewritten (they are tracked)
    t0 = time.monotonic()
    rows: list[Row] = []
    traces: dict[str, np.ndarray] = {}
    ratios: dict[str, float] = {}
    with tempfile.TemporaryDirectory(prefix="rubble-energy-") as tmp:
        for sheet in SHEETS:
            der = derive(parse_spec(case_of(sheet)))
            print(f"{sheet.name}: auto {der.dt_auto_s:.4g} s ({der.dt_governing})", flush=True)
            ratios[sheet.name] = der.dt_bounds_s["bond_lattice"] / der.dt_auto_s
            factors = args.factors or factors_for(ratios[sheet.name])
            for init in INITS:
                for f in factors:
                    row, trace = run_one(sheet, init, f, args.steps, args.samples, args.seed, Path(tmp))
                    rows.append(row)
                    print(
                        f"  {init:<6} f={f:<5g} dt={row.dt_s:.4g} steps={row.steps} "
                        f"max={row.max_rel_dev:.3e} offset={row.offset_rel:+.3e} drift={row.drift_rel:+.3e} "
                        f"strain/E0={row.bond_share:.2f} {row.status} {row.wall_s:.1f} s",
                        flush=True,
                    )
                    if init == "noise" and f in (0.5, 1.0, 2.0) and len(trace):
                        traces[f"{sheet.name}, f = {f:g}"] = trace
    wall = time.monotonic() - t0
    args.out.mkdir(parents=True, exist_ok=True)
    with (args.out / "energy.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        cols = list(Row.__dataclass_fields__)
        w.writerow(cols)
        for r in rows:
            d = asdict(r)
            w.writerow([f"{d[c]:.6g}" if isinstance(d[c], float) else d[c] for c in cols])
    plot(rows, args.out, traces)
    shown: list[str] = []
    skip = False
    for a in sys.argv[1:]:
        if skip:
            skip = False
        elif a in ("--out", "--note"):
            skip = True
        else:
            shown.append(a)
    write_md(rows, args.out, shown, wall, args.steps, args.note or f"engine commit {commit}", ratios)
    print(f"wall {wall:.0f} s; wrote {args.out}/energy.md, .csv, .png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
