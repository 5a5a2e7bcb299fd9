"""The rubble command line: presets, show, run."""

import json
import subprocess
import sys
from pathlib import Path

import yaml


def rubble(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "cli", *args], capture_output=True, text=True, cwd=cwd)


def test_presets_table_lists_table_2() -> None:
    out = rubble("presets")
    assert out.returncode == 0
    rows = [ln.split()[0] for ln in out.stdout.splitlines()[2:]]
    assert rows[:3] == ["T52", "T53", "T54"] and "T71" in rows and "T47" in rows
    t63 = next(ln for ln in out.stdout.splitlines() if ln.startswith("T63"))
    assert "0.3798" in t63 and "1e+05" in t63


def test_show_resolves_derived_values() -> None:
    out = rubble("show", "T65", "--json", "--set", "bonds.sigma_max_pa=80000")
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert data["spec"]["bonds"]["sigma_max_pa"] == 80000
    assert data["derived"]["kn_pa_m"] == 2e9  # E/d for d = 0.5 m
    assert data["derived"]["diameter_m"] == 0.5


def test_show_reports_bad_input_with_the_field() -> None:
    out = rubble("show", "T61", "--set", "sheet.layers=0")
    assert out.returncode == 2
    assert "sheet.layers" in out.stderr and "greater than or equal to 1" in out.stderr


def test_run_prints_summary_and_writes_results(tmp_path: Path) -> None:
    spec = {
        "name": "cli-tiny",
        "sheet": {"length_m": 10, "width_m": 8, "gap_to_cone_m": 0.1},
        "cone": {"waterline_diameter_m": 3, "depth_below_m": 2, "height_above_m": 3, "upper_slope_deg": None},
        "numerics": {"dt_s": 1e-4, "output_interval_s": 0.25, "force_interval_s": 0.01},
    }
    (tmp_path / "case.yaml").write_text(yaml.safe_dump(spec))
    out = rubble("run", "case.yaml", "--duration", "0.5", "--out", "run", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "100.0 %" in out.stderr  # the progress bar reached the end
    assert "particles" in out.stdout and "z_max_m" in out.stdout
    assert (tmp_path / "run" / "results.h5").is_file()
    assert out.stdout.strip().endswith("results.h5")
