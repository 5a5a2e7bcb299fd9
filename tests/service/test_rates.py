"""The estimate learns its throughput from the deployment's finished cases (service/rates.py), on both
job databases and through the real validation route."""

from __future__ import annotations

import datetime as dt
import uuid
from typing import Any

import pytest
from fastapi.testclient import TestClient

from engine.examples import tiny_case
from jobs.db import Case, Database
from jobs.settings import Settings
from jobs.status import Status
from service import rates

API = "/api/v1"


def finished(db: Database, rate: float, bonded: bool = True, particle_steps: float = 4e9) -> None:
    """A succeeded case whose summary says it ran at ``rate`` particle-steps/s on 2 ranks."""
    particles, ranks = 40_000, 2
    steps = int(particle_steps / particles)
    wall = 5.0 + particles * steps / (rate * ranks)
    spec = tiny_case(1.0)
    spec["bonds"]["enabled"] = bonded
    with db.session() as s:
        s.add(
            Case(
                id=uuid.uuid4().hex[:16], name="done", spec=spec, spec_hash=uuid.uuid4().hex,
                status=Status.SUCCEEDED.value, finished_at=dt.datetime.now(dt.UTC), time_limit_s=600.0,
                summary={"particles": particles, "steps": steps, "ranks": ranks, "wall_s": wall},
            )
        )  # fmt: skip
        s.commit()


def validated_rate(client: TestClient) -> float:
    rep = client.post(f"{API}/cases:validate", json={"spec": tiny_case(1.0)}).json()
    rate: float = rep["estimate"]["rate_particle_steps_per_s_per_rank"]
    return rate


def test_the_estimate_takes_the_median_rate_of_long_finished_cases(client: TestClient, app: Any) -> None:
    db = app.state.db
    rates.forget(db)
    assert validated_rate(client) == 2.5e6  # nothing finished yet: the setting
    finished(db, 9e6)
    finished(db, 8e6)
    finished(db, 1e8, particle_steps=1e8)  # too short to count: start-up dominates it
    finished(db, 3e7, bonded=False)  # an unbonded case: the other rate
    rates.forget(db)
    assert validated_rate(client) == 2.5e6  # two long bonded cases are not enough
    finished(db, 1.0e7)
    rates.forget(db)
    assert validated_rate(client) == pytest.approx(9e6)  # the median of 8e6, 9e6 and 1e7


def test_a_rate_set_in_the_environment_wins(app: Any, settings: Settings) -> None:
    db = app.state.db
    for r in (4e6, 5e6, 6e6):
        finished(db, r)
    rates.forget(db)
    assert rates.effective(settings, db).bonded_rate == pytest.approx(5e6)
    explicit = settings.model_copy(update={"bonded_rate": 2.0e6})
    explicit.__pydantic_fields_set__.add("bonded_rate")  # as when RUBBLE_BONDED_RATE is given
    assert rates.effective(explicit, db).bonded_rate == 2.0e6
