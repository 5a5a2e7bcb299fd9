#!/usr/bin/env python3
"""The far field (and other skips) on T61's full sheet: do they change the result, ensemble against ensemble?

T61 (100 m x 50 m, walls on three sides) fails far from the cone at about 7-9 s: its far-wall
corners and a split along the travel, at 100-300 m/s (docs/performance.md). A far field that keeps
that ice frozen misses it. This benchmark runs T61 from t = 0 to ``--duration-s`` (default 12 s) at
dt = 2e-4 s on ranks auto (the fastest dt the ensemble accuracy benchmark found accurate, so each
run takes about half a minute), for each setting an ensemble of ``--seeds`` runs with perturbed
initial positions (sheet.jitter_m = 1e-5 m, sheet.seed = 1..N, the same perturbation in every
setting), and compares each setting's ensemble with the ensemble without a far field:

* the means over t >= first contact (1.29 s) of z_max, z_min, sum|dz| and the cone's horizontal
  force, and the bonds broken in all and beyond x = 70 m (the far sheet);
* a difference counts as within when it is below the noise floor 2 sqrt(SE^2 + SE_ref^2) (95 %).

Settings (``--settings``): ``none``; ``ff`` (the far field with its defaults: rigid, released whole
when a frozen particle carries 0.25 of a bond's strength); ``ff-load-0.5``; ``ff-no-load`` (the rigid
far field without the load rule, as before it existed); ``gap-1e-6`` (no far field: the lattice
spaced 1e-6 d beyond touching, numerics.lattice_gap_d; run it with ``--jitter-m`` below half the
gap, 2e-7, or the jitter closes the gaps it opens); ``mixed`` (no far field: the bond model in
mixed precision, numerics.bond_precision); ``liggghts-contacts`` (no far field: the bonded pairs'
contacts by LIGGGHTS' pair style, numerics.bonded_contacts = liggghts, as before the driver
computed them).

Writes far_field_t61.md and far_field_t61.csv (one row per run) into ``--out``. Runs are kept in
``--work`` and reused when their results exist. Usage::

    .venv/bin/python bench/bench_far_field_t61.py [--seeds 6] [--settings none ff] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench.accuracy.stats import se_of  # noqa: E402
from bench.lib.provenance import cpu_model, git_commit, load_average  # noqa: E402
from bench.lib.series import WINDOW_METRICS as METRICS  # noqa: E402
from bench.lib.series import first_contact, window_means  # noqa: E402
from bench.lib.tables import write_csv  # noqa: E402
from engine import presets  # noqa: E402
from engine.run import run_case  # noqa: E402
from engine.spec import apply_overrides  # noqa: E402

FAR_X_M = 70.0
"""Breaks beyond this x (the cone starts at x = -8 m, the far wall is at 100.5 m) are the far sheet's."""

FAR_FIELD = ["numerics.far_field.enabled=true"]
SETTINGS: dict[str, list[str]] = {
    "none": [],
    "ff": FAR_FIELD,
    "ff-load-0.5": [*FAR_FIELD, "numerics.far_field.load_release_ratio=0.5"],
    "ff-no-load": [*FAR_FIELD, "numerics.far_field.load_release_ratio=0"],
    # not a far field, compared the same way: intact neighbours 1e-6 d beyond touching
    "gap-1e-6": ["numerics.lattice_gap_d=1e-6"],
    # nor this: the bond model in mixed precision
    "mixed": ["numerics.bond_precision=mixed"],
    # nor this: the bonded pairs' contacts by LIGGGHTS' pair style, not the bond model
    "liggghts-contacts": ["numerics.bonded_contacts=liggghts"],
}
STATS = (*METRICS, "breaks", "far_breaks")


def run_one(setting: str, seed: int, duration_s: float, jitter_m: float, folder: Path) -> dict[str, Any]:
    """One run (reused if its results exist) and its statistics."""
    overrides = [
        "numerics.dt_s=2e-4",
        "numerics.ranks=auto",
        f"numerics.duration_s={duration_s}",
        f"sheet.jitter_m={jitter_m:g}",
        f"sheet.seed={seed}",
        *SETTINGS[setting],
    ]
    if (folder / "results.h5").is_file() and (folder / "summary.json").is_file():
        wall = float(json.loads((folder / "summary.json").read_text())["wall_s"])
    else:
        wall = run_case(apply_overrides(presets.preset("T61"), overrides), folder).wall_s
    breaks = np.genfromtxt(folder / "breaks.txt", names=True, dtype=None, encoding=None, ndmin=1)
    far = breaks[breaks["x"] > FAR_X_M] if breaks.size else breaks
    results = str(folder / "results.h5")
    means = window_means(results, first_contact(results), math.inf)
    released = None
    log = folder / "farfield.txt"
    if log.is_file():
        rows = np.loadtxt(log, ndmin=2)  # step time active frozen
        gone = rows[rows[:, 3] == 0]
        released = float(gone[0, 1]) if len(gone) else None
    return {
        "setting": setting,
        "seed": seed,
        "wall_s": wall,
        **means,
        "breaks": int(breaks.size),
        "far_breaks": int(far.size),
        "first_far_break_s": float(far["time"][0]) if far.size else None,
        "far_field_released_s": released,
        "overrides": " ".join(overrides),
    }


