#!/usr/bin/env python3
"""Performance: what skipping buys, measured side by side against the reference protocol.

Three parts (``--parts``, default all), each a real run of the engine (``engine.run.run_case``):

* ``window``: T61 over the same window (``--window-s``, from t = 0, so it holds the first contact and
  the first fractures), run with the reference protocol (dt = 1e-5 s, nothing skipped, one rank) and
  with the speed options one by one and together (auto dt; + ranks auto; + far-field freezing).
  For each: wall time, speed-up over the reference, and the window's mean of z_max, z_min, sum|dz|
  and the horizontal cone force against the reference's (relative differences of single runs;
  fracture is chaotic, so they measure no accuracy: docs/benchmarks/equivalence.md compares ensembles).
* ``t61``: T61 to ``--t61-duration-s`` (default 100 s) at auto dt on ranks auto; wall time against
  the 10-minute target.
* ``sizes``: cost against size: 1-layer sheets (d = 1 m, T61's material) of about 5k, 20k, 50k, 100k and 200k
  particles at auto dt, 1 and 2 ranks, ``--size-window-s`` of simulated time; wall time per simulated
  second (set-up excluded: from the progress reports), peak memory per rank, memory per particle; and
  T63 (3 layers, 48,048 particles) timed the same way, extrapolated to its 50 s.

Writes ``performance.md``, ``performance.csv`` and ``scaling.png`` into ``--out``
(default docs/benchmarks). Usage::

    .venv/bin/python bench/bench_performance.py [--parts window t61 sizes] [--window-s 5]
"""

from __future__ import annotations

import argparse
import csv
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench.lib.provenance import bond_batch_build, git_commit, machine  # noqa: E402
from bench.lib.runs import Timed, run_timed  # noqa: E402
from bench.lib.series import WINDOW_METRICS, first_contact, window_means  # noqa: E402
from bench.lib.tables import write_csv  # noqa: E402
from engine import native, presets  # noqa: E402
from engine.run import RunProgress, RunSummary, run_case  # noqa: E402
from engine.scene.build import sheet_particle_count  # noqa: E402
from engine.spec import CaseSpec, apply_overrides, derive  # noqa: E402

TARGET_T61_WALL_S = 600.0
TARGET_SPEEDUP = 30.0
TOLERANCE = 0.05
"""Largest relative difference of a window mean from the reference's for a setting to count as accurate."""


def _max_abs_diff(row: dict[str, Any]) -> float:
    return max(abs(row[f"rel_diff_{m}"]) for m in METRICS)


METRICS = WINDOW_METRICS

RIGID_FAR_FIELD = ["numerics.far_field.enabled=true", "numerics.far_field.rigid=true"]

SETTINGS: dict[str, list[str]] = {
    "reference (dt 1e-5, 1 rank)": ["numerics.dt_s=1e-5", "numerics.ranks=1"],
    "auto dt, 1 rank": ["numerics.dt_s=auto", "numerics.ranks=1"],
    "auto dt, ranks auto": ["numerics.dt_s=auto", "numerics.ranks=auto"],
    # The largest dt that the 3-run ensembles of docs/benchmarks/history/accuracy.md found within
    # their noise floor; coarser than the earlier auto (1.30e-4 s), which 32-run ensembles show
    # changes the failure mode (docs/benchmarks/equivalence.md): a step to time, not to use.
    "dt 2e-4, ranks auto": ["numerics.dt_s=2e-4", "numerics.ranks=auto"],
    # The far field held in place (before the rigid one; "far field" in the runs of 2026-12-12).
    "auto dt, held far field, 1 rank": [
        "numerics.dt_s=auto",
        "numerics.ranks=1",
        "numerics.far_field.enabled=true",
        "numerics.far_field.rigid=false",
    ],
    "auto dt, held far field, ranks auto": [
        "numerics.dt_s=auto",
        "numerics.ranks=auto",
        "numerics.far_field.enabled=true",
        "numerics.far_field.rigid=false",
    ],
    "auto dt, rigid far field, ranks auto": [
        "numerics.dt_s=auto",
        "numerics.ranks=auto",
        *RIGID_FAR_FIELD,
    ],
    "dt 2e-4, rigid far field, ranks auto": [
        "numerics.dt_s=2e-4",
        "numerics.ranks=auto",
        *RIGID_FAR_FIELD,
    ],
    "dt 2e-4, rigid far field + 4 m wall band, ranks auto": [
        "numerics.dt_s=2e-4",
        "numerics.ranks=auto",
        *RIGID_FAR_FIELD,
        "numerics.far_field.wall_band_m=4",
    ],
}
REFERENCE = "reference (dt 1e-5, 1 rank)"
# The full-T61 part: the engine's defaults (the far field, off by default, misses T61's far failure).
FASTEST = "auto dt, ranks auto"


