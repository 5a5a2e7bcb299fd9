"""The jobs layer: what the API (``service/``) and the workers (``worker/``) share.

Settings (:mod:`jobs.settings`), the job database and its models (:mod:`jobs.db`), the statuses
(:mod:`jobs.status`), the case lifecycle with its named, token-guarded transitions (:mod:`jobs.store`),
the Celery configuration and the messages it sends (:mod:`jobs.celery_app`), the broker's internals
(:mod:`jobs.broker`), recovery of lost workers and lost messages (:mod:`jobs.recovery`), process control
(:mod:`jobs.procs`) and local services for ``make run`` and the tests (:mod:`jobs.local`).

It imports ``engine`` where it must and never ``service`` or ``worker`` (docs/architecture.md).
"""
