#!/usr/bin/env python3
"""Deterministic convergence with the time step: the error of each setting before fracture turns chaotic.

One run per time step of T61's physics on a small sheet (``--length-m`` x ``--width-m``, default 30 m x
30 m, about 1,000 particles; one rank, so every run is deterministic), to ``--duration-s`` (3 s: the
cone touches the sheet at about 1 s, the first bonds break at about 1.3 s). Up to the first breaks the
trajectories are not yet chaotic, so the time-step error can be resolved exactly, against a run at
``--ref-dt`` (2.5e-6 s, 1/4 of the reference's 1e-5 s and 1/50 of 'auto'). Metrics (``t_c`` and
``t_1``: the reference run's first cone contact and first break):

* ``fx_pre``, ``fz_pre``: relative L2 error of the horizontal and vertical cone force over
  [t_c, t_c + ``--window-s``) (0.5 s; interpolated onto the reference's 0.01 s rows; the first breaks
  come within milliseconds of contact, at the contact point, so the window holds the first ones);
* ``deflection_pre``: relative L2 error of the sheet's lowest point, z_min(t) - z_min(0), over the
  same window (the sheet's edge pushed down by the cone);
* ``peak_ratio_pre``: relative error of the largest bond stress ratio (stress / strength) in the
  frames of that window (frames every ``--frame-s``);
* ``t_first_break``: the first break's time, error relative to t_1 - t_c;
* ``t_breaks_K``: the first ``--breaks`` K breaks' times, mean error relative to each t_k - t_c;
* ``where_breaks_K``: the first K breaks' places, mean distance from each of the reference's to the
  nearest of the run's, in particle diameters;
* ``break_state_bias``: the mean over the run's breaks of max(sigma/sigma_max, tau/tau_max) of the
  state each bond was removed in, less 1 (from ``breaks.txt``; exact: 0). The step test removes a
  bond in the first state past its strength (a bias of half a step's stress increment, so O(dt)),
  the midstep test in the state nearest to it (``numerics.break_test``).

For each metric: the error per dt, the observed order p (least-squares slope of log error on log dt
over the dts whose error is above 1e-6, the reference excluded) and the dt at which the error passes
1 %, 5 % and 10 % (log-log interpolation between ladder points; "> largest" where it never does).
The theory beside it: velocity Verlet integrates a mode of angular frequency omega with amplitude error
1/sqrt(1 - (omega dt / 2)^2) - 1, which for the lattice's fastest mode (omega = 2 / dt_crit) is the
column ``verlet_amplitude``.

``--variant LABEL::PATH=VALUE ...`` (repeatable) adds a run at ``--variant-dt`` (default auto) with
those overrides on top of the scene (a speed option: mixed precision, the lattice gap, the far field),
its errors taken against the same reference; its rows carry the label in ``dt``.

Writes ``convergence.csv`` (one row per dt and metric), ``convergence.md`` and ``convergence.png``
into ``--out`` (default docs/benchmarks). Runs go under ``--work`` (/tmp/rubble-bench-convergence);
``--reuse`` keeps finished runs of the same spec.

Usage::

    .venv/bin/python bench/bench_convergence.py [--jobs 2] [--dts 5e-6 1e-5 ... auto] [--reuse]
"""

from __future__ import annotations

import argparse
import json
import math
import shlex
import shutil
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench.lib.provenance import git_commit, load_average, machine  # noqa: E402
from bench.lib.scenes import SMALL_SHEET_JITTER_M, SMALL_SHEET_LENGTH_M, SMALL_SHEET_WIDTH_M  # noqa: E402
from bench.lib.tables import write_csv  # noqa: E402
from engine.presets import preset  # noqa: E402
from engine.run import RunError, run_case  # noqa: E402
from engine.spec import CaseSpec, apply_overrides, canonical_json, derive  # noqa: E402

LADDER = ["5e-6", "1e-5", "2e-5", "3e-5", "4e-5", "6e-5", "8e-5", "1e-4", "auto", "1.6e-4", "2e-4"]
METRICS = [
    "fx_pre",
    "fz_pre",
    "deflection_pre",
    "peak_ratio_pre",
    "t_first_break",
    "t_breaks_K",
    "where_breaks_K",
    "break_state_bias",
]
THRESHOLDS = (0.01, 0.05, 0.10)


