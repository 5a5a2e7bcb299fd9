"""The REST API against a real database (SQLite and PostgreSQL) and a real Redis broker, no worker."""

from __future__ import annotations

import datetime as dt
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import update

from engine.examples import tiny_case as tiny
from engine.field_cases import FIELD_CASES
from engine.results import FINAL_METRIC_LABELS
from jobs import recovery
from jobs.db import Case, utcnow
from jobs.settings import Settings

API = "/api/v1"
PROBLEM = "application/problem+json"


def submit(client: TestClient, body: dict[str, Any]) -> Any:
    return client.post(f"{API}/cases", json=body)


def test_openapi_has_stable_operation_ids_and_problem_responses(client: TestClient) -> None:
    doc = client.get(f"{API}/openapi.json").json()
    ops = {op["operationId"]: op for path in doc["paths"].values() for op in path.values()}
    assert set(ops) >= {
        "createCase", "validateCase", "listCases", "getCase", "cancelCase", "deleteCase", "getCaseMetrics",
        "listArtifacts", "getArtifact", "streamCaseEvents", "createSweep", "getSweep", "listSweeps",
        "listPresets", "getHealth",
    }  # fmt: skip
    assert PROBLEM in ops["getCase"]["responses"]["404"]["content"]
    assert PROBLEM in ops["createCase"]["responses"]["422"]["content"]
    assert "Problem" in doc["components"]["schemas"]
    assert "/api/v1/cases:validate" in doc["paths"]


def test_validate_reports_errors_with_paths_and_estimates_cost(client: TestClient) -> None:
    bad = tiny()
    bad["sheet"]["length_m"] = -3
    bad["numerics"]["ranks"] = 0
    r = client.post(f"{API}/cases:validate", json={"spec": bad})
    assert r.status_code == 200
    rep = r.json()
    assert not rep["valid"]
    assert {e["field"] for e in rep["errors"]} == {"sheet.length_m", "numerics.ranks"}

    narrow = tiny()
    narrow["sheet"]["width_m"] = 5
    rep = client.post(f"{API}/cases:validate", json={"spec": narrow}).json()
    assert [e["field"] for e in rep["errors"]] == ["sheet.width_m"]

    rep = client.post(f"{API}/cases:validate", json={"spec": tiny()}).json()
    assert rep["valid"], rep
    est = rep["estimate"]
    assert est["particles"] == 149 and est["bonds"] == 398 and est["steps"] == 10_000
    assert est["rate_particle_steps_per_s_per_rank"] == 2.5e6
    assert est["wall_s"] == pytest.approx(5.0 + 149 * 10_000 / 2.5e6)
    # 3 m strips beside the cone; dt = 1e-4 s is stable but above the bond_breaks accuracy limit
    assert [w["field"] for w in rep["warnings"]] == ["sheet.width_m", "numerics.dt_s"]
    assert "bond_breaks accuracy limit" in rep["warnings"][1]["message"]

    rep = client.post(f"{API}/cases:validate", json={"preset": "T61"}).json()
    assert rep["valid"] and rep["estimate"]["particles"] == 5672 and rep["estimate"]["steps"] == 10_000_000
    # over an hour at the service's rate, and 1e-5 s far below auto: both said, with the way out
    warned = {w["field"]: w["message"] for w in rep["warnings"]}
    assert "estimated 3.2 h of wall time" in warned["numerics.duration_s"]
    assert "RUBBLE_BONDED_RATE" in warned["numerics.duration_s"]
    assert "below 'auto'" in warned["numerics.dt_s"] and "numerics.dt_s=auto" in warned["numerics.dt_s"]
    long = {"preset": "T61", "overrides": {"sheet.length_m": 1000, "numerics.dt_s": "auto"}}
    rep = client.post(f"{API}/cases:validate", json=long).json()
    assert rep["valid"] and [w["field"] for w in rep["warnings"]] == ["numerics.duration_s"]
    rep = client.post(f"{API}/cases:validate", json={"preset": "T52"}).json()
    assert rep["estimate"]["bonds"] == 0 and rep["estimate"]["rate_particle_steps_per_s_per_rank"] == 1e7


