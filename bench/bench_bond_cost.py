#!/usr/bin/env python3
"""Cost of the parallel bonds: time per DEM step, stock LIGGGHTS vs the rubble driver (with bonds).

For each scene (a 1-layer sheet of ~5,700 spheres with d = 1 m and a 3-layer sheet of ~18,000 with
d = 0.38 m, both floating against the moving 52/78 deg cone, see :mod:`decks`) and each rank count it
times three variants of the same deck:

* ``stock``: ``mpirun -np P liggghts -in deck`` on the deck without bonds;
* ``driver-unbonded``: the same deck through the rubble driver (shows the driver itself adds nothing);
* ``bonded``: the driver with one extra ``rubble_bonds ...`` line before the runs (all touching
  neighbours bonded at step 0, Table 2 strengths and stiffnesses ``E/d``).

The deck runs ``warmup`` steps and then ``steps`` steps; the time per step is the measured run's
``Loop time of X on P procs for N steps`` divided by N (so setup, mesh import and bond formation are
excluded). Each variant is repeated ``--repeats`` times, interleaved, and the minimum is kept (least
disturbed by other load on the machine). Target from the issue: bonded <= 1.5x stock (stretch 1.3x).

``--cpu`` also measures CPU time, for a machine shared with other work: the CPU seconds of each run
(all its processes, from ``getrusage``) less those of the same deck with a 1-step timed run (set-up
and warm-up), per timed step, minimum over the repeats. Time slices taken by other processes do not
count there, as they do in the wall-clock 'Loop time' (caches and memory bandwidth are still shared).
On several ranks it includes the time MPI spends polling while it waits.

Writes ``bond_cost.md`` and ``bond_cost.csv`` into ``--out`` (default ``docs/benchmarks``).

Usage::

    .venv/bin/python bench/bench_bond_cost.py [--steps 5000] [--warmup 500] [--ranks 1 2] [--repeats 3]
"""

from __future__ import annotations

import argparse
import re
import shlex
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench.lib.decks import SceneFiles, build_files, deck_text, scene_spec  # noqa: E402
from bench.lib.provenance import bond_batch_build, git_commit, load_average, machine  # noqa: E402
from bench.lib.runs import RunError, Timing, find_driver, run_deck  # noqa: E402
from bench.lib.tables import fmt, write_csv  # noqa: E402
from engine.spec import BOND_PRECISIONS, BONDED_CONTACTS, CaseSpec, derive  # noqa: E402

SCENES = {
    "1-layer d=1m": scene_spec("1-layer d=1m", length_m=100.0, width_m=50.0, layers=1, diameter_m=1.0),
    "3-layer d=0.38m": scene_spec("3-layer d=0.38m", length_m=31.0, width_m=25.0, layers=3, diameter_m=0.38),
}


