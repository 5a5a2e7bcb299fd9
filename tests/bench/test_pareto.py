"""README's line per setting is bench_pareto.py's rendering of the committed benchmark CSVs."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

from bench import bench_pareto as pareto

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


def test_speed_comes_from_a_side_by_side_timing_where_the_ensembles_ran_apart(tmp_path: Path) -> None:
    # the new setting's ensemble ran on another day than the stored reference: its walls say nothing
    base = {"statistic": "H", "n": 32, "n_ref": 32, "ci_lo_pct": -1, "ci_hi_pct": 1, "diff_pct": 0}
    base |= {"verdict": "inconclusive", "regime_p": 1, "pushed_none": 0, "pushed_none_ref": 0, "dt_s": 2.5e-5}
    rows = [
        {
            **base,
            "setting": "stored",
            "wall_s_mean": 50.0,
            "wall_s_mean_ref": 200.0,
            "walls_side_by_side": True,
        },
        {
            **base,
            "setting": "new",
            "wall_s_mean": 20.0,
            "wall_s_mean_ref": 200.0,
            "walls_side_by_side": False,
        },
        {
            **base,
            "setting": "untimed",
            "wall_s_mean": 20.0,
            "wall_s_mean_ref": 200.0,
            "walls_side_by_side": False,
        },
    ]
    with (tmp_path / "equivalence.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    (tmp_path / "speed_new.csv").write_text(
        "pair,seed,setting,wall_s\n0,1,new,20\n0,1,reference: dt = 1e-5,50\n"
        "1,2,new,21\n1,2,reference: dt = 1e-5,63\n"
    )
    got = {s.label: s for s in pareto.statistical(tmp_path / "equivalence.csv")}
    assert got["stored"].speedup == 4.0 and got["stored"].speed_from == ""
    assert got["new"].speedup == (2.5 + 3.0) / 2 and got["new"].speed_from == "speed_new.md"
    assert pareto.speed_text(got["new"]) == "**2.75x faster** (side by side, speed_new.md)."
    assert pareto.speed_text(got["untimed"]) == "speed not measured side by side."
