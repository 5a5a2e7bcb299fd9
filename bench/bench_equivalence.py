#!/usr/bin/env python3
"""Statistical equivalence after fracture: ensembles of perturbed runs of one scene, setting against
reference, with bootstrap confidence intervals and a verdict per statistic.

Reads finished run folders (``results.h5``, ``summary.json``), one group per setting, given as
``--group LABEL=GLOB`` (the first group is the reference protocol), e.g. folders written by
``rubble run T61 --set sheet.seed=K ... --out RUNS/LABEL/seed_K``; or a setting's rows of an earlier
analysis's ``NAME_runs.csv``, as ``--group LABEL=CSV#SETTING`` (runs whose folders are gone: the
report names the file they came from). Items with one label join into one ensemble: an earlier
analysis's runs extended by new seeds (``--group`` of the stored rows and ``--run`` of the same label
with the new ``--seeds``). Per run, from the first cone
contact (one metrics row before the first non-zero cone force) to the end:

* ``H``: the highest ice rise, max z_max(t) - z_max(0), m;
* ``D``: the deepest ice push-down, z_min(0) - min z_min(t), m (the sheet's initial top and bottom
  centres are the floating levels);
* ``sum_abs_dz``: sum |dz| at the end, m; ``broken_bonds`` at the end; ``fragments`` at the end;
* ``mean_fx``, ``peak_fx``, ``mean_fz``, ``peak_fz``: the cone force's horizontal and vertical
  components over the window, N;
* the regime: a run with D < ``--pushed-under-m`` (0.45 m) pushed no ice under the sheet.

For each setting and statistic: the difference of the ensemble means in % of the reference's mean,
its 95 % bootstrap confidence interval (``--boot`` resamples of each ensemble), and a verdict against
``--target`` (5 % of the reference's mean): **within** (the whole interval inside +-target),
**outside** (the whole interval outside), or **inconclusive** (the interval wider than the band
allows either). The regime counts are compared by Fisher's exact test (p < 0.05: distinguishable).
The band needed for a decision also tells how large the ensembles must be: the N at which the
interval's half-width would be the target, from the measured scatter (``n_needed``).

Writes ``NAME.csv`` (one row per setting and statistic), ``NAME_runs.csv`` (one row per run),
``NAME.md`` and ``NAME.png`` into ``--out`` (default docs/benchmarks; NAME ``--name``, equivalence).

With ``--run LABEL::OVERRIDES`` (repeatable; the first is the reference unless a ``--group`` is given,
which then comes first) the script first runs the ensembles itself: ``rubble run CASE`` once per seed
in ``--seeds`` with the scene's ``--base-set`` overrides, then the setting's (space-separated
PATH=VALUE), into ``--runs DIR/<setting>/seed_K``;
finished folders are kept, so an interrupted call resumes. ``--jobs`` runs go at once (one rank each).

Usage::

    .venv/bin/python bench/bench_equivalence.py --group "dt = 1e-5=RUNS/ref/seed_*" \\
        --group "auto=RUNS/auto/seed_*" [--name equivalence] [--out docs/benchmarks]
    .venv/bin/python bench/bench_equivalence.py --runs build/equivalence --seeds 1-32 --jobs 2 \\
        --run "reference: dt = 1e-5, step::numerics.dt_s=1e-5 numerics.break_test=step" \\
        --run "auto::numerics.dt_s=auto"
"""

from __future__ import annotations

import argparse
import csv
import glob
import json
import math
import re
import shlex
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench.lib.provenance import git_commit, machine  # noqa: E402
from bench.lib.runs import rubble_run  # noqa: E402
from bench.lib.scenes import SMALL_SHEET  # noqa: E402
from bench.lib.tables import write_csv  # noqa: E402

Row = dict[str, Any]

STATS = [
    "H",
    "D",
    "sum_abs_dz",
    "mean_fx",
    "peak_fx",
    "mean_fz",
    "peak_fz",
    "broken_bonds",
    "fragments",
]


@dataclass
class Run:
    folder: str
    values: dict[str, float]
    wall_s: float
    dt_s: float


