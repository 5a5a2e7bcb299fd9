"""bench_accuracy's settings, ensemble members and how they run (reused where their case is unchanged)."""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import re
import resource
import shutil
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from bench.lib.series import last_metrics_time
from engine import guards
from engine.presets import REFERENCE_DT_S, preset
from engine.run import RunError, run_case
from engine.spec import CaseSpec, apply_overrides, canonical_json, derive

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
