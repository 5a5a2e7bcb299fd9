"""bench.lib.stack: a benchmark sent SIGTERM mid-run takes its workers and their solvers down with it."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import psutil
import pytest

from jobs.local import wait_for
from jobs.procs import processes_in

pytestmark = pytest.mark.timeout(180)

REPO = Path(__file__).resolve().parents[2]

BENCH = """
import sys, time
from pathlib import Path
sys.path.insert(0, sys.argv[1])
from bench.lib.stack import stack
from engine.examples import tiny_case
from jobs import local
from jobs.procs import processes_in

data = Path(sys.argv[2])
with local.redis_server() as url, stack(data, url) as http:
    cid = http.post("/cases", json={"spec": tiny_case(60.0)}).json()["id"]
    while not processes_in(data / "cases" / cid):
        time.sleep(0.2)
    print(cid, flush=True)
    time.sleep(600)
"""


def test_a_benchmark_sent_sigterm_leaves_no_worker_or_solver_running(tmp_path: Path) -> None:
    data = tmp_path / "data"
    bench = subprocess.Popen(
        [sys.executable, "-c", BENCH, str(REPO), str(data)], stdout=subprocess.PIPE, text=True
    )
    try:
        assert bench.stdout is not None
        cid = bench.stdout.readline().strip()
        assert cid, "the benchmark ended before its case ran"
        folder = data / "cases" / cid
        started = psutil.Process(bench.pid).children(recursive=True)
        assert processes_in(folder) and len(started) >= 3  # redis, the worker and its pool, the solver
        bench.send_signal(signal.SIGTERM)
        assert bench.wait(60) == 128 + signal.SIGTERM
        wait_for(lambda: not processes_in(folder), 10, "no solver left in the case folder")
        _, alive = psutil.wait_procs(started, timeout=10)
        assert not alive, [p.cmdline()[:3] for p in alive]
    finally:
        if bench.poll() is None:
            bench.kill()