def base_spec(args: argparse.Namespace) -> CaseSpec:
    return apply_overrides(
        preset("T61"),
        [
            f"name=bench-convergence-L{args.length_m:g}",
            f"sheet.length_m={args.length_m}",
            f"sheet.width_m={args.width_m}",
            f"sheet.jitter_m={args.jitter_m}",
            "sheet.seed=1",
            f"numerics.duration_s={args.duration_s}",
            "numerics.ranks=1",
            f"numerics.output_interval_s={args.frame_s}",
            *args.set,
        ],
    )


def run_one(
    dt: str, base: CaseSpec, work: Path, reuse: bool, extra: tuple[str, ...] = (), label: str = ""
) -> dict[str, Any]:
    """Run (or reuse) the case at one dt (with ``extra`` overrides); where its results are, what it cost."""
    spec = apply_overrides(base, [f"numerics.dt_s={dt}", *extra])
    folder = work / (f"variant_{label}" if label else f"dt_{dt}")
    record = folder / "bench_record.json"
    if reuse and record.is_file() and json.loads(record.read_text())["spec"] == canonical_json(spec):
        return dict(json.loads(record.read_text()))
    if folder.exists():
        shutil.rmtree(folder)
    t0 = time.monotonic()
    out: dict[str, Any] = {"dt": dt, "dt_s": derive(spec).dt_s, "spec": canonical_json(spec)}
    try:
        summary = run_case(spec, folder)
        out.update(status="ok", results=summary.results, wall_s=summary.wall_s)
    except RunError as exc:
        out.update(status="unstable", results=None, wall_s=time.monotonic() - t0, message=str(exc))
    record.write_text(json.dumps(out, indent=2))
    return out


@dataclass
class Observed:
    """What a run's results.h5 holds for the metrics."""

    t: np.ndarray  # metrics rows, s
    fx: np.ndarray
    fz: np.ndarray
    zmin: np.ndarray
    frame_t: np.ndarray
    frame_peak_ratio: np.ndarray  # largest bond stress ratio per frame
    break_t: np.ndarray  # sorted
    break_xy: np.ndarray  # (n, 3), in break order
    break_ratio: np.ndarray  # max(sigma/sigma_max, tau/tau_max) of the state each bond was removed in


def observe(path: str) -> Observed:
    from engine.results import Results

    with Results(path) as h:
        m = h.metrics()
        t = m["time"]
        ratio = h.bond_ratios()
        assert ratio is not None, f"{path}: no bond frames (outputs.bond_frames)"
        peak = np.nanmax(np.where(np.isfinite(ratio), ratio, np.nan), axis=1)
        bonds = h.bonds()
        bt, pos = bonds.broken_time_s, bonds.break_position_m
        broken = np.isfinite(bt) & (bt >= 0)
        order = np.argsort(bt[broken], kind="stable")
        spec = h.spec
        table = np.genfromtxt(Path(path).parent / "breaks.txt", names=True, dtype=None, encoding=None)
        ratio = np.maximum(
            np.atleast_1d(table["sigma"]) / spec["bonds"]["sigma_max_pa"],
            np.atleast_1d(table["tau"]) / (spec["bonds"]["tau_max_pa"] or spec["bonds"]["sigma_max_pa"]),
        )
        return Observed(
            t,
            m["force_x"],
            m["force_z"],
            m["z_min"],
            h.frame_times(),
            peak,
            bt[broken][order],
            pos[broken][order],
            ratio,
        )


def rel_l2(t: np.ndarray, y: np.ndarray, t_ref: np.ndarray, y_ref: np.ndarray, lo: float, hi: float) -> float:
    sel = (t_ref >= lo) & (t_ref < hi)
    got = np.interp(t_ref[sel], t, y)
    return float(np.linalg.norm(got - y_ref[sel]) / max(float(np.linalg.norm(y_ref[sel])), 1e-300))


