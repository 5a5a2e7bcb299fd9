"""The native driver: its kernel unit test, error reporting, cancel without orphans."""

import subprocess
import time
from pathlib import Path

import psutil
import pytest

from engine import deck as dk
from engine import native


def test_bond_kernel_unit_checks_pass() -> None:
    exe = native.driver_path().parent / "bond-kernel-test"
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=False)
    assert out.returncode == 0, out.stdout
    assert "0 failed" in out.stdout


def test_driver_reports_version() -> None:
    out = subprocess.run([str(native.driver_path()), "--version"], capture_output=True, text=True, check=True)
    assert out.stdout.startswith("rubble-liggghts")


def _tiny_deck(folder: Path, extra: list[str]) -> Path:
    d = dk.Deck("test")
    dk.header(d)
    dk.box(d, (-2, -2, -2), (2, 2, 2))
    dk.neighbor(d, 0.1)
    dk.contact_model(d, dk.ContactMaterial(), 0.5, 900, 0.5)
    dk.timestep(d, 1e-5)
    d.add(
        "one sphere",
        "create_atoms 1 single 0 0 0",
        "set atom 1 diameter 1 density 900",
        "fix nve all nve/sphere",
    )
    d.add("test lines", *extra)
    return d.write(folder / "in.test")


def test_failed_run_gives_one_line_reason(tmp_path: Path) -> None:
    deck = _tiny_deck(tmp_path, ["rubble_bonds kn 1e9 kt 1e9 sigma_max -1 tau_max 1"])
    result = native.launch(deck, cwd=tmp_path)
    assert not result.ok
    reason = native.failure_reason(result)
    assert reason == "LIGGGHTS: rubble_bonds: sigma_max and tau_max must be > 0"


def test_unknown_directive_is_an_error(tmp_path: Path) -> None:
    result = native.launch(_tiny_deck(tmp_path, ["rubble_frobnicate 1"]), cwd=tmp_path)
    assert not result.ok
    assert "unknown rubble directive rubble_frobnicate" in native.failure_reason(result)


def test_progress_is_reported(tmp_path: Path) -> None:
    seen: list[native.Progress] = []
    result = native.launch(
        _tiny_deck(tmp_path, ["rubble_run steps 300 every 100"]), cwd=tmp_path, on_progress=seen.append
    )
    assert result.ok
    assert [p.step for p in seen] == [100, 200, 300]
    assert seen[-1].fraction == 1.0
    assert seen[0].time_s == pytest.approx(1e-3)


def _solver_processes(deck: Path) -> list[psutil.Process]:
    """mpirun and ranks of this test's run: every process whose command line names its deck."""
    found = []
    for p in psutil.process_iter(["cmdline"]):
        if str(deck.resolve()) in " ".join(p.info["cmdline"] or []):
            found.append(p)
    return found


def test_cancel_ends_mpirun_and_every_rank(tmp_path: Path) -> None:
    deck = _tiny_deck(tmp_path, ["rubble_run steps 100000000 every 1000"])
    started = time.monotonic()
    seen: list[native.Progress] = []
    alive: list[int] = []

    def cancel() -> bool:
        if seen and not alive:
            alive.append(len(_solver_processes(deck)))
        return bool(seen) and time.monotonic() - started > 1.0

    result = native.launch(deck, ranks=2, cwd=tmp_path, on_progress=seen.append, should_cancel=cancel)
    assert seen, "the run never reported progress"
    assert alive and alive[0] >= 3, f"expected mpirun and 2 ranks while running, saw {alive}"
    assert result.returncode != 0
    assert result.wall_s < 30
    deadline = time.monotonic() + 10
    while _solver_processes(deck) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert _solver_processes(deck) == []
