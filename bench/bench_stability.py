#!/usr/bin/env python3
"""Stability stress test of ``numerics.dt_s = "auto"``: a sweep that can fail.

A randomized sweep (fixed ``--seed``) of small bonded sheets pushed by the moving cone, over Young's
modulus E, the particle diameter d, layers 1-4, the bonds' normal stiffness (a factor of E/d), their
tensile and shear strengths (drawn apart), the cone's speed and slope, friction and restitution of the
ice and the cone, the densities of ice and water, and water on or off. One scene in four is a corner:
every drawn parameter at one end of its range.

For each scene:

1. **Reference**: two runs at 0.25 x auto, the sheet perturbed by two seeds (``sheet.jitter_m``).
   Their spread is the scene's own ensemble scatter.
2. **Ladder**: runs at f x auto for f in :data:`LADDER` until the first that fails, then one bisection
   where the limit is below :data:`BISECT_BELOW`. A run **fails** when a run-time guard stops it as a
   numerical instability, or when it departs from the reference by more than the scatter allows on
   broken bonds, the highest particle centre, or the largest kinetic energy (:func:`departure`).
3. The scene's **margin** is the smallest failing f (inf: none up to the ladder's top or dt = 0.1 s).

Targets: auto passes in every scene, and every margin >= :data:`TARGET_MARGIN`. The sweep's own test
comes first: one scene at a dt known to be unstable with the guards switched off must be caught (by the
cross-check, or by the solver losing particles) -- a sweep that cannot flag a bad dt proves nothing.

Writes into ``--out`` (default build/bench-stability): ``stability.csv`` (one row per scene and dt:
``scene``, ``factor``, ``dt_s``, ``status``, ``margin``, ``auto_status``, ...), ``stability_scenes.csv``
(one row per scene: parameters, bounds, margin, governing bound), ``stability.md`` and
``stability.png``. Exit status 0 when every target holds, 1 otherwise.

Usage::

    .venv/bin/python bench/bench_stability.py [--scenes 500] [--seed 23] [--workers 2] [--out DIR]
"""

from __future__ import annotations

import argparse
import csv
import math
import multiprocessing as mp
import platform
import shutil
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench.lib.provenance import git_commit, machine  # noqa: E402
from bench.lib.sweep import (  # noqa: E402
    BISECT_BELOW,
    CORNER_EVERY,
    GAP_TO_CONE_D,
    JITTER_M,
    LADDER,
    LAYERS,
    MAX_AUTO_STEPS,
    PARTICLES_RANGE,
    RANGES,
    REFERENCE_FACTOR,
    SCATTER_K,
    SEEDS,
    TARGET_MARGIN,
    WATER_ON_FRACTION,
    RunRow,
    Scene,
    departure,
    draw_scenes,
    guards_off,
    reproducible,
    run_one,
)
from engine.scene.counts import case_counts  # noqa: E402
from engine.spec import CaseSpec, derive, parse_spec  # noqa: E402


@dataclass
class SceneResult:
    scene: str
    corner: bool
    particles: int
    layers: int
    water: bool
    params: dict[str, float]
    duration_s: float
    dt_auto_s: float
    auto_by: str  # what sets auto: an accuracy limit or the governing critical step
    governing: str  # the smallest critical step's name
    critical_s: float
    bounds_s: dict[str, float]
    margin: float  # smallest failing f (inf: none found)
    passing_f: float  # largest passing f below it
    auto_status: str
    failure: str  # why the first failing run failed
    governing_at_failure: str  # the critical step nearest the failing dt, and the ratio
    passed: bool
    wall_s: float
    runs: list[RunRow] = field(default_factory=list)


def nearest_bound(limit_dt: float, bounds: dict[str, float]) -> str:
    """The critical step nearest the failing dt (by ratio), e.g. ``"bonds_and_contacts (x0.98)"``."""
    if not math.isfinite(limit_dt) or not bounds:
        return ""
    name = min(bounds, key=lambda k: abs(math.log(limit_dt / bounds[k])))
    return f"{name} (x{limit_dt / bounds[name]:.3g})"


