#!/usr/bin/env python3
"""Does the field load converge in particle size? (issue 28 item 4)

One field point (``--case``, default CB100-F05-V05: 1 m of 0.5 MPa ice at 0.5 m/s) run with 1, 2, ...
``--layers`` layers at the same thickness (d = 1, 0.55, 0.38 m for h = 1 m), ``--seeds`` perturbed
sheets each, to ``--duration`` simulated seconds (default 11 s: 5 m of travel), two runs at a time on
one rank each. Every layer count keeps the case's flexural strength: sigma_max is scaled by the
calibration's ratio for that many layers (``--ratio W=R``, sigma_f / sigma_max from
docs/benchmarks/calibration.md; one layer: engine.field_cases.SIGMA_F_PER_SIGMA_MAX).

Per run: the horizontal load's mean, peak and peak of the 1 s mean from first contact on (results.h5
/loads), and the wall time. Writes ``NAME.csv`` and ``NAME.md`` into ``--out`` (default
docs/benchmarks, NAME ``loads_convergence``); run folders under ``--runs`` (default runs/convergence).

Usage::

    .venv/bin/python bench/bench_load_convergence.py [--layers 1 2] [--seeds 2] [--ratio 2=1.9]
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench.lib.intervals import mean_ci, ratio_ci  # noqa: E402
from bench.lib.provenance import cpu_id, git_commit, report_head  # noqa: E402
from bench.lib.runs import rubble_run  # noqa: E402
from bench.lib.tables import read_rows, write_csv  # noqa: E402

Row = dict[str, Any]


def run_one(job: tuple[str, int, float, int, float, Path]) -> Row:
    from engine import physics
    from engine.results import Results

    case, layers, sigma_max, seed, duration, folder = job
    sets = [f"sheet.layers={layers}", f"bonds.sigma_max_pa={sigma_max:.6g}", "sheet.jitter_m=1e-05"]
    t0 = time.monotonic()
    out = subprocess.run(rubble_run(case, duration, sets, seed, folder), capture_output=True, text=True)
    wall = time.monotonic() - t0
    if out.returncode != 0:
        raise SystemExit(f"bench_load_convergence: {folder}: {out.stderr.strip()[-500:]}")
    with Results(folder / "results.h5") as r:
        loads = r.loads()
        assert loads is not None
        h = float(r.info.spec["sheet"]["thickness_m"])
        return {
            "layers": layers,
            "diameter_m": physics.particle_diameter(h, layers),
            "seed": seed,
            "duration_s": duration,
            "sigma_max_pa": sigma_max,
            "particles": r.info.particles,
            "dt_s": r.info.dt_s,
            "mean_fx_n": loads.horizontal["mean_n"],
            "peak_fx_n": loads.horizontal["peak_n"],
            "peak_1s_fx_n": loads.horizontal["peak_1s_n"],
            "wall_s": wall,
        }


def main(argv: list[str] | None = None) -> int:
    from engine import field_cases

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--case", default="CB100-F05-V05")
    ap.add_argument("--layers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--duration", type=float, default=11.0)
    ap.add_argument("--ratio", action="append", default=[], help="W=R: sigma_f / sigma_max of W layers")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--runs", type=Path, default=Path("runs/convergence"))
    ap.add_argument("--name", default="loads_convergence")
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "benchmarks")
    ap.add_argument(
        "--keep",
        action="store_true",
        help="keep the runs OUT/NAME.csv already has at this --duration and run only the missing seeds",
    )
    args = ap.parse_args(argv)
    commit, cpu, started = git_commit(), cpu_id(), datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    ratios = {1: field_cases.SIGMA_F_PER_SIGMA_MAX}
    for item in args.ratio:
        w, _, r = item.partition("=")
        ratios[int(w)] = float(r)
    missing = [w for w in args.layers if w not in ratios]
    if missing:
        ap.error(f"--ratio: give sigma_f / sigma_max for {missing} layers (docs/benchmarks/calibration.md)")
    sigma_f = field_cases.FIELD_CASES[args.case.upper()].flexural_strength_pa
    csv_path = args.out / f"{args.name}.csv"
    kept = kept_rows(csv_path, args.duration) if args.keep else []
    done = {(int(r["layers"]), int(r["seed"])) for r in kept}
    jobs = [
        (args.case.upper(), w, sigma_f / ratios[w], s, args.duration, args.runs / f"w{w}-s{s}")
        for w in sorted(args.layers, reverse=True)  # the longest first
        for s in range(1, args.seeds + 1)
        if (w, s) not in done
    ]
    with ThreadPoolExecutor(args.jobs) as pool:
        new = [{**r, "commit": commit, "cpu": cpu} for r in pool.map(run_one, jobs)]
    rows = sorted(kept + new, key=lambda r: (int(r["layers"]), int(r["seed"])))
    args.out.mkdir(parents=True, exist_ok=True)
    keys = list(dict.fromkeys(k for r in rows for k in r))
    write_csv(csv_path, rows, fieldnames=keys, float_format=".6g")
    md = report(rows, args, commit, started, sigma_f)
    (args.out / f"{args.name}.md").write_text(md)
    print(md)
    return 0


def kept_rows(path: Path, duration_s: float) -> list[Row]:
    """The rows of an earlier report's CSV that ran to ``duration_s`` (and succeeded): what ``--keep``
    does not run again."""
    if not path.is_file():
        return []
    rows = read_rows(path)
    return [r for r in rows if r.get("duration_s") is not None and abs(r["duration_s"] - duration_s) < 1e-9]


SPREAD = 0.3
"""Half-width of one run's peak about its ensemble's mean (the 1 m field ensembles scatter by about
+-30 %, docs/loads.md): two single runs' ratio is inconclusive within (1 - SPREAD) / (1 + SPREAD) to its
inverse."""


LOADS = (("mean_fx_n", "mean F_x"), ("peak_fx_n", "peak"), ("peak_1s_fx_n", "peak of the 1 s mean"))


def _of_layers(rows: list[Row], layers: int, key: str) -> list[float]:
    """``key`` of every run with ``layers`` layers."""
    return [float(r[key]) for r in rows if int(r["layers"]) == layers]


def _runs(rows: list[Row], layers: int) -> int:
    return sum(int(r["layers"]) == layers for r in rows)


def layer_summary(rows: list[Row]) -> list[str]:
    """One line per layer count: d, the runs, and the means over them (with their 95 % half-widths
    where there are two runs or more) of the mean, peak and 1 s peak of F_x (MN). Also docs/loads.md's
    particle-size section (bench_loads), from this report's CSV."""
    out = []
    for w in sorted({int(r["layers"]) for r in rows}):
        cells = []
        for key, label in LOADS:
            m, half = mean_ci(_of_layers(rows, w, key))
            cells.append(
                f"{label} {m / 1e6:.3f}" + (f" +- {half / 1e6:.3f}" if math.isfinite(half) else "") + " MN"
            )
        d = float(np.mean(_of_layers(rows, w, "diameter_m")))
        out.append(f"- {w} layer(s), d = {d:.2f} m, {_runs(rows, w)} run(s): " + ", ".join(cells))
    return out


