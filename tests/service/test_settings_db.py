"""Settings are validated with clear messages; the Alembic migration builds the schema on both databases."""

from __future__ import annotations

from pathlib import Path

import pytest
from sqlalchemy import inspect

from jobs import local
from jobs.db import Database, alembic_config, migrate
from jobs.settings import SettingsError, load_settings


def test_defaults_put_sqlite_under_the_data_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("RUBBLE_DATA_DIR", str(tmp_path / "d"))
    monkeypatch.delenv("DATABASE_URL", raising=False)
    monkeypatch.delenv("RUBBLE_DATABASE_URL", raising=False)
    s = load_settings()
    assert s.db_url == f"sqlite:///{(tmp_path / 'd' / 'rubble.db').resolve()}"
    assert (tmp_path / "d").is_dir()
    monkeypatch.setenv("DATABASE_URL", "postgresql://u@h/db")
    monkeypatch.setenv("REDIS_URL", "redis://r:6379/1")
    s = load_settings()
    assert s.db_url == "postgresql+psycopg://u@h/db" and s.redis_url == "redis://r:6379/1"


def test_the_slurm_executor_needs_slurms_commands(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PATH", str(tmp_path))  # no sbatch, scontrol or scancel here
    with pytest.raises(SettingsError) as err:
        load_settings(data_dir=tmp_path / "d", executor="slurm")
    assert "RUBBLE_EXECUTOR=slurm but sbatch, scontrol, scancel not found on PATH" in str(err.value)
    with pytest.raises(SettingsError) as err:
        load_settings(data_dir=tmp_path / "d", executor="pbs")
    assert str(err.value).startswith("RUBBLE_EXECUTOR: Input should be 'local' or 'slurm'")


def test_bad_settings_say_what_is_wrong(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv("RUBBLE_HEARTBEAT_S", "soon")
    with pytest.raises(SettingsError, match="RUBBLE_HEARTBEAT_S: Input should be a valid number"):
        load_settings()
    monkeypatch.delenv("RUBBLE_HEARTBEAT_S")
    with pytest.raises(SettingsError) as exc:
        load_settings(
            data_dir=blocker / "sub",
            database_url="mysql://x",
            redis_url="http://r",
            stale_after_s=1,
            heartbeat_s=1,
        )
    lines = str(exc.value).splitlines()
    assert len(lines) == 4
    assert "cannot create it" in lines[0] and "mysql://x" in lines[1] and "http://r" in lines[2]
    assert "stale_after_s" in lines[3]


@pytest.mark.parametrize("kind", ["sqlite", "postgresql"])
def test_migration_up_and_down(kind: str, tmp_path: Path) -> None:
    from alembic import command

    if kind == "postgresql":
        reason = local.postgres_reason()
        if reason:
            pytest.skip(reason)
        ctx = local.postgres_database()
        url = load_settings(data_dir=tmp_path, database_url=ctx.__enter__()).db_url
    else:
        url = f"sqlite:///{tmp_path / 'x.db'}"
    try:
        migrate(url)
        migrate(url)  # idempotent
        db = Database(url)
        tables = set(inspect(db.engine).get_table_names())
        assert {"cases", "sweeps", "sweep_points", "alembic_version"} <= tables
        db.dispose()
        command.downgrade(alembic_config(url), "base")
        db = Database(url)
        assert set(inspect(db.engine).get_table_names()) == {"alembic_version"}
        db.dispose()
    finally:
        if kind == "postgresql":
            ctx.__exit__(None, None, None)
