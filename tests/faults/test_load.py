"""The short load run (bench/bench_load.py): 200 concurrent submissions with duplicates over loopback to a
`rubble serve` subprocess, with 10,000 stored cases; the latency bounds of docs/reliability.md."""

from __future__ import annotations

from pathlib import Path

import pytest

from bench import bench_load

pytestmark = pytest.mark.timeout(180)

# p99 bounds stated in docs/reliability.md (ms), with 10,000 stored cases, 4 concurrent readers
P99_MS = {"listCases": 1000.0, "getCase": 250.0}


def test_200_concurrent_submissions_and_latency_with_10000_cases(tmp_path: Path) -> None:
    res = bench_load.run(
        submissions=200, distinct=50, concurrency=50, stored=10_000, reads=200, workdir=tmp_path
    )
    assert res.problems == []
    assert res.answered == 200 and res.codes == {"202": 50, "200": 150}
    assert res.cases_in_db == 10_050 and res.messages_in_queue == 50
    for name, lat in res.latency_ms.items():
        bound = P99_MS[name.split(" ")[0]]
        assert lat["n"] == 200 and lat["errors"] == 0
        assert lat["p99"] < bound, f"{name}: p99 {lat['p99']} ms over the documented {bound} ms"
