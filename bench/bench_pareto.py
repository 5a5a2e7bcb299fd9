#!/usr/bin/env python3
"""Error against cost, one point per setting: the Pareto picture of the time step and the speed options.

Reads what the accuracy benchmarks wrote (nothing is run here):

* ``convergence_step.csv``, ``convergence_midstep.csv`` (bench_convergence.py): the dt ladder's
  **deterministic** error, before fracture turns chaotic, of each break test;
* ``convergence_options.csv`` (bench_convergence.py ``--variant``): the speed options at auto
  (mixed precision, the lattice gap, the far field) against the same reference;
* ``equivalence.csv`` (bench_equivalence.py): the **statistical** error after fracture, ensemble
  against the reference protocol's ensemble.

The deterministic error of a run is the largest of the metrics that the ladder resolves
(:data:`DETERMINISTIC`); the statistical error of a setting is the largest |difference of ensemble
means| over the heights and forces (the bond counts apart), with the far end of its 95 % interval.
Cost is the wall time of one run on one rank relative to the dt = 1e-5 s run of the same benchmark:
the equivalence ensembles ran interleaved, seed by seed, so their ratio is a side-by-side one; the
convergence runs ran one after another on a loaded host, so theirs is rough.

Writes ``pareto.md`` and ``pareto.png`` into ``--out`` (default docs/benchmarks); with ``--readme``
also one short line per setting in README.md between ``<!-- settings:start -->`` and
``<!-- settings:end -->``; ``--check`` exits 1 where README's lines are not these (the test).

Usage::

    .venv/bin/python bench/bench_pareto.py [--readme | --check]
"""

from __future__ import annotations

import argparse
import csv
import math
import statistics
import sys
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BENCH = REPO / "docs" / "benchmarks"
START, END = "<!-- settings:start -->", "<!-- settings:end -->"

DETERMINISTIC = ("t_first_break", "t_breaks_K", "break_state_bias")
"""The metrics of docs/benchmarks/convergence.md that fall as dt falls: the first break's and the first
K breaks' times, and how far past its strength a bond is removed. The force, deflection and peak-ratio
errors over the 0.5 s after contact are left out of the error: that window already holds dozens of
breaks, after which runs at different dt follow different cascades (chaotic drift, and for the peak
ratio also the frames' sampling of it), so they do not fall with dt. The deflection is reported beside
the options, where it shows what an option changes (the far field holds the sheet)."""

REFERENCE_DT_S = 1e-5


def _rows(path: Path) -> list[dict[str, str]]:
    if not path.is_file():
        return []
    with path.open() as f:
        return list(csv.DictReader(f))


@dataclass
class Deterministic:
    label: str
    dt_s: float
    error: float  # the largest of DETERMINISTIC, relative
    worst: str  # which metric
    cost: float  # wall time / the reference protocol's run in the same benchmark
    deflection: float  # deflection_pre: the sheet's deflection over the 0.5 s after contact


def deterministic(path: Path, family: str) -> list[Deterministic]:
    """One point per dt (or option) of a convergence CSV; cost relative to its dt = 1e-5 s run."""
    rows = _rows(path)
    if not rows:
        return []
    keys = list(dict.fromkeys(r["dt"] for r in rows))
    ref_wall = next(
        (
            float(r["wall_s"])
            for r in rows
            if math.isclose(float(r["dt_s"]), REFERENCE_DT_S) and not r.get("variant")
        ),
        math.nan,
    )
    out = []
    for key in keys:
        mine = {r["metric"]: r for r in rows if r["dt"] == key}
        errs = {m: abs(float(mine[m]["error"])) for m in DETERMINISTIC if m in mine}
        worst = max(errs, key=lambda m: errs[m])
        first = next(iter(mine.values()))
        label = key if first.get("variant") else f"{family}, dt = {float(first['dt_s']):.3g} s"
        if key == "auto" and not first.get("variant"):
            label = f"{family}, auto ({float(first['dt_s']):.3g} s)"
        cost = float(first["wall_s"]) / ref_wall
        deflection = float(mine["deflection_pre"]["error"]) if "deflection_pre" in mine else math.nan
        out.append(Deterministic(label, float(first["dt_s"]), errs[worst], worst, cost, deflection))
    return out


