"""API tokens and case owners, through the real API (SQLite and PostgreSQL, Redis): who may write, cancel,
delete and read; the owner is stored as a hash; tokens never reach a log, a response or the database."""

from __future__ import annotations

import contextlib
import hashlib
import logging
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from fastapi.testclient import TestClient
from pydantic import SecretStr
from sqlalchemy import select, text

from engine.examples import tiny_case as tiny
from jobs import local
from jobs.db import Case
from jobs.settings import Settings, SettingsError, load_settings

API = "/api/v1"
PROBLEM = "application/problem+json"
ALICE = "alice-token-0123456789abcdef"
BOB = "bob-token-fedcba9876543210xyz"


def bearer(token: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {token}"}


@contextlib.contextmanager
def api(settings: Settings, **overrides: Any) -> Iterator[TestClient]:
    from service.app import create_app

    if "api_tokens" in overrides:
        overrides["api_tokens"] = SecretStr(overrides["api_tokens"])
    s = settings.model_copy(update=overrides)
    with TestClient(create_app(s, reaper=False)) as client:
        yield client


def unauthorized(r: Any) -> None:
    assert r.status_code == 401, r.text
    assert r.headers["content-type"].startswith(PROBLEM)
    assert r.headers["www-authenticate"].startswith("Bearer")
    assert r.json()["errors"][0]["field"] == "header.Authorization"


def test_without_tokens_anyone_may_write_and_nothing_is_owned(settings: Settings) -> None:
    with api(settings) as c:
        r = c.post(f"{API}/cases", json={"spec": tiny()})
        assert r.status_code == 202
        case_id = r.json()["id"]
        assert c.post(f"{API}/cases/{case_id}/cancel").status_code == 202
        assert c.delete(f"{API}/cases/{case_id}").status_code == 204
        # a token sent to a service without tokens is ignored, not an error
        assert c.post(f"{API}/cases", json={"spec": tiny(0.5)}, headers=bearer(ALICE)).status_code == 202
        with c.app.state.db.session() as s:  # type: ignore[attr-defined]
            assert [o for o in s.scalars(select(Case.owner))] == [None]
        doc = c.get(f"{API}/openapi.json").json()
        assert "securitySchemes" not in doc["components"]
        assert "401" not in doc["paths"]["/api/v1/cases"]["post"]["responses"]


def test_writes_need_a_token_and_only_the_owner_may_cancel_or_delete(settings: Settings) -> None:
    with api(settings, api_tokens=f"{ALICE},{BOB}") as c:
        unauthorized(c.post(f"{API}/cases", json={"spec": tiny()}))
        unauthorized(c.post(f"{API}/cases", json={"spec": tiny()}, headers=bearer("not-a-known-token-x")))
        unauthorized(
            c.post(f"{API}/cases", json={"spec": tiny()}, headers={"Authorization": f"Basic {ALICE}"})
        )
        unauthorized(c.post(f"{API}/sweeps", json={"base": {"spec": tiny()}, "grid": {"sheet.seed": [1]}}))
        assert c.get(f"{API}/cases").json()["total"] == 0

        r = c.post(f"{API}/cases", json={"spec": tiny()}, headers=bearer(ALICE))
        assert r.status_code == 202, r.text
        case_id = r.json()["id"]
        assert "owner" not in r.json()  # the hash is not shown either
        with c.app.state.db.session() as s:  # type: ignore[attr-defined]
            row = s.get(Case, case_id)
            assert row is not None and row.owner == hashlib.sha256(ALICE.encode()).hexdigest()
            dump = " ".join(str(v) for v in s.execute(text("SELECT * FROM cases")).all())
        assert ALICE not in dump and BOB not in dump

        # reads stay open; validate is not a write
        assert c.get(f"{API}/cases/{case_id}").status_code == 200
        assert c.post(f"{API}/cases:validate", json={"spec": tiny()}).json()["valid"]

        unauthorized(c.post(f"{API}/cases/{case_id}/cancel"))
        r = c.post(f"{API}/cases/{case_id}/cancel", headers=bearer(BOB))
        assert r.status_code == 403 and r.headers["content-type"].startswith(PROBLEM)
        assert r.json()["errors"][0]["field"] == "header.Authorization"
        assert "another API token" in r.json()["detail"]
        assert c.get(f"{API}/cases/{case_id}").json()["status"] == "queued"  # bob changed nothing
        assert c.post(f"{API}/cases/{case_id}/cancel", headers=bearer(ALICE)).json()["status"] == "cancelled"
        assert c.delete(f"{API}/cases/{case_id}", headers=bearer(BOB)).status_code == 403
        unauthorized(c.delete(f"{API}/cases/{case_id}"))
        assert c.delete(f"{API}/cases/{case_id}", headers=bearer(ALICE)).status_code == 204

        # a duplicate submitted by bob is alice's case (cached): still alice's to cancel
        a = c.post(f"{API}/cases", json={"spec": tiny(0.7)}, headers=bearer(ALICE)).json()
        b = c.post(f"{API}/cases", json={"spec": tiny(0.7)}, headers=bearer(BOB)).json()
        assert b["cached"] and b["id"] == a["id"]
        assert c.post(f"{API}/cases/{a['id']}/cancel", headers=bearer(BOB)).status_code == 403

        # sweeps: every point is owned by the sweep's token
        sw = c.post(
            f"{API}/sweeps",
            json={"base": {"spec": tiny()}, "grid": {"sheet.seed": [1, 2]}},
            headers=bearer(BOB),
        )
        assert sw.status_code == 202, sw.text
        for p in sw.json()["points"]:
            assert c.post(f"{API}/cases/{p['case_id']}/cancel", headers=bearer(ALICE)).status_code == 403
            assert c.post(f"{API}/cases/{p['case_id']}/cancel", headers=bearer(BOB)).status_code == 202

        doc = c.get(f"{API}/openapi.json").json()
        assert doc["components"]["securitySchemes"]["bearerToken"]["scheme"] == "bearer"
        ops = {op["operationId"]: op for path in doc["paths"].values() for op in path.values()}
        for op_id in ("createCase", "cancelCase", "deleteCase", "createSweep"):
            assert ops[op_id]["security"] == [{"bearerToken": []}] and "401" in ops[op_id]["responses"]
        assert "security" not in ops["getCase"] and "security" not in ops["validateCase"]


def test_cases_from_before_tokens_can_be_changed_by_any_token(settings: Settings) -> None:
    with api(settings) as c:
        case_id = c.post(f"{API}/cases", json={"spec": tiny()}).json()["id"]
    with api(settings, api_tokens=ALICE) as c:
        unauthorized(c.post(f"{API}/cases/{case_id}/cancel"))
        assert c.post(f"{API}/cases/{case_id}/cancel", headers=bearer(ALICE)).status_code == 202


def test_reads_can_need_a_token(settings: Settings) -> None:
    with api(settings, api_tokens=ALICE, read_requires_token=True) as c:
        case_id = c.post(f"{API}/cases", json={"spec": tiny()}, headers=bearer(ALICE)).json()["id"]
        for path in ("/cases", f"/cases/{case_id}", f"/cases/{case_id}/artifacts", "/presets", "/sweeps/x"):
            unauthorized(c.get(API + path))
            assert c.get(API + path, headers=bearer(ALICE)).status_code in (200, 404), path
        unauthorized(c.get(f"{API}/cases/{case_id}/frames"))
        unauthorized(c.post(f"{API}/cases:validate", json={"spec": tiny()}))
        assert c.get(f"{API}/health").status_code == 200  # probes stay open
        # and the labels the viewer reads as it loads, before a token is typed
        assert c.get(f"{API}/final-metrics").json()["z_max_m"] == "z_max (m)"
        doc = c.get(f"{API}/openapi.json")
        assert doc.status_code == 200
        ops = {op["operationId"]: op for path in doc.json()["paths"].values() for op in path.values()}
        assert ops["getCase"]["security"] == [{"bearerToken": []}] and "security" not in ops["getHealth"]
        assert "security" not in ops["listFinalMetrics"]  # the document says what is open


def test_token_settings_are_checked(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(
        SettingsError, match="RUBBLE_READ_REQUIRES_TOKEN is set but RUBBLE_API_TOKENS is empty"
    ):
        load_settings(data_dir=tmp_path, read_requires_token=True)
    with pytest.raises(SettingsError, match="1 token") as exc:
        load_settings(data_dir=tmp_path, api_tokens=f"{ALICE}, tiny-tok")
    assert "tiny-tok" not in str(exc.value) and ALICE not in str(exc.value)
    monkeypatch.setenv("RUBBLE_API_TOKENS", f" {ALICE} ,{BOB},")
    s = load_settings(data_dir=tmp_path)
    assert s.tokens == [ALICE, BOB]
    assert ALICE not in repr(s) and ALICE not in str(s) and ALICE not in s.model_dump_json()


def test_tokens_are_never_logged(settings: Settings, caplog: pytest.LogCaptureFixture) -> None:
    """Every logger at DEBUG, uvicorn's access log included, while tokens good and bad are sent."""
    import uvicorn

    from service.app import create_app

    s = settings.model_copy(update={"api_tokens": SecretStr(f"{ALICE},{BOB}")})
    caplog.set_level(logging.DEBUG)
    app = create_app(s, reaper=False)
    port = local.free_port()
    config = uvicorn.Config(
        app, host="127.0.0.1", port=port, log_level="debug", log_config=None, access_log=True
    )
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    local.wait_for(lambda: server.started, 20, "uvicorn")
    wrong = "wrong-token-0000000000000000"
    try:
        with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=10) as h:
            case = h.post(f"{API}/cases", json={"spec": tiny()}, headers=bearer(ALICE))
            assert case.status_code == 202
            case_id = case.json()["id"]
            answers = [
                h.post(f"{API}/cases", json={"spec": tiny()}, headers=bearer(wrong)),
                h.post(f"{API}/cases/{case_id}/cancel", headers=bearer(BOB)),
                h.post(f"{API}/cases/{case_id}/cancel", headers={"Authorization": f"Token {wrong}"}),
                h.delete(f"{API}/cases/{case_id}", headers=bearer(ALICE)),  # 409: still queued
                h.post(f"{API}/cases", json={"spec": {"name": "x\ny"}}, headers=bearer(ALICE)),
                h.get(f"{API}/cases/{case_id}", headers=bearer(wrong)),
            ]
            assert [a.status_code for a in answers] == [401, 403, 401, 409, 422, 401]
    finally:
        server.should_exit = True
        thread.join(timeout=20)
    logged = caplog.text + " ".join(str(r.args) for r in caplog.records)
    assert "POST /api/v1/cases" in logged  # the access log was captured
    assert len(caplog.records) >= 8
    for token in (ALICE, BOB, wrong):
        assert token not in logged
        for a in answers:
            assert token not in a.text and token not in str(a.headers)


def test_migration_0002_adds_the_owner_column(settings: Settings) -> None:
    from alembic import command
    from sqlalchemy import inspect

    from jobs.db import Database, alembic_config, migrate

    migrate(settings.db_url)
    db = Database(settings.db_url)
    try:
        cols = {c["name"]: c for c in inspect(db.engine).get_columns("cases")}
        assert "owner" in cols and cols["owner"]["nullable"]
        assert "ix_cases_owner" in {i["name"] for i in inspect(db.engine).get_indexes("cases")}
        command.downgrade(alembic_config(settings.db_url), "0001")
        db.dispose()
        assert "owner" not in {c["name"] for c in inspect(db.engine).get_columns("cases")}
        migrate(settings.db_url)
        db.dispose()
        assert "owner" in {c["name"] for c in inspect(db.engine).get_columns("cases")}
    finally:
        db.dispose()
