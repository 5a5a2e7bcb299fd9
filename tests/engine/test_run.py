"""Real LIGGGHTS runs of tiny scenes: floating, fracture, results, cancel, resume."""

import json
import time
from pathlib import Path

import numpy as np
import psutil
import pytest

from engine import native, outputs, results
from engine.results import Results
from engine.run import RunError, RunProgress, run_case
from engine.scene.build import build_scene


def test_sheet_floats_still_before_contact(tiny_spec, tmp_path: Path) -> None:
    # the cone 5 m away: at 0.5 m/s it does not reach the sheet within the second simulated
    spec = tiny_spec(sheet__gap_to_cone_m=5, numerics__duration_s=1)
    summary = run_case(spec, tmp_path)
    with Results(summary.results) as r:
        z0, m = r.info.z_max_0_m, r.metrics()
        assert np.abs(m["z_max"] - z0).max() < 1e-3
        assert np.abs(m["z_min"] - z0).max() < 1e-3
        assert m["broken_bonds"][-1] == 0
        assert np.abs(m["force_x"]).max() == 0.0
        assert r.first_contact_s == float("inf")  # the ice never touched the cone


def test_floating_height_is_the_buoyancy_equilibrium(tiny_spec) -> None:
    scene = build_scene(tiny_spec())
    # one layer of spheres r = 0.5 m, rho 900 in 1010: centres 0.795 - 0.5 m below the waterline
    assert scene.initial_z_max_m == pytest.approx(-(0.794932 - 0.5), abs=1e-5)


def test_bonds_break_after_contact_when_bonded(bonded_run) -> None:
    summary, folder = bonded_run
    formed = len((folder / "bonds_initial.txt").read_text().splitlines()) - 2  # two header lines
    assert summary.bonds == formed > 300
    with Results(summary.results) as r:
        m = r.metrics()
        broken, t = m["broken_bonds"], m.time
        first_break = t[np.argmax(broken > 0)]
        first_force = t[np.argmax(np.abs(m["force_x"]) > 0)]
        assert broken[-1] > 0
        assert first_break >= first_force  # nothing breaks before the cone touches the ice
        assert r.first_contact_s == first_force
        assert r.frame_metrics()["fragments"][-1] > 1
        assert m["z_max"][-1] > r.info.z_max_0_m  # ice rode up the cone
        assert (r.bonds().broken_step >= 0).sum() == broken[-1]
        assert r.frame(0).position_m.shape[0] == summary.particles
    log = (folder / "log.in.case").read_text()
    assert "rubble_bonds" in (folder / "in.case").read_text() and "Loop time" in log


def test_no_bonds_break_when_unbonded(unbonded_run) -> None:
    summary, folder = unbonded_run
    assert summary.bonds == 0
    assert "rubble_bonds" not in (folder / "in.case").read_text()
    with Results(summary.results) as r:
        assert r.metrics()["broken_bonds"][-1] == 0
        bonds = r.bonds()
        assert bonds.pairs.shape == (0, 2) and bonds.broken_step.shape == (0,)
        assert np.abs(r.metrics()["force_x"]).max() > 0
        assert r.frame(-1).bond_ratio is None


def test_results_schema_and_summary(bonded_run) -> None:
    summary, folder = bonded_run
    with Results(summary.results) as r:
        assert r.spec["sheet"]["length_m"] == 14
        assert r.frame_count == 7  # 0, 0.5, ..., 3 s
        frames = r.frames()
        for a in (frames.velocity_m_s, frames.angular_velocity_rad_s):
            assert a.shape == (r.frame_count, summary.particles, 3)
        assert frames.bond_count[0].max() == 6
        assert r.metrics().time[-1] == pytest.approx(3.0)
        cone_x = r.cone().position_m[:, 0]
        assert np.diff(cone_x) == pytest.approx(0.5 * 0.01, rel=1e-6)  # 0.5 m/s, every 0.01 s
    final = results.final_metrics(Path(summary.results))
    assert final["broken_bonds"] == summary.final_metrics["broken_bonds"]
    assert json.loads((folder / "summary.json").read_text())["particles"] == summary.particles


def test_progress_reports_fraction_and_eta(tiny_spec, tmp_path: Path) -> None:
    seen: list[RunProgress] = []
    run_case(tiny_spec(numerics__duration_s=1), tmp_path, on_progress=seen.append, collect=False)
    assert [round(p.fraction, 3) for p in seen] == [0.5, 1.0]
    assert seen[-1].time_s == pytest.approx(1.0)
    assert seen[0].eta_s is not None and seen[0].eta_s >= 0


def test_a_failed_run_says_why(tiny_spec, tmp_path: Path) -> None:
    # a time step 50x too large: the guard stops the run within its first steps, with one line
    spec = tiny_spec(numerics__dt_s=5e-3, sheet__gap_to_cone_m=0.01)
    with pytest.raises(RunError) as exc:
        run_case(spec, tmp_path)
    reason = str(exc.value)
    assert reason.startswith("numerical instability: particle ") and "\n" not in reason
    assert "try numerics.dt_s = 'auto'" in reason
    assert (tmp_path / "log.in.case").is_file()
    assert (tmp_path / "failure.txt").read_text().strip() == reason


