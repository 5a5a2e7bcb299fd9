"""cli.client and the CLI verbs (submit, status, wait, fetch, sweep, serve, worker) on real services."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path
from typing import Any

import h5py
import psutil
import pytest

from cli.client import ApiError, RubbleClient
from cli.main import main
from engine.examples import tiny_case as tiny
from jobs import local
from jobs.local import wait_for

pytestmark = pytest.mark.timeout(240)


def test_client_submits_waits_and_downloads(stack: Any, tmp_path: Path) -> None:
    with RubbleClient(stack.api.url) as c:
        assert c.health()["status"] == "ok"
        est = c.validate(spec=tiny(0.4))["estimate"]
        assert est["particles"] == 149
        case = c.submit(spec=tiny(0.4), name="via-client")
        seen: list[float] = []
        final = c.wait(case["id"], on_update=lambda x: seen.append(x["progress"]["fraction"]), timeout_s=120)
        assert final["status"] == "succeeded" and seen and seen[-1] == 1.0
        assert len(c.metrics(case["id"])["series"]["time"]) >= 39
        assert c.metrics_csv(case["id"]).startswith("time (s),")
        path = c.download(case["id"], "results.h5", tmp_path / "r.h5")
        with h5py.File(path, "r") as f:
            assert "metrics" in f
        assert case["id"] in [x["id"] for x in c.cases(status=["succeeded"])["items"]]
        with pytest.raises(ApiError, match=r"HTTP 422: Invalid case: sheet.length_m"):
            c.submit(spec={**tiny(), "sheet": {"length_m": -1}})
        with pytest.raises(ApiError, match="HTTP 404"):
            c.case("nope")


def test_cli_verbs(stack: Any, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    url = ["--url", stack.api.url]
    spec = tmp_path / "case.json"
    spec.write_text(json.dumps(tiny(0.3)))
    assert main(["submit", str(spec), "--set", "name=cli-case", "--wait", *url]) == 0
    out = capsys.readouterr().out
    cid = out.split()[0]
    assert out.strip().endswith("succeeded")
    assert main(["status", cid, *url]) == 0
    assert "succeeded" in capsys.readouterr().out
    assert main(["wait", cid, *url]) == 0
    # --all: the folder's files, the ParaView files zipped, and the previews, once the worker rendered them
    wait_for(lambda: (stack.settings.cases_dir / cid / "render.json").is_file(), 180, "the case's render")
    assert main(["fetch", cid, "--all", "--out", str(tmp_path / "all"), *url]) == 0
    got = tmp_path / "all" / cid
    assert (got / "results.h5").is_file() and (got / "in.case").is_file()
    assert zipfile.ZipFile(got / "vtk.zip").namelist()  # ParaView's files
    assert {p.suffix for p in (got / "previews").iterdir()} >= {".png", ".gif"}
    capsys.readouterr()
    assert main(["fetch", cid, "in.case", "--csv", "--out", str(tmp_path), *url]) == 0
    assert (tmp_path / cid / "metrics.csv").read_text().startswith("time (s),")
    assert (tmp_path / cid / "in.case").is_file()
    assert main(["submit", str(spec), *url]) == 0
    assert "existing identical case" in capsys.readouterr().out
    assert main(["submit", "T61", "--set", "sheet.length_m=-5", *url]) == 2  # bad input: exit 2
    assert "sheet.length_m" in capsys.readouterr().err
    assert main(["sweep", str(spec), "--grid", "bonds.sigma_max_pa=6e4,7e4", "--wait", *url]) == 0
    out = capsys.readouterr().out
    assert "2 cases" in out
    # the finished sweep as a table: a header with units, one row per point with its final metrics
    head, *rows = out.strip().splitlines()[-3:]
    assert "bonds.sigma_max_pa" in head and "z_max (m)" in head and "peak F_x (N)" in head
    assert [r.split()[1] for r in rows] == ["60000.0", "70000.0"] and all("succeeded" in r for r in rows)
    assert all(r.split()[-1] != "-" for r in rows)  # every final metric filled in
    assert main(["status", *url]) == 0
    assert main(["status", "x", "--url", f"http://127.0.0.1:{local.free_port()}"]) == 1
    assert "cannot reach the API" in capsys.readouterr().err


def test_serve_with_a_worker_and_bad_settings(tmp_path: Path, redis_url: str) -> None:
    env = {**os.environ, "RUBBLE_DATA_DIR": str(tmp_path / "data"), "RUBBLE_REDIS_URL": redis_url}
    env["RUBBLE_QUEUE"] = "rubble-test-serve"
    bad = subprocess.run(
        [sys.executable, "-m", "cli", "serve"],
        env={**env, "RUBBLE_DATABASE_URL": "mysql://nope"},
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert bad.returncode == 2 and "invalid settings" in bad.stderr and "mysql://nope" in bad.stderr
    bad = subprocess.run(
        [sys.executable, "-m", "cli", "worker"],
        env={**env, "RUBBLE_MAX_ATTEMPTS": "0"},
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert bad.returncode == 2 and "RUBBLE_MAX_ATTEMPTS" in bad.stderr

    port = local.free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "cli", "serve", "--port", str(port), "--worker"],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        cwd=local.REPO,
    )
    try:
        with RubbleClient(f"http://127.0.0.1:{port}") as c:
            wait_for(lambda: local.port_open(port), 60, "rubble serve")
            wait_for(lambda: c.health()["workers"], 60, "its worker")
            case = c.submit(spec=tiny(0.2))
            assert c.wait(case["id"], timeout_s=90)["status"] == "succeeded"
    finally:
        # SIGTERM, as a service manager would stop it: the worker it started must stop with it
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=60)
    assert f"rubble API on http://127.0.0.1:{port}/api/v1" in out
    assert f"rubble viewer on http://127.0.0.1:{port}/ui/" in out
    assert "using the Redis already at redis://127.0.0.1:" in out  # the test's own, not one of serve's
    assert proc.returncode == 0, out

    def worker_left() -> list[psutil.Process]:
        return [
            p
            for p in psutil.process_iter(["cmdline"])
            if "rubble-test-serve" in " ".join(p.info["cmdline"] or [])
        ]

    deadline = time.monotonic() + 30
    while worker_left() and time.monotonic() < deadline:
        time.sleep(0.5)
    assert worker_left() == []
