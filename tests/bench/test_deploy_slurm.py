"""bench_deploy's report: what the Slurm executor adds per case is read against the local executor at the
same concurrency (the bench itself runs on a real one-node cluster; docs/benchmarks/deploy.md)."""

from __future__ import annotations

import argparse

from bench import bench_deploy as bd


def test_slurm_overhead_is_the_run_wall_less_the_local_ones() -> None:
    sweeps = [
        {"executor": e, "concurrent": 1, "sweep_wall_s": w} for e, w in (("local", 8.0), ("slurm", 20.0))
    ]
    rows = [
        {"executor": "local", "concurrent": 1, "run_wall_s": 1.0, "slurm_submit_to_start_s": None,
         "claim_to_job_start_s": None},
        {"executor": "slurm", "concurrent": 1, "run_wall_s": 3.5, "slurm_submit_to_start_s": 1.0,
         "claim_to_job_start_s": 1.5},
    ]  # fmt: skip
    args = argparse.Namespace(cases=8, duration=5.0, name="deploy")
    md = bd.report(sweeps, rows, args, "abc1234", "2026-12-24 06:00 UTC")
    assert "| local | 1 | 8.0 | 1.0 | – | – | – |" in md
    assert "| slurm | 1 | 20.0 | 3.5 | +2.5 | 1.0 | 1.5 |" in md
    assert "Commit abc1234" in md
