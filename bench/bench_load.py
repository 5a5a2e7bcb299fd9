"""Load on the API over loopback: concurrent submissions with duplicates, then list/status latency with
many stored cases.

    .venv/bin/python bench/bench_load.py                      # 200 submissions, 10,000 stored cases
    .venv/bin/python bench/bench_load.py --json out.json --reads 2000

What it does, all on 127.0.0.1 with real processes (no worker: nothing runs, the queue is checked):

1. a private redis-server on a free port, a temporary data dir and SQLite job database (or --db URL);
2. ``--stored`` finished cases inserted directly through the DB layer (jobs.db), in one transaction;
3. the API as a subprocess (``python -m cli serve``, i.e. ``rubble serve``), its reaper on;
4. ``--submissions`` POST /cases at once from ``--concurrency`` client threads: ``--distinct`` specs of
   the tiny case (different durations), each sent submissions/distinct times, in a shuffled order;
5. checks: every request answered 202 or 200; per spec exactly one 202 and every other answer the same
   case (cached); the database holds one case per spec with its task id, the stored cases untouched;
   the broker queue holds exactly one message per new case (no duplicate runs);
6. latency of listCases (first page; a status filter; a deep page) and getCase, ``--reads`` requests
   each from ``--read-concurrency`` threads: p50, p95, p99, max.

Bounded: at most a few thousand requests, a time limit per request (30 s) and for the whole run.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime as dt
import json
import os
import random
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from collections import Counter, defaultdict
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

import httpx  # noqa: E402

from engine.examples import tiny_case as tiny  # noqa: E402
from jobs import local  # noqa: E402


@dataclass
class Result:
    submissions: int = 0
    distinct: int = 0
    concurrency: int = 0
    stored: int = 0
    answered: int = 0
    codes: dict[str, int] = field(default_factory=dict)
    submit_wall_s: float = 0.0
    submit_latency_ms: dict[str, float] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)
    cases_in_db: int = 0
    messages_in_queue: int = 0
    latency_ms: dict[str, dict[str, float]] = field(default_factory=dict)
    insert_s: float = 0.0

    @property
    def ok(self) -> bool:
        return not self.problems


def percentiles(samples_s: list[float]) -> dict[str, float]:
    ms = sorted(x * 1000 for x in samples_s)

    def q(p: float) -> float:
        return ms[min(len(ms) - 1, max(0, int(round(p * len(ms) + 0.5)) - 1))]  # nearest rank

    return {
        "n": len(ms),
        "p50": round(q(0.50), 2),
        "p95": round(q(0.95), 2),
        "p99": round(q(0.99), 2),
        "max": round(ms[-1], 2),
        "mean": round(statistics.fmean(ms), 2),
    }


def insert_cases(db_url: str, n: int, seed: int = 1) -> float:
    """``n`` finished cases (succeeded, failed, cancelled) straight into the job database; seconds taken."""
    from sqlalchemy import insert

    from engine.spec import parse_spec
    from jobs.db import Case, Database

    rng = random.Random(seed)
    spec = parse_spec(tiny(1.0)).model_dump(mode="json")
    t0 = time.monotonic()
    now = dt.datetime.now(dt.UTC)
    rows = []
    for i in range(n):
        status = rng.choices(["succeeded", "failed", "cancelled"], [8, 1, 1])[0]
        created = now - dt.timedelta(days=30, seconds=(n - i) * 60)
        rows.append(
            {
                "id": uuid.uuid4().hex[:16],
                "name": f"stored-{i}",
                "preset": rng.choice([None, "T61", "T52"]),
                "spec": spec,
                "spec_hash": uuid.uuid4().hex + uuid.uuid4().hex,
                "status": status,
                "created_at": created,
                "started_at": created,
                "finished_at": created + dt.timedelta(seconds=30),
                "heartbeat_at": created + dt.timedelta(seconds=30),
                "worker": "w@bench",
                "attempts": 1,
                "cancel_requested": status == "cancelled",
                "fraction": 1.0 if status == "succeeded" else 0.5,
                "step": 10000,
                "total_steps": 10000,
                "sim_time_s": 1.0,
                "wall_s": 30.0,
                "eta_s": 0.0,
                "estimate": {},
                "time_limit_s": 600.0,
                "error": "LIGGGHTS: Lost atoms" if status == "failed" else None,
                "note": None,
                "final_metrics": {"time_s": 1.0, "z_max": 0.1} if status == "succeeded" else None,
            }
        )
    db = Database(db_url)
    try:
        with db.session() as s:
            for k in range(0, n, 2000):
                s.execute(insert(Case), rows[k : k + 2000])
    finally:
        db.dispose()
    return time.monotonic() - t0


class Api:
    """The API as a `rubble serve` subprocess (its own process: the clients here do not share its GIL)."""

    def __init__(self, env: dict[str, str], log: Path) -> None:
        self.port = local.free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        full = {**os.environ, **env, "RUBBLE_HOST": "127.0.0.1", "RUBBLE_PORT": str(self.port)}
        self._log = log.open("ab")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "cli", "serve"],
            cwd=REPO,
            env=full,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )

        def up() -> bool:
            if self.proc.poll() is not None:
                raise RuntimeError(f"the API exited ({self.proc.returncode}); see {log}")
            with contextlib.suppress(httpx.HTTPError):
                return httpx.get(self.url + "/api/v1/presets", timeout=2).status_code == 200
            return False

        local.wait_for(up, 60, "the API", every_s=0.2)

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log.close()


@contextlib.contextmanager
def load_stack(workdir: Path, db_url: str | None, stored: int) -> Iterator[tuple[Any, Api, float]]:
    """Redis, a migrated database with ``stored`` cases, the API; yields (settings, api, insert seconds)."""
    from jobs.db import migrate
    from jobs.settings import load_settings

    with local.redis_server() as redis_url:
        settings = load_settings(
            data_dir=workdir / "data",
            database_url=db_url,
            redis_url=redis_url,
            queue=f"rubble-load-{uuid.uuid4().hex[:8]}",
        )
        migrate(settings.db_url)
        insert_s = insert_cases(settings.db_url, stored) if stored else 0.0
        env = local.worker_env(settings)
        api = Api(env, workdir / "api.log")
        try:
            yield settings, api, insert_s
        finally:
            api.stop()


Item = tuple[int, int | str, str | None, bool, float]  # spec index, status code or error, id, cached, s


def submit_storm(
    url: str, submissions: int, distinct: int, concurrency: int, seed: int = 2
) -> dict[str, Any]:
    """``submissions`` POST /cases at once; returns the answers per spec index and the latencies."""
    order = [i % distinct for i in range(submissions)]
    random.Random(seed).shuffle(order)
    specs = [tiny(round(0.5 + 0.01 * i, 2)) for i in range(distinct)]
    start = threading.Barrier(min(concurrency, submissions))
    answers: list[Item] = []
    lock = threading.Lock()
    limits = httpx.Limits(max_connections=concurrency, max_keepalive_connections=concurrency)
    with httpx.Client(base_url=url + "/api/v1", timeout=30, limits=limits) as http:

        def one(k: int) -> None:
            idx = order[k]
            if k < concurrency:
                with contextlib.suppress(threading.BrokenBarrierError):
                    start.wait(30)
            t0 = time.perf_counter()
            try:
                r = http.post("/cases", json={"spec": specs[idx]})
                body = r.json()
                item: Item = (
                    idx,
                    r.status_code,
                    body.get("id"),
                    bool(body.get("cached")),
                    time.perf_counter() - t0,
                )
            except Exception as exc:  # counted as not answered
                item = (idx, f"{type(exc).__name__}: {exc}", None, False, time.perf_counter() - t0)
            with lock:
                answers.append(item)

        t0 = time.perf_counter()
        with ThreadPoolExecutor(concurrency) as pool:
            list(pool.map(one, range(submissions)))
        wall = time.perf_counter() - t0
    return {"answers": answers, "wall_s": wall}


def check_submissions(res: Result, answers: list[Any], settings: Any, stored: int) -> None:
    """All answered; one case per spec; the database and the broker queue agree (no duplicate run)."""
    import redis
    from sqlalchemy import func, select

    from jobs.db import Case, Database

    res.codes = dict(Counter(str(a[1]) for a in answers))
    res.answered = sum(1 for a in answers if isinstance(a[1], int))
    if len(answers) != res.submissions or res.answered != res.submissions:
        res.problems.append(f"{res.submissions - res.answered} submissions not answered: {res.codes}")
    by_spec: dict[int, list[Any]] = defaultdict(list)
    for a in answers:
        by_spec[a[0]].append(a)
    ids = set()
    for idx, got in by_spec.items():
        new = [a for a in got if a[1] == 202]
        cached = [a for a in got if a[1] == 200 and a[3]]
        if len(new) != 1 or len(cached) != len(got) - 1 or len({a[2] for a in got}) != 1:
            res.problems.append(f"spec {idx}: answers {[(a[1], a[2], a[3]) for a in got]}")
        ids |= {a[2] for a in got}
    db = Database(settings.db_url)
    try:
        with db.session() as s:
            total = s.scalar(select(func.count()).select_from(Case)) or 0
            new_rows = s.execute(
                select(Case.id, Case.status, Case.task_id).where(Case.worker.is_(None))
            ).all()
    finally:
        db.dispose()
    res.cases_in_db = int(total)
    if total != stored + res.distinct:
        res.problems.append(f"{total} cases in the database, expected {stored} + {res.distinct}")
    if {r.id for r in new_rows} != ids:
        res.problems.append("the database's new cases are not the ones the answers named")
    if any(r.status != "queued" or not r.task_id for r in new_rows):
        res.problems.append("a new case is not queued with a task id")
    r = redis.Redis.from_url(settings.redis_url)
    try:
        raw = r.lrange(settings.queue, 0, -1)
    finally:
        r.close()
    msgs = [json.loads(m)["headers"] for m in raw]
    res.messages_in_queue = len(msgs)
    run_ids = [m["argsrepr"] for m in msgs if m["task"] == "rubble.run_case"]
    if len(msgs) != res.distinct or len(set(run_ids)) != len(run_ids):
        res.problems.append(f"{len(msgs)} messages in the queue for {res.distinct} cases (duplicates?)")
    if {m["id"] for m in msgs} != {row.task_id for row in new_rows}:
        res.problems.append("the queued messages are not the new cases' tasks")


def timed_gets(http: httpx.Client, calls: list[tuple[str, Any]], concurrency: int) -> dict[str, Any]:
    """GET every (path, params) from ``concurrency`` threads: percentiles and the non-200 count."""
    times: list[float] = []
    bad: list[int] = []
    lock = threading.Lock()

    def one(call: tuple[str, Any]) -> None:
        t0 = time.perf_counter()
        r = http.get(call[0], params=call[1])
        took = time.perf_counter() - t0
        with lock:
            times.append(took)
            if r.status_code != 200:
                bad.append(r.status_code)

    with ThreadPoolExecutor(concurrency) as pool:
        list(pool.map(one, calls))
    return {**percentiles(times), "errors": len(bad)}


def read_latency(url: str, settings: Any, reads: int, concurrency: int, seed: int = 3) -> dict[str, Any]:
    """p50/p95/p99/max of listCases (three queries) and getCase, ``reads`` requests each."""
    from sqlalchemy import select

    from jobs.db import Case, Database

    db = Database(settings.db_url)
    try:
        with db.session() as s:
            ids = list(s.scalars(select(Case.id)))
    finally:
        db.dispose()
    rng = random.Random(seed)
    endpoints: dict[str, Any] = {
        "listCases (first page, 50)": lambda: ("/cases", None),
        "listCases (status=failed)": lambda: ("/cases", {"status": "failed"}),
        "listCases (offset 9000, 50)": lambda: ("/cases", {"offset": 9000}),
        "getCase": lambda: (f"/cases/{rng.choice(ids)}", None),
    }
    out: dict[str, Any] = {}
    limits = httpx.Limits(max_connections=concurrency, max_keepalive_connections=concurrency)
    with httpx.Client(base_url=url + "/api/v1", timeout=30, limits=limits) as http:
        for name, make in endpoints.items():
            calls = [make() for _ in range(reads)]
            http.get(calls[0][0], params=calls[0][1]).raise_for_status()  # warm
            out[name] = timed_gets(http, calls, concurrency)
    return out


def run(
    submissions: int = 200,
    distinct: int = 50,
    concurrency: int = 50,
    stored: int = 10_000,
    reads: int = 500,
    read_concurrency: int = 4,
    db_url: str | None = None,
    workdir: Path | None = None,
) -> Result:
    res = Result(submissions=submissions, distinct=distinct, concurrency=concurrency, stored=stored)
    with contextlib.ExitStack() as stack:
        if workdir is None:
            workdir = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="rubble-load-")))
        settings, api, res.insert_s = stack.enter_context(load_stack(workdir, db_url, stored))
        storm = submit_storm(api.url, submissions, distinct, concurrency)
        res.submit_wall_s = round(storm["wall_s"], 3)
        res.submit_latency_ms = percentiles([a[4] for a in storm["answers"]])
        check_submissions(res, storm["answers"], settings, stored)
        if reads:
            res.latency_ms = read_latency(api.url, settings, reads, read_concurrency)
            for name, lat in res.latency_ms.items():
                if lat["errors"]:
                    res.problems.append(f"{name}: {lat['errors']} answers other than 200")
    return res


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--submissions", type=int, default=200)
    p.add_argument("--distinct", type=int, default=50)
    p.add_argument("--concurrency", type=int, default=50)
    p.add_argument("--stored", type=int, default=10_000)
    p.add_argument("--reads", type=int, default=500)
    p.add_argument("--read-concurrency", type=int, default=4)
    p.add_argument("--db", default=None, help="database URL (default: SQLite in a temporary folder)")
    p.add_argument(
        "--postgres",
        action="store_true",
        help="a fresh PostgreSQL database on the server of RUBBLE_TEST_PG_URL, dropped afterwards",
    )
    p.add_argument("--json", type=Path, default=None, help="write the result here too")
    a = p.parse_args(argv)
    if not (1 <= a.submissions <= 5000 and 1 <= a.distinct <= a.submissions and a.reads <= 20_000):
        p.error("bounded: 1-5000 submissions, distinct <= submissions, at most 20,000 reads")
    t0 = time.monotonic()
    with contextlib.ExitStack() as stack:
        db_url = stack.enter_context(local.postgres_database()) if a.postgres else a.db
        res = run(a.submissions, a.distinct, a.concurrency, a.stored, a.reads, a.read_concurrency, db_url)
    database = "postgresql" if a.postgres or (a.db or "").startswith("postgres") else "sqlite"
    out = {
        **res.__dict__,
        "database": database,
        "ok": res.ok,
        "total_wall_s": round(time.monotonic() - t0, 1),
    }
    print(json.dumps(out, indent=1))
    print(f"\n{'endpoint':32} {'n':>6} {'p50 ms':>8} {'p95 ms':>8} {'p99 ms':>8} {'max ms':>8}")
    rows = {"createCase (the storm)": res.submit_latency_ms, **res.latency_ms}
    for name, lat in rows.items():
        print(f"{name:32} {lat['n']:>6} {lat['p50']:>8} {lat['p95']:>8} {lat['p99']:>8} {lat['max']:>8}")
    if a.json:
        a.json.write_text(json.dumps(out, indent=1) + "\n")
    return 0 if res.ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
