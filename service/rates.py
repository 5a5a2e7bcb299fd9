"""The estimate's throughput, learned from the deployment's own finished cases.

A single default rate cannot be right on every machine: whole-case stepping rates differ 2-3x per core
between the machine kinds this project has measured (docs/benchmarks/performance.md, "Cost against
size"). So the estimate uses the median rate of the deployment's recent succeeded cases, bonded and
unbonded apart, each counted only when it was long enough for its start-up not to matter
(``MIN_PARTICLE_STEPS``); until ``MIN_CASES`` such cases have run, and whenever ``RUBBLE_BONDED_RATE``
or ``RUBBLE_UNBONDED_RATE`` is set, the setting is used. A case's rate is its particle-steps over its
wall time less engine.cost's start-up allowance, per rank.
"""

from __future__ import annotations

import statistics
import threading
import time
from typing import Any

from engine.cost import START_OVERHEAD_S
from jobs.db import Database
from jobs.settings import Settings
from jobs.store import CaseStore

MIN_PARTICLE_STEPS = 1e9
"""A finished case counts when it took at least this many particle-steps (minutes of stepping)."""
MIN_CASES = 3
"""Cases of a kind needed before their median replaces the setting."""
LAST_CASES = 20
"""The newest cases of a kind that make the median."""
REFRESH_S = 60.0
"""How long a learned rate is kept before the job database is read again."""

_cache: dict[str, tuple[float, tuple[float | None, float | None]]] = {}
_lock = threading.Lock()


def case_rate(spec: dict[str, Any], summary: dict[str, Any]) -> tuple[bool, float] | None:
    """(bonded, particle-steps per second per rank) of one finished case, or None where it is too
    short to tell or its summary lacks what is needed."""
    try:
        particles, steps = float(summary["particles"]), float(summary["steps"])
        ranks, wall = max(1, int(summary["ranks"])), float(summary["wall_s"])
    except (KeyError, TypeError, ValueError):
        return None
    if particles * steps < MIN_PARTICLE_STEPS or wall <= START_OVERHEAD_S:
        return None
    bonded = bool((spec.get("bonds") or {}).get("enabled", True))
    return bonded, particles * steps / ((wall - START_OVERHEAD_S) * ranks)


def learned(db: Database) -> tuple[float | None, float | None]:
    """The median rates (bonded, unbonded) of the newest long cases, None for a kind with too few."""
    rates: dict[bool, list[float]] = {True: [], False: []}
    for spec, summary in CaseStore(db).finished_runs():
        got = case_rate(spec, summary)
        if got is not None and len(rates[got[0]]) < LAST_CASES:
            rates[got[0]].append(got[1])

    def median(r: list[float]) -> float | None:
        return statistics.median(r) if len(r) >= MIN_CASES else None

    return median(rates[True]), median(rates[False])


def effective(settings: Settings, db: Database) -> Settings:
    """``settings`` with the learned rates in place of the defaults (a rate set explicitly wins)."""
    now = time.monotonic()
    with _lock:
        hit = _cache.get(db.url)
        if hit is None or now - hit[0] > REFRESH_S:
            hit = (now, learned(db))
            _cache[db.url] = hit
    bonded, unbonded = hit[1]
    update: dict[str, float] = {}
    if bonded is not None and "bonded_rate" not in settings.model_fields_set:
        update["bonded_rate"] = bonded
    if unbonded is not None and "unbonded_rate" not in settings.model_fields_set:
        update["unbonded_rate"] = unbonded
    return settings.model_copy(update=update) if update else settings


def forget(db: Database) -> None:
    """Drop the cached rates of ``db`` (the next estimate reads the job database again)."""
    with _lock:
        _cache.pop(db.url, None)
