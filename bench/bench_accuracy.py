#!/usr/bin/env python3
"""Run time vs error: one T61-like scene at several time steps against the reference's protocol, as
ensembles of perturbed runs.

The scene is the reference's T61 (1-layer bonded sheet, d = 1 m, sigma_max = tau_max = 9e4 Pa, kn = kt =
E/d, the 52/78 deg cone, water) on a shorter sheet (``--length-m``, default 40 m x 50 m, about 2,300
particles) that starts ``--gap-m`` (0.5 m) from the cone, so the first contact and the first fractures
fall inside a short window (``--window-s`` of simulated time, default 10 s).

Settings: the reference protocol (dt = 1e-5 s), one per ``--dts`` value (numbers or ``auto``) and any
``--variant LABEL:PATH=VALUE[,PATH=VALUE...]`` applied on top of the reference's spec. Fracture is
chaotic, so every setting, the reference protocol included, is run as an **ensemble** of
``--ensemble`` N runs whose initial positions are perturbed (``sheet.jitter_m`` = ``--jitter-m``,
``sheet.seed`` = 1..N; seed k is the same perturbation in every setting), and ensembles are compared,
not single trajectories. ``--ensemble 1`` is the single-run mode: one perturbed run per setting, no
noise floor (the tolerance is the target alone).

Statistics: the series of ``/metrics`` (z_max, z_min, sum|dz|, the horizontal cone force
|F_h| = sqrt(F_x^2 + F_y^2)) are cut into windows of ``--stat-window-s`` starting at the reference's
first contact (first non-zero cone force); in each window the mean and the peak (the max; the min for
z_min); also one whole window from first contact to the end of the last window, and the time of the
first bond break. For each statistic and window: the ensemble mean and its standard error
SE = std(ddof=1) / sqrt(N) over the members. The error of a setting is
|mean - reference mean| / range, the range being the reference members' mean range (max - min) of
the metric from first contact to the end of the last window (the time of first break is normalised
by d / v_cone instead, 2 s for T61); its noise floor is 2 sqrt(SE^2 + SE_ref^2) / range, the 95 % band
of the difference of two ensemble means. A setting is "within the noise floor" when in every window
every error is at most max(noise floor, ``--target``), the 5 % target of the issue. The reported error
of a statistic is its largest over the windows, its noise floor the largest over the windows.

``--jobs`` J runs J simulations at once (one rank each), the longest first. Their wall times then
share the machine, so the CPU time of the solver processes is the primary measure of cost (and of the
speed-up) when J > 1; with J = 1 the runs go one after another, seed by seed, and wall time is primary.

A time step the guards find unstable ("numerical instability: ...") is recorded as such, with the wall
time until the guard stopped it; a setting with any such member is reported unstable. The driver is
copied once to the work folder before the first run (others may rebuild build/native while the
benchmark runs) and its sha256 is reported.

Writes ``accuracy.csv`` (one row per setting), ``accuracy_runs.csv`` (one row per run),
``accuracy.md`` and ``accuracy.png`` (error vs wall and CPU time, with the Pareto fronts) into
``--out`` (default docs/benchmarks). Run folders go under ``--work`` (default
/tmp/rubble-bench-accuracy), one per setting and seed; ``--reuse`` takes a finished run's record from
there instead of running it again (same spec only, so the seed is part of the key).

Usage::

    .venv/bin/python bench/bench_accuracy.py [--window-s 10] [--length-m 40] [--ensemble 4] [--jobs 2]
        [--dts 2e-5 5e-5 1e-4 2e-4 auto] [--variant LABEL:PATH=VALUE,...] [--out docs/benchmarks] [--reuse]
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import math
import multiprocessing
import os
import re
import resource
import shlex
import shutil
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench.lib.provenance import cpu_model, git_commit, load_average  # noqa: E402
from bench.lib.series import last_metrics_time  # noqa: E402
from engine import guards, native  # noqa: E402
from engine.presets import REFERENCE_DT_S, preset  # noqa: E402
from engine.run import RunError, run_case  # noqa: E402
from engine.spec import CaseSpec, apply_overrides, canonical_json, derive  # noqa: E402

METRICS = ("z_max", "z_min", "sum_abs_dz", "force_h")
METRIC_LABELS = {"z_max": "z_max", "z_min": "z_min", "sum_abs_dz": "Σ\\|dz\\|", "force_h": "F_h"}
STATS = ("mean", "peak")
STATUS_TEXT = {"ok": "ok", "unstable": "unstable (stopped by the guard)", "failed": "failed"}
WINDOW_KEYS = [f"{m}_{s}" for m in METRICS for s in STATS]
ERROR_KEYS = [*WINDOW_KEYS, "t_break"]
KEY_LABELS = {k: f"{METRIC_LABELS[k.rsplit('_', 1)[0]]} {k.rsplit('_', 1)[1]}" for k in WINDOW_KEYS}
KEY_LABELS["t_break"] = "t break"


# --- runs ------------------------------------------------------------------------------------------


@dataclass
class Setting:
    label: str
    kind: str  # reference | dt | variant
    overrides: list[str]


@dataclass
class Record:
    """One run: a setting with one seed."""

    label: str
    kind: str
    seed: int
    overrides: list[str]
    dt_s: float
    steps: int
    status: str  # ok | unstable | failed
    message: str
    wall_s: float
    cpu_s: float
    results: str | None
    particles: int = 0
    bonds: int = 0
    stopped_at_s: float | None = None
    driver_sha: str = ""
    t_break_s: float = math.nan
    broken_bonds_end: float = math.nan


def base_spec(args: argparse.Namespace) -> CaseSpec:
    """T61 on a shorter sheet, ``window_s`` long, close to the cone, one rank, no bond frames."""
    return apply_overrides(
        preset("T61"),
        [
            f"name=bench-accuracy-L{args.length_m:g}",
            f"sheet.length_m={args.length_m}",
            f"sheet.width_m={args.width_m}",
            f"sheet.gap_to_cone_m={args.gap_m}",
            f"numerics.duration_s={args.window_s}",
            "numerics.ranks=1",
            f"numerics.output_interval_s={args.output_interval_s}",
            "outputs.bond_frames=false",
        ],
    )


def dt_label(value: str) -> str:
    return "dt = auto" if value == "auto" else f"dt = {float(value):.0e}"


def settings_for(args: argparse.Namespace) -> list[Setting]:
    """The reference protocol first, then the dts and the variants."""
    out = [Setting(f"reference (dt = {REFERENCE_DT_S:.0e})", "reference", [])]
    out += [Setting(dt_label(v), "dt", [f"numerics.dt_s={v}"]) for v in args.dts]
    for item in args.variant:
        label, _, text = item.partition(":")
        out.append(Setting(label.strip(), "variant", [o.strip() for o in text.split(",") if o.strip()]))
    return out


def member_overrides(setting: Setting, seed: int, jitter_m: float) -> list[str]:
    return [*setting.overrides, f"sheet.jitter_m={jitter_m}", f"sheet.seed={seed}"]


def folder_name(label: str) -> str:
    keep = "".join(c if c.isalnum() or c in "-_." else "_" for c in label)
    return "_".join(filter(None, keep.split("_")))


def same_case(old: Any, new: Any) -> bool:
    """Whether a stored spec (``old``) is the case ``new``: every field it has is equal in ``new``
    (fields the engine added since, with their defaults, do not count)."""
    if isinstance(old, dict):
        return isinstance(new, dict) and all(k in new and same_case(v, new[k]) for k, v in old.items())
    return bool(old == new)


def children_cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def stop_time(message: str, folder: Path) -> float | None:
    """When a stopped run stopped: the guard's "at t = ... s" if it says, else the last metrics row."""
    hit = re.search(r"\bat t = ([0-9.eE+-]+) s", message)
    if hit:
        try:
            return float(hit.group(1))
        except ValueError:
            pass
    return last_metrics_time(folder)


