#!/usr/bin/env python3
"""Where a bonded step's time goes: a running case sampled by ``perf``, on the intact sheet and once the
cone has made rubble, on 1 and 2 ranks (issue 25, "Profile first").

The case (default: T63's physics, three layers of d = 0.38 m, on a ``--length`` x ``--width`` sheet
with the cone ``--gap`` away, at auto dt) runs through :func:`engine.run.run_case` as usual. When its
simulated time passes ``--intact-at`` (before the cone touches) and again at ``--rubble-at`` (after it
has broken the edge and piled it), ``perf record -e cpu-clock`` attaches to every rank for
``--window`` seconds of wall time; then the run is stopped. Each sample is put in one part of the step
by the function it fell in (:data:`PARTS`, first match): LIGGGHTS' granular pair (contacts of unbonded
particles), neighbour lists, communication and MPI, the cone's mesh and the walls, the integrator, the
native bond model (bonds, contacts of bonded pairs, per-atom sums), buoyancy and drag, output, and the
rest. ``cpu-clock`` samples only while a rank runs, so the shares hold on a loaded machine; the
per-step time does not and is not reported.

Writes ``NAME.csv`` (part, state, ranks, share %), ``NAME.md`` and ``NAME_top.txt`` (the 40 hottest
functions of each profile) into ``--out`` (default docs/benchmarks, NAME ``profile``). Needs ``perf``
(Debian's linux-perf).

Usage::

    .venv/bin/python bench/bench_profile.py [--case T63] [--ranks 1 2] [--out DIR]
"""

from __future__ import annotations

import argparse
import re
import shlex
import subprocess
import sys
import tempfile
import threading
import time
from collections import defaultdict
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench.lib.provenance import git_commit, report_head  # noqa: E402
from bench.lib.tables import write_csv  # noqa: E402

PARTS: list[tuple[str, str]] = [
    # (part, regular expression on "SYMBOL (LIBRARY)"), first match wins; the native model's functions
    # by their source files' names (engine/native/src)
    ("bonds: batch (forces, moments, break test)", r"rubble::.*(dispatch<|bond_kernel|BondBatch|bond_batch)"),
    ("bonds: contacts of bonded pairs", r"rubble::.*(contact_block|contact_body|ContactBatch|BondedContact)"),
    ("bonds: per-atom sums", r"rubble::.*(sum<|LoadSums|load_sums)"),
    ("bonds: lists, sync, outputs, guards", r"rubble::(?!WaterDrag)"),
    ("buoyancy and drag", r"FixBuoyancy|WaterDrag"),
    ("gravity and fix external (the native model's hook)", r"FixGravity|FixExternal"),
    (
        "cone mesh and walls",
        r"FixWallGran|FixMesh|TriMesh|MultiNodeMesh|MeshModule|MeshMover|ContactHistoryMesh",
    ),
    ("granular pair (contacts of unbonded particles)", r"PairGran|PairStyles::Granular|ContactModel"),
    ("neighbour lists", r"Neighbor|NPair|NBin|NStencil|half_bin|granular_bin"),
    ("integrator", r"FixNVESphere|FixNVE"),
    ("communication and MPI", r"Comm|libmpi|ompi|opal|pmix|mca_|btl|libopen|PMPI|MPI_"),
    ("output", r"Dump|Output|Thermo|FixPrint"),
    ("kernel and C library (memset, copies, system calls)", r"\[kernel|libc\.so|libm\.so|libstdc|\[vdso\]"),
]


def part_of(symbol: str) -> str:
    for name, pattern in PARTS:
        if re.search(pattern, symbol):
            return name
    return "other LIGGGHTS (fixes, modify, setup)"


def perf_shares(perf_data: Path) -> tuple[dict[str, float], list[str]]:
    """Share of samples per part (%) and the hottest functions, from ``perf report``."""
    out = subprocess.run(
        ["perf", "report", "-i", str(perf_data), "--stdio", "--no-children", "--sort", "dso,symbol",
         "--percent-limit", "0", "-q"],
        capture_output=True, text=True, check=True,
    ).stdout  # fmt: skip
    shares: dict[str, float] = defaultdict(float)
    top: list[str] = []
    for line in out.splitlines():
        m = re.match(r"\s*([0-9.]+)%\s+(\S+)\s+\[[.k]\]\s+(.*?)(\s+-\s+-)?\s*$", line)
        if not m:
            continue
        pct, dso, sym = float(m[1]), m[2], m[3].strip()
        shares[part_of(f"{sym} ({dso})")] += pct
        if len(top) < 40:
            top.append(f"{pct:6.2f} %  {sym}  ({dso})")
    return dict(shares), top


def broken_bonds(folder: Path) -> int:
    """Bonds broken so far: the lines of the run's break log (engine.guards reads the same file)."""
    try:
        with (folder / "breaks.txt").open() as f:
            return max(0, sum(1 for _ in f) - 1)  # less its header
    except OSError:
        return 0


def rank_pids(folder: Path) -> list[int]:
    from jobs.procs import processes_in

    return [p.pid for p in processes_in(folder) if p.name() == "rubble-liggghts"]


