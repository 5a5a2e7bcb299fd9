#!/usr/bin/env python3
"""Run time vs error: one T61-like scene at several time steps against the reference's protocol, as
ensembles of perturbed runs.

The scene is the reference's T61 (1-layer bonded sheet, d = 1 m, sigma_max = tau_max = 9e4 Pa, kn = kt =
E/d, the 52/78 deg cone, water) on a shorter sheet (``--length-m``, default 40 m x 50 m, about 2,300
particles) that starts ``--gap-m`` (0.5 m) from the cone, so the first contact and the first fractures
fall inside a short window (``--window-s`` of simulated time, default 10 s).

Settings: the reference protocol (dt = 1e-5 s), one per ``--dts`` value (numbers or ``auto``) and any
``--variant LABEL:PATH=VALUE[,PATH=VALUE...]`` applied on top of the reference's spec. Fracture is
chaotic, so every setting, the reference protocol included, is run as an **ensemble** of
``--ensemble`` N runs whose initial positions are perturbed (``sheet.jitter_m`` = ``--jitter-m``,
``sheet.seed`` = 1..N; seed k is the same perturbation in every setting), and ensembles are compared,
not single trajectories. ``--ensemble 1`` is the single-run mode: one perturbed run per setting, no
noise floor (the tolerance is the target alone).

Statistics: the series of ``/metrics`` (z_max, z_min, sum|dz|, the horizontal cone force
|F_h| = sqrt(F_x^2 + F_y^2)) are cut into windows of ``--stat-window-s`` starting at the reference's
first contact (first non-zero cone force); in each window the mean and the peak (the max; the min for
z_min); also one whole window from first contact to the end of the last window, and the time of the
first bond break. For each statistic and window: the ensemble mean and its standard error
SE = std(ddof=1) / sqrt(N) over the members. The error of a setting is
|mean - reference mean| / range, the range being the reference members' mean range (max - min) of
the metric from first contact to the end of the last window (the time of first break is normalised
by d / v_cone instead, 2 s for T61); its noise floor is 2 sqrt(SE^2 + SE_ref^2) / range, the 95 % band
of the difference of two ensemble means. A setting is "within the noise floor" when in every window
every error is at most max(noise floor, ``--target``), the 5 % target of the issue. The reported error
of a statistic is its largest over the windows, its noise floor the largest over the windows.

``--jobs`` J runs J simulations at once (one rank each), the longest first. Their wall times then
share the machine, so the CPU time of the solver processes is the primary measure of cost (and of the
speed-up) when J > 1; with J = 1 the runs go one after another, seed by seed, and wall time is primary.

A time step the guards find unstable ("numerical instability: ...") is recorded as such, with the wall
time until the guard stopped it; a setting with any such member is reported unstable. The driver is
copied once to the work folder before the first run (others may rebuild build/native while the
benchmark runs) and its sha256 is reported.

Writes ``accuracy.csv`` (one row per setting), ``accuracy_runs.csv`` (one row per run),
``accuracy.md`` and ``accuracy.png`` (error vs wall and CPU time, with the Pareto fronts) into
``--out`` (default docs/benchmarks). Run folders go under ``--work`` (default
/tmp/rubble-bench-accuracy), one per setting and seed; ``--reuse`` takes a finished run's record from
there instead of running it again (same spec only, so the seed is part of the key).

Usage::

    .venv/bin/python bench/bench_accuracy.py [--window-s 10] [--length-m 40] [--ensemble 4] [--jobs 2]
        [--dts 2e-5 5e-5 1e-4 2e-4 auto] [--variant LABEL:PATH=VALUE,...] [--out docs/benchmarks] [--reuse]
"""

from __future__ import annotations