def run_member(
    label: str,
    kind: str,
    seed: int,
    overrides: list[str],
    base: CaseSpec,
    work: Path,
    reuse: bool,
    driver_sha: str,
) -> dict[str, Any]:
    """Run (or reuse) one member; returns the Record as a dict (it crosses process boundaries).

    The CPU time is that of this process's finished children, so each run must have a process of its
    own when runs overlap (``--jobs`` > 1: one pool worker runs one simulation at a time)."""
    spec = apply_overrides(base, overrides)
    der = derive(spec)
    folder = work / folder_name(f"{label}_seed_{seed}")
    record_path = folder / "bench_record.json"
    spec_file = folder / "spec.json"
    if reuse and record_path.is_file() and spec_file.is_file():
        old = json.loads(spec_file.read_text())
        if same_case(old, json.loads(canonical_json(spec))):
            print(f"  reused {folder}", flush=True)
            stored = json.loads(record_path.read_text())
            known = set(Record.__dataclass_fields__)
            return asdict(Record(**{k: v for k, v in stored.items() if k in known}))
        print(f"  {folder} holds another case: run again", flush=True)
    if folder.exists():
        shutil.rmtree(folder)
    rec = Record(label, kind, seed, overrides, der.dt_s, der.steps, "ok", "", 0.0, 0.0, None)
    rec.driver_sha = driver_sha
    t0, c0 = time.monotonic(), children_cpu_s()
    try:
        summary = run_case(spec, folder)
        rec.wall_s, rec.results = summary.wall_s, summary.results
        rec.particles, rec.bonds = summary.particles, summary.bonds
        if summary.stopped or not summary.results:
            rec.status, rec.message = "failed", "stopped before the end"
    except RunError as exc:
        rec.wall_s = time.monotonic() - t0
        rec.message = str(exc)
        rec.status = "unstable" if guards.is_instability(rec.message) else "failed"
        rec.stopped_at_s = stop_time(rec.message, folder)
    except Exception as exc:  # noqa: BLE001 - one failed run must not end the benchmark
        rec.wall_s = time.monotonic() - t0
        rec.status, rec.message = "failed", f"{type(exc).__name__}: {exc}"
    rec.cpu_s = children_cpu_s() - c0
    folder.mkdir(parents=True, exist_ok=True)
    record_path.write_text(json.dumps(asdict(rec), indent=2))
    return asdict(rec)


def run_all(
    settings: list[Setting], args: argparse.Namespace, base: CaseSpec, driver_sha: str
) -> list[Record]:
    """Every setting x seed. One job: seed by seed (each seed's runs close together in time, so drifts
    in the machine's load touch every setting). Several jobs: the most steps first (shortest makespan)."""
    tasks = [
        (s.label, s.kind, k, member_overrides(s, k, args.jitter_m))
        for k in range(1, args.ensemble + 1)
        for s in settings
    ]
    if args.jobs > 1:

        def steps(t: tuple[str, str, int, list[str]]) -> int:
            try:
                return int(derive(apply_overrides(base, t[3])).steps)
            except Exception:  # noqa: BLE001 - a bad spec fails in its run, with its message
                return 0

        tasks.sort(key=lambda t: -steps(t))
    out: list[Record] = []
    n = len(tasks)

    def done(i: int, rec: Record) -> None:
        out.append(rec)
        print(
            f"[{i}/{n}] {rec.label}, seed {rec.seed}: {rec.status} wall {rec.wall_s:.1f} s "
            f"cpu {rec.cpu_s:.1f} s {rec.message}",
            flush=True,
        )

    if args.jobs <= 1:
        for i, t in enumerate(tasks, 1):
            print(f"[{i}/{n}] {t[0]}, seed {t[2]} {' '.join(t[3])}", flush=True)
            done(i, Record(**run_member(*t, base, args.work, args.reuse, driver_sha)))
        return out
    ctx = multiprocessing.get_context("spawn")  # a fresh interpreter per worker: no forked threads
    with ProcessPoolExecutor(max_workers=args.jobs, mp_context=ctx) as pool:
        futures = [pool.submit(run_member, *t, base, args.work, args.reuse, driver_sha) for t in tasks]
        print(f"{n} runs submitted to {args.jobs} workers", flush=True)
        for i, fut in enumerate(as_completed(futures), 1):
            done(i, Record(**fut.result()))
    return out


# --- statistics -------------------------------------------------------------------------------------


@dataclass
class Series:
    t: np.ndarray
    values: dict[str, np.ndarray]
    t_break_s: float
    broken_bonds: np.ndarray
    t_contact_s: float = math.nan
    """When the ice first touched the cone (engine.loads.in_contact), NaN if it never did."""