def test_preset_with_overrides_is_accepted_and_duplicates_hit_the_cache(client: TestClient) -> None:
    body = {"preset": "T61", "overrides": {"numerics.duration_s": 2, "sheet.length_m": 30}}
    r = submit(client, body)
    assert r.status_code == 202, r.text
    case = r.json()
    assert r.headers["location"] == f"{API}/cases/{case['id']}"
    assert case["status"] == "queued" and case["preset"] == "T61" and not case["cached"]
    assert case["spec"]["sheet"]["length_m"] == 30 and case["spec"]["numerics"]["duration_s"] == 2
    assert case["links"]["metrics"] == f"{API}/cases/{case['id']}/metrics"

    again = submit(client, {**body, "name": "another-name"})  # the name is not part of the identity
    assert again.status_code == 200 and again.json()["cached"] and again.json()["id"] == case["id"]
    forced = submit(client, {**body, "force": True})
    assert forced.status_code == 202 and forced.json()["id"] != case["id"]
    listed = submit(client, {"preset": "T61", "overrides": ["numerics.duration_s=2", "sheet.length_m=30"]})
    assert listed.json()["cached"]


def test_invalid_submissions_are_problem_details_with_field_paths(client: TestClient) -> None:
    bad = tiny()
    bad["sheet"]["thickness_m"] = "thick"
    r = submit(client, {"spec": bad})
    assert r.status_code == 422 and r.headers["content-type"].startswith(PROBLEM)
    prob = r.json()
    assert prob["status"] == 422 and prob["title"] == "Invalid case"
    assert [e["field"] for e in prob["errors"]] == ["sheet.thickness_m"]

    r = submit(client, {"preset": "T61", "overrides": {"sheet.nope": 1}})
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "sheet.nope"
    r = submit(client, {"preset": "T99"})
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "preset"
    r = submit(client, {"preset": "T61", "spec": tiny()})
    assert r.status_code == 422
    r = submit(client, {"preset": "T61", "colour": "red"})  # request body validation
    assert r.status_code == 422 and r.headers["content-type"].startswith(PROBLEM)
    assert r.json()["errors"][0]["field"] == "colour"
    r = submit(client, {"preset": "T61", "overrides": {"numerics.ranks": 1000}})
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "numerics.ranks"


def test_unknown_things_are_404_problems(client: TestClient) -> None:
    for path in ("/cases/nope", "/cases/nope/metrics", "/cases/nope/artifacts", "/sweeps/nope", "/nothing"):
        r = client.get(API + path)
        assert r.status_code == 404, path
        assert r.headers["content-type"].startswith(PROBLEM)
        assert r.json()["status"] == 404


def test_list_paginates_and_filters(client: TestClient) -> None:
    ids = [submit(client, {"spec": tiny(0.1 * (k + 1))}).json()["id"] for k in range(5)]
    submit(client, {"preset": "T62", "overrides": {"numerics.duration_s": 1}})
    page = client.get(f"{API}/cases", params={"limit": 2}).json()
    assert page["total"] == 6 and len(page["items"]) == 2 and "next" in page["links"]
    assert page["items"][0]["spec"] is None  # listings leave the spec out
    seen = []
    offset = 0
    while True:
        p = client.get(f"{API}/cases", params={"limit": 2, "offset": offset}).json()
        seen += [c["id"] for c in p["items"]]
        if "next" not in p["links"]:
            break
        offset += 2
    assert len(seen) == 6 and set(ids) <= set(seen)
    assert client.get(f"{API}/cases", params={"preset": "t62"}).json()["total"] == 1
    assert client.get(f"{API}/cases", params={"status": "running"}).json()["total"] == 0
    assert client.get(f"{API}/cases", params={"status": ["queued", "running"]}).json()["total"] == 6
    future = (utcnow() + dt.timedelta(hours=1)).isoformat()
    assert client.get(f"{API}/cases", params={"created_after": future}).json()["total"] == 0
    assert client.get(f"{API}/cases", params={"created_before": future}).json()["total"] == 6
    ahead = (utcnow() + dt.timedelta(minutes=30)).astimezone(dt.timezone(dt.timedelta(hours=-5))).isoformat()
    assert client.get(f"{API}/cases", params={"created_after": ahead}).json()["total"] == 0
    behind = (utcnow() - dt.timedelta(minutes=30)).astimezone(dt.timezone(dt.timedelta(hours=5))).isoformat()
    assert client.get(f"{API}/cases", params={"created_after": behind}).json()["total"] == 6
    r = client.get(f"{API}/cases", params={"status": "sleeping"})
    assert r.status_code == 422 and r.json()["errors"][0]["field"].startswith("query.status")


