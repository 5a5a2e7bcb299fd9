"""README's line per setting is bench_pareto.py's rendering of the committed benchmark CSVs."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import bench_pareto as pareto

REPO = Path(__file__).resolve().parents[2]


def test_readme_lines_per_setting_match_the_benchmarks() -> None:
    script = [sys.executable, str(REPO / "bench" / "bench_pareto.py"), "--check"]
    res = subprocess.run(script, capture_output=True, text=True, cwd=REPO)
    assert res.returncode == 0, res.stderr


def test_deterministic_cost_is_relative_to_the_reference_run(tmp_path: Path) -> None:
    path = tmp_path / "convergence_x.csv"
    rows = [
        {"dt": dt, "variant": "", "dt_s": dt, "metric": m, "error": err, "wall_s": wall}
        for dt, wall, err in (("1e-5", 100.0, 0.001), ("4e-5", 25.0, 0.02))
        for m in pareto.DETERMINISTIC
    ]
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    pts = pareto.deterministic(path, "midstep")
    assert [p.cost for p in pts] == [1.0, 0.25]
    assert [p.error for p in pts] == [0.001, 0.02]
