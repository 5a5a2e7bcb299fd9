"""Validating a spec costs the same whatever sheet it describes: nothing is built to count it.

A 2 km x 2 km, 8-layer sheet (1.7e9 particles) once drove the API to 11 GB while it built the scene to
count its particles. These requests go over HTTP to the real API (uvicorn, SQLite) and are measured:
each answer within 100 ms (the best of three tries, so a busy host's one slow moment does not count)
and within 50 MB of Python allocations (tracemalloc's peak, numpy's arrays included).
"""

from __future__ import annotations

import time
import tracemalloc
from collections.abc import Iterator
from typing import Any

import httpx
import pytest

from engine import presets
from engine.examples import tiny_case as tiny
from engine.scene.build import build_scene, estimated_bonds
from engine.scene.counts import case_counts, sheet_bond_count, sheet_particle_count
from engine.scene.hcp import hcp_sheet
from engine.spec import apply_overrides, parse_spec
from jobs.settings import load_settings
from service.local import ApiServer

API = "/api/v1"

BIG = [
    {"sheet.length_m": 2000, "sheet.width_m": 2000, "sheet.layers": 8},  # 1.7e9 particles
    {"sheet.length_m": 2000, "sheet.width_m": 500, "sheet.layers": 3},  # 24 M
    {"sheet.length_m": 700, "sheet.width_m": 500},  # 460,000: under the particle limit
    {"sheet.length_m": 2000, "sheet.width_m": 2000, "sheet.thickness_m": 0.05, "sheet.layers": 8},
]


@pytest.fixture(scope="module")
def api(tmp_path_factory: pytest.TempPathFactory) -> Iterator[httpx.Client]:
    from service.app import create_app

    data = tmp_path_factory.mktemp("data")
    settings = load_settings(data_dir=data, redis_url="redis://127.0.0.1:1/0")  # validation needs no broker
    server = ApiServer(create_app(settings, reaper=False))
    with server, httpx.Client(base_url=f"http://127.0.0.1:{server.port}", timeout=60) as client:
        client.post(f"{API}/cases:validate", json={"preset": "T61"})  # imports, first use
        yield client


def _validate(client: httpx.Client, overrides: dict[str, Any]) -> dict[str, Any]:
    r = client.post(f"{API}/cases:validate", json={"preset": "T61", "overrides": overrides})
    assert r.status_code == 200, r.text
    body: dict[str, Any] = r.json()
    return body


@pytest.mark.parametrize("overrides", BIG, ids=lambda o: "x".join(str(v) for v in o.values()))
def test_a_huge_sheet_is_refused_by_its_size_in_milliseconds_and_kilobytes(
    api: httpx.Client, overrides: dict[str, Any]
) -> None:
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        rep = _validate(api, overrides)
        best = min(best, time.perf_counter() - t0)
    assert best < 0.1, f"validation took {best * 1e3:.0f} ms"
    tracemalloc.start()
    try:
        _validate(api, overrides)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 50e6, f"validation allocated {peak / 1e6:.0f} MB"
    # and the numbers are the sheet's, in closed form
    spec = apply_overrides(presets.preset("T61"), [f"{k}={v}" for k, v in overrides.items()])
    particles, bonds = case_counts(spec)
    assert rep["estimate"]["particles"] == particles and rep["estimate"]["bonds"] == bonds
    if particles > 2_000_000:
        assert not rep["valid"]
        assert any(
            e["field"] == "sheet.length_m" and "particles exceed" in e["message"] for e in rep["errors"]
        )


def test_the_counts_are_the_built_sheets() -> None:
    """The closed-form counts are those of the lattice the run builds: presets, the tiny case and 60
    random sheets (sizes, layers, diameters and bond cutoffs)."""
    for spec in [presets.preset(n) for n in ("T61", "T63", "T65")] + [parse_spec(tiny())]:
        scene = build_scene(spec)
        assert case_counts(spec) == (scene.n_particles, estimated_bonds(scene)), spec.name
    import numpy as np
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(22)
    for _ in range(60):
        length, width = rng.uniform(1, 40), rng.uniform(1, 30)
        layers, d, cutoff = int(rng.integers(1, 5)), rng.uniform(0.3, 1.0), rng.uniform(1.0, 1.5)
        xyz = hcp_sheet(length, width, layers=layers, diameter_m=d)
        assert sheet_particle_count(length, width, layers, d) == xyz.shape[0]
        pairs = len(cKDTree(xyz).query_pairs(cutoff * d))
        assert sheet_bond_count(length, width, layers, d, cutoff) == pairs, (length, width, layers, d, cutoff)
    big = apply_overrides(
        presets.preset("T61"), ["sheet.length_m=2000", "sheet.width_m=2000", "sheet.layers=8"]
    )
    assert case_counts(big) == (1_666_179_520, 9_371_594_234)
