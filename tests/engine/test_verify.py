"""`rubble verify`: every verification case runs real LIGGGHTS and meets its tolerance."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from engine import verify


@pytest.mark.parametrize("case", list(verify.CASES))
def test_case_meets_its_tolerances(case: str, tmp_path: Path) -> None:
    checks = verify.run_cases([case], tmp_path)
    assert checks
    failed = [c.as_dict() for c in checks if not c.passed]
    assert not failed, failed


@pytest.mark.parametrize("case", [c for c in verify.CASES if c != "contact"])  # contact has no bonds
def test_case_meets_its_tolerances_with_mixed_precision_bonds(case: str, tmp_path: Path) -> None:
    checks = verify.run_cases([case], tmp_path, precision="mixed")
    assert checks
    failed = [c.as_dict() for c in checks if not c.passed]
    assert not failed, failed
    decks = [p.read_text() for p in tmp_path.rglob("in.*")]
    bond_lines = [ln for d in decks for ln in d.splitlines() if ln.startswith("rubble_bonds")]
    assert bond_lines and all(" precision mixed " in ln for ln in bond_lines)


def test_unknown_precision_is_refused() -> None:
    with pytest.raises(ValueError, match="precision must be one of"):
        verify.run_cases(["strength"], precision="half")


def test_check_arithmetic() -> None:
    ok = verify.Check("c", "q", 2.0, 2.01, 0.01)
    assert ok.error == pytest.approx(0.005) and ok.passed
    bad = verify.Check("c", "q", 2.0, 2.1, 0.01)
    assert not bad.passed
    nan = verify.Check("c", "q", 2.0, float("nan"), 0.01)
    assert not nan.passed
    absolute = verify.Check("c", "q", 0.0, 1e-10, 1e-9, mode="abs")
    assert absolute.passed


def test_cli_json_and_exit_code(tmp_path: Path) -> None:
    out = subprocess.run(
        [sys.executable, "-m", "cli", "verify", "strength", "--json", "--keep", str(tmp_path)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert out.returncode == 0, out.stderr
    rows = json.loads(out.stdout)
    assert {r["case"] for r in rows} == {"strength"}
    assert all(r["passed"] for r in rows)
    assert (tmp_path / "strength" / "breaks.txt").is_file()


def test_cli_rejects_unknown_case() -> None:
    out = subprocess.run([sys.executable, "-m", "cli", "verify", "nope"], capture_output=True, text=True)
    assert out.returncode == 2
    assert "unknown verification case" in out.stderr


REPO = Path(__file__).resolve().parents[2]


def test_readme_verification_table_is_generated_from_the_saved_json(tmp_path: Path) -> None:
    """README's table is scripts/verify_table.py's rendering of docs/verify.json, and that JSON is a
    full, passing `rubble verify --json` (every case, every check)."""
    saved = json.loads((REPO / "docs" / "verify.json").read_text())
    assert {c["case"] for c in saved} == set(verify.CASES)
    assert saved and all(c["passed"] for c in saved)
    script = [sys.executable, str(REPO / "scripts" / "verify_table.py")]
    assert subprocess.run([*script, "--check"], capture_output=True, text=True).returncode == 0
    # the check can fail: a README whose table was edited by hand
    readme = tmp_path / "README.md"
    readme.write_text((REPO / "README.md").read_text().replace("4 of 4", "4 of 5"))
    args = ["--check", "--readme", str(readme), "--json", str(REPO / "docs" / "verify.json")]
    edited = subprocess.run([*script, *args], capture_output=True, text=True)
    assert edited.returncode == 1 and "differs" in edited.stdout
