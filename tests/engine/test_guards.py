"""Run-time guards: limits, the wording of their reasons, the break monitor, and real unstable runs."""

import math
from pathlib import Path

import pytest

from engine import guards, presets
from engine import spec as sp
from engine.results.write import metrics_table
from engine.run import RunError, run_case
from engine.scene.build import Scene, build_scene


def test_limits_are_the_physical_budget() -> None:
    spec = presets.preset("T61")
    der = sp.derive(spec)
    lim = guards.limits_for(spec, 1000, der)
    height = spec.cone.height_above_m + spec.cone.depth_below_m
    assert lim.speed_max_m_s == pytest.approx(2 * 0.5 + math.sqrt(2 * 9.81 * height) + 1)
    mass = 1000 * der.particle_mass_kg
    assert lim.energy_max_j == pytest.approx(mass * 9.81 * height + 0.5 * mass * 1.0**2)


def _derived(dt: object) -> sp.Derived:
    return sp.derive(sp.apply_overrides(presets.preset("T61"), [f"numerics.dt_s={dt}"]))


@pytest.mark.parametrize(
    ("raw", "start"),
    [
        (
            "LIGGGHTS: rubble guard: particle 7 moves faster than the scene allows (40 m/s, limit 19 m/s) at "
            "step 20, t = 0.04 s, at x = (1, 2, 3) m; time step 0.002 s",
            "numerical instability: particle 7 moves faster",
        ),
        ("LIGGGHTS: Lost atoms: original 149 current 140", "numerical instability: particles left the box"),
        (
            "LIGGGHTS: rubble_bonds: bond 3-4 stretched by 0.7 (r_a + r_b) at step 80, beyond max_stretch = "
            "0.5: unstable time step? try a smaller dt",
            "numerical instability: bond 3-4 stretched by 0.7",
        ),
        (
            "LIGGGHTS: rubble_bonds: bond partner 9 of atom 8 is beyond the ghost cutoff at step 5 "
            "(particles "
            "flew apart: unstable time step?)",
            "numerical instability: bond partner 9 of atom 8",
        ),
    ],
)
def test_every_guard_reads_as_one_line_with_a_time_step_to_try(raw: str, start: str) -> None:
    assert guards.is_instability(raw)
    text = guards.explain(raw, _derived(2e-3))
    assert text.startswith(start) and "\n" not in text
    assert "time step 0.002 s is above 'auto' (2.55e-05 s, the bond_breaks accuracy limit)" in text
    assert text.endswith("try numerics.dt_s = 'auto'")  # 79x smaller; half of 2e-3 would fail again
    # at or below auto the suggestion is half of it, and a plea for the case
    at_auto = guards.explain(raw, _derived("auto"))
    assert "try numerics.dt_s = 1.27e-05 s and please report the case" in at_auto
    assert guards.is_instability(text) and guards.is_instability(at_auto)  # what RunError carries


def test_other_failures_pass_through_unchanged() -> None:
    raw = "LIGGGHTS: Cannot open file particles.data"
    assert not guards.is_instability(raw)
    assert guards.explain(raw, _derived("auto")) == raw


def _write(path: Path, lines: list[str]) -> None:
    with path.open("a") as f:
        f.write("".join(ln + "\n" for ln in lines))


def _monitor(tmp_path: Path) -> guards.BreakMonitor:
    return guards.BreakMonitor(
        tmp_path / "breaks.txt", [tmp_path / "metrics.0.txt"], 9e4, 9e4, metrics_interval_s=0.01, dt_s=1e-3
    )


METRICS_HEAD = "step z_max z_min sum_abs_dz cone_fx cone_fy cone_fz cone_x"
BREAKS_HEAD = "# step time tag_a tag_b x y z criterion sigma tau"


def test_monitor_flags_a_break_before_the_cone_touched(tmp_path: Path) -> None:
    mon = _monitor(tmp_path)
    _write(tmp_path / "metrics.0.txt", [METRICS_HEAD] + [f"{s} 1 0 0 0 0 0 5" for s in range(0, 200, 10)])
    _write(tmp_path / "breaks.txt", [BREAKS_HEAD, "50 0.05 3 4 1 2 100 sigma 9.1e4 1e3"])
    reason = mon.check()
    assert reason is not None and "bond 3-4" in reason and "before the cone touched the ice" in reason
    assert guards.is_instability(reason)
    assert mon.check() == reason  # kept


