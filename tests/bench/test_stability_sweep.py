"""The stability sweep's own checks: it must flag a dt known to be unstable, and pass a run like the
reference (bench/bench_stability.py; the sweep itself is a benchmark, these are its tests)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from bench import bench_stability
from bench.lib import sweep


def _row(broken: float, z_max: float, ke: float) -> sweep.RunRow:
    return sweep.RunRow("s", 1.0, 1, 1e-5, "pass", "", 0.0, 0, broken, z_max, ke)


REFS = [_row(40, 100.0, 1000.0), _row(44, 100.02, 1100.0)]


def test_departure_passes_a_run_within_the_scatter() -> None:
    assert sweep.departure(_row(47, 100.05, 1200.0), REFS, diameter_m=0.5) == ""


@pytest.mark.parametrize(
    ("row", "metric"),
    [
        (_row(120, 100.0, 1000.0), "broken bonds"),  # 3 x the bonds
        (_row(42, 100.5, 1000.0), "z_max peak"),  # a diameter higher
        (_row(42, 100.0, 5000.0), "KE peak"),  # 5 x the kinetic energy
        (_row(math.nan, 100.0, 1000.0), "broken bonds not recorded"),
    ],
)
def test_departure_flags_each_metric(row: sweep.RunRow, metric: str) -> None:
    assert metric in sweep.departure(row, REFS, diameter_m=0.5)


def test_departure_uses_the_reference_scatter() -> None:
    """A difference beyond the floor passes where the reference runs themselves scatter more."""
    wide = [_row(40, 100.0, 1000.0), _row(80, 100.0, 1000.0)]
    assert sweep.departure(_row(100, 100.0, 1000.0), wide, diameter_m=0.5) == ""
    assert "broken" in sweep.departure(_row(100, 100.0, 1000.0), REFS, diameter_m=0.5)


def test_kinetic_energy_peak_reads_every_thermo_block(tmp_path: Path) -> None:
    log = tmp_path / "log.in.case"
    log.write_text(
        "Step Atoms KinEng \n       0      176            0 \n     100      176    12.5 \n"
        "Loop time of 0.1 on 1 procs\nStep Atoms KinEng \n     200      176    30.25 \n"
    )
    assert sweep.kinetic_energy_peak(log) == 30.25
    assert math.isnan(sweep.kinetic_energy_peak(tmp_path / "missing"))


def test_draw_covers_the_corners_and_is_reproducible() -> None:
    a, b = sweep.draw_scenes(8, 3), sweep.draw_scenes(8, 3)
    assert [s.spec for s in a] == [s.spec for s in b]
    corners = [s for s in a if s.corner]
    assert len(corners) == 2
    for s in corners:
        for key, (lo, hi, _) in sweep.RANGES.items():
            assert s.params[key] in (lo, hi), key
        assert s.layers in (sweep.LAYERS[0], sweep.LAYERS[-1])


def test_self_test_catches_a_known_unstable_dt(tmp_path: Path) -> None:
    """1.5 x the governing critical step: a guard stops it (read as an instability, not an error),
    and without the guards the run fails too (the cross-check or the solver)."""
    scene = sweep.draw_scenes(2, 23)[1]
    test = bench_stability.self_test(scene, tmp_path, timeout_s=300)
    assert test.guarded.status == "unstable", test.guarded.reason
    assert test.unguarded.status != "pass", test.unguarded
    assert test.caught
    assert test.factor > 1.0 / sweep.REFERENCE_FACTOR  # well above auto: 1.5 x the critical step
