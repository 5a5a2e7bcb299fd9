"""The short load run (bench/bench_load.py): 200 concurrent submissions with duplicates over loopback to a
`rubble serve` subprocess, with 10,000 stored cases; the latency bounds of docs/reliability.md."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from typing import Any

import pytest

pytestmark = pytest.mark.timeout(180)

BENCH = Path(__file__).resolve().parents[2] / "bench" / "bench_load.py"

# p99 bounds stated in docs/reliability.md (ms), with 10,000 stored cases, 4 concurrent readers
P99_MS = {"listCases": 1000.0, "getCase": 250.0}


def bench() -> Any:
    spec = importlib.util.spec_from_file_location("bench_load", BENCH)
    assert spec and spec.loader
    mod = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("bench_load", mod)  # dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


def test_200_concurrent_submissions_and_latency_with_10000_cases(tmp_path: Path) -> None:
    res = bench().run(
        submissions=200, distinct=50, concurrency=50, stored=10_000, reads=200, workdir=tmp_path
    )
    assert res.problems == []
    assert res.answered == 200 and res.codes == {"202": 50, "200": 150}
    assert res.cases_in_db == 10_050 and res.messages_in_queue == 50
    for name, lat in res.latency_ms.items():
        bound = P99_MS[name.split(" ")[0]]
        assert lat["n"] == 200 and lat["errors"] == 0
        assert lat["p99"] < bound, f"{name}: p99 {lat['p99']} ms over the documented {bound} ms"