COUNTS = ("broken_bonds", "fragments")
"""Statistics that are counts of a cascade: their scatter is the largest (docs/benchmarks/equivalence.md
gives the N a decision would need), so the lines report them apart from the heights and forces."""


@dataclass
class Statistical:
    label: str
    dt_s: float
    n: int
    n_ref: int
    worst: str  # the height or force statistic with the largest |difference|
    diff_pct: float
    ci_lo_pct: float
    ci_hi_pct: float
    far_pct: float  # the largest |CI end| over those statistics
    counts: str  # the bond counts' differences, as text
    speedup: float  # reference's mean wall per run / this setting's (nan: not measured side by side)
    speed_from: str  # where the speed-up comes from: "" (the ensembles) or a speed_*.md
    regime: str  # "a / N (p = ...)"
    pushed_none: int  # runs where no ice was pushed under the sheet
    pushed_none_ref: int  # the same in the reference protocol's ensemble
    verdicts: dict[str, int]


def side_by_side_speedups(folder: Path) -> dict[str, tuple[float, str]]:
    """From bench_speed.py's ``speed_*.csv`` whose yardstick is the reference protocol: setting label ->
    (median over the pairs of reference wall / setting wall, the report's file name)."""
    out: dict[str, tuple[float, str]] = {}
    for path in sorted(folder.glob("speed_*.csv")):
        rows = _rows(path)
        labels = list(dict.fromkeys(r["setting"] for r in rows))
        if len(labels) != 2 or not labels[1].startswith("reference"):
            continue
        a, b = ([float(r["wall_s"]) for r in rows if r["setting"] == x] for x in labels)
        ratios = [wb / wa for wa, wb in zip(a, b, strict=True)]
        out[labels[0]] = (statistics.median(ratios), path.with_suffix(".md").name)
    return out


def statistical(path: Path) -> list[Statistical]:
    rows = _rows(path)
    speeds = side_by_side_speedups(path.parent)
    out = []
    for label in dict.fromkeys(r["setting"] for r in rows):
        mine = [r for r in rows if r["setting"] == label]
        shapes = [r for r in mine if r["statistic"] not in COUNTS]
        worst = max(shapes, key=lambda r: abs(float(r["diff_pct"])))
        far = max(max(abs(float(r["ci_lo_pct"])), abs(float(r["ci_hi_pct"]))) for r in shapes)
        counts = "; ".join(
            f"{r['statistic'].replace('_', ' ')} {float(r['diff_pct']):+.0f} % "
            f"[{float(r['ci_lo_pct']):+.0f}, {float(r['ci_hi_pct']):+.0f}]"
            for r in mine
            if r["statistic"] in COUNTS
        )
        verdicts: dict[str, int] = {}
        for r in mine:
            verdicts[r["verdict"]] = verdicts.get(r["verdict"], 0) + 1
        p = float(worst["regime_p"])
        # the ensembles' walls where both ran together; else a side-by-side timing, if there is one
        speed, speed_from = float(worst["wall_s_mean_ref"]) / float(worst["wall_s_mean"]), ""
        if worst.get("walls_side_by_side", "True") != "True":
            speed, speed_from = speeds.get(label, (math.nan, ""))
        out.append(
            Statistical(
                label=label,
                dt_s=float(worst["dt_s"]),
                n=int(worst["n"]),
                n_ref=int(worst["n_ref"]),
                worst=worst["statistic"],
                diff_pct=float(worst["diff_pct"]),
                ci_lo_pct=float(worst["ci_lo_pct"]),
                ci_hi_pct=float(worst["ci_hi_pct"]),
                far_pct=far,
                counts=counts,
                speedup=speed,
                speed_from=speed_from,
                regime=f"no push-under in {worst['pushed_none']} of {worst['n']} runs "
                f"(reference {worst['pushed_none_ref']}; p = {p:.2g})",
                pushed_none=int(worst["pushed_none"]),
                pushed_none_ref=int(worst["pushed_none_ref"]),
                verdicts=verdicts,
            )
        )
    return out