def read_series(path: str) -> Series:
    from engine.results import Results

    with Results(path) as r:
        m = r.metrics()
        t = np.asarray(m["time"], dtype=float)
        values = {
            "z_max": np.asarray(m["z_max"], dtype=float),
            "z_min": np.asarray(m["z_min"], dtype=float),
            "sum_abs_dz": np.asarray(m["sum_abs_dz"], dtype=float),
            "force_h": np.hypot(np.asarray(m["force_x"]), np.asarray(m["force_y"])),
        }
        broken = np.asarray(m["broken_bonds"], dtype=float)
        t_break = r.bonds().first_break_s
        tc = r.first_contact_s
        t_contact = tc if math.isfinite(tc) else math.nan
    return Series(t, values, t_break, broken, t_contact)


def windows_for(t_contact: float, t_end: float, width: float) -> list[tuple[float, float]]:
    n = int(math.floor((t_end - t_contact) / width + 1e-9))
    return [(t_contact + k * width, t_contact + (k + 1) * width) for k in range(n)]


def window_stats(s: Series, windows: list[tuple[float, float]]) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for m in METRICS:
        means, peaks = [], []
        for a, b in windows:
            sel = (s.t >= a - 1e-9) & (s.t < b - 1e-9)
            v = s.values[m][sel]
            if len(v) == 0:
                means.append(math.nan)
                peaks.append(math.nan)
                continue
            means.append(float(v.mean()))
            peaks.append(float(v.min() if m == "z_min" else v.max()))
        out[f"{m}_mean"], out[f"{m}_peak"] = np.array(means), np.array(peaks)
    return out


def metric_ranges(s: Series, t0: float, t1: float) -> dict[str, float]:
    sel = (s.t >= t0 - 1e-9) & (s.t < t1 - 1e-9)
    return {m: float(np.ptp(s.values[m][sel])) for m in METRICS}


