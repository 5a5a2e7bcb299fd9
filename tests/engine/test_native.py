"""The native driver: its kernel unit test, error reporting, cancel without orphans."""

import json
import os
import shutil
import subprocess
import sys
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


def _cpu_flags() -> set[str]:
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("flags"):
            return set(line.split(":", 1)[1].split())
    return set()


def test_bond_batch_runs_the_widest_build_the_cpu_has_and_can_be_told_otherwise() -> None:
    # The scalar baseline batch costs 3x stock on an AVX2-only CPU; the AVX2 build about 1.7x.
    exe = native.driver_path().parent / "bond-kernel-test"
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout
    flags = _cpu_flags()
    if {"avx512f", "avx512dq", "avx512vl", "avx512bw", "avx512cd"} <= flags:
        expected = "avx512"
    elif {"avx2", "fma", "bmi1", "bmi2", "f16c", "abm", "movbe"} <= flags:
        expected = "avx2"
    else:
        expected = "baseline"
    assert f"bond_batch() runs the {expected} build here" in out
    # the unit checks ran on it, in both precisions
    assert f"batch ({expected}, double): 2 flagged" in out
    assert f"batch ({expected}, mixed): 2 flagged" in out
    env = {**os.environ, "RUBBLE_BATCH_ISA": "baseline"}
    forced = subprocess.run([str(exe)], env=env, capture_output=True, text=True, check=True)
    assert "bond_batch() runs the baseline build here" in forced.stdout
    env["RUBBLE_BATCH_ISA"] = "sse9"
    bad = subprocess.run([str(exe)], env=env, capture_output=True, text=True, check=True)
    assert "RUBBLE_BATCH_ISA=sse9 is not a build" in bad.stderr
    assert f"bond_batch() runs the {expected} build here" in bad.stdout


def test_driver_reports_version() -> None:
    out = subprocess.run([str(native.driver_path()), "--version"], capture_output=True, text=True, check=True)
    assert out.stdout.startswith("rubble-liggghts")
    # and which build of the bond batch it runs here (the benchmarks record it)
    assert out.stdout.splitlines()[1].split(": ")[1] in ("avx512", "avx2", "baseline")


def test_mpirun_leaves_ranks_free_to_use_every_core() -> None:
    # OpenMPI's default pins rank 0 of every mpirun to core 0: two cases side by side then share it.
    mpirun = shutil.which("mpirun")
    assert mpirun, "openmpi-bin is missing"
    env = {k: v for k, v in os.environ.items() if not k.startswith("OMPI_MCA_hwloc")}
    probe = [sys.executable, "-c", "import os; print(sorted(os.sched_getaffinity(0)))"]
    env.update(native.MPI_ENV)
    out = subprocess.run([mpirun, "-np", "1", *probe], env=env, capture_output=True, text=True, check=True)
    assert json.loads(out.stdout.strip().splitlines()[-1]) == sorted(os.sched_getaffinity(0))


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


def test_bond_precision_must_be_double_or_mixed(tmp_path: Path) -> None:
    deck = _tiny_deck(tmp_path, ["rubble_bonds kn 1e9 kt 1e9 sigma_max 1 tau_max 1 precision half"])
    result = native.launch(deck, cwd=tmp_path)
    assert not result.ok
    assert native.failure_reason(result) == "LIGGGHTS: rubble_bonds: precision must be double or mixed"


def test_bonded_contacts_must_be_native_or_liggghts(tmp_path: Path) -> None:
    deck = _tiny_deck(tmp_path, ["rubble_bonds kn 1e9 kt 1e9 sigma_max 1 tau_max 1 contacts none"])
    result = native.launch(deck, cwd=tmp_path)
    assert not result.ok
    assert native.failure_reason(result) == "LIGGGHTS: rubble_bonds: contacts must be native or liggghts"


