"""Problem details (RFC 9457, ``application/problem+json``): the one way the API answers an error.

:class:`ProblemError` is what a route or dependency raises; :func:`install` registers the handlers that
turn it, FastAPI's request validation errors and Starlette's HTTP errors into problems, and the
:class:`CatchAll` middleware, the last line of defence: Starlette's own answer to an unhandled
exception is a plain-text 500 and a closed connection (the client's next request on it is reset), so
this ASGI middleware catches the rest, logs the traceback once, and answers ``500`` problem+json naming
the request's path, so a client always learns what failed and its keep-alive connection stays usable.
"""

from __future__ import annotations

import json
import logging
import re
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.routing import Match

from engine.spec import SpecError
from jobs.celery_app import BrokerError
from service import schemas

log = logging.getLogger("rubble.service")

PROBLEM_TYPE = "application/problem+json"


class ProblemError(Exception):
    """An error answered as a problem: status, title, detail and the fields at fault."""

    def __init__(
        self,
        status: int,
        title: str,
        detail: str | None = None,
        errors: list[schemas.FieldError] | None = None,
        field: str | None = None,
        headers: dict[str, str] | None = None,
    ) -> None:
        super().__init__(detail or title)
        if errors is None and field is not None:
            errors = [schemas.FieldError(field=field, message=detail or title)]
        self.status, self.title, self.detail, self.errors = status, title, detail, errors
        self.headers = headers


def not_found(what: str, field: str = "path.case_id") -> ProblemError:
    return ProblemError(404, "Not found", what, field=field)


def response(
    request: Request,
    status: int,
    title: str,
    detail: str | None = None,
    errors: list[schemas.FieldError] | None = None,
    headers: dict[str, str] | None = None,
) -> JSONResponse:
    body = schemas.Problem(
        title=title, status=status, detail=detail, instance=request.url.path, errors=errors
    )
    return JSONResponse(
        body.model_dump(exclude_none=True), status_code=status, media_type=PROBLEM_TYPE, headers=headers
    )


# --- how the OpenAPI document declares them ---------------------------------------------------------


def declared(description: str) -> dict[str, Any]:
    """An error response of an operation, for its ``responses``."""
    return {
        "description": description,
        "model": schemas.Problem,
        "content": {PROBLEM_TYPE: {"schema": {"$ref": "#/components/schemas/Problem"}}},
    }


NOT_FOUND: dict[int | str, dict[str, Any]] = {404: declared("No such case.")}
NO_RESULTS: dict[int | str, dict[str, Any]] = {409: declared("The case has not succeeded (yet).")}
INVALID: dict[int | str, dict[str, Any]] = {
    422: declared("The request or the spec is invalid; `errors` lists each field with its path.")
}
UNAVAILABLE: dict[int | str, dict[str, Any]] = {503: declared("The broker or the database is unreachable.")}
TOO_LARGE: dict[int | str, dict[str, Any]] = {
    413: declared("The request body exceeds RUBBLE_MAX_BODY_BYTES (refused before it is read).")
}
WRITE: dict[int | str, dict[str, Any]] = {
    401: declared("An API token is needed (the service has tokens) or the one given is not valid."),
}
NOT_OWNER: dict[int | str, dict[str, Any]] = {403: declared("The case belongs to another API token.")}


# --- field paths ------------------------------------------------------------------------------------

_TYPE_TAG = re.compile(r"[\[\]]|^(str|int|float|bool|dict|list|none)$")


def clean_field(path: str) -> str:
    """A field path without pydantic's union-branch tags: ``numerics.dt_s.float`` -> ``numerics.dt_s``."""
    parts, depth, cur = [], 0, ""
    for ch in path:
        depth += ch == "["
        depth -= ch == "]"
        if ch == "." and depth == 0:
            parts.append(cur)
            cur = ""
        else:
            cur += ch
    parts.append(cur)
    kept = [p for p in parts if not _TYPE_TAG.search(p) or re.fullmatch(r"\w+\[\d+\]", p)]
    return ".".join(kept) or "(root)"


