"""bench_accuracy's report: the CSVs, the figure and the Markdown page."""

from __future__ import annotations

import argparse
import csv
import hashlib
import math
import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bench.accuracy.runs import (
    ERROR_KEYS,
    KEY_LABELS,
    METRIC_LABELS,
    METRICS,
    STATUS_TEXT,
    Record,
)
from bench.accuracy.stats import (
    Comparison,
    Ensemble,
)
from bench.lib.provenance import cpu_model, git_commit, load_average
from engine import native
from engine.presets import REFERENCE_DT_S
from engine.spec import CaseSpec


def write_csvs(
    args: argparse.Namespace, ens: list[Ensemble], records: list[Record], ref: Ensemble, wins: list[Any]
) -> None:
    cols = [
        "label",
        "kind",
        "overrides",
        "ensemble",
        "members_ok",
        "dt_s",
        "steps",
        "status",
        "wall_s_mean",
        "wall_s_se",
        "cpu_s_mean",
        "cpu_s_se",
        "speedup_wall",
        "speedup_cpu",
        *[f"err_{k}" for k in ERROR_KEYS],
        *[f"floor_{k}" for k in ERROR_KEYS],
        "max_err",
        "worst_err_over_tolerance",
        "within_noise_floor",
        *[f"max_err_window_{k + 1}" for k in range(len(wins))],
        *[f"whole_err_{k}" for k in ERROR_KEYS],
        *[f"whole_floor_{k}" for k in ERROR_KEYS],
        "whole_within_noise_floor",
        "t_first_break_s_mean",
        "t_first_break_s_se",
        "broken_bonds_end_mean",
    ]

    def f5(x: float) -> str:
        return f"{x:.5f}" if math.isfinite(x) else ""

    with (args.out / "accuracy.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for e in ens:
            ok = e.ok
            w.writerow(
                [
                    e.label,
                    e.kind,
                    " ".join(e.setting.overrides),
                    len(e.members),
                    sum(1 for r in e.members if r.status == "ok"),
                    f"{e.dt_s:.6g}",
                    e.steps,
                    e.status,
                    f"{e.wall_s:.2f}",
                    num(e.wall_se, ".2f").replace("–", ""),
                    f"{e.cpu_s:.2f}",
                    num(e.cpu_se, ".2f").replace("–", ""),
                    f"{ref.wall_s / e.wall_s:.3f}" if ok else "",
                    f"{ref.cpu_s / e.cpu_s:.3f}" if ok and e.cpu_s > 0 else "",
                    *[f5(e.windows.errors.get(k, math.nan)) for k in ERROR_KEYS],
                    *[f5(e.windows.floors.get(k, math.nan)) for k in ERROR_KEYS],
                    f5(e.windows.max_error()),
                    f5(e.windows.worst_ratio()),
                    ("yes" if e.windows.within() else "no") if ok and e.kind != "reference" else "",
                    *([f5(x) for x in e.windows.window_errors] or [""] * len(wins)),
                    *[f5(e.whole.errors.get(k, math.nan)) for k in ERROR_KEYS],
                    *[f5(e.whole.floors.get(k, math.nan)) for k in ERROR_KEYS],
                    ("yes" if e.whole.within() else "no") if ok and e.kind != "reference" else "",
                    f"{e.t_break_mean:.6g}" if math.isfinite(e.t_break_mean) else "",
                    f"{e.t_break_se:.3g}" if math.isfinite(e.t_break_se) else "",
                    f"{e.broken_end_mean:.1f}" if math.isfinite(e.broken_end_mean) else "",
                ]
            )
    run_cols = ["label", "kind", "seed", "overrides", "dt_s", "steps", "status", "wall_s", "cpu_s",
                "t_first_break_s", "broken_bonds_end", "driver_sha", "message"]  # fmt: skip
    with (args.out / "accuracy_runs.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(run_cols)
        for r in sorted(records, key=lambda r: ([e.label for e in ens].index(r.label), r.seed)):
            w.writerow(
                [
                    r.label,
                    r.kind,
                    r.seed,
                    " ".join(r.overrides),
                    f"{r.dt_s:.6g}",
                    r.steps,
                    r.status,
                    f"{r.wall_s:.2f}",
                    f"{r.cpu_s:.2f}",
                    f"{r.t_break_s:.6g}" if math.isfinite(r.t_break_s) else "",
                    f"{r.broken_bonds_end:.0f}" if math.isfinite(r.broken_bonds_end) else "",
                    r.driver_sha,
                    r.message,
                ]
            )


@dataclass
class ReportContext:
    args: argparse.Namespace
    cmd: str
    started: str
    load_before: str
    driver_hash: str
    base: CaseSpec
    der: Any
    ens: list[Ensemble]
    records: list[Record]
    wins: list[tuple[float, float]]
    ranges: dict[str, float]
    t_contact: float
    break_scale: float
    best: Ensemble | None
    primary: str
    total_s: float


def auto_dt(ens: list[Ensemble], der: Any) -> float:
    runs = [e for e in ens if e.kind == "dt" and "numerics.dt_s=auto" in e.setting.overrides]
    return runs[0].dt_s if runs else float(der.dt_auto_s)


def comparison_rows(ens: list[Ensemble], which: str, keys: list[str]) -> list[str]:
    """Error rows and noise-floor rows of one comparison ("windows" or "whole")."""
    head = "| setting | " + " | ".join(KEY_LABELS[k] for k in keys)
    lines = [
        head + " | max err | worst err / tolerance | within |",
        "|---|" + "---:|" * (len(keys) + 2) + "---|",
    ]
    for e in ens:
        if not e.ok:
            lines.append(f"| {e.label} | " + " | ".join("–" for _ in keys) + " | – | – | – |")
            continue
        c: Comparison = getattr(e, which)
        verdict = "(reference)" if e.kind == "reference" else ("yes" if c.within() else "no")
        lines.append(
            f"| {e.label} | "
            + " | ".join(pct(c.errors.get(k, math.nan)) for k in keys)
            + f" | {pct(c.max_error())} | {num(c.worst_ratio(), '.2f') if e.kind != 'reference' else '–'} "
            f"| {verdict} |"
        )
    lines += [
        "",
        "Noise floors, % (2 sqrt(SE² + SE_ref²) / range; the reference's row: its ensemble against another "
        "of the same scatter, 2 sqrt(2) SE_ref / range):",
        "",
        head + " |",
        "|---|" + "---:|" * len(keys),
    ]
    for e in ens:
        if e.ok:
            c = getattr(e, which)
            lines.append(f"| {e.label} | " + " | ".join(pct(c.floors.get(k, math.nan)) for k in keys) + " |")
    return lines


def report(x: ReportContext) -> str:
    args, der, base, ens, wins = x.args, x.der, x.base, x.ens, x.wins
    ref = ens[0]
    n = args.ensemble
    prim_word = "CPU" if x.primary == "cpu_s" else "wall"
    units = {"z_max": "m", "z_min": "m", "sum_abs_dz": "m", "force_h": "N"}
    ref_rec = ref.members[0]
    lines = [
        "# Run time vs error (issue 6)",
        "",
        f"Command: `{x.cmd}`  ",
        f"Started {x.started}; total wall time {x.total_s / 60:.1f} min.  ",
        f"Machine: {cpu_model()}, {os.cpu_count()} cores (shared with other work); load average "
        f"{x.load_before} at the start, {load_average()} at the end.  ",
        f"Commit {git_commit()}; driver snapshot sha256 {x.driver_hash}… (copied from build/native at the "
        "start).",
        "",
        "## Scene",
        "",
        f"T61 (reference Table 2: 1 layer, d = {der.diameter_m:g} m, sigma_max = tau_max = "
        f"{base.bonds.sigma_max_pa:g} Pa, kn = kt = E/d, 52/78 deg cone, water) on a **shorter sheet**: "
        f"{args.length_m:g} m x {args.width_m:g} m (T61: 100 m x 50 m), {ref_rec.particles} particles, "
        f"{ref_rec.bonds} bonds, {args.gap_m:g} m from the cone, cone at {base.motion.cone_speed_m_s:g} m/s. "
        f"Window: {args.window_s:g} s of simulated time; first contact (first non-zero cone force, "
        f"reference protocol) at {x.t_contact:.3g} s; first bond break at {ref.t_break_mean:.4g} s (mean); "
        f"{ref.broken_end_mean:.0f} bonds broken at {args.window_s:g} s (mean). One rank per run, "
        f"{args.jobs} run(s) at once. Critical steps: bond lattice {der.dt_bounds_s['bond_lattice']:.3g} s "
        f"(governing), 'auto' = {auto_dt(ens, der):.3g} s (as run).",
        "",
        "## Ensembles, statistics and errors",
        "",
        f"Every setting, the reference protocol (dt = {REFERENCE_DT_S:g} s) included, is an **ensemble of "
        f"{n} run(s)** with perturbed initial positions (sheet.jitter_m = {args.jitter_m:g} m, "
        f"sheet.seed = 1..{n}; seed k is the same perturbation in every setting): fracture is chaotic, so "
        "ensemble statistics are compared, not single trajectories.",
        "",
        f"{len(wins)} windows of {args.stat_window_s:g} s from first contact "
        f"({', '.join(f'[{a:.2f}, {b:.2f})' for a, b in wins)} s). Per run, window and metric: the mean and "
        "the peak (max; min for z_min). Metrics: z_max, z_min (particle centres, m from the waterline), "
        "Σ|dz| (m), F_h = |(F_x, F_y)| the horizontal cone force (N), every 0.01 s. Per setting: the "
        "ensemble mean of each statistic and its standard error SE = std / sqrt(N). **Error** = |ensemble "
        "mean − reference ensemble mean| divided by the reference's **range** of the metric (max − min "
        "from first contact to the end of the last window, mean over its members; normalising by the mean "
        "would blow up for z_max and z_min, which pass through 0): "
        + ", ".join(f"{METRIC_LABELS[m]} {x.ranges[m]:.4g} {units[m]}" for m in METRICS)
        + f". First bond break: |Δt| / (d / v_cone) = |Δt| / {x.break_scale:g} s. **Noise floor** = "
        "2 sqrt(SE² + SE_ref²) / range, the 95 % band of the difference of two ensemble means. A setting is "
        f"**within the noise floor** when in every window every error is at most max(noise floor, "
        f"{100 * args.target:g} % target); the tables give each statistic's largest error and largest "
        "noise floor over the windows, and the largest ratio error / max(floor, target) (≤ 1: within)."
        + (
            " With one run per setting there is no SE: no noise floor (–), the tolerance is the target."
            if n < 2
            else ""
        ),
        "",
        "### Size of the noise floor",
        "",
        f"The reference ensemble's own floor (2 sqrt(2) SE_ref / range: what an ensemble of {n} with the "
        f"reference's scatter would get), largest over the windows, against the {100 * args.target:g} % "
        "target:",
        "",
        "| | " + " | ".join(KEY_LABELS[k] for k in ERROR_KEYS) + " |",
        "|---|" + "---:|" * len(ERROR_KEYS),
        f"| {len(wins)} windows, % | "
        + " | ".join(pct(ref.windows.floors.get(k, math.nan)) for k in ERROR_KEYS)
        + " |",
        "| whole window, % | "
        + " | ".join(pct(ref.whole.floors.get(k, math.nan)) for k in ERROR_KEYS)
        + " |",
    ]
    big = [KEY_LABELS[k] for k in ERROR_KEYS if ref.windows.floors.get(k, 0) > args.target]
    finite_floors = [v for v in ref.windows.floors.values() if math.isfinite(v)]
    n_needed = math.ceil(n * max(finite_floors, default=0.0) ** 2 / args.target**2)
    if big:
        lines += [
            "",
            f"Above the target in the windows: {', '.join(big)}. There a setting can be shown to differ "
            f"from the reference only by more than the floor; 'within' means indistinguishable from the "
            f"reference at this ensemble size, not shown to be within {100 * args.target:g} % (the floor "
            f"shrinks as 1/sqrt(N): N = {n_needed} "
            "would bring the largest to the target).",
        ]
    lines += [
        "",
        "## Results",
        "",
        f"Time = mean over the {n} run(s) of a setting ± its SE. Speed-up = the reference protocol's mean / "
        "the setting's, wall time from RunSummary.wall_s (setup and results collection included), CPU "
        "time of the solver processes. "
        + (
            (
                f"**{args.jobs} runs at once on {os.cpu_count()} cores: the runs' wall times share the "
                "machine and do not compare, so the CPU speed-up is the primary one.**"
                if args.jobs > 1
                else "**Runs one after another, but other work shared the machine (`--primary cpu`): the "
                "CPU speed-up is the primary one.**"
            )
            if x.primary == "cpu_s"
            else "Runs one after another, seed by seed: the wall speed-up is the primary one (CPU "
            "speed-up less sensitive to other work on the machine)."
        ),
        "",
        "| setting | dt, s | steps | runs ok | status | wall, s | CPU, s | wall speed-up | CPU speed-up "
        "| t break, s | broken at end | within noise |",
        "|---|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---|",
    ]
    for e in ens:
        n_ok = sum(1 for r in e.members if r.status == "ok")
        status = STATUS_TEXT.get(e.status, e.status)
        stops = [r.stopped_at_s for r in e.members if r.status != "ok" and r.stopped_at_s is not None]
        if stops:
            status += f" at t = {', '.join(f'{t:.3g}' for t in stops)} s"
        verdict = "(reference)" if e.kind == "reference" else ("yes" if e.windows.within() else "no")
        if not e.ok:
            verdict = "–"
        lines.append(
            f"| {e.label} | {e.dt_s:.3g} | {e.steps} | {n_ok}/{len(e.members)} | {status} | "
            f"{e.wall_s:.1f} ± {num(e.wall_se)} | {e.cpu_s:.1f} ± {num(e.cpu_se)} | "
            + (f"{ref.wall_s / e.wall_s:.2f} | " if e.ok else "– | ")
            + (f"{ref.cpu_s / e.cpu_s:.2f} | " if e.ok and e.cpu_s > 0 else "– | ")
            + f"{num(e.t_break_mean, '.4g')} | {num(e.broken_end_mean, '.0f')} | {verdict} |"
        )
    for e in ens:
        for r in e.members:
            if r.status != "ok":
                lines += ["", f"- {r.label}, seed {r.seed}: {r.message}"]
    lines += [
        "",
        f"### Errors over the {len(wins)} windows of {args.stat_window_s:g} s (primary)",
        "",
        "Errors of the ensemble means, % of the reference's range (largest over the windows):",
        "",
        *comparison_rows(ens, "windows", ERROR_KEYS),
        "",
        "Where the ensembles part: per window, the largest error over the eight windowed statistics, %.",
        "",
        "| setting | " + " | ".join(f"[{a:.2f}, {b:.2f}) s" for a, b in wins) + " |",
        "|---|" + "---:|" * len(wins),
    ]
    for e in ens:
        if e.ok and e.kind != "reference":
            lines.append(f"| {e.label} | " + " | ".join(pct(v) for v in e.windows.window_errors) + " |")
    lines += [
        "",
        f"### One window [{wins[0][0]:.2f}, {wins[-1][1]:.2f}) s (secondary)",
        "",
        "The same with a single window from first contact to the end of the last window: the whole-window "
        "means are less sensitive to when a slab breaks off than the shorter windows.",
        "",
        *comparison_rows(ens, "whole", ERROR_KEYS),
    ]
    shas = sorted({r.driver_sha for r in x.records if r.driver_sha})
    if len(shas) > 1:
        lines += [
            "",
            "Driver builds (sha256 prefixes; the runs were made in more than one invocation with "
            "`--reuse`): "
            + "; ".join(
                f"{h}: " + ", ".join(f"{r.label} #{r.seed}" for r in x.records if r.driver_sha == h)
                for h in shas
            )
            + ".",
        ]
    walls = [r.wall_s for r in ref.members]
    cpus = [r.cpu_s for r in ref.members]
    lines += [
        "",
        f"Reference-protocol runs (seeds 1..{n}, same work): wall {', '.join(f'{w:.0f}' for w in walls)} s "
        f"(spread {100 * np.ptp(walls) / np.mean(walls):.0f} % of the mean); CPU "
        f"{', '.join(f'{c:.0f}' for c in cpus)} s. All runs: {sum(r.wall_s for r in x.records) / 60:.1f} min "
        f"of run wall time, {sum(r.cpu_s for r in x.records) / 60:.1f} min of CPU.",
        "",
        "![error vs wall time](accuracy.png)",
        "",
        "## Headline",
        "",
    ]
    best = x.best
    if best is not None:
        c = best.windows
        worst = max(ERROR_KEYS, key=lambda k: c.ratios[k])
        lines.append(
            f"**{best.label}** (dt = {best.dt_s:.3g} s) is the fastest setting within the noise floor "
            f"(ensembles of {n}): {best.time_s(x.primary):.3g} s against {ref.time_s(x.primary):.3g} s of "
            f"{prim_word} time per run for the reference protocol, side by side on this machine, a "
            f"**{ref.time_s(x.primary) / best.time_s(x.primary):.1f}x** speed-up "
            f"({ref.wall_s / best.wall_s:.1f}x in wall time, {ref.cpu_s / best.cpu_s:.1f}x in CPU time). Its "
            f"largest error is {pct(c.max_error())} %; closest to its tolerance: {KEY_LABELS[worst]} "
            f"{pct(c.errors[worst])} % (noise floor {pct(c.floors[worst])} %, ratio {c.ratios[worst]:.2f})."
        )
    else:
        lines.append(
            f"No setting stays within the noise floor (ensembles of {n}): keep the reference protocol."
        )
        stable = [e for e in ens if e.kind != "reference" and e.ok]
        if stable:
            fast = min(stable, key=lambda e: e.time_s(x.primary))
            c = fast.windows
            worst = max(ERROR_KEYS, key=lambda k: c.ratios[k])
            lines += [
                "",
                f"The fastest stable setting, **{fast.label}** (dt = {fast.dt_s:.3g} s), ran "
                f"{ref.time_s(x.primary) / fast.time_s(x.primary):.1f}x faster in {prim_word} time "
                f"({ref.wall_s / fast.wall_s:.1f}x wall, {ref.cpu_s / fast.cpu_s:.1f}x CPU) than the "
                f"reference protocol, with a largest error of {pct(c.max_error())} %; furthest beyond its "
                f"tolerance: {KEY_LABELS[worst]} {pct(c.errors[worst])} % against a noise floor of "
                f"{pct(c.floors[worst])} % (ratio {c.ratios[worst]:.2f}).",
            ]
    # The same question on the one whole window from first contact: the 2 s windows are shorter than
    # the cycle of a slab breaking off, riding up and falling (several seconds), the whole window is not.
    whole_ok = [e for e in ens if e.kind != "reference" and e.ok and e.whole.within()]
    whole_ok.sort(key=lambda e: e.time_s(x.primary))
    if whole_ok:
        means = [k for k in ERROR_KEYS if k.endswith("_mean")]

        def on_means(e: Ensemble) -> str:
            return ", ".join(f"{KEY_LABELS[k]} {pct(e.whole.errors[k])} %" for k in means)

        wb = whole_ok[0]
        lines += [
            "",
            f"On the **one whole window** from first contact ({wins[0][0]:.3g} to {wins[-1][1]:.3g} s), "
            + ", ".join(f"**{e.label}**" for e in whole_ok)
            + f" stay within the noise floor; the fastest, **{wb.label}** (dt = {wb.dt_s:.3g} s), at "
            f"**{ref.time_s(x.primary) / wb.time_s(x.primary):.1f}x** in {prim_word} time "
            f"({ref.wall_s / wb.wall_s:.1f}x wall, {ref.cpu_s / wb.cpu_s:.1f}x CPU), largest error "
            f"{pct(wb.whole.max_error())} %; its errors on the means: {on_means(wb)}.",
        ]
        for e in whole_ok[1:]:
            speed = ref.time_s(x.primary) / e.time_s(x.primary)
            lines[-1] += f" {e.label} (dt = {e.dt_s:.3g} s): {speed:.1f}x, means {on_means(e)}."
    if big:
        lines += [
            "",
            f"The noise floor of the reference ensemble is above the {100 * args.target:g} % target for "
            f"{', '.join(big)} (see above): for these, 'within' is a statement at the ensemble's resolution.",
        ]
    if not [e for e in ens if e.kind == "variant"]:
        lines += [
            "",
            "No `--variant` was given (e.g. `--variant 'auto + far field:numerics.dt_s=auto,"
            "numerics.far_field.enabled=true'`).",
        ]
    lines.append("")
    return "\n".join(lines)


# --- report -----------------------------------------------------------------------------------------


def snapshot_driver(work: Path) -> tuple[Path, str]:
    src = native.driver_path()
    sha = hashlib.sha256(src.read_bytes()).hexdigest()[:16]
    dst = work / f"driver-{sha}" / src.name  # one folder per build: a reused run's driver stays
    dst.parent.mkdir(parents=True, exist_ok=True)
    shutil.copy2(src, dst)
    return dst, sha


def pct(x: float | None) -> str:
    return "–" if x is None or not math.isfinite(x) else f"{100 * x:.1f}"


def num(x: float, fmt: str = ".1f") -> str:
    return "–" if not math.isfinite(x) else format(x, fmt)


def pareto(points: list[tuple[float, float, str]]) -> list[tuple[float, float, str]]:
    """Points not beaten in both time and error, sorted by time."""
    front: list[tuple[float, float, str]] = []
    for p in sorted(points):
        if not front or p[1] < front[-1][1]:
            front.append(p)
    return front


def plot(
    ens: list[Ensemble], ref: Ensemble, target: float, primary: str, n: int, path: Path, title: str
) -> None:
    """Largest ensemble error vs mean wall time (left) and mean CPU time (right), Pareto fronts; the
    reference's own noise floor (its ensemble against another of the same scatter) as a line."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    fig, axes = plt.subplots(1, 2, figsize=(13, 5.4), dpi=110, sharey=True)
    floor = max((v for v in ref.windows.floors.values() if math.isfinite(v)), default=math.nan)
    for ax, attr, xlabel in (
        (axes[0], "wall_s", "mean wall time per run, s (RunSummary.wall_s, 1 rank)"),
        (axes[1], "cpu_s", "mean CPU time per run of the solver processes, s"),
    ):
        pts: list[tuple[float, float, str]] = []
        for i, e in enumerate(e for e in ens if e.ok):
            x, err = e.time_s(attr), 100 * e.windows.max_error()
            se = getattr(e, attr.replace("_s", "_se"))
            pts.append((x, err, e.label))
            color = "k" if e.kind == "reference" else ("C2" if e.windows.within() else "C0")
            ax.errorbar(x, err, xerr=se if math.isfinite(se) else None, fmt="o", color=color, zorder=3)
            dy = 5 - 14 * (i % 2)  # alternate above and below: settings with equal errors stay legible
            ax.annotate(e.label, (x, err), textcoords="offset points", xytext=(5, dy), fontsize=8)
        front = pareto(pts)
        if front:
            ax.step(
                [p[0] for p in front],
                [p[1] for p in front],
                where="post",
                color="C3",
                lw=1.2,
                label="Pareto front",
            )
        if math.isfinite(floor) and floor > 0:
            ax.axhline(
                100 * floor,
                color="0.5",
                ls="--",
                lw=1,
                label=f"reference's largest noise floor ({100 * floor:.1f} %)",
            )
        ax.axhline(100 * target, color="C1", ls=":", lw=1, label=f"target ({100 * target:.0f} %)")
        ax.scatter([], [], color="C2", label="within the noise floor")
        for i, e in enumerate(e for e in ens if not e.ok):
            ax.annotate(
                f"{e.label}: {e.status}, {e.time_s(attr):.3g} s",
                xy=(0.02, 0.96 - 0.05 * i),
                xycoords="axes fraction",
                fontsize=8,
                color="C3",
                va="top",
            )
        ys = [p[1] for p in pts] + ([100 * floor] if math.isfinite(floor) else []) + [100 * target]
        ax.set_ylim(bottom=-0.03 * max(ys), top=1.45 * max(ys))  # headroom for the legend and notes
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel(xlabel + ("  [primary]" if attr == primary else ""))
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    axes[0].set_ylabel(f"largest error of the ensemble means (N = {n}), % of the reference's range")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
