#!/usr/bin/env python3
"""The reproduction report: the reference's comparisons, checked against finished runs.

Reads the run folders under ``--runs`` (each written by ``rubble run PRESET --out RUNS/NAME``: results.h5,
summary.json, spec.json) and writes ``docs/reproduction.md`` plus figures under
``docs/images/reproduction/`` (into ``--out``). It runs no simulation.

Which folder is which preset: ``DEFAULT_RUNS`` below, changed with ``--run PRESET=NAME[,NAME...]``
(several names: an ensemble, e.g. perturbed copies with ``sheet.jitter_m`` and ``sheet.seed``). A preset
whose named folders do not exist takes every folder under ``--runs`` whose spec.json names that preset
and that holds a results.h5. A folder's spec.json must name the preset it is used for (``--allow-mismatch``
to use it anyway, for development).

Definitions (stated in the report too), after the reference's metrics, on particle centres, heights
relative to the waterline as in results.h5 (engine.metrics):

* floating level z_f = z_max(0), the highest centre of the floating sheet at t = 0 (the reference's
  z_mx^0, also the origin of its Σ|Δz|); results.h5 attribute ``z_max_0_m``;
* height H(t) = z_max(t) - z_f, depth D(t) = z_f - z_min(t);
* T of a comparison: the shortest simulated time among its runs (the last /metrics time);
* steady state: t in [T/2, T] (``--steady-from`` fraction); "early": from first contact (results.h5
  ``/loads`` ``first_contact_s``) for ``--early-s`` (10 s, 5 m of cone travel);
* ensembles: each quantity is the mean over the members; ratios are ratios of those means. The ratio is
  also given on the two halves of the steady-state window, as a sign of how settled a single run is.

Usage::

    .venv/bin/python bench/bench_reproduction.py --runs RUNS --out docs [--run T61=T61_auto_y2]
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import matplotlib  # noqa: E402

matplotlib.use("Agg")

from bench.reproduction.figures import (  # noqa: E402
    make_figures,
)
from bench.reproduction.report import (  # noqa: E402
    write_report,
)
from bench.reproduction.runs import (  # noqa: E402  # noqa: E402  # noqa: E402
    DEFAULT_RUNS,
    IMAGES,
    Check,
    Ctx,
    Member,
    at_time,
    common_t,
    ens,
    fmt,
    fmt_ens,
    frame_at,
    frame_mean,
    load_runs,
    pct,
    ratio,
    usable,
    window_max,
    window_mean,
    wmean,
)
from engine.presets import TABLE_2  # noqa: E402

# --- checks ----------------------------------------------------------------------------------------


def missing_text(runs: dict[str, list[Member]], names: Sequence[str]) -> str:
    parts = []
    for n in names:
        if not usable(runs, n):
            ms = runs.get(n, [])
            note = "; ".join(f"{m.folder.name}: {m.note or m.status}" for m in ms) or "no folder mapped"
            parts.append(f"{n} not run ({note})")
    return "; ".join(parts)


def proviso(ctx: Ctx, names: Sequence[str], t: float) -> str:
    ref = min(TABLE_2[n].duration_s for n in names)
    out = []
    if t < 0.5 * ref:
        out.append(
            f"provisional: the comparison covers T = {t:.1f} s of the reference's {ref:g} s, so its "
            f"'steady state' window is t = {ctx.steady_from * t:.1f}–{t:.1f} s"
        )
    single = [n for n in names if len(usable(ctx.runs, n)) == 1]
    if single:
        out.append(
            "single runs (" + ", ".join(single) + "); one run is one sample of a chaotic fracture (the "
            "scatter between perturbed repeats: docs/benchmarks/equivalence.md)"
        )
    return "; ".join(out)


def range_verdict(r: float, lo: float, hi: float) -> str:
    if not math.isfinite(r):
        return "undetermined"
    if lo <= r <= hi:
        return "holds"
    if r > 1.0:
        return "partly"
    return "does not hold"


def _halves(ctx: Ctx, t: float) -> list[tuple[float, float]]:
    a = ctx.steady_from * t
    mid = 0.5 * (a + t)
    return [(a, mid), (mid, t)]


def check_ratio(
    ctx: Ctx,
    key: str,
    title: str,
    quote: str,
    unbonded: str,
    bonded: str,
    what: str,
    lo: float,
    hi: float,
    early: bool = False,
) -> Check:
    names = [unbonded, bonded]
    early_note = ""

    def series(m: Member) -> NDArray[np.float64]:
        return m.height() if what == "height" else m.depth()

    if early:
        computed = (
            f"largest {'H = z_max − z_f' if what == 'height' else 'D = z_f − z_min'} from first contact to "
            f"first contact + {ctx.early_s:g} s, {bonded} / {unbonded}; holds for a ratio in "
            f"[{lo:g}, {'∞' if math.isinf(hi) else f'{hi:g}'}]"
        )
    else:
        computed = (
            f"mean {'H = z_max − z_f' if what == 'height' else 'D = z_f − z_min'} over the steady state "
            f"(t ≥ {ctx.steady_from:g} T), {bonded} / {unbonded}; holds for a ratio in [{lo:g}, {hi:g}], "
            "partly when the bonded value is the larger but outside that range"
        )
    miss = missing_text(ctx.runs, names)
    if miss:
        return Check(key, title, quote, computed, "–", "not run", miss, names)
    ub, bo = usable(ctx.runs, unbonded), usable(ctx.runs, bonded)
    t = common_t([ub, bo])
    if early:

        def val(m: Member) -> float:
            t0 = m.first_contact_s if math.isfinite(m.first_contact_s) else 0.0
            return window_max(m, series(m), t0, min(t0 + ctx.early_s, t))

        u, uv = ens(ub, val)
        b, bv = ens(bo, val)
        r = ratio(b, u)
        cut = [m.preset for m in (*ub, *bo) if m.first_contact_s + ctx.early_s > t]
        if cut:
            early_note = f"the early window ends at T = {t:.1f} s for {', '.join(sorted(set(cut)))}"
        fig = (
            f"{bonded}: {fmt_ens(b, bv, 'm')}, {unbonded}: {fmt_ens(u, uv, 'm')}; ratio **{fmt(r)}** "
            f"(T = {t:.1f} s)"
        )
    else:
        a = ctx.steady_from * t
        u, uv = ens(ub, lambda m: window_mean(m, series(m), a, t))
        b, bv = ens(bo, lambda m: window_mean(m, series(m), a, t))
        r = ratio(b, u)
        halves = []
        for x, y in _halves(ctx, t):
            hu, _ = ens(ub, wmean(series, x, y))
            hb, _ = ens(bo, wmean(series, x, y))
            halves.append(fmt(ratio(hb, hu)))
        fig = (
            f"{bonded}: {fmt_ens(b, bv, 'm')}, {unbonded}: {fmt_ens(u, uv, 'm')}; ratio **{fmt(r)}** "
            f"(halves of the window: {halves[0]}, {halves[1]}; T = {t:.1f} s)"
        )
        if what == "height":  # the same ratio with heights from the waterline instead (not the verdict)
            wu, _ = ens(ub, wmean(lambda m: m.m["z_max"], a, t))
            wb, _ = ens(bo, wmean(lambda m: m.m["z_max"], a, t))
            fig += f"; from the waterline instead of z_f: {fmt(wb)} / {fmt(wu)} m = {fmt(ratio(wb, wu))}"
    verdict = range_verdict(r, lo, hi)
    if not math.isfinite(r):
        why = f"the {unbonded} value is ~0, so the ratio is not defined"
    else:
        why = ""
    pv = proviso(ctx, names, t)
    return Check(
        key, title, quote, computed, fig, verdict, "; ".join(x for x in (why, early_note, pv) if x), names
    )


def check_direction(ctx: Ctx, unbonded: str, bonded: str) -> Check:
    names = [unbonded, bonded]
    quote = (
        "In the case of an ice sheet composed of a single layer of particles (w = 1), bonding had a "
        "significant impact on rubbling by making the rubble pile more extreme in height/depth."
    )
    computed = (
        f"steady-state means of H, D and Σ|Δz| (t ≥ {ctx.steady_from:g} T): holds when {bonded} exceeds "
        f"{unbonded} in all three, partly in one or two"
    )
    key = f"extreme_{bonded}"
    title = f"Bonding makes the pile more extreme ({unbonded} vs {bonded})"
    miss = missing_text(ctx.runs, names)
    if miss:
        return Check(key, title, quote, computed, "–", "not run", miss, names)
    ub, bo = usable(ctx.runs, unbonded), usable(ctx.runs, bonded)
    t = common_t([ub, bo])
    a = ctx.steady_from * t
    rows, wins = [], 0
    for label, fn in (
        ("H", lambda m: m.height()),
        ("D", lambda m: m.depth()),
        ("Σ|Δz|", lambda m: m.m["sum_abs_dz"]),
    ):
        u, _ = ens(ub, wmean(fn, a, t))
        b, _ = ens(bo, wmean(fn, a, t))
        wins += int(b > u)
        rows.append(f"{label} {fmt(b)} vs {fmt(u)} m")
    verdict = "holds" if wins == 3 else ("partly" if wins else "does not hold")
    fig = f"{bonded} vs {unbonded}: " + ", ".join(rows) + f" (T = {t:.1f} s)"
    return Check(key, title, quote, computed, fig, verdict, proviso(ctx, names, t), names)


def check_three_layer(ctx: Ctx) -> list[Check]:
    ub_name, bo_name = "T54", "T63"
    names = [ub_name, bo_name]
    q_zmin = (
        "In the case of a 3-layer sheet (w = 3), bonding caused the maximum height of the rubble pile to "
        "be 4 to 5 times higher, yet the minimum height (depth) was raised slightly (Figure 6)"
    )
    q_sum = "the values for Σ(|Δz|) were nearly identical in the bonded and unbonded case (Figure 7)"
    out = [
        check_ratio(
            ctx,
            "w3_zmax",
            "3-layer sheet: z_max 4 to 5 times higher with bonds (T54 vs T63)",
            q_zmin,
            ub_name,
            bo_name,
            "height",
            4.0,
            5.0,
        )
    ]
    c_min = (
        f"mean z_min over the steady state, {bo_name} − {ub_name}; holds when the bonded z_min is higher by "
        "less than a quarter of the unbonded depth D ('slightly'), partly when it is higher by more"
    )
    c_sum = (
        f"mean Σ|Δz| over the steady state, {bo_name} / {ub_name}; holds within ±10 % ('nearly "
        "identical'), partly within ±25 %"
    )
    miss = missing_text(ctx.runs, names)
    if miss:
        out.append(
            Check(
                "w3_zmin", "3-layer sheet: z_min raised slightly", q_zmin, c_min, "–", "not run", miss, names
            )
        )
        out.append(
            Check(
                "w3_sum", "3-layer sheet: Σ|Δz| nearly identical", q_sum, c_sum, "–", "not run", miss, names
            )
        )
        return out
    ub, bo = usable(ctx.runs, ub_name), usable(ctx.runs, bo_name)
    t = common_t([ub, bo])
    a = ctx.steady_from * t
    zu, _ = ens(ub, lambda m: window_mean(m, m.m["z_min"], a, t))
    zb, _ = ens(bo, lambda m: window_mean(m, m.m["z_min"], a, t))
    du, _ = ens(ub, lambda m: window_mean(m, m.depth(), a, t))
    raise_m = zb - zu
    if not math.isfinite(raise_m):
        v = "undetermined"
    elif raise_m <= 0:
        v = "does not hold"
    elif raise_m <= 0.25 * du:
        v = "holds"
    else:
        v = "partly"
    pv = proviso(ctx, names, t)
    out.append(
        Check(
            "w3_zmin",
            "3-layer sheet: z_min raised slightly",
            q_zmin,
            c_min,
            f"z_min {bo_name} {fmt(zb)} m, {ub_name} {fmt(zu)} m: raised by **{fmt(raise_m)} m** "
            f"(unbonded depth D {fmt(du)} m; T = {t:.1f} s)",
            v,
            pv,
            names,
        )
    )
    su, _ = ens(ub, lambda m: window_mean(m, m.m["sum_abs_dz"], a, t))
    sb, _ = ens(bo, lambda m: window_mean(m, m.m["sum_abs_dz"], a, t))
    r = ratio(sb, su)
    v = (
        "undetermined"
        if not math.isfinite(r)
        else ("holds" if abs(r - 1) <= 0.10 else ("partly" if abs(r - 1) <= 0.25 else "does not hold"))
    )
    out.append(
        Check(
            "w3_sum",
            "3-layer sheet: Σ|Δz| nearly identical",
            q_sum,
            c_sum,
            f"Σ|Δz| {bo_name} {fmt(sb)} m, {ub_name} {fmt(su)} m: ratio **{fmt(r)}** (T = {t:.1f} s)",
            v,
            pv,
            names,
        )
    )
    return out


def check_thickness(ctx: Ctx) -> Check:
    thick, thin = "T61", "T65"
    names = [thick, thin]
    quote = (
        "The ice in the thicker sheet broke into larger slabs which rode higher and were forced deeper, "
        "whereas the thinner sheet mostly broke into individual particles. (Conclusions: thicker ice leads "
        "to a rubble pile of greater height and depth.)"
    )
    computed = (
        f"means over the steady state (t ≥ {ctx.steady_from:g} T; particle frames for the first and last) "
        "of: the volume of the largest broken-off slab (engine.pile: fragments of ≥ 3 particles other than "
        "the parent sheet; particles × πd³/6), H, D, and the share of the broken-off particles that are "
        "single particles. Holds when all four go the reference's way (larger slab, higher, deeper, share > "
        "50 %), partly when some do"
    )
    title = "Thickness: 1 m (T61) vs 0.5 m (T65)"
    miss = missing_text(ctx.runs, names)
    if miss:
        return Check("thickness", title, quote, computed, "–", "not run", miss, names)
    a_runs, b_runs = usable(ctx.runs, thick), usable(ctx.runs, thin)
    t = common_t([a_runs, b_runs])
    a = ctx.steady_from * t
    vol_a, _ = ens(a_runs, lambda m: frame_mean(m, "slab_largest_size", a, t) * math.pi * m.d**3 / 6)
    vol_b, _ = ens(b_runs, lambda m: frame_mean(m, "slab_largest_size", a, t) * math.pi * m.d**3 / 6)
    h_a, _ = ens(a_runs, lambda m: window_mean(m, m.height(), a, t))
    h_b, _ = ens(b_runs, lambda m: window_mean(m, m.height(), a, t))
    d_a, _ = ens(a_runs, lambda m: window_mean(m, m.depth(), a, t))
    d_b, _ = ens(b_runs, lambda m: window_mean(m, m.depth(), a, t))
    s_a, _ = ens(a_runs, lambda m: frame_mean(m, "single_share", a, t))
    s_b, _ = ens(b_runs, lambda m: frame_mean(m, "single_share", a, t))
    tests = [vol_a > vol_b, h_a > h_b, d_a > d_b, s_b > 0.5]
    verdict = "holds" if all(tests) else ("partly" if any(tests) else "does not hold")
    fig = (
        f"largest slab {fmt(vol_a)} m³ ({thick}) vs {fmt(vol_b)} m³ ({thin}); H {fmt(h_a)} vs {fmt(h_b)} m; "
        f"D {fmt(d_a)} vs {fmt(d_b)} m; single particles among broken-off ones {pct(s_a)} vs "
        f"**{pct(s_b)}** (T = {t:.1f} s)"
    )
    return Check("thickness", title, quote, computed, fig, verdict, proviso(ctx, names, t), names)


def check_sigma(ctx: Ctx) -> Check:
    names = ["T40", "T61", "T47"]
    quote = (
        "Early simulations determined that σ_max and τ_max did not have a wide range with respect to "
        "effectively demonstrating flexural failure of the ice sheet. This sensitivity is illustrated in "
        "Figure 8 (flexural failure is realistic), Figure 9 (the ice is “weak”), and Figure 10 (the ice "
        "holds together, but is “springy”)."
    )
    computed = (
        "at T: bonds broken and fragments (connected pieces, loose particles included), and the parent "
        "sheet's share of the particles; holds when bonds broken and fragments both fall T40 (8e4 Pa) > "
        "T61 (9e4) > T47 (1e5) and T47 keeps the largest parent sheet, partly when some of these "
        "orderings hold"
    )
    title = "σ_max sensitivity: T40 / T61 / T47"
    miss = missing_text(ctx.runs, names)
    if miss:
        return Check("sigma", title, quote, computed, "–", "not run", miss, names)
    groups = [usable(ctx.runs, n) for n in names]
    t = common_t(groups)
    bb = [ens(g, lambda m: at_time(m, "broken_bonds", t))[0] for g in groups]
    fr = [ens(g, lambda m: frame_at(m, "fragments", t))[0] for g in groups]
    par = [ens(g, lambda m: frame_at(m, "largest_fragment", t) / m.n)[0] for g in groups]
    tests = [bb[0] > bb[1] > bb[2], fr[0] > fr[1] > fr[2], par[2] > max(par[0], par[1])]
    verdict = "holds" if all(tests) else ("partly" if any(tests) else "does not hold")
    fig = (
        "; ".join(
            f"{n}: {fmt(b, 4)} bonds broken, {fmt(f, 4)} fragments, parent sheet {fmt(100 * p, 3)} %"
            for n, b, f, p in zip(names, bb, fr, par)
        )
        + f" (T = {t:.1f} s)"
    )
    return Check("sigma", title, quote, computed, fig, verdict, proviso(ctx, names, t), names)


def check_slope(ctx: Ctx, steep: str, shallow: str) -> Check:
    names = [steep, shallow]
    quote = (
        "The cone angles used for the study were 52° and 30°. […] the 30° cone has been useful in the 3D "
        "context to understand the impact of an extreme design. (Abstract: past 2D work indicates that ice "
        "thickness and structure slope angle are dominant parameters.)"
    )
    computed = (
        f"steady-state means (t ≥ {ctx.steady_from:g} T) of H, D and Σ|Δz|, and the mean horizontal cone "
        "force from first contact (results.h5 /loads); the reference gives no figure for the slope, so no "
        "verdict"
    )
    title = f"Slope: 52° ({steep}) vs 30° ({shallow})"
    miss = missing_text(ctx.runs, names)
    if miss:
        return Check(f"slope_{steep}", title, quote, computed, "–", "not run", miss, names)
    g = [usable(ctx.runs, n) for n in names]
    t = common_t(g)
    a = ctx.steady_from * t
    parts = []
    for label, fn, unit in (
        ("H", lambda m: window_mean(m, m.height(), a, t), "m"),
        ("D", lambda m: window_mean(m, m.depth(), a, t), "m"),
        ("Σ|Δz|", lambda m: window_mean(m, m.m["sum_abs_dz"], a, t), "m"),
        ("mean F_x", lambda m: m.mean_fx_n / 1e3, "kN"),
    ):
        v = [ens(x, fn)[0] for x in g]
        parts.append(f"{label} {fmt(v[0])} vs {fmt(v[1])} {unit}")
    fig = f"{steep} vs {shallow}: " + ", ".join(parts) + f" (T = {t:.1f} s)"
    return Check(f"slope_{steep}", title, quote, computed, fig, "no verdict", proviso(ctx, names, t), names)


Q_STEADY = (
    "Notably, once a “steady-state” rubble pile developed, the height of the highest particle was 4 to 6 "
    "times higher in simulations using bonded particles."
)
Q_THICK = (
    "In the case of thicker ice, the earliest parts of the ice-cone interaction saw maximum heights greater "
    "than 10 times higher with bonded particles, and the lowest particles were about 1.5 to 2 times deeper "
    "in the “steady-state”."
)


def all_checks(ctx: Ctx) -> list[Check]:
    return [
        check_direction(ctx, "T52", "T61"),
        check_direction(ctx, "T56", "T65"),
        check_ratio(
            ctx,
            "steady_T61",
            "Steady-state z_max 4–6× with bonds, 1 m (T52 vs T61)",
            Q_STEADY,
            "T52",
            "T61",
            "height",
            4.0,
            6.0,
        ),
        check_ratio(
            ctx,
            "steady_T65",
            "Steady-state z_max 4–6× with bonds, 0.5 m (T56 vs T65)",
            Q_STEADY,
            "T56",
            "T65",
            "height",
            4.0,
            6.0,
        ),
        check_ratio(
            ctx,
            "early_T61",
            "Thicker ice, early: z_max > 10× with bonds (T52 vs T61)",
            Q_THICK,
            "T52",
            "T61",
            "height",
            10.0,
            math.inf,
            early=True,
        ),
        check_ratio(
            ctx,
            "deep_T61",
            "Thicker ice, steady state: z_min 1.5–2× deeper with bonds (T52 vs T61)",
            Q_THICK,
            "T52",
            "T61",
            "depth",
            1.5,
            2.0,
        ),
        *check_three_layer(ctx),
        check_thickness(ctx),
        check_sigma(ctx),
        check_slope(ctx, "T52", "T53"),
        check_slope(ctx, "T61", "T62"),
    ]


# --- main ------------------------------------------------------------------------------------------


def parse_mapping(items: list[str]) -> dict[str, list[str]]:
    mapping = {k: list(v) for k, v in DEFAULT_RUNS.items()}
    for item in items:
        if "=" not in item:
            raise SystemExit(f"--run wants PRESET=NAME[,NAME...], got {item!r}")
        k, v = item.split("=", 1)
        k = k.strip().upper()
        if k not in TABLE_2:
            raise SystemExit(f"--run: unknown preset {k}")
        mapping[k] = [x for x in v.split(",") if x]
    return mapping


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=Path, default=Path("/work/runs"), help="folder holding the run folders")
    ap.add_argument(
        "--out", type=Path, default=REPO / "docs", help="writes OUT/reproduction.md and OUT/images/"
    )
    ap.add_argument(
        "--run",
        action="append",
        default=[],
        metavar="PRESET=NAME[,NAME...]",
        help="run folder(s) of a preset under --runs (several: an ensemble)",
    )
    ap.add_argument("--steady-from", type=float, default=0.5, help="steady state: t >= this fraction of T")
    ap.add_argument("--early-s", type=float, default=10.0, help="'early' window after first contact, s")
    ap.add_argument(
        "--allow-mismatch",
        action="store_true",
        help="use a folder whose spec.json names another preset (development only)",
    )
    args = ap.parse_args(argv)
    raw = list(sys.argv[1:] if argv is None else argv)
    mapping = parse_mapping(args.run)
    runs = load_runs(args.runs, mapping, args.allow_mismatch)
    ctx = Ctx(runs, args.steady_from, args.early_s)
    args.out.mkdir(parents=True, exist_ok=True)
    figs = make_figures(runs, args.out)
    checks = all_checks(ctx)
    path = write_report(runs, checks, figs, ctx, args.out, raw)
    for c in checks:
        print(f"{c.verdict:>14}  {c.title}: {c.figure}")
    print(f"wrote {path} and {len(figs)} figure(s) under {args.out / IMAGES}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