def mean_se(values: list[float]) -> tuple[float, float]:
    return float(np.mean(values)), se_of(values)


def table(rows: list[dict[str, Any]]) -> list[str]:
    by: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        by.setdefault(r["setting"], []).append(r)
    ref = by.get("none", [])
    out = [
        "| setting | runs | far field all released at, s | wall, s | "
        + " | ".join(STATS)
        + " | within the floor |",
        "|---|---|---|---|" + "---|" * len(STATS) + "---|",
    ]
    for name, rs in by.items():
        cells, within = [], True
        for m in STATS:
            mu, se = mean_se([r[m] for r in rs])
            if name == "none" or not ref:
                cells.append(f"{mu:.4g} ± {se:.2g}")
                continue
            mr, ser = mean_se([r[m] for r in ref])
            diff, floor = (mu - mr) / abs(mr), 2 * math.sqrt(se**2 + ser**2) / abs(mr)
            within &= abs(diff) <= floor
            cells.append(f"{mu:.4g} ({100 * diff:+.0f} %, floor {100 * floor:.0f} %)")
        released = ", ".join(
            "–" if r["far_field_released_s"] is None else f"{r['far_field_released_s']:.2f}" for r in rs
        )
        wall, wall_se = mean_se([r["wall_s"] for r in rs])
        verdict = "(reference)" if name == "none" else ("yes" if within else "no")
        out.append(
            f"| {name} | {len(rs)} | {released} | {wall:.1f} ± {wall_se:.1f} | "
            + " | ".join(cells)
            + f" | {verdict} |"
        )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=6, help="runs per setting (default 6)")
    ap.add_argument("--first-seed", type=int, default=1)
    ap.add_argument("--duration-s", type=float, default=12.0)
    ap.add_argument("--settings", nargs="+", default=["none", "ff"], choices=list(SETTINGS))
    ap.add_argument(
        "--jitter-m",
        type=float,
        default=1e-5,
        help="sheet.jitter_m of every run (default 1e-5 m; below half the lattice gap for gap-1e-6)",
    )
    ap.add_argument("--name", default="far_field_t61", help="stem of the .md and .csv written")
    ap.add_argument("--work", type=Path, default=Path("runs/far_field_t61"))
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "benchmarks")
    args = ap.parse_args()
    machine = (
        f"Machine: {cpu_model()}, {os.cpu_count()} cores, load average {load_average()} at the start; "
        f"commit {git_commit()}."
    )
    rows = []
    for setting in args.settings:
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            row = run_one(setting, seed, args.duration_s, args.jitter_m, args.work / f"{setting}-s{seed}")
            print(json.dumps({k: v for k, v in row.items() if k != "overrides"}), flush=True)
            rows.append(row)
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(args.out / f"{args.name}.csv", rows)
    text = [
        "# Speed options on T61's full sheet, ensemble against ensemble",
        "",
        "Command: `.venv/bin/python bench/bench_far_field_t61.py " + " ".join(sys.argv[1:]) + "`",
        "",
        machine,
        "",
        f"T61, t = 0 to {args.duration_s:g} s, dt = 2e-4 s, ranks auto; every setting an ensemble of "
        f"{args.seeds} runs (sheet.jitter_m = {args.jitter_m:g} m, sheet.seed = {args.first_seed}.."
        f"{args.first_seed + args.seeds - 1}). Means over t >= first contact; breaks in all and beyond "
        f"x = {FAR_X_M:g} m; differences from the ensemble `none` (no speed option), against the noise "
        f"floor 2 sqrt(SE^2 + SE_ref^2). Rows per run: {args.name}.csv.",
        "",
        *table(rows),
        "",
    ]
    (args.out / f"{args.name}.md").write_text("\n".join(text))
    print("\n".join(text))


if __name__ == "__main__":
    main()
