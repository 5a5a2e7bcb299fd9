#!/usr/bin/env python3
"""Confirm or refute, with ensembles, the scenes that the stability sweep found below its target.

The sweep (bench_stability.py) screens 500 scenes with two reference runs each, so its scatter is the
spread of two runs, which can be near zero by chance while the scene's real scatter is not. Every
scene it did not pass is run again here with ``--seeds`` sheet seeds (default 6) at the reference's
0.25 x auto and at f = 1 (auto), the sweep's first failing f and the target 1.5. A setting departs
when, on broken bonds, the highest particle centre or the largest kinetic energy, its ensemble mean
differs from the reference ensemble's by more than 3 standard errors of the difference **and** by
more than the sweep's floor (10 bonds + 25 %, d/4, 50 %), or when a guard stops any of its runs.
The confirmed margin is the smallest such f (or "> 1.5" where none of those up to 1.5 departs).

Reads ``stability_scenes.csv`` from ``--sweep`` and draws the same scenes (``--scenes``, ``--seed``
as the sweep); writes ``stability_confirm.md`` and ``stability_confirm.csv`` into ``--out``.

Usage::

    .venv/bin/python bench/bench_stability_confirm.py [--sweep docs/benchmarks] [--seeds 6] [--workers 2]
"""

from __future__ import annotations

import argparse
import csv
import math
import multiprocessing as mp
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench.lib import sweep  # noqa: E402
from bench.lib.provenance import git_commit, machine  # noqa: E402
from bench.lib.tables import write_csv  # noqa: E402
from engine import guards  # noqa: E402
from engine.spec import derive, parse_spec  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sweep", type=Path, default=REPO / "docs" / "benchmarks", help="the sweep's outputs")
    ap.add_argument("--scenes", type=int, default=500, help="as the sweep")
    ap.add_argument("--seed", type=int, default=23, help="as the sweep")
    ap.add_argument("--seeds", type=int, default=6, help="sheet seeds per ensemble")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--timeout", type=float, default=600.0)
    ap.add_argument("--out", type=Path, default=None, help="default: --sweep")
    args = ap.parse_args()
    out = args.out or args.sweep
    commit, started = git_commit(), datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    with (args.sweep / "stability_scenes.csv").open() as f:
        below = [r for r in csv.DictReader(f) if r["passed"] != "True"]
    scenes = {s.name: s for s in sweep.draw_scenes(args.scenes, args.seed)}
    seeds = list(range(1, args.seeds + 1))
    plan: dict[str, tuple[float, list[float]]] = {}
    jobs = []
    with tempfile.TemporaryDirectory(prefix="rubble-confirm-") as tmp:
        for row in below:
            scene = scenes[row["scene"]]
            auto = sweep.reproducible(derive(parse_spec(scene.spec)).dt_auto_s)
            failing = float(row["margin"])
            factors = sorted({1.0, sweep.TARGET_MARGIN} | ({failing} if math.isfinite(failing) else set()))
            factors = [f for f in factors if f >= 1.0]
            plan[scene.name] = (auto, factors)
            for f in [sweep.REFERENCE_FACTOR, *factors]:
                jobs += [(scene.spec, f, s, auto, tmp, args.timeout) for s in seeds]
        print(f"confirm: {len(below)} scenes, {len(jobs)} runs", flush=True)
        t0 = time.monotonic()
        with mp.get_context("spawn").Pool(args.workers) as pool:
            done = pool.map(sweep.run_job, jobs, chunksize=1)
        wall = time.monotonic() - t0
    runs: dict[tuple[str, float], list[sweep.RunRow]] = {}
    for name, f, _, r in done:
        runs.setdefault((f"s{name.rsplit('-s', 1)[1]}", f), []).append(r)
    rows, lines = [], []
    confirmed_below = jammed = 0
    for row in below:
        name = row["scene"]
        scene = scenes[name]
        d = scene.params["diameter_m"]
        auto, factors = plan[name]
        ref = runs[(name, sweep.REFERENCE_FACTOR)]
        stuck = [r for r in ref if r.status != "pass"]
        if stuck:
            # the reference itself did not run through: a wall jam is the scene's physics (the guard
            # says a smaller step will not help), anything else a failure at 0.25 x auto
            jam = all(r.reason.startswith((guards.JAM_PREFIX, guards.FALL_PREFIX)) for r in stuck)
            jammed += jam
            confirmed_below += not jam
            verdict = "jammed at 0.25 x auto (physical)" if jam else "the reference failed"
            lines.append(
                f"| {row['scene']} | {row['layers']} | {row['water']} | {float(row['margin']):.3g} | "
                f"{'–' if jam else sweep.REFERENCE_FACTOR} | "
                f"{'no (' + verdict + ')' if jam else '**yes**'} | "
                f"{len(stuck)} of {len(ref)} reference runs: {stuck[0].reason[:220]} |"
            )
            continue
        margin = math.inf
        cells = []
        for f in factors:
            verdict, why = sweep.compare_ensembles(ref, runs[(name, f)], d)
            if verdict != "pass" and f < margin:
                margin = f
            got = runs[(name, f)]
            rows.append(
                {
                    "scene": name,
                    "factor": f,
                    "verdict": verdict,
                    "why": "; ".join(why),
                    **{
                        f"{key}_mean": float(np.mean([getattr(r, key) for r in got]))
                        for key, _, _ in sweep.ENSEMBLE_METRICS
                    },
                    **{
                        f"{key}_ref_mean": float(np.mean([getattr(r, key) for r in ref]))
                        for key, _, _ in sweep.ENSEMBLE_METRICS
                    },
                }
            )
            cells.append(f"f = {f:g}: {verdict}" + (f" ({'; '.join(why)})" if why else ""))
        below_target = margin < sweep.TARGET_MARGIN
        confirmed_below += below_target
        lines.append(
            f"| {name} | {row['layers']} | {row['water']} | {float(row['margin']):.3g} | "
            + (f"{margin:.3g}" if math.isfinite(margin) else f"> {max(factors):g}")
            + f" | {'**yes**' if below_target else 'no'} | {'<br>'.join(cells)} |"
        )
    out.mkdir(parents=True, exist_ok=True)
    if rows:
        write_csv(out / "stability_confirm.csv", rows, float_format=".6g")
    md = [
        "# Stability sweep: the scenes below target, confirmed with ensembles",
        "",
        f"Command: `.venv/bin/python bench/bench_stability_confirm.py {' '.join(sys.argv[1:])}`  ",
        f"Commit {commit}; {machine()}; started {started}; {len(jobs)} runs, {wall / 60:.1f} min wall.",
        "",
        f"**{confirmed_below} of the {len(below)} scenes the sweep did not pass are confirmed below the "
        f"target margin {sweep.TARGET_MARGIN:g}** with {args.seeds}-run ensembles (method: this script's "
        "docstring; every ensemble against the reference ensemble at 0.25 x auto)"
        + (
            f"; in {jammed} the reference runs themselves end with the ice jammed against a wall, the "
            "scene's physics rather than its time step"
            if jammed
            else ""
        )
        + ".",
        "",
        "| scene | layers | water | sweep's margin | confirmed margin | below target | per f |",
        "|---|---|---|---|---|---|---|",
        *lines,
        "",
    ]
    (out / "stability_confirm.md").write_text("\n".join(md))
    print("\n".join(md))
    return 0 if confirmed_below == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
