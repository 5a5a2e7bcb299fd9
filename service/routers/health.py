"""``/health``: the database, the broker and the workers that consume this service's queue.

It stays open when reads need a token (service/app.py includes it without the reader dependency)."""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import JSONResponse
from sqlalchemy import text

from engine import __version__
from jobs import broker
from service import schemas
from service.deps import CeleryDep, DatabaseDep, SettingsDep
from service.views import PREFIX

router = APIRouter(prefix=PREFIX, tags=["health"])


@router.get(
    "/health",
    operation_id="getHealth",
    response_model=schemas.Health,
    responses={503: {"description": "The database or the broker is down", "model": schemas.Health}},
    summary="Database, broker and the workers seen",
)
def health(db: DatabaseDep, settings: SettingsDep, celery: CeleryDep) -> JSONResponse:
    try:
        with db.session() as s:
            s.execute(text("SELECT 1"))
        db_state = "ok"
    except Exception as exc:
        db_state = f"error: {str(exc).splitlines()[0]}"
    workers: list[str] = []
    try:
        broker.ping(settings)
        broker_state = "ok"
        # the workers that consume this service's queue (a ping would also count other queues')
        replies = celery.control.inspect(timeout=1.0).active_queues() or {}
        workers = sorted(n for n, qs in replies.items() if any(q.get("name") == settings.queue for q in qs))
    except Exception as exc:
        broker_state = f"error: {str(exc).splitlines()[0]}"
    ok = db_state == "ok" and broker_state == "ok"
    body = schemas.Health(
        status="ok" if ok and workers else "degraded",
        database=db_state,
        broker=broker_state,
        workers=workers,
        version=__version__,
    )
    return JSONResponse(body.model_dump(), status_code=200 if ok else 503)
