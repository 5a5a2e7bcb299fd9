"""engine.results: the helpers that work on plain tables, and the reader on real tiny runs (what collect
writes: test_run.py). The reader is checked against the file as h5py reads it, the way the service read it
before (service/app.py's _read_metrics, service/frames.py's _list and _frame)."""

from __future__ import annotations

import json
import math
import re
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from engine import loads
from engine.results import (
    Results,
    bond_frame_ratio,
    final_metrics,
    layout,
    read_analysis,
    read_metrics_with_units,
    spec_of,
)


def _table(tags: np.ndarray, ratio: np.ndarray) -> dict[str, np.ndarray]:
    return {"tag_a": tags[:, 0].astype(float), "tag_b": tags[:, 1].astype(float), "ratio": ratio}


def test_bond_frame_ratio_in_formed_order_whatever_the_frame_order() -> None:
    tags = np.array([[1, 2], [1, 3], [2, 3], [2, 4], [3, 4]], dtype=np.int64)
    index = {(int(a), int(b)): k for k, (a, b) in enumerate(tags)}
    ratio = np.array([0.1, 0.2, 0.3, 0.4, 0.5])
    same = bond_frame_ratio(_table(tags, ratio), tags, index)
    np.testing.assert_array_equal(same, ratio)
    # another row order, one bond missing and one the list does not know
    rows = np.array([4, 0, 2, 1])
    frame = _table(np.vstack([tags[rows], [[7, 8]]]), np.append(ratio[rows], 9.0))
    got = bond_frame_ratio(frame, tags, index)
    np.testing.assert_array_equal(got[[0, 1, 2, 4]], ratio[[0, 1, 2, 4]])
    assert np.isnan(got[3])


# --- the reader (engine.results.Results) on the tiny runs of conftest.py -------------------------------


def _old_frames_list(path: Path) -> dict[str, object]:
    """service/frames.py's ``_list`` as it read the file with h5py before the reader (the reference)."""
    with h5py.File(path, "r") as h:
        times = [float(t) for t in h["frames/time_s"][()]]
        steps = [int(s) for s in h["frames/step"][()]]
        n = int(h.attrs.get("particles", h["particles/id"].shape[0]))
    return {"count": len(times), "time_s": times, "step": steps, "particles": n}


def _old_frame(path: Path, k: int) -> dict[str, object] | None:
    """service/frames.py's ``_frame`` before the reader, without the cone's spec keys."""
    with h5py.File(path, "r") as h:
        nf = h["frames/time_s"].shape[0]
        if k < 0:
            k += nf
        if not 0 <= k < nf:
            return None
        t = float(h["frames/time_s"][k])
        ct, cx = h["cone/time_s"][()], h["cone/position_m"][:, 0]
        return {
            "time_s": t,
            "position_m": np.asarray(h["frames/position_m"][k], dtype=np.float32),
            "radius_m": np.asarray(h["particles/radius_m"][()], dtype=np.float32),
            "bond_count": np.asarray(h["frames/bond_count"][k], dtype=np.int64),
            "fragment": np.asarray(h["frames/fragment"][k], dtype=np.int64),
            "spec": json.loads(h.attrs["spec"]),
            "cone_x": float(np.interp(t, ct, cx)) if len(ct) else 0.0,
        }


def _old_read_metrics(path: Path) -> tuple[dict[str, list[float]], dict[str, str]]:
    """service/app.py's ``_read_metrics`` before the reader."""
    with h5py.File(path, "r") as h:
        series = {k: [float(x) for x in v[:]] for k, v in h["metrics"].items() if isinstance(v, h5py.Dataset)}
        units = {
            k: str(v.attrs["units"]) for k, v in h["metrics"].items() if k in series and "units" in v.attrs
        }
    return series, units


def _frames_list(r: Results) -> dict[str, object]:
    """What service/frames.py's ``_list`` becomes on the reader."""
    times, steps = r.frame_times(), r.frame_steps()
    return {
        "count": len(times),
        "time_s": [float(t) for t in times],
        "step": [int(s) for s in steps],
        "particles": r.info.particles,
    }


@pytest.mark.parametrize("which", ["bonded_run", "unbonded_run"])
def test_the_service_reads_the_same_through_the_reader(which: str, request: pytest.FixtureRequest) -> None:
    summary, folder = request.getfixturevalue(which)
    path = Path(summary.results)
    assert read_metrics_with_units(path) == _old_read_metrics(path)
    with Results(path) as r:
        assert _frames_list(r) == _old_frames_list(path)
        for k in (0, 3, -1, -r.frame_count):
            old, fr = _old_frame(path, k), r.frame(k)
            assert old is not None
            assert fr.time_s == old["time_s"] and fr.index == (k + r.frame_count) % r.frame_count
            np.testing.assert_array_equal(fr.position_m.astype(np.float32), old["position_m"])
            np.testing.assert_array_equal(r.particles().radius_m.astype(np.float32), old["radius_m"])
            np.testing.assert_array_equal(fr.bond_count.astype(np.int64), old["bond_count"])
            np.testing.assert_array_equal(fr.fragment.astype(np.int64), old["fragment"])
            assert r.spec == old["spec"] and r.cone().axis_x_at(fr.time_s) == old["cone_x"]
        for k in (r.frame_count, -r.frame_count - 1):
            assert _old_frame(path, k) is None
            with pytest.raises(IndexError):
                r.frame(k)
    assert Results(folder).path == path  # a run folder names its results.h5