import argparse
import math
import os
import shlex
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench.accuracy.report import (  # noqa: E402  # noqa: E402
    ReportContext,
    plot,
    report,
    snapshot_driver,
    write_csvs,
)
from bench.accuracy.runs import (  # noqa: E402
    METRICS,
    base_spec,
    run_all,
    settings_for,
)
from bench.accuracy.stats import (  # noqa: E402
    Series,
    build_ensemble,
    compare,
    compare_break,
    metric_ranges,
    read_series,
    windows_for,
)
from bench.lib.provenance import load_average  # noqa: E402
from engine.spec import derive  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--window-s", type=float, default=10.0, help="simulated time of every run, s")
    ap.add_argument("--length-m", type=float, default=40.0, help="sheet length along the travel, m")
    ap.add_argument("--width-m", type=float, default=50.0, help="sheet width, m")
    ap.add_argument("--gap-m", type=float, default=0.5, help="gap between the cone and the sheet, m")
    ap.add_argument("--ensemble", type=int, default=4, help="runs per setting (seeds 1..N); 1: single runs")
    ap.add_argument("--jobs", type=int, default=1, help="simulations at once (1 rank each)")
    ap.add_argument(
        "--primary",
        choices=["auto", "wall", "cpu"],
        default="auto",
        help="cost measure of the speed-ups: auto = CPU time with --jobs > 1, else wall time; cpu when "
        "other work shares the machine",
    )
    ap.add_argument("--jitter-m", type=float, default=1e-5, help="sheet.jitter_m of every run, m")
    ap.add_argument("--dts", nargs="*", default=["2e-5", "5e-5", "1e-4", "2e-4", "auto"])
    ap.add_argument("--variant", action="append", default=[], help="LABEL:PATH=VALUE[,PATH=VALUE...]")
    ap.add_argument("--stat-window-s", type=float, default=2.0, help="width of the statistics windows, s")
    ap.add_argument("--output-interval-s", type=float, default=0.5, help="particle frames every, s")
    ap.add_argument("--target", type=float, default=0.05, help="error target (fraction)")
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "benchmarks")
    ap.add_argument("--work", type=Path, default=Path("/tmp/rubble-bench-accuracy"))
    ap.add_argument("--reuse", action="store_true", help="reuse finished runs found in --work")
    args = ap.parse_args(argv)
    if args.ensemble < 1 or args.jobs < 1:
        ap.error("--ensemble and --jobs must be at least 1")
    if args.jitter_m <= 0 and args.ensemble > 1:
        ap.error("--jitter-m must be positive for an ensemble (the members would be identical)")

    t_start = time.monotonic()
    started = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    load_before = load_average()
    args.work.mkdir(parents=True, exist_ok=True)
    args.out.mkdir(parents=True, exist_ok=True)
    driver, driver_hash = snapshot_driver(args.work)
    os.environ["RUBBLE_NATIVE"] = str(driver)  # inherited by the pool's workers

    base = base_spec(args)
    der = derive(base)
    settings = settings_for(args)
    print(
        f"{len(settings)} settings x {args.ensemble} seeds of {args.window_s:g} s, {args.jobs} at once; "
        f"driver {driver} ({driver_hash})",
        flush=True,
    )
    records = run_all(settings, args, base, driver_hash)
    by_setting = {s.label: [r for r in records if r.label == s.label] for s in settings}

    series: dict[tuple[str, int], Series] = {}
    for r in records:
        if r.status == "ok" and r.results:
            s = read_series(r.results)
            series[(r.label, r.seed)] = s
            r.t_break_s = s.t_break_s
            r.broken_bonds_end = float(s.broken_bonds[-1]) if len(s.broken_bonds) else math.nan
    ref_members = by_setting[settings[0].label]
    ref_ok = [r for r in ref_members if r.status == "ok" and r.results]
    if len(ref_ok) < len(ref_members):
        bad = [r for r in ref_members if r not in ref_ok]
        print(f"the reference protocol failed: {bad[0].message}", file=sys.stderr)
        return 1
    ref_series = [series[(r.label, r.seed)] for r in ref_ok]
    t_contact = min(s.t_contact_s for s in ref_series)
    wins = windows_for(t_contact, args.window_s, args.stat_window_s)
    if not math.isfinite(t_contact) or not wins:
        print(f"no statistics window fits between contact ({t_contact:.3g} s) and the end", file=sys.stderr)
        return 1
    per_ranges = [metric_ranges(s, wins[0][0], wins[-1][1]) for s in ref_series]
    ranges = {m: float(np.mean([p[m] for p in per_ranges])) for m in METRICS}
    break_scale = der.diameter_m / base.motion.cone_speed_m_s

    ens = [build_ensemble(s, by_setting[s.label], wins, series) for s in settings]
    ref = ens[0]
    for e in ens:
        if not e.ok:
            continue
        e.windows = compare(e.win_mean, e.win_se, ref.win_mean, ref.win_se, ranges, args.target)
        compare_break(e, ref, break_scale, args.target, e.windows)
        e.whole = compare(e.whole_mean, e.whole_se, ref.whole_mean, ref.whole_se, ranges, args.target)
        compare_break(e, ref, break_scale, args.target, e.whole)

    primary = "cpu_s" if args.primary == "cpu" or (args.primary == "auto" and args.jobs > 1) else "wall_s"
    write_csvs(args, ens, records, ref, wins)
    cands = [e for e in ens if e.kind != "reference" and e.ok and e.windows.within()]
    best = min(cands, key=lambda e: e.time_s(primary)) if cands else None
    title = (
        f"T61-like, {args.length_m:g} x {args.width_m:g} m, {ref.members[0].particles} particles, "
        f"{args.window_s:g} s window, 1 rank per run, ensembles of {args.ensemble}, "
        f"{args.jobs} run(s) at once"
    )
    plot(ens, ref, args.target, primary, args.ensemble, args.out / "accuracy.png", title)

    total_s = time.monotonic() - t_start
    cmd = ".venv/bin/python bench/bench_accuracy.py " + " ".join(
        shlex.quote(a) for a in (argv or sys.argv[1:])
    )
    ctx = ReportContext(
        args, cmd.strip(), started, load_before, driver_hash, base, der, ens, records, wins, ranges,
        t_contact, break_scale, best, primary, total_s,
    )  # fmt: skip
    md = report(ctx)
    (args.out / "accuracy.md").write_text(md)
    print(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