def bonds_line(spec: CaseSpec, precision: str = "double", contacts: str = "native") -> str:
    """The driver's bond command for ``spec`` (Table 2: sigma = tau = 9e4 Pa, kn = kt = E/d), with
    the bond model in ``precision`` ('double' or 'mixed', numerics.bond_precision) and the bonded
    pairs' contacts by ``contacts`` ('native' or 'liggghts', numerics.bonded_contacts)."""
    k = spec.particles.youngs_modulus_pa / derive(spec).diameter_m
    return (
        f"rubble_bonds sigma_max 9e4 tau_max 9e4 kn {k:.6g} kt {k:.6g} "
        f"lambda 1.0 cutoff 1.1 form_step 0 criterion abs precision {precision} contacts {contacts}"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=5000, help="measured steps per run (default 5000)")
    ap.add_argument("--warmup", type=int, default=500, help="untimed warm-up steps (default 500)")
    ap.add_argument("--ranks", type=int, nargs="+", default=[1, 2], help="MPI rank counts (default 1 2)")
    ap.add_argument("--repeats", type=int, default=3, help="runs per variant, minimum kept (default 3)")
    ap.add_argument("--scenes", nargs="+", default=list(SCENES), choices=list(SCENES))
    ap.add_argument("--liggghts", default=shutil.which("liggghts") or "/usr/bin/liggghts")
    ap.add_argument(
        "--driver", default=None, help="rubble driver binary (default: engine.native.driver_path())"
    )
    ap.add_argument("--no-driver", action="store_true", help="time stock LIGGGHTS only")
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "benchmarks")
    ap.add_argument("--workdir", type=Path, default=None, help="keep decks and logs here (default: temp)")
    ap.add_argument("--timeout", type=float, default=1800.0, help="seconds per run (default 1800)")
    ap.add_argument(
        "--cpu", action="store_true", help="also CPU seconds per step (less set-up), for a shared machine"
    )
    ap.add_argument(
        "--precision",
        choices=BOND_PRECISIONS,
        default="double",
        help="the bond model's arithmetic in the bonded runs (numerics.bond_precision; default double)",
    )
    ap.add_argument(
        "--contacts",
        choices=BONDED_CONTACTS,
        default="native",
        help="who computes the bonded pairs' contacts in the bonded runs (numerics.bonded_contacts; "
        "default native)",
    )
    args = ap.parse_args(argv)

    driver = None if args.no_driver else find_driver(args.driver)
    if not args.no_driver and driver is None:
        print(
            "rubble driver not found (engine.native.driver_path(), build/native/rubble-liggghts): "
            "timing stock LIGGGHTS only",
            file=sys.stderr,
        )
    head = git_commit()  # at the start: other work may commit while the bench runs
    work = args.workdir or Path(tempfile.mkdtemp(prefix="rubble-bench-"))
    work.mkdir(parents=True, exist_ok=True)
    total = args.warmup + args.steps

    rows: list[dict[str, str | int | float | None]] = []
    errors: list[str] = []
    for name in args.scenes:
        spec = SCENES[name]
        sdir = work / re.sub(r"[^A-Za-z0-9]+", "_", name).strip("_")
        files: SceneFiles = build_files(spec, sdir, run_steps=total, name=name)
        plain = sdir / "stock.in"
        plain.write_text(deck_text(files, args.warmup, args.steps))
        bonded = sdir / "bonded.in"
        bonded.write_text(
            deck_text(
                files,
                args.warmup,
                args.steps,
                bonds_line=bonds_line(spec, args.precision, args.contacts),
            )
        )
        # --cpu: the same decks with a 1-step timed run (their CPU time is set-up and warm-up).
        plain1 = sdir / "stock-1step.in"
        plain1.write_text(deck_text(files, args.warmup, 1))
        bonded1 = sdir / "bonded-1step.in"
        bonded1.write_text(
            deck_text(files, args.warmup, 1, bonds_line=bonds_line(spec, args.precision, args.contacts))
        )
        for ranks in args.ranks:
            variants: dict[str, tuple[Path | str, Path, str]] = {"stock": (args.liggghts, plain, "none")}
            if driver is not None:
                variants["driver-unbonded"] = (driver, plain, "log.lammps")
                variants["bonded"] = (driver, bonded, "log.lammps")
            if args.cpu:
                variants["stock-1step"] = (args.liggghts, plain1, "none")
                if driver is not None:
                    variants["bonded-1step"] = (driver, bonded1, "log.lammps")
            best: dict[str, Timing] = {}
            best_cpu: dict[str, float] = {}
            # Every repeat's time per step: a repeat's stock and bonded runs follow each other within
            # seconds, so their ratio cancels most of a shared host's slow drifts in speed.
            per_rep: dict[str, list[float]] = {}
            for rep in range(args.repeats):
                for vname, (exe, deck, log) in variants.items():
                    if vname in best and best[vname].seconds_per_step < 0:
                        continue
                    rdir = sdir / f"np{ranks}" / f"{vname}-{rep}"
                    try:
                        t = run_deck(exe, deck, ranks, rdir, log, args.timeout)
                    except (RunError, subprocess.TimeoutExpired) as exc:
                        msg = f"[{name}, {ranks} ranks, {vname}] {exc}"
                        print(msg, file=sys.stderr)
                        errors.append(msg)
                        best[vname] = Timing(-1.0, 0, 0, 0.0)
                        continue
                    per_rep.setdefault(vname, []).append(t.seconds_per_step)
                    if vname not in best or t.seconds_per_step < best[vname].seconds_per_step:
                        best[vname] = t
                    best_cpu[vname] = min(best_cpu.get(vname, t.cpu_s), t.cpu_s)
                    print(
                        f"{name:18s} np={ranks} {vname:16s} rep {rep}: {t.seconds_per_step:.4e} s/step "
                        f"({t.atoms} atoms, wall {t.wall_s:.1f} s, CPU {t.cpu_s:.1f} s)",
                        flush=True,
                    )

            def sps(v: str, best: dict[str, Timing] = best) -> float | None:
                t = best.get(v)
                return None if t is None or t.seconds_per_step < 0 else t.seconds_per_step

            def cpu_step(
                v: str, base: str, best: dict[str, Timing] = best, best_cpu: dict[str, float] = best_cpu
            ) -> float | None:
                if v not in best_cpu or base not in best_cpu or best[v].seconds_per_step < 0:
                    return None
                if best[base].seconds_per_step < 0:
                    return None
                return (best_cpu[v] - best_cpu[base]) / (args.steps - 1)

            stock, unb, bnd = sps("stock"), sps("driver-unbonded"), sps("bonded")
            cpu_stock = cpu_step("stock", "stock-1step") if args.cpu else None
            cpu_bnd = cpu_step("bonded", "bonded-1step") if args.cpu else None
            cpu_cols = {}
            if args.cpu:
                cpu_cols = {
                    "cpu_s_per_step_stock": cpu_stock,
                    "cpu_s_per_step_bonded": cpu_bnd,
                    "cpu_ratio_bonded_over_stock": None
                    if cpu_stock is None or cpu_bnd is None
                    else cpu_bnd / cpu_stock,
                }
            stock_reps, bonded_reps = per_rep.get("stock", []), per_rep.get("bonded", [])
            paired = sorted(b / a for a, b in zip(stock_reps, bonded_reps, strict=False))
            rows.append(
                {
                    "scene": name,
                    "particles": files.n_particles,
                    "bonds": files.n_touching_pairs,
                    "ranks": ranks,
                    "stock_s_per_step": stock,
                    "driver_unbonded_s_per_step": unb,
                    "bonded_s_per_step": bnd,
                    "ratio_bonded_over_stock": None if stock is None or bnd is None else bnd / stock,
                    "ratio_unbonded_over_stock": None if stock is None or unb is None else unb / stock,
                    "paired_ratio_median": statistics.median(paired) if paired else None,
                    "paired_ratio_min": paired[0] if paired else None,
                    "paired_ratio_max": paired[-1] if paired else None,
                    "particle_steps_per_s_stock": None if stock is None else files.n_particles / stock,
                    "particle_steps_per_s_bonded": None if bnd is None else files.n_particles / bnd,
                    "extra_ns_per_bond_step": None
                    if stock is None or bnd is None
                    else 1e9 * (bnd - stock) * ranks / files.n_touching_pairs,
                    **cpu_cols,
                }
            )

    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(args.out / "bond_cost.csv", rows)

    header = (
        "| scene | particles | bonds | ranks | stock s/step | driver-unbonded s/step | bonded s/step "
        "| bonded/stock | driver-unbonded/stock | particle-steps/s stock | particle-steps/s bonded "
        "| extra ns per bond-step (x ranks) |"
    )
    table = [header, "|" + "---|" * 12]
    formats = [
        ("scene", "s"),
        ("particles", "d"),
        ("bonds", "d"),
        ("ranks", "d"),
        ("stock_s_per_step", ".3e"),
        ("driver_unbonded_s_per_step", ".3e"),
        ("bonded_s_per_step", ".3e"),
        ("ratio_bonded_over_stock", ".2f"),
        ("ratio_unbonded_over_stock", ".2f"),
        ("particle_steps_per_s_stock", ".3g"),
        ("particle_steps_per_s_bonded", ".3g"),
        ("extra_ns_per_bond_step", ".0f"),
    ]
    for r in rows:
        table.append("| " + " | ".join(fmt(r[key], spec) for key, spec in formats) + " |")
    paired_table = [
        "",
        "Bonded/stock of each repeat (its bonded run over its stock run, seconds apart; "
        f"{args.repeats} repeats): median and range.",
        "",
        "| scene | ranks | median bonded/stock | lowest | highest |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        paired_table.append(
            f"| {r['scene']} | {r['ranks']} | {fmt(r['paired_ratio_median'], '.2f')} | "
            f"{fmt(r['paired_ratio_min'], '.2f')} | {fmt(r['paired_ratio_max'], '.2f')} |"
        )
    table += paired_table
    cpu_table: list[str] = []
    if args.cpu:
        cpu_table = [
            "CPU time per timed step (`--cpu`: CPU seconds of the run less those of its 1-step deck, over "
            f"{args.steps - 1} steps, minimum of {args.repeats}; all ranks together):",
            "",
            "| scene | ranks | stock CPU s/step | bonded CPU s/step | bonded/stock (CPU) |",
            "|---|---|---|---|---|",
        ]
        for r in rows:
            cpu_table.append(
                f"| {r['scene']} | {r['ranks']} | {fmt(r['cpu_s_per_step_stock'])} | "
                f"{fmt(r['cpu_s_per_step_bonded'])} | {fmt(r['cpu_ratio_bonded_over_stock'], '.2f')} |"
            )
        cpu_table.append("")
    cmdline = "python bench/bench_bond_cost.py " + shlex.join(argv if argv is not None else sys.argv[1:])
    md = [
        "# Bond cost: stock LIGGGHTS vs the rubble driver",
        "",
        f"Command: `{cmdline.strip()}`",
        "",
        f"Machine: {machine()}, load average {load_average()} "
        f"(at the end of the run); bond batch build `{bond_batch_build(driver) if driver else 'n/a'}`.",
        f"LIGGGHTS: `{args.liggghts}`; driver: `{driver if driver else 'not available'}`; "
        f"repository at `{head}` (at the start).",
        f"Each run: {args.warmup} warm-up steps, then {args.steps} timed steps at dt = 1e-5 s "
        f"(LIGGGHTS 'Loop time' of the timed run / steps); minimum of {args.repeats} interleaved repeats.",
        "Scene: floating HCP sheet (gravity, buoyancy, Stokes drag), 52/78 deg 12-facet cone moving +x at "
        "0.5 m/s, side and far-end walls, `hertz/stiffness` contacts. Bonded adds, before the runs:",
        *[f"- {n}: `{bonds_line(SCENES[n], args.precision, args.contacts)}`" for n in args.scenes],
        "",
        "Target: bonded/stock <= 1.5 (stretch 1.3).",
        "",
        *table,
        "",
        *cpu_table,
    ]
    if errors:
        md += ["## Errors", "", "```", *[e[:2000] for e in errors], "```", ""]
    (args.out / "bond_cost.md").write_text("\n".join(md))
    print("\n".join(table))
    if cpu_table:
        print("\n".join(cpu_table))
    print(f"\nwrote {args.out / 'bond_cost.md'} and bond_cost.csv; decks and logs in {work}")
    return 1 if errors else 0


if __name__ == "__main__":
    raise SystemExit(main())