def _solver_processes(folder: Path) -> list[psutil.Process]:
    deck = str((folder / "in.case").resolve())
    return [p for p in psutil.process_iter(["cmdline"]) if deck in " ".join(p.info["cmdline"] or [])]


class _FrameHold:
    """Holds a run at a frame, however fast the host: the frame file is a named pipe.

    The solver opens each frame file for writing when it reaches that frame's step; on a named pipe with
    no reader the open waits, so the run cannot pass that step. :meth:`let_go` (once the solver is gone)
    opens the pipe at both ends and removes it, so that nothing that then reads the folder waits on it
    (after a cancel the run keeps its partial results: it reads every frame file).
    """

    def __init__(self, folder: Path, step: int) -> None:
        import os

        (folder / "frames").mkdir(parents=True, exist_ok=True)
        self.pipe = folder / "frames" / f"particles.{step}.txt"
        os.mkfifo(self.pipe)

    def let_go(self) -> None:
        import os

        if not self.pipe.exists():
            return
        fd = os.open(self.pipe, os.O_RDWR | os.O_NONBLOCK)  # a reader waiting on it opens, then reads EOF
        try:
            self.pipe.unlink()
        finally:
            os.close(fd)


def test_cancel_leaves_no_process_and_resume_continues(tiny_spec, tmp_path: Path) -> None:
    import threading

    # 8 s simulated, frames every 0.25 s (2,500 steps), a checkpoint after every frame; the run is held
    # at its frame at 2.5 s (step 25,000) and cancelled once it reported 2.25 s: a cancel mid-run
    spec = tiny_spec(
        numerics__checkpoint_wall_s="0.000001",
        numerics__ranks=2,
        numerics__duration_s=8,
        numerics__output_interval_s=0.25,
    )
    hold = _FrameHold(tmp_path, 25_000)
    seen: list[RunProgress] = []
    cancelled = threading.Event()

    def should_cancel() -> bool:
        if seen and seen[-1].step >= 22_500 and (tmp_path / "checkpoint.restart").is_file():
            cancelled.set()
        return cancelled.is_set()

    def let_go_when_the_solver_is_gone() -> None:
        cancelled.wait(120)
        deadline = time.monotonic() + 30
        while _solver_processes(tmp_path) and time.monotonic() < deadline:
            time.sleep(0.1)
        hold.let_go()

    releaser = threading.Thread(target=let_go_when_the_solver_is_gone, daemon=True)
    releaser.start()
    try:
        with pytest.raises(RunError):
            run_case(spec, tmp_path, on_progress=seen.append, should_cancel=should_cancel)
    finally:
        cancelled.set()
        releaser.join(60)
    assert not releaser.is_alive() and not hold.pipe.exists()
    assert max(p.step for p in seen) == 22_500  # the run never got past the hold
    deadline = time.monotonic() + 10
    while _solver_processes(tmp_path) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert _solver_processes(tmp_path) == []
    # the last checkpoint before the hold (the one at 2.25 s may have been cut short by the cancel)
    step = native.restart_step(tmp_path / "checkpoint.restart")
    assert step in (20_000, 22_500)
    summary = run_case(spec, tmp_path, resume=True)
    assert summary.resumed
    with Results(summary.results) as r:
        assert r.frame_steps().tolist() == list(range(0, 80_001, 2500))
        t = r.metrics().time
        assert t[-1] == pytest.approx(8.0) and np.all(np.diff(t) > 0)
        cone_x = r.cone().position_m[:, 0]
        assert np.diff(cone_x) == pytest.approx(0.005, rel=1e-6)  # the cone resumed where it was


def test_bond_ratio_frames(bonded_run) -> None:
    summary, _ = bonded_run
    with Results(summary.results) as r:
        frames = r.frames()
        assert frames.bond_ratio is not None
        ratio, steps, broken = frames.bond_ratio, frames.step, r.bonds().broken_step
        assert np.isfinite(ratio[0]).all() and (ratio[0] < 1e-6).all()  # formed at rest, unloaded
        last = ratio[-1]
        gone = (broken >= 0) & (broken <= steps[-1])
        assert gone.any() and np.isnan(last[gone]).all() and np.isfinite(last[~gone]).all()
        assert (last[~gone] < 1.0).all()  # an intact bond is below its strength


