"""Spec values that once crashed the API, were stored although no run could use them, or were coerced.

Over HTTP on the real API (uvicorn, SQLite, a private Redis), one keep-alive connection per test: every
refusal is a 422 problem+json naming the field (``cases:validate``: a report with ``valid: false`` and
the same field), nothing is stored, and the connection serves the next request.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from engine.examples import tiny_case as tiny
from engine.field_cases import FIELD_CASES
from jobs.settings import load_settings
from service.local import ApiServer

API = "/api/v1"
PROBLEM = "application/problem+json"

# (override, the field the error names): each once answered 500, was accepted as infinity, or was
# coerced into another value
REFUSED: list[tuple[dict[str, Any], str]] = [
    ({"cone.upper_start_m": 100}, "cone.upper_start_m"),
    ({"cone.upper_start_m": -100}, "cone.upper_start_m"),
    ({"cone.upper_start_m": 1e308}, "cone.upper_start_m"),
    ({"cone.upper_start_m": -1e308}, "cone.upper_start_m"),
    ({"bonds.kn_pa_m": 1e308}, "bonds.kn_pa_m"),
    ({"bonds.kt_pa_m": 1e308}, "bonds.kt_pa_m"),
    ({"bonds.kn_pa_m": 1e-308}, "bonds.kn_pa_m"),
    ({"bonds.kn_pa_m": 5e-324}, "bonds.kn_pa_m"),
    ({"particles.density_kg_m3": 1e-308}, "particles.density_kg_m3"),
    ({"particles.density_kg_m3": 1100}, "particles.density_kg_m3"),  # heavier than the water
    ({"sheet.length_m": 1e-9}, "sheet.length_m"),
    ({"sheet.width_m": 1e-9}, "sheet.width_m"),
    ({"sheet.length_m": 1.5}, "sheet.length_m"),  # fewer than 3 particles long
    ({"numerics.dt_s": 5e-324}, "numerics.dt_s"),
    ({"numerics.output_interval_s": 5e-324}, "numerics.output_interval_s"),
    ({"sheet.length_m": True}, "sheet.length_m"),
    ({"sheet.length_m": "20"}, "sheet.length_m"),
    ({"sheet.layers": 2.0}, "sheet.layers"),
    ({"spec_version": 99}, "spec_version"),
]
INFINITE = ["bonds.sigma_max_pa", "bonds.tau_max_pa", "numerics.checkpoint_wall_s"]


@pytest.fixture
def http(tmp_path: Path, redis_url: str) -> Iterator[httpx.Client]:
    from service.app import create_app

    settings = load_settings(data_dir=tmp_path / "data", redis_url=redis_url)
    server = ApiServer(create_app(settings, reaper=False))
    with server, httpx.Client(base_url=f"{server.url}{API}", timeout=60) as client:
        yield client


def _refused(r: httpx.Response, field: str) -> dict[str, Any]:
    assert r.status_code == 422, (r.status_code, r.text)
    assert r.headers["content-type"].startswith(PROBLEM)
    prob: dict[str, Any] = r.json()
    assert field in [e["field"] for e in prob["errors"]], prob
    return prob


def _post_raw(http: httpx.Client, path: str, text: str) -> httpx.Response:
    return http.post(path, content=text.encode(), headers={"content-type": "application/json"})


def _nothing_stored(http: httpx.Client) -> None:
    assert http.get("/cases").json()["total"] == 0
    assert http.get("/presets").status_code == 200  # the connection still serves


def test_each_bad_value_is_a_422_naming_the_field_on_every_route(http: httpx.Client) -> None:
    for overrides, field in REFUSED:
        body = {"preset": "T61", "overrides": overrides}
        prob = _refused(http.post("/cases", json=body), field)
        assert field in prob["detail"]
        _refused(http.post("/sweeps", json={"base": body}), f"points[0].{field}")
        rep = http.post("/cases:validate", json=body)
        assert rep.status_code == 200 and not rep.json()["valid"], (overrides, rep.text)
        assert field in [e["field"] for e in rep.json()["errors"]]
    _nothing_stored(http)


def test_infinity_and_nan_are_refused_as_a_raw_token_a_yaml_override_and_a_sweep_point(
    http: httpx.Client,
) -> None:
    for field in INFINITE:
        for token in ("Infinity", "-Infinity", "NaN"):
            raw = f'{{"preset": "T61", "overrides": {{"{field}": {token}}}}}'
            _refused(_post_raw(http, "/cases", raw), field)
            rep = _post_raw(http, "/cases:validate", raw).json()
            assert not rep["valid"] and rep["errors"][0]["field"] == field
        _refused(http.post("/cases", json={"preset": "T61", "overrides": [f"{field}=.inf"]}), field)
        grid = f'{{"base": {{"preset": "T61"}}, "grid": {{"{field}": [1e5, Infinity]}}}}'
        _refused(_post_raw(http, "/sweeps", grid), f"points[1].{field}")
    _nothing_stored(http)


def test_presets_are_known_everywhere_and_a_grid_over_them_carries_their_physics(http: httpx.Client) -> None:
    _refused(
        http.post("/sweeps", json={"base": {"preset": "T61"}, "grid": {"preset": ["T999"]}}),
        "points[0].preset",
    )
    _refused(http.post("/sweeps", json={"base": {"preset": "T61"}, "grid": {"bonds.damping": []}}), "grid")
    _refused(http.post("/cases", json={"preset": "T61", "overrides": {"preset": "T52"}}), "preset")
    _refused(http.post("/cases", json={"spec": {**tiny(), "preset": "T999"}}), "preset")
    _nothing_stored(http)
    short = {"numerics.duration_s": 1, "sheet.length_m": 20, "sheet.width_m": 24}
    r = http.post(
        "/sweeps", json={"base": {"preset": "T61", "overrides": short}, "grid": {"preset": ["T52", "T61"]}}
    )
    assert r.status_code == 202, r.text
    ids = [p["case_id"] for p in r.json()["points"]]
    t52 = http.get("/cases", params={"preset": "T52"}).json()["items"]
    assert [c["id"] for c in t52] == [ids[0]]
    assert http.get(f"/cases/{ids[0]}").json()["spec"]["bonds"]["enabled"] is False  # T52: unbonded
    assert http.get(f"/cases/{ids[1]}").json()["spec"]["bonds"]["enabled"] is True


def test_an_unexpected_error_is_a_problem_and_the_connection_survives(http: httpx.Client) -> None:
    from service import specs

    def broken(*_: Any, **__: Any) -> Any:
        raise RuntimeError("a defect nobody expected")

    real = specs.validation_report
    specs.validation_report = broken
    try:
        r = http.post("/cases:validate", json={"preset": "T61"})
    finally:
        specs.validation_report = real
    assert r.status_code == 500 and r.headers["content-type"].startswith(PROBLEM)
    assert r.json()["title"] == "Internal error" and "a defect" not in r.text  # no internals leak
    assert http.post("/cases:validate", json={"preset": "T61"}).json()["valid"]  # same connection


def test_artifacts_answer_head_and_ranges_of_any_length(http: httpx.Client, tmp_path: Path) -> None:
    r = http.post("/cases", json={"spec": tiny()})
    assert r.status_code == 202
    cid = r.json()["id"]
    folder = tmp_path / "data" / "cases" / cid
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "in.case").write_text("# a deck\n" * 10)
    head = http.head(f"/cases/{cid}/artifacts/in.case")
    assert head.status_code == 200 and head.content == b""
    assert head.headers["content-length"] == "90" and head.headers["etag"]
    part = http.head(f"/cases/{cid}/artifacts/in.case", headers={"Range": "bytes=0-8"})
    assert part.status_code == 206 and part.headers["content-length"] == "9"
    for rng in ("bytes=" + "9" * 5000 + "-", "bytes=0-" + "9" * 5000, "bytes=-" + "9" * 5000):
        got = http.get(f"/cases/{cid}/artifacts/in.case", headers={"Range": rng})
        if rng.startswith("bytes=9"):
            assert got.status_code == 416 and got.headers["content-type"].startswith(PROBLEM)
        else:  # to the end of the file / the whole file as its last bytes
            assert got.status_code == 206 and got.content == (folder / "in.case").read_bytes()
    (folder / "previews").mkdir()
    (folder / "previews" / "side.png").write_bytes(b"\x89PNG" + b"0" * 96)
    head = http.head(f"/cases/{cid}/previews/side.png")
    assert head.status_code == 200 and head.content == b"" and head.headers["content-length"] == "100"
    # Allow names HEAD only where HEAD is served: every method it names is answered, none with 405
    for path in (f"/cases/{cid}", f"/cases/{cid}/artifacts/in.case", "/cases", "/presets"):
        refused = http.request("TRACE", path)
        assert refused.status_code == 405
        for method in refused.headers["allow"].split(", "):
            if method in ("GET", "HEAD"):
                assert http.request(method, path).status_code != 405, (method, path)
    assert "HEAD" not in http.request("TRACE", f"/cases/{cid}").headers["allow"]


def test_every_preset_has_a_description(http: httpx.Client) -> None:
    items = http.get("/presets").json()
    assert len(items) == 16 + len(FIELD_CASES)
    for p in items:
        assert p["description"].startswith(p["name"] + ": ") and " m sheet" in p["description"], p
    assert "sigma_max = 8e+04 Pa" in json.dumps([p for p in items if p["name"] == "T40"])