def test_monitor_waits_for_the_metrics_and_accepts_breaks_after_contact(tmp_path: Path) -> None:
    mon = _monitor(tmp_path)
    _write(tmp_path / "metrics.0.txt", [METRICS_HEAD, "0 1 0 0 0 0 0 5", "10 1 0 0 0 0 0 5"])
    _write(tmp_path / "breaks.txt", [BREAKS_HEAD, "300 0.3 3 4 1 2 100 sigma 9.1e4 1e3"])
    assert mon.check() is None  # metrics only reach 0.01 s: not judged yet
    _write(
        tmp_path / "metrics.0.txt",
        [f"{s} 1 0 0 {'0' if s < 250 else '-2e5'} 0 0 5" for s in range(20, 400, 10)],
    )
    assert mon.check() is None
    assert mon.first_contact_s == pytest.approx(0.25)


def test_monitor_flags_a_break_far_above_the_strength(tmp_path: Path) -> None:
    mon = _monitor(tmp_path)
    _write(tmp_path / "metrics.0.txt", [METRICS_HEAD, "0 1 0 0 -5 0 0 5"])
    _write(tmp_path / "breaks.txt", [BREAKS_HEAD, "50 0.05 3 4 1 2 100 tau 1e3 3.5e5"])
    reason = mon.check()
    assert reason is not None and "broke at 3.89 x its strength within one step" in reason


def test_monitor_reads_only_whole_lines(tmp_path: Path) -> None:
    mon = _monitor(tmp_path)
    _write(tmp_path / "metrics.0.txt", [METRICS_HEAD, "0 1 0 0 -5 0 0 5"])
    (tmp_path / "breaks.txt").write_text(BREAKS_HEAD + "\n50 0.05 3 4 1 2 100 tau 1e3")  # half a line
    assert mon.check() is None
    _write(tmp_path / "breaks.txt", [" 3.5e5"])
    assert mon.check() is not None


def test_a_step_just_above_the_lattice_bound_is_caught(tiny_spec, tmp_path: Path) -> None:
    # 3e-4 s is 1.06 x the bonded lattice's critical step: the highest mode grows slowly and breaks
    # bonds far from the cone before it arrives; below the bound (2.5e-4) the same sheet is fine
    spec = tiny_spec(numerics__dt_s=3e-4, numerics__duration_s=0.3)
    with pytest.raises(RunError) as exc:
        run_case(spec, tmp_path / "above")
    assert "before the cone touched the ice" in str(exc.value)
    assert (tmp_path / "above" / "results.h5").is_file()  # what ran is kept
    ok = run_case(tiny_spec(numerics__dt_s=2.5e-4, numerics__duration_s=0.3), tmp_path / "below")
    assert ok.final_metrics["broken_bonds"] == 0


def test_a_step_marginally_above_auto_is_advised_half_of_it_not_auto() -> None:
    # 'auto' only 20 % below the step that failed would fail the same way: the advice halves the step
    der = _derived(5e-5)
    assert der.dt_auto_s < der.dt_s < 2 * der.dt_auto_s
    raw = "LIGGGHTS: Lost atoms: original 149 current 140"
    advice = "try numerics.dt_s = 2.5e-05 s (half of it; 'auto' is not much smaller)"
    assert guards.explain(raw, der).endswith(advice)


def _wall_scene(width_m: float = 20.0) -> Scene:
    spec = sp.apply_overrides(
        presets.preset("T61"),
        ["sheet.length_m=20", f"sheet.width_m={width_m}", "numerics.dt_s=auto", "numerics.duration_s=90"],
    )
    return build_scene(spec)


def _fast(t: float, x: float, y: float) -> str:
    return (
        f"LIGGGHTS: rubble guard: particle 75 moves faster than the scene allows (44.1 m/s, limit 19.6 m/s) "
        f"at step {round(t / 1.2971e-4)}, t = {t:g} s, at x = ({x:g}, {y:g}, 100.4) m; time step 0.00013 s"
    )


