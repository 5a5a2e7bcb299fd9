#!/usr/bin/env python3
"""Field loads (issue 28): the CB-... field cases run as one sweep through the service, their load
statistics beside ISO 19906 (with and without the 1.6 over-prediction found on the Confederation
Bridge) and Ralston, and the report docs/loads.md.

1. ``--points`` (field presets, engine.field_cases) x ``--seeds`` perturbed sheets (``sheet.seed``,
   ``sheet.jitter_m`` = 1e-5 m) are submitted as one ``POST /sweeps`` to a fresh stack (Redis, SQLite,
   the API, ``--workers`` Celery workers of one case each) whose data folder is ``--data`` (default
   ``runs/loads``, git-ignored). A point already run there (same spec) is not run again: the service
   returns the stored case, so the sweep can be extended point by point.
2. For every case: the statistics of ``/loads`` (results.h5) from first contact on (horizontal and
   vertical load, ride-up, rubble volume), the analytic loads for its geometry and ice, the mean
   horizontal load over the middle and the last third of the contact (the steady-state check) and the
   run's wall time; one row each in ``OUT/loads_runs.csv``.
3. ``docs/loads.md`` (``--doc``) from those rows, docs/benchmarks/calibration.csv, and plots
   ``OUT/loads_thickness.png``, ``OUT/loads_speed.png`` and ``OUT/loads_series.png``.

``--report-only`` skips 1 and 2 and writes 3 from ``OUT/loads_runs.csv``.

Usage::

    .venv/bin/python bench/bench_loads.py [--points CB100-F05-V05 CB100-F07-V05:3 ...] [--seeds 3]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from contextlib import ExitStack
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench.bench_load_convergence import layer_summary, trend  # noqa: E402
from bench.lib.intervals import mean_ci, ratio_ci  # noqa: E402
from bench.lib.provenance import cpu_id, git_commit, report_head  # noqa: E402
from bench.lib.stack import stack  # noqa: E402
from bench.lib.tables import read_rows as read_table  # noqa: E402
from bench.lib.tables import write_csv  # noqa: E402

Row = dict[str, Any]
DEFAULT_POINTS = [
    "CB050-F05-V10",
    "CB075-F05-V10",
    "CB100-F05-V10",
    "CB075-F07-V10",
    "CB075-F05-V05",
    "CB100-F05-V05",
    "CB100-F07-V05",
    "CB100-F07-V10",
    "CB100-F05-V01",
    "CB100-F07-V01",
    "CB100-F05-V10-L60",
    "CB100-F05-V10-L100",
    "CB100-F05-V10-S30",
    "CB100-F07-V10-S30",
]
"""The points `make bench-loads` runs, the longest first: the thickness trend at 0.5 MPa and 1 m/s (three
thicknesses), at 0.7 MPa and 1 m/s and at 0.5 MPa and 0.5 m/s (two each), the strength and the speed at
1 m, down to 0.1 m/s (0.5 m at 0.5 m/s and the 0.1 m/s cases of thinner ice cost 8 to 40 times
CB100-F05-V05: docs/loads.md, "Not run yet"); then the variants: the 60 and 100 m sheets (steady state)
and the 30 deg cone at both strengths."""
JITTER_M = 1e-5
ISO_FIELD_FACTOR = 1.6
"""ISO 19906's Croasdale method over-predicts the Confederation Bridge's measured loads by about this
factor across 50+ events (Croasdale et al., OTC-27385, 2016)."""
FIELD_ENVELOPE_N = (2.0e6, 4.3e6)
"""Measured peak loads per pier: about 2 MN (4 April 2003, warm ~1 m ice) to 4.3 MN (pier P24, 2008-10)."""


# --- running -------------------------------------------------------------------------------------


def run_sweep(
    data: Path, points: dict[str, list[int]], workers: int, duration_s: float | None = None
) -> list[Row]:
    """Run each point (preset -> its seeds) through one stack: one ``POST /sweeps`` per set of seeds,
    all queued at once, so the workers stay busy across them; the rows of every case."""
    from jobs import local

    groups: dict[tuple[int, ...], list[str]] = {}
    for preset, seeds in points.items():
        groups.setdefault(tuple(seeds), []).append(preset)
    rows: list[Row] = []
    with ExitStack() as es:
        redis_url = es.enter_context(local.redis_server())
        http = es.enter_context(stack(data, redis_url, workers=workers))
        sweep_ids = []
        for seed_set, presets in groups.items():
            grid: dict[str, list[Any]] = {
                "preset": presets,
                "sheet.seed": list(seed_set),
                "sheet.jitter_m": [JITTER_M],
                # one rank per case, one case per worker: 'auto' gives the 0.5 m sheets two ranks, which
                # with two workers puts four solvers on two cores
                "numerics.ranks": [1],
            }
            if duration_s is not None:  # a short trial of the whole chain
                grid["numerics.duration_s"] = [duration_s]
            body = {"name": "field loads", "base": {"preset": presets[0]}, "grid": grid}
            r = http.post("/sweeps", json=body)
            if r.status_code >= 400:
                raise SystemExit(f"bench_loads: the sweep was refused: {r.text}")
            sweep_ids.append(r.json()["id"])
        last = 0.0
        while True:
            sweeps = [http.get(f"/sweeps/{i}").json() for i in sweep_ids]
            if all(s["done"] for s in sweeps):
                break
            if time.monotonic() - last > 60:
                fraction = sum(s["fraction"] for s in sweeps) / len(sweeps)
                etas = [s["eta_s"] for s in sweeps if s.get("eta_s")]
                print(
                    f"bench_loads: {100 * fraction:.0f} % {[s['counts'] for s in sweeps]}"
                    + (f", about {max(etas) / 60:.0f} min left" if etas else ""),
                    flush=True,
                )
                last = time.monotonic()
            time.sleep(2)
        for sweep in sweeps:
            for p in sweep["points"]:
                case = http.get(f"/cases/{p['case_id']}").json()
                rows.append(collect(case, data / "cases" / case["id"] / "results.h5", p["point"]))
    return rows


def parse_points(tokens: list[str], seeds: int) -> dict[str, list[int]]:
    """``--points`` tokens, ``PRESET`` (seeds 1 to ``seeds``) or ``PRESET:S,S`` (those seeds), as
    preset -> seeds; ValueError names a token that is not a field case or has a bad seed list."""
    from engine import field_cases

    out: dict[str, list[int]] = {}
    for token in tokens:
        name, _, listed = token.upper().partition(":")
        if name not in field_cases.FIELD_CASES:
            raise ValueError(f"--points: {name} is not a field case (rubble presets)")
        try:
            chosen = [int(x) for x in listed.split(",")] if listed else list(range(1, seeds + 1))
        except ValueError:
            raise ValueError(
                f"--points: {token}: seeds are whole numbers, e.g. {name}:3 or {name}:1,2"
            ) from None
        out[name] = sorted(set(out.get(name, []) + chosen))
    return out


def contact_thirds(t: np.ndarray, f: np.ndarray, t0: float) -> tuple[float, float]:
    """Mean of ``f`` over the middle and the last third of [t0, t_end] (the steady-state check)."""
    if not math.isfinite(t0):
        return math.nan, math.nan
    span = t[-1] - t0
    mid = (t >= t0 + span / 3) & (t < t0 + 2 * span / 3)
    last = t >= t0 + 2 * span / 3
    return float(f[mid].mean()), float(f[last].mean())


def collect(case: dict[str, Any], path: Path, point: dict[str, Any]) -> Row:
    """One case's row: what ran, how long it took, and :func:`results_row` of its results.h5."""
    from engine import field_cases

    row: Row = {
        "case": case["id"],
        "preset": case["preset"],
        "seed": point.get("sheet.seed"),
        "status": case["status"],
    }
    if case["status"] != "succeeded":
        row["error"] = case.get("error")
        return row
    started = datetime.fromisoformat(case["started_at"].replace("Z", "+00:00"))
    finished = datetime.fromisoformat(case["finished_at"].replace("Z", "+00:00"))
    fc = field_cases.FIELD_CASES[case["preset"]]
    row.update(
        thickness_m=fc.thickness_m,
        sigma_f_pa=fc.flexural_strength_pa,
        speed_m_s=fc.cone_speed_m_s,
        slope_deg=fc.slope_deg,
        sheet_length_m=fc.sheet_length_m,
        wall_s=(finished - started).total_seconds(),
    )
    row.update(results_row(path))
    return row