def mean_se(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard error over the members (axis 0); SE is nan for one member."""
    mean = np.mean(x, axis=0)
    if x.shape[0] < 2:
        return mean, np.full_like(mean, math.nan, dtype=float)
    return mean, np.std(x, axis=0, ddof=1) / math.sqrt(x.shape[0])


@dataclass
class Comparison:
    """A setting's ensemble against the reference's, one statistic set (windows or the whole window)."""

    errors: dict[str, float] = field(default_factory=dict)  # largest over the windows
    floors: dict[str, float] = field(default_factory=dict)  # largest over the windows
    ratios: dict[str, float] = field(default_factory=dict)  # largest error / max(floor, target)
    window_errors: list[float] = field(default_factory=list)  # per window, largest over the statistics

    def worst_ratio(self) -> float:
        vals = [v for v in self.ratios.values() if math.isfinite(v)]
        return max(vals) if len(vals) == len(self.ratios) and vals else math.nan

    def within(self) -> bool:
        return bool(self.ratios) and all(math.isfinite(v) and v <= 1 + 1e-12 for v in self.ratios.values())

    def max_error(self) -> float:
        return max((v for v in self.errors.values() if math.isfinite(v)), default=math.nan)


@dataclass
class Ensemble:
    setting: Setting
    members: list[Record]
    status: str = "ok"  # ok when every member is
    dt_s: float = math.nan
    steps: int = 0
    wall_s: float = math.nan  # means over the members
    wall_se: float = math.nan
    cpu_s: float = math.nan
    cpu_se: float = math.nan
    t_break_mean: float = math.nan
    t_break_se: float = math.nan
    broken_end_mean: float = math.nan
    win_mean: dict[str, np.ndarray] = field(default_factory=dict)
    win_se: dict[str, np.ndarray] = field(default_factory=dict)
    whole_mean: dict[str, np.ndarray] = field(default_factory=dict)
    whole_se: dict[str, np.ndarray] = field(default_factory=dict)
    windows: Comparison = field(default_factory=Comparison)
    whole: Comparison = field(default_factory=Comparison)

    @property
    def label(self) -> str:
        return self.setting.label

    @property
    def kind(self) -> str:
        return self.setting.kind

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def time_s(self, primary: str) -> float:
        return float(getattr(self, primary))


def se_of(values: list[float]) -> float:
    return float(np.std(values, ddof=1) / math.sqrt(len(values))) if len(values) > 1 else math.nan


def build_ensemble(
    setting: Setting,
    members: list[Record],
    wins: list[tuple[float, float]],
    series: dict[tuple[str, int], Series],
) -> Ensemble:
    members = sorted(members, key=lambda r: r.seed)
    e = Ensemble(setting, members)
    e.dt_s, e.steps = members[0].dt_s, members[0].steps
    bad = [r for r in members if r.status != "ok" or not r.results]
    walls, cpus = [r.wall_s for r in members], [r.cpu_s for r in members]
    e.wall_s, e.wall_se = float(np.mean(walls)), se_of(walls)
    e.cpu_s, e.cpu_se = float(np.mean(cpus)), se_of(cpus)
    if bad:
        e.status = "unstable" if any(r.status == "unstable" for r in bad) else "failed"
        return e
    ss = [series[(r.label, r.seed)] for r in members]
    breaks = [s.t_break_s for s in ss]
    e.t_break_mean, e.t_break_se = float(np.mean(breaks)), se_of(breaks)
    e.broken_end_mean = float(np.mean([s.broken_bonds[-1] if len(s.broken_bonds) else math.nan for s in ss]))
    per = [window_stats(s, wins) for s in ss]
    whole = [window_stats(s, [(wins[0][0], wins[-1][1])]) for s in ss]
    for k in WINDOW_KEYS:
        e.win_mean[k], e.win_se[k] = mean_se(np.vstack([p[k] for p in per]))
        e.whole_mean[k], e.whole_se[k] = mean_se(np.vstack([p[k] for p in whole]))
    return e


def compare(
    mean: dict[str, np.ndarray],
    se: dict[str, np.ndarray],
    ref_mean: dict[str, np.ndarray],
    ref_se: dict[str, np.ndarray],
    ranges: dict[str, float],
    target: float,
) -> Comparison:
    """Window by window: error |mean - ref mean| / range, noise floor 2 sqrt(SE^2 + SE_ref^2) / range
    (0 where an SE is unknown, i.e. one member), ratio error / max(floor, target)."""
    c = Comparison()
    per_window = []
    for k in WINDOW_KEYS:
        rng = ranges[k.rsplit("_", 1)[0]]
        err = np.abs(mean[k] - ref_mean[k]) / rng
        floor = 2 * np.sqrt(se[k] ** 2 + ref_se[k] ** 2) / rng  # nan with one member
        ratio = err / np.maximum(np.nan_to_num(floor), target)
        finite = np.isfinite(err).all()
        c.errors[k] = float(err.max()) if finite else math.nan
        c.floors[k] = float(floor.max()) if np.isfinite(floor).all() else math.nan
        c.ratios[k] = float(ratio.max()) if finite else math.nan
        per_window.append(err)
    c.window_errors = [float(x) for x in np.max(np.vstack(per_window), axis=0)]
    return c


def compare_break(e: Ensemble, ref: Ensemble, scale: float, target: float, c: Comparison) -> None:
    err = abs(e.t_break_mean - ref.t_break_mean) / scale
    floor = 2 * math.sqrt(e.t_break_se**2 + ref.t_break_se**2) / scale  # nan with one member
    c.errors["t_break"], c.floors["t_break"] = err, floor
    c.ratios["t_break"] = err / max(float(np.nan_to_num(floor)), target) if math.isfinite(err) else math.nan


# --- report -----------------------------------------------------------------------------------------


def snapshot_driver(work: Path) -> tuple[Path, str]:
    src = native.driver_path()
    sha = hashlib.sha256(src.read_bytes()).hexdigest()[:16]
    dst = work / f"driver-{sha}" / src.name  # one folder per build: a reused run's driver stays
    dst.parent.mkdir(parents=True, exist_ok=True)
    shutil.copy2(src, dst)
    return dst, sha


def pct(x: float | None) -> str:
    return "–" if x is None or not math.isfinite(x) else f"{100 * x:.1f}"


def num(x: float, fmt: str = ".1f") -> str:
    return "–" if not math.isfinite(x) else format(x, fmt)


def pareto(points: list[tuple[float, float, str]]) -> list[tuple[float, float, str]]:
    """Points not beaten in both time and error, sorted by time."""
    front: list[tuple[float, float, str]] = []
    for p in sorted(points):
        if not front or p[1] < front[-1][1]:
            front.append(p)
    return front


def plot(
    ens: list[Ensemble], ref: Ensemble, target: float, primary: str, n: int, path: Path, title: str
) -> None:
    """Largest ensemble error vs mean wall time (left) and mean CPU time (right), Pareto fronts; the
    reference's own noise floor (its ensemble against another of the same scatter) as a line."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    fig, axes = plt.subplots(1, 2, figsize=(13, 5.4), dpi=110, sharey=True)
    floor = max((v for v in ref.windows.floors.values() if math.isfinite(v)), default=math.nan)
    for ax, attr, xlabel in (
        (axes[0], "wall_s", "mean wall time per run, s (RunSummary.wall_s, 1 rank)"),
        (axes[1], "cpu_s", "mean CPU time per run of the solver processes, s"),
    ):
        pts: list[tuple[float, float, str]] = []
        for i, e in enumerate(e for e in ens if e.ok):
            x, err = e.time_s(attr), 100 * e.windows.max_error()
            se = getattr(e, attr.replace("_s", "_se"))
            pts.append((x, err, e.label))
            color = "k" if e.kind == "reference" else ("C2" if e.windows.within() else "C0")
            ax.errorbar(x, err, xerr=se if math.isfinite(se) else None, fmt="o", color=color, zorder=3)
            dy = 5 - 14 * (i % 2)  # alternate above and below: settings with equal errors stay legible
            ax.annotate(e.label, (x, err), textcoords="offset points", xytext=(5, dy), fontsize=8)
        front = pareto(pts)
        if front:
            ax.step(
                [p[0] for p in front],
                [p[1] for p in front],
                where="post",
                color="C3",
                lw=1.2,
                label="Pareto front",
            )
        if math.isfinite(floor) and floor > 0:
            ax.axhline(
                100 * floor,
                color="0.5",
                ls="--",
                lw=1,
                label=f"reference's largest noise floor ({100 * floor:.1f} %)",
            )
        ax.axhline(100 * target, color="C1", ls=":", lw=1, label=f"target ({100 * target:.0f} %)")
        ax.scatter([], [], color="C2", label="within the noise floor")
        for i, e in enumerate(e for e in ens if not e.ok):
            ax.annotate(
                f"{e.label}: {e.status}, {e.time_s(attr):.3g} s",
                xy=(0.02, 0.96 - 0.05 * i),
                xycoords="axes fraction",
                fontsize=8,
                color="C3",
                va="top",
            )
        ys = [p[1] for p in pts] + ([100 * floor] if math.isfinite(floor) else []) + [100 * target]
        ax.set_ylim(bottom=-0.03 * max(ys), top=1.45 * max(ys))  # headroom for the legend and notes
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel(xlabel + ("  [primary]" if attr == primary else ""))
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    axes[0].set_ylabel(f"largest error of the ensemble means (N = {n}), % of the reference's range")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--window-s", type=float, default=10.0, help="simulated time of every run, s")
    ap.add_argument("--length-m", type=float, default=40.0, help="sheet length along the travel, m")
    ap.add_argument("--width-m", type=float, default=50.0, help="sheet width, m")
    ap.add_argument("--gap-m", type=float, default=0.5, help="gap between the cone and the sheet, m")
    ap.add_argument("--ensemble", type=int, default=4, help="runs per setting (seeds 1..N); 1: single runs")
    ap.add_argument("--jobs", type=int, default=1, help="simulations at once (1 rank each)")
    ap.add_argument(
        "--primary",
        choices=["auto", "wall", "cpu"],
        default="auto",
        help="cost measure of the speed-ups: auto = CPU time with --jobs > 1, else wall time; cpu when "
        "other work shares the machine",
    )
    ap.add_argument("--jitter-m", type=float, default=1e-5, help="sheet.jitter_m of every run, m")
    ap.add_argument("--dts", nargs="*", default=["2e-5", "5e-5", "1e-4", "2e-4", "auto"])
    ap.add_argument("--variant", action="append", default=[], help="LABEL:PATH=VALUE[,PATH=VALUE...]")
    ap.add_argument("--stat-window-s", type=float, default=2.0, help="width of the statistics windows, s")
    ap.add_argument("--output-interval-s", type=float, default=0.5, help="particle frames every, s")
    ap.add_argument("--target", type=float, default=0.05, help="error target (fraction)")
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "benchmarks")
    ap.add_argument("--work", type=Path, default=Path("/tmp/rubble-bench-accuracy"))
    ap.add_argument("--reuse", action="store_true", help="reuse finished runs found in --work")
    args = ap.parse_args(argv)
    if args.ensemble < 1 or args.jobs < 1:
        ap.error("--ensemble and --jobs must be at least 1")
    if args.jitter_m <= 0 and args.ensemble > 1:
        ap.error("--jitter-m must be positive for an ensemble (the members would be identical)")

    t_start = time.monotonic()
    started = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    load_before = load_average()
    args.work.mkdir(parents=True, exist_ok=True)
    args.out.mkdir(parents=True, exist_ok=True)
    driver, driver_hash = snapshot_driver(args.work)
    os.environ["RUBBLE_NATIVE"] = str(driver)  # inherited by the pool's workers

    base = base_spec(args)
    der = derive(base)
    settings = settings_for(args)
    print(
        f"{len(settings)} settings x {args.ensemble} seeds of {args.window_s:g} s, {args.jobs} at once; "
        f"driver {driver} ({driver_hash})",
        flush=True,
    )
    records = run_all(settings, args, base, driver_hash)
    by_setting = {s.label: [r for r in records if r.label == s.label] for s in settings}

    series: dict[tuple[str, int], Series] = {}
    for r in records:
        if r.status == "ok" and r.results:
            s = read_series(r.results)
            series[(r.label, r.seed)] = s
            r.t_break_s = s.t_break_s
            r.broken_bonds_end = float(s.broken_bonds[-1]) if len(s.broken_bonds) else math.nan
    ref_members = by_setting[settings[0].label]
    ref_ok = [r for r in ref_members if r.status == "ok" and r.results]
    if len(ref_ok) < len(ref_members):
        bad = [r for r in ref_members if r not in ref_ok]
        print(f"the reference protocol failed: {bad[0].message}", file=sys.stderr)
        return 1
    ref_series = [series[(r.label, r.seed)] for r in ref_ok]
    t_contact = min(s.t_contact_s for s in ref_series)
    wins = windows_for(t_contact, args.window_s, args.stat_window_s)
    if not math.isfinite(t_contact) or not wins:
        print(f"no statistics window fits between contact ({t_contact:.3g} s) and the end", file=sys.stderr)
        return 1
    per_ranges = [metric_ranges(s, wins[0][0], wins[-1][1]) for s in ref_series]
    ranges = {m: float(np.mean([p[m] for p in per_ranges])) for m in METRICS}
    break_scale = der.diameter_m / base.motion.cone_speed_m_s

    ens = [build_ensemble(s, by_setting[s.label], wins, series) for s in settings]
    ref = ens[0]
    for e in ens:
        if not e.ok:
            continue
        e.windows = compare(e.win_mean, e.win_se, ref.win_mean, ref.win_se, ranges, args.target)
        compare_break(e, ref, break_scale, args.target, e.windows)
        e.whole = compare(e.whole_mean, e.whole_se, ref.whole_mean, ref.whole_se, ranges, args.target)
        compare_break(e, ref, break_scale, args.target, e.whole)

    primary = "cpu_s" if args.primary == "cpu" or (args.primary == "auto" and args.jobs > 1) else "wall_s"
    write_csvs(args, ens, records, ref, wins)
    cands = [e for e in ens if e.kind != "reference" and e.ok and e.windows.within()]
    best = min(cands, key=lambda e: e.time_s(primary)) if cands else None
    title = (
        f"T61-like, {args.length_m:g} x {args.width_m:g} m, {ref.members[0].particles} particles, "
        f"{args.window_s:g} s window, 1 rank per run, ensembles of {args.ensemble}, "
        f"{args.jobs} run(s) at once"
    )
    plot(ens, ref, args.target, primary, args.ensemble, args.out / "accuracy.png", title)

    total_s = time.monotonic() - t_start
    cmd = ".venv/bin/python bench/bench_accuracy.py " + " ".join(
        shlex.quote(a) for a in (argv or sys.argv[1:])
    )
    ctx = ReportContext(
        args, cmd.strip(), started, load_before, driver_hash, base, der, ens, records, wins, ranges,
        t_contact, break_scale, best, primary, total_s,
    )  # fmt: skip
    md = report(ctx)
    (args.out / "accuracy.md").write_text(md)
    print(md)
    return 0


