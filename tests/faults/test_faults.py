"""Faults with real processes: Redis restarted mid-run, the API killed and started again, a worker killed
with SIGKILL, a full results disk, cancel in every state. The tiny case (149 particles) in LIGGGHTS."""

from __future__ import annotations

import hashlib
import os
import signal
import stat
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from sqlalchemy import select

from engine.examples import tiny_case as tiny
from jobs import broker
from jobs.db import Case, Database
from jobs.local import wait_for
from jobs.procs import processes_in

pytestmark = pytest.mark.timeout(240)


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def running(min_fraction: float) -> Any:
    return lambda c: c["status"] == "running" and c["progress"]["fraction"] >= min_fraction


HOLD_SOLVER = """#!/bin/sh
# stands in for a slow start: waits while $RUBBLE_HOLD exists, then runs the real driver
while [ -e "$RUBBLE_HOLD" ]; do sleep 0.05; done
exec {real} "$@"
"""


def held_solver(root: Path) -> tuple[Path, Path]:
    """A driver whose start waits while a file exists: (the driver for RUBBLE_NATIVE, the hold file)."""
    from engine.native import driver_path

    wrapper = root / "held-solver"
    wrapper.write_text(HOLD_SOLVER.format(real=driver_path()))
    wrapper.chmod(wrapper.stat().st_mode | stat.S_IXUSR)
    return wrapper, root / "hold"


def task_ids(st: Any, case_ids: list[str]) -> list[str]:
    """The task ids (broker message ids) of cases, from the job database."""
    db = Database(st.settings.db_url)
    try:
        with db.session() as s:
            rows = s.execute(select(Case.id, Case.task_id).where(Case.id.in_(case_ids)))
            ids = {cid: tid for cid, tid in rows}
    finally:
        db.dispose()
    return [str(ids[cid]) for cid in case_ids]


def test_redis_restarted_mid_run_loses_no_case_and_runs_none_twice(
    tmp_path: Path, own_redis: Any, stack_maker: Any
) -> None:
    # Both workers hold a running case until Redis is back (their solvers' start is held), so that neither
    # can take a queued message before Redis goes down: the two queued messages are in the broker's queue,
    # the two running ones delivered and unacknowledged, and the restart loses all four.
    wrapper, hold = held_solver(tmp_path)
    hold.touch()
    with stack_maker(tmp_path / "data", own_redis.url) as st:
        for name in ("r1", "r2"):
            st.start_worker(name, RUBBLE_NATIVE=str(wrapper), RUBBLE_HOLD=str(hold))
        busy = [st.submit(tiny(d)) for d in (1.0, 1.2)]
        for cid in busy:
            st.wait(cid, lambda c: c["status"] == "running", 90, "both workers running a case")
            folder = st.settings.cases_dir / cid
            wait_for(lambda f=folder: processes_in(f), 20, "its held solver start")
        waiting = [st.submit(tiny(d)) for d in (0.5, 0.6)]
        busy_tasks, waiting_tasks = task_ids(st, busy), task_ids(st, waiting)

        def in_the_broker() -> bool:
            queued, delivered = broker.task_ids(st.settings)
            return set(waiting_tasks) <= queued and set(busy_tasks) <= set(delivered)

        wait_for(in_the_broker, 20, "the two queued messages in the broker's queue")
        assert all(st.case(c)["status"] == "queued" for c in waiting)
        assert all(st.case(c)["status"] == "running" for c in busy)
        own_redis.restart(down_s=1.0)  # SIGKILL; no persistence: all four messages are gone
        hold.unlink()  # the running cases go on
        done = {cid: st.wait_done(cid, 150) for cid in busy + waiting}
        assert [d["status"] for d in done.values()] == ["succeeded"] * 4, done
        # each case claimed once (attempts 1), never resumed: none ran twice, not even one after the other
        assert [d["attempts"] for d in done.values()] == [1, 1, 1, 1]
        for cid in busy + waiting:
            assert not list((st.settings.cases_dir / cid).glob("in.resume.*"))
        for cid in waiting:
            assert "broker lost its task message; sent again" in (done[cid]["note"] or ""), done[cid]
        for cid in busy:
            assert "sent again" not in (done[cid]["note"] or ""), done[cid]
            assert done[cid]["final_metrics"]["time_s"] == pytest.approx(
                done[cid]["spec"]["numerics"]["duration_s"], abs=0.02
            )

        # the API's pooled broker connections may fail once after the restart; then health is ok again
        def healthy() -> dict[str, Any] | None:
            h: dict[str, Any] = st.http.get("/health").json()
            return h if h["broker"] == "ok" and h["workers"] else None

        h = wait_for(healthy, 15, "health")
        assert {"r1", "r2"} <= {w.split("@")[0] for w in h["workers"]}