def part_window(window_s: float, work: Path, rows: list[dict[str, Any]]) -> list[str]:
    base = apply_overrides(
        presets.preset("T61"), [f"numerics.duration_s={window_s}", "outputs.bond_frames=true"]
    )
    out: dict[str, Timed] = {}
    chosen = [REFERENCE] + [
        k for k in SETTINGS if k != REFERENCE and (not ARGS.settings or k in ARGS.settings)
    ]
    # The reference runs once (minutes); the fast settings ARGS.fast_repeats times, keeping the run
    # of median wall time: on a shared host one run's wall time moves by 10-25 %, and it drifts over
    # the reference's minutes, so half of each fast setting's runs come before the reference and the
    # rest after it.
    runs: dict[str, list[Timed]] = {name: [] for name in chosen}

    def run_one(name: str, rep: int) -> None:
        t = time.monotonic()
        folder = work / f"window-{chosen.index(name)}-{rep}"
        runs[name].append(run_timed(apply_overrides(base, SETTINGS[name]), folder))
        print(
            f"  {name}: {runs[name][-1].summary.wall_s:.1f} s (stepping {runs[name][-1].run_wall_s:.1f} s)",
            flush=True,
        )
        if not (folder / "results.h5").is_file():
            raise SystemExit(f"{name}: no results after {time.monotonic() - t:.0f} s")

    fast = chosen[1:]
    before = ARGS.fast_repeats // 2
    for rep in range(before):
        for name in fast:
            run_one(name, rep)
    run_one(REFERENCE, 0)
    for rep in range(before, ARGS.fast_repeats):
        for name in fast:
            run_one(name, rep)
    for name in chosen:
        ordered = sorted(runs[name], key=lambda r: r.summary.wall_s)
        out[name] = ordered[len(ordered) // 2]
        out[name].extra["walls_s"] = [r.summary.wall_s for r in runs[name]]  # in the order they ran
    ref = out[REFERENCE]
    assert ref.summary.results
    t_contact = first_contact(ref.summary.results)
    windows = [(max(t_contact, 0.0), window_s)]
    ref_means = window_means(ref.summary.results, *windows[0])
    lines = [
        f"### Same window, side by side: T61, t = 0 to {window_s:g} s",
        "",
        f"Statistics over t = {windows[0][0]:.2f} to {windows[0][1]:.2f} s (from the first contact in the "
        "reference run). Differences are relative to the reference's window mean."
        + (
            f" Each setting but the reference ran {ARGS.fast_repeats} times ({ARGS.fast_repeats // 2} of them"
            " before the reference, the others after it); the run of median wall time is shown (all wall"
            " times, in the order they ran, in performance.csv, `walls_s`)."
            if ARGS.fast_repeats > 1
            else ""
        ),
        "",
        "| setting | dt, s | ranks | wall, s | speed-up | " + " | ".join(f"Δ{m}" for m in METRICS) + " |",
        "|---|---|---|---|---|" + "---|" * len(METRICS),
    ]
    for name, r in out.items():
        assert r.summary.results
        means = window_means(r.summary.results, *windows[0])
        diffs = {
            m: (means[m] - ref_means[m]) / abs(ref_means[m]) if ref_means[m] else float("nan")
            for m in METRICS
        }
        speed = ref.summary.wall_s / r.summary.wall_s
        lines.append(
            f"| {name} | {r.summary.dt_s:.3g} | {r.summary.ranks} | {r.summary.wall_s:.1f} | {speed:.1f}x | "
            + " | ".join(f"{100 * diffs[m]:+.1f} %" for m in METRICS)
            + " |"
        )
        rows.append(
            {
                "part": "window",
                "setting": name,
                "dt_s": r.summary.dt_s,
                "ranks": r.summary.ranks,
                "particles": r.summary.particles,
                "simulated_s": window_s,
                "wall_s": r.summary.wall_s,
                "walls_s": " ".join(f"{w:.1f}" for w in r.extra["walls_s"]),
                "speedup": speed,
                **{f"mean_{m}": means[m] for m in METRICS},
                **{f"rel_diff_{m}": diffs[m] for m in METRICS},
            }
        )
    _plot_window([rows[-len(out) :]], Path(ARGS.out) / "window.png")
    within = [k for k, r in zip(out, rows[-len(out) :], strict=True) if _max_abs_diff(r) <= TOLERANCE]
    fastest = min(out, key=lambda k: out[k].summary.wall_s)
    best = min(within, key=lambda k: out[k].summary.wall_s) if within else None
    lines += [""]
    if best is not None:
        lines.append(
            f"Fastest setting whose window means stay within {100 * TOLERANCE:g} % of the reference's: "
            f"**{best}, {ref.summary.wall_s / out[best].summary.wall_s:.1f}x** the reference protocol's "
            f"time-to-solution (target {TARGET_SPEEDUP:g}x, stretch 50x)."
        )
    if fastest != best:
        worst = _max_abs_diff(rows[-len(out) + list(out).index(fastest)])
        lines.append(
            f"The fastest of all, {fastest}, is {ref.summary.wall_s / out[fastest].summary.wall_s:.1f}x, "
            f"with a largest difference of {100 * worst:.1f} %."
        )
    lines.append("")
    return lines


def part_t61(work: Path, rows: list[dict[str, Any]], duration_s: float) -> list[str]:
    spec = apply_overrides(presets.preset("T61"), [*SETTINGS[FASTEST], f"numerics.duration_s={duration_s}"])
    r = run_timed(spec, work / "t61-full")
    s = r.summary
    ff = (work / "t61-full" / "farfield.txt").read_text().split("\n")[-2].split()
    rows.append(
        {
            "part": "t61",
            "setting": FASTEST,
            "dt_s": s.dt_s,
            "ranks": s.ranks,
            "particles": s.particles,
            "simulated_s": duration_s,
            "wall_s": s.wall_s,
        }
    )
    ok = "meets" if s.wall_s <= TARGET_T61_WALL_S else "misses"
    fm = s.final_metrics
    return [
        f"### T61 to {duration_s:g} s with every speed option ({FASTEST})",
        "",
        f"{s.particles} particles, {s.bonds} bonds, dt = {s.dt_s:.3g} s ({s.steps} steps), {s.ranks} ranks: "
        f"**{s.wall_s:.0f} s wall** ({s.wall_s / 60:.1f} min; it {ok} the 10-minute target, stretch 5). "
        f"At the end {ff[2]} particles were active and {ff[3]} frozen; {fm.get('broken_bonds', 0):.0f} bonds "
        f"broken, z_max {fm.get('z_max_m', float('nan')):.2f} m, peak horizontal force "
        f"{fm.get('peak_force_x_n', float('nan')) / 1e6:.2f} MN. The reference study's T61 took 77,171 s.",
        "",
    ]


def _sheet(length_m: float, width_m: float) -> CaseSpec:
    return apply_overrides(
        presets.preset("T61"),
        [
            f"sheet.length_m={length_m}",
            f"sheet.width_m={width_m}",
            "numerics.dt_s=auto",
            "outputs.bond_frames=false",
            "numerics.output_interval_s=10",
        ],
    )


SIZES = {  # (length, width) of 1-layer d = 1 m sheets
    "5k": (100.0, 50.0),
    "20k": (200.0, 100.0),
    "50k": (320.0, 160.0),
    "100k": (450.0, 225.0),
    "200k": (600.0, 300.0),
}


def part_sizes(window_s: float, work: Path, rows: list[dict[str, Any]], ranks: list[int]) -> list[str]:
    lines = [
        f"### Cost against size (auto dt, {window_s:g} s simulated per run, no far field)",
        "",
        "| sheet | particles | ranks | dt, s | wall per simulated s, s | particle-steps/s "
        "| peak RSS per rank, MB |",
        "|---|---|---|---|---|---|---|",
    ]
    pts: dict[int, list[tuple[int, float]]] = {p: [] for p in ranks}
    rss: list[tuple[int, float]] = []
    for label, (length, width) in SIZES.items():
        for p in ranks:
            spec = apply_overrides(
                _sheet(length, width),
                [
                    f"numerics.duration_s={window_s}",
                    f"numerics.ranks={p}",
                    f"numerics.force_interval_s={window_s / 10}",
                ],
            )
            n = sheet_particle_count(spec)
            r = _measure_rss(spec, work / f"size-{label}-{p}")
            per_s = r.run_wall_s / window_s
            rate = n * r.summary.steps / r.run_wall_s
            pts[p].append((n, per_s))
            if p == 1:
                rss.append((n, r.peak_rss_mb))
            lines.append(
                f"| {label} | {n} | {p} | {r.summary.dt_s:.3g} | {per_s:.1f} | {rate:.3g} "
                f"| {r.peak_rss_mb:.0f} |"
            )
            rows.append(
                {
                    "part": "sizes",
                    "setting": label,
                    "dt_s": r.summary.dt_s,
                    "ranks": p,
                    "particles": n,
                    "simulated_s": window_s,
                    "wall_s": r.summary.wall_s,
                    "stepping_wall_s": r.run_wall_s,
                    "peak_rss_mb": r.peak_rss_mb,
                }
            )
            print(f"  {label} x{p}: {per_s:.1f} s per simulated s, {r.peak_rss_mb:.0f} MB", flush=True)
    (n0, m0), (n1, m1) = rss[0], rss[-1]
    per_particle_kb = (m1 - m0) * 1024 / (n1 - n0)
    lines += [
        "",
        f"Memory: about **{per_particle_kb:.1f} kB per particle** on one rank (peak RSS from "
        f"{n0} to {n1} particles), plus about {m0 - per_particle_kb * n0 / 1024:.0f} MB fixed.",
        "",
    ]
    # T63 measured the same way and extrapolated to 50 s
    t63 = apply_overrides(
        presets.preset("T63"),
        [
            "numerics.dt_s=auto",
            f"numerics.duration_s={window_s}",
            "outputs.bond_frames=false",
            "numerics.output_interval_s=10",
            f"numerics.force_interval_s={window_s / 10}",
            f"numerics.ranks={max(ranks)}",
        ],
    )
    r = _measure_rss(t63, work / "t63")
    est = r.run_wall_s / window_s * 50.0
    der = derive(t63)
    lines += [
        f"T63 (48,048 particles, 3 layers, d = 0.38 m): auto dt = {der.dt_s:.3g} s; "
        f"{r.run_wall_s / window_s:.0f} s "
        f"of wall per simulated second on {max(ranks)} ranks, so **about {est / 3600:.1f} h to its 50 s** "
        f"(no far field; the reference study took 868,487 s on two processors).",
        "",
    ]
    rows.append(
        {
            "part": "t63",
            "setting": "T63 auto",
            "dt_s": der.dt_s,
            "ranks": max(ranks),
            "particles": 48048,
            "simulated_s": window_s,
            "wall_s": r.summary.wall_s,
            "stepping_wall_s": r.run_wall_s,
            "estimate_50s_wall_s": est,
        }
    )
    _plot(pts, Path(ARGS.out) / "scaling.png")
    return lines


def _measure_rss(spec: CaseSpec, folder: Path) -> Timed:
    """A run in a child process of its own (this script with --child), so that its peak RSS is its own."""
    import json

    folder.mkdir(parents=True, exist_ok=True)
    (folder.parent / f"{folder.name}.json").write_text(spec.model_dump_json())
    out = subprocess.run(
        [sys.executable, __file__, "--child", str(folder.parent / f"{folder.name}.json"), str(folder)],
        capture_output=True,
        text=True,
        check=True,
    )
    data = json.loads(out.stdout.strip().splitlines()[-1])
    return Timed(RunSummary(**data["summary"]), float(data["run_wall"]), data["rss_kb"] / 1024.0)


def _child(spec_path: str, folder: str) -> None:
    import json

    from engine.spec import parse_spec

    seen: list[RunProgress] = []
    s = run_case(parse_spec(json.loads(Path(spec_path).read_text())), Path(folder), on_progress=seen.append)
    rss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    run_wall = seen[-1].wall_s if len(seen) > 1 else s.wall_s
    print(json.dumps({"summary": s.as_dict(), "run_wall": run_wall, "rss_kb": rss}))


def _plot(pts: dict[int, list[tuple[int, float]]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for p, xy in pts.items():
        n, w = zip(*xy, strict=True)
        ax.loglog(n, w, "o-", label=f"{p} rank{'s' if p > 1 else ''}")
    ax.set_xlabel("particles (1-layer sheet, d = 1 m)")
    ax.set_ylabel("wall time per simulated second, s")
    ax.set_title("Cost against size, auto dt (bonded, cone, water)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def _plot_window(runs: list[list[dict[str, Any]]], path: Path) -> None:
    """Speed-up against the largest window-mean difference, one marker per setting and run."""
    import matplotlib
    import matplotlib.ticker

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2))
    markers = "os^D"
    colour: dict[str, str] = {}  # one colour per setting, in the order they first appear
    for k, rows in enumerate(runs):
        for r in rows:
            if r["setting"] == REFERENCE:
                continue
            new = r["setting"] not in colour
            colour.setdefault(r["setting"], f"C{len(colour) % 10}")
            ax.plot(
                float(r["speedup"]),
                100 * _max_abs_diff(r),
                markers[k % 4],
                color=colour[r["setting"]],
                ms=8,
                label=r["setting"] if new else None,
            )
    ax.axhline(100 * TOLERANCE, color="k", lw=0.8, ls="--")
    ax.axvline(TARGET_SPEEDUP, color="k", lw=0.8, ls=":")
    ax.set_xscale("log")
    ax.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
    ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.set_xticks([10, 15, 20, 30, 40, 50])
    ax.set_xlabel("time-to-solution speed-up over the reference protocol (dt 1e-5 s, 1 rank)")
    ax.set_ylabel("largest window-mean difference, %")
    ax.set_title(f"T61 side by side (markers: {len(runs)} benchmark run(s)); dashed: 5 %, dotted: 30x")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="lower left", bbox_to_anchor=(0.0, 0.15))
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def _read_window_rows(csv_path: str) -> list[dict[str, Any]]:
    with open(csv_path, newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["part"] == "window"]
    for r in rows:
        for k in list(r):
            if k.startswith("rel_diff_") or k == "speedup":
                r[k] = float(r[k])
    return rows


ARGS: argparse.Namespace


def main() -> None:
    global ARGS
    if len(sys.argv) == 4 and sys.argv[1] == "--child":
        _child(sys.argv[2], sys.argv[3])
        return
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument(
        "--parts", nargs="+", default=["window", "t61", "sizes"], choices=["window", "t61", "sizes"]
    )
    ap.add_argument("--window-s", type=float, default=5.0, help="window of the side-by-side part, s")
    ap.add_argument(
        "--settings",
        nargs="+",
        choices=[k for k in SETTINGS if k != REFERENCE],
        help="window part: only these settings besides the reference (default all)",
    )
    ap.add_argument(
        "--fast-repeats",
        type=int,
        default=1,
        help="window part: runs of each non-reference setting; the median wall time is kept (default 1)",
    )
    ap.add_argument("--t61-duration-s", type=float, default=100.0)
    ap.add_argument("--size-window-s", type=float, default=0.2, help="simulated time of each size run, s")
    ap.add_argument("--ranks", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--out", default=str(REPO / "docs" / "benchmarks"))
    ap.add_argument(
        "--plot-window",
        nargs="+",
        metavar="CSV",
        help="only draw window.png in --out from these performance.csv files (one marker per file)",
    )
    ARGS = ap.parse_args()
    out = Path(ARGS.out)
    out.mkdir(parents=True, exist_ok=True)
    if ARGS.plot_window:
        _plot_window([_read_window_rows(c) for c in ARGS.plot_window], out / "window.png")
        return
    rows: list[dict[str, Any]] = []
    t0 = time.monotonic()
    head = [
        "# Performance: what skipping buys",
        "",
        "Command: `.venv/bin/python bench/bench_performance.py " + " ".join(sys.argv[1:]) + "`",
        "",
        f"Machine: {machine()}, load average "
        f"{os.getloadavg()[0]:.2f} at the start. Driver: {native.driver_path()} (bond batch build "
        f"`{bond_batch_build()}`); commit {git_commit()}.",
        "",
    ]
    body: list[str] = []
    with tempfile.TemporaryDirectory(prefix="rubble-perf-") as tmp:
        work = Path(tmp)
        if "window" in ARGS.parts:
            body += part_window(ARGS.window_s, work, rows)
        if "t61" in ARGS.parts:
            body += part_t61(work, rows, ARGS.t61_duration_s)
        if "sizes" in ARGS.parts:
            body += part_sizes(ARGS.size_window_s, work, rows, ARGS.ranks)
    tail = [
        f"Total wall time of the benchmark: {time.monotonic() - t0:.0f} s; load average at the end "
        f"{os.getloadavg()[0]:.2f}.",
        "",
    ]
    (out / "performance.md").write_text("\n".join(head + body + tail))
    write_csv(out / "performance.csv", rows, sorted({k for r in rows for k in r}))
    print("\n".join(body + tail))


if __name__ == "__main__":
    main()
