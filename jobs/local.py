"""Local services, as real processes: a Redis server on a loopback port, a Celery worker process, a
scratch PostgreSQL database. ``rubble serve --redis --worker`` (``make run``) and the tests use them;
nothing here is mocked. (The API on uvicorn in a thread is service.local.ApiServer.)
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def port_open(port: int, host: str = "127.0.0.1") -> bool:
    with socket.socket() as s:
        s.settimeout(0.5)
        return s.connect_ex((host, port)) == 0


def wait_for(predicate: Any, timeout_s: float, what: str, every_s: float = 0.1) -> Any:
    end = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > end:
            raise TimeoutError(f"timed out after {timeout_s:g} s waiting for {what}")
        time.sleep(every_s)


@contextlib.contextmanager
def redis_server(port: int | None = None) -> Iterator[str]:
    """A private redis-server (no persistence) on 127.0.0.1; yields its URL."""
    exe = shutil.which("redis-server")
    if exe is None:
        raise RuntimeError("redis-server not found: install the redis-server package (make setup)")
    port = port or free_port()
    with tempfile.TemporaryDirectory(prefix="rubble-redis-") as tmp:
        proc = subprocess.Popen(
            [
                exe,
                "--port",
                str(port),
                "--bind",
                "127.0.0.1",
                "--save",
                "",
                "--appendonly",
                "no",
                "--dir",
                tmp,
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        try:
            wait_for(lambda: port_open(port) or proc.poll() is not None, 10, "redis-server")
            if proc.poll() is not None:
                raise RuntimeError(f"redis-server exited with code {proc.returncode} on port {port}")
            yield f"redis://127.0.0.1:{port}/0"
        finally:
            proc.terminate()
            try:
                proc.wait(5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def worker_env(settings: Any) -> dict[str, str]:
    """The environment that gives a worker process the same settings as ``settings``."""
    names = (
        "data_dir",
        "redis_url",
        "queue",
        "heartbeat_s",
        "stale_after_s",
        "reap_interval_s",
        "max_attempts",
        "executor",
        "slurm_partition",
        "slurm_account",
        "slurm_sbatch_args",
        "slurm_poll_s",
    )
    env = {f"RUBBLE_{n.upper()}": str(getattr(settings, n)) for n in names}
    env["RUBBLE_DATABASE_URL"] = settings.db_url
    return env


class WorkerProcess:
    """``celery -A worker.app worker`` (prefork, concurrency 1) as a subprocess in a session of its own."""

    def __init__(self, env: dict[str, str], name: str, log_path: Path, concurrency: int = 1) -> None:
        self.name = f"{name}@{socket.gethostname()}"
        self.log_path = log_path
        cmd = [sys.executable, "-m", "celery", "-A", "worker.app", "worker", "--pool", "prefork"]
        cmd += ["--concurrency", str(concurrency), "-n", self.name, "--loglevel", "INFO", "--without-gossip"]
        cmd += ["--without-mingle", "-Q", env.get("RUBBLE_QUEUE", "rubble")]
        self._log = log_path.open("ab")
        self.proc = subprocess.Popen(
            cmd,
            cwd=REPO,
            env={**os.environ, **env},
            stdout=self._log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )

    def wait_ready(self, celery: Any, timeout_s: float = 60) -> None:
        def ready() -> bool:
            if self.proc.poll() is not None:
                raise RuntimeError(f"worker {self.name} exited ({self.proc.returncode}); see {self.log_path}")
            return bool(celery.control.ping(destination=[self.name], timeout=0.5))

        wait_for(ready, timeout_s, f"worker {self.name}", every_s=0.2)

    def kill(self, sig: int = signal.SIGKILL) -> None:
        """Signal the worker's whole process group (main process and pool children, not the solver)."""
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.proc.pid, sig)

    def stop(self, timeout_s: float = 20) -> None:
        if self.proc.poll() is None:
            self.kill(signal.SIGTERM)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.kill(signal.SIGKILL)
                self.proc.wait()
        self._log.close()


PG_ADMIN_URL = os.environ.get("RUBBLE_TEST_PG_URL", "postgresql://postgres@127.0.0.1:5432/test")


def postgres_reason(admin_url: str = PG_ADMIN_URL) -> str | None:
    """None when PostgreSQL answers at ``admin_url``, else why not (for pytest.skip)."""
    try:
        import psycopg

        with psycopg.connect(admin_url, connect_timeout=3):
            return None
    except Exception as exc:
        return f"PostgreSQL not reachable at {admin_url} (set RUBBLE_TEST_PG_URL): {str(exc).strip()[:200]}"


@contextlib.contextmanager
def postgres_database(admin_url: str = PG_ADMIN_URL) -> Iterator[str]:
    """A fresh, empty database on the server of ``admin_url``, dropped afterwards; yields its URL."""
    import uuid
    from urllib.parse import urlsplit, urlunsplit

    import psycopg

    name = f"rubble_test_{uuid.uuid4().hex[:10]}"
    with psycopg.connect(admin_url, autocommit=True, connect_timeout=5) as conn:
        conn.execute(f'CREATE DATABASE "{name}"')
    parts = urlsplit(admin_url)
    try:
        yield urlunsplit(parts._replace(path=f"/{name}"))
    finally:
        with psycopg.connect(admin_url, autocommit=True, connect_timeout=5) as conn:
            conn.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')
