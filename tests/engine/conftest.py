"""Tiny real cases shared by the engine tests (each runs LIGGGHTS once per test session)."""

from pathlib import Path

import pytest

from engine import examples
from engine import spec as sp
from engine.run import RunSummary, run_case

TINY = examples.tiny_case(duration_s=3)


def tiny_spec(**changes: object) -> sp.CaseSpec:
    spec = sp.parse_spec(TINY)
    return (
        sp.apply_overrides(spec, [f"{k.replace('__', '.')}={v}" for k, v in changes.items()])
        if changes
        else spec
    )


@pytest.fixture(name="tiny_spec")
def tiny_spec_fixture() -> object:
    """The tiny case's spec builder: ``tiny_spec(bonds__enabled="false")`` sets bonds.enabled."""
    return tiny_spec


@pytest.fixture(scope="session")
def bonded_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[RunSummary, Path]:
    folder = tmp_path_factory.mktemp("bonded")
    return run_case(tiny_spec(), folder), folder


@pytest.fixture(scope="session")
def unbonded_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[RunSummary, Path]:
    folder = tmp_path_factory.mktemp("unbonded")
    return run_case(tiny_spec(bonds__enabled="false", name="tiny-unbonded"), folder), folder
