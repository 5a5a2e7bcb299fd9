#!/usr/bin/env python3
"""Peak memory of a case's set-up and first steps: the engine's process (scene, deck, data file) and every
solver rank, for a preset and for the same physics scaled to about a million particles (issue 25, item 2).

Each point is ``rubble run CASE --set ... --duration STEPS x dt --np RANKS`` in a subprocess; every
0.1 s the peak resident set (``VmHWM`` in /proc) of the command itself and of each ``rubble-liggghts``
rank is read, and the last reading kept (a rank's peak cannot fall, so the last reading before it
exits is its peak up to then). A scaled point keeps the preset's aspect ratio and asks for
``--particles`` (the sheet's area scaled by the ratio of particle counts).

Writes ``NAME.csv`` and ``NAME.md`` into ``--out`` (default docs/benchmarks, NAME ``memory``).

Usage::

    .venv/bin/python bench/bench_memory.py [--case T63] [--particles 1000000] [--ranks 1 2] [--out DIR]
"""

from __future__ import annotations

import argparse
import math
import shlex
import subprocess
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import psutil

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench.lib.provenance import git_commit, report_head  # noqa: E402
from bench.lib.tables import write_csv  # noqa: E402

MB = 1024.0 * 1024.0


def hwm_bytes(p: psutil.Process) -> int:
    """The process's peak resident set so far (VmHWM), bytes; 0 once it is gone."""
    try:
        for line in Path(f"/proc/{p.pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


def measure(cmd: list[str]) -> tuple[float, int, list[int]]:
    """Run ``cmd``; its wall time, its own peak RSS and each solver rank's, bytes."""
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    me = psutil.Process(proc.pid)
    own = 0
    ranks: dict[int, int] = {}
    while proc.poll() is None:
        own = max(own, hwm_bytes(me))
        try:
            for child in me.children(recursive=True):
                if child.name() == "rubble-liggghts":
                    ranks[child.pid] = max(ranks.get(child.pid, 0), hwm_bytes(child))
        except psutil.Error:
            pass
        time.sleep(0.1)
    err = proc.stderr.read() if proc.stderr else ""
    if proc.returncode != 0:
        raise SystemExit(f"{shlex.join(cmd)} failed ({proc.returncode}): {err.strip()[-400:]}")
    return time.monotonic() - t0, own, sorted(ranks.values())


def scaled_sets(case: str, particles: int) -> tuple[list[str], int, int]:
    """Overrides that scale ``case``'s sheet to about ``particles``; with its particle and bond counts."""
    from engine.cost import estimate
    from engine.presets import preset

    spec = preset(case)
    base = estimate(spec)
    k = math.sqrt(particles / base.particles)
    sets = [f"sheet.length_m={spec.sheet.length_m * k:.1f}", f"sheet.width_m={spec.sheet.width_m * k:.1f}"]
    from engine.spec import apply_overrides

    got = estimate(apply_overrides(spec, sets))
    return sets, got.particles, got.bonds


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--case", default="T63")
    ap.add_argument("--particles", type=int, default=1_000_000, help="the scaled sheet's particles")
    ap.add_argument("--ranks", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--steps", type=int, default=20, help="time steps after the set-up")
    ap.add_argument("--name", default="memory")
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "benchmarks")
    args = ap.parse_args(argv)
    commit, started = git_commit(), datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    from engine.cost import estimate
    from engine.presets import preset
    from engine.spec import apply_overrides

    rubble = str(Path(sys.executable).with_name("rubble"))
    rows: list[dict[str, Any]] = []
    base = estimate(preset(args.case))
    points: list[tuple[str, list[str], int, int]] = [(args.case, [], base.particles, base.bonds)]
    sets, n, b = scaled_sets(args.case, args.particles)
    points.append((f"{args.case} scaled", sets, n, b))
    with tempfile.TemporaryDirectory(prefix="rubble-memory-") as tmp:
        for label, sets, particles, bonds in points:
            dt = estimate(apply_overrides(preset(args.case), [*sets, "numerics.dt_s=auto"])).dt_s
            for ranks in args.ranks:
                out = Path(tmp) / f"{label.replace(' ', '_')}-{ranks}"
                cmd = [rubble, "run", args.case, "--np", str(ranks), "--quiet", "--out", str(out)]
                cmd += ["--duration", f"{max(args.steps * dt, 1e-3):.6g}"]  # the spec's least: 1 ms
                cmd += [
                    x
                    for kv in [*sets, "numerics.dt_s=auto", "outputs.bond_frames=false"]
                    for x in ("--set", kv)
                ]
                wall, own, rank_peaks = measure(cmd)
                rows.append(
                    {
                        "case": label,
                        "sets": " ".join(sets),
                        "particles": particles,
                        "bonds": bonds,
                        "ranks": ranks,
                        "wall_s": wall,
                        "engine_peak_mb": own / MB,
                        "rank_peak_mb_max": max(rank_peaks, default=0) / MB,
                        "ranks_peak_mb_sum": sum(rank_peaks) / MB,
                        "kb_per_particle_ranks": sum(rank_peaks) / 1024.0 / particles,
                        "kb_per_particle_engine": own / 1024.0 / particles,
                    }
                )
                print(f"bench_memory: {label}, {ranks} rank(s): {rows[-1]}", flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(args.out / f"{args.name}.csv", rows, float_format=".4g")
    md = report(rows, args, commit, started)
    (args.out / f"{args.name}.md").write_text(md)
    print(md)
    return 0


def report(rows: list[dict[str, Any]], args: argparse.Namespace, commit: str, started: str) -> str:
    cmd = shlex.join([".venv/bin/python", "bench/bench_memory.py", *sys.argv[1:]])
    L = [
        *report_head(f"Peak memory of set-up and first steps ({args.name})", cmd, commit, started),
        f"`rubble run` of {args.case} and of its physics on a sheet scaled to about {args.particles:,} "
        f"particles, at auto dt for {args.steps} steps (or 1 ms, the least a spec runs) after the set-up; "
        "peak resident set (VmHWM) of the "
        "engine's process (scene, deck, data file, results) and of each solver rank.",
        "",
        "| case | particles | bonds | ranks | wall, s | engine peak, MB | largest rank's peak, MB "
        "| ranks together, MB | ranks, kB per particle | engine, kB per particle |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        L.append(
            f"| {r['case']} | {r['particles']:,} | {r['bonds']:,} | {r['ranks']} | {r['wall_s']:.0f} "
            f"| {r['engine_peak_mb']:.0f} | {r['rank_peak_mb_max']:.0f} | {r['ranks_peak_mb_sum']:.0f} "
            f"| {r['kb_per_particle_ranks']:.2f} | {r['kb_per_particle_engine']:.2f} |"
        )
    return "\n".join(L) + "\n"


if __name__ == "__main__":
    raise SystemExit(main())