def sweep_scene(scene: Scene, workdir: Path, timeout_s: float) -> SceneResult:
    t0 = time.monotonic()
    spec: CaseSpec = parse_spec(scene.spec)
    der = derive(spec)
    auto = reproducible(der.dt_auto_s)
    runs: list[RunRow] = []

    def attempt(f: float, seed: int = SEEDS[0]) -> RunRow:
        folder = workdir / f"{scene.name}_f{f:.4g}_seed{seed}"
        row = run_one(scene.spec, f, seed, auto, folder, timeout_s)
        shutil.rmtree(folder, ignore_errors=True)
        runs.append(row)
        return row

    refs = [attempt(REFERENCE_FACTOR, s) for s in SEEDS]
    failure = ""
    margin, passing = math.inf, math.nan
    if any(r.status != "pass" for r in refs):
        bad = next(r for r in refs if r.status != "pass")
        failure = f"the reference at {REFERENCE_FACTOR:g} x auto failed: {bad.reason}"
        margin = REFERENCE_FACTOR
    else:

        def judge(row: RunRow) -> bool:
            if row.status == "pass":
                why = departure(row, refs, der.diameter_m)
                if why:
                    row.status, row.reason = "departs", why
            return row.status == "pass"

        first_fail: RunRow | None = None
        for f in LADDER:
            if f * auto > 0.1:  # the spec's upper limit on dt
                break
            row = attempt(f)
            if judge(row):
                passing = f
            else:
                first_fail = row
                margin = f
                break
        if first_fail is not None and margin <= BISECT_BELOW and math.isfinite(passing):
            mid = 0.5 * (passing + margin)
            row = attempt(mid)
            if judge(row):
                passing = mid
            else:
                first_fail, margin = row, mid
        if first_fail is not None:
            failure = f"{first_fail.status}: {first_fail.reason}"
    auto_run = next((r for r in runs if r.factor == 1.0), None)
    auto_status = auto_run.status if auto_run else "not run"
    for r in runs:
        r.margin, r.auto_status = margin, auto_status
    limit_dt = margin * auto if math.isfinite(margin) else math.nan
    return SceneResult(
        scene=scene.name,
        corner=scene.corner,
        particles=case_counts(spec)[0],
        layers=scene.layers,
        water=scene.water,
        params=scene.params,
        duration_s=spec.numerics.duration_s,
        dt_auto_s=auto,
        auto_by=der.dt_auto_by,
        governing=der.dt_governing,
        critical_s=der.dt_bounds_s[der.dt_governing],
        bounds_s=dict(der.dt_bounds_s),
        margin=margin,
        passing_f=passing,
        auto_status=auto_status,
        failure=failure,
        governing_at_failure=nearest_bound(limit_dt, der.dt_bounds_s),
        passed=auto_status == "pass" and margin >= TARGET_MARGIN,
        wall_s=time.monotonic() - t0,
        runs=runs,
    )


def _worker(args: tuple[Scene, str, float]) -> SceneResult:
    scene, workdir, timeout_s = args
    res = sweep_scene(scene, Path(workdir), timeout_s)
    print(
        f"{res.scene}: auto={res.dt_auto_s:.3g} ({res.auto_by}) margin={res.margin:.3g} "
        f"auto={res.auto_status} {res.wall_s:.0f} s {res.failure[:100]}",
        flush=True,
    )
    return res


# --- the sweep's own test --------------------------------------------------------------------------


@dataclass
class SelfTest:
    scene: str
    factor: float
    dt_s: float
    guarded: RunRow
    unguarded: RunRow

    @property
    def caught(self) -> bool:
        """Both runs failed: the guarded one as an instability, the unguarded one in any way."""
        return self.guarded.status == "unstable" and self.unguarded.status != "pass"


def self_test(scene: Scene, workdir: Path, timeout_s: float) -> SelfTest:
    """Run ``scene`` at 1.5 x its governing critical step, with the guards and without: both must fail.

    With the guards, a guard must stop it and the sweep must read that stop as an instability (the
    sweep once counted every guard stop as "other error" because the guards' reworded reasons no
    longer matched). Without them, the cross-check against the scene's reference must flag the run,
    or the solver fail on its own. A sweep that passes such a run would pass anything.
    """
    spec = parse_spec(scene.spec)
    der = derive(spec)
    auto = reproducible(der.dt_auto_s)
    refs = [
        run_one(scene.spec, REFERENCE_FACTOR, s, auto, workdir / f"selftest_ref{s}", timeout_s) for s in SEEDS
    ]
    factor = float(f"{1.5 * der.dt_bounds_s[der.dt_governing] / auto:.4g}")
    guarded = run_one(scene.spec, factor, SEEDS[0], auto, workdir / "selftest_guarded", timeout_s)
    with guards_off():
        unguarded = run_one(scene.spec, factor, SEEDS[0], auto, workdir / "selftest_unguarded", timeout_s)
    unguarded.guards = False
    for row in (guarded, unguarded):
        if row.status == "pass":
            why = departure(row, refs, der.diameter_m)
            if why:
                row.status, row.reason = "departs", why
    return SelfTest(scene.name, factor, guarded.dt_s, guarded, unguarded)