def test_break_test_must_be_step_or_midstep(tmp_path: Path) -> None:
    deck = _tiny_deck(tmp_path, ["rubble_bonds kn 1e9 kt 1e9 sigma_max 1 tau_max 1 break_test later"])
    result = native.launch(deck, cwd=tmp_path)
    assert not result.ok
    assert native.failure_reason(result) == "LIGGGHTS: rubble_bonds: break_test must be step or midstep"


def test_native_contacts_need_the_pair_style_first(tmp_path: Path) -> None:
    d = dk.Deck("test")
    dk.header(d)
    dk.box(d, (-2, -2, -2), (2, 2, 2))
    d.add("bonds before any pair style", "rubble_bonds kn 1e9 kt 1e9 sigma_max 1 tau_max 1 contacts native")
    result = native.launch(d.write(tmp_path / "in.test"), cwd=tmp_path)
    assert not result.ok
    assert "contacts native needs pair_style gran" in native.failure_reason(result)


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


def test_per_particle_bond_count_and_ratio_can_be_dumped(tmp_path: Path) -> None:
    from engine.outputs import read_dump
    from engine.scene.datafile import box_around, write_granular_data
    from engine.scene.hcp import hcp_sheet

    pos = hcp_sheet(6.0, 5.0, layers=1, diameter_m=1.0)
    write_granular_data(tmp_path / "p.data", pos, 1.0, 900.0, box_around(pos, 0.5, 2.0), 1, dk.N_TYPES)
    d = dk.Deck("bond count")
    dk.header(d)
    dk.read_data(d, "p.data")
    dk.neighbor(d, 0.1)
    dk.contact_model(d, dk.ContactMaterial(), 0.5, 900, 0.5)
    dk.timestep(d, 1e-5)
    d.add("", "fix nve all nve/sphere")
    dk.bonds(d, dk.BondModel(kn_pa_m=1e9, kt_pa_m=1e9, sigma_max_pa=9e4, tau_max_pa=9e4))
    dk.dump_particles(d, 10, "p.dump", extra=["f_rubbleBondCount", "f_rubbleBondRatio"])
    d.add("", "run 10")
    result = native.launch(d.write(tmp_path / "in.count"), cwd=tmp_path)
    assert result.ok, native.failure_reason(result)
    frame = read_dump(tmp_path / "p.dump")[-1]
    counts = frame["f_rubbleBondCount"]
    # an interior particle of a one-layer HCP sheet has six touching neighbours, a corner two or three
    assert counts.max() == 6
    assert 2 <= counts.min() <= 3
    assert (frame["f_rubbleBondRatio"] < 1e-6).all()  # a sheet at rest carries no load
    stats = (tmp_path / "bonds.txt").read_text().splitlines()
    assert stats[0].split()[:4] == ["step", "time", "intact", "broken"]
    intact = float(stats[-1].split()[2])
    assert intact == counts.sum() / 2


@pytest.mark.parametrize(
    ("velocity", "stops"),
    [((0, 0, 20.0), True), ((0, 0, -20.0), False), ((-20.0, 0, 0), False), ((20.0, 0, 0), True)],
)
def test_guard_stops_a_particle_through_a_fixed_face_not_through_the_shrink_wrapped_floor_or_back(
    velocity: tuple[float, float, float], stops: bool, tmp_path: Path
) -> None:
    # the case decks' box: the sides, the front (+x, past the far wall) and the top fixed; the floor
    # (ice pushed under the cone) and the back (-x: pieces thrown backwards, which the water barely
    # slows) shrink-wrapped. One sphere at 20 m/s leaves the 4 m box through one face within 0.2 s.
    deck = _tiny_deck(
        tmp_path,
        [
            "velocity all set " + " ".join(f"{v:g}" for v in velocity),
            "fix guard all rubble/guard every 10 speed 100 energy 1e12",
            "run 20000",
        ],
    )
    assert "boundary mf f mf" in deck.read_text()
    result = native.launch(deck, cwd=tmp_path)
    if stops:
        assert not result.ok
        assert "rubble guard: particle 1 left the domain" in native.failure_reason(result)
    else:
        assert result.ok, native.failure_reason(result)