def write_csvs(
    args: argparse.Namespace, ens: list[Ensemble], records: list[Record], ref: Ensemble, wins: list[Any]
) -> None:
    cols = [
        "label",
        "kind",
        "overrides",
        "ensemble",
        "members_ok",
        "dt_s",
        "steps",
        "status",
        "wall_s_mean",
        "wall_s_se",
        "cpu_s_mean",
        "cpu_s_se",
        "speedup_wall",
        "speedup_cpu",
        *[f"err_{k}" for k in ERROR_KEYS],
        *[f"floor_{k}" for k in ERROR_KEYS],
        "max_err",
        "worst_err_over_tolerance",
        "within_noise_floor",
        *[f"max_err_window_{k + 1}" for k in range(len(wins))],
        *[f"whole_err_{k}" for k in ERROR_KEYS],
        *[f"whole_floor_{k}" for k in ERROR_KEYS],
        "whole_within_noise_floor",
        "t_first_break_s_mean",
        "t_first_break_s_se",
        "broken_bonds_end_mean",
    ]

    def f5(x: float) -> str:
        return f"{x:.5f}" if math.isfinite(x) else ""

    with (args.out / "accuracy.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for e in ens:
            ok = e.ok
            w.writerow(
                [
                    e.label,
                    e.kind,
                    " ".join(e.setting.overrides),
                    len(e.members),
                    sum(1 for r in e.members if r.status == "ok"),
                    f"{e.dt_s:.6g}",
                    e.steps,
                    e.status,
                    f"{e.wall_s:.2f}",
                    num(e.wall_se, ".2f").replace("–", ""),
                    f"{e.cpu_s:.2f}",
                    num(e.cpu_se, ".2f").replace("–", ""),
                    f"{ref.wall_s / e.wall_s:.3f}" if ok else "",
                    f"{ref.cpu_s / e.cpu_s:.3f}" if ok and e.cpu_s > 0 else "",
                    *[f5(e.windows.errors.get(k, math.nan)) for k in ERROR_KEYS],
                    *[f5(e.windows.floors.get(k, math.nan)) for k in ERROR_KEYS],
                    f5(e.windows.max_error()),
                    f5(e.windows.worst_ratio()),
                    ("yes" if e.windows.within() else "no") if ok and e.kind != "reference" else "",
                    *([f5(x) for x in e.windows.window_errors] or [""] * len(wins)),
                    *[f5(e.whole.errors.get(k, math.nan)) for k in ERROR_KEYS],
                    *[f5(e.whole.floors.get(k, math.nan)) for k in ERROR_KEYS],
                    ("yes" if e.whole.within() else "no") if ok and e.kind != "reference" else "",
                    f"{e.t_break_mean:.6g}" if math.isfinite(e.t_break_mean) else "",
                    f"{e.t_break_se:.3g}" if math.isfinite(e.t_break_se) else "",
                    f"{e.broken_end_mean:.1f}" if math.isfinite(e.broken_end_mean) else "",
                ]
            )
    run_cols = ["label", "kind", "seed", "overrides", "dt_s", "steps", "status", "wall_s", "cpu_s",
                "t_first_break_s", "broken_bonds_end", "driver_sha", "message"]  # fmt: skip
    with (args.out / "accuracy_runs.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(run_cols)
        for r in sorted(records, key=lambda r: ([e.label for e in ens].index(r.label), r.seed)):
            w.writerow(
                [
                    r.label,
                    r.kind,
                    r.seed,
                    " ".join(r.overrides),
                    f"{r.dt_s:.6g}",
                    r.steps,
                    r.status,
                    f"{r.wall_s:.2f}",
                    f"{r.cpu_s:.2f}",
                    f"{r.t_break_s:.6g}" if math.isfinite(r.t_break_s) else "",
                    f"{r.broken_bonds_end:.0f}" if math.isfinite(r.broken_bonds_end) else "",
                    r.driver_sha,
                    r.message,
                ]
            )


@dataclass
class ReportContext:
    args: argparse.Namespace
    cmd: str
    started: str
    load_before: str
    driver_hash: str
    base: CaseSpec
    der: Any
    ens: list[Ensemble]
    records: list[Record]
    wins: list[tuple[float, float]]
    ranges: dict[str, float]
    t_contact: float
    break_scale: float
    best: Ensemble | None
    primary: str
    total_s: float


def auto_dt(ens: list[Ensemble], der: Any) -> float:
    runs = [e for e in ens if e.kind == "dt" and "numerics.dt_s=auto" in e.setting.overrides]
    return runs[0].dt_s if runs else float(der.dt_auto_s)


def comparison_rows(ens: list[Ensemble], which: str, keys: list[str]) -> list[str]:
    """Error rows and noise-floor rows of one comparison ("windows" or "whole")."""
    head = "| setting | " + " | ".join(KEY_LABELS[k] for k in keys)
    lines = [
        head + " | max err | worst err / tolerance | within |",
        "|---|" + "---:|" * (len(keys) + 2) + "---|",
    ]
    for e in ens:
        if not e.ok:
            lines.append(f"| {e.label} | " + " | ".join("–" for _ in keys) + " | – | – | – |")
            continue
        c: Comparison = getattr(e, which)
        verdict = "(reference)" if e.kind == "reference" else ("yes" if c.within() else "no")
        lines.append(
            f"| {e.label} | "
            + " | ".join(pct(c.errors.get(k, math.nan)) for k in keys)
            + f" | {pct(c.max_error())} | {num(c.worst_ratio(), '.2f') if e.kind != 'reference' else '–'} "
            f"| {verdict} |"
        )
    lines += [
        "",
        "Noise floors, % (2 sqrt(SE² + SE_ref²) / range; the reference's row: its ensemble against another "
        "of the same scatter, 2 sqrt(2) SE_ref / range):",
        "",
        head + " |",
        "|---|" + "---:|" * len(keys),
    ]
    for e in ens:
        if e.ok:
            c = getattr(e, which)
            lines.append(f"| {e.label} | " + " | ".join(pct(c.floors.get(k, math.nan)) for k in keys) + " |")
    return lines


def report(x: ReportContext) -> str:
    args, der, base, ens, wins = x.args, x.der, x.base, x.ens, x.wins
    ref = ens[0]
    n = args.ensemble
    prim_word = "CPU" if x.primary == "cpu_s" else "wall"
    units = {"z_max": "m", "z_min": "m", "sum_abs_dz": "m", "force_h": "N"}
    ref_rec = ref.members[0]
    lines = [
        "# Run time vs error (issue 6)",
        "",
        f"Command: `{x.cmd}`  ",
        f"Started {x.started}; total wall time {x.total_s / 60:.1f} min.  ",
        f"Machine: {cpu_model()}, {os.cpu_count()} cores (shared with other work); load average "
        f"{x.load_before} at the start, {load_average()} at the end.  ",
        f"Commit {git_commit()}; driver snapshot sha256 {x.driver_hash}… (copied from build/native at the "
        "start).",
        "",
        "## Scene",
        "",
        f"T61 (reference Table 2: 1 layer, d = {der.diameter_m:g} m, sigma_max = tau_max = "
        f"{base.bonds.sigma_max_pa:g} Pa, kn = kt = E/d, 52/78 deg cone, water) on a **shorter sheet**: "
        f"{args.length_m:g} m x {args.width_m:g} m (T61: 100 m x 50 m), {ref_rec.particles} particles, "
        f"{ref_rec.bonds} bonds, {args.gap_m:g} m from the cone, cone at {base.motion.cone_speed_m_s:g} m/s. "
        f"Window: {args.window_s:g} s of simulated time; first contact (first non-zero cone force, "
        f"reference protocol) at {x.t_contact:.3g} s; first bond break at {ref.t_break_mean:.4g} s (mean); "
        f"{ref.broken_end_mean:.0f} bonds broken at {args.window_s:g} s (mean). One rank per run, "
        f"{args.jobs} run(s) at once. Critical steps: bond lattice {der.dt_bounds_s['bond_lattice']:.3g} s "
        f"(governing), 'auto' = {auto_dt(ens, der):.3g} s (as run).",
        "",
        "## Ensembles, statistics and errors",
        "",
        f"Every setting, the reference protocol (dt = {REFERENCE_DT_S:g} s) included, is an **ensemble of "
        f"{n} run(s)** with perturbed initial positions (sheet.jitter_m = {args.jitter_m:g} m, "
        f"sheet.seed = 1..{n}; seed k is the same perturbation in every setting): fracture is chaotic, so "
        "ensemble statistics are compared, not single trajectories.",
        "",
        f"{len(wins)} windows of {args.stat_window_s:g} s from first contact "
        f"({', '.join(f'[{a:.2f}, {b:.2f})' for a, b in wins)} s). Per run, window and metric: the mean and "
        "the peak (max; min for z_min). Metrics: z_max, z_min (particle centres, m from the waterline), "
        "Σ|dz| (m), F_h = |(F_x, F_y)| the horizontal cone force (N), every 0.01 s. Per setting: the "
        "ensemble mean of each statistic and its standard error SE = std / sqrt(N). **Error** = |ensemble "
        "mean − reference ensemble mean| divided by the reference's **range** of the metric (max − min "
        "from first contact to the end of the last window, mean over its members; normalising by the mean "
        "would blow up for z_max and z_min, which pass through 0): "
        + ", ".join(f"{METRIC_LABELS[m]} {x.ranges[m]:.4g} {units[m]}" for m in METRICS)
        + f". First bond break: |Δt| / (d / v_cone) = |Δt| / {x.break_scale:g} s. **Noise floor** = "
        "2 sqrt(SE² + SE_ref²) / range, the 95 % band of the difference of two ensemble means. A setting is "
        f"**within the noise floor** when in every window every error is at most max(noise floor, "
        f"{100 * args.target:g} % target); the tables give each statistic's largest error and largest "
        "noise floor over the windows, and the largest ratio error / max(floor, target) (≤ 1: within)."
        + (
            " With one run per setting there is no SE: no noise floor (–), the tolerance is the target."
            if n < 2
            else ""
        ),
        "",
        "### Size of the noise floor",
        "",
        f"The reference ensemble's own floor (2 sqrt(2) SE_ref / range: what an ensemble of {n} with the "
        f"reference's scatter would get), largest over the windows, against the {100 * args.target:g} % "
        "target:",
        "",
        "| | " + " | ".join(KEY_LABELS[k] for k in ERROR_KEYS) + " |",
        "|---|" + "---:|" * len(ERROR_KEYS),
        f"| {len(wins)} windows, % | "
        + " | ".join(pct(ref.windows.floors.get(k, math.nan)) for k in ERROR_KEYS)
        + " |",
        "| whole window, % | "
        + " | ".join(pct(ref.whole.floors.get(k, math.nan)) for k in ERROR_KEYS)
        + " |",
    ]
    big = [KEY_LABELS[k] for k in ERROR_KEYS if ref.windows.floors.get(k, 0) > args.target]
    finite_floors = [v for v in ref.windows.floors.values() if math.isfinite(v)]
    n_needed = math.ceil(n * max(finite_floors, default=0.0) ** 2 / args.target**2)
    if big:
        lines += [
            "",
            f"Above the target in the windows: {', '.join(big)}. There a setting can be shown to differ "
            f"from the reference only by more than the floor; 'within' means indistinguishable from the "
            f"reference at this ensemble size, not shown to be within {100 * args.target:g} % (the floor "
            f"shrinks as 1/sqrt(N): N = {n_needed} "
            "would bring the largest to the target).",
        ]
    lines += [
        "",
        "## Results",
        "",
        f"Time = mean over the {n} run(s) of a setting ± its SE. Speed-up = the reference protocol's mean / "
        "the setting's, wall time from RunSummary.wall_s (setup and results collection included), CPU "
        "time of the solver processes. "
        + (
            (
                f"**{args.jobs} runs at once on {os.cpu_count()} cores: the runs' wall times share the "
                "machine and do not compare, so the CPU speed-up is the primary one.**"
                if args.jobs > 1
                else "**Runs one after another, but other work shared the machine (`--primary cpu`): the "
                "CPU speed-up is the primary one.**"
            )
            if x.primary == "cpu_s"
            else "Runs one after another, seed by seed: the wall speed-up is the primary one (CPU "
            "speed-up less sensitive to other work on the machine)."
        ),
        "",
        "| setting | dt, s | steps | runs ok | status | wall, s | CPU, s | wall speed-up | CPU speed-up "
        "| t break, s | broken at end | within noise |",
        "|---|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---|",
    ]
    for e in ens:
        n_ok = sum(1 for r in e.members if r.status == "ok")
        status = STATUS_TEXT.get(e.status, e.status)
        stops = [r.stopped_at_s for r in e.members if r.status != "ok" and r.stopped_at_s is not None]
        if stops:
            status += f" at t = {', '.join(f'{t:.3g}' for t in stops)} s"
        verdict = "(reference)" if e.kind == "reference" else ("yes" if e.windows.within() else "no")
        if not e.ok:
            verdict = "–"
        lines.append(
            f"| {e.label} | {e.dt_s:.3g} | {e.steps} | {n_ok}/{len(e.members)} | {status} | "
            f"{e.wall_s:.1f} ± {num(e.wall_se)} | {e.cpu_s:.1f} ± {num(e.cpu_se)} | "
            + (f"{ref.wall_s / e.wall_s:.2f} | " if e.ok else "– | ")
            + (f"{ref.cpu_s / e.cpu_s:.2f} | " if e.ok and e.cpu_s > 0 else "– | ")
            + f"{num(e.t_break_mean, '.4g')} | {num(e.broken_end_mean, '.0f')} | {verdict} |"
        )
    for e in ens:
        for r in e.members:
            if r.status != "ok":
                lines += ["", f"- {r.label}, seed {r.seed}: {r.message}"]
    lines += [
        "",
        f"### Errors over the {len(wins)} windows of {args.stat_window_s:g} s (primary)",
        "",
        "Errors of the ensemble means, % of the reference's range (largest over the windows):",
        "",
        *comparison_rows(ens, "windows", ERROR_KEYS),
        "",
        "Where the ensembles part: per window, the largest error over the eight windowed statistics, %.",
        "",
        "| setting | " + " | ".join(f"[{a:.2f}, {b:.2f}) s" for a, b in wins) + " |",
        "|---|" + "---:|" * len(wins),
    ]
    for e in ens:
        if e.ok and e.kind != "reference":
            lines.append(f"| {e.label} | " + " | ".join(pct(v) for v in e.windows.window_errors) + " |")
    lines += [
        "",
        f"### One window [{wins[0][0]:.2f}, {wins[-1][1]:.2f}) s (secondary)",
        "",
        "The same with a single window from first contact to the end of the last window: the whole-window "
        "means are less sensitive to when a slab breaks off than the shorter windows.",
        "",
        *comparison_rows(ens, "whole", ERROR_KEYS),
    ]
    shas = sorted({r.driver_sha for r in x.records if r.driver_sha})
    if len(shas) > 1:
        lines += [
            "",
            "Driver builds (sha256 prefixes; the runs were made in more than one invocation with "
            "`--reuse`): "
            + "; ".join(
                f"{h}: " + ", ".join(f"{r.label} #{r.seed}" for r in x.records if r.driver_sha == h)
                for h in shas
            )
            + ".",
        ]
    walls = [r.wall_s for r in ref.members]
    cpus = [r.cpu_s for r in ref.members]
    lines += [
        "",
        f"Reference-protocol runs (seeds 1..{n}, same work): wall {', '.join(f'{w:.0f}' for w in walls)} s "
        f"(spread {100 * np.ptp(walls) / np.mean(walls):.0f} % of the mean); CPU "
        f"{', '.join(f'{c:.0f}' for c in cpus)} s. All runs: {sum(r.wall_s for r in x.records) / 60:.1f} min "
        f"of run wall time, {sum(r.cpu_s for r in x.records) / 60:.1f} min of CPU.",
        "",
        "![error vs wall time](accuracy.png)",
        "",
        "## Headline",
        "",
    ]
    best = x.best
    if best is not None:
        c = best.windows
        worst = max(ERROR_KEYS, key=lambda k: c.ratios[k])
        lines.append(
            f"**{best.label}** (dt = {best.dt_s:.3g} s) is the fastest setting within the noise floor "
            f"(ensembles of {n}): {best.time_s(x.primary):.3g} s against {ref.time_s(x.primary):.3g} s of "
            f"{prim_word} time per run for the reference protocol, side by side on this machine, a "
            f"**{ref.time_s(x.primary) / best.time_s(x.primary):.1f}x** speed-up "
            f"({ref.wall_s / best.wall_s:.1f}x in wall time, {ref.cpu_s / best.cpu_s:.1f}x in CPU time). Its "
            f"largest error is {pct(c.max_error())} %; closest to its tolerance: {KEY_LABELS[worst]} "
            f"{pct(c.errors[worst])} % (noise floor {pct(c.floors[worst])} %, ratio {c.ratios[worst]:.2f})."
        )
    else:
        lines.append(
            f"No setting stays within the noise floor (ensembles of {n}): keep the reference protocol."
        )
        stable = [e for e in ens if e.kind != "reference" and e.ok]
        if stable:
            fast = min(stable, key=lambda e: e.time_s(x.primary))
            c = fast.windows
            worst = max(ERROR_KEYS, key=lambda k: c.ratios[k])
            lines += [
                "",
                f"The fastest stable setting, **{fast.label}** (dt = {fast.dt_s:.3g} s), ran "
                f"{ref.time_s(x.primary) / fast.time_s(x.primary):.1f}x faster in {prim_word} time "
                f"({ref.wall_s / fast.wall_s:.1f}x wall, {ref.cpu_s / fast.cpu_s:.1f}x CPU) than the "
                f"reference protocol, with a largest error of {pct(c.max_error())} %; furthest beyond its "
                f"tolerance: {KEY_LABELS[worst]} {pct(c.errors[worst])} % against a noise floor of "
                f"{pct(c.floors[worst])} % (ratio {c.ratios[worst]:.2f}).",
            ]
    # The same question on the one whole window from first contact: the 2 s windows are shorter than
    # the cycle of a slab breaking off, riding up and falling (several seconds), the whole window is not.
    whole_ok = [e for e in ens if e.kind != "reference" and e.ok and e.whole.within()]
    whole_ok.sort(key=lambda e: e.time_s(x.primary))
    if whole_ok:
        means = [k for k in ERROR_KEYS if k.endswith("_mean")]

        def on_means(e: Ensemble) -> str:
            return ", ".join(f"{KEY_LABELS[k]} {pct(e.whole.errors[k])} %" for k in means)

        wb = whole_ok[0]
        lines += [
            "",
            f"On the **one whole window** from first contact ({wins[0][0]:.3g} to {wins[-1][1]:.3g} s), "
            + ", ".join(f"**{e.label}**" for e in whole_ok)
            + f" stay within the noise floor; the fastest, **{wb.label}** (dt = {wb.dt_s:.3g} s), at "
            f"**{ref.time_s(x.primary) / wb.time_s(x.primary):.1f}x** in {prim_word} time "
            f"({ref.wall_s / wb.wall_s:.1f}x wall, {ref.cpu_s / wb.cpu_s:.1f}x CPU), largest error "
            f"{pct(wb.whole.max_error())} %; its errors on the means: {on_means(wb)}.",
        ]
        for e in whole_ok[1:]:
            speed = ref.time_s(x.primary) / e.time_s(x.primary)
            lines[-1] += f" {e.label} (dt = {e.dt_s:.3g} s): {speed:.1f}x, means {on_means(e)}."
    if big:
        lines += [
            "",
            f"The noise floor of the reference ensemble is above the {100 * args.target:g} % target for "
            f"{', '.join(big)} (see above): for these, 'within' is a statement at the ensemble's resolution.",
        ]
    if not [e for e in ens if e.kind == "variant"]:
        lines += [
            "",
            "No `--variant` was given (e.g. `--variant 'auto + far field:numerics.dt_s=auto,"
            "numerics.far_field.enabled=true'`).",
        ]
    lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