def profile_run(
    args: argparse.Namespace, ranks: int, tmp: Path
) -> list[tuple[str, dict[str, float], list[str]]]:
    """Run the case on ``ranks`` ranks; perf at the intact and rubble times; the shares of each."""
    from engine.presets import preset
    from engine.run import RunError, run_case
    from engine.spec import apply_overrides

    sets = [
        f"sheet.length_m={args.length:g}", f"sheet.width_m={args.width:g}",
        f"sheet.gap_to_cone_m={args.gap:g}",
        "numerics.dt_s=auto", "numerics.break_test=midstep", f"numerics.duration_s={args.rubble_at + 60:g}",
        f"numerics.ranks={ranks}", "outputs.bond_frames=false", *args.set,
    ]  # fmt: skip
    spec = apply_overrides(preset(args.case), sets)
    folder = tmp / f"{args.case}-{ranks}"
    marks = [("intact", args.intact_at), ("rubble", args.rubble_at)]
    results: list[tuple[str, dict[str, float], list[str]]] = []
    state = {"t": 0.0, "stop": False}

    def on_progress(p: Any) -> None:
        state["t"] = p.time_s

    def sampler() -> None:
        for label, at in marks:
            while state["t"] < at and not state["stop"]:
                time.sleep(0.2)
            pids = rank_pids(folder)
            if not pids:
                break
            t0, broken0 = state["t"], broken_bonds(folder)
            data = tmp / f"perf-{ranks}-{label}.data"
            cmd = ["perf", "record", "-q", "-e", "cpu-clock", "-F", "499", "-o", str(data),
                   "-p", ",".join(map(str, pids)), "--", "sleep", f"{args.window:g}"]  # fmt: skip
            subprocess.run(cmd, capture_output=True, check=True)
            shares, top = perf_shares(data)
            where = f"t = {t0:.2f}-{state['t']:.2f} s, {broken0}-{broken_bonds(folder)} bonds broken"
            results.append((f"{label} ({where})", shares, top))
            print(f"bench_profile: {ranks} rank(s), {label}, {where}", flush=True)
        state["stop"] = True

    thread = threading.Thread(target=sampler, daemon=True)
    thread.start()
    try:
        run_case(
            spec, folder, on_progress=on_progress, should_cancel=lambda: bool(state["stop"]), collect=False
        )
    except RunError as exc:
        if not state["stop"]:
            raise
        print(f"bench_profile: run stopped ({exc})")
    thread.join(timeout=args.window + 60)
    return results


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--case", default="T63")
    ap.add_argument("--length", type=float, default=12.0, help="sheet length, m")
    ap.add_argument("--width", type=float, default=26.0, help="sheet width, m")
    ap.add_argument("--gap", type=float, default=0.5, help="cone to sheet at the start, m")
    ap.add_argument("--intact-at", type=float, default=0.1, help="simulated s of the intact profile")
    ap.add_argument("--rubble-at", type=float, default=2.5, help="simulated s of the rubble profile")
    ap.add_argument("--window", type=float, default=20.0, help="wall s sampled each time")
    ap.add_argument("--ranks", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--set", action="append", default=[], help="more PATH=VALUE overrides")
    ap.add_argument("--name", default="profile")
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "benchmarks")
    args = ap.parse_args(argv)
    commit, started = git_commit(), datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    rows: list[dict[str, Any]] = []
    tops: list[str] = []
    with tempfile.TemporaryDirectory(prefix="rubble-profile-") as tmp:
        for ranks in args.ranks:
            for label, shares, top in profile_run(args, ranks, Path(tmp)):
                for part, pct in sorted(shares.items(), key=lambda kv: -kv[1]):
                    rows.append({"state": label, "ranks": ranks, "part": part, "share_pct": pct})
                tops += [f"## {label}, {ranks} rank(s)", *top, ""]
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(args.out / f"{args.name}.csv", rows, float_format=".3g")
    (args.out / f"{args.name}_top.txt").write_text("\n".join(tops) + "\n")
    md = report(rows, args, commit, started)
    (args.out / f"{args.name}.md").write_text(md)
    print(md)
    return 0


def report(rows: list[dict[str, Any]], args: argparse.Namespace, commit: str, started: str) -> str:
    cols = sorted(
        {(r["state"], r["ranks"]) for r in rows}, key=lambda c: (c[1], not c[0].startswith("intact"))
    )
    parts = sorted(
        {r["part"] for r in rows}, key=lambda p: -sum(r["share_pct"] for r in rows if r["part"] == p)
    )
    cmd = shlex.join([".venv/bin/python", "bench/bench_profile.py", *sys.argv[1:]])
    L = [
        *report_head(f"Where a step's time goes ({args.name})", cmd, commit, started),
        f"{args.case}'s physics on a {args.length:g} m x {args.width:g} m sheet, "
        f"the cone {args.gap:g} m away, "
        f"auto dt; `perf record -e cpu-clock` on every rank for {args.window:g} s of wall time at "
        f"t = {args.intact_at:g} s (intact: before the cone touches) and t = {args.rubble_at:g} s (rubble; "
        "the columns give the simulated time each window covered). "
        "Shares of the samples, %, by the part of the step the function belongs to (bench_profile.PARTS; "
        f"the hottest functions: [{args.name}_top.txt]({args.name}_top.txt)).",
        "",
        "| part | " + " | ".join(f"{s}, {r} rank{'s' if r > 1 else ''}" for s, r in cols) + " |",
        "|---|" + "---|" * len(cols),
    ]
    for part in parts:
        cells = []
        for s, r in cols:
            v = sum(x["share_pct"] for x in rows if x["part"] == part and x["state"] == s and x["ranks"] == r)
            cells.append(f"{v:.1f}")
        L.append(f"| {part} | " + " | ".join(cells) + " |")
    return "\n".join(L) + "\n"


if __name__ == "__main__":
    raise SystemExit(main())
