"""The statuses of a case, in one place: the database, the store, the API and the viewer use these.

A case is ``queued`` (a row and a message), ``running`` (claimed by one worker under an attempt
token), and ends ``succeeded``, ``failed`` or ``cancelled``. A lost worker's case goes back to
``queued`` (resumed from its checkpoint) or ends (docs/service.md, "Lifecycle").
"""

from __future__ import annotations

from enum import StrEnum


class Status(StrEnum):
    QUEUED = "queued"
    RUNNING = "running"
    SUCCEEDED = "succeeded"
    FAILED = "failed"
    CANCELLED = "cancelled"


ACTIVE: tuple[Status, ...] = (Status.QUEUED, Status.RUNNING)
TERMINAL: tuple[Status, ...] = (Status.SUCCEEDED, Status.FAILED, Status.CANCELLED)
STATUSES: tuple[Status, ...] = tuple(Status)
