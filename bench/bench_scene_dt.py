#!/usr/bin/env python3
"""One scene of the stability sweep against dt, with ensembles: where its statistics leave the fine-step
plateau.

The sweep (bench_stability.py) steps dt up in coarse rungs; where it finds a scene departing, this
script maps that scene finely: ``--seeds`` sheet seeds at each of ``--factors`` (multiples of the
current auto), each ensemble compared with the one at the smallest factor as the confirmation does
(bench_stability_confirm.py: more than 3 standard errors of the difference and more than the sweep's
floor, on broken bonds, the highest particle centre and the largest kinetic energy).

Writes ``scene_dt_SCENE.{md,csv,png}`` into ``--out``.

Usage::

    .venv/bin/python bench/bench_scene_dt.py --scene s085 --seeds 24 \\
        --factors 0.25 0.5 1 1.25 1.44 1.52 1.6 1.7 1.8 2
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import shlex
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
from engine import timestep  # noqa: E402
from engine.spec import derive, parse_spec  # noqa: E402


def describe(scene: sweep.Scene) -> str:
    """The scene's drawn parameters in one line."""
    p = scene.params
    return (
        f"{scene.layers} layers, d = {p['diameter_m']:.3g} m, E = {p['youngs_modulus_pa']:.3g} Pa, "
        f"kn = {p['kn_factor']:.3g} E/d, sigma_max = {p['sigma_max_pa']:.3g} Pa, "
        f"tau_max = {p['tau_max_pa']:.3g} Pa, cone {p['cone_speed_m_s']:.3g} m/s "
        f"at {p['slope_deg']:.3g} deg, "
        f"friction {p['friction']:.3g} (cone {p['cone_friction']:.3g}), restitution {p['restitution']:.3g} "
        f"(cone {p['cone_restitution']:.3g}), water {'on' if scene.water else 'off'}"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scene", required=True, help="a sweep scene, e.g. s085")
    ap.add_argument("--scenes", type=int, default=500, help="as the sweep")
    ap.add_argument("--seed", type=int, default=23, help="as the sweep")
    ap.add_argument("--seeds", type=int, default=24, help="sheet seeds per ensemble")
    ap.add_argument("--factors", type=float, nargs="+", required=True, help="multiples of auto")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--timeout", type=float, default=600.0)
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "benchmarks")
    args = ap.parse_args(argv)
    commit, started = git_commit(), datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    scenes = {s.name: s for s in sweep.draw_scenes(args.scenes, args.seed)}
    if args.scene not in scenes:
        ap.error(f"--scene {args.scene!r}: not one of the sweep's s000..s{args.scenes - 1:03d}")
    scene = scenes[args.scene]
    der = derive(parse_spec(scene.spec))
    auto = sweep.reproducible(der.dt_auto_s)
    critical = der.dt_bounds_s[der.dt_governing]
    factors = sorted(set(args.factors))
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="rubble-scene-dt-") as tmp:
        jobs = [
            (scene.spec, f, s, auto, tmp, args.timeout) for f in factors for s in range(1, args.seeds + 1)
        ]
        print(f"scene-dt: {args.scene}, {len(jobs)} runs", flush=True)
        with mp.get_context("spawn").Pool(args.workers) as pool:
            done = pool.map(sweep.run_job, jobs, chunksize=1)
    wall = time.monotonic() - t0
    by_f: dict[float, list[sweep.RunRow]] = {}
    for _, f, _, row in done:
        by_f.setdefault(f, []).append(row)
    ref = by_f[factors[0]]
    rows = []
    for f in factors:
        got = by_f[f]
        verdict, why = (
            ("reference", [])
            if f == factors[0]
            else sweep.compare_ensembles(ref, got, scene.params["diameter_m"])
        )
        broken = np.array([r.broken for r in got])
        rows.append(
            {
                "factor": f,
                "dt_s": f * auto,
                "dt_over_critical": f * auto / critical,
                "steps_per_period": timestep.BOND_STEPS_PER_PERIOD / f,
                "n": len(got),
                "broken_mean": float(broken.mean()),
                "broken_se": float(broken.std(ddof=1) / np.sqrt(broken.size)),
                "z_max_peak_m": float(np.mean([r.z_max_peak_m for r in got])),
                "ke_peak_j": float(np.mean([r.ke_peak_j for r in got])),
                "verdict": verdict,
                "why": "; ".join(why),
            }
        )
    args.out.mkdir(parents=True, exist_ok=True)
    stem = args.out / f"scene_dt_{args.scene}"
    write_csv(stem.with_suffix(".csv"), rows, float_format=".6g")
    plot(rows, stem.with_suffix(".png"), args.scene)
    cmd = shlex.join(
        [".venv/bin/python", "bench/bench_scene_dt.py", *(sys.argv[1:] if argv is None else argv)]
    )
    md = [
        f"# Scene {args.scene} of the stability sweep against dt",
        "",
        f"Command: `{cmd}`  ",
        f"Commit {commit}; {machine()}; started {started}; {len(done)} runs, {wall / 60:.1f} min wall.",
        "",
        f"The scene: {describe(scene)}; auto = {auto:.4g} s ({der.dt_auto_by}: "
        f"{timestep.BOND_STEPS_PER_PERIOD} steps per period), the {der.dt_governing} critical step "
        f"{critical:.4g} s.",
        "",
        f"{args.seeds} sheet seeds per factor; each ensemble against the one at f = {factors[0]:g} "
        "(departs: beyond 3 standard errors and the sweep's floor).",
        "",
        "| f (x auto) | dt, s | dt / critical | steps per period | broken bonds (SE) | z_max peak, m "
        "| KE peak, J | verdict |",
        "|---|---|---|---|---|---|---|---|",
        *(
            f"| {r['factor']:g} | {r['dt_s']:.4g} | {r['dt_over_critical']:.3f} "
            f"| {r['steps_per_period']:.1f} | {r['broken_mean']:.1f} ({r['broken_se']:.1f}) "
            f"| {r['z_max_peak_m']:.4f} | {r['ke_peak_j']:.4g} "
            f"| {r['verdict']}" + (f": {r['why']}" if r["why"] else "") + " |"
            for r in rows
        ),
        "",
        f"![{args.scene}]({stem.name}.png)",
        "",
    ]
    stem.with_suffix(".md").write_text("\n".join(md))
    print("\n".join(md))
    return 0


def plot(rows: list[dict[str, float | str]], path: Path, scene: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    f = np.array([float(r["factor"]) for r in rows])
    m = np.array([float(r["broken_mean"]) for r in rows])
    se = np.array([float(r["broken_se"]) for r in rows])
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.errorbar(f, m, yerr=2 * se, fmt="o-", capsize=3, label="broken bonds, mean +- 2 SE")
    ax.axvline(1.0, color="red", ls="--", lw=1, label="auto")
    ax.axvline(
        sweep.TARGET_MARGIN, color="grey", ls=":", lw=1, label=f"target margin {sweep.TARGET_MARGIN:g}"
    )
    ax.set_xlabel("dt / auto")
    ax.set_ylabel("broken bonds at the end")
    ax.set_title(f"{scene}: ensembles against dt")
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
