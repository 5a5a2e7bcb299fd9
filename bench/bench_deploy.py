#!/usr/bin/env python3
"""A sweep of small cases through the whole service, on the local executor and on a one-node Slurm
cluster, with 1 and 2 cases at once: the sweep's wall time and what the scheduler adds per case (issue 27).

For each executor (``local``, ``slurm``) and each concurrency (1, 2 workers of one case each), a fresh
stack (Redis, SQLite, the API, the workers; for Slurm also ``jobs.local_slurm``'s cluster) runs one
sweep of ``--cases`` tiny cases (``engine.examples.tiny_case``, ``--duration`` simulated s, the
cases differing in bond strength). Measured per case: the case's run wall time (the worker's), and for
Slurm jobs the scheduler's own ``SubmitTime`` → ``StartTime`` (1 s resolution) and the case's claim →
the job's start (``started_at`` → ``StartTime``). Per sweep: first submission to last case finished.

Writes ``NAME.csv`` (one row per case), ``NAME.md`` and ``NAME.png`` into ``--out`` (default
docs/benchmarks, NAME ``deploy``). Needs root and Debian's slurm-wlm and munge (``make setup``).

Usage::

    .venv/bin/python bench/bench_deploy.py [--cases 8] [--duration 5] [--out DIR]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from contextlib import ExitStack
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench.lib.provenance import git_commit, report_head  # noqa: E402
from bench.lib.stack import stack  # noqa: E402
from bench.lib.tables import write_csv  # noqa: E402

Row = dict[str, Any]


def slurm_times(folder: Path) -> tuple[datetime | None, datetime | None]:
    """The job's SubmitTime and StartTime (UTC; slurmctld writes local time, this host's zone)."""
    import subprocess

    from jobs import slurm

    job_id = slurm.recorded_job(folder)
    if job_id is None:
        return None, None
    out = subprocess.run(["scontrol", "show", "job", "-o", job_id], capture_output=True, text=True).stdout
    fields = dict(x.split("=", 1) for x in out.split() if "=" in x)

    def stamp(key: str) -> datetime | None:
        raw = fields.get(key, "")
        try:
            return datetime.fromisoformat(raw).astimezone(UTC)
        except ValueError:
            return None

    return stamp("SubmitTime"), stamp("StartTime")


def run_sweep(http: Any, data: Path, cases: int, duration_s: float) -> tuple[float, list[Row]]:
    from engine.examples import tiny_case

    grid = {"bonds.sigma_max_pa": [80_000.0 + 2_500.0 * k for k in range(cases)]}
    t0 = time.monotonic()
    r = http.post("/sweeps", json={"name": "bench", "base": {"spec": tiny_case(duration_s)}, "grid": grid})
    r.raise_for_status()
    sweep_id = r.json()["id"]
    while True:
        sweep = http.get(f"/sweeps/{sweep_id}").json()
        if sweep["done"]:
            break
        time.sleep(0.2)
    wall = time.monotonic() - t0
    rows = []
    for p in sweep["points"]:
        c = http.get(f"/cases/{p['case_id']}").json()
        if c["status"] != "succeeded":
            raise SystemExit(f"case {c['id']} {c['status']}: {c.get('error')}")
        started = datetime.fromisoformat(c["started_at"].replace("Z", "+00:00"))
        finished = datetime.fromisoformat(c["finished_at"].replace("Z", "+00:00"))
        submit, start = slurm_times(data / "cases" / c["id"])
        rows.append(
            {
                "case": c["id"],
                "run_wall_s": (finished - started).total_seconds(),
                "slurm_submit_to_start_s": (start - submit).total_seconds() if submit and start else None,
                "claim_to_job_start_s": (start - started).total_seconds() if start else None,
            }
        )
    return wall, rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", type=int, default=8)
    ap.add_argument("--duration", type=float, default=5.0, help="simulated s per case")
    ap.add_argument("--name", default="deploy")
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "benchmarks")
    args = ap.parse_args(argv)
    commit, started = git_commit(), datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")

    from jobs import local, local_slurm

    reason = local_slurm.missing_reason()
    if reason:
        print(f"bench_deploy: {reason}", file=sys.stderr)
        return 2
    rows: list[Row] = []
    sweeps: list[Row] = []
    with ExitStack() as es, tempfile.TemporaryDirectory(prefix="rubble-bench-deploy-") as tmp:
        redis_url = es.enter_context(local.redis_server())
        cluster = es.enter_context(local_slurm.slurm_cluster())
        import os

        os.environ.update(cluster.env)
        for executor in ("local", "slurm"):
            for workers in (1, 2):
                data = Path(tmp) / f"{executor}-{workers}"
                with stack(data, redis_url, executor, workers) as http:
                    wall, got = run_sweep(http, data, args.cases, args.duration)
                for r in got:
                    rows.append({"executor": executor, "concurrent": workers, **r})
                sweeps.append({"executor": executor, "concurrent": workers, "sweep_wall_s": wall})
                print(f"bench_deploy: {executor}, {workers} at once: {wall:.1f} s", flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(args.out / f"{args.name}.csv", rows, float_format=".4g")
    plot(sweeps, rows, args)
    md = report(sweeps, rows, args, commit, started)
    (args.out / f"{args.name}.md").write_text(md)
    print(md)
    return 0


def _mean(rows: list[Row], key: str) -> float:
    vals = [float(r[key]) for r in rows if r.get(key) is not None]
    return float(np.mean(vals)) if vals else float("nan")


def plot(sweeps: list[Row], rows: list[Row], args: argparse.Namespace) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.6))
    labels = [f"{s['executor']}\n{s['concurrent']} at once" for s in sweeps]
    a.bar(labels, [s["sweep_wall_s"] for s in sweeps], color=["C0", "C0", "C1", "C1"])
    a.set_ylabel(f"sweep of {args.cases} cases, wall s")
    a.set_title("Sweep wall time")
    slurm = [s for s in sweeps if s["executor"] == "slurm"]
    for i, s in enumerate(slurm):
        mine = [r for r in rows if r["executor"] == "slurm" and r["concurrent"] == s["concurrent"]]
        b.bar(
            i - 0.2,
            _mean(mine, "slurm_submit_to_start_s"),
            0.4,
            color="C1",
            label="sbatch -> start" if i == 0 else None,
        )
        b.bar(
            i + 0.2,
            _mean(mine, "claim_to_job_start_s"),
            0.4,
            color="C2",
            label="claim -> start" if i == 0 else None,
        )
    b.set_xticks(range(len(slurm)), [f"{s['concurrent']} at once" for s in slurm])
    b.set_ylabel("mean per case, s (Slurm: 1 s resolution)")
    b.set_title("What the scheduler adds per case")
    b.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out / f"{args.name}.png", dpi=110)
    plt.close(fig)


def report(sweeps: list[Row], rows: list[Row], args: argparse.Namespace, commit: str, started: str) -> str:
    cmd = f".venv/bin/python bench/bench_deploy.py --cases {args.cases} --duration {args.duration:g}"
    L = [
        *report_head("A sweep through the service: local executor and Slurm (deploy)", cmd, commit, started),
        f"Each sweep: {args.cases} tiny cases ({args.duration:g} s simulated, one rank each, bond strength "
        "varied) submitted as one `POST /sweeps`, on a fresh stack (Redis, SQLite, the API, 1 or 2 "
        "workers of one case each); the Slurm rows on a one-node cluster of this host (jobs/local_slurm.py, "
        "every job polled each second). *Added per case*: the Slurm case's run wall time (claim to "
        "finish, as the worker sees it) less the local one's at the same concurrency: submission, the "
        "wait for the allocation, the job's start, the polls that notice its end.",
        "",
        "| executor | cases at once | sweep wall, s | run wall per case, s (mean) "
        "| added per case vs local, s | sbatch → start, s (mean) | claim → job start, s (mean) |",
        "|---|---|---|---|---|---|---|",
    ]
    local_wall = {
        s["concurrent"]: _mean(
            [r for r in rows if r["executor"] == "local" and r["concurrent"] == s["concurrent"]], "run_wall_s"
        )
        for s in sweeps
    }
    for s in sweeps:
        mine = [r for r in rows if r["executor"] == s["executor"] and r["concurrent"] == s["concurrent"]]
        sub = _mean(mine, "slurm_submit_to_start_s")
        claim = _mean(mine, "claim_to_job_start_s")
        run_wall = _mean(mine, "run_wall_s")
        added = "–" if s["executor"] == "local" else f"{run_wall - local_wall[s['concurrent']]:+.1f}"
        cells = [s["executor"], str(s["concurrent"]), f"{s['sweep_wall_s']:.1f}", f"{run_wall:.1f}", added]
        cells += ["–" if np.isnan(v) else f"{v:.1f}" for v in (sub, claim)]
        L.append("| " + " | ".join(cells) + " |")
    L += ["", f"![deploy]({args.name}.png)", ""]
    return "\n".join(L) + "\n"


if __name__ == "__main__":
    raise SystemExit(main())