def test_api_killed_and_started_again_loses_nothing_and_progress_goes_on(
    tmp_path: Path, redis_url: str, stack_maker: Any
) -> None:
    with stack_maker(tmp_path / "data", redis_url, ["a1"], api="process") as st:
        first = st.submit(tiny(5.0))
        second = st.submit(tiny(0.5))
        before = st.wait(first, running(0.05), 90, "the first case running")
        st.api.kill(signal.SIGKILL)
        db = Database(st.settings.db_url)
        try:

            def step() -> int:
                with db.session() as s:
                    return int(s.scalar(select(Case.step).where(Case.id == first)) or 0)

            s0 = step()
            wait_for(lambda: step() > s0, 20, "progress while the API is down")
        finally:
            db.dispose()
        st.api.start()
        after = st.case(first)
        assert after["progress"]["step"] > before["progress"]["step"]
        listed = st.http.get("/cases").json()
        assert listed["total"] == 2 and {c["id"] for c in listed["items"]} == {first, second}
        done = [st.wait_done(c, 120) for c in (first, second)]
        assert [d["status"] for d in done] == ["succeeded", "succeeded"], done
        assert [d["attempts"] for d in done] == [1, 1]
        dup = st.http.post("/cases", json={"spec": tiny(5.0)})
        assert dup.status_code == 200 and dup.json()["id"] == first and dup.json()["cached"]
        assert st.api.starts == 2


@pytest.fixture(scope="module")
def held(
    tmp_path_factory: pytest.TempPathFactory, redis_url: str, stack_maker: Any
) -> Iterator[tuple[Any, Path]]:
    """One worker whose solver start can be held (a file), renders on, one attempt per case."""
    root = tmp_path_factory.mktemp("held")
    wrapper, hold = held_solver(root)
    with stack_maker(root / "data", redis_url, render=True, max_attempts=1) as st:
        st.start_worker("h1", RUBBLE_NATIVE=str(wrapper), RUBBLE_HOLD=str(hold))
        yield st, hold


def test_cancel_in_every_state(held: tuple[Any, Path]) -> None:
    st, hold = held
    http = st.http

    # starting: claimed by the worker, the solver not started yet
    hold.touch()
    starting = st.submit(tiny(0.7))
    folder = st.settings.cases_dir / starting
    c = st.wait(starting, lambda c: c["status"] == "running", 60, "the claim")
    assert c["progress"]["step"] == 0 and not (folder / "log.in.case").exists()
    wait_for(lambda: processes_in(folder), 20, "the held solver start")
    assert http.post(f"/cases/{starting}/cancel").status_code == 202
    c = st.wait(starting, lambda c: c["status"] != "running", 15, "the cancel while starting")
    assert c["status"] == "cancelled", c
    wait_for(lambda: not processes_in(folder), 10, "no process left")
    assert not (folder / "log.in.case").exists()  # the solver never ran
    hold.unlink()

    # running, and queued behind it
    run = st.submit(tiny(20.0))
    st.wait(run, running(0.02), 60, "the run")
    queued = st.submit(tiny(0.8))
    r = http.post(f"/cases/{queued}/cancel")
    assert r.status_code == 202 and r.json()["status"] == "cancelled", r.text
    t0 = time.monotonic()
    assert http.post(f"/cases/{run}/cancel").status_code == 202
    c = st.wait(run, lambda c: c["status"] != "running", 20, "the cancel while running")
    assert c["status"] == "cancelled" and time.monotonic() - t0 < 15, c
    wait_for(lambda: not processes_in(st.settings.cases_dir / run), 10, "no solver left")

    # rendering: succeeded, the render task queued or running
    rendered = st.submit(tiny(0.3))
    c = st.wait_done(rendered, 90)
    assert c["status"] == "succeeded", c
    folder = st.settings.cases_dir / rendered
    assert not (folder / "render.json").exists()
    h5 = sha256(folder / "results.h5")
    r = http.post(f"/cases/{rendered}/cancel")
    assert r.status_code == 409 and "succeeded" in r.json()["detail"], r.text
    wait_for(lambda: (folder / "render.json").is_file(), 120, "the render")
    assert st.case(rendered)["status"] == "succeeded" and sha256(folder / "results.h5") == h5
    assert http.get(f"/cases/{rendered}/metrics").status_code == 200

    # done: succeeded and cancelled ones stay as they are
    assert http.post(f"/cases/{rendered}/cancel").status_code == 409
    again = http.post(f"/cases/{starting}/cancel")
    assert again.status_code == 202 and again.json()["status"] == "cancelled"

    # the queued one's message was taken and dropped: it never ran
    db = Database(st.settings.db_url)
    with db.session() as s:
        task = s.scalar(select(Case.task_id).where(Case.id == queued))
    db.dispose()
    assert task

    def gone() -> bool:
        waiting, delivered = broker.task_ids(st.settings)
        return task not in waiting and task not in delivered

    wait_for(gone, 30, "the cancelled case's message to be taken")
    q = st.case(queued)
    assert q["status"] == "cancelled" and q["attempts"] == 0 and q["started_at"] is None, q
    assert not (st.settings.cases_dir / queued / "log.in.case").exists()