def contact_time(obs: Observed) -> float:
    """The first cone contact, s: one metrics interval before the first row with a cone force."""
    first = int(np.argmax(np.abs(obs.fx) > 0))
    return float(obs.t[max(first - 1, 0)])


def errors(run: Observed, ref: Observed, k: int, d: float, window_s: float) -> dict[str, float]:
    """The metrics' errors of ``run`` against ``ref`` (module docstring)."""
    t_c = contact_time(ref)
    t_w = t_c + window_s
    out = {
        "fx_pre": rel_l2(run.t, run.fx, ref.t, ref.fx, t_c, t_w),
        "fz_pre": rel_l2(run.t, run.fz, ref.t, ref.fz, t_c, t_w),
        "deflection_pre": rel_l2(run.t, run.zmin - run.zmin[0], ref.t, ref.zmin - ref.zmin[0], t_c, t_w),
    }
    pre, pre_ref = run.frame_t < t_w, ref.frame_t < t_w
    peak, peak_ref = np.nanmax(run.frame_peak_ratio[pre]), np.nanmax(ref.frame_peak_ratio[pre_ref])
    out["peak_ratio_pre"] = float(abs(peak - peak_ref) / peak_ref)
    if run.break_t.size == 0:
        return out | {
            "t_first_break": math.inf,
            "t_breaks_K": math.inf,
            "where_breaks_K": math.inf,
            "break_state_bias": math.inf,
        }
    # not against the reference: the exact value is 0 (a bond removed in the state that reached its strength)
    out["break_state_bias"] = float(np.mean(run.break_ratio) - 1.0)
    t_1 = float(ref.break_t[0])
    out["t_first_break"] = float(abs(run.break_t[0] - t_1) / (t_1 - t_c))
    n = min(k, ref.break_t.size, run.break_t.size)
    out["t_breaks_K"] = float(np.mean(np.abs(run.break_t[:n] - ref.break_t[:n]) / (ref.break_t[:n] - t_c)))
    gaps = np.linalg.norm(ref.break_xy[:n, None, :] - run.break_xy[None, :n, :], axis=2)
    out["where_breaks_K"] = float(np.mean(gaps.min(axis=1)) / d)
    return out


def order_of(dts: list[float], errs: list[float]) -> float | None:
    pairs = zip(dts, errs, strict=True)
    pts = [(math.log(a), math.log(e)) for a, e in pairs if math.isfinite(e) and e > 1e-6]
    if len(pts) < 2:
        return None
    x, y = np.array(pts).T
    return float(np.polyfit(x, y, 1)[0])


def passes_at(dts: list[float], errs: list[float], level: float) -> str:
    """The smallest dt at which the error reaches ``level`` (log-log interpolation), as text."""
    pairs = sorted(zip(dts, errs, strict=True))
    if pairs and pairs[0][1] >= level:
        return f"< {pairs[0][0]:.1e}"
    for (a, ea), (b, eb) in zip(pairs, pairs[1:], strict=False):
        if eb >= level > ea:
            if not math.isfinite(eb) or ea <= 0:
                return f"{b:.2e}"
            f = (math.log(level) - math.log(ea)) / (math.log(eb) - math.log(ea))
            return f"{math.exp(math.log(a) + f * (math.log(b) - math.log(a))):.2e}"
    return f"> {pairs[-1][0]:.1e}" if pairs else "–"


