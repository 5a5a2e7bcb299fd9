"""Running what a benchmark times: a deck under mpirun (stock LIGGGHTS or the rubble driver) and its LIGGGHTS
'Loop time', a case through engine.run, a case as a 'rubble run' command line.
"""

from __future__ import annotations

import os
import re
import resource
import shlex
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from engine.run import RunProgress, RunSummary, run_case
from engine.spec import CaseSpec

REPO = Path(__file__).resolve().parents[2]

MPI_ENV = {
    "OMPI_ALLOW_RUN_AS_ROOT": "1",
    "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1",
    "OMPI_MCA_rmaps_base_oversubscribe": "1",
}
LOOP_RE = re.compile(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms")


def find_driver(explicit: str | None) -> Path | None:
    """The rubble driver binary: ``--driver``, ``engine.native.driver_path()``, or build/native/."""
    if explicit:
        return Path(explicit)
    try:
        from engine.native import driver_path

        p = Path(driver_path())
        if p.exists():
            return p
    except Exception:  # noqa: BLE001 - module may be missing or half-written; fall back
        pass
    p = REPO / "build" / "native" / "rubble-liggghts"
    return p if p.exists() else None


@dataclass
class Timing:
    """One measured run."""

    seconds_per_step: float
    steps: int
    atoms: int
    wall_s: float
    cpu_s: float = 0.0  # CPU seconds of the whole run, all its processes


class RunError(RuntimeError):
    """A LIGGGHTS or driver run failed; carries its output."""


def run_deck(exe: Path | str, deck: Path, ranks: int, workdir: Path, log: str, timeout: float) -> Timing:
    """Run ``deck`` with ``mpirun -np ranks exe`` in ``workdir``; return the last loop's timing."""
    workdir.mkdir(parents=True, exist_ok=True)
    cmd = ["mpirun", "-np", str(ranks), str(exe), "-in", str(deck), "-echo", "none", "-log", log]
    env = {**os.environ, **MPI_ENV}
    t0 = time.perf_counter()
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    proc = subprocess.run(cmd, cwd=workdir, env=env, capture_output=True, text=True, timeout=timeout)
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    wall = time.perf_counter() - t0
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    out = proc.stdout + proc.stderr
    (workdir / "output.txt").write_text(out)
    loops = LOOP_RE.findall(out)
    if proc.returncode != 0 or not loops:
        raise RunError(f"{shlex.join(cmd)} (cwd {workdir}) exited {proc.returncode}:\n{out[-4000:]}")
    secs, procs, steps, atoms = loops[-1]
    if int(procs) != ranks:
        raise RunError(f"expected {ranks} procs, LIGGGHTS reports {procs}")
    return Timing(float(secs) / int(steps), int(steps), int(atoms), wall, cpu)


@dataclass
class Timed:
    summary: RunSummary
    run_wall_s: float  # from the first to the last progress report: the stepping itself
    peak_rss_mb: float
    extra: dict[str, Any] = field(default_factory=dict)


def run_timed(spec: CaseSpec, folder: Path) -> Timed:
    """Run ``spec`` into ``folder`` (engine.run.run_case), timing the stepping and the peak memory."""
    seen: list[RunProgress] = []
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    summary = run_case(spec, folder, on_progress=seen.append)
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    run_wall = summary.wall_s if len(seen) < 2 else seen[-1].wall_s
    # ru_maxrss is the largest child so far (kB): only meaningful when it grew with this run
    return Timed(summary, run_wall, max(peak, before) / 1024.0)


def rubble_run(case: str, duration_s: float, sets: list[str], seed: int, out: Path) -> list[str]:
    """The command line of one member: ``rubble run CASE`` on one rank with ``sets`` and the seed."""
    rubble = str(Path(sys.executable).with_name("rubble"))
    sets = [*sets, f"sheet.seed={seed}"]
    return [rubble, "run", case, "--duration", str(duration_s), "--np", "1", "--quiet", "--out", str(out),
            *(x for kv in sets for x in ("--set", kv))]  # fmt: skip