def test_cancel_and_delete(client: TestClient, app: Any) -> None:
    case = submit(client, {"spec": tiny()}).json()
    r = client.post(f"{API}/cases/{case['id']}/cancel")
    assert r.status_code == 202 and r.json()["status"] == "cancelled"
    assert client.post(f"{API}/cases/{case['id']}/cancel").status_code == 202  # idempotent
    assert client.get(f"{API}/cases/{case['id']}/metrics").status_code == 409
    assert client.delete(f"{API}/cases/{case['id']}").status_code == 204
    assert client.get(f"{API}/cases/{case['id']}").status_code == 404

    running = submit(client, {"spec": tiny(2)}).json()
    with app.state.db.session() as s:
        s.execute(update(Case).where(Case.id == running["id"]).values(status="running"))
    r = client.delete(f"{API}/cases/{running['id']}")
    assert r.status_code == 409 and r.headers["content-type"].startswith(PROBLEM)
    r = client.post(f"{API}/cases/{running['id']}/cancel")
    assert r.status_code == 202 and r.json()["status"] == "running" and r.json()["cancel_requested"]
    with app.state.db.session() as s:
        s.execute(update(Case).where(Case.id == running["id"]).values(status="succeeded"))
    assert client.post(f"{API}/cases/{running['id']}/cancel").status_code == 409


def test_artifacts_etag_range_304_and_no_traversal(client: TestClient, settings: Settings) -> None:
    case = submit(client, {"spec": tiny()}).json()
    folder = settings.cases_dir / case["id"]
    folder.mkdir(parents=True)
    (folder / "in.case").write_text("# deck\n" + "x" * 100)
    (folder / "log.in.case").write_text("LIGGGHTS log\n")
    (settings.cases_dir / "secret.txt").write_text("not yours")
    (settings.data_dir / "other").write_text("not yours")

    items = client.get(f"{API}/cases/{case['id']}/artifacts").json()["items"]
    assert [a["name"] for a in items] == ["in.case", "log.in.case"]
    url = f"{API}/cases/{case['id']}/artifacts/in.case"
    r = client.get(url)
    assert r.status_code == 200 and r.content.startswith(b"# deck") and r.headers["accept-ranges"] == "bytes"
    etag = r.headers["etag"]
    assert etag == items[0]["etag"]
    assert client.get(url, headers={"If-None-Match": etag}).status_code == 304
    part = client.get(url, headers={"Range": "bytes=2-5"})
    assert part.status_code == 206 and part.content == b"deck"
    assert part.headers["content-range"] == f"bytes 2-5/{len(r.content)}"
    assert client.get(url, headers={"Range": "bytes=-3"}).content == b"xxx"
    r = client.get(url, headers={"Range": "bytes=9999-"})
    assert r.status_code == 416 and r.headers["content-type"].startswith(PROBLEM)
    assert r.json()["errors"][0]["field"] == "header.Range"
    assert r.headers["content-range"].startswith("bytes */")
    assert client.get(url, headers={"Range": "bytes=0-1", "If-Range": '"stale"'}).status_code == 200
    assert client.get(f"{API}/cases/{case['id']}/artifacts/log").text == "LIGGGHTS log\n"
    for name in ("..%2Fsecret.txt", "..%2F..%2Fother", ".hidden", "%2Fetc%2Fpasswd", "frames"):
        r = client.get(f"{API}/cases/{case['id']}/artifacts/{name}")
        assert r.status_code == 404, name
    # the client folds the dots: /api/v1/cases/secret.txt, not a case id
    r = client.get(f"{API}/cases/{case['id']}/artifacts/../../secret.txt")
    assert r.status_code == 422 and b"not yours" not in r.content


def test_vtk_zip_is_made_on_first_request(client: TestClient, settings: Settings) -> None:
    import io
    import zipfile

    case = submit(client, {"spec": tiny()}).json()
    folder = settings.cases_dir / case["id"]
    (folder / "vtk").mkdir(parents=True)
    (folder / "vtk" / "particles.pvd").write_text("<VTKFile/>")
    (folder / "vtk" / "particles_0000.vtp").write_text("<VTKFile/>")
    url = f"{API}/cases/{case['id']}/artifacts/vtk.zip"
    assert client.get(url).status_code == 404  # no finished run yet
    (folder / "results.h5").write_bytes(b"")
    r = client.get(url)
    assert r.status_code == 200
    names = zipfile.ZipFile(io.BytesIO(r.content)).namelist()
    assert names == ["vtk/particles.pvd", "vtk/particles_0000.vtp"]


