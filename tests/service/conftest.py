"""Fixtures for the API tests: a real Redis (own port), SQLite and PostgreSQL, the app in-process."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from jobs import local
from jobs.settings import Settings, load_settings


@pytest.fixture(scope="session")
def redis_url() -> Iterator[str]:
    with local.redis_server() as url:
        yield url


@pytest.fixture(params=["sqlite", "postgresql"])
def settings(request: pytest.FixtureRequest, tmp_path: Path, redis_url: str) -> Iterator[Settings]:
    db_url = None
    if request.param == "postgresql":
        reason = local.postgres_reason()
        if reason:
            pytest.skip(reason)
        with local.postgres_database() as url:
            yield load_settings(data_dir=tmp_path / "data", database_url=url, redis_url=redis_url)
        return
    yield load_settings(data_dir=tmp_path / "data", database_url=db_url, redis_url=redis_url)


@pytest.fixture
def app(settings: Settings) -> Any:
    from service.app import create_app

    return create_app(settings, reaper=False)


@pytest.fixture
def client(app: Any) -> Iterator[TestClient]:
    with TestClient(app) as c:
        yield c
