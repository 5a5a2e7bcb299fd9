"""Fixtures shared by all rubble tests."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest

# What engine.native gives every mpirun (run as root, oversubscribe, no core binding), set for the
# tests' own subprocesses too.
from engine.native import MPI_ENV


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


@pytest.fixture(scope="session")
def slurm_cluster() -> Iterator[object]:
    """A real one-node Slurm cluster of the tests' own (jobs.local_slurm), with SLURM_CONF set for the
    tests and their subprocesses; skips with the reason where Slurm cannot run here."""
    from jobs import local_slurm

    reason = local_slurm.missing_reason()
    if reason:
        pytest.skip(reason)
    with local_slurm.slurm_cluster() as cluster, pytest.MonkeyPatch.context() as mp:
        for key, value in cluster.env.items():
            mp.setenv(key, value)
        yield cluster
