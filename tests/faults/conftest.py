"""Real processes for the fault and load tests: a Redis that can be restarted on its port, the API as a
`rubble serve` subprocess (so that it can be killed and started again) or on uvicorn in a thread, and
Celery prefork workers. Short heartbeats so that a lost worker or message is noticed within seconds.
Every process started here is stopped in the fixtures' teardown."""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import uuid
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx
import pytest

from jobs import local
from jobs.settings import Settings, load_settings
from service.local import ApiServer

LIVENESS = {"heartbeat_s": 0.5, "stale_after_s": 4.0, "reap_interval_s": 0.5}
TERMINAL = ("succeeded", "failed", "cancelled")


class RedisProcess:
    """redis-server on a fixed loopback port (no persistence), stoppable and startable again."""

    def __init__(self, port: int | None = None) -> None:
        exe = shutil.which("redis-server")
        if exe is None:
            pytest.skip("redis-server not installed")
        self.exe = exe
        self.port = port or local.free_port()
        self.url = f"redis://127.0.0.1:{self.port}/0"
        self.dir = tempfile.mkdtemp(prefix="rubble-redis-")
        self.proc: subprocess.Popen[bytes] | None = None
        self.restarts = 0

    def start(self) -> None:
        cmd = [self.exe, "--port", str(self.port), "--bind", "127.0.0.1", "--save", "", "--appendonly", "no"]
        self.proc = subprocess.Popen(
            [*cmd, "--dir", self.dir], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
        )
        proc = self.proc
        local.wait_for(lambda: local.port_open(self.port) or proc.poll() is not None, 10, "redis-server")
        if proc.poll() is not None:
            raise RuntimeError(f"redis-server exited with code {proc.returncode} on port {self.port}")

    def stop(self, sig: int = signal.SIGTERM) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.proc = None

    def restart(self, down_s: float = 1.0) -> None:
        """SIGKILL, `down_s` seconds with no broker, start again: the queue is gone (no persistence)."""
        import time

        self.stop(signal.SIGKILL)
        time.sleep(down_s)
        self.start()
        self.restarts += 1

    def close(self) -> None:
        self.stop()
        shutil.rmtree(self.dir, ignore_errors=True)


class ApiProcess:
    """`python -m cli serve` (the `rubble serve` command) as a subprocess in its own session."""

    def __init__(self, env: dict[str, str], port: int, log_path: Path) -> None:
        self.env = {**os.environ, **env, "RUBBLE_HOST": "127.0.0.1", "RUBBLE_PORT": str(port)}
        self.port = port
        self.url = f"http://127.0.0.1:{port}"
        self.log_path = log_path
        self.proc: subprocess.Popen[bytes] | None = None
        self.starts = 0

    def start(self, timeout_s: float = 60) -> None:
        log = self.log_path.open("ab")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "cli", "serve"],
            cwd=local.REPO,
            env=self.env,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        log.close()
        proc = self.proc

        def up() -> bool:
            if proc.poll() is not None:
                raise RuntimeError(f"the API exited ({proc.returncode}); see {self.log_path}")
            try:
                return httpx.get(self.url + "/api/v1/presets", timeout=2).status_code == 200
            except httpx.HTTPError:
                return False

        local.wait_for(up, timeout_s, "the API", every_s=0.2)
        self.starts += 1

    def kill(self, sig: int = signal.SIGKILL) -> None:
        if self.proc is not None and self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.proc.pid, sig)
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        self.proc = None


@dataclass
class Stack:
    settings: Settings
    env: dict[str, str]
    http: httpx.Client
    celery: Any
    logs: Path
    api: Any
    workers: list[local.WorkerProcess] = field(default_factory=list)

    def start_worker(self, name: str, **env: str) -> local.WorkerProcess:
        w = local.WorkerProcess({**self.env, **env}, name, self.logs / f"{name}.log")
        self.workers.append(w)
        w.wait_ready(self.celery)
        return w

    def case(self, case_id: str) -> dict[str, Any]:
        r = self.http.get(f"/cases/{case_id}")
        r.raise_for_status()
        out: dict[str, Any] = r.json()
        return out

    def wait(self, case_id: str, cond: Any, timeout_s: float, what: str) -> dict[str, Any]:
        def check() -> dict[str, Any] | None:
            try:
                c = self.case(case_id)
            except httpx.HTTPError:
                return None  # the API is being restarted
            return c if cond(c) else None

        out: dict[str, Any] = local.wait_for(check, timeout_s, what, 0.2)
        return out

    def wait_done(self, case_id: str, timeout_s: float = 120) -> dict[str, Any]:
        return self.wait(case_id, lambda c: c["status"] in TERMINAL, timeout_s, f"case {case_id} to end")

    def submit(self, spec: dict[str, Any], **body: Any) -> str:
        r = self.http.post("/cases", json={"spec": spec, **body})
        assert r.status_code == 202, r.text
        return str(r.json()["id"])


@contextlib.contextmanager
def make_stack(
    data_dir: Path,
    redis_url: str,
    workers: list[str] = (),  # type: ignore[assignment]
    api: str = "thread",
    database_url: str | None = None,
    render: bool = False,
    **overrides: Any,
) -> Iterator[Stack]:
    """Redis given, the API (in a thread, or `rubble serve` as a subprocess), workers by name."""
    from jobs.db import migrate
    from service.app import create_app

    queue = f"rubble-fault-{uuid.uuid4().hex[:8]}"
    settings = load_settings(
        data_dir=data_dir,
        database_url=database_url,
        redis_url=redis_url,
        queue=queue,
        **{**LIVENESS, **overrides},
    )
    migrate(settings.db_url)
    env = local.worker_env(settings)
    env["RUBBLE_RENDER"] = "1" if render else "0"
    logs = data_dir.parent / f"{data_dir.name}-logs"
    logs.mkdir(parents=True, exist_ok=True)
    with contextlib.ExitStack() as stack:
        if api == "process":
            server: Any = ApiProcess(env, local.free_port(), logs / "api.log")
            stack.callback(server.kill)
            server.start()
            celery = stack.enter_context(_celery(settings))
        else:
            app = create_app(settings)
            server = stack.enter_context(ApiServer(app))
            celery = app.state.celery
        http = stack.enter_context(httpx.Client(base_url=server.url + "/api/v1", timeout=30))
        s = Stack(settings, env, http, celery, logs, server)
        stack.callback(lambda: [w.stop() for w in s.workers])
        for name in workers:
            s.start_worker(name)
        yield s


@contextlib.contextmanager
def _celery(settings: Settings) -> Iterator[Any]:
    from jobs.celery_app import make_celery

    app = make_celery(settings)
    try:
        yield app
    finally:
        app.close()


@pytest.fixture(scope="session")
def redis_url() -> Iterator[str]:
    with local.redis_server() as url:
        yield url


@pytest.fixture
def own_redis() -> Iterator[RedisProcess]:
    r = RedisProcess()
    r.start()
    try:
        yield r
    finally:
        r.close()


@pytest.fixture(scope="session")
def stack_maker() -> Any:
    """make_stack(data_dir, redis_url, workers, api=..., database_url=..., render=..., **settings)."""
    return make_stack