def read_run(folder: Path) -> Run:
    from engine.loads import first_contact_index
    from engine.results import Results

    summary = json.loads((folder / "summary.json").read_text())
    m = Results(folder / "results.h5").metrics()
    t, fx, fz = m["time"], m["force_x"], m["force_z"]
    zmax, zmin, dz, broken = m["z_max"], m["z_min"], m["sum_abs_dz"], m["broken_bonds"]
    first = first_contact_index(np.column_stack([fx, m["force_y"], fz])) or 0
    w = t >= t[max(first - 1, 0)]
    values = {
        "H": float(zmax[w].max() - zmax[0]),
        "D": float(zmin[0] - zmin[w].min()),
        "sum_abs_dz": float(dz[-1]),
        "mean_fx": float(np.mean(np.abs(fx[w]))),
        "peak_fx": float(np.max(np.abs(fx[w]))),
        "mean_fz": float(np.mean(fz[w])),
        "peak_fz": float(np.max(np.abs(fz[w]))),
        "broken_bonds": float(broken[-1]),
        "fragments": float(summary["final_metrics"].get("fragments", math.nan)),
    }
    return Run(str(folder), values, float(summary["wall_s"]), float(summary["dt_s"]))


def read_stored(csv_path: Path, setting: str) -> list[Run]:
    """The runs of ``setting`` in an earlier analysis's ``NAME_runs.csv`` (one row per run)."""
    with csv_path.open(newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["setting"] == setting]
    return [
        Run(r["folder"], {s: float(r[s]) for s in STATS}, float(r["wall_s"]), float(r["dt_s"])) for r in rows
    ]


def read_group(source: str) -> tuple[list[Run], tuple[str, str] | None]:
    """A group's runs from ``GLOB`` (finished folders) or ``CSV#SETTING`` (stored rows), and where they
    came from when stored: (the CSV's file name, the setting), None for folders."""
    if ".csv#" in source:
        path, _, setting = source.partition(".csv#")
        path += ".csv"
        return read_stored(Path(path), setting), (Path(path).name, setting)
    folders = sorted(Path(p) for p in glob.glob(source) if (Path(p) / "results.h5").is_file())
    return [read_run(f) for f in folders], None


def read_groups(
    items: list[str],
) -> tuple[list[tuple[str, list[Run]]] | None, dict[str, tuple[str, str]]]:
    """The ensembles of ``--group`` items, in their first order; items with one label join into one
    ensemble (an earlier analysis's stored runs extended by new seeds).

    Returns the groups (None where an item matched no runs) and, per label not only run by this call,
    where its runs came from: (the runs CSV's name, the setting) for one earlier analysis, or
    ("32 read from X (setting 'S') + 64 run by this call", "") for several sources.
    """
    merged: dict[str, list[Run]] = {}
    wheres: dict[str, list[tuple[str, str] | None]] = {}
    sources: dict[str, list[str]] = {}
    for item in items:
        # LABEL=GLOB, or LABEL=CSV#SETTING (a label and a setting may hold "=" themselves)
        head, hash_, setting = item.partition(".csv#")
        label, _, source = head.rpartition("=")
        source += f".csv#{setting}" if hash_ else ""
        runs, where = read_group(source)
        if not runs:
            print(f"no finished runs match {source!r}", file=sys.stderr)
            return None, {}
        merged.setdefault(label, []).extend(runs)
        wheres.setdefault(label, []).append(where)
        line = (
            f"{len(runs)} read from {where[0]} (setting {where[1]!r})"
            if where
            else f"{len(runs)} run by this call"
        )
        sources.setdefault(label, []).append(line)
    stored: dict[str, tuple[str, str]] = {}
    for label, got in wheres.items():
        if len(got) > 1:  # runs of several sources: their walls are not one call's
            stored[label] = (" + ".join(sources[label]), "")
        elif got[0] is not None:
            stored[label] = got[0]
    return list(merged.items()), stored


def same_source(stored: dict[str, tuple[str, str]], label: str, ref_label: str) -> bool:
    """Whether a setting's runs and the reference's were made together (both by this call, or both
    read from one earlier runs CSV), so that their wall times compare."""

    def source(x: str) -> str:
        return stored[x][0] if x in stored else ""

    return source(label) == source(ref_label)


