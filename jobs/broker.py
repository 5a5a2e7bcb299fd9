"""What the broker holds: the run queue's waiting messages and those delivered but not acknowledged.

This reads the internals of kombu's Redis transport (its lists, the ``unacked`` hash and the
``unacked_index`` sorted set), the only module that does: another broker needs another reader here.
"""

from __future__ import annotations

import contextlib
import json
from typing import Any

from jobs.settings import Settings

PRIORITY_SEP = "\x06\x16"  # kombu's Redis transport: queue + sep + priority for priorities above 0


def task_ids(settings: Settings) -> tuple[set[str], dict[str, float]]:
    """The run queue's waiting task ids, and every delivered-but-unacknowledged id with its delivery time
    (Unix s). With ``task_acks_late`` a running task stays unacknowledged until it ends. Raises on a
    broker that does not answer."""
    import redis

    r: Any = redis.Redis.from_url(settings.redis_url, socket_timeout=10, socket_connect_timeout=3)
    try:
        waiting: set[str] = set()
        for name in [settings.queue] + [f"{settings.queue}{PRIORITY_SEP}{p}" for p in range(1, 10)]:
            n = int(r.llen(name))
            for start in range(0, n, 1000):
                for raw in r.lrange(name, start, start + 999):
                    with contextlib.suppress(ValueError, KeyError, TypeError):
                        waiting.add(json.loads(raw)["headers"]["id"])
        when = {k.decode(): float(v) for k, v in r.zrange("unacked_index", 0, -1, withscores=True)}
        delivered: dict[str, float] = {}
        for tag, raw in r.hgetall("unacked").items():
            with contextlib.suppress(ValueError, KeyError, TypeError, IndexError):
                delivered[json.loads(raw)[0]["headers"]["id"]] = when.get(tag.decode(), 0.0)
        return waiting, delivered
    finally:
        r.close()


def ping(settings: Settings, timeout_s: float = 2.0) -> None:
    """Raise unless the broker answers within ``timeout_s``."""
    import redis

    r: Any = redis.Redis.from_url(
        settings.redis_url, socket_timeout=timeout_s, socket_connect_timeout=timeout_s
    )
    try:
        r.ping()
    finally:
        r.close()