FAR_BREAK_M = 10.0
"""Breaks farther than this from the cone's waterline circle count as far failure (m)."""
TRAVEL_WINDOW_M = 5.0
"""The steady-state check's windows: the mean horizontal load over each this much of the cone's travel
after first contact (m); a run's row holds ``fx_travel_<end>_n`` for every whole window."""


def travel_windows(
    t: np.ndarray, f: np.ndarray, axis_x: np.ndarray, t0: float, prefix: str = "fx_travel", unit: str = "n"
) -> dict[str, float]:
    """Mean of ``f`` over each :data:`TRAVEL_WINDOW_M` of the cone's travel ``axis_x`` (m, at the times
    ``t``, s) after ``t0``, keyed ``<prefix>_<end of the window, m>_<unit>``; whole windows only."""
    if not math.isfinite(t0) or t.size == 0:
        return {}
    x0 = float(np.interp(t0, t, axis_x))
    travel = axis_x - x0
    out: dict[str, float] = {}
    k = 1
    while k * TRAVEL_WINDOW_M <= float(travel[-1]) + 1e-9:
        sel = (t >= t0) & (travel >= (k - 1) * TRAVEL_WINDOW_M) & (travel < k * TRAVEL_WINDOW_M)
        if sel.any():
            out[f"{prefix}_{round(k * TRAVEL_WINDOW_M):02d}_{unit}"] = float(f[sel].mean())
        k += 1
    return out


def results_row(path: Path) -> Row:
    """Load statistics, analytic loads, the steady-state thirds and where the bonds broke, of one
    results.h5."""
    from engine.results import Results

    row: Row = {}
    with Results(path) as r:
        info, loads, m = r.info, r.loads(), r.metrics()
        assert loads is not None
        row.update(particles=info.particles, dt_s=info.dt_s, first_contact_s=loads.first_contact_s)
        for name in ("horizontal", "vertical", "ride_up", "rubble_volume"):
            for k, v in getattr(loads, name).items():
                row[f"{name}.{k}"] = v
        for method, sub in loads.analytic.items():
            row[f"{method}_n"] = sub["horizontal_n"]
            row["rubble_height_m"] = sub["rubble_height_m"]
        mid, last = contact_thirds(m.time, m["force_x"], loads.first_contact_s)
        row.update(fx_mid_third_n=mid, fx_last_third_n=last)
        cone = r.cone()
        axis = np.interp(m.time, cone.time_s, cone.position_m[:, 0])
        row.update(travel_windows(m.time, m["force_x"], axis, loads.first_contact_s))
        pile = r.pile()
        if pile:  # the rubble volume along the travel: does the pile stop growing where the load levels?
            pile_t = pile["time_s"]
            pile_axis = np.interp(pile_t, cone.time_s, cone.position_m[:, 0])
            volume = pile["solid_volume"]
            row.update(
                travel_windows(pile_t, volume, pile_axis, loads.first_contact_s, "rubble_travel", "m3")
            )
        row["keel_depth_m"] = -float(np.min(m["z_min"]))  # the deepest centre, below the waterline
        # where the sheet broke: distance of each break from the cone's waterline circle at its time
        bonds = r.bonds()
        gone = bonds.broken_step >= 0
        radius = 0.5 * float(info.spec["cone"]["waterline_diameter_m"])
        if gone.any():
            t, p = bonds.broken_time_s[gone], bonds.break_position_m[gone]
            axis = np.interp(t, cone.time_s, cone.position_m[:, 0])
            rho = np.hypot(p[:, 0] - axis, p[:, 1]) - radius
            row.update(
                breaks=int(gone.sum()),
                break_distance_median_m=float(np.median(rho)),
                far_break_share=float(np.mean(rho > FAR_BREAK_M)),
            )
    return row


# --- reading back --------------------------------------------------------------------------------


TEXT_COLUMNS = frozenset({"case", "preset", "status", "error"})
"""Columns read back as text besides the provenance ones (bench.lib.tables.PROVENANCE_COLUMNS)."""


def read_rows(path: Path) -> list[Row]:
    """A runs CSV of this script (or another bench's): numbers as floats, TEXT_COLUMNS and the
    provenance columns as strings."""
    return read_table(path, TEXT_COLUMNS)


def by_point(rows: list[Row]) -> dict[str, list[Row]]:
    out: dict[str, list[Row]] = {}
    for r in rows:
        if r.get("status") == "succeeded":
            out.setdefault(str(r["preset"]), []).append(r)
    return dict(sorted(out.items()))


def matrix_points(pts: dict[str, list[Row]]) -> dict[str, list[Row]]:
    """The points of the thickness x strength x speed matrix (engine.field_cases.MATRIX): the trends in
    thickness, strength and speed are read on these only, not on the -S30 and -L60/-L100 variants."""
    from engine import field_cases as fc

    return {k: v for k, v in pts.items() if k in fc.MATRIX}


def variant_pairs(pts: dict[str, list[Row]], kind: str) -> list[tuple[str, list[Row], list[Row]]]:
    """(name, its runs, its matrix case's runs) of every variant of ``kind`` ("slope": -S30, "sheet":
    -L60, -L100) whose matrix case has run too."""
    from engine import field_cases as fc

    out = []
    for name, v in pts.items():
        c = fc.VARIANTS.get(name)
        if c is None or c.base not in pts:
            continue
        if (kind == "slope" and c.slope_deg != fc.SLOPE_DEG) or (
            kind == "sheet" and c.sheet_length_m != fc.SHEET_LENGTH_M
        ):
            out.append((name, v, pts[c.base]))
    return out


def strength_speeds(pts: dict[str, list[Row]]) -> list[tuple[float, float]]:
    """The (sigma_f, Pa; speed, m/s) pairs that ran, sorted: the groups a thickness trend is read in."""
    return sorted({(float(v[0]["sigma_f_pa"]), float(v[0]["speed_m_s"])) for v in pts.values()})


def at_strength_speed(pts: dict[str, list[Row]], sf: float, speed: float) -> list[list[Row]]:
    """The points of one strength and speed, thinnest first (each a list of its runs)."""
    sel = [v for v in pts.values() if v[0]["sigma_f_pa"] == sf and v[0]["speed_m_s"] == speed]
    return sorted(sel, key=lambda v: v[0]["thickness_m"])


def steady_ratios(runs: list[Row]) -> list[float]:
    """Each run's mean horizontal load over the last third of the contact against the middle third's."""
    return [r["fx_last_third_n"] / r["fx_mid_third_n"] for r in runs if r.get("fx_mid_third_n")]


def col(rs: list[Row], key: str) -> list[float]:
    return [float(r[key]) for r in rs if r.get(key) is not None]


def window_columns(rs: list[Row], prefix: str = "fx_travel") -> list[str]:
    """The ``<prefix>_<m>_<unit>`` columns (travel_windows) every run of ``rs`` has, in order of travel."""
    keys = [set(k for k in r if k.startswith(prefix + "_") and r[k] is not None) for r in rs]
    return sorted(set.intersection(*keys)) if keys else []


def window_end_m(key: str) -> float:
    """The travel at the end of the window a travel_windows column holds, m."""
    return float(key.split("_")[-2])


# --- the report ----------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--points",
        nargs="+",
        default=DEFAULT_POINTS,
        help="field presets; PRESET:3 or PRESET:1,2 runs those seeds only",
    )
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--data", type=Path, default=Path("runs/loads"), help="the stack's data folder")
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "benchmarks")
    ap.add_argument("--doc", type=Path, default=REPO / "docs" / "loads.md")
    ap.add_argument("--report-only", action="store_true")
    ap.add_argument(
        "--recollect",
        action="store_true",
        help="read the runs of OUT/loads_runs.csv that --data holds again (the results, not the wall times)",
    )
    ap.add_argument("--duration", type=float, help="simulated s of every run (a trial; default the presets')")
    args = ap.parse_args(argv)
    commit, started = git_commit(), datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    runs_csv = args.out / "loads_runs.csv"
    if args.recollect:
        rows = read_rows(runs_csv)
        for r in rows:
            path = args.data / "cases" / str(r["case"]) / "results.h5"
            if r.get("status") == "succeeded" and path.is_file():  # runs of another data folder stay
                r.update(results_row(path))
        keys = sorted({k for r in rows for k in r}, key=lambda k: (k not in ("case", "preset", "seed"), k))
        write_csv(runs_csv, rows, fieldnames=keys, float_format=".6g")
    elif not args.report_only:
        try:
            points = parse_points(args.points, args.seeds)
        except ValueError as e:
            ap.error(str(e))
        rows = run_sweep(args.data.resolve(), points, args.workers, args.duration)
        stamp = {"commit": commit, "run": started, "cpu": cpu_id()}
        old = [r for r in read_rows(runs_csv)] if runs_csv.is_file() else []
        keep = [r for r in old if (r["preset"], r["seed"]) not in {(x["preset"], x["seed"]) for x in rows}]
        args.out.mkdir(parents=True, exist_ok=True)
        allrows = keep + [{**r, **stamp} for r in rows]
        keys = sorted({k for r in allrows for k in r}, key=lambda k: (k not in ("case", "preset", "seed"), k))
        write_csv(runs_csv, allrows, fieldnames=keys, float_format=".6g")
    rows = read_rows(runs_csv)
    plots(rows, args.out)
    args.doc.write_text(report(rows, args, commit, started))
    print(f"bench_loads: {len(rows)} runs -> {runs_csv}, {args.doc}")
    return 0


