#!/usr/bin/env python3
"""Cost of the parallel bonds along a run: bonded against stock LIGGGHTS from the same states of T61.

bench_bond_cost.py times the intact sheet at the start of a run, where every particle has its
bonds and few contacts. As the cone advances, bonds break and the pile adds contacts, so the bonds'
share of the work changes. This benchmark measures it on the states a real run passes through:

1. It runs T61 (dt ``--dt``, ranks auto, no bond frames) in ``--work``/run, stopping at each of
   ``--times`` (s) and keeping the checkpoint of each stop as ``state_T.restart`` (reused when there).
2. For each state it writes two decks from the engine's resume deck: ``bonded`` (as the engine runs
   it, the bond state read back from the checkpoint) and ``stock``, the same without the
   ``rubble_bonds`` line, which stock ``liggghts`` runs. Both differ from the engine's deck in the
   same ways only: the grid is ``processors 1 * 1`` (any rank count), the native Stokes drag is
   stock ``fix viscous`` with gamma = 3 pi mu d, and the guard, metrics, dumps and chunked run are
   left out; the deck runs ``--warmup`` steps and then ``--steps`` steps at the run's dt.
3. It times both on each rank count, ``--repeats`` times interleaved ('Loop time' of the last
   run per step; minimum, and the median of each repeat's own bonded/stock ratio).

The run's mean is Σ bonded / Σ stock over the states: what the bonds cost over the run if each
state stands for an equal share of its steps (equally spaced ``--times`` do).

Writes ``bond_cost_run.md`` and ``bond_cost_run.csv`` into ``--out`` (default docs/benchmarks).

Usage::

    .venv/bin/python bench/bench_bond_cost_run.py [--times 1 25 50 75 100] [--ranks 1 2] [--repeats 3]
"""

from __future__ import annotations

import argparse
import math
import re
import shutil
import statistics
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench.lib.provenance import bond_batch_build, git_commit, load_average, machine  # noqa: E402
from bench.lib.runs import Timing, find_driver, run_deck  # noqa: E402
from bench.lib.tables import fmt, write_csv  # noqa: E402
from engine import deck as dk  # noqa: E402
from engine import presets  # noqa: E402
from engine.run import can_resume, plan_for, run_case  # noqa: E402
from engine.scene.build import build_scene, write_scene  # noqa: E402
from engine.spec import CaseSpec, apply_overrides, derive  # noqa: E402


def case_spec(dt: str, duration_s: float) -> CaseSpec:
    return apply_overrides(
        presets.preset("T61"),
        [
            f"numerics.dt_s={dt}",
            "numerics.ranks=auto",
            f"numerics.duration_s={duration_s:g}",
            "outputs.bond_frames=false",
        ],
    )


def make_states(work: Path, times: list[float], dt: str) -> dict[float, Path]:
    """Run T61 in stages to each of ``times``; the checkpoint of each stage, by its time."""
    folder = work / "run"
    states = {}
    for t in sorted(times):
        state = work / f"state_{t:g}.restart"
        if not state.is_file():
            summary = run_case(case_spec(dt, t), folder, resume=can_resume(folder), collect=False)
            print(f"state t = {t:g} s: {summary.steps} steps, {summary.wall_s:.1f} s", flush=True)
            shutil.copyfile(folder / "checkpoint.restart", state)
        states[t] = state
    return states


def _replace(text: str, pattern: str, repl: str, flags: int = 0) -> str:
    out, n = re.subn(pattern, repl, text, flags=flags)
    if n != 1:
        raise RuntimeError(f"the engine's resume deck no longer matches {pattern!r} ({n} matches)")
    return out


