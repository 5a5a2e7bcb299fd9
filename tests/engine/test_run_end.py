"""Where a run ends (issue 22): a frame and a metrics row at the last step whatever the intervals, and
a run that ends where the cone reaches the far end of the sheet. Real LIGGGHTS runs of tiny scenes."""

from pathlib import Path

import numpy as np
import pytest

from engine import deck as dk
from engine import native
from engine import spec as sp
from engine.results import Bonds, Results
from engine.run import RunProgress, plan_for, run_case
from engine.scene.build import FAR_WALL_MARGIN_D, build_scene, run_end, write_scene
from engine.validation import validate

ISSUE_22_DT_S = 4.07508e-5
"""The tiny case's auto dt when issue 22 was found (before auto took 32 steps per bond period): a
fixed step, so the step counts below stay those of the cases in the issue."""


def _broken_by(bonds: Bonds, step: int) -> int:
    return int(bonds.broken_by(step).sum())


def test_the_last_frame_is_at_the_final_time(tiny_spec, tmp_path: Path) -> None:
    # dt 4.07508e-5 s (the auto of issue 22): 3 s are 73618 steps, a frame every 12270 steps, metrics
    # every 245; the frames used to end at 2.5 s and the metrics at 2.995 s, missing the breaks after them
    spec = tiny_spec(numerics__dt_s=ISSUE_22_DT_S, numerics__duration_s=3)
    summary = run_case(spec, tmp_path)
    plan = plan_for(build_scene(spec))
    assert plan.final_frame and plan.final_metrics  # the case is the one of the issue
    dt = summary.dt_s
    with Results(summary.results) as r:
        steps = r.frame_steps()
        assert steps.tolist() == [*range(0, summary.steps, plan.frame_every), summary.steps]
        t_end = r.frame_times()[-1]
        assert abs(t_end - 3.0) <= dt and t_end == pytest.approx(summary.steps * dt)
        m, bonds = r.metrics(), r.bonds()
        assert m.time[-1] == pytest.approx(t_end) and np.all(np.diff(m.time) > 0)
        assert r.frame_metrics().time[-1] == pytest.approx(t_end)
        total = int((bonds.broken_step >= 0).sum())
        assert total > _broken_by(bonds, int(steps[-2]))  # bonds broke after the last regular frame
        assert _broken_by(bonds, int(steps[-1])) == total == m["broken_bonds"][-1]
        # the last frame's bond view is the end's: exactly the broken bonds carry no stress
        last = r.frame(-1)
        assert last.bond_ratio is not None and int(np.isnan(last.bond_ratio).sum()) == total
    assert summary.final_metrics["broken_bonds"] == total
    assert summary.duration_s == pytest.approx(t_end) and summary.note is None


def test_a_resumed_run_has_one_last_frame(tiny_spec, tmp_path: Path) -> None:
    # frames every 6135 steps: the last regular one is at 42945, the end at 49079 (one step short of
    # another interval); the run stops on a STOP file after a chunk, and the resumed run writes the
    # last frame once
    spec = tiny_spec(numerics__dt_s=ISSUE_22_DT_S, numerics__duration_s=2, numerics__output_interval_s=0.25)

    def stop_soon(p: RunProgress) -> None:
        (tmp_path / "STOP").touch()

    first = run_case(spec, tmp_path, on_progress=stop_soon)
    assert first.stopped and first.results is None
    assert 0 < native.restart_step(tmp_path / "checkpoint.restart") < 49079
    (tmp_path / "STOP").unlink()
    summary = run_case(spec, tmp_path, resume=True)
    assert summary.resumed and not summary.stopped
    with Results(summary.results) as r:
        assert r.frame_steps().tolist() == [*range(0, 49079, 6135), 49079]
        m_steps = np.round(r.metrics().time / summary.dt_s).astype(int)
        assert m_steps[-1] == 49079 and np.all(np.diff(m_steps) > 0)  # one row a step, the last one too


def test_no_extra_frame_when_the_interval_divides_the_run(tiny_spec, tmp_path: Path) -> None:
    scene = build_scene(tiny_spec())  # dt 1e-4 s, 3 s, frames every 0.5 s and metrics every 0.01 s
    plan = plan_for(scene)
    assert not plan.final_frame and not plan.final_metrics
    text = dk.case_deck(scene, write_scene(scene, tmp_path), plan).text()
    assert "write_dump" not in text and "metrics_final" not in text
    odd = build_scene(tiny_spec(numerics__duration_s=1.23, numerics__force_interval_s=0.007))
    odd_plan = plan_for(odd)
    text = dk.case_deck(odd, write_scene(odd, tmp_path), odd_plan).text()
    assert "write_dump all custom frames/particles.12300.txt" in text
    assert "rubble_dump_bonds frames/bonds.12300.txt" in text
    assert "fix metrics_final all print 12300 " in text


def test_a_run_ends_where_the_cone_reaches_the_far_wall(tiny_spec, tmp_path: Path) -> None:
    # a 6 m sheet and 30 s: the cone would travel 15 m; the run ends at 8.6 s, the cone's front 2
    # diameters from the far-end wall, successfully and with its last frame there
    spec = tiny_spec(sheet__length_m=6, numerics__duration_s=30, numerics__output_interval_s=1)
    end = run_end(spec)
    assert end.at_far_wall and 8 < end.duration_s < 9
    warning = [i for i in validate(spec) if i.field == "numerics.duration_s"]
    assert [i.severity for i in warning] == ["warning"]
    assert f"at t = {end.duration_s:.4g} s and the run will end there" in warning[0].message
    scene = build_scene(spec)
    assert scene.end == end and scene.derived.steps == end.steps < sp.derive(spec).steps
    front = scene.cone_front_x_m + spec.motion.cone_speed_m_s * end.duration_s
    d = scene.derived.diameter_m
    assert scene.far_wall_x_m - front == pytest.approx(FAR_WALL_MARGIN_D * d, abs=0.5 * 1e-4 + 1e-9)

    summary = run_case(spec, tmp_path)
    assert summary.steps == end.steps and summary.duration_s == pytest.approx(end.duration_s)
    assert summary.note is not None
    assert summary.note.startswith(f"the cone reached the far end of the sheet at t = {end.duration_s:.4g} s")
    with Results(summary.results) as r:
        assert r.frame_times()[-1] == pytest.approx(end.duration_s)
        assert r.metrics().time[-1] == pytest.approx(end.duration_s)
        assert r.info.end_note == summary.note
        assert r.cone().position_m[-1, 0] == pytest.approx(scene.cone_axis_x_m + 0.5 * end.duration_s)