def plot(rows: list[dict[str, Any]], auto_s: float, crit_s: float, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 5.5))
    for metric in METRICS:
        mine = [r for r in rows if r["metric"] == metric and math.isfinite(r["error"])]
        pts = sorted((r["dt_s"], r["error"]) for r in mine)
        if pts:
            x, y = zip(*pts, strict=True)
            ax.loglog(x, np.maximum(y, 1e-7), "o-", label=metric, ms=4)
    dts = np.geomspace(min(r["dt_s"] for r in rows), max(r["dt_s"] for r in rows), 50)
    amp = 1 / np.sqrt(np.clip(1 - (dts / crit_s) ** 2, 1e-12, None)) - 1
    ax.loglog(dts, amp, "k--", lw=1, label="Verlet amplitude error, fastest bond mode")
    for level in THRESHOLDS:
        ax.axhline(level, color="grey", lw=0.5, ls=":")
    ax.axvline(auto_s, color="red", lw=1, ls="--", label=f"auto ({auto_s:.2e} s)")
    ax.set_xlabel("time step dt, s")
    ax.set_ylabel("error against dt_ref (relative; places in diameters)")
    ax.set_title("Deterministic convergence before fracture turns chaotic (T61 physics, small sheet)")
    ax.legend(fontsize=7, loc="lower right")
    ax.grid(True, which="both", lw=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--length-m", type=float, default=SMALL_SHEET_LENGTH_M)
    ap.add_argument("--width-m", type=float, default=SMALL_SHEET_WIDTH_M)
    ap.add_argument("--jitter-m", type=float, default=SMALL_SHEET_JITTER_M)
    ap.add_argument("--duration-s", type=float, default=3.0)
    ap.add_argument("--frame-s", type=float, default=0.02)
    ap.add_argument("--window-s", type=float, default=0.5, help="the force window after first contact, s")
    ap.add_argument("--breaks", type=int, default=20, help="K: the first K breaks")
    ap.add_argument("--ref-dt", default="2.5e-6")
    ap.add_argument("--dts", nargs="+", default=LADDER)
    ap.add_argument("--set", action="append", default=[], help="PATH=VALUE on top of the scene")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--work", type=Path, default=Path("/tmp/rubble-bench-convergence"))
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "benchmarks")
    ap.add_argument("--name", default="convergence", help="output file stem")
    ap.add_argument("--reuse", action="store_true")
    ap.add_argument("--variant", action="append", default=[], help="LABEL::PATH=VALUE ... at --variant-dt")
    ap.add_argument("--variant-dt", default="auto")
    args = ap.parse_args(argv)
    variants = {}
    for item in args.variant:
        label, sep, sets = item.partition("::")
        if not sep or not label:
            ap.error(f"--variant {item!r}: expected LABEL::PATH=VALUE ...")
        variants[label] = tuple(sets.split())
    started = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    commit, load = git_commit(), load_average()
    base = base_spec(args)
    der = derive(apply_overrides(base, ["numerics.dt_s=auto"]))
    crit = der.dt_bounds_s[der.dt_governing]
    args.work.mkdir(parents=True, exist_ok=True)
    todo = [args.ref_dt, *args.dts]
    with ProcessPoolExecutor(args.jobs) as pool:  # the finest (longest) first
        order = sorted(todo, key=lambda v: der.dt_auto_s if v == "auto" else float(v))
        runs = dict(zip(order, pool.map(run_one, order, [base] * len(order), [args.work] * len(order),
                                        [args.reuse] * len(order)), strict=True))  # fmt: skip
        labels = list(variants)
        runs |= dict(zip(labels, pool.map(run_one, [args.variant_dt] * len(labels), [base] * len(labels),
                                          [args.work] * len(labels), [args.reuse] * len(labels),
                                          [variants[k] for k in labels], labels), strict=True))  # fmt: skip
    ref_run = runs[args.ref_dt]
    if ref_run["status"] != "ok":
        print(f"the reference run failed: {ref_run.get('message')}", file=sys.stderr)
        return 1
    ref = observe(ref_run["results"])
    rows: list[dict[str, Any]] = []
    for dt in [*args.dts, *variants]:
        r = runs[dt]
        errs = {}
        if r["status"] == "ok":
            errs = errors(observe(r["results"]), ref, args.breaks, der.diameter_m, args.window_s)
        for metric in METRICS:
            rows.append(
                {
                    "dt": dt,
                    "variant": " ".join(variants.get(dt, ())),
                    "dt_s": r["dt_s"],
                    "dt_over_critical": r["dt_s"] / crit,
                    "metric": metric,
                    "error": errs.get(metric, math.inf),
                    "status": r["status"],
                    "wall_s": r["wall_s"],
                    "verlet_amplitude": 1 / math.sqrt(max(1 - (r["dt_s"] / crit) ** 2, 1e-12)) - 1,
                }
            )
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(args.out / f"{args.name}.csv", rows, float_format=".6g")
    plot([r for r in rows if not r["variant"]], der.dt_auto_s, crit, args.out / f"{args.name}.png")
    cmd = shlex.join([".venv/bin/python", "bench/bench_convergence.py", *(argv or sys.argv[1:])])
    md = report(args, rows, runs, der, crit, ref, cmd, commit, started, load, list(variants))
    (args.out / f"{args.name}.md").write_text(md)
    print(md)
    return 0