def state_decks(
    spec: CaseSpec,
    state: Path,
    folder: Path,
    warmup: int,
    steps: int,
    precision: str = "double",
    contacts: str = "native",
) -> tuple[Path, Path]:
    """The bonded and the stock deck of one state (see the module docstring); their paths. The
    bonded deck's bond model in ``precision``, the bonded pairs' contacts by ``contacts`` (the
    states themselves come from the run's own settings)."""
    folder.mkdir(parents=True, exist_ok=True)
    scene = build_scene(spec)
    files = write_scene(scene, folder)  # the cone's STL (the resume deck reads it; no data file)
    text = dk.case_deck(scene, files, plan_for(scene, resume=True, segment=1)).text()
    text = _replace(text, r"^processors .*$", "processors 1 * 1", re.M)
    text = _replace(text, r"^read_restart .*$", f"read_restart {state.resolve()}", re.M)
    # each repeat runs in a folder of its own
    text = _replace(text, rf" file {re.escape(files.stl.name)} ", f" file {files.stl.resolve()} ")
    gamma = 3 * math.pi * spec.water.viscosity_pa_s * derive(spec).diameter_m
    text = _replace(text, r"^rubble_drag .*$", f"fix drag all viscous {gamma:.9g}", re.M)
    text = _replace(text, r"^fix guard .*\n", "", re.M)
    text = _replace(text, r"^# Rubble metrics.*?^fix metrics .*?\n", "", re.M | re.S)
    text = _replace(
        text,
        r"^# Particle frames.*\Z",
        f"thermo 0\nthermo_style custom step atoms ke\nrun {warmup}\nrun {steps}\n",
        re.M | re.S,
    )
    text = _replace(text, r"^(rubble_bonds .*) precision \w+ ", rf"\1 precision {precision} ", re.M)
    text = _replace(text, r"^(rubble_bonds .*) contacts \w+ ", rf"\1 contacts {contacts} ", re.M)
    bonded = folder / "bonded.in"
    bonded.write_text(text)
    stock = folder / "stock.in"
    stock.write_text(_replace(text, r"^rubble_bonds .*\n", "", re.M))
    return bonded, stock


