"""The Celery configuration, for long MPI runs, and the messages the API and the workers send.

- ``task_acks_late``: a case's message is acknowledged when its run ends, not when it starts.
- ``worker_prefetch_multiplier = 1`` and concurrency 1 by default: a worker holds one case at a time
  (the case's MPI ranks use the cores).
- ``visibility_timeout`` above the longest allowed run, so that Redis does not hand a running case to a
  second worker; a lost worker is found by its stale heartbeat in the database instead (jobs.recovery.reap).
- ``worker_max_tasks_per_child = 1``: every run in a fresh process.
- Soft and hard time limits per task from the case's budget (set by the API when it sends the task).
- ``task_reject_on_worker_lost`` off: a run whose process died is resumed by the reaper, from its
  checkpoint, under a new attempt token, never by a blind redelivery.
- ``worker_cancel_long_running_tasks_on_connection_loss`` off (said, as Celery 6 may turn it on): a
  broker that restarts must not end the runs in progress; they go on and record their outcome in the
  database. Messages the broker lost are sent again by the API (jobs.recovery.requeue_lost_messages).
"""

from __future__ import annotations

import uuid

from celery import Celery  # type: ignore[import-untyped]

from jobs.settings import Settings

TASK_NAME = "rubble.run_case"
RENDER_TASK_NAME = "rubble.render_case"
RETRY = {"max_retries": 2, "interval_start": 0.2, "interval_step": 0.5, "interval_max": 1}


class BrokerError(RuntimeError):
    """The broker could not take the message."""


def make_celery(settings: Settings) -> Celery:
    app = Celery("rubble", broker=settings.redis_url, set_as_current=False)
    app.conf.update(
        task_acks_late=True,
        task_reject_on_worker_lost=False,
        worker_prefetch_multiplier=1,
        worker_max_tasks_per_child=1,
        worker_concurrency=1,
        worker_cancel_long_running_tasks_on_connection_loss=False,
        broker_transport_options={"visibility_timeout": int(settings.max_run_wall_s + 3600)},
        broker_connection_retry_on_startup=True,
        task_ignore_result=True,
        task_store_errors_even_if_ignored=False,
        task_default_queue=settings.queue,
        # a backstop above every case's own limit; none under Slurm, whose --time is the limit and
        # which does not count the time a job waits in its queue (worker/app.py's RunRequest)
        task_time_limit=None if settings.executor == "slurm" else int(settings.max_run_wall_s + 300),
        task_soft_time_limit=None if settings.executor == "slurm" else int(settings.max_run_wall_s + 240),
        worker_hijack_root_logger=False,
        worker_send_task_events=False,
        accept_content=["json"],
        task_serializer="json",
    )
    return app


def send_run(celery: Celery, settings: Settings, case_id: str, token: int, time_limit_s: float) -> str:
    """Send the run task of a queued case; ``token`` is the attempt count the task must find
    (a duplicate or late message finds another and skips). Returns the task id; BrokerError if the
    broker does not take it."""
    task_id = uuid.uuid4().hex
    try:
        celery.send_task(
            TASK_NAME,
            args=[case_id, token],
            task_id=task_id,
            queue=settings.queue,
            soft_time_limit=time_limit_s + 60,
            time_limit=time_limit_s + 120,
            retry=True,
            retry_policy=RETRY,
        )
    except Exception as exc:  # kombu raises OperationalError and friends
        raise BrokerError(f"the broker did not take the case: {exc}") from exc
    return task_id


def send_render(settings: Settings, case_id: str) -> str:
    """Send the render task of a case that succeeded, on the run queue; returns its task id."""
    app = make_celery(settings)
    try:
        result = app.send_task(
            RENDER_TASK_NAME, args=[case_id], queue=settings.queue, retry=True, retry_policy=RETRY
        )
    finally:
        app.close()
    return str(result.id)


def held_by_workers(celery: Celery, task_ids: list[str], timeout_s: float) -> set[str]:
    """The ids among ``task_ids`` that a live worker holds (received: reserved or running), from the
    workers' own answers to ``query_task`` within ``timeout_s``. A message taken by a consumer that died
    is held by none; one a busy worker took is, however long its pool takes to start the task. Raises on
    a broker that does not answer."""
    if not task_ids:
        return set()
    replies = celery.control.inspect(timeout=timeout_s).query_task(*task_ids) or {}
    return {tid for held in replies.values() for tid in (held or {})}