def test_presets_and_health(client: TestClient) -> None:
    presets = client.get(f"{API}/presets").json()
    assert [p["name"] for p in presets][:2] == ["T52", "T53"] and len(presets) == 16 + len(FIELD_CASES)
    assert {p["kind"] for p in presets[:16]} == {"reference"} and {p["kind"] for p in presets[16:]} == {
        "field"
    }
    # the labels the viewer heads its tables with: the engine's, one per final metric
    assert client.get(f"{API}/final-metrics").json() == FINAL_METRIC_LABELS
    h = client.get(f"{API}/health")
    assert h.status_code == 200
    assert h.json()["database"] == "ok" and h.json()["broker"] == "ok"
    assert h.json()["workers"] == [] and h.json()["status"] == "degraded"


def test_health_reports_a_dead_broker(tmp_path: Path) -> None:
    from jobs import local
    from jobs.settings import load_settings
    from service.app import create_app

    port = local.free_port()
    app = create_app(load_settings(data_dir=tmp_path, redis_url=f"redis://127.0.0.1:{port}/0"), reaper=False)
    with TestClient(app) as c:
        h = c.get(f"{API}/health")
        assert h.status_code == 503 and h.json()["broker"].startswith("error")
        r = submit(c, {"spec": tiny()})
        assert r.status_code == 503 and r.headers["content-type"].startswith(PROBLEM)


def test_sweeps_make_one_case_per_point(client: TestClient) -> None:
    body = {
        "name": "grid",
        "base": {"spec": tiny()},
        "grid": {"bonds.sigma_max_pa": [8e4, 9e4], "numerics.duration_s": [0.5, 1.0]},
    }
    r = client.post(f"{API}/sweeps", json=body)
    assert r.status_code == 202, r.text
    sw = r.json()
    assert r.headers["location"] == f"{API}/sweeps/{sw['id']}"
    assert sw["total"] == 4 and sw["counts"]["queued"] == 4 and not sw["done"]
    assert sw["points"][1]["point"] == {"bonds.sigma_max_pa": 8e4, "numerics.duration_s": 1.0}
    case = client.get(f"{API}/cases/{sw['points'][1]['case_id']}").json()
    assert case["spec"]["numerics"]["duration_s"] == 1.0 and case["name"] == "grid-1"
    assert client.get(f"{API}/cases", params={"sweep": sw["id"]}).json()["total"] == 4

    ref = client.post(
        f"{API}/sweeps",
        json={
            "name": "matrix",
            "matrix": "reference",
            "base": {"preset": "T61", "overrides": {"numerics.duration_s": 1}},
        },
    ).json()
    assert ref["total"] == 14
    assert [p["point"]["preset"] for p in ref["points"]][:3] == ["T52", "T53", "T54"]

    bad = client.post(f"{API}/sweeps", json={**body, "grid": {"sheet.length_m": [20, -1]}})
    assert bad.status_code == 422 and bad.json()["errors"][0]["field"] == "points[1].sheet.length_m"


def test_reaper_resumes_or_fails_cases_with_a_stale_heartbeat(client: TestClient, app: Any) -> None:
    settings, db, celery = app.state.settings, app.state.db, app.state.celery
    a = submit(client, {"spec": tiny(1.0)}).json()["id"]
    b = submit(client, {"spec": tiny(1.5)}).json()["id"]
    old = utcnow() - dt.timedelta(seconds=settings.stale_after_s + 5)
    with db.session() as s:
        s.execute(
            update(Case)
            .where(Case.id == a)
            .values(status="running", attempts=1, heartbeat_at=old, worker="w1")
        )
        s.execute(
            update(Case)
            .where(Case.id == b)
            .values(status="running", attempts=settings.max_attempts, heartbeat_at=old, worker="w2")
        )
    assert sorted(recovery.reap(db, settings, celery)) == sorted([a, b])
    ca, cb = client.get(f"{API}/cases/{a}").json(), client.get(f"{API}/cases/{b}").json()
    assert ca["status"] == "queued" and ca["attempts"] == 1 and "worker w1 lost" in ca["note"]
    assert (
        cb["status"] == "failed"
        and "worker w2 lost" in cb["error"]
        and "gave up after 3 attempts" in cb["error"]
    )
    assert recovery.reap(db, settings, celery) == []
