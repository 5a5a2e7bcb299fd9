"""The last line of defence: an exception no handler expected is answered as a problem, not a crash.

Starlette's own answer to an unhandled exception is a plain-text 500 and a closed connection (the
client's next request on it is reset). Every expected error has its own handler (service.app); this
ASGI middleware catches the rest, logs the traceback once, and answers ``500`` problem+json naming the
request's path, so a client always learns what failed and its keep-alive connection stays usable.
"""

from __future__ import annotations

import json
import logging
from typing import Any

log = logging.getLogger("rubble.service")

PROBLEM_TYPE = "application/problem+json"


class CatchAll:
    """ASGI middleware: an exception raised below it before the response started becomes a 500 problem."""

    def __init__(self, app: Any) -> None:
        self.app = app

    async def __call__(self, scope: Any, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        started = False

        async def sending(message: Any) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, receive, sending)
        except Exception:
            log.exception("%s %s: unexpected error", scope.get("method"), scope.get("path"))
            if started:  # part of the answer is out: nothing left to do but drop the connection
                raise
            detail = "the service failed unexpectedly on this request; the error is in its log"
            body = json.dumps(
                {
                    "type": "about:blank",
                    "title": "Internal error",
                    "status": 500,
                    "detail": detail,
                    "instance": scope.get("path"),
                }
            ).encode()
            await send(
                {
                    "type": "http.response.start",
                    "status": 500,
                    "headers": [
                        (b"content-type", PROBLEM_TYPE.encode()),
                        (b"content-length", str(len(body)).encode()),
                    ],
                }
            )
            await send({"type": "http.response.body", "body": body})
