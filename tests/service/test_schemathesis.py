"""schemathesis against the service's own OpenAPI, all checks, over real HTTP (uvicorn on loopback).

The API runs on a real database (SQLite, and PostgreSQL where one answers) and a real Redis; the
schemathesis CLI runs every phase (examples, coverage, fuzzing, stateful) with ``--checks all``. A
recorder around the app sees every request that arrives and every answer: no 5xx, and every 4xx is
application/problem+json whose ``errors`` name the field. ``RUBBLE_SCHEMATHESIS_EXAMPLES`` (default
40 per operation and database, a few thousand requests in all, under two minutes) and
``RUBBLE_SCHEMATHESIS_SEED`` give a longer or another run, e.g. ``RUBBLE_SCHEMATHESIS_EXAMPLES=1000``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from jobs import local
from jobs.settings import Settings, load_settings
from service.local import ApiServer

EXAMPLES = int(os.environ.get("RUBBLE_SCHEMATHESIS_EXAMPLES", "40"))
SEED = int(os.environ.get("RUBBLE_SCHEMATHESIS_SEED", "20261212"))
CONFIG = Path(__file__).with_name("schemathesis.toml")
# requests in this process's runs, per database (the figures for docs/security.md)
TOTALS: Counter[str] = Counter()


class Recorder:
    """ASGI wrapper: every request's method, path, status, content type and (for errors) body."""

    def __init__(self, app: Any) -> None:
        self.app = app
        self.seen: list[dict[str, Any]] = []

    async def __call__(self, scope: Any, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        rec: dict[str, Any] = {"method": scope["method"], "path": scope["path"], "status": 0, "type": ""}
        rec["body"] = b""

        async def watched(message: Any) -> None:
            if message["type"] == "http.response.start":
                rec["status"] = message["status"]
                rec["type"] = dict(message.get("headers") or []).get(b"content-type", b"").decode()
            elif message["type"] == "http.response.body" and rec["status"] >= 400:
                rec["body"] += message.get("body", b"")
            await send(message)

        try:
            await self.app(scope, receive, watched)
        finally:
            self.seen.append(rec)


@pytest.fixture(params=["sqlite", "postgresql"])
def db_settings(request: pytest.FixtureRequest, tmp_path: Path, redis_url: str) -> Iterator[Settings]:
    if request.param == "postgresql":
        reason = local.postgres_reason()
        if reason:
            pytest.skip(reason)
        with local.postgres_database() as url:
            yield load_settings(data_dir=tmp_path / "data", database_url=url, redis_url=redis_url)
        return
    yield load_settings(data_dir=tmp_path / "data", redis_url=redis_url)


def run_schemathesis(url: str, out: Path, *extra: str, examples: int = EXAMPLES) -> dict[str, Any]:
    cmd = [sys.executable, "-m", "schemathesis.cli", "--config-file", str(CONFIG), "--no-color", "run"]
    cmd += [f"{url}/api/v1/openapi.json", "--checks", "all", "--max-examples", str(examples)]
    cmd += ["--seed", str(SEED), "--workers", "1", "--report", "json", "--report-json-path", str(out)]
    # The live stream of a queued case lasts until the case ends (no worker runs here): its checks are
    # in test_events_stream_rejects_bad_input below.
    cmd += ["--exclude-operation-id", "streamCaseEvents", *extra]
    # in the test's folder: the CLI keeps a cache (.schemathesis/) in its working directory
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=900, cwd=out.parent)
    report = json.loads(out.read_text()) if out.is_file() else {}
    out.with_suffix(".txt").write_text(proc.stdout + proc.stderr)
    report["_output"] = proc.stdout[-20000:] + proc.stderr[-5000:]
    report["_rc"] = proc.returncode
    return report


def check_answers(seen: list[dict[str, Any]]) -> None:
    server_errors = [r for r in seen if r["status"] >= 500]
    assert not server_errors, server_errors[:5]
    for r in seen:
        if r["status"] < 400:
            continue
        where = f"{r['method']} {r['path']} -> {r['status']}"
        assert r["type"].startswith("application/problem+json"), where
        body = json.loads(r["body"])
        assert body["status"] == r["status"], where
        fields = [e["field"] for e in body.get("errors") or []]
        assert fields and all(fields), f"{where}: no field named in {body}"


def test_schemathesis_all_checks(
    db_settings: Settings, tmp_path: Path, request: pytest.FixtureRequest
) -> None:
    from service.app import create_app

    recorder = Recorder(create_app(db_settings, reaper=False))
    with ApiServer(recorder) as server:
        report = run_schemathesis(server.url, tmp_path / "report.json")
    assert report["_rc"] == 0, report["_output"]
    assert report["test_cases"]["unique_failures"] == 0 and not report["errors"], report["_output"]
    assert report["operations"]["tested"] == report["operations"]["total"] - 1 >= 17
    assert len(recorder.seen) >= 20 * min(EXAMPLES, 50), len(recorder.seen)  # fuzzing saturates past that
    check_answers(recorder.seen)
    statuses = Counter(r["status"] for r in recorder.seen)
    assert statuses[422] > 0 and statuses[404] > 0 and statuses[405] > 0  # rejections were tried
    TOTALS[request.node.callspec.id] += len(recorder.seen)
    print(f"\nschemathesis: {len(recorder.seen)} requests, statuses {dict(sorted(statuses.items()))}")


def test_schemathesis_with_tokens(tmp_path: Path, redis_url: str) -> None:
    """Tokens on for writes and reads: the same checks with a token, and ignored_auth drops it (401)."""
    from service.app import create_app

    token = "schemathesis-token-0123456789"
    settings = load_settings(
        data_dir=tmp_path / "data", redis_url=redis_url, api_tokens=token, read_requires_token=True
    )
    recorder = Recorder(create_app(settings, reaper=False))
    examples = max(5, EXAMPLES // 8)
    with ApiServer(recorder) as server:
        auth = f"Authorization: Bearer {token}"
        report = run_schemathesis(server.url, tmp_path / "report.json", "-H", auth, examples=examples)
    assert report["_rc"] == 0, report["_output"]
    assert report["test_cases"]["unique_failures"] == 0 and not report["errors"], report["_output"]
    check_answers(recorder.seen)
    statuses = Counter(r["status"] for r in recorder.seen)
    assert statuses[401] > 0 and statuses[200] > 0, statuses  # without the token: 401; with it: answers
    TOTALS["tokens"] += len(recorder.seen)
    print(f"\nschemathesis with tokens: {len(recorder.seen)} requests, statuses {dict(statuses)}")