def hosts_text(pts: dict[str, list[Row]]) -> str:
    """Which CPU each point's runs ran on (the ``cpu`` column; runs before it was kept say "not
    recorded"): the wall times of points that ran on different hosts do not compare."""
    by_cpu: dict[str, list[str]] = {}
    for name, v in pts.items():
        for cpu in sorted({str(r.get("cpu") or "not recorded") for r in v}):
            by_cpu.setdefault(cpu, []).append(name)
    parts = [f"{cpu}: {', '.join(names)}" for cpu, names in sorted(by_cpu.items())]
    return "Hosts of the runs (the wall times compare only on one host): " + "; ".join(parts) + "."


def errorbar_means(ax: Any, x: Any, groups: list[list[float]], scale: float = 1e-6, **style: Any) -> None:
    """Each group's mean at its ``x`` with its 95 % interval as the error bar, drawn times ``scale``
    (N in MN by default)."""
    m = [mean_ci(g) for g in groups]
    yerr = [np.nan_to_num(b) * scale for _, b in m]
    ax.errorbar(x, [a * scale for a, _ in m], yerr=yerr, capsize=3, **style)


def save_plot(fig: Any, ax: Any, path: Path) -> None:
    """Grid and legend, then the figure written to ``path`` and closed."""
    import matplotlib.pyplot as plt

    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plots(rows: list[Row], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    every = by_point(rows)
    pts = matrix_points(every)
    # one panel per strength and speed that ran, on log axes (a power law in h is a straight line)
    panels = strength_speeds(pts) or [(5e5, 0.5)]
    ncol = min(2, len(panels))
    nrow = -(-len(panels) // ncol)
    fig, axes = plt.subplots(
        nrow, ncol, figsize=(5.2 * ncol, 3.6 * nrow + 0.9), sharex=True, sharey=True, squeeze=False
    )
    for ax in axes.flat[len(panels) :]:
        ax.set_visible(False)
    for ax, (sf, speed) in zip(axes.flat, panels, strict=False):
        vals = at_strength_speed(pts, sf, speed)
        h = np.asarray([v[0]["thickness_m"] for v in vals])

        def series(key: str, vals: list[list[Row]] = vals) -> tuple[np.ndarray, np.ndarray]:
            m = [mean_ci(col(v, key)) for v in vals]
            return np.array([a for a, _ in m]) / 1e6, np.array([b for _, b in m]) / 1e6

        for key, label, mk in (
            ("horizontal.peak_n", "simulated peak", "o"),
            ("horizontal.peak_1s_n", "simulated peak of the 1 s mean", "s"),
            ("horizontal.mean_n", "simulated mean", "^"),
        ):
            y, e = series(key)
            if len(h):
                ax.errorbar(h, y, yerr=np.nan_to_num(e), marker=mk, capsize=3, label=label)
        if len(h):
            iso, _ = series("iso19906_n")
            ral, _ = series("ralston_n")
            ax.plot(h, iso, "k--", marker="x", label="ISO 19906 (Croasdale)")
            ax.plot(h, iso / ISO_FIELD_FACTOR, "k:", marker="+", label=f"ISO 19906 / {ISO_FIELD_FACTOR:g}")
            ax.plot(h, ral, "g-.", marker="d", label="Ralston")
        ax.axhspan(
            FIELD_ENVELOPE_N[0] / 1e6,
            FIELD_ENVELOPE_N[1] / 1e6,
            color="0.85",
            zorder=0,
            label="Confederation Bridge, measured peaks",
        )
        ax.set_title(f"sigma_f = {sf / 1e6:g} MPa, {speed:g} m/s", fontsize=10)
        ax.set_xlabel("ice thickness h (m)")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xticks([0.5, 0.75, 1.0], ["0.5", "0.75", "1"])
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xlim(0.42, 1.18)
        ax.grid(alpha=0.3, which="both")
    for row in axes:
        row[0].set_ylabel("horizontal load (MN)")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.1 if nrow > 1 else 0.16, 1, 1))
    fig.savefig(out / "loads_thickness.png", dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 4.2))
    for sf, c in ((5e5, "C0"), (7e5, "C3")):
        groups = sorted(
            (v for v in pts.values() if v[0]["sigma_f_pa"] == sf and v[0]["thickness_m"] == 1.0),
            key=lambda v: v[0]["speed_m_s"],
        )
        if not groups:
            continue
        speeds = [g[0]["speed_m_s"] for g in groups]
        for key, mk, ls in (("horizontal.peak_n", "o", "-"), ("horizontal.mean_n", "^", "--")):
            label = f"{sf / 1e6:g} MPa, {key.split('.')[1][:-2]}"
            errorbar_means(ax, speeds, [col(g, key) for g in groups], marker=mk, ls=ls, color=c, label=label)
    ax.set_xlabel("cone speed (m/s)")
    ax.set_ylabel("horizontal load (MN)")
    ax.set_title("h = 1 m: load against speed")
    save_plot(fig, ax, out / "loads_speed.png")

    long_runs = [(n, v) for n, v in every.items() if len(window_columns(v)) > 3]
    if long_runs:
        from engine import field_cases as fc

        with_pile = {n for n, v in long_runs if len(window_columns(v, "rubble_travel")) > 3}
        rows_of_axes = 2 if with_pile else 1
        fig, axes = plt.subplots(
            rows_of_axes, 1, figsize=(6.4, 4.2 * rows_of_axes), sharex=True, squeeze=False
        )
        ax = axes[0][0]
        for i, (name, v) in enumerate(long_runs):
            keys = window_columns(v)
            x = np.array([window_end_m(k) - TRAVEL_WINDOW_M / 2 for k in keys])
            for r in v:
                ax.plot(x, [r[k] / 1e6 for k in keys], color=f"C{i}", alpha=0.35, lw=1)
            label = f"{name}: ensemble mean, 95 % interval (thin: each run)"
            errorbar_means(ax, x, [col(v, k) for k in keys], color=f"C{i}", marker="o", lw=2, label=label)
            if name in with_pile:
                pax = axes[1][0]
                keys = window_columns(v, "rubble_travel")
                x = np.array([window_end_m(k) - TRAVEL_WINDOW_M / 2 for k in keys])
                for r in v:
                    pax.plot(x, [r[k] for k in keys], color=f"C{i}", alpha=0.35, lw=1)
                volumes = [col(v, k) for k in keys]
                errorbar_means(pax, x, volumes, scale=1.0, color=f"C{i}", marker="o", lw=2, label=name)
        # mark where each shorter sheet's travel ends (the 40 m sheet's and the longer ones' but the longest)
        travels = {fc.TRAVEL_M, *(fc.FIELD_CASES[n].travel_m for n, _ in long_runs)}
        ends = sorted(travels - {max_travel(long_runs)})
        for row in axes:
            for i, end in enumerate(ends):
                style = {"color": "0.4", "ls": ":" if i == 0 else "-."}
                row[0].axvline(end, label=f"end of the {end + fc.INTACT_M:g} m sheet's travel", **style)
        axes[-1][0].set_xlabel(f"cone travel after first contact (m), mean over each {TRAVEL_WINDOW_M:g} m")
        ax.set_ylabel("mean horizontal load (MN)")
        ax.set_title("Steady state? The load along the longer sheets")
        if with_pile:
            pax = axes[1][0]
            pax.set_ylabel("rubble volume, solid (m3)")
            pax.grid(alpha=0.3)
            pax.legend(fontsize=7)
        save_plot(fig, ax, out / "loads_travel.png")


