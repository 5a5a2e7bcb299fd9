"""The rubble command line (cli/): presets, show, run; the engine's verbs need nothing above engine."""

import json
import subprocess
import sys
from pathlib import Path

import yaml

from engine.field_cases import FIELD_CASES

TINY_CLI_SPEC = {
    "name": "cli-tiny",
    "sheet": {"length_m": 10, "width_m": 8, "gap_to_cone_m": 0.1},
    "cone": {"waterline_diameter_m": 3, "depth_below_m": 2, "height_above_m": 3, "upper_slope_deg": None},
    "numerics": {"dt_s": 1e-4, "output_interval_s": 0.25, "force_interval_s": 0.01},
}


def rubble(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "cli", *args], capture_output=True, text=True, cwd=cwd)


def test_presets_table_lists_table_2_and_the_field_cases() -> None:
    out = rubble("presets")
    assert out.returncode == 0
    lines = out.stdout.splitlines()
    assert lines[0].startswith("Reference cases")
    rows = [ln.split()[0] for ln in lines[3:] if ln.strip()]
    assert rows[:3] == ["T52", "T53", "T54"] and "T71" in rows and "T47" in rows
    t63 = next(ln for ln in lines if ln.startswith("T63"))
    assert "0.3798" in t63 and "1e+05" in t63
    # the field cases in a table of their own, below a heading that says so
    field = lines.index(next(ln for ln in lines if ln.startswith("Field cases")))
    assert field > lines.index(t63)
    cb = next(ln for ln in lines if ln.startswith("CB075-F07-V01")).split()
    assert cb[1:4] == ["40x40", "0.75", "0.7"] and cb[-3:] == ["0.1", "52", "151"]  # speed, cone, t
    # and the variants of the 1 m cases: a 30 deg cone, a 60 m sheet (35 m of travel at 1 m/s: 36 s)
    s30 = next(ln for ln in lines if ln.startswith("CB100-F05-V10-S30")).split()
    l60 = next(ln for ln in lines if ln.startswith("CB100-F05-V10-L60")).split()
    assert s30[-2] == "30" and l60[1] == "60x40" and l60[-1] == "36"
    assert sum(ln.startswith("CB") for ln in lines) == len(FIELD_CASES)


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
    (tmp_path / "case.yaml").write_text(yaml.safe_dump(TINY_CLI_SPEC))
    out = rubble("run", "case.yaml", "--duration", "0.5", "--out", "run", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "100.0 %" in out.stderr  # the progress bar reached the end
    assert "particles" in out.stdout and "z_max_m" in out.stdout
    assert (tmp_path / "run" / "results.h5").is_file()
    assert out.stdout.strip().endswith("results.h5")


BLOCK_ABOVE_ENGINE = """
import sys
from importlib.abc import MetaPathFinder

BLOCKED = {"service", "worker", "jobs", "fastapi", "starlette", "celery", "kombu", "sqlalchemy", "redis"}
BLOCKED |= {"httpx"}


class Block(MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCKED:
            raise ImportError(f"blocked: {name}")
        return None


sys.meta_path.insert(0, Block())
from cli.main import main

sys.exit(main(sys.argv[1:]))
"""


def test_engine_verbs_run_without_the_service_packages(tmp_path: Path) -> None:
    # presets, show and run are the engine's: they work with every package of the service, the worker
    # and the API client made unimportable
    (tmp_path / "case.yaml").write_text(yaml.safe_dump(TINY_CLI_SPEC))
    for args in (["presets"], ["show", "T61"], ["run", "case.yaml", "--duration", "0.2", "--out", "run"]):
        cmd = [sys.executable, "-c", BLOCK_ABOVE_ENGINE, *args]
        out = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path)
        assert out.returncode == 0, (args, out.stderr[-500:])
    assert (tmp_path / "run" / "results.h5").is_file()
    # and the block is real: a verb of the service fails under it
    out = subprocess.run([sys.executable, "-c", BLOCK_ABOVE_ENGINE, "serve"], capture_output=True, text=True)
    assert out.returncode != 0 and "blocked" in out.stderr