def test_pile_slabs_events_and_loads_in_the_results(bonded_run) -> None:
    summary, _folder = bonded_run
    with Results(summary.results) as r:
        pile, slabs = r.pile(), r.slabs()
        assert pile["height_profile"].shape == (r.frame_count, 24)
        ahead = pile["height_profile"][-1]
        assert np.nanmax(ahead) > 0  # ice has piled up at the cone by the end
        assert np.isfinite(pile["ride_up"][-1]) and pile["ride_up"][-1] > -0.5
        assert (slabs["count"][-1] >= 1) and slabs["largest_size"][-1] >= 3
        sizes = slabs["size_distribution"][-1]
        assert sizes.sum() == r.frame_metrics()["fragments"][-1]  # every fragment counted once
        assert r.has("events") and all(set(e) == {"time_s", "kind", "value", "detail"} for e in r.events())
        loads = r.loads()
        assert loads is not None
        assert loads.horizontal["peak_n"] == pytest.approx(np.max(np.abs(r.metrics()["force_x"])))
        # the 1 s moving mean's peak is below the single sample's, and of the same sign
        assert 0 < loads.horizontal["peak_1s_n"] / loads.horizontal["peak_n"] < 1
        # ride-up and rubble volume get the same statistics, from the per-frame pile series
        up = pile["ride_up"][pile["time_s"] >= loads.first_contact_s]
        up = up[np.isfinite(up)]
        assert loads.ride_up["peak_m"] == pytest.approx(up[np.argmax(np.abs(up))])
        assert loads.rubble_volume["mean_m3"] >= 0 and set(loads.rubble_volume) == {
            "mean_m3",
            "peak_m3",
            "peak_1s_m3",
            "std_m3",
            "dominant_frequency_hz",
        }
        assert loads.first_contact_s > 0 and r.first_contact_s == loads.first_contact_s
        assert loads.analytic == {}  # no flexural strength given
        an = r.analysis()
        assert an["loads"]["first_contact_s"] == loads.first_contact_s and "analytic" not in an["loads"]
        assert set(an["loads"]) >= {"horizontal", "vertical", "ride_up", "rubble_volume"}
        assert an["slabs"]["size_distribution_last"] == [int(v) for v in sizes]


def test_checkpoints_do_not_change_the_result(tiny_spec, tmp_path: Path) -> None:
    # A checkpoint re-neighbours (the restart must hold the current contact history), which changes
    # the contact forces' last bits; checkpoints fall by wall time, so without the same set-up at
    # every chunk a run's result would depend on how fast the machine ran it.
    spec = tiny_spec(numerics__duration_s=2)
    often = run_case(tiny_spec(numerics__duration_s=2, numerics__checkpoint_wall_s=1e-6), tmp_path / "often")
    run_case(spec, tmp_path / "never")
    assert often.final_metrics["broken_bonds"] > 0  # the cone broke ice: contacts and fracture
    a = (tmp_path / "often" / "metrics.0.txt").read_text()
    b = (tmp_path / "never" / "metrics.0.txt").read_text()
    assert a == b
    last = [
        outputs.read_dump(results.frame_files(f)[-1][1])[0] for f in (tmp_path / "often", tmp_path / "never")
    ]
    for c in ("x", "y", "z", "vx", "vy", "vz"):
        np.testing.assert_array_equal(last[0][c], last[1][c])


def _break_ratios(folder: Path, sigma_max: float) -> np.ndarray:
    """max(sigma, tau) / strength of the state each bond was removed in (breaks.txt)."""
    table = np.genfromtxt(folder / "breaks.txt", names=True, dtype=None, encoding=None)
    return np.maximum(np.atleast_1d(table["sigma"]), np.atleast_1d(table["tau"])) / sigma_max


def test_midstep_break_test_removes_bonds_at_their_strength_not_past_it(tiny_spec, tmp_path: Path) -> None:
    # At a coarse step (2e-4 s, 1.5x auto) the step test removes every bond in the first state past its
    # strength, on average half a step's increment late; the midstep test in the state nearest to it:
    # on either side, and on average much closer (measured: step +4.2 %, midstep -1.6 %; docs/timestep.md)
    ratios = {}
    for test in ("step", "midstep"):
        spec = tiny_spec(numerics__dt_s=2e-4, numerics__duration_s=3, numerics__break_test=test)
        run_case(spec, tmp_path / test)
        assert f"break_test {test}" in (tmp_path / test / "in.case").read_text()
        ratios[test] = _break_ratios(tmp_path / test, spec.bonds.sigma_max_pa)
        assert ratios[test].size > 20
    step, mid = ratios["step"], ratios["midstep"]
    assert step.min() >= 1.0 - 1e-12  # never removed before its strength
    assert 0.2 < float(np.mean(mid < 1.0)) < 0.8  # nearest: on either side (measured: 65 % below)
    assert abs(float(np.mean(mid)) - 1.0) < 0.5 * (float(np.mean(step)) - 1.0)


def test_a_frame_interval_without_a_useful_divisor_is_not_run_one_step_at_a_time() -> None:
    from engine.run import MAX_CHUNK_STEPS, frame_cadence

    # 1,258,658 steps (10 s at T63's auto step) has no divisor between 2,500 and 20,000: the chunk was 1
    for frame_every in (1_258_658, 1_000_003, 62_933, 50_000, 19_632, 20_001, 7):
        frames, chunk = frame_cadence(frame_every)
        assert frames % chunk == 0 and chunk <= MAX_CHUNK_STEPS
        assert chunk >= min(frames, MAX_CHUNK_STEPS // 8)
        assert abs(frames - frame_every) <= MAX_CHUNK_STEPS // 2
    assert frame_cadence(62_933) == (62_933, 4_841)  # a divisor of a useful size: the interval is kept
    assert frame_cadence(1_000_003) == (1_000_000, MAX_CHUNK_STEPS)  # a prime: whole chunks instead
