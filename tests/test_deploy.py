"""docker-compose.yml, as docker-compose reads it: a worker service that scales, and the Slurm profile
(docs/deploy.md). No Docker engine runs here, so `docker-compose config` is the check."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path
from typing import Any

import pytest
import yaml

REPO = Path(__file__).resolve().parent.parent


def compose_config(*args: str, **env: str) -> dict[str, Any]:
    if shutil.which("docker-compose") is None:
        pytest.skip("docker-compose not installed (apt install docker-compose; make setup tries)")
    out = subprocess.run(
        ["docker-compose", *args, "config"],
        cwd=REPO,
        env={**os.environ, "RUBBLE_API_TOKENS": "a-token-of-sixteen-chars", **env},
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    config: dict[str, Any] = yaml.safe_load(out.stdout)
    return config


def test_worker_scales_and_shares_the_data_with_the_api() -> None:
    services = compose_config()["services"]
    assert {"redis", "db", "api", "worker"} <= set(services)
    assert services["worker-slurm"]["profiles"] == ["slurm"]  # started only with --profile slurm
    worker = services["worker"]
    # --scale worker=N needs no fixed name and no host port
    assert "container_name" not in worker and "ports" not in worker
    assert worker["environment"]["RUBBLE_DATA_DIR"] == services["api"]["environment"]["RUBBLE_DATA_DIR"]


def test_the_slurm_profile_submits_from_a_shared_folder() -> None:
    shared = "/shared/rubble"
    env = {"RUBBLE_DATA_SOURCE": shared, "RUBBLE_DATA_PATH": shared, "RUBBLE_SLURM_PARTITION": "ice"}
    services = compose_config("--profile", "slurm", **env)["services"]
    slurm = services["worker-slurm"]
    assert slurm["environment"]["RUBBLE_EXECUTOR"] == "slurm"
    assert slurm["environment"]["RUBBLE_SLURM_PARTITION"] == "ice"
    for name in ("api", "worker", "worker-slurm"):  # one path for the case folders, on every host
        assert services[name]["environment"]["RUBBLE_DATA_DIR"] == shared
    mounts = [str(v) for v in slurm["volumes"]]
    assert any(shared in v for v in mounts) and any("/etc/slurm" in v for v in mounts)