def trend(rows: list[Row]) -> list[str]:
    """The finest sheet's loads against the coarsest's, in words, with what the runs can and cannot say:
    with two runs or more a size, the ratios' 95 % intervals; with one, the band single runs' scatter
    leaves undecided."""
    ws = sorted({int(r["layers"]) for r in rows})
    if len(ws) < 2:
        return []
    lo, hi = ws[0], ws[-1]
    ratios = {key: ratio_ci(_of_layers(rows, hi, key), _of_layers(rows, lo, key)) for key, _ in LOADS}
    runs = min(_runs(rows, w) for w in ws)
    d_lo, d_hi = (float(np.mean(_of_layers(rows, w, "diameter_m"))) for w in (lo, hi))
    head = f"From {lo} to {hi} layers (d {d_lo:.2f} -> {d_hi:.2f} m) at the same sigma_f: "
    if runs < 2:
        band = (1 - SPREAD) / (1 + SPREAD)
        text = (
            head
            + ", ".join(f"{label} x {ratios[key][0]:.2f}" for key, label in LOADS)
            + ". With one run per size this is a trend, not a statistic: single runs scatter by about "
            f"+-{100 * SPREAD:.0f} % about their ensemble's mean (the field ensembles, docs/loads.md), so a "
            f"ratio of two runs between {band:.2f} and {1 / band:.2f} is inconclusive."
        )
        return [text, ""]
    parts = []
    for key, label in LOADS:
        r, half = ratios[key]
        if abs(r - 1.0) <= half and half > SPREAD:
            word = "inconclusive: the interval holds 1 but is too wide to call the load converged"
        elif abs(r - 1.0) <= half:
            word = "no change resolved"
        else:
            word = "higher" if r > 1 else "lower"
            word = f"{word} with the finer particles"
        parts.append(f"{label} x {r:.2f} +- {half:.2f} ({word})")
    text = (
        head
        + "; ".join(parts)
        + f". Ratios of the means of {runs} or more runs a size, with 95 % intervals (Student's t, the "
        "two means' relative half-widths added in quadrature)."
    )
    return [text, ""]


def report(rows: list[Row], args: argparse.Namespace, commit: str, started: str, sigma_f: float) -> str:

    cmd = (
        f".venv/bin/python bench/bench_load_convergence.py --case {args.case} --layers "
        f"{' '.join(map(str, args.layers))} --seeds {args.seeds} --duration {args.duration:g} "
        + " ".join(f"--ratio {r}" for r in args.ratio)
        + (" --keep" if args.keep else "")
    )
    commits = sorted({str(r["commit"]) for r in rows if r.get("commit")} - {commit})
    own = "this report and its runs" if any(r.get("commit") == commit for r in rows) else "this report"
    made = f"{', '.join(commits)} (earlier runs), {commit} ({own})" if commits else commit
    lines = report_head("Field load against particle size", cmd.strip(), made, started)
    lines += [
        f"{args.case} (h = 1 m, sigma_f = {sigma_f / 1e6:g} MPa at every layer count: sigma_max = sigma_f / "
        f"the calibrated ratio) to {args.duration:g} s, the horizontal load from first contact on, MN; "
        f"one row per run, then the mean over the seeds (+- the 95 % half-width, Student's t).",
        "",
        "| layers | d (m) | seed | particles | sigma_max (kPa) | mean F_x | peak F_x | peak of 1 s mean "
        "| wall (min) | commit | CPU |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {int(r['layers'])} | {r['diameter_m']:.3g} | {int(r['seed'])} | {int(r['particles'])} | "
            f"{r['sigma_max_pa'] / 1e3:.1f} | {r['mean_fx_n'] / 1e6:.3f} | {r['peak_fx_n'] / 1e6:.3f} | "
            f"{r['peak_1s_fx_n'] / 1e6:.3f} | {r['wall_s'] / 60:.1f} | {r.get('commit', '-')} | "
            f"{r.get('cpu') or 'not recorded'} |"
        )
    lines.append("")
    lines += layer_summary(rows)
    lines.append("")
    lines += trend(rows)
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