def test_reads_agree_open_or_not_and_the_file_closes(bonded_run) -> None:
    summary, _ = bonded_run
    once = Results(summary.results)
    with Results(summary.results) as r:
        held = r._h
        assert held is not None and held.id.valid
        np.testing.assert_array_equal(r.metrics()["force_x"], once.metrics()["force_x"])
        assert r.final_metrics() == final_metrics(summary.results) == summary.final_metrics
        assert r.analysis() == read_analysis(summary.results)
        frames, last = r.frames(), r.frame(-1)
        np.testing.assert_array_equal(frames.position_m[-1], last.position_m)
        assert frames.bond_ratio is not None and last.bond_ratio is not None
        np.testing.assert_array_equal(frames.bond_ratio[-1], last.bond_ratio)
        assert len(frames) == r.frame_count == len(r.frame_metrics())
    assert r._h is None and not held.id.valid
    assert spec_of(summary.results) == once.spec


def test_units_and_shapes_are_the_layouts(bonded_run) -> None:
    summary, _ = bonded_run
    with Results(summary.results) as r:
        m, f = r.metrics(), r.frame_metrics()
        assert m.units == layout.Metrics.UNITS and list(m.values) == sorted(layout.Metrics.UNITS)
        assert f.units == layout.Metrics.FRAME_UNITS
        n, nb, k = r.info.particles, r.info.bonds, len(m)
        assert r.particles().initial_position_m.shape == (n, 3)
        bonds = r.bonds()
        assert bonds.pairs.shape == bonds.tags.shape == (nb, 2) and len(bonds) == nb
        assert bonds.break_position_m.shape == (nb, 3)
        assert r.cone().force_n.shape == (k, 3)
        np.testing.assert_array_equal(r.cone().force_n[:, 0], m["force_x"])
        assert bonds.first_break_s == pytest.approx(float(np.nanmin(bonds.broken_time_s)))
        assert bonds.broken_by(int(r.frame_steps()[-1])).sum() == m["broken_bonds"][-1]


def test_every_name_in_the_file_is_the_layouts(bonded_run) -> None:
    summary, _ = bonded_run
    names: set[str] = set()
    for cls in vars(layout).values():
        if isinstance(cls, type):
            for key, v in vars(cls).items():
                if key.isupper():
                    names.update([v] if isinstance(v, str) else v)
    names.update({"iso19906", "ralston"})
    seen: list[str] = []
    with h5py.File(summary.results, "r") as h:
        h.visit(seen.append)
        attrs = list(h.attrs)
    assert attrs and set(attrs) <= names
    assert seen and {p for part in seen for p in part.split("/")} <= names


def test_first_contact_is_one_rule() -> None:
    t = np.array([0.0, 0.1, 0.2, 0.3])
    f = np.zeros((4, 3))
    assert loads.first_contact_s(t, f) == math.inf and loads.first_contact_index(f) is None
    f[2, 1] = 1e-3  # any component counts
    assert loads.first_contact_s(t, f) == 0.2 and loads.first_contact_index(f) == 2
    assert bool(loads.in_contact([0.0, 0.0, -2.0])) and not bool(loads.in_contact([0.0, 0.0, 0.0]))


def test_first_contact_without_loads_is_computed_by_the_same_rule(bonded_run, tmp_path: Path) -> None:
    summary, _ = bonded_run
    old = tmp_path / "results.h5"
    shutil.copy(summary.results, old)
    with h5py.File(old, "a") as h:  # a file from before /loads existed
        del h["loads"]
    r = Results(old)
    assert r.loads() is None and r.analysis()["loads"] == {}
    assert r.first_contact_s == Results(summary.results).first_contact_s < math.inf


def test_only_the_results_package_opens_results_files_with_h5py() -> None:
    repo = Path(__file__).resolve().parents[2]
    found = [
        str(p.relative_to(repo))
        for folder in ("engine", "jobs", "service", "worker", "cli", "bench")
        for p in (repo / folder).rglob("*.py")
        if "results" not in p.relative_to(repo).parts[:2]
        and re.search(r"^\s*import h5py", p.read_text(), re.M)
    ]
    assert found == []