def boot_diff(
    ref: np.ndarray, got: np.ndarray, n: int, rng: np.random.Generator
) -> tuple[float, float, float]:
    """Difference of means in % of the reference mean, and its 95 % bootstrap interval."""
    base = float(np.mean(ref))
    if base == 0:
        return math.nan, math.nan, math.nan
    r = rng.choice(ref, size=(n, ref.size)).mean(axis=1)
    g = rng.choice(got, size=(n, got.size)).mean(axis=1)
    diffs = 100.0 * (g - r) / base
    lo, hi = np.percentile(diffs, [2.5, 97.5])
    return 100.0 * (float(np.mean(got)) - base) / base, float(lo), float(hi)


def verdict(lo: float, hi: float, target_pct: float) -> str:
    if -target_pct <= lo and hi <= target_pct:
        return "within"
    if lo > target_pct or hi < -target_pct:
        return "outside"
    return "inconclusive"


def n_needed(ref: np.ndarray, got: np.ndarray, target_pct: float) -> int:
    """Members per ensemble for a 95 % half-width of the target, from the measured scatter."""
    base = abs(float(np.mean(ref)))
    var = float(np.var(ref, ddof=1) + np.var(got, ddof=1))
    if base == 0 or not math.isfinite(var):
        return 0
    return math.ceil(var * (1.96 * 100.0 / (target_pct * base)) ** 2)


DEFAULT_BASE = SMALL_SHEET
"""The small-sheet scene of issue 23 (bench.lib.scenes)."""


def parse_seeds(text: str) -> list[int]:
    """``"1-32"`` or ``"1,4,7-9"`` -> the seeds."""
    seeds: list[int] = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        seeds += list(range(int(lo), int(hi or lo) + 1))
    return seeds


def slug(label: str) -> str:
    return re.sub(r"[^A-Za-z0-9.]+", "_", label).strip("_")


def run_ensembles(args: argparse.Namespace) -> list[str]:
    """Run every ``--run`` setting for every seed (finished folders kept); the ``--group`` items."""
    jobs: list[list[str]] = []
    groups: list[str] = []
    settings = []
    for item in args.run:
        label, sep, overrides = item.partition("::")
        if not sep:
            raise SystemExit(f"--run {item!r}: expected LABEL::PATH=VALUE ...")
        folder = args.runs / slug(label)
        groups.append(f"{label}={folder}/seed_*")
        settings.append((folder, overrides))
    # seed by seed, every setting in turn: a run cut short still leaves balanced ensembles
    for seed in parse_seeds(args.seeds):
        for folder, overrides in settings:
            out = folder / f"seed_{seed}"
            if (out / "results.h5").is_file() and (out / "summary.json").is_file():
                continue
            jobs.append(rubble_run(args.case, args.duration, [*args.base_set, *overrides.split()], seed, out))

    def one(cmd: list[str]) -> None:
        out = Path(cmd[cmd.index("--out") + 1])
        if out.exists():  # an interrupted run: start it again from nothing
            shutil.rmtree(out)
        res = subprocess.run(cmd, capture_output=True, text=True)
        status = "ok" if res.returncode == 0 else f"failed ({res.returncode}): {res.stderr.strip()[-300:]}"
        print(f"equivalence: {out} {status}", flush=True)

    print(f"equivalence: {len(jobs)} runs to do, {args.jobs} at a time", flush=True)
    with ThreadPoolExecutor(max_workers=args.jobs) as pool:
        list(pool.map(one, jobs))
    return groups