def test_worker_killed_mid_run_with_no_attempt_left_fails_with_the_reason(held: tuple[Any, Path]) -> None:
    st, _ = held
    cid = st.submit(tiny(6.0, checkpoint_wall_s=1.0))
    c = st.wait(cid, running(0.1), 90, "the run")
    victim = next(w for w in st.workers if w.name == c["worker"])
    victim.kill()  # SIGKILL to the main process and the pool child; the solver is in its own session
    t0 = time.monotonic()
    done = st.wait(cid, lambda c: c["status"] != "running", 30, "the reaper")
    assert done["status"] == "failed", done
    assert done["error"].startswith(f"worker {victim.name} lost (no heartbeat for ")
    assert done["error"].endswith("gave up after 1 attempts") and "\n" not in done["error"]
    assert time.monotonic() - t0 < 20
    wait_for(lambda: not processes_in(st.settings.cases_dir / cid), 10, "the orphaned solver ended")


# --- a full results disk ------------------------------------------------------------------------


@pytest.fixture
def small_disk(tmp_path: Path) -> Iterator[Path]:
    """A 4 MiB tmpfs mounted where the case folders go (root only)."""
    if os.geteuid() != 0:
        pytest.skip("mounting a small tmpfs needs root")
    where = tmp_path / "data" / "cases"
    where.mkdir(parents=True)
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=4m", "tmpfs", str(where)], capture_output=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs: {r.stderr.decode().strip()}")
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], check=False)


def test_full_results_disk_fails_the_case_with_that_reason_and_keeps_earlier_results(
    tmp_path: Path, redis_url: str, small_disk: Path, stack_maker: Any
) -> None:
    db_url = f"sqlite:///{tmp_path / 'jobs.db'}"  # the job database is not on the results disk
    with stack_maker(tmp_path / "data", redis_url, ["d1"], database_url=db_url) as st:
        assert st.settings.cases_dir == small_disk
        first = st.submit(tiny(0.5))
        assert st.wait_done(first, 90)["status"] == "succeeded"
        results = small_disk / first / "results.h5"
        digest, metrics = sha256(results), st.http.get(f"/cases/{first}/metrics").json()
        fs = os.statvfs(small_disk)
        ballast = small_disk / "ballast"
        with ballast.open("wb") as f:  # leave 300 KiB: enough to start, not for a 1 s run's outputs
            f.write(b"\0" * (fs.f_bavail * fs.f_frsize - 300 * 1024))
        second = st.submit(tiny(1.0))
        done = st.wait_done(second, 90)
        assert done["status"] == "failed", done
        assert done["error"].startswith("no space left on the results disk (") and "\n" not in done["error"]
        assert sha256(results) == digest
        assert st.http.get(f"/cases/{first}/metrics").json() == metrics
        assert st.case(first)["status"] == "succeeded"
        # space again: the next case runs
        ballast.unlink()
        assert (small_disk / second / "spec.json").is_file(), "the failed case's folder is kept"
        third = st.submit(tiny(0.4))
        assert st.wait_done(third, 90)["status"] == "succeeded"


