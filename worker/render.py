"""The render task: previews, time-lapse, contact sheet and VTK files of a case that succeeded.

``rubble.render_case`` goes on the run task's queue once a case has succeeded (``enqueue_render``, called
by worker.tasks.run after it has recorded the success). It runs engine.render.render_case in the case's
folder, which never raises: what it wrote and what failed go to the log and to ``render.json`` in the
case folder. The case's status is never touched, so a failed render never fails a case. The task is a
Celery shared task: it is registered on the worker's app as soon as this module is imported (worker.tasks
imports it).
"""

from __future__ import annotations

import json
import logging
from typing import Any

from celery import shared_task  # type: ignore[import-untyped]

from jobs.celery_app import RENDER_TASK_NAME, send_render
from jobs.settings import Settings

log = logging.getLogger("rubble.worker")

RENDER_SOFT_LIMIT_S = 1800
RENDER_LIMIT_S = 1900


# acks_late as the run task: a worker holds one unacknowledged message at a time (prefetch 1), so while
# it renders, the next case's message stays in the queue; acknowledged at the start, a render let the
# busy worker take that message early, and a render longer than stale_after_s made it look lost to
# jobs.recovery (sent again, with a false note). A render is idempotent if it is ever redelivered.
@shared_task(
    name=RENDER_TASK_NAME,
    ignore_result=True,
    acks_late=True,
    soft_time_limit=RENDER_SOFT_LIMIT_S,
    time_limit=RENDER_LIMIT_S,
)
def render_case_task(case_id: str) -> dict[str, Any]:
    """Render case ``case_id``'s folder (the full report goes to render.json); returns a summary."""
    from jobs.settings import load_settings

    report = render_folder_of(load_settings(), case_id)
    return {"written": len(report["written"]), "failed": report["failed"], "wall_s": report["wall_s"]}


def render_folder_of(settings: Settings, case_id: str) -> dict[str, Any]:
    from engine.render import render_case

    folder = settings.cases_dir / case_id
    report = render_case(folder)
    try:
        (folder / "render.json").write_text(json.dumps(report, indent=1) + "\n")
    except OSError as exc:
        log.warning("case %s: render.json not written: %s", case_id, exc)
    log.info(
        "case %s: rendered %d files (%d failed) in %.1f s",
        case_id,
        len(report["written"]),
        len(report["failed"]),
        report["wall_s"],
    )
    return report


def enqueue_render(settings: Settings, case_id: str) -> str | None:
    """Send ``rubble.render_case`` for ``case_id`` on the run queue: its task id, or None (logged).

    ``RUBBLE_RENDER=0`` in the worker's environment sends nothing (the fault and load tests use it, so
    that a 15 s render does not sit in front of the next case on a 2-core machine)."""
    import os

    if os.environ.get("RUBBLE_RENDER", "1").strip().lower() in ("0", "off", "no", "false"):
        log.info("case %s: no render (RUBBLE_RENDER=%s)", case_id, os.environ["RUBBLE_RENDER"])
        return None
    try:
        task_id = send_render(settings, case_id)
        log.info("case %s: render task %s queued", case_id, task_id)
        return task_id
    except Exception:
        log.exception("case %s: the render task was not queued (the case stands)", case_id)
        return None