def test_ice_jammed_against_the_far_wall_is_not_called_a_time_step_problem() -> None:
    # issue 22: T61 on a 20 m sheet, 90 s, stopped at t = 44.46 s with "try dt = 6.49e-05 s" (which
    # failed again at 42.49 s): the cone had reached the far-end wall and crushed the ice against it
    scene = _wall_scene()
    reason = guards.explain(_fast(44.46, 19.8, 3.0), scene.derived, scene)
    assert reason.startswith(
        "ice jammed between the cone and the far-end wall (the cone's front 1.4 m past it at t = 44.46 s): "
    )
    assert "particle 75 moves faster than the scene allows (44.1 m/s" in reason and "\n" not in reason
    assert reason.endswith(
        "a smaller time step will not help: make the sheet longer (sheet.length_m) or the run shorter "
        "(numerics.duration_s)"
    )
    assert "try numerics.dt_s" not in reason and guards.is_instability(reason)
    # above auto the step is the first suspect, even there (the stability sweep's narrow sheets)
    coarse = build_scene(sp.apply_overrides(scene.spec, ["numerics.dt_s=2e-4"]))
    above = guards.explain(_fast(44.46, 19.8, 3.0), coarse.derived, coarse)
    assert above.startswith("numerical instability: particle 75") and above.endswith("'auto'")
    # a particle left behind the cone, far from that wall, is not jammed against it
    behind = guards.explain(_fast(44.46, 5.0, 3.0), scene.derived, scene)
    assert behind.startswith("numerical instability: particle 75") and "try numerics.dt_s" in behind
    # the same particle early in the run, the cone 20 m from the wall: a time step to try, as before
    early = guards.explain(_fast(5.0, 19.8, 3.0), scene.derived, scene)
    assert early.startswith("numerical instability: particle 75")
    assert early.endswith("try numerics.dt_s = 1.27e-05 s and please report the case")


def test_ice_jammed_against_a_side_wall_beside_the_cone() -> None:
    scene = _wall_scene(width_m=18.0)  # 2 m of ice beside the 14 m cone
    axis_x = scene.cone_axis_x_m + 0.5 * 10.0
    reason = guards.explain(_fast(10.0, axis_x, 9.2), scene.derived, scene)
    assert reason.startswith(
        "ice jammed between the cone and the side wall at y = 9.5 m (the cone's side 1.6 m from it): "
    )
    assert reason.endswith("make the sheet wider (sheet.width_m) or the cone narrower")
    far_behind = guards.explain(_fast(10.0, axis_x + 15.0, 9.2), scene.derived, scene)
    assert far_behind.startswith("numerical instability: ")  # not beside the cone


def test_a_sheet_without_water_falling_below_the_cone_is_not_called_a_time_step_problem() -> None:
    spec = sp.apply_overrides(_wall_scene().spec, ["water.enabled=false"])
    scene = build_scene(spec)
    raw = (
        "LIGGGHTS: rubble guard: particle 1 left the domain at step 27810, t = 1.01588 s, at x = "
        "(0.6772, -4.157, 94.68) m; time step 4e-05 s"
    )
    reason = guards.explain(raw, scene.derived, scene)
    assert reason.startswith(guards.FALL_PREFIX + "particle 1 left the domain"), reason
    assert "turn the water on" in reason and "try numerics.dt_s" not in reason
    assert guards.is_instability(reason) and "\n" not in reason
    # with the water on, or a particle still above the cone's bottom, the step is still the suspect
    wet = guards.explain(raw, _wall_scene().derived, _wall_scene())
    assert not wet.startswith(guards.FALL_PREFIX)
    above = guards.explain(raw.replace("94.68", "99.5"), scene.derived, scene)
    assert not above.startswith(guards.FALL_PREFIX)
    # the whole sheet falling outgrows the energy budget before a particle reaches the floor
    energy = (
        "LIGGGHTS: rubble guard: kinetic energy 4.17e+06 J exceeds 4.17e+06 J (more than the cone and "
        "gravity can supply) at step 76470, t = 1.94762 s; time step 2.55e-05 s"
    )
    assert guards.explain(energy, scene.derived, scene).startswith(guards.FALL_PREFIX)
    assert not guards.explain(energy, _wall_scene().derived, _wall_scene()).startswith(guards.FALL_PREFIX)
    # before the sheet can have fallen the cone's height, the energy is not a fall's
    early = energy.replace("t = 1.94762 s", "t = 0.05 s")
    assert guards.explain(early, scene.derived, scene).startswith("numerical instability: kinetic energy")


def test_a_real_run_without_water_says_the_sheet_fell(tmp_path: Path) -> None:
    from engine.examples import tiny_case

    spec = sp.parse_spec(tiny_case(duration_s=2.0, dt_s="auto") | {"water": {"enabled": False}})
    with pytest.raises(RunError) as exc:
        run_case(spec, tmp_path / "run", collect=False)
    assert str(exc.value).startswith(guards.FALL_PREFIX), str(exc.value)
    # the falling sheet passed the box's initial floor without being lost (the floor shrink-wraps):
    # the kinetic energy guard stopped it, and the lowest centre (the metrics' z_min) is below that floor
    assert "kinetic energy" in str(exc.value)
    z_min = metrics_table(tmp_path / "run")[:, 2]
    assert z_min.min() < build_scene(spec).box[2][0]
