"""bench_speed: runs of two settings in turn, the ratio pair by pair (real runs of the tiny case)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from bench import bench_speed as speed
from engine import examples


def test_ratios_are_taken_pair_by_pair() -> None:
    # a machine that slows down by half between pairs: each pair's ratio stays 2
    ratios = speed.pair_ratios([1.0, 2.0, 4.0], [2.0, 4.0, 8.0])
    assert np.allclose(ratios, 2.0)


def test_a_finer_step_is_timed_against_a_coarser_one(tmp_path: Path) -> None:
    case = tmp_path / "tiny.json"
    case.write_text(json.dumps(examples.tiny_case(duration_s=0.2)))
    rc = speed.main(["--case", str(case), "--base-set", "outputs.bond_frames=false", "--duration", "0.2",
                     "--pairs", "2", "--a", "coarse::numerics.dt_s=1e-4", "--b", "fine::numerics.dt_s=1e-5",
                     "--out", str(tmp_path), "--name", "sp"])  # fmt: skip
    assert rc == 0
    rows = [r.split(",") for r in (tmp_path / "sp.csv").read_text().splitlines()[1:]]
    assert [r[2] for r in rows] == ["coarse", "fine", "coarse", "fine"]  # in turn
    walls = [float(r[3]) for r in rows]
    assert all(w > 0 for w in walls)
    # the headline is the median of the pairs' ratios, fine over coarse, as the CSV holds them (not a
    # claim about which is faster: with a run this short the process start, not the steps, sets the
    # time, and a timed test would fail on a busy host)
    md = (tmp_path / "sp.md").read_text()
    headline = float(md.split("**coarse is ")[1].split("x")[0])
    median = float(np.median([walls[1] / walls[0], walls[3] / walls[2]]))
    assert abs(headline - median) <= 0.006  # the report's 2 decimals, from walls the CSV rounds to 1 ms