def max_travel(runs: list[tuple[str, list[Row]]]) -> float:
    """The longest travel of the field cases ``runs`` name, m."""
    from engine import field_cases as fc

    return max(fc.FIELD_CASES[n].travel_m for n, _ in runs)


def exponent(pts: dict[str, list[Row]], sf: float, speed: float, key: str) -> tuple[float, float, int]:
    """Least-squares slope of log(load) on log(h) over the run means of one strength and speed, its
    standard error from the runs' scatter (NaN with two thicknesses and no scatter), and the number
    of thicknesses."""
    sel = at_strength_speed(pts, sf, speed)
    if len(sel) < 2:
        return math.nan, math.nan, len(sel)
    x, y, w = [], [], []
    for v in sel:
        vals = np.asarray(col(v, key))
        if vals.size == 0 or vals.mean() <= 0:
            continue
        x.append(math.log(v[0]["thickness_m"]))
        y.append(math.log(vals.mean()))
        w.append(vals.std(ddof=1) / vals.mean() / math.sqrt(vals.size) if vals.size > 1 else math.nan)
    if len(x) < 2:
        return math.nan, math.nan, len(x)
    xa, ya = np.array(x), np.array(y)
    slope = float(np.polyfit(xa, ya, 1)[0])
    # error of the slope from the relative errors of the means (linear propagation)
    sx = ((xa - xa.mean()) ** 2).sum()
    se = float(math.sqrt(sum(((xi - xa.mean()) / sx) ** 2 * wi**2 for xi, wi in zip(xa, w, strict=True))))
    return slope, se, len(sel)


EXPONENT_DECISIVE = 0.375
"""An exponent's 95 % half-width above which agreement with ISO's says nothing: half the span ISO's
own exponent can take (1.25 for a narrow cone to 2 for a wide one)."""


def exponent_interval(pts: dict[str, list[Row]], sf: float, speed: float, se: float) -> float:
    """Half-width of the 95 % interval of an exponent with standard error ``se``: Student's t with the
    degrees of freedom of the smallest ensemble among the points fitted (NaN where a point has one run)."""
    from scipy import stats

    runs = min(len(v) for v in at_strength_speed(pts, sf, speed))
    return float(stats.t.ppf(0.975, runs - 1)) * se if runs > 1 and math.isfinite(se) else math.nan


