"""A failing solver keeps its log and a one-line reason; revoke ends the run; the stack on PostgreSQL."""

from __future__ import annotations

import stat
from pathlib import Path
from typing import Any

import pytest

from engine.examples import tiny_case as tiny
from jobs import local
from jobs.celery_app import make_celery
from jobs.db import Case, Database, migrate
from jobs.local import wait_for
from jobs.procs import processes_in
from jobs.settings import load_settings
from service import cases, schemas
from worker import tasks

pytestmark = pytest.mark.timeout(240)

FAKE_SOLVER = """#!/bin/sh
# stands in for rubble-liggghts: writes a LIGGGHTS-style log with an error and fails
log=log.lammps
while [ $# -gt 0 ]; do [ "$1" = "-log" ] && log="$2"; shift; done
echo 'LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0)' > "$log"
echo 'ERROR: Lost atoms: original 149 current 3 (thermo.cpp:441)' >> "$log"
echo "ERROR: Lost atoms: original 149 current 3 (thermo.cpp:441)"
exit 1
"""


def test_a_failed_run_keeps_its_log_and_one_line_reason(
    tmp_path: Path, redis_url: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    fake = tmp_path / "fake-solver"
    fake.write_text(FAKE_SOLVER)
    fake.chmod(fake.stat().st_mode | stat.S_IXUSR)
    monkeypatch.setenv("RUBBLE_NATIVE", str(fake))
    settings = load_settings(data_dir=tmp_path / "data", redis_url=redis_url, queue="rubble-test-nobody")
    migrate(settings.db_url)
    db = Database(settings.db_url)
    celery = make_celery(settings)
    sub = cases.submit(db, settings, celery, schemas.CaseRequest(spec=tiny(0.5)))
    assert tasks.run(db, settings, sub.case.id, 0, "here", None) == "failed"
    assert tasks.run(db, settings, sub.case.id, 0, "here", None) == "skipped"  # a redelivered message
    with db.session() as s:
        c = s.get(Case, sub.case.id)
        assert c is not None
    assert c.status == "failed" and c.finished_at is not None
    assert c.error is not None and "\n" not in c.error  # one line, from the LIGGGHTS error
    assert c.error.startswith(
        "numerical instability: particles left the box (lost atoms: 149 at the start, 3 now)"
    )
    log = settings.cases_dir / c.id / "log.in.case"
    assert "ERROR: Lost atoms" in log.read_text()
    db.dispose()


def test_revoke_with_terminate_cancels_and_ends_the_solver(stack: Any) -> None:
    http = stack.http
    cid = http.post("/cases", json={"spec": tiny(19.0)}).json()["id"]
    folder = stack.settings.cases_dir / cid

    def running() -> dict[str, Any] | None:
        c: dict[str, Any] = http.get(f"/cases/{cid}").json()
        return c if c["status"] == "running" and c["progress"]["fraction"] > 0.02 else None

    wait_for(running, 60, "the run")
    with stack_db(stack) as db, db.session() as s:
        task_id = s.get(Case, cid).task_id  # type: ignore[union-attr]
    stack.celery.control.revoke(task_id, terminate=True, signal="SIGKILL")
    done = wait_for(
        lambda: (c := http.get(f"/cases/{cid}").json())["status"] != "running" and c, 20, "the revoke"
    )
    assert done["status"] == "cancelled" and "revoked" in done["note"], done
    wait_for(lambda: not processes_in(folder), 10, "no solver process left")
    # the worker whose child was killed goes on serving
    follow = http.post("/cases", json={"spec": tiny(0.3)}).json()["id"]
    wait_for(lambda: http.get(f"/cases/{follow}").json()["status"] == "succeeded", 60, "the next case")


class stack_db:
    def __init__(self, stack: Any) -> None:
        self.db = Database(stack.settings.db_url)

    def __enter__(self) -> Database:
        return self.db

    def __exit__(self, *exc: object) -> None:
        self.db.dispose()


def test_end_to_end_on_postgresql(tmp_path: Path, redis_url: str, request: pytest.FixtureRequest) -> None:
    reason = local.postgres_reason()
    if reason:
        pytest.skip(reason)
    make_stack = request.getfixturevalue("stack_factory")
    with local.postgres_database() as url:
        gen = make_stack(tmp_path, redis_url, url, ["pg1"])
        stack = next(gen)
        try:
            assert stack.settings.db_url.startswith("postgresql+psycopg://")
            r = stack.http.post("/cases", json={"spec": tiny(0.5)})
            assert r.status_code == 202
            cid = r.json()["id"]
            done = wait_for(
                lambda: (
                    (c := stack.http.get(f"/cases/{cid}").json())["status"] not in ("queued", "running") and c
                ),
                90,
                "the case on PostgreSQL",
            )
            assert done["status"] == "succeeded", done
            assert stack.http.get(f"/cases/{cid}/metrics").json()["series"]["z_max"]
            assert stack.http.get("/health").json()["workers"] == [stack.workers[0].name]
        finally:
            gen.close()