def apply_ladder(rows: list[Row], labels: list[str]) -> None:
    """A setting "within" on a statistic where a finer step of its ladder is not becomes inconclusive.

    A time-step error that is resolved falls as dt falls; a coarser step that passes where a finer one
    fails shows the comparison measuring scatter, not the step's error.
    """
    for stat in STATS:
        finer_failed = ""
        for label in labels:
            row = next((r for r in rows if r["setting"] == label and r["statistic"] == stat), None)
            if row is None:
                continue
            if row["verdict"] == "within" and finer_failed:
                row["verdict"] = "inconclusive"
                row["note"] = f"within, but {finer_failed} is not"
            elif row["verdict"] != "within" and not finer_failed:
                finer_failed = label


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--group", action="append", default=[], help="LABEL=GLOB of run folders")
    ap.add_argument("--run", action="append", default=[], help="LABEL::PATH=VALUE ... : run it first")
    ap.add_argument("--runs", type=Path, default=REPO / "build" / "equivalence", help="run folders")
    ap.add_argument("--case", default="T61", help="the preset the scene starts from (default T61)")
    ap.add_argument("--base-set", action="append", default=None, help="the scene's overrides")
    ap.add_argument("--seeds", default="1-32", help="sheet.seed values, e.g. 1-32")
    ap.add_argument("--duration", type=float, default=6.0, help="simulated s per run")
    ap.add_argument("--jobs", type=int, default=2, help="runs at once")
    ap.add_argument(
        "--ladder",
        action="append",
        default=[],
        help="LABEL|LABEL|... settings that differ only in dt, finest first: a coarser one that passes "
        "where a finer one does not is inconclusive, not within",
    )
    ap.add_argument("--scene", default="", help="one line on the scene, for the report")
    ap.add_argument("--pushed-under-m", type=float, default=0.45)
    ap.add_argument("--target", type=float, default=5.0, help="%% of the reference's mean")
    ap.add_argument("--boot", type=int, default=10_000)
    ap.add_argument("--name", default="equivalence")
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "benchmarks")
    args = ap.parse_args(argv)
    from scipy.stats import fisher_exact

    # read before anything is written: the outputs are tracked files, and writing them dirties the tree
    args.commit, args.started = git_commit(), datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")

    if args.base_set is None:
        args.base_set = list(DEFAULT_BASE)
    if args.run:
        args.group = [*args.group, *run_ensembles(args)]
    if not args.group:
        ap.error("give --run or --group")

    groups, args.stored = read_groups(args.group)
    if groups is None:
        return 2
    rng = np.random.default_rng(1)
    ref_label, ref_runs = groups[0]
    rows = []
    ref_under = sum(r.values["D"] < args.pushed_under_m for r in ref_runs)
    for label, runs in groups[1:]:
        under = sum(r.values["D"] < args.pushed_under_m for r in runs)
        _, p_regime = fisher_exact([[ref_under, len(ref_runs) - ref_under], [under, len(runs) - under]])
        for stat in STATS:
            ref = np.array([r.values[stat] for r in ref_runs])
            got = np.array([r.values[stat] for r in runs])
            diff, lo, hi = boot_diff(ref, got, args.boot, rng)
            rows.append(
                {
                    "setting": label,
                    "statistic": stat,
                    "n": len(runs),
                    "n_ref": len(ref_runs),
                    "ref_mean": float(np.mean(ref)),
                    "mean": float(np.mean(got)),
                    "diff_pct": diff,
                    "ci_lo_pct": lo,
                    "ci_hi_pct": hi,
                    "verdict": verdict(lo, hi, args.target),
                    "note": "",
                    "n_needed": n_needed(ref, got, args.target),
                    "pushed_none": under,
                    "pushed_none_ref": ref_under,
                    "regime_p": float(p_regime),
                    "wall_s_mean": float(np.mean([r.wall_s for r in runs])),
                    "wall_s_mean_ref": float(np.mean([r.wall_s for r in ref_runs])),
                    # the walls compare only where both ensembles ran in the same call, interleaved
                    "walls_side_by_side": same_source(args.stored, label, ref_label),
                    "dt_s": runs[0].dt_s,
                }
            )
    for ladder in args.ladder:
        apply_ladder(rows, [x.strip() for x in ladder.split("|")])
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(args.out / f"{args.name}.csv", rows, float_format=".6g")
    with (args.out / f"{args.name}_runs.csv").open("w", newline="") as f:
        out = csv.writer(f)
        out.writerow(["setting", "folder", "dt_s", "wall_s", *STATS])
        for label, runs in groups:
            for r in runs:
                out.writerow([label, r.folder, f"{r.dt_s:.6g}", f"{r.wall_s:.2f}"]
                           + [f"{r.values[s]:.6g}" for s in STATS])  # fmt: skip
    plot(rows, groups, args)
    md = report(rows, groups, args, ref_under)
    (args.out / f"{args.name}.md").write_text(md)
    print(md)
    return 0


