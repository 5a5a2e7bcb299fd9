"""Fixtures shared by all rubble tests."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest

# OpenMPI refuses to start as root, and to put more ranks than cores on a node, unless told.
MPI_ENV = {
    "OMPI_ALLOW_RUN_AS_ROOT": "1",
    "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1",
    "OMPI_MCA_rmaps_base_oversubscribe": "1",
    "OMPI_MCA_hwloc_base_binding_policy": "none",
}


@pytest.fixture(scope="session", autouse=True)
def mpi_env() -> Iterator[dict[str, str]]:
    """Let mpirun / LIGGGHTS run as root and oversubscribe cores in every test (and its subprocesses)."""
    with pytest.MonkeyPatch.context() as mp:
        for key, value in MPI_ENV.items():
            mp.setenv(key, os.environ.get(key, value))
        yield {key: os.environ[key] for key in MPI_ENV}


@pytest.fixture
def tmp_run_dir(tmp_path: Path) -> Path:
    """An empty directory for one simulation run (deck, dumps, logs)."""
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    return run_dir