def speed_text(s: Statistical) -> str:
    """The sentence's end: how much faster than the reference protocol, and from what."""
    if math.isnan(s.speedup):
        return "speed not measured side by side."
    return f"**{s.speedup:.3g}x faster**" + (f" (side by side, {s.speed_from})." if s.speed_from else ".")


def lines(det: list[Deterministic], stat: list[Statistical]) -> list[str]:
    """One sentence per setting, for README and pareto.md."""
    out = []
    for s in sorted(stat, key=lambda s: "(the default)" not in s.label):  # the default first
        v = ", ".join(f"{n} {k}" for k, n in sorted(s.verdicts.items()))
        out.append(
            f"  - **{s.label}** ({s.dt_s:.3g} s): largest height or force difference from the reference "
            f"protocol {s.diff_pct:+.1f} % ({s.worst}, 95 % CI {s.ci_lo_pct:+.1f} to {s.ci_hi_pct:+.1f} %) "
            f"on a 30 m sheet, N = {s.n} vs {s.n_ref}; {s.counts}; "
            f"{s.regime}; verdicts at 5 %: {v}; " + speed_text(s)
        )
    base = next((d for d in det if d.label.startswith("midstep, auto")), None)
    for d in det:
        if d is base:
            continue
        against = (
            f" (auto without it: {100 * base.error:.2g} % and {100 * base.deflection:.2g} %)" if base else ""
        )
        out.append(
            f"  - **{d.label}** at auto: error before fracture turns chaotic {100 * d.error:.2g} % "
            f"({d.worst}), "
            f"sheet deflection over 0.5 s after contact {100 * d.deflection:.2g} %{against}; "
            f"{d.cost:.2f}x the run time at 1e-5 s (rough); "
            + next(
                (
                    f"its ensemble after fracture: **{e.label}** above."
                    for e in stat
                    if e.label.startswith(d.label)
                ),
                "no ensemble after fracture yet.",
            )
        )
    return out


def readme_lines(stat: list[Statistical]) -> list[str]:
    """One short line per setting, for README (the full sentences are pareto.md's): the largest
    height or force difference from the reference protocol with its 95 % interval, the runs where no
    ice was pushed under, and the speed."""
    out = []
    for s in sorted(stat, key=lambda s: "(the default)" not in s.label):  # the default first
        pushed = f"no push-under in {s.pushed_none} of {s.n} runs (reference {s.pushed_none_ref})"
        speed = f"{s.speedup:.3g}x faster" if not math.isnan(s.speedup) else "speed not measured"
        out.append(
            f"- **{s.label}** ({s.dt_s:.3g} s): {s.diff_pct:+.1f} % ({s.worst}, 95 % CI "
            f"{s.ci_lo_pct:+.1f} to {s.ci_hi_pct:+.1f} %), {pushed}; **{speed}**"
        )
    return out


