"""The OpenAPI document, as the handlers answer: errors are problem+json only, and the bearer scheme
is declared on exactly the operations whose routes ask for a writer (service.deps.Writer) or, where
reads need a token, on every operation but the open ones (health, the final metrics' labels)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from fastapi import APIRouter, FastAPI
from fastapi.dependencies.models import Dependant
from fastapi.openapi.utils import get_openapi
from fastapi.routing import APIRoute

from service import security
from service.deps import writer
from service.problems import INVALID, PROBLEM_TYPE, WRITE


def _calls(dep: Dependant) -> set[Any]:
    out = {dep.call}
    for sub in dep.dependencies:
        out |= _calls(sub)
    return out


def _operations(routers: Sequence[APIRouter]) -> list[tuple[str, APIRoute]]:
    """(operation id, route) of the routers' routes that have one."""
    return [
        (r.operation_id, r)
        for router in routers
        for r in router.routes
        if isinstance(r, APIRoute) and r.operation_id
    ]


def write_operations(routers: Sequence[APIRouter]) -> set[str]:
    """The operation ids whose route depends, directly or through another dependency, on the writer."""
    return {op for op, r in _operations(routers) if writer in _calls(r.dependant)}


def operations(routers: Sequence[APIRouter]) -> set[str]:
    """The operation ids of the routers' routes."""
    return {op for op, _ in _operations(routers)}


def install(
    app: FastAPI, access: security.Access, routers: Sequence[APIRouter], open_routers: Sequence[APIRouter]
) -> None:
    """Replace ``app.openapi`` with the document below (built once, on first request); ``routers``:
    those the app includes, where the writer dependency is looked for; ``open_routers``: those it
    includes without the reader, open when reads need a token."""

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            doc = get_openapi(
                title=app.title, version=app.version, description=app.description, routes=app.routes
            )
            problem_only(doc, access, write_operations(routers), operations(open_routers))
            app.openapi_schema = doc
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]


def problem_only(doc: dict[str, Any], access: security.Access, writes: set[str], open_ops: set[str]) -> None:
    """Error responses are problem+json only; the bearer scheme where the service has tokens.

    FastAPI adds application/json next to a `model` and its own 422 (HTTPValidationError) to every
    operation with parameters; the handlers answer problem+json, so the document says that.
    """
    problem = {"schema": {"$ref": "#/components/schemas/Problem"}}
    for path in doc["paths"].values():
        for op in path.values():
            responses = op.get("responses", {})
            for code, resp in responses.items():
                content = resp.get("content", {})
                if code == "422":
                    resp["content"] = {PROBLEM_TYPE: problem}
                    resp["description"] = INVALID[422]["description"]
                elif PROBLEM_TYPE in content:
                    content.pop("application/json", None)
            op_id = op.get("operationId")
            needs = op_id in writes or (access.read_requires_token and op_id not in open_ops)
            if access.enabled and needs:
                op["security"] = [{"bearerToken": []}]
                responses.setdefault("401", {"description": WRITE[401]["description"], "content": {}})
                responses["401"]["content"] = {PROBLEM_TYPE: problem}
            elif "401" in responses:
                del responses["401"]  # no tokens: nothing answers 401
    schemas_ = doc.setdefault("components", {}).setdefault("schemas", {})
    for name in ("HTTPValidationError", "ValidationError"):
        schemas_.pop(name, None)
    if access.enabled:
        doc["components"]["securitySchemes"] = {
            "bearerToken": {"type": "http", "scheme": "bearer", "description": "An API token."}
        }
