#!/usr/bin/env python3
"""The three-point bending calibration (engine.calibration, ``rubble calibrate``) for the reference's
sheets and for the field cases' (engine.field_cases): flexural strength sigma_f and effective modulus
E_eff of the bonded lattice, and the bond strength sigma_max that gives the field cases' sigma_f.

Runs, two at a time (``--jobs``):

1. the reference's sheets, h = 1 m in 1, 2 and 3 layers at sigma_max = 90 kPa (T61's bonds; T63 has
   100 kPa, and sigma_f scales with sigma_max);
2. for every field thickness (one layer, d = h), one test at 90 kPa for the ratio sigma_f / sigma_max,
   and then one at each field case's sigma_max (engine.field_cases, rounded to 100 Pa) to show the
   sigma_f it gives.

Writes ``NAME.csv`` (one row per test) and ``NAME.md`` into ``--out`` (default docs/benchmarks, NAME
``calibration``). The ratios in engine.field_cases.SIGMA_F_PER_SIGMA_MAX come from part 2.

Usage::

    .venv/bin/python bench/bench_calibration.py [--jobs 2] [--out DIR]
"""

from __future__ import annotations

import argparse
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench.lib.provenance import git_commit, report_head  # noqa: E402
from bench.lib.tables import write_csv  # noqa: E402

Row = dict[str, Any]
REFERENCE_SIGMA_MAX_PA = 9e4


def one(job: tuple[str, int, float, float, float | None]) -> Row:
    """Run one bending test: (part, layers, thickness m, sigma_max Pa, target sigma_f Pa or None); the
    field tests on the strip engine.field_cases scales with the thickness."""
    from engine import calibration
    from engine import field_cases as fc

    part, layers, h, sigma_max, target = job
    t0 = time.monotonic()
    span, width = fc.calibration_strip_m(h) if part.startswith("field") else (12.0, 12.0)
    test = calibration.BendTest(
        layers=layers, thickness_m=h, sigma_max_pa=sigma_max, span_m=span, width_m=width
    )
    res = calibration.bend(test)
    return {
        "part": part,
        "layers": layers,
        "thickness_m": h,
        "sigma_max_pa": sigma_max,
        "target_sigma_f_pa": target,
        "sigma_f_pa": res.flexural_strength_pa,
        "ratio": res.flexural_strength_pa / sigma_max,
        "e_eff_pa": res.effective_modulus_pa,
        "particles": res.particles,
        "span_m": res.span_m,
        "width_m": res.width_m,
        "broken_bonds": res.broken_bonds,
        "deflection_at_peak_m": res.deflection_at_peak_m,
        "wall_s": time.monotonic() - t0,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--name", default="calibration")
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "benchmarks")
    args = ap.parse_args(argv)
    commit, started = git_commit(), datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    from engine import field_cases as fc

    jobs: list[tuple[str, int, float, float, float | None]] = [
        ("reference", w, 1.0, REFERENCE_SIGMA_MAX_PA, None) for w in (3, 2, 1)
    ]
    jobs += [("field ratio", 1, h, REFERENCE_SIGMA_MAX_PA, None) for h in fc.THICKNESSES_M]
    cases = {(c.thickness_m, c.flexural_strength_pa): c.sigma_max_pa for c in fc.FIELD_CASES.values()}
    jobs += [("field case", 1, h, sm, sf) for (h, sf), sm in sorted(cases.items())]
    with ProcessPoolExecutor(args.jobs) as pool:
        rows = list(pool.map(one, jobs))
    for r in rows:
        print(
            f"bench_calibration: {r['part']}, w = {r['layers']}, h = {r['thickness_m']:g} m: "
            f"sigma_f / sigma_max = {r['ratio']:.4f} ({r['wall_s']:.0f} s)",
            flush=True,
        )
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(args.out / f"{args.name}.csv", rows, float_format=".6g")
    md = report(rows, args, commit, started)
    (args.out / f"{args.name}.md").write_text(md)
    print(md)
    return 0


def report(rows: list[Row], args: argparse.Namespace, commit: str, started: str) -> str:
    from engine import field_cases as fc

    lines = report_head(
        "Three-point bending calibration of the bonded lattice",
        f".venv/bin/python bench/bench_calibration.py --jobs {args.jobs}",
        commit,
        started,
    )
    lines += [
        "engine.calibration's test (`rubble calibrate`): for the reference's sheets a strip 12 m wide, "
        "span 12 m (the even number of row spacings nearest it), rollers and load line one row of "
        "particles each, loaded at 2.5e-4 m/s, "
        "E = 1 GPa, kn = kt = E/d, no gravity or water. sigma_f = 3 F L / (2 b h^2) with b the width of "
        "the rows (particles per row x d); E_eff from the initial slope.",
        "",
        "## The reference's sheets (h = 1 m, sigma_max = 90 kPa)",
        "",
        "| layers | d (m) | particles | sigma_f (kPa) | sigma_f / sigma_max | E_eff (GPa) | bonds broken "
        "| wall (s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    from engine import physics

    for r in sorted((r for r in rows if r["part"] == "reference"), key=lambda r: r["layers"]):
        d = physics.particle_diameter(r["thickness_m"], r["layers"])
        lines.append(
            f"| {r['layers']} | {d:.4g} | {r['particles']} | {r['sigma_f_pa'] / 1e3:.1f} | "
            f"{r['ratio']:.3f} | {r['e_eff_pa'] / 1e9:.3f} | {r['broken_bonds']} | {r['wall_s']:.0f} |"
        )
    ratio = {r["thickness_m"]: r["ratio"] for r in rows if r["part"] == "field ratio"}
    lines += [
        "",
        "## The field cases (one layer, d = h)",
        "",
        "The ratio at 90 kPa, per thickness, and each field case's sigma_max (the target over "
        "engine.field_cases' ratio, rounded to 100 Pa) with the sigma_f it gives:",
        "",
        f"engine.field_cases.SIGMA_F_PER_SIGMA_MAX = {fc.SIGMA_F_PER_SIGMA_MAX}; strips 12 h long and wide.",
        "",
        "| h (m) | sigma_f / sigma_max at 90 kPa | target sigma_f (MPa) | sigma_max (kPa) "
        "| sigma_f measured (kPa) | off target | E_eff (GPa) |",
        "|---|---|---|---|---|---|---|",
    ]
    field = sorted(
        (r for r in rows if r["part"] == "field case"), key=lambda r: (r["thickness_m"], r["sigma_max_pa"])
    )
    for r in field:
        h = r["thickness_m"]
        off = r["sigma_f_pa"] / r["target_sigma_f_pa"] - 1.0
        lines.append(
            f"| {h:g} | {ratio.get(h, float('nan')):.4f} | "
            f"{r['target_sigma_f_pa'] / 1e6:g} | {r['sigma_max_pa'] / 1e3:.1f} | "
            f"{r['sigma_f_pa'] / 1e3:.1f} | "
            f"{100 * off:+.2f} % | {r['e_eff_pa'] / 1e9:.3f} |"
        )
    lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
