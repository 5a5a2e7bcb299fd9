#!/usr/bin/env python3
"""Run time vs error: one T61-like scene at several time steps against the reference's protocol.

The scene is the reference's T61 (1-layer bonded sheet, d = 1 m, sigma_max = tau_max = 9e4 Pa, kn = kt =
E/d, the 52/78 deg cone, water) on a shorter sheet (``--length-m``, default 40 m x 50 m, about 2,300
particles) that starts ``--gap-m`` (0.5 m) from the cone, so the first contact and the first fractures
fall inside a short window (``--window-s`` of simulated time, default 10 s).

Runs, one after another on one rank (so their wall times compare):

* the reference: the reference's protocol, dt = 1e-5 s, on the exact lattice;
* ``--repeats`` N perturbed copies of the reference (``sheet.jitter_m`` = ``--jitter-m`` with seeds
  1..N): their differences from the reference set the noise floor of every statistic;
* one run per ``--dts`` value (numbers or ``auto``);
* any ``--variant LABEL:PATH=VALUE[,PATH=VALUE...]`` (e.g. the speed options of "skip what a scene
  doesn't need" once they exist), applied on top of the reference's spec.

Statistics: the series of ``/metrics`` (z_max, z_min, sum|dz|, the horizontal cone force
|F_h| = sqrt(F_x^2 + F_y^2)) are cut into windows of ``--stat-window-s`` starting at the reference's
first contact (first non-zero cone force); in each window the mean and the peak (the max; the min for
z_min). The error of a run for a statistic is the largest difference from the reference's over the
windows, divided by the reference's range of that metric (max - min from first contact to the end of
the last window). The time of the first bond break is compared in seconds and normalised by d / v_cone
(the time the cone takes to advance one particle diameter, 2 s for T61). The noise floor of a
statistic is the largest error among the perturbed repeats. A run is "within the noise floor" when
every error is at most max(noise floor, ``--target``), the 5 % target of the issue.

A time step the guards find unstable ("numerical instability: ...") is recorded as such, with the wall
time until the guard stopped it. The driver is copied once to the work folder before the first run
(others may rebuild build/native while the benchmark runs) and its sha256 is reported.

Writes ``accuracy.csv``, ``accuracy.md`` and ``accuracy.png`` (error vs wall time, with the Pareto front)
into ``--out`` (default docs/benchmarks). Run folders go under ``--work`` (default
/tmp/rubble-bench-accuracy); ``--reuse`` takes a finished run's record from there instead of running it
again (same spec only).

Usage::

    .venv/bin/python bench/bench_accuracy.py [--window-s 10] [--length-m 40] [--repeats 3]
        [--dts 2e-5 5e-5 1e-4 2e-4 auto] [--out docs/benchmarks]
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import math
import os
import platform
import resource
import shlex
import shutil
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from engine import guards, native  # noqa: E402
from engine.presets import REFERENCE_DT_S, preset  # noqa: E402
from engine.run import RunError, run_case  # noqa: E402
from engine.spec import CaseSpec, apply_overrides, canonical_json, derive  # noqa: E402

METRICS = ("z_max", "z_min", "sum_abs_dz", "force_h")
METRIC_LABELS = {"z_max": "z_max", "z_min": "z_min", "sum_abs_dz": "Σ\\|dz\\|", "force_h": "F_h"}
STATS = ("mean", "peak")
DRIVER_SHA = [""]  # the driver snapshot of this invocation, recorded with every run
STATUS_TEXT = {"ok": "ok", "unstable": "unstable (stopped by the guard)", "failed": "failed"}
ERROR_KEYS = [f"{m}_{s}" for m in METRICS for s in STATS] + ["t_break"]


# --- runs ------------------------------------------------------------------------------------------


@dataclass
class Setting:
    label: str
    kind: str  # reference | repeat | dt | variant
    overrides: list[str]


@dataclass
class Record:
    label: str
    kind: str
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
    errors: dict[str, float] = field(default_factory=dict)
    window_errors: list[float] = field(default_factory=list)
    whole_errors: dict[str, float] = field(default_factory=dict)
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
    """The reference first, then the dts and variants with the repeats interleaved (drifts in the
    machine's load then touch both)."""
    ref = Setting(f"reference (dt = {REFERENCE_DT_S:.0e})", "reference", [])
    repeats = [
        Setting(
            f"reference + jitter, seed {k}",
            "repeat",
            [f"sheet.jitter_m={args.jitter_m}", f"sheet.seed={k}"],
        )
        for k in range(1, args.repeats + 1)
    ]
    others = [Setting(dt_label(v), "dt", [f"numerics.dt_s={v}"]) for v in args.dts]
    for item in args.variant:
        label, _, text = item.partition(":")
        others.append(Setting(label.strip(), "variant", [o.strip() for o in text.split(",") if o.strip()]))
    order = [ref]
    gap = max(1, math.ceil(len(others) / max(1, len(repeats))))
    rest = list(repeats)
    for i, s in enumerate(others):
        order.append(s)
        if rest and (i + 1) % gap == 0:
            order.append(rest.pop(0))
    return order + rest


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


def last_metrics_time(folder: Path) -> float | None:
    h5 = folder / "results.h5"
    if not h5.is_file():
        return None
    try:
        import h5py

        with h5py.File(h5, "r") as h:
            t = h["metrics/time"][:]
        return float(t[-1]) if len(t) else None
    except Exception:  # noqa: BLE001 - partial results of a failed run may be unreadable
        return None


def run_setting(setting: Setting, base: CaseSpec, work: Path, reuse: bool) -> Record:
    spec = apply_overrides(base, setting.overrides)
    der = derive(spec)
    folder = work / folder_name(setting.label)
    record_path = folder / "bench_record.json"
    spec_file = folder / "spec.json"
    if reuse and record_path.is_file() and spec_file.is_file():
        old = json.loads(spec_file.read_text())
        if same_case(old, json.loads(canonical_json(spec))):
            print(f"  reused {folder}", flush=True)
            return Record(**json.loads(record_path.read_text()))
        print(f"  {folder} holds another case: run again", flush=True)
    if folder.exists():
        shutil.rmtree(folder)
    rec = Record(
        setting.label, setting.kind, setting.overrides, der.dt_s, der.steps, "ok", "", 0.0, 0.0, None
    )
    rec.driver_sha = DRIVER_SHA[0]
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
        rec.stopped_at_s = last_metrics_time(folder)
    except Exception as exc:  # noqa: BLE001 - one failed setting must not end the benchmark
        rec.wall_s = time.monotonic() - t0
        rec.status, rec.message = "failed", f"{type(exc).__name__}: {exc}"
    rec.cpu_s = children_cpu_s() - c0
    folder.mkdir(parents=True, exist_ok=True)
    record_path.write_text(json.dumps(asdict(rec), indent=2))
    return rec


# --- statistics -------------------------------------------------------------------------------------


@dataclass
class Series:
    t: np.ndarray
    values: dict[str, np.ndarray]
    t_break_s: float
    broken_bonds: np.ndarray


def read_series(path: str) -> Series:
    import h5py

    with h5py.File(path, "r") as h:
        m = h["metrics"]
        t = np.asarray(m["time"][:], dtype=float)
        values = {
            "z_max": np.asarray(m["z_max"][:], dtype=float),
            "z_min": np.asarray(m["z_min"][:], dtype=float),
            "sum_abs_dz": np.asarray(m["sum_abs_dz"][:], dtype=float),
            "force_h": np.hypot(np.asarray(m["force_x"][:]), np.asarray(m["force_y"][:])),
        }
        broken = np.asarray(m["broken_bonds"][:], dtype=float)
        bt = np.asarray(h["bonds/broken_time_s"][:], dtype=float)
    t_break = float(np.nanmin(bt)) if np.isfinite(bt).any() else math.nan
    return Series(t, values, t_break, broken)


def first_contact(s: Series) -> float:
    hit = np.nonzero(s.values["force_h"] > 0)[0]
    return float(s.t[hit[0]]) if len(hit) else math.nan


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


def errors_of(
    stats: dict[str, np.ndarray],
    t_break: float,
    ref_stats: dict[str, np.ndarray],
    ref_t_break: float,
    ranges: dict[str, float],
    break_scale_s: float,
) -> dict[str, float]:
    out = {}
    for key, ref in ref_stats.items():
        m = key.rsplit("_", 1)[0]
        diff = np.abs(stats[key] - ref)
        out[key] = float(np.max(diff) / ranges[m]) if np.isfinite(diff).all() else math.nan
    out["t_break"] = abs(t_break - ref_t_break) / break_scale_s
    return out


def window_errors_of(
    stats: dict[str, np.ndarray], ref_stats: dict[str, np.ndarray], ranges: dict[str, float]
) -> list[float]:
    """Per window, the largest error over the eight statistics (where trajectories part)."""
    per = [np.abs(stats[k] - ref) / ranges[k.rsplit("_", 1)[0]] for k, ref in ref_stats.items()]
    return [float(x) for x in np.max(np.vstack(per), axis=0)]


# --- report -----------------------------------------------------------------------------------------


def machine_line() -> str:
    model = platform.processor() or "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{model}, {os.cpu_count()} cores (shared with other work)"


def load_line() -> str:
    a, b, c = os.getloadavg()
    return f"{a:.2f} {b:.2f} {c:.2f}"


def git_head() -> str:
    try:
        head = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=REPO, capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"], cwd=REPO, capture_output=True, text=True
        ).stdout.strip()
        return head + ("-dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def snapshot_driver(work: Path) -> tuple[Path, str]:
    src = native.driver_path()
    sha = hashlib.sha256(src.read_bytes()).hexdigest()[:16]
    dst = work / f"driver-{sha}" / src.name  # one folder per build: a reused run's driver stays
    dst.parent.mkdir(parents=True, exist_ok=True)
    shutil.copy2(src, dst)
    return dst, sha


def pct(x: float) -> str:
    return "–" if x is None or not math.isfinite(x) else f"{100 * x:.1f}"


def pareto(points: list[tuple[float, float, str]]) -> list[tuple[float, float, str]]:
    """Points not beaten in both wall time and error, sorted by wall time."""
    front: list[tuple[float, float, str]] = []
    for p in sorted(points):
        if not front or p[1] < front[-1][1]:
            front.append(p)
    return front


def plot(records: list[Record], noise: dict[str, float], target: float, path: Path, title: str) -> None:
    """Error vs wall time (left) and vs CPU time (right, less sensitive to other load), Pareto fronts."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    fig, axes = plt.subplots(1, 2, figsize=(13, 5.4), dpi=110, sharey=True)
    floor = max((v for v in noise.values() if math.isfinite(v)), default=math.nan)
    for ax, attr, xlabel in (
        (axes[0], "wall_s", "wall time, s (RunSummary.wall_s, 1 rank)"),
        (axes[1], "cpu_s", "CPU time of the solver processes, s"),
    ):
        main: list[tuple[float, float, str]] = []
        for r in records:
            if r.status != "ok":
                continue
            x, err = getattr(r, attr), 100 * max_error(r)
            if r.kind == "repeat":
                ax.scatter(x, err, marker="x", color="0.5", zorder=3)
                continue
            main.append((x, err, r.label))
            color = "k" if r.kind == "reference" else ("C0" if r.kind == "dt" else "C2")
            ax.scatter(x, err, color=color, zorder=3)
            ax.annotate(r.label, (x, err), textcoords="offset points", xytext=(5, 5), fontsize=8)
        front = pareto(main)
        if front:
            ax.step(
                [p[0] for p in front],
                [p[1] for p in front],
                where="post",
                color="C3",
                lw=1.2,
                label="Pareto front (settings)",
            )
        if math.isfinite(floor):
            ax.axhline(
                100 * floor, color="0.5", ls="--", lw=1, label=f"largest noise floor ({100 * floor:.1f} %)"
            )
        ax.axhline(100 * target, color="C1", ls=":", lw=1, label=f"target ({100 * target:.0f} %)")
        ax.scatter([], [], marker="x", color="0.5", label="perturbed repeats of the reference")
        for i, r in enumerate(r for r in records if r.status != "ok"):
            ax.annotate(
                f"{r.label}: {STATUS_TEXT.get(r.status, r.status)}, {r.wall_s:.0f} s wall",
                xy=(0.02, 0.96 - 0.05 * i),
                xycoords="axes fraction",
                fontsize=8,
                color="C3",
                va="top",
            )
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel(xlabel)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8, loc="lower left")
    axes[0].set_ylabel("largest error over the statistics, % (of the reference's range)")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def max_error(r: Record) -> float:
    vals = [r.errors.get(k, math.nan) for k in ERROR_KEYS]
    return max((v for v in vals if math.isfinite(v)), default=math.nan)


def within(r: Record, tol: dict[str, float]) -> bool:
    return r.status == "ok" and all(r.errors.get(k, math.inf) <= tol[k] * (1 + 1e-12) for k in ERROR_KEYS)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--window-s", type=float, default=10.0, help="simulated time of every run, s")
    ap.add_argument("--length-m", type=float, default=40.0, help="sheet length along the travel, m")
    ap.add_argument("--width-m", type=float, default=50.0, help="sheet width, m")
    ap.add_argument("--gap-m", type=float, default=0.5, help="gap between the cone and the sheet, m")
    ap.add_argument("--repeats", type=int, default=3, help="perturbed reference runs for the noise floor")
    ap.add_argument("--jitter-m", type=float, default=1e-5, help="sheet.jitter_m of the repeats, m")
    ap.add_argument("--dts", nargs="*", default=["2e-5", "5e-5", "1e-4", "2e-4", "auto"])
    ap.add_argument("--variant", action="append", default=[], help="LABEL:PATH=VALUE[,PATH=VALUE...]")
    ap.add_argument("--stat-window-s", type=float, default=2.0, help="width of the statistics windows, s")
    ap.add_argument("--output-interval-s", type=float, default=0.5, help="particle frames every, s")
    ap.add_argument("--target", type=float, default=0.05, help="error target (fraction)")
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "benchmarks")
    ap.add_argument("--work", type=Path, default=Path("/tmp/rubble-bench-accuracy"))
    ap.add_argument("--reuse", action="store_true", help="reuse finished runs found in --work")
    args = ap.parse_args(argv)

    t_start = time.monotonic()
    started = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    load_before = load_line()
    args.work.mkdir(parents=True, exist_ok=True)
    args.out.mkdir(parents=True, exist_ok=True)
    driver, driver_hash = snapshot_driver(args.work)
    os.environ["RUBBLE_NATIVE"] = str(driver)
    DRIVER_SHA[0] = driver_hash

    base = base_spec(args)
    der = derive(base)
    settings = settings_for(args)
    print(f"{len(settings)} runs of {args.window_s:g} s; driver {driver} ({driver_hash})", flush=True)

    records: list[Record] = []
    for i, s in enumerate(settings, 1):
        print(f"[{i}/{len(settings)}] {s.label} {' '.join(s.overrides)}", flush=True)
        rec = run_setting(s, base, args.work, args.reuse)
        records.append(rec)
        print(f"  {rec.status} wall {rec.wall_s:.1f} s cpu {rec.cpu_s:.1f} s {rec.message}", flush=True)

    ref = records[0]
    if ref.status != "ok" or not ref.results:
        print(f"the reference failed: {ref.message}", file=sys.stderr)
        return 1
    ref_s = read_series(ref.results)
    t_contact = first_contact(ref_s)
    wins = windows_for(t_contact, args.window_s, args.stat_window_s)
    if not wins:
        print(f"no statistics window fits between contact ({t_contact:.3g} s) and the end", file=sys.stderr)
        return 1
    ranges = metric_ranges(ref_s, wins[0][0], wins[-1][1])
    ref_stats = window_stats(ref_s, wins)
    break_scale = der.diameter_m / base.motion.cone_speed_m_s
    for r in records:
        if r.status != "ok" or not r.results:
            continue
        s = read_series(r.results)
        r.t_break_s = s.t_break_s
        r.broken_bonds_end = float(s.broken_bonds[-1]) if len(s.broken_bonds) else math.nan
        stats = window_stats(s, wins)
        r.errors = errors_of(stats, s.t_break_s, ref_stats, ref_s.t_break_s, ranges, break_scale)
        r.window_errors = window_errors_of(stats, ref_stats, ranges)
        whole = [(wins[0][0], wins[-1][1])]
        r.whole_errors = errors_of(
            window_stats(s, whole),
            s.t_break_s,
            window_stats(ref_s, whole),
            ref_s.t_break_s,
            ranges,
            break_scale,
        )

    repeats = [r for r in records if r.kind == "repeat" and r.status == "ok"]
    noise = {k: max((r.errors[k] for r in repeats), default=math.nan) for k in ERROR_KEYS}
    tol = {k: max(noise[k], args.target) if math.isfinite(noise[k]) else args.target for k in ERROR_KEYS}
    protocol = [r for r in records if r.kind in ("reference", "repeat") and r.status == "ok"]
    ref_walls = np.array([r.wall_s for r in protocol])
    ref_cpus = np.array([r.cpu_s for r in protocol])

    # CSV
    csv_path = args.out / "accuracy.csv"
    cols = [
        "label",
        "kind",
        "overrides",
        "dt_s",
        "steps",
        "status",
        "wall_s",
        "cpu_s",
        "speedup_wall",
        "speedup_cpu",
        *[f"err_{k}" for k in ERROR_KEYS],
        "max_err",
        *[f"max_err_window_{k + 1}" for k in range(len(wins))],
        "t_first_break_s",
        "broken_bonds_end",
        "within_noise_floor",
        "driver_sha",
        "message",
    ]
    with csv_path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for r in records:
            w.writerow(
                [
                    r.label,
                    r.kind,
                    " ".join(r.overrides),
                    f"{r.dt_s:.6g}",
                    r.steps,
                    r.status,
                    f"{r.wall_s:.2f}",
                    f"{r.cpu_s:.2f}",
                    f"{ref.wall_s / r.wall_s:.3f}" if r.status == "ok" else "",
                    f"{ref.cpu_s / r.cpu_s:.3f}" if r.status == "ok" and r.cpu_s > 0 else "",
                    *[f"{r.errors[k]:.5f}" if k in r.errors else "" for k in ERROR_KEYS],
                    f"{max_error(r):.5f}" if r.errors else "",
                    *([f"{e:.5f}" for e in r.window_errors] if r.window_errors else [""] * len(wins)),
                    f"{r.t_break_s:.6g}" if math.isfinite(r.t_break_s) else "",
                    f"{r.broken_bonds_end:.0f}" if math.isfinite(r.broken_bonds_end) else "",
                    within(r, tol) if r.kind != "reference" else "",
                    r.driver_sha,
                    r.message,
                ]
            )

    # headline: the fastest non-repeat run within the noise floor
    cands = [r for r in records if r.kind in ("dt", "variant") and within(r, tol)]
    best = min(cands, key=lambda r: r.wall_s) if cands else None

    title = (
        f"T61-like, {args.length_m:g} x {args.width_m:g} m, {ref.particles} particles, "
        f"{args.window_s:g} s window, 1 rank"
    )
    plot(records, noise, args.target, args.out / "accuracy.png", title)

    total_s = time.monotonic() - t_start
    cmd = ".venv/bin/python bench/bench_accuracy.py " + " ".join(
        shlex.quote(a) for a in (argv or sys.argv[1:])
    )
    md = report(
        args,
        cmd.strip(),
        started,
        load_before,
        driver_hash,
        base,
        der,
        ref,
        records,
        wins,
        ranges,
        ref_s,
        t_contact,
        break_scale,
        noise,
        tol,
        best,
        ref_walls,
        ref_cpus,
        total_s,
    )
    (args.out / "accuracy.md").write_text(md)
    print(md)
    return 0


def auto_dt(records: list[Record], der: Any) -> float:
    runs = [r for r in records if r.kind == "dt" and "numerics.dt_s=auto" in r.overrides]
    return runs[0].dt_s if runs else float(der.dt_auto_s)


def whole_section(records: list[Record], target: float, wins: list[tuple[float, float]]) -> list[str]:
    """The same errors over one window from first contact to the end of the last window."""
    keys = ERROR_KEYS[:-1]
    reps = [r for r in records if r.kind == "repeat" and r.whole_errors]
    noise = {k: max((r.whole_errors[k] for r in reps), default=math.nan) for k in keys}
    tol = {k: max(noise[k], target) if math.isfinite(noise[k]) else target for k in keys}
    lines = [
        "",
        f"### One window [{wins[0][0]:.2f}, {wins[-1][1]:.2f}) s (secondary)",
        "",
        "The same errors with a single window from first contact to the end of the last window: the "
        "whole-window means are less sensitive to when a slab breaks off than the 2 s windows. "
        "Within: every error at most max(noise floor, target).",
        "",
        "| run | " + " | ".join(f"{METRIC_LABELS[m]} {s}" for m in METRICS for s in STATS) + " | within |",
        "|---|" + "---:|" * len(keys) + "---|",
        "| noise floor | " + " | ".join(pct(noise[k]) for k in keys) + " | |",
    ]
    for r in records:
        if not r.whole_errors or r.kind == "reference":
            continue
        ok = all(r.whole_errors[k] <= tol[k] * (1 + 1e-12) for k in keys)
        means_ok = all(r.whole_errors[f"{m}_mean"] <= tol[f"{m}_mean"] * (1 + 1e-12) for m in METRICS)
        verdict = "yes" if ok else ("means only" if means_ok else "no")
        lines.append(f"| {r.label} | " + " | ".join(pct(r.whole_errors[k]) for k in keys) + f" | {verdict} |")
    return lines


def report(
    args: argparse.Namespace,
    cmd: str,
    started: str,
    load_before: str,
    driver_hash: str,
    base: CaseSpec,
    der: Any,
    ref: Record,
    records: list[Record],
    wins: list[tuple[float, float]],
    ranges: dict[str, float],
    ref_s: Series,
    t_contact: float,
    break_scale: float,
    noise: dict[str, float],
    tol: dict[str, float],
    best: Record | None,
    ref_walls: np.ndarray,
    ref_cpus: np.ndarray,
    total_s: float,
) -> str:
    n_rep = sum(1 for r in records if r.kind == "repeat" and r.status == "ok")
    units = {"z_max": "m", "z_min": "m", "sum_abs_dz": "m", "force_h": "N"}
    lines = [
        "# Run time vs error (issue 6)",
        "",
        f"Command: `{cmd}`  ",
        f"Started {started}; total wall time {total_s / 60:.1f} min.  ",
        f"Machine: {machine_line()}; load average {load_before} at the start, {load_line()} at the end.  ",
        f"Commit {git_head()}; driver snapshot sha256 {driver_hash}… (copied from build/native at the "
        "start).",
        "",
        "## Scene",
        "",
        f"T61 (reference Table 2: 1 layer, d = {der.diameter_m:g} m, sigma_max = tau_max = "
        f"{base.bonds.sigma_max_pa:g} Pa, kn = kt = E/d, 52/78 deg cone, water) on a **shorter sheet**: "
        f"{args.length_m:g} m x {args.width_m:g} m (T61: 100 m x 50 m), {ref.particles} particles, "
        f"{ref.bonds} bonds, {args.gap_m:g} m from the cone, cone at {base.motion.cone_speed_m_s:g} m/s. "
        f"Window: {args.window_s:g} s of simulated time; first contact (first non-zero cone force, "
        f"reference) at {t_contact:.3g} s; first bond break at {ref_s.t_break_s:.4g} s; "
        f"{ref.broken_bonds_end:.0f} bonds broken at {args.window_s:g} s. One rank, runs one after another. "
        f"Critical steps: bond lattice {der.dt_bounds_s['bond_lattice']:.3g} s (governing), "
        f"'auto' = {auto_dt(records, der):.3g} s (as run).",
        "",
        "## Statistics and errors",
        "",
        f"{len(wins)} windows of {args.stat_window_s:g} s from first contact "
        f"({', '.join(f'[{a:.2f}, {b:.2f})' for a, b in wins)} s). Per window and metric: the mean and the "
        "peak (max; min for z_min). Metrics: z_max, z_min (particle centres, m from the waterline), "
        "Σ|dz| (m), F_h = |(F_x, F_y)| the horizontal cone force (N), every 0.01 s. "
        "**Error** = the largest difference from the reference's statistic over the windows, divided by "
        "the reference's **range** of the metric from first contact to the end of the last window "
        "(normalising by the mean would blow up for z_max and z_min, which pass through 0): "
        + ", ".join(f"{METRIC_LABELS[m]} {ranges[m]:.4g} {units[m]}" for m in METRICS)
        + f". First bond break: |Δt| / (d / v_cone) = |Δt| / {break_scale:g} s.",
        "",
        f"**Noise floor**: {n_rep} repeat(s) of the reference protocol (dt = {REFERENCE_DT_S:g} s) with "
        f"perturbed initial positions (sheet.jitter_m = {args.jitter_m:g} m, seeds 1..{n_rep}); the noise "
        "floor of a statistic is the largest error among them. A setting is **within the noise floor** when "
        f"each of its errors is at most max(noise floor, {100 * args.target:g} % target).",
        "",
        "| statistic | " + " | ".join(k.replace("_", " ") for k in ERROR_KEYS) + " |",
        "|---|" + "---:|" * len(ERROR_KEYS),
        "| noise floor, % | " + " | ".join(pct(noise[k]) for k in ERROR_KEYS) + " |",
        "| tolerance, % | " + " | ".join(pct(tol[k]) for k in ERROR_KEYS) + " |",
        "",
        "## Results",
        "",
        "Errors in % (see above). Speed-up = the reference's wall time / the run's (both from "
        "RunSummary.wall_s, setup and results collection included); CPU speed-up from the solver "
        "processes' CPU time (less sensitive to the other work on the machine).",
        "",
        "| run | dt, s | steps | status | wall, s | speed-up | CPU speed-up | "
        + " | ".join(f"{METRIC_LABELS[m]} {s}" for m in METRICS for s in STATS)
        + " | t break, s | broken at end | max err | within noise |",
        "|---|---:|---:|---|---:|---:|---:|" + "---:|" * (len(METRICS) * len(STATS)) + "---:|---:|---:|---|",
    ]
    for r in records:
        ok = r.status == "ok"
        status = STATUS_TEXT.get(r.status, r.status)
        if r.status != "ok" and r.stopped_at_s is not None:
            status += f" at t = {r.stopped_at_s:.3g} s"
        within_txt = "yes" if within(r, tol) else "no"
        if r.kind in ("reference", "repeat"):
            within_txt = f"({r.kind})"
        if not ok:
            within_txt = "–"
        lines.append(
            f"| {r.label} | {r.dt_s:.3g} | {r.steps} | {status} | {r.wall_s:.1f} | "
            + (f"{ref.wall_s / r.wall_s:.2f} | " if ok else "– | ")
            + (f"{ref.cpu_s / r.cpu_s:.2f} | " if ok and r.cpu_s > 0 else "– | ")
            + " | ".join(pct(r.errors.get(f"{m}_{s}", math.nan)) for m in METRICS for s in STATS)
            + f" | {r.t_break_s:.4g} | {r.broken_bonds_end:.0f} | {pct(max_error(r)) if ok else '–'} | "
            f"{within_txt} |"
        )
    failed = [r for r in records if r.status != "ok"]
    for r in failed:
        lines += ["", f"- {r.label}: {r.message}"]
    lines += [
        "",
        "Where the runs part: per statistics window, the largest error over the eight windowed "
        "statistics, %.",
        "",
        "| run | " + " | ".join(f"[{a:.2f}, {b:.2f}) s" for a, b in wins) + " |",
        "|---|" + "---:|" * len(wins),
    ]
    for r in records:
        if r.window_errors:
            lines.append(f"| {r.label} | " + " | ".join(pct(e) for e in r.window_errors) + " |")
    lines += whole_section(records, args.target, wins)
    shas = sorted({r.driver_sha for r in records if r.driver_sha})
    if len(shas) > 1:
        lines += [
            "",
            "Driver builds (sha256 prefixes; the runs were made in more than one invocation with "
            "`--reuse`): "
            + "; ".join(f"{h}: " + ", ".join(r.label for r in records if r.driver_sha == h) for h in shas)
            + ".",
        ]
    lines += [
        "",
        f"Reference-protocol wall times (the reference and its {n_rep} repeat(s), same work): "
        f"{', '.join(f'{w:.0f}' for w in ref_walls)} s "
        f"(spread {100 * np.ptp(ref_walls) / ref_walls.mean():.0f} % of the mean); "
        f"CPU {', '.join(f'{c:.0f}' for c in ref_cpus)} s.",
        "",
        "![error vs wall time](accuracy.png)",
        "",
        "## Headline",
        "",
    ]
    if best is not None:
        worst = max(ERROR_KEYS, key=lambda k: best.errors[k] / tol[k])
        lines.append(
            f"**{best.label}** (dt = {best.dt_s:.3g} s) is the fastest setting within the noise floor: "
            f"{best.wall_s:.0f} s against {ref.wall_s:.0f} s for the reference protocol, side by side on "
            f"this machine, a **{ref.wall_s / best.wall_s:.1f}x** speed-up "
            f"({ref_walls.mean() / best.wall_s:.1f}x against the mean of the {len(ref_walls)} reference-"
            f"protocol runs; {ref.cpu_s / best.cpu_s:.1f}x in CPU time). Its largest error is "
            f"{pct(max_error(best))} %; closest to its tolerance: {worst.replace('_', ' ')} "
            f"{pct(best.errors[worst])} % (tolerance {pct(tol[worst])} %)."
        )
    else:
        lines.append("No setting stays within the noise floor: keep the reference protocol.")
        stable = [r for r in records if r.kind in ("dt", "variant") and r.status == "ok"]
        if stable:
            fast = min(stable, key=lambda r: r.wall_s)
            floor = max(v for v in noise.values() if math.isfinite(v)) if n_rep else math.nan
            lines.append("")
            lines.append(
                f"The fastest stable setting, **{fast.label}** (dt = {fast.dt_s:.3g} s), ran "
                f"{ref.wall_s / fast.wall_s:.1f}x faster in wall time ({ref.cpu_s / fast.cpu_s:.1f}x in "
                f"CPU time) than the reference protocol, with a largest error of {pct(max_error(fast))} % "
                f"against a largest noise floor of {pct(floor)} %."
            )
    big = [k for k in ERROR_KEYS if math.isfinite(noise[k]) and noise[k] > args.target]
    if big:
        lines += [
            "",
            f"The noise floor itself is above the {100 * args.target:g} % target for "
            f"{', '.join(k.replace('_', ' ') for k in big)}: a {args.jitter_m:g} m perturbation of the "
            "initial positions changes these windowed statistics by more than that (fracture is "
            "chaotic), so over this window no setting can be shown to be within 5 % of the reference; "
            "'within the noise floor' then means indistinguishable from the reference's own "
            "run-to-run scatter.",
        ]
    variants = [r for r in records if r.kind == "variant"]
    if not variants:
        lines += [
            "",
            "The speed options of the issue 'skip what a scene doesn't need' do not exist at this commit; "
            "add them with `--variant LABEL:PATH=VALUE,...` once they do.",
        ]
    lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