def report(rows: list[Row], args: argparse.Namespace, commit: str, started: str) -> str:
    from engine import field_cases as fc

    pts = by_point(rows)
    commits = sorted({str(r.get("commit")) for r in rows if r.get("commit")})
    lines = report_head(
        "Ice loads on the cone",
        f"make bench-loads (.venv/bin/python bench/bench_loads.py --seeds {int(args.seeds)} --workers "
        f"{int(args.workers)} --points {' '.join(sorted(pts))})",
        f"{', '.join(commits)} (the runs), {commit} (this report)" if commits else commit,
        started,
    )
    lines += METHOD.splitlines() + [""]
    lines += calibration_section()
    lines += [
        "## The field cases",
        "",
        f"`rubble presets` lists 18 field cases (engine.field_cases): level ice of thickness "
        f"{', '.join(f'{h:g}' for h in fc.THICKNESSES_M)} m (one layer, d = h), flexural strength 0.5 and "
        f"0.7 MPa (sigma_max = sigma_f / {fc.SIGMA_F_PER_SIGMA_MAX}, tau_max = sigma_max), cone speed "
        f"{', '.join(f'{v:g}' for v in fc.SPEEDS_M_S)} m/s, on the Confederation Bridge cone (52 deg to "
        f"4 m above the waterline, 78 deg above, 14 m across at the waterline). Named "
        f"`CB<h in cm>-F<sigma_f in 0.1 MPa>-V<speed in 0.1 m/s>`: `CB100-F05-V05` is 1 m of 0.5 MPa ice at "
        f"0.5 m/s. The sheet is {fc.SHEET_LENGTH_M:g} m x {fc.SHEET_WIDTH_M:g} m (2.9 cone diameters "
        f"across), bounded by walls on three sides as the reference's; the cone travels {fc.TRAVEL_M:g} m "
        f"into it after {fc.APPROACH_S:g} s of approach, which leaves 25 m of intact ice to the far wall "
        f"(2.6 flexural lengths of 1 m ice, 4.3 of 0.5 m). A shortened sheet: the reference's are 50 to "
        f"100 m long. E = 1 GPa and the rest of Table 1; auto dt with the midstep break test.",
        "",
        "Variants of each 1 m case change one thing: `-S30` puts the ice on a single 30 deg cone (14 m "
        "across at the waterline, the reference's other slope); `-L60` and `-L100` on a 60 and a 100 m "
        f"sheet, so that the cone travels {fc.VARIANTS['CB100-F05-V10-L60'].travel_m:g} and "
        f"{fc.VARIANTS['CB100-F05-V10-L100'].travel_m:g} m with the same {fc.INTACT_M:g} m left to the "
        "far wall (the steady-state check).",
        "",
        "## Results",
        "",
        f"Ensembles of {int(args.seeds)} runs per point (sheets perturbed by up to {JITTER_M:g} m, "
        f"seeds 1-{int(args.seeds)}), submitted as one sweep (`POST /sweeps`, grid over `preset` and "
        f"`sheet.seed`) to a stack of {int(args.workers)} workers; run folders in `{args.data}`, one "
        f"row per run in [benchmarks/loads_runs.csv](benchmarks/loads_runs.csv). Loads are the ice's on "
        f"the cone, horizontal along the travel, in MN, from first contact to the end; each cell is the "
        f"ensemble's mean +- the half-width of its 95 % interval (t distribution).",
        "",
        "| point | runs | mean F_x | peak F_x | peak of 1 s mean | std F_x | f_dom (Hz) | mean F_z "
        "| ride-up peak (m) | rubble volume, mean (m3) | ISO 19906 | ISO / 1.6 | Ralston "
        "| peak / (ISO / 1.6) | last / middle third | wall per run (min, two at a time beside other jobs; "
        "hosts below) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]

    def cell(v: list[Row], key: str, scale: float = 1e-6, f: str = ".2f") -> str:
        m, e = mean_ci(col(v, key))
        if not math.isfinite(m):
            return "-"
        return f"{m * scale:{f}}" + (f" +- {e * scale:{f}}" if math.isfinite(e) else "")

    for name, v in pts.items():
        peak = mean_ci(col(v, "horizontal.peak_n"))[0]
        iso = mean_ci(col(v, "iso19906_n"))[0]
        steady = steady_ratios(v)
        lines.append(
            f"| {name} | {len(v)} | {cell(v, 'horizontal.mean_n')} | {cell(v, 'horizontal.peak_n')} | "
            f"{cell(v, 'horizontal.peak_1s_n')} | {cell(v, 'horizontal.std_n')} | "
            f"{cell(v, 'horizontal.dominant_frequency_hz', 1.0)} | {cell(v, 'vertical.mean_n')} | "
            f"{cell(v, 'ride_up.peak_m', 1.0)} | {cell(v, 'rubble_volume.mean_m3', 1.0, '.1f')} | "
            f"{cell(v, 'iso19906_n')} | {iso / ISO_FIELD_FACTOR / 1e6:.2f} | "
            f"{cell(v, 'ralston_n')} | "
            f"{peak / (iso / ISO_FIELD_FACTOR):.2f} | {mean_ci(steady)[0]:.2f} | "
            f"{mean_ci(col(v, 'wall_s'))[0] / 60:.1f} |"
        )
    not_run = [n for n in fc.MATRIX if n not in pts]
    failed = [r for r in rows if r.get("status") == "failed"]
    if failed:
        lines += [
            "",
            "Runs that did not finish (not in the table; a point with fewer runs says so in 'runs'):",
            "",
        ]
        lines += [f"- {r['preset']}, seed {int(r['seed'])}: {r.get('error')}" for r in failed]
    lines += [
        "",
        "Signs as results.h5 stores the loads: both positive when the ice resists the cone's travel and "
        "presses down on its face. The ISO and Ralston columns use each run's own mean pile height as "
        "ISO's rubble height h_r.",
        "",
        hosts_text(pts),
        "",
        "![Horizontal load against thickness](benchmarks/loads_thickness.png)",
        "",
        "![Horizontal load against speed](benchmarks/loads_speed.png)",
        "",
    ]
    lines += scaling_section(matrix_points(pts))
    lines += agreement_section(matrix_points(pts))
    lines += strength_speed_section(pts)
    lines += slope_section(pts)
    lines += steady_section(pts)
    lines += [
        "## Not run yet",
        "",
        f"{len(not_run)} of the 18 field cases have no ensemble here: {', '.join(not_run) or 'none'}. "
        + cost_text(matrix_points(pts)),
        "",
    ]
    lines += convergence_section()
    return "\n".join(lines)


def cost_text(pts: dict[str, list[Row]]) -> str:
    """What the missing cases cost: the work per simulated second (particles / dt) of the runs of each
    thickness against 1 m at the same strength and speed (wall times are not compared: the runs shared
    the machine under different loads), else the cost model's (one layer of d = h has 1/h^2 the
    particles and 1/h the step)."""
    work: dict[tuple[float, float, float], float] = {}
    for v in pts.values():
        r = v[0]
        if r.get("particles") and r.get("dt_s"):
            key = (float(r["thickness_m"]), float(r["sigma_f_pa"]), float(r["speed_m_s"]))
            work[key] = float(r["particles"]) / float(r["dt_s"])
    measured = {
        f"{h:g} m {w / work[(1.0, sf, v)]:.1f} times 1 m": None
        for (h, sf, v), w in sorted(work.items())
        if h != 1.0 and (1.0, sf, v) in work
    }
    sizes = (
        "the runs' work per simulated second (particles / time step): " + ", ".join(measured)
        if measured
        else "the cost model (particles x steps): 0.75 m about 2.4 times 1 m, 0.5 m about 8 times"
    )
    return (
        f"Their cost, from {sizes}; 0.1 m/s runs 150 s of ice instead of 30 s, 5 times a 0.5 m/s run, "
        "so the 0.5 m cases at 0.1 m/s are some 40 times CB100-F05-V05's run (the wall column above "
        "gives each point's time on this 2-core machine, two runs at a time)."
    )


def convergence_section() -> list[str]:
    """Issue 28 item 4, from bench_load_convergence's CSV where it has run."""
    path = REPO / "docs" / "benchmarks" / "loads_convergence.csv"
    out = ["## Particle size", ""]
    if not path.is_file():
        return out + ["Not run yet (`bench/bench_load_convergence.py`).", ""]
    rows = read_rows(path)
    out.append(
        "CB100-F05-V05 with one and more layers at h = 1 m and the same sigma_f, from first contact to "
        f"t = {rows[0].get('duration_s') or rows[0]['window_end_s']:g} s; "
        "[benchmarks/loads_convergence.md](benchmarks/loads_convergence.md):"
    )
    out.append("")
    out += layer_summary(rows)
    out += ["", *trend(rows)]
    if max(int(r["layers"]) for r in rows) < 3:
        out += ["Three layers (d = 0.38 m, about 50 times the one-layer run's cost) have not run.", ""]
    return out


def scaling_section(pts: dict[str, list[Row]]) -> list[str]:
    out = ["## Load against thickness: the exponent", ""]
    any_fit = False
    verdicts = []
    for sf, speed in strength_speeds(pts):
        fits = {}
        for key, label in (
            ("horizontal.peak_n", "simulated peak"),
            ("horizontal.mean_n", "simulated mean"),
            ("iso19906_n", "ISO 19906"),
            ("ralston_n", "Ralston"),
        ):
            b, se, n = exponent(pts, sf, speed, key)
            if n < 2:
                continue
            any_fit = True
            half = exponent_interval(pts, sf, speed, se)
            fits[label] = (b, half)
            err = f" +- {half:.2f}" if math.isfinite(half) else ""
            out.append(
                f"- sigma_f = {sf / 1e6:g} MPa, {speed:g} m/s, {label}: F ~ h^{b:.2f}{err} ({n} thicknesses)"
            )
        if "ISO 19906" in fits:
            iso = fits["ISO 19906"][0]
            for label in ("simulated peak", "simulated mean"):
                b, half = fits.get(label, (math.nan, math.nan))
                if not math.isfinite(half):
                    continue
                if abs(b - iso) > half:
                    word = "differs from"
                elif half > EXPONENT_DECISIVE:
                    word = "is inconclusive against"
                else:
                    word = "agrees with"
                verdicts.append(
                    f"at {sf / 1e6:g} MPa and {speed:g} m/s the {label}'s exponent {word} ISO's ({b:.2f} +- "
                    f"{half:.2f} against {iso:.2f})"
                )
    if not any_fit:
        out.append("No two thicknesses at one strength and speed have run yet.")
    if verdicts:
        out += [
            "",
            "Within the 95 % intervals (inconclusive where the interval is wider than +-"
            f"{EXPONENT_DECISIVE:g}, half the span of ISO's own exponent): " + "; ".join(verdicts) + ".",
        ]
    out += [
        "",
        "The exponent of a power law through the ensemble means at one strength and speed (with the 95 % "
        "interval from the runs' scatter, Student's t with the smallest ensemble's degrees of freedom; "
        "none where each thickness has one run). ISO 19906's breaking "
        "term goes as sigma_f h^(5/4) l_c with l_c = D + pi^2/4 L_c and L_c ~ h^(3/4), so its exponent "
        "lies between 1.25 (a narrow cone) and 2 (a wide one); the ride-up and rubble terms add "
        "h_r-dependent parts.",
        "",
    ]
    return out


def agreement_section(pts: dict[str, list[Row]]) -> list[str]:
    ratios = []
    for v in pts.values():
        peak = mean_ci(col(v, "horizontal.peak_n"))[0]
        iso = mean_ci(col(v, "iso19906_n"))[0]
        ratios.append((v[0]["preset"], peak / iso, mean_ci(col(v, "horizontal.mean_n"))[0] / iso, peak))
    out = ["## Where the model agrees with practice, and where not", ""]
    if not ratios:
        return out + ["No runs yet.", ""]
    lo, hi = min(r[1] for r in ratios), max(r[1] for r in ratios)
    breaks = [
        (n, mean_ci(col(v, "break_distance_median_m"))[0], mean_ci(col(v, "far_break_share"))[0])
        for n, v in pts.items()
    ]
    mlo, mhi = min(r[2] for r in ratios), max(r[2] for r in ratios)
    in_env = [r[0] for r in ratios if FIELD_ENVELOPE_N[0] <= r[3] <= FIELD_ENVELOPE_N[1]]
    out += [
        f"- The simulated peak horizontal load is {lo:.2f} to {hi:.2f} times ISO 19906's for the same "
        f"geometry and ice (the field found ISO about {ISO_FIELD_FACTOR:g} times the measured, i.e. a "
        f"measured/ISO ratio of about {1 / ISO_FIELD_FACTOR:.2f}); the mean is {mlo:.2f} to {mhi:.2f} "
        f"times ISO's.",
        f"- Peaks inside the measured envelope ({FIELD_ENVELOPE_N[0] / 1e6:g}-{FIELD_ENVELOPE_N[1] / 1e6:g} "
        f"MN): {', '.join(in_env) or 'none'}.",
        "- Where the sheet broke (median distance of the breaks from the cone's waterline circle; share of "
        f"breaks more than {FAR_BREAK_M:g} m from it): "
        + "; ".join(f"{n} {d:.1f} m, {100 * f:.0f} %" for n, d, f in breaks if math.isfinite(d))
        + ".",
    ]
    steady = [x for v in pts.values() for x in steady_ratios(v)]
    far = [f for v in pts.values() for f in col(v, "far_break_share")]
    keel = [k for v in pts.values() for k in col(v, "keel_depth_m")]
    if keel:
        depth = fc_cone_depth()
        where = (
            "the cone and the pile push broken ice down past the cone's bottom, under the sheet"
            if max(keel) > depth
            else "none went below the cone's bottom"
        )
        out.append(
            f"- Keel: the deepest particle centre of a run lay {min(keel):.1f} to {max(keel):.1f} m below "
            f"the waterline ({len(keel)} runs that record it), under a cone {depth:g} m deep: {where}. "
            "The box's floor follows such ice down (it shrink-wraps); a floor fixed 2 d + 1 m under the "
            "cone lost a particle and stopped the run as if unstable."
        )
    if steady:
        lo_s, hi_s, med = min(steady), max(steady), float(np.median(steady))
        verdict = (
            "steady within +-25 %"
            if lo_s >= 0.8 and hi_s <= 1.25
            else "still set by a few large events, not steady, so the means and peaks here are those of "
            "this travel, not of a steady state (the longer sheets: the steady-state section)"
        )
        out.append(
            f"- Steady state: the mean horizontal load over the last third of the contact is {lo_s:.2f} "
            f"to {hi_s:.2f} times the middle third's across the {len(steady)} runs (median {med:.2f}): "
            f"after {fc_travel():g} m of travel the load is {verdict}."
        )
    if far:
        out.append(
            f"- Far failure: {100 * min(far):.0f} to {100 * max(far):.0f} % of a run's breaks lie more "
            f"than {FAR_BREAK_M:g} m from the cone's waterline circle: the bounded 40 m sheet also fails "
            "away from the cone (towards its walls), which a sheet of field extent would not."
        )
    out += DISCUSSION.splitlines() + [""]
    return out


def slope_section(pts: dict[str, list[Row]]) -> list[str]:
    """The 30 deg cone against the 52 deg one at the same ice and speed: the simulated ratios with their
    intervals beside ISO 19906's and Ralston's."""
    out = ["## Slope: a 30 deg cone against the 52 deg one", ""]
    pairs = variant_pairs(pts, "slope")
    if not pairs:
        return out + ["Not run yet (the `-S30` presets).", ""]
    out += [
        "The same ice and speed on a single 30 deg cone and on the Confederation Bridge's 52/78 deg cone "
        "(both 14 m across at the waterline): the ratio of the ensemble means, 30 deg / 52 deg, with the "
        "95 % interval of the ratio (the two means' relative half-widths added in quadrature).",
        "",
        "| 30 deg point | runs (30 / 52 deg) | peak F_x | peak of 1 s mean | mean F_x | mean F_z "
        "| ride-up peak | ISO 19906 | Ralston |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    verdicts = []
    for name, v, base in pairs:

        def ratio(key: str, v: list[Row] = v, base: list[Row] = base) -> tuple[float, float]:
            return ratio_ci(col(v, key), col(base, key))

        def text(r: tuple[float, float]) -> str:
            return f"{r[0]:.2f}" + (f" +- {r[1]:.2f}" if math.isfinite(r[1]) else "")

        iso, ral = ratio("iso19906_n"), ratio("ralston_n")
        cells = [
            ratio(k)
            for k in (
                "horizontal.peak_n",
                "horizontal.peak_1s_n",
                "horizontal.mean_n",
                "vertical.mean_n",
                "ride_up.peak_m",
            )
        ]
        out.append(
            f"| {name} | {len(v)} / {len(base)} | " + " | ".join(text(c) for c in cells) + f" | "
            f"{iso[0]:.2f} | {ral[0]:.2f} |"
        )
        for label, (r, half) in (("peak", cells[0]), ("mean", cells[2])):
            verdicts.append(f"{name}'s {label}: " + slope_verdict(r, half, iso[0]))
    out += [
        "",
        "Against ISO 19906's ratio for the same geometry (its breaking term falls with the slope through "
        "tan alpha, its ride-up term with the face's length): " + "; ".join(verdicts) + ".",
        "",
    ]
    return out


def slope_verdict(r: float, half: float, iso: float, effect: str = "slope") -> str:
    """What a simulated ratio (30/52 deg, or another ``effect``'s) with its 95 % half-width says against
    ISO's ratio and against no effect at all (ratio 1)."""
    if not math.isfinite(half):
        return f"x {r:.2f}, from a single run on one side: no interval"
    has_iso, has_one = abs(r - iso) <= half, abs(r - 1.0) <= half
    interval = f"x {r:.2f} +- {half:.2f} against ISO's x {iso:.2f}"
    if has_iso and has_one:
        return f"{interval}: inconclusive (the interval holds both ISO's ratio and 1)"
    if has_iso:
        return f"{interval}: agrees with ISO, and the {effect}'s effect is resolved"
    if has_one:
        return f"{interval}: no {effect} effect resolved, where ISO predicts one"
    return f"{interval}: differs from ISO (a {effect} effect, of another size)"


def speed_verdict(r: float, half: float) -> str:
    """What a simulated ratio of two speeds with its 95 % half-width says (ISO 19906 and Ralston are
    quasi-static: no speed effect)."""
    if not math.isfinite(half):
        return f"x {r:.2f}, from a single run on one side: no interval"
    interval = f"x {r:.2f} +- {half:.2f}"
    if abs(r - 1.0) <= half:
        wide = "" if half <= 0.3 else " (nor ruled out: the interval is wider than +-0.3)"
        return f"{interval}: no speed effect resolved{wide}"
    way = "rises" if r > 1 else "falls"
    return f"{interval}: the load {way} with the speed, which the quasi-static methods lack"


RATIO_KEYS = ("horizontal.peak_n", "horizontal.peak_1s_n", "horizontal.mean_n")
"""The loads the strength and speed section compares: peak, peak of the 1 s mean, mean."""


def effect_pairs(pts: dict[str, list[Row]], effect: str) -> list[tuple[str, str, list[Row], list[Row]]]:
    """(point, the point it is compared with, their runs) of the matrix: ``"strength"`` 0.7 against
    0.5 MPa at the same thickness and speed, ``"speed"`` each speed against 0.5 m/s for the same ice."""
    from engine import field_cases as fc

    weak = min(fc.FLEXURAL_STRENGTHS_PA)
    out = []
    for name, v in matrix_points(pts).items():
        c = fc.MATRIX[name]
        if effect == "strength" and c.flexural_strength_pa != weak:
            other = fc.FieldCase(c.thickness_m, weak, c.cone_speed_m_s).name
        elif effect == "speed" and c.cone_speed_m_s != 0.5:
            other = fc.FieldCase(c.thickness_m, c.flexural_strength_pa, 0.5).name
        else:
            continue
        if other in pts:
            out.append((name, other, v, pts[other]))
    return out


def pooled_text(ratios: list[float]) -> str:
    """The geometric mean of ``ratios`` with its 95 % interval from their scatter (Student's t)."""
    m, h = mean_ci([math.log(r) for r in ratios])
    return f"x {math.exp(m):.2f} (95 % interval {math.exp(m - h):.2f} to {math.exp(m + h):.2f})"


def strength_speed_section(pts: dict[str, list[Row]]) -> list[str]:
    """The stronger ice against the weaker, and each speed against 0.5 m/s, at the same thickness: the
    simulated ratios with their intervals beside ISO 19906's, pair by pair and pooled."""
    out = ["## Strength and speed", ""]
    groups = {"strength": effect_pairs(pts, "strength"), "speed": effect_pairs(pts, "speed")}
    if not any(groups.values()):
        return out + ["Not run yet (no point has run beside its 0.5 MPa or 0.5 m/s neighbour).", ""]
    out += [
        "The ratio of the ensemble means of two matrix points that differ in one thing, with its 95 % "
        "interval (the two means' relative half-widths added in quadrature): 0.7 against 0.5 MPa at the "
        "same thickness and speed, and each speed against 0.5 m/s for the same ice. ISO 19906's ratio "
        "comes from the runs' own analytic loads (its rubble term takes each run's pile height); "
        "ISO 19906 and Ralston have no speed in them.",
        "",
        "| point | against | runs | peak F_x | peak of 1 s mean | mean F_x | ISO 19906 |",
        "|---|---|---|---|---|---|---|",
    ]
    notes: list[str] = []
    pools: dict[str, list[tuple[float, float, float]]] = {}
    for effect, pairs in groups.items():
        for name, other, v, base in pairs:
            cells = [ratio_ci(col(v, k), col(base, k)) for k in RATIO_KEYS]
            iso = ratio_ci(col(v, "iso19906_n"), col(base, "iso19906_n"))[0]
            text = [
                "-" if not math.isfinite(r) else f"{r:.2f}" + (f" +- {h:.2f}" if math.isfinite(h) else "")
                for r, h in cells
            ]
            out.append(
                f"| {name} | {other} | {len(v)} / {len(base)} | " + " | ".join(text) + f" | {iso:.2f} |"
            )
            words = [
                f"{label} "
                + (slope_verdict(r, h, iso, effect) if effect == "strength" else speed_verdict(r, h))
                for label, (r, h) in (("peak", cells[0]), ("mean", cells[2]))
            ]
            notes.append(f"- {name} against {other}: " + "; ".join(words) + ".")
            pool = (
                "0.7 against 0.5 MPa"
                if effect == "strength"
                else f"{float(v[0]['speed_m_s']):g} against 0.5 m/s"
            )
            pools.setdefault(pool, []).append((cells[0][0], cells[2][0], iso))
    for pool, ratios in pools.items():
        if len(ratios) > 1:
            peaks, means, isos = zip(*ratios, strict=True)
            iso_text = f"; ISO 19906 x {math.exp(float(np.mean(np.log(isos)))):.2f}" if "MPa" in pool else ""
            notes.append(
                f"- Pooled, {pool} over {len(ratios)} pairs (the geometric mean of the pairs' ratios, its "
                f"interval from their scatter, as if one ratio held for every pair): peak "
                f"{pooled_text(list(peaks))}, mean {pooled_text(list(means))}{iso_text}."
            )
    return out + [""] + notes + [""]


STEADY_TREND = 0.1
"""A steady load: the ensemble's change of the windowed mean over 10 m of travel, as a fraction of its
mean, is resolved within this (its 95 % interval lies inside +-STEADY_TREND)."""


def steady_verdict(trend: float, half: float) -> str:
    """What a trend (fraction of the mean per 10 m of travel) with its 95 % half-width says."""
    limit = f"+-{100 * STEADY_TREND:.0f} % per 10 m"
    if not math.isfinite(half):
        return "one run: no interval"
    if abs(trend) + half <= STEADY_TREND:
        return f"steady: no trend beyond {limit} is left within the 95 % interval"
    if abs(trend) > half:
        return f"still {'rising' if trend > 0 else 'falling'}, not steady"
    return f"no trend resolved, but the interval is too wide to call the load steady within {limit}"


def run_trends(runs: list[Row], keys: list[str]) -> list[float]:
    """Each run's least-squares slope of its windowed means ``keys`` per 10 m of travel, as a fraction of
    its mean over them."""
    x = np.array([window_end_m(k) for k in keys])
    out = []
    for r in runs:
        y = np.array([float(r[k]) for k in keys])
        out.append(float(np.polyfit(x, y, 1)[0]) * 10.0 / float(y.mean()))
    return out


def trend_text(runs: list[Row], keys: list[str]) -> str:
    """'+19 +- 12 % per 10 m from 5 to 35 m (6 windows): verdict' for the windows ``keys``."""
    tm, th = mean_ci(run_trends(runs, keys))
    t_half = f" +- {100 * th:.0f}" if math.isfinite(th) else ""
    span = f"{window_end_m(keys[0]) - TRAVEL_WINDOW_M:g} to {window_end_m(keys[-1]):g} m"
    return (
        f"{round(100 * tm):+d}{t_half} % per 10 m from {span} ({len(keys)} windows): {steady_verdict(tm, th)}"
    )


def second_half(keys: list[str]) -> list[str]:
    """The windows ``keys`` that start in the second half of the travel they cover."""
    return [k for k in keys if window_end_m(k) - TRAVEL_WINDOW_M >= window_end_m(keys[-1]) / 2 - 1e-9]


def window_mean(r: Row, keys: list[str]) -> float:
    return float(np.mean([float(r[k]) for k in keys]))


def sheet_groups(pts: dict[str, list[Row]]) -> list[tuple[str, list[tuple[str, list[Row]]]]]:
    """(matrix case, [(its longer-sheet variants, their runs), shortest first]) for each matrix case
    that has run beside at least one variant with more than three travel windows."""
    from engine import field_cases as fc

    groups: dict[str, list[tuple[str, list[Row]]]] = {}
    for name, v, _ in variant_pairs(pts, "sheet"):
        if len(window_columns(v)) > 3:
            groups.setdefault(fc.FIELD_CASES[name].base, []).append((name, v))
    return [
        (base, sorted(vs, key=lambda nv: fc.FIELD_CASES[nv[0]].sheet_length_m))
        for base, vs in sorted(groups.items())
    ]


def steady_section(pts: dict[str, list[Row]]) -> list[str]:
    """The steady-state check on the longer sheets: the mean horizontal load per 5 m of travel, its
    trend over the whole travel and over its second half, and each sheet's first part of the travel
    against the shorter sheets' runs (the far wall's distance)."""
    from engine import field_cases as fc

    out = ["## Steady state: the load along a longer sheet", ""]
    groups = sheet_groups(pts)
    if not groups:
        return out + ["Not run yet (the `-L60` and `-L100` presets).", ""]
    out += [
        f"The mean horizontal load over each {TRAVEL_WINDOW_M:g} m of the cone's travel after first "
        f"contact (MN; ensemble mean +- the 95 % half-width) on the longer sheets, beside the "
        f"{fc.SHEET_LENGTH_M:g} m sheet's mean over its whole contact ({fc.TRAVEL_M:g} m). A load is "
        f"called steady where the ensemble's trend, each run's least-squares slope over the windows per "
        f"10 m of travel relative to its mean, lies within +-{100 * STEADY_TREND:.0f} % per 10 m with "
        f"its 95 % interval (Student's t over the runs). The first window holds the build-up from first "
        f"contact and is left out of the trends.",
        "",
    ]
    for base, variants in groups:

        def cell(v: list[Row], key: str) -> str:
            m, e = mean_ci(col(v, key))
            return f"{m / 1e6:.2f}" + (f" +- {e / 1e6:.2f}" if math.isfinite(e) else "")

        columns = [set(window_columns(v)) for _, v in variants]
        longest = max((window_columns(v) for _, v in variants), key=len)
        heads = [f"{base} ({fc.SHEET_LENGTH_M:g} m, {len(pts[base])} runs)"] + [
            f"{n} ({fc.FIELD_CASES[n].sheet_length_m:g} m, {len(v)} runs)" for n, v in variants
        ]
        out += ["| travel | " + " | ".join(heads) + " |", "|---|" + "---|" * len(heads)]
        for i, k in enumerate(longest):
            first = f"{cell(pts[base], 'horizontal.mean_n')} (0-{fc.TRAVEL_M:g} m)" if i == 0 else ""
            cells = [first] + [
                cell(v, k) if k in has else "" for (_, v), has in zip(variants, columns, strict=True)
            ]
            span = f"{window_end_m(k) - TRAVEL_WINDOW_M:g}-{window_end_m(k):g} m"
            out.append(f"| {span} | " + " | ".join(cells) + " |")
        out.append("")
        shorter: list[tuple[str, list[Row], float]] = [(base, pts[base], fc.TRAVEL_M)]
        for name, v in variants:
            keys = window_columns(v)
            half = second_half(keys)
            ratios = steady_ratios(v)
            out += [
                f"- {name}, after the first window: {trend_text(v, keys[1:])}.",
                f"- {name}, over the second half of its {fc.FIELD_CASES[name].travel_m:g} m of travel: "
                f"{trend_text(v, half)}. The last third of the contact against the middle third: "
                f"{', '.join(f'{x:.2f}' for x in ratios)}.",
            ]
            level = [window_mean(r, half) for r in v]
            lm, lh = mean_ci(level)
            lr, lrh = ratio_ci(level, col(pts[base], "horizontal.mean_n"))
            pm = f" +- {lh / 1e6:.2f}" if math.isfinite(lh) else ""
            rm = f" +- {lrh:.2f}" if math.isfinite(lrh) else ""
            out.append(
                f"- {name}, the mean over the second half of its travel: {lm / 1e6:.2f}{pm} MN, "
                f"{lr:.2f}{rm} times {base}'s mean over its {fc.TRAVEL_M:g} m."
            )
            pile = window_columns(v, "rubble_travel")
            if len(pile) > 3:
                v_first, v_last = (mean_ci(col(v, k))[0] for k in (pile[0], pile[-1]))
                out.append(
                    f"- {name}, the rubble volume (solid, mean over each {TRAVEL_WINDOW_M:g} m): "
                    f"{v_first:.0f} m3 over the first window, {v_last:.0f} m3 over the last; over the second "
                    f"half of the travel {trend_text(v, second_half(pile))}."
                )
            for other, ov, travel in shorter:
                early = [k for k in keys if window_end_m(k) <= travel + 1e-9]
                mine = [window_mean(r, early) for r in v]
                if other == base:
                    theirs = col(ov, "horizontal.mean_n")
                else:
                    theirs = [window_mean(r, early) for r in ov]
                wall, wall_half = ratio_ci(mine, theirs)
                farther = fc.FIELD_CASES[name].sheet_length_m - (
                    fc.SHEET_LENGTH_M if other == base else fc.FIELD_CASES[other].sheet_length_m
                )
                wall_text = f"{wall:.2f}" + (f" +- {wall_half:.2f}" if math.isfinite(wall_half) else "")
                verdict = (
                    "no interval"
                    if not math.isfinite(wall_half)
                    else f"a far wall {farther:g} m farther away makes no resolved difference"
                    if abs(wall - 1.0) <= wall_half
                    else "the far wall's distance changes the load"
                )
                out.append(
                    f"- Its mean over the first {travel:g} m is {wall_text} times {other}'s (the same "
                    f"travel): {verdict}."
                )
            shorter.append((name, v, fc.FIELD_CASES[name].travel_m))
        out.append("")
    out += ["![Mean horizontal load per 5 m of travel](benchmarks/loads_travel.png)", ""]
    return out


def fc_travel() -> float:
    from engine import field_cases

    return field_cases.TRAVEL_M


def fc_cone_depth() -> float:
    from engine import presets

    return float(presets.preset("CB100-F05-V05").cone.depth_below_m)


def calibration_section() -> list[str]:
    path = REPO / "docs" / "benchmarks" / "calibration.csv"
    out = ["## Calibration: the flexural strength of the bonded lattice", ""]
    out += CALIBRATION_METHOD.splitlines()
    if not path.is_file():
        return out + ["", "(docs/benchmarks/calibration.csv is missing: run `make bench-calibration`.)", ""]
    rows = read_rows(path)
    out += [
        "",
        "Measured ([benchmarks/calibration.md](benchmarks/calibration.md), `make bench-calibration`):",
        "",
        "| sheet | layers | h (m) | sigma_max (kPa) | sigma_f (kPa) | sigma_f / sigma_max | E_eff (GPa) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        what = {
            "reference": "reference (h = 1 m)",
            "field ratio": "field, at 90 kPa",
            "field case": "field case",
        }
        out.append(
            f"| {what.get(str(r['part']), r['part'])} | {int(r['layers'])} | {r['thickness_m']:g} | "
            f"{r['sigma_max_pa'] / 1e3:.1f} | {r['sigma_f_pa'] / 1e3:.1f} | {r['ratio']:.3f} | "
            f"{r['e_eff_pa'] / 1e9:.3f} |"
        )
    return out + [""]


METHOD = """\
What rubble reports of the ice's load on the cone, how it compares with the design methods, and what
the field cases (the `CB-...` presets) give against the Confederation Bridge's measured loads. Made by
`bench/bench_loads.py`; the numbers below are from the runs it lists.

## Load statistics

The cone is a LIGGGHTS `mesh/surface/stress` mesh; the force the ice puts on it is recorded every
`force_interval_s` (`/metrics/force_x`, `force_y`, `force_z` in results.h5). `engine.loads.series_statistics`
reduces each of four series, from the first contact to the end of the run, to its mean, its peak (the
largest magnitude, signed), the peak of its 1 s moving mean (design practice reads a peak over about a
second rather than one sample of a series taken every few milliseconds), its standard deviation and its
dominant frequency (the largest periodogram peak, mean removed):

- the horizontal load (along the travel) and the vertical load, N;
- the ride-up height on the cone's face (`/pile/ride_up`, per frame), m;
- the rubble volume: the solid volume of ice displaced from the level sheet near the cone
  (`/pile/solid_volume`, per frame), m3.

They are in results.h5 (`/loads/horizontal`, `vertical`, `ride_up`, `rubble_volume`, attributes
`mean_n`, `peak_n`, `peak_1s_n`, `std_n`, `dominant_frequency_hz`, the suffix being the series' unit),
in `GET /cases/{id}/analysis`, and in the viewer's loads table.

## Analytic loads: ISO 19906 (Croasdale) and Ralston

With `analysis.flexural_strength_pa` in the spec (every field case has it), the engine computes both
methods' horizontal load for the case's own geometry (waterline diameter, slope, the top diameter of
the mesh) and ice (thickness, E, nu, densities, both frictions), after the formulas gathered in the
project's reference facts (ISO 19906 A.8.2.4.4.3 and IEC 61400-3 as OpenFAST IceFloe implements them):

- ISO 19906: breaking H_B, push-through H_P, rubble ride-up H_R, lifting H_L and turning H_T,
  F_H = (H_B + H_P + H_R + H_L + H_T) / (1 - H_B / (sigma_f l_c h)), l_c = D + pi^2/4 L_c. The rubble
  height h_r is `analysis.rubble_height_m`, or else the run's mean pile height; porosity 0.3, rubble
  angle 30 deg, friction angle 45 deg, no cohesion.
- Ralston: the plastic-limit breaking term plus the ride-up of a sheet of thickness h up to the top
  diameter (K and E_k the complete elliptic integrals of modulus sin alpha).

Both are in `/loads/analytic/iso19906` and `/loads/analytic/ralston`, with their terms.
"""

CALIBRATION_METHOD = """\
`rubble calibrate` (`engine.calibration`) simulates a three-point bending test of a bonded strip of
the sheet's layers and diameter: no gravity, no water, the case's contacts, 5 % of critical damping of
the first mode, the load line moving down at 2.5e-4 m/s. The strip's close-packed rows run across it,
so each roller and the load line is one whole row of particles. sigma_f = 3 F L / (2 b h^2) from the
peak load F, with b the width of the rows (particles per row x d), and E_eff = k L^3 / (48 I) from the
initial slope. The bonds are linear elastic and brittle, so sigma_f is proportional to sigma_max at a
given geometry: `--target SIGMA_F` prints the sigma_max for a flexural strength.

What else the ratio depends on: the span against the thickness (one layer of d = 1 m: 1.34 sigma_max
at L/h = 24, 1.62 at L/h = 12: the load line's local stresses add to the bending stress) and, a little,
the width (free edges are weaker: +2.7 % from 7.5 to 11.5 m). The field cases are calibrated on strips
12 h long and 12 h wide, which makes the test the same at every thickness (kn = E/d scales the lattice
with d). An earlier version of the test put its lines through every other row only (the rows are offset
by d/2 along the span) and divided by the nominal width; it read 1.03 sigma_max for one layer (the
reference's T61 ice: 93 kPa) where the whole-row test reads 1.62 (146 kPa). More layers make the same
bonds stronger and stiffer in bending (the bonds between layers carry the moment as couples across the
thickness): T63's three layers at 100 kPa have sigma_f of about 186 kPa and E_eff of 1.5 GPa.
"""

DISCUSSION = """\
- Why they differ. (1) ISO 19906 and Ralston are 2D, plane-strain idealisations of a sheet that fails
  in one circumferential crack per cycle at a breaking length set by L_c; the simulated sheet is 3D and
  breaks in radial and circumferential cracks around the cone, whose pattern sets the load. (2) The
  rubble: ISO's ride-up and push-through terms grow with h_r^2, and h_r here is the simulation's own
  mean pile height, so the analytic columns already carry the model's rubble. The matrix's 15 m of
  travel ends while the pile still grows; the steady-state section follows one case over 75 m, where
  the pile's growth and the load's level can be read against the 40 m sheet's. (3) The
  particle size: one layer of d = h resolves neither the through-thickness stress profile nor a
  breaking length of a few d; the calibration fixes sigma_f in bending, not the crack pattern's
  resolution (the particle-size section). (4) The bounded sheet: walls 13 m beside the cone and 25 m
  ahead of it at the end, so part of the load goes into failing the sheet far from the cone (the
  far-failure line above).
- The water: the reference's Stokes drag (3 pi mu d v, mu = 0.00188 Pa s) slows a free 1 m piece
  with a time constant of about 7 h, where the form drag of real water (1/2 rho_w C_d A v^2) would stop
  it within seconds. Pieces thrown off the pile drift on at their speed: harmless at 1 m/s, but at
  0.1 m/s (151 s of ice) one at 1.8 m/s reached the box's back 60 m behind the sheet (the back now
  follows such pieces, as the floor does). Loads that depend on how rubble clears would differ.
- So: use these cases for trends and for the load's make-up (its statistics, the ride-up and rubble
  volume that go with it), not as design loads; the design load stays ISO 19906's, which the field data
  show conservative by about 1.6.
"""


if __name__ == "__main__":
    raise SystemExit(main())