# --- report ----------------------------------------------------------------------------------------

RUN_COLUMNS = list(RunRow.__dataclass_fields__)
SCENE_COLUMNS = [
    "scene",
    "corner",
    "particles",
    "layers",
    "water",
    *RANGES,
    "duration_s",
    "dt_auto_s",
    "auto_by",
    "governing",
    "critical_s",
    "margin",
    "passing_f",
    "auto_status",
    "governing_at_failure",
    "passed",
    "failure",
    "wall_s",
]


def _fmt(v: Any) -> Any:
    return f"{v:.6g}" if isinstance(v, float) else v


def write_csvs(results: list[SceneResult], out: Path) -> None:
    with (out / "stability.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(RUN_COLUMNS)
        for r in results:
            for run in r.runs:
                d = asdict(run)
                w.writerow([_fmt(d[c]) for c in RUN_COLUMNS])
    with (out / "stability_scenes.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(SCENE_COLUMNS)
        for r in results:
            d = {**asdict(r), **r.params}
            w.writerow([_fmt(d[c]) for c in SCENE_COLUMNS])


def plot(results: list[SceneResult], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2, ax3) = plt.subplots(1, 3, figsize=(17, 5))
    finite = np.array([r.margin for r in results if math.isfinite(r.margin)])
    top = max(LADDER) * 1.3
    shown = np.array([r.margin if math.isfinite(r.margin) else top for r in results])
    bins = np.geomspace(0.2, top * 1.1, 30)
    for layers in LAYERS:
        sel = [r.layers == layers for r in results]
        ax1.hist(shown[sel], bins=bins, histtype="step", lw=1.5, label=f"{layers} layer(s)")
    ax1.axvline(TARGET_MARGIN, color="r", ls="--", label=f"target >= {TARGET_MARGIN:g}")
    ax1.axvline(1.0, color="k", lw=0.8, label="auto")
    ax1.set_xscale("log")
    ax1.set_xlabel(f"margin = first failing dt / auto (none up to the top: drawn at {top:g})")
    ax1.set_ylabel("scenes")
    ax1.set_title(f"margins of {len(results)} scenes ({len(finite)} with a failure found)")
    ax1.legend(fontsize=8)

    marks = {"unstable": "x", "departs": "o", "error": "s"}
    for r in results:
        if not math.isfinite(r.margin):
            continue
        status = r.failure.split(":", 1)[0]
        ax2.scatter(r.critical_s, r.margin * r.dt_auto_s, marker=marks.get(status, "+"), c=f"C{r.layers - 1}")
    crit = np.array([r.critical_s for r in results])
    x = np.array([crit.min() * 0.7, crit.max() * 1.4])
    ax2.plot(x, x, "k-", lw=0.8, label="failing dt = governing critical step")
    ax2.set_xscale("log")
    ax2.set_yscale("log")
    ax2.set_xlabel("governing critical step, s")
    ax2.set_ylabel("first failing dt, s")
    ax2.set_title("x: a guard stopped it; o: departed from the 0.25 x auto reference")
    ax2.legend(fontsize=8)

    keys = ["youngs_modulus_pa", "diameter_m", "cone_speed_m_s", "restitution"]
    for j, key in enumerate(keys):
        xs = [r.params[key] for r in results]
        lo, hi, scale = RANGES[key]
        u = [(math.log(v / lo) / math.log(hi / lo)) if scale == "log" else (v - lo) / (hi - lo) for v in xs]
        ax3.scatter(np.array(u) + 1.2 * j, shown, s=6, alpha=0.6, c=f"C{j}", label=key)
    ax3.axhline(TARGET_MARGIN, color="r", ls="--")
    ax3.set_yscale("log")
    ax3.set_xticks([0.5 + 1.2 * j for j in range(len(keys))], [k.split("_")[0] for k in keys])
    ax3.set_xlabel("parameter, low to high within its range")
    ax3.set_ylabel("margin")
    ax3.set_title("margin against four of the drawn parameters")
    fig.tight_layout()
    fig.savefig(out / "stability.png", dpi=110)
    plt.close(fig)


def write_md(
    results: list[SceneResult],
    test: SelfTest | None,
    out: Path,
    argv: list[str],
    wall_s: float,
    workers: int,
    commit: str,
    started: str,
) -> str:
    n = len(results)
    auto_ok = sum(r.auto_status == "pass" for r in results)
    above = sum(r.margin >= TARGET_MARGIN for r in results)
    passed = sum(r.passed for r in results)
    margins = np.array([r.margin for r in results])
    finite = margins[np.isfinite(margins)]
    runs = [run for r in results for run in r.runs]
    by_status = {s: sum(run.status == s for run in runs) for s in ("pass", "unstable", "departs", "error")}
    q = np.percentile(margins, [0, 5, 25, 50], method="lower") if n else np.full(4, np.nan)
    cmd = " ".join([".venv/bin/python bench/bench_stability.py", *argv])
    L = [
        '# Stability stress test of dt = "auto"',
        "",
        f"Command: `{cmd}`  ",
        f"Commit {commit}; {machine()}; started {started}; "
        f"{n} scenes, {len(runs)} runs, {wall_s / 60:.1f} min wall with {workers} worker(s), Python "
        f"{platform.python_version()}.",
        "",
        f"**Result: {passed}/{n} scenes pass** (auto passes and margin >= {TARGET_MARGIN:g}). Auto passes in "
        f"{auto_ok}/{n}; margin >= {TARGET_MARGIN:g} in {above}/{n}. Margins: smallest {q[0]:.3g}, 5th "
        f"percentile {q[1]:.3g}, quartile {q[2]:.3g}, median {q[3]:.3g}; {n - len(finite)} scenes never "
        f"failed up to f = {max(LADDER):g} (or dt = 0.1 s). Runs: {by_status['pass']} passed, "
        f"{by_status['unstable']} stopped by a guard, {by_status['departs']} departed from the reference, "
        f"{by_status['error']} failed otherwise.",
        "",
    ]
    if test is not None:
        g, u = test.guarded, test.unguarded
        L += [
            "## The sweep's own test",
            "",
            f"Scene {test.scene} at dt = {test.dt_s:.3g} s ({test.factor:.3g} x auto, 1.5 x its governing "
            f"critical step), a dt known to be unstable: **{'caught' if test.caught else 'NOT caught'}**. "
            f"With the guards: {g.status} ({g.reason[:200]}). With the guards switched off: {u.status} "
            f"({u.reason[:200] or 'completed and matched the reference'}).",
            "",
        ]
    L += [
        "## Method",
        "",
        f"{n} scenes drawn with a fixed seed; one in {CORNER_EVERY} is a corner of the box (every",
        "parameter at one end of its range, layers 1 or 4). Ranges (log-uniform where marked):",
        "",
        "| parameter | low | high | scale |",
        "|---|---|---|---|",
        *(f"| {k} | {lo:g} | {hi:g} | {s} |" for k, (lo, hi, s) in RANGES.items()),
        f"| layers | {LAYERS[0]} | {LAYERS[-1]} | uniform |",
        f"| water | off | on | on in {WATER_ON_FRACTION:.0%} |",
        "",
        f"Each sheet is 8 d wide and holds {PARTICLES_RANGE[0]}-{PARTICLES_RANGE[1]} particles, its front",
        f"{GAP_TO_CONE_D:g} d from the cone; kn = kt = factor x E/d. A run lasts until the cone has",
        f"pushed half a diameter into the ice or {MAX_AUTO_STEPS} auto steps, whichever is shorter.",
        f"Reference: two runs at {REFERENCE_FACTOR:g} x auto, sheet seeds {SEEDS[0]} and {SEEDS[1]}",
        f"(jitter {JITTER_M:g} m). Ladder: f = "
        + ", ".join(f"{f:g}" for f in LADDER)
        + f" x auto, stopping at the first failure, then one bisection where it is at most {BISECT_BELOW:g}.",
        "A run fails when a guard stops it as a numerical instability, or when its broken bonds, highest",
        "particle centre or largest kinetic energy differ from the reference mean by more than",
        f"{SCATTER_K:g} x the reference runs' spread and more than a floor (10 bonds + 25 %, d/4, 50 %).",
        "",
        "## Margins",
        "",
        "| margin | scenes |",
        "|---|---|",
    ]
    edges = [0, 1.0, TARGET_MARGIN, 2, 3, 4, 6, 8, 12, 16, math.inf]
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        k = int(np.sum((margins >= lo) & (margins < hi)))
        L.append(f"| [{lo:g}, {hi:g}) | {k} |")
    L.append(f"| none found | {int(np.sum(~np.isfinite(margins)))} |")
    gov: dict[str, int] = {}
    for r in results:
        if r.governing_at_failure:
            name = r.governing_at_failure.split(" ")[0]
            gov[name] = gov.get(name, 0) + 1
    L += [
        "",
        "![stability](stability.png)",
        "",
        "## What failed, and the bound that governed",
        "",
        "The critical step nearest each scene's first failing dt (by ratio): "
        + ", ".join(f"{k} {v}" for k, v in sorted(gov.items(), key=lambda kv: -kv[1]))
        + ".",
        "",
        "The scenes with the smallest margins:",
        "",
        "| scene | corner | layers | water | d m | E GPa | v m/s | auto s | auto set by | margin "
        "| nearest bound | why |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in sorted(results, key=lambda r: r.margin)[:15]:
        p = r.params
        L.append(
            f"| {r.scene} | {'yes' if r.corner else ''} | {r.layers} | {'on' if r.water else 'off'} | "
            f"{p['diameter_m']:.3g} | {p['youngs_modulus_pa'] / 1e9:.3g} | {p['cone_speed_m_s']:.2f} | "
            f"{r.dt_auto_s:.3g} | {r.auto_by} | {r.margin:.3g} | {r.governing_at_failure} | "
            f"{r.failure[:160].replace('|', '/')} |"
        )
    bad = [r for r in results if not r.passed]
    L += ["", "## Scenes that miss a target", ""]
    L += [f"- {r.scene}: auto {r.auto_status}, margin {r.margin:.3g}; {r.failure[:300]}" for r in bad] or [
        "None."
    ]
    errs = [(r, run) for r in results for run in r.runs if run.status == "error"]
    L += ["", "## Runs that failed for another reason", ""]
    L += [f"- {r.scene} f = {run.factor:.4g}: {run.reason[:300]}" for r, run in errs] or ["None."]
    L += [
        "",
        "Every run: `stability.csv` (one row per scene and dt); every scene's parameters, bounds and",
        "margin: `stability_scenes.csv`.",
        "",
    ]
    text = "\n".join(L)
    (out / "stability.md").write_text(text)
    return text


def _shown_args(argv: list[str]) -> list[str]:
    """The command line for the report without --out (where it ran, not what)."""
    out, skip = [], False
    for a in argv:
        if skip:
            skip = False
        elif a == "--out":
            skip = True
        elif not a.startswith("--out="):
            out.append(a)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenes", type=int, default=500, help="number of random scenes (default 500)")
    ap.add_argument("--seed", type=int, default=23, help="seed of the draw (default 23)")
    ap.add_argument("--workers", type=int, default=2, help="scenes run in parallel (default 2)")
    ap.add_argument("--timeout", type=float, default=600.0, help="wall s per run before it is ended")
    ap.add_argument("--only", nargs="*", default=None, help="run only these scenes (e.g. s003 s017)")
    ap.add_argument("--no-self-test", action="store_true", help="skip the sweep's own test")
    ap.add_argument("--list", action="store_true", help="print the scenes and their auto dt, run nothing")
    ap.add_argument("--out", type=Path, default=REPO / "build" / "bench-stability")
    args = ap.parse_args()

    scenes = draw_scenes(args.scenes, args.seed)
    if args.only:
        scenes = [s for s in scenes if s.name in args.only]
    if args.list:
        for s in scenes:
            der = derive(parse_spec(s.spec))
            print(
                f"{s.name}: layers={s.layers} water={s.water} corner={s.corner} "
                f"d={s.params['diameter_m']:.3g} "
                f"T={s.spec['numerics']['duration_s']:g} auto={der.dt_auto_s:.4g} ({der.dt_auto_by}) "
                f"steps={der.steps}"
            )
        return 0
    t0 = time.monotonic()
    # read before anything is written: the outputs are tracked files, and writing them dirties the tree
    commit, started = git_commit(), datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    args.out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="rubble-stability-") as tmp:
        test = None if args.no_self_test else self_test(scenes[0], Path(tmp), args.timeout)
        if test is not None:
            print(
                f"self-test: {'caught' if test.caught else 'NOT CAUGHT'}: guarded {test.guarded.status}, "
                f"unguarded {test.unguarded.status} ({test.unguarded.reason[:120]})",
                flush=True,
            )
        jobs = [(s, tmp, args.timeout) for s in scenes]
        if args.workers > 1:
            with mp.get_context("spawn").Pool(args.workers) as pool:
                results = pool.map(_worker, jobs, chunksize=1)
        else:
            results = [_worker(j) for j in jobs]
    wall = time.monotonic() - t0
    write_csvs(results, args.out)
    plot(results, args.out)
    text = write_md(results, test, args.out, _shown_args(sys.argv[1:]), wall, args.workers, commit, started)
    print(text.split("## Method")[0])
    print(f"wrote {args.out}/stability.md, stability.csv, stability_scenes.csv, stability.png")
    ok = all(r.passed for r in results) and (test is None or test.caught)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
