"""Smoke tests: the engine package imports, reports its version, and the shared fixtures work."""

import ast
import os
import re
from pathlib import Path

import engine


def test_version_is_a_version_string() -> None:
    assert isinstance(engine.__version__, str)
    assert engine.__version__
    assert re.fullmatch(r"\d+\.\d+\.\d+(?:[.+-]?[0-9A-Za-z.]+)?", engine.__version__)


def test_mpi_env_is_set(mpi_env: dict[str, str]) -> None:
    for key, value in mpi_env.items():
        assert os.environ[key] == value


def test_tmp_run_dir_is_empty_dir(tmp_run_dir: Path) -> None:
    assert tmp_run_dir.is_dir()
    assert not any(tmp_run_dir.iterdir())


def test_engine_imports_nothing_above_it() -> None:
    """The engine is the bottom layer: no module of it imports service, worker or cli (even lazily)."""
    above = {"service", "worker", "cli"}
    found = []
    for path in Path(engine.__file__).parent.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = (
                [a.name for a in node.names]
                if isinstance(node, ast.Import)
                else [node.module or ""]
                if isinstance(node, ast.ImportFrom) and node.level == 0
                else []
            )
            found += [f"{path.name}: {n}" for n in names if n.split(".")[0] in above]
    assert found == []