def plot(det: dict[str, list[Deterministic]], stat: list[Statistical], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(14, 5.5))
    for j, (family, pts) in enumerate(det.items()):
        ladder = sorted((p for p in pts if p.label.startswith(family + ",")), key=lambda p: p.dt_s)
        others = [p for p in pts if not p.label.startswith(family + ",")]
        if ladder:
            ax1.loglog([p.cost for p in ladder], [p.error for p in ladder], "o-", c=f"C{j}",
                       label=f"dt ladder, {family} test")  # fmt: skip
            for p in ladder:
                ax1.annotate(
                    f"{p.dt_s:.2g}", (p.cost, p.error), fontsize=7, xytext=(3, 3), textcoords="offset points"
                )
        for k, p in enumerate(others):
            ax1.loglog(p.cost, p.error, "s", c=f"C{k + 3}", ms=8, label=p.label)
    ax1.axhline(0.01, color="grey", lw=0.5, ls=":")
    ax1.set_xlabel("wall time per run / the dt = 1e-5 s run's (sequential runs: rough)")
    ax1.set_ylabel("deterministic error (largest of " + ", ".join(DETERMINISTIC) + ")")
    ax1.set_title("before fracture turns chaotic (convergence*.csv)")
    ax1.legend(fontsize=7)
    ax1.grid(True, which="both", lw=0.3)
    for k, s in enumerate(stat):
        cost = 1.0 / s.speedup
        ax2.errorbar(cost, abs(s.diff_pct), yerr=[[0], [s.far_pct - abs(s.diff_pct)]], fmt="o", c=f"C{k}",
                     capsize=3, label=f"{s.label} (N = {s.n})")  # fmt: skip
    ax2.axhline(5.0, color="green", lw=0.8, ls="--", label="5 % target")
    ax2.set_xscale("log")
    ax2.set_xlabel("wall time per run / the reference protocol's (dt = 1e-5 s, step; side by side)")
    ax2.set_ylabel("heights and forces: largest |difference|, % (bar: to the farthest 95 % CI end)")
    ax2.set_title("after fracture, ensemble against ensemble (equivalence.csv)")
    ax2.legend(fontsize=7)
    ax2.grid(True, which="both", lw=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bench", type=Path, default=BENCH, help="where the CSVs are")
    ap.add_argument("--out", type=Path, default=BENCH)
    ap.add_argument("--readme", action="store_true", help="rewrite README's lines per setting")
    ap.add_argument("--check", action="store_true", help="exit 1 if README's lines are not these")
    args = ap.parse_args(argv)
    det = {
        "step": deterministic(args.bench / "convergence_step.csv", "step"),
        "midstep": deterministic(args.bench / "convergence_midstep.csv", "midstep")
        + [
            p
            for p in deterministic(args.bench / "convergence_options.csv", "midstep")
            if not p.label.startswith("midstep,")
        ],
    }
    stat = statistical(args.bench / "equivalence.csv")
    options = deterministic(args.bench / "convergence_options.csv", "midstep")
    options = [p for p in options if not p.label.startswith("midstep, dt")]
    text = lines(options, stat)
    block = f"{START}\n" + "\n".join(readme_lines(stat)) + f"\n{END}"
    readme = REPO / "README.md"
    if args.check:
        got = readme.read_text()
        if block not in got:
            print(
                "README's lines per setting are not bench_pareto.py's: run it with --readme", file=sys.stderr
            )
            return 1
        return 0
    args.out.mkdir(parents=True, exist_ok=True)
    plot(det, stat, args.out / "pareto.png")
    md = [
        "# Error against cost, per setting",
        "",
        "Generated by `.venv/bin/python bench/bench_pareto.py` from the CSVs of",
        "[convergence.md](convergence.md) (deterministic error, before fracture turns chaotic: the largest "
        "of " + ", ".join(f"`{m}`" for m in DETERMINISTIC) + ") and [equivalence.md](equivalence.md) "
        "(statistical error after fracture; heights and forces apart from the bond counts). Cost: wall "
        "time of one run on one rank relative to the dt = 1e-5 s run of the same benchmark (side by side "
        "in the ensembles; one after another, so rough, in the convergence runs). The commits, commands "
        "and machines are in those reports.",
        "",
        "![pareto](pareto.png)",
        "",
        "## One line per setting",
        "",
        *text,
        "",
        "## Deterministic error per run",
        "",
        "| setting | dt, s | error | largest in | deflection_pre | cost |",
        "|---|---|---|---|---|---|",
        *(
            f"| {p.label} | {p.dt_s:.3g} | {100 * p.error:.2g} % | {p.worst} | {100 * p.deflection:.2g} % "
            f"| {p.cost:.3g} |"
            for pts in det.values()
            for p in pts
        ),
        "",
    ]
    (args.out / "pareto.md").write_text("\n".join(md))
    if args.readme:
        got = readme.read_text()
        if START not in got or END not in got:
            print(f"README.md has no {START} ... {END} block", file=sys.stderr)
            return 2
        head, rest = got.split(START, 1)
        readme.write_text(head + block + rest.split(END, 1)[1])
    print("\n".join(text))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