def plot(rows: list[Row], groups: list[tuple[str, list[Run]]], args: argparse.Namespace) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    settings = [label for label, _ in groups[1:]]
    fig, ax = plt.subplots(figsize=(9, 0.5 + 0.9 * len(STATS)))
    for i, stat in enumerate(STATS):
        for j, label in enumerate(settings):
            row = next(r for r in rows if r["statistic"] == stat and r["setting"] == label)
            y = i + (j - (len(settings) - 1) / 2) * 0.8 / max(len(settings), 1)
            lo, hi, mid = float(row["ci_lo_pct"]), float(row["ci_hi_pct"]), float(row["diff_pct"])
            ax.errorbar(mid, y, xerr=[[mid - lo], [hi - mid]], fmt="o", color=f"C{j}", capsize=3,
                        label=label if i == 0 else None)  # fmt: skip
    ax.axvspan(-args.target, args.target, color="green", alpha=0.1, label=f"+-{args.target:g} %")
    ax.axvline(0, color="k", lw=0.5)
    ax.set_yticks(range(len(STATS)), STATS)
    ax.invert_yaxis()
    ax.set_xlabel(f"difference of ensemble means, % of the reference's ({groups[0][0]}), 95 % bootstrap CI")
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(True, axis="x", lw=0.3)
    fig.tight_layout()
    fig.savefig(args.out / f"{args.name}.png", dpi=110)
    plt.close(fig)


def report(
    rows: list[Row],
    groups: list[tuple[str, list[Run]]],
    args: argparse.Namespace,
    ref_under: int,
) -> str:
    cmd = shlex.join([".venv/bin/python", "bench/bench_equivalence.py", *(sys.argv[1:])])
    ref_label, ref_runs = groups[0]
    L = [
        f"# Statistical equivalence after fracture ({args.name})",
        "",
        f"Command: `{cmd}`  ",
        f"Commit {args.commit}; {machine()}; analysed {args.started}.",
        "",
        (args.scene + " ") if args.scene else "",
        f"Reference: {ref_label}, N = {len(ref_runs)}; {ref_under} of them pushed no ice under "
        f"(D < {args.pushed_under_m:g} m). Differences of ensemble means in % of the reference's, 95 % "
        f"bootstrap CI; verdict against +-{args.target:g} %: within, outside, or inconclusive (the "
        "interval too wide to decide; `N needed`: members per ensemble for a decision at the measured "
        "scatter).",
        "",
        "| setting | N | no push-under (Fisher p) | statistic | difference | 95 % CI | verdict | N needed |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        L.append(
            f"| {row['setting']} | {row['n']} | {row['pushed_none']} / {row['n']} "
            f"(p = {row['regime_p']:.2g}) | {row['statistic']} | {row['diff_pct']:+.1f} % "
            f"| [{row['ci_lo_pct']:+.1f}, {row['ci_hi_pct']:+.1f}] | {row['verdict']}"
            + (f" ({row['note']})" if row["note"] else "")
            + f" | {row['n_needed']} |"
        )
    L += ["", "Wall time per run (mean):", ""]
    for label, runs in groups:
        stored = args.stored.get(label)
        L.append(
            f"- {label}: {np.mean([r.wall_s for r in runs]):.1f} s (dt = {runs[0].dt_s:.3g} s)"
            + (
                f"; runs of an earlier analysis, read from {stored[0]}, setting {stored[1]!r}"
                if stored and stored[1]
                else (f"; {stored[0]}" if stored else "")
            )
            + (
                ""
                if same_source(args.stored, label, ref_label)
                else "; not run beside the reference: compare walls with bench_speed.py"
            )  # fmt: skip
        )
    L += ["", f"![equivalence]({args.name}.png)", ""]
    return "\n".join(L) + "\n"


if __name__ == "__main__":
    raise SystemExit(main())