def intact_bonds(folder: Path) -> int:
    """Intact bonds at the end of a bonded run (the driver's bonds.txt: step time intact ...)."""
    rows = (folder / "bonds.txt").read_text().split("\n")
    last = [r for r in rows if r.strip() and not r.startswith("#")][-1]
    return int(float(last.split()[2]))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--times", type=float, nargs="+", default=[1.0, 25.0, 50.0, 75.0, 100.0])
    ap.add_argument("--dt", default="2e-4", help="the run's time step, s (default 2e-4)")
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--warmup", type=int, default=300)
    ap.add_argument("--ranks", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument(
        "--mixed",
        action="store_true",
        help="also time the bonded deck with the bond model in mixed precision (numerics.bond_precision; "
        "interleaved with the others, from the same states)",
    )
    ap.add_argument(
        "--liggghts-contacts",
        action="store_true",
        help="also time the bonded deck with the bonded pairs' contacts by LIGGGHTS' pair style "
        "(numerics.bonded_contacts = liggghts; interleaved with the others, from the same states)",
    )
    ap.add_argument("--work", type=Path, default=Path("runs/bond_cost_run"))
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "benchmarks")
    ap.add_argument("--liggghts", default=shutil.which("liggghts") or "/usr/bin/liggghts")
    ap.add_argument("--driver", default=None, help="the rubble driver (default: the engine's build)")
    args = ap.parse_args(argv)
    driver = find_driver(args.driver)
    if driver is None:
        ap.error("no rubble driver found: run `make setup` or give --driver")
    header = (
        f"Machine: {machine()}, load average {load_average()} at "
        f"the start; commit {git_commit()}; LIGGGHTS `{args.liggghts}`, driver `{driver}` (bond batch "
        f"build `{bond_batch_build(driver)}`)."
    )
    # Extra bonded variants, timed interleaved with stock and bonded: (key, what, precision, contacts).
    extras = []
    if args.mixed:
        extras.append(("mixed", "`precision mixed` (numerics.bond_precision)", "mixed", "native"))
    if args.liggghts_contacts:
        extras.append(
            (
                "liggghts",
                "the bonded pairs' contacts by LIGGGHTS (numerics.bonded_contacts = liggghts)",
                "double",
                "liggghts",
            )
        )
    states = make_states(args.work, args.times, args.dt)
    rows = []
    for t, state in states.items():
        spec = case_spec(args.dt, t)
        folder = args.work / f"decks_{t:g}"
        bonded_deck, stock_deck = state_decks(spec, state, folder, args.warmup, args.steps)
        variants = [("stock", args.liggghts, stock_deck), ("bonded", driver, bonded_deck)]
        for key, _label, precision, contacts in extras:
            deck, _ = state_decks(spec, state, folder / key, args.warmup, args.steps, precision, contacts)
            variants.append((f"bonded-{key}", driver, deck))
        for ranks in args.ranks:
            runs: dict[str, list[Timing]] = {name: [] for name, _, _ in variants}
            for rep in range(args.repeats):
                for name, exe, deck in variants:
                    tm = run_deck(exe, deck, ranks, folder / f"np{ranks}-{name}-{rep}", "log.lammps", 600)
                    runs[name].append(tm)
                    print(
                        f"t = {t:g} s np={ranks} {name:12s} rep {rep}: {tm.seconds_per_step:.4e} s/step",
                        flush=True,
                    )
            s_min = min(x.seconds_per_step for x in runs["stock"])
            b_min = min(x.seconds_per_step for x in runs["bonded"])
            paired = [b.seconds_per_step / s.seconds_per_step for s, b in zip(runs["stock"], runs["bonded"])]
            extra_cols: dict[str, float] = {}
            for key, *_ in extras:
                m_min = min(x.seconds_per_step for x in runs[f"bonded-{key}"])
                m_paired = [
                    b.seconds_per_step / s.seconds_per_step
                    for s, b in zip(runs["stock"], runs[f"bonded-{key}"], strict=True)
                ]
                extra_cols |= {
                    f"{key}_s_per_step": m_min,
                    f"{key}_ratio_of_minima": m_min / s_min,
                    f"{key}_median_paired_ratio": statistics.median(m_paired),
                }
            rows.append(
                {
                    "time_s": t,
                    "ranks": ranks,
                    "particles": runs["stock"][0].atoms,
                    "intact_bonds": intact_bonds(folder / f"np{ranks}-bonded-0"),
                    "stock_s_per_step": s_min,
                    "bonded_s_per_step": b_min,
                    "ratio_of_minima": b_min / s_min,
                    "median_paired_ratio": statistics.median(paired),
                    "lowest_paired_ratio": min(paired),
                    "highest_paired_ratio": max(paired),
                    **extra_cols,
                }
            )
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(args.out / "bond_cost_run.csv", rows)
    lines = [
        "# Bond cost along a T61 run (bonded against stock LIGGGHTS from the same states)",
        "",
        "Command: `.venv/bin/python bench/bench_bond_cost_run.py " + " ".join(argv or sys.argv[1:]) + "`",
        "",
        header,
        "",
        f"T61 at dt = {args.dt} s; per state {args.warmup} warm-up and {args.steps} timed steps at that dt, "
        f"minimum of {args.repeats} interleaved repeats (paired: each repeat's bonded run over its stock "
        "run). Rows: bond_cost_run.csv.",
        "",
        "| t, s | ranks | intact bonds | stock s/step | bonded s/step | bonded/stock (minima) "
        "| paired median (range) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['time_s']:g} | {r['ranks']} | {r['intact_bonds']} | {fmt(r['stock_s_per_step'])} | "
            f"{fmt(r['bonded_s_per_step'])} | {r['ratio_of_minima']:.2f} | {r['median_paired_ratio']:.2f} "
            f"({r['lowest_paired_ratio']:.2f}–{r['highest_paired_ratio']:.2f}) |"
        )
    lines.append("")
    for key, label, *_ in extras:
        lines += [
            "",
            f"The bonded deck with {label}, interleaved with the above:",
            "",
            f"| t, s | ranks | {key} s/step | {key}/stock (minima) | paired median |",
            "|---|---|---|---|---|",
        ]
        for r in rows:
            lines.append(
                f"| {r['time_s']:g} | {r['ranks']} | {fmt(r[f'{key}_s_per_step'])} | "
                f"{r[f'{key}_ratio_of_minima']:.2f} | {r[f'{key}_median_paired_ratio']:.2f} |"
            )
    lines.append("")
    for ranks in args.ranks:
        rs = [r for r in rows if r["ranks"] == ranks]
        stock_sum = sum(r["stock_s_per_step"] for r in rs)
        mean = sum(r["bonded_s_per_step"] for r in rs) / stock_sum
        line = f"Over the run ({ranks} rank{'s' if ranks > 1 else ''}): Σ bonded / Σ stock = {mean:.2f}"
        for key, *_ in extras:
            line += f"; {key}: {sum(r[f'{key}_s_per_step'] for r in rs) / stock_sum:.2f}"
        lines.append(line + ".")
    lines.append("")
    (args.out / "bond_cost_run.md").write_text("\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