def report(
    args: argparse.Namespace,
    rows: list[dict[str, Any]],
    runs: dict[str, dict[str, Any]],
    der: Any,
    crit: float,
    ref: Observed,
    cmd: str,
    commit: str,
    started: str,
    load: str,
    variants: list[str],
) -> str:
    t_c = contact_time(ref)
    L = [
        f"# Deterministic convergence with dt ({args.name})",
        "",
        f"Command: `{cmd}`  ",
        f"Commit {commit}; {machine()}; started {started} (load {load}).",
        "",
        f"Scene: T61 physics on a {args.length_m:g} m x {args.width_m:g} m sheet, jitter {args.jitter_m:g} m "
        f"(seed 1), {args.duration_s:g} s, one rank; {' '.join(args.set) or 'no other change'}. "
        f"Reference run: dt = {args.ref_dt} s (first contact t_c = {t_c:.3f} s, first break "
        f"t_1 = {ref.break_t[0]:.4f} s, {ref.break_t.size} breaks by the end). 'auto' = "
        f"{der.dt_auto_s:.3e} s; the governing critical step ({der.dt_governing}) {crit:.3e} s.",
        "",
        f"Error per dt (relative; `where_breaks_K` in particle diameters; K = {args.breaks}):",
        "",
        "| dt, s | dt / critical | " + " | ".join(METRICS) + " | Verlet amplitude | wall, s |",
        "|---" * (len(METRICS) + 4) + "|",
    ]
    for dt in args.dts:
        sel = {r["metric"]: r for r in rows if r["dt"] == dt}
        first = sel[METRICS[0]]
        cells = [
            f"{sel[m]['error']:.2e}" if math.isfinite(sel[m]["error"]) else first["status"] for m in METRICS
        ]
        label = f"{first['dt_s']:.3e}" + (" (auto)" if dt == "auto" else "")
        L.append(
            f"| {label} | {first['dt_over_critical']:.3f} | " + " | ".join(cells)
            + f" | {first['verlet_amplitude']:.2e} | {first['wall_s']:.1f} |"
        )  # fmt: skip
    if variants:
        L += ["", f"Speed options at dt = {args.variant_dt}, against the same reference:", ""]
        L += [
            "| option | overrides | " + " | ".join(METRICS) + " | wall, s |",
            "|---" * (len(METRICS) + 3) + "|",
        ]
        for label in variants:
            sel = {r["metric"]: r for r in rows if r["dt"] == label}
            first = sel[METRICS[0]]
            cells = [
                f"{sel[m]['error']:.2e}" if math.isfinite(sel[m]["error"]) else first["status"]
                for m in METRICS
            ]
            L.append(
                f"| {label} | `{first['variant']}` | " + " | ".join(cells) + f" | {first['wall_s']:.1f} |"
            )
    L += ["", "Observed order and where each error passes 1 %, 5 % and 10 %:", ""]
    L += ["| metric | order p | 1 % at dt | 5 % at dt | 10 % at dt |", "|---|---|---|---|---|"]
    for metric in METRICS:
        pts = [(r["dt_s"], r["error"]) for r in rows if r["metric"] == metric and not r["variant"]]
        dts, errs = [p[0] for p in pts], [p[1] for p in pts]
        p = order_of(dts, errs)
        L.append(f"| {metric} | {p:.2f} | " if p is not None else f"| {metric} | – | ")
        L[-1] += " | ".join(passes_at(dts, errs, lv) for lv in THRESHOLDS) + " |"
    L += ["", f"![convergence]({args.name}.png)", ""]
    ref_wall = runs[args.ref_dt]["wall_s"]
    L.append(f"Reference run wall time {ref_wall:.1f} s.")
    return "\n".join(L) + "\n"


if __name__ == "__main__":
    raise SystemExit(main())