def spec_problem(exc: SpecError) -> ProblemError:
    """A spec's errors (engine.spec.SpecError) as one 422 problem with a field per error."""
    errors: list[schemas.FieldError] = []
    for i in exc.issues:
        err = schemas.FieldError(field=clean_field(i.field or "(root)"), message=i.message)
        if i.severity == "error" and err not in errors:
            errors.append(err)
    return ProblemError(422, "Invalid case", "; ".join(f"{e.field}: {e.message}" for e in errors), errors)


@contextmanager
def submission_problems() -> Iterator[None]:
    """What a submission may raise, as problems: an invalid spec (422), a broker that is down (503)."""
    try:
        yield
    except SpecError as exc:
        raise spec_problem(exc) from None
    except BrokerError as exc:
        raise ProblemError(503, "Broker unavailable", str(exc).splitlines()[0]) from None


# --- the handlers -----------------------------------------------------------------------------------


def install(app: FastAPI) -> None:
    """Answer ProblemError, request validation errors and HTTP errors as problems; catch the rest."""
    app.add_middleware(CatchAll)

    @app.exception_handler(ProblemError)
    async def _problem_error(request: Request, exc: ProblemError) -> JSONResponse:
        return response(request, exc.status, exc.title, exc.detail, exc.errors, exc.headers)

    @app.exception_handler(RequestValidationError)
    async def _invalid(request: Request, exc: RequestValidationError) -> JSONResponse:
        errors: list[schemas.FieldError] = []
        for e in exc.errors():
            # union branches show up in the location as type tags ('dict[str,any]', 'list[...]'): drop them
            loc = [str(x) for x in e.get("loc", ()) if not _TYPE_TAG.search(str(x))]
            if loc and loc[0] in ("body", "query", "path", "header"):
                loc = loc[1:] if loc[0] == "body" else loc
            field = "(body)" if e.get("type") == "json_invalid" else ".".join(loc) or "(body)"
            err = schemas.FieldError(field=field, message=e.get("msg", "invalid"))
            if err not in errors:
                errors.append(err)
        detail = "; ".join(f"{e.field}: {e.message}" for e in errors)
        return response(request, 422, "Invalid request", detail, errors)

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        status, detail = exc.status_code, str(exc.detail)
        headers = dict(exc.headers or {})
        field = "(path)"
        if status == 400:  # a body FastAPI could not read at all (not UTF-8, cut short)
            status, detail, field = 422, "the request body could not be read as JSON", "(body)"
        elif status == 405:
            allowed = allowed_methods(app, request.url.path) or [
                m.strip() for m in headers.get("Allow", "").split(",") if m.strip()
            ]
            headers["Allow"] = ", ".join(allowed)
            detail = f"{request.method} is not allowed here; allowed: {', '.join(allowed)}"
            field = "(method)"
        elif status == 413:
            field = "(body)"
        title = {
            404: "Not found",
            405: "Method not allowed",
            413: "Request body too large",
            422: "Invalid request",
        }.get(status, "Error")
        errors = [schemas.FieldError(field=field, message=detail)]
        return response(request, status, title, detail, errors, headers or None)


_METHODS = ("DELETE", "GET", "HEAD", "PATCH", "POST", "PUT")


def allowed_methods(app: FastAPI, path: str) -> list[str]:
    """The methods some route fully matches at ``path`` (for the Allow header of a 405), asked of the
    router itself: HEAD only where a route serves it (artifacts and previews), so Allow never names a
    method that answers 405."""

    def served(method: str) -> bool:
        scope = {"type": "http", "path": path, "method": method, "root_path": "", "headers": []}
        return any(route.matches(scope)[0] == Match.FULL for route in app.router.routes)

    return [m for m in _METHODS if served(m)]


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
