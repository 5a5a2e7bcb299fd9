#!/usr/bin/env python3
"""Speed of one setting against another, side by side: runs of A and B in turn (A B A B ...), the
ratio of their wall times taken pair by pair.

A machine's speed drifts by 20 % from one hour to the next, so a ratio of two timings made apart
means little; here each pair runs back to back, on the same seed, one run at a time, and the report
gives the median of the pairs' ratios with their smallest and largest. Each setting is
``LABEL::PATH=VALUE ...`` on top of the scene's ``--base-set`` (bench_equivalence.py's scene by
default), as ``rubble run CASE --np 1``; the wall time is the whole process's (start-up included).

Writes ``NAME.md`` and ``NAME.csv`` (one row per run) into ``--out``.

Usage::

    .venv/bin/python bench/bench_speed.py --pairs 3 \\
        --a "auto::numerics.dt_s=auto" --b "reference::numerics.dt_s=1e-5 numerics.break_test=step"
"""

from __future__ import annotations

import argparse
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench.lib.provenance import git_commit, load_average, machine  # noqa: E402
from bench.lib.runs import rubble_run  # noqa: E402
from bench.lib.scenes import SMALL_SHEET  # noqa: E402
from bench.lib.tables import write_csv  # noqa: E402


def timed_run(cmd: list[str]) -> float:
    """Wall seconds of one run; a failed run is an error (its ratio would mean nothing)."""
    t0 = time.monotonic()
    res = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.monotonic() - t0
    if res.returncode != 0:
        raise SystemExit(f"speed: {shlex.join(cmd)} failed ({res.returncode}): {res.stderr.strip()[-300:]}")
    return wall


def pair_ratios(walls_a: list[float], walls_b: list[float]) -> np.ndarray:
    """B's wall over A's, pair by pair: how many times faster A is."""
    return np.asarray(walls_b) / np.asarray(walls_a)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--a", required=True, help="LABEL::PATH=VALUE ... (the setting timed)")
    ap.add_argument("--b", required=True, help="LABEL::PATH=VALUE ... (the yardstick)")
    ap.add_argument("--pairs", type=int, default=3)
    ap.add_argument("--first-seed", type=int, default=1, help="pair k runs sheet.seed = first + k")
    ap.add_argument("--case", default="T61")
    ap.add_argument("--base-set", action="append", default=None, help="the scene's overrides")
    ap.add_argument("--duration", type=float, default=6.0, help="simulated s per run")
    ap.add_argument("--name", default="speed")
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "benchmarks")
    args = ap.parse_args(argv)
    commit, started = git_commit(), datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    base = list(SMALL_SHEET) if args.base_set is None else args.base_set
    settings = []
    for item in (args.a, args.b):
        label, sep, overrides = item.partition("::")
        if not sep:
            ap.error(f"{item!r}: expected LABEL::PATH=VALUE ...")
        settings.append((label, [*base, *overrides.split()]))
    walls: dict[str, list[float]] = {label: [] for label, _ in settings}
    rows = []
    load_before = load_average()
    with tempfile.TemporaryDirectory(prefix="rubble-speed-") as tmp:
        for k in range(args.pairs):
            seed = args.first_seed + k
            for label, sets in settings:
                out = Path(tmp) / f"{k}_{len(rows)}"
                wall = timed_run(rubble_run(args.case, args.duration, sets, seed, out))
                shutil.rmtree(out, ignore_errors=True)
                walls[label].append(wall)
                rows.append({"pair": k, "seed": seed, "setting": label, "wall_s": round(wall, 3)})
                print(f"speed: pair {k} {label}: {wall:.1f} s", flush=True)
    (la, _), (lb, _) = settings
    ratios = pair_ratios(walls[la], walls[lb])
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(args.out / f"{args.name}.csv", rows)
    cmd = shlex.join([".venv/bin/python", "bench/bench_speed.py", *(sys.argv[1:] if argv is None else argv)])
    md = "\n".join(
        [
            f"# Speed side by side: {la} against {lb}",
            "",
            f"Command: `{cmd}`  ",
            f"Commit {commit}; {machine()}; started {started}; load average before {load_before}, "
            f"after {load_average()}.",
            "",
            f"{args.pairs} pairs, each {la} then {lb} on the same sheet seed, one run at a time, one rank, "
            f"{args.duration:g} s simulated; wall time of the whole `rubble run` process.",
            "",
            "| pair | seed | " + f"{la} (s) | {lb} (s) | {lb} / {la} |",
            "|---|---|---|---|---|",
            *(
                f"| {k} | {args.first_seed + k} | {a:.1f} | {b:.1f} | {b / a:.2f} |"
                for k, (a, b) in enumerate(zip(walls[la], walls[lb], strict=True))
            ),
            "",
            f"**{la} is {np.median(ratios):.2f}x as fast as {lb}** (median of the pairs; "
            f"smallest {ratios.min():.2f}, largest {ratios.max():.2f}).",
            "",
        ]
    )
    (args.out / f"{args.name}.md").write_text(md)
    print(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