TAKER = """
import sys, time
from kombu import Connection
with Connection(sys.argv[1]) as conn:
    chan = conn.channel()
    for _ in range(200):
        m = chan.basic_get(sys.argv[2], no_ack=False)  # taken, never acknowledged
        if m is not None:
            print(m.headers["id"], flush=True)
            break
        time.sleep(0.05)
    time.sleep(600)  # killed here, like a worker that dies before it claims the case
"""


def test_a_message_taken_by_a_consumer_that_died_is_sent_again(
    tmp_path: Path, redis_url: str, stack_maker: Any
) -> None:
    import sys

    with stack_maker(tmp_path / "data", redis_url) as st:
        cid = st.submit(tiny(0.4))
        taker = subprocess.Popen(
            [sys.executable, "-c", TAKER, st.settings.redis_url, st.settings.queue],
            stdout=subprocess.PIPE,
            text=True,
        )
        try:
            assert taker.stdout is not None
            taken = taker.stdout.readline().strip()
        finally:
            taker.kill()  # SIGKILL: no chance to give the message back
            taker.wait()
        waiting, delivered = broker.task_ids(st.settings)
        assert taken in delivered and taken not in waiting  # unacknowledged, redelivered only in 49 h
        st.start_worker("t1")
        done = st.wait_done(cid, 60)
        assert done["status"] == "succeeded" and done["attempts"] == 1, done
        assert "broker lost its task message; sent again" in done["note"]


def test_a_message_a_live_worker_holds_is_not_taken_for_lost(
    tmp_path: Path, redis_url: str, stack_maker: Any
) -> None:
    """A case whose message a live worker took but has not claimed yet (its pool starts a process per
    task, seconds on a busy host) must not be sent again however long that takes; a message no live
    worker holds must. Case X is made to look like either by pointing its task id at a message: the one
    worker holds A's (A is claimed, its solver start held by a file), and nobody holds a made-up one."""
    import datetime as dt
    import uuid

    from sqlalchemy import update

    from jobs import recovery
    from jobs.db import utcnow

    wrapper, hold = held_solver(tmp_path)
    hold.touch()
    with stack_maker(tmp_path / "data", redis_url) as st:
        st.start_worker("l1", RUBBLE_NATIVE=str(wrapper), RUBBLE_HOLD=str(hold))
        a = st.submit(tiny(0.4))
        st.wait(a, lambda c: c["status"] == "running", 60, "A's claim")
        x = st.submit(tiny(0.41))
        a_task, x_task = task_ids(st, [a, x])
        waiting, delivered = broker.task_ids(st.settings)
        assert a_task in delivered and x_task in waiting
        db = Database(st.settings.db_url)
        later = utcnow() + dt.timedelta(seconds=st.settings.stale_after_s + 60)  # long past any margin
        try:
            with db.session() as s:
                s.execute(update(Case).where(Case.id == x).values(task_id=a_task))
            assert recovery.requeue_lost_messages(db, st.settings, st.celery, now=later, force=True) == []
            assert "lost its task message" not in (st.case(x)["note"] or "")
            with db.session() as s:
                s.execute(update(Case).where(Case.id == x).values(task_id=uuid.uuid4().hex))
            # sent again, by this call or by the API's own reaper if it came first
            recovery.requeue_lost_messages(db, st.settings, st.celery, now=later, force=True)
            c = st.wait(x, lambda c: "lost its task message" in (c["note"] or ""), 30, "X sent again")
            assert c["status"] == "queued" and c["attempts"] == 0, c
        finally:
            db.dispose()
            hold.unlink()
        done = [st.wait_done(cid, 90) for cid in (a, x)]
        assert [(d["status"], d["attempts"]) for d in done] == [("succeeded", 1), ("succeeded", 1)], done
