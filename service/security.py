"""Access and input guards of the API: API tokens, case owners, the request body limit, spec strings.

Tokens (``RUBBLE_API_TOKENS``, comma-separated) are off by default. When set, every write operation
(submit, cancel, delete, sweeps) needs ``Authorization: Bearer <token>`` with one of them; with
``RUBBLE_READ_REQUIRES_TOKEN=true`` the reads do too (health and the OpenAPI document stay open). A
case keeps the SHA-256 of the token that submitted it (``cases.owner``), never the token: only that
token may cancel or delete it. Tokens are compared by hash in constant time and never logged or
echoed; :class:`Settings` keeps them as a secret (its repr shows ``**********``).

Spec values reach LIGGGHTS only through the generated deck and data files (no shell): numbers are
formatted by ``engine.deck.num`` and words checked by ``engine.deck.word``; the string fields of a spec
are checked here as well (:func:`spec_string_issues`), so that nothing that could start a deck command,
a comment, a continuation or a substitution (line breaks, ``#``, ``$``, ``&``, quotes) is accepted.
"""

from __future__ import annotations

import hashlib
import hmac
import re
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from starlette.exceptions import HTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from engine.spec import PRESET_PATTERN, PRESET_RULE, CaseSpec, Issue

BEARER = re.compile(r"^\s*Bearer\s+(\S+)\s*$", re.IGNORECASE)

# Every string of a spec that reaches a deck or data file: a name, a preset, or a word of a Literal.
SAFE_TEXT = re.compile(r"^[A-Za-z0-9_.\- ]*$")
UNSAFE_CHARS = "line breaks, '#', '$', '&', quotes, '\\' and other characters outside A-Z a-z 0-9 _ . - space"


def token_hash(token: str) -> str:
    """The owner of a case as stored: the SHA-256 (hex) of its token."""
    return hashlib.sha256(token.encode("utf-8", "surrogatepass")).hexdigest()


@dataclass(frozen=True)
class Caller:
    """Who made a request: ``owner`` is the hash of a valid token, None when tokens are off or absent."""

    owner: str | None
    authenticated: bool


class AccessError(Exception):
    """401 (no or unknown token) or 403 (a valid token that does not own the case)."""

    def __init__(self, status: int, detail: str) -> None:
        super().__init__(detail)
        self.status, self.detail = status, detail


class Access:
    """The configured tokens (by hash only) and what they allow."""

    def __init__(self, tokens: list[str], read_requires_token: bool) -> None:
        self.hashes = [token_hash(t) for t in tokens]
        self.enabled = bool(self.hashes)
        self.read_requires_token = read_requires_token and self.enabled

    def identify(self, authorization: str | None) -> Caller:
        """The caller of a request with this Authorization header (401 for a bad or unknown token)."""
        if not authorization or not self.enabled:
            return Caller(None, False)
        m = BEARER.match(authorization)
        if not m:
            raise AccessError(401, "the Authorization header must be 'Bearer <token>'")
        h = token_hash(m[1])
        # constant time per configured token; any() would stop at the first match
        known = [hmac.compare_digest(h, k) for k in self.hashes]
        if not True in known:  # noqa: E713 (a list of bools: `in` does not short-circuit the compares)
            raise AccessError(401, "the API token is not valid")
        return Caller(h, True)

    def require(self, caller: Caller, what: str) -> None:
        if self.enabled and not caller.authenticated:
            raise AccessError(401, f"{what} needs an API token (Authorization: Bearer <token>)")

    def may_change(self, caller: Caller, owner: str | None) -> bool:
        """Whether ``caller`` may cancel or delete a case owned by ``owner``."""
        if not self.enabled or owner is None:
            return True
        return caller.owner is not None and hmac.compare_digest(caller.owner, owner)


# --- spec strings ----------------------------------------------------------------------------------


def _strings(node: Any, path: str) -> Iterator[tuple[str, str]]:
    if isinstance(node, str):
        yield path, node
    elif isinstance(node, dict):
        for k, v in node.items():
            yield from _strings(v, f"{path}.{k}" if path else str(k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _strings(v, f"{path}[{i}]")


def spec_string_issues(spec: CaseSpec) -> list[Issue]:
    """Every string of the spec that could inject a deck command, with its field and the rule."""
    out = []
    for path, value in _strings(spec.model_dump(mode="json"), ""):
        if not SAFE_TEXT.match(value):
            out.append(Issue(path, f"{value!r} is not allowed: no {UNSAFE_CHARS}", "error"))
        elif path == "preset" and not PRESET_PATTERN.match(value):
            out.append(Issue(path, f"{value!r}: a preset is {PRESET_RULE}", "error"))
    return out


# --- the request body limit ----------------------------------------------------------------------


def too_large(size: int, max_bytes: int) -> str:
    return f"the request body of {size} bytes exceeds the limit of {max_bytes} bytes (RUBBLE_MAX_BODY_BYTES)"


class BodyLimit:
    """ASGI middleware: a request body over ``max_bytes`` is refused with 413 before it is read.

    A declared Content-Length over the limit is answered at once by ``respond`` (the route never
    runs); a chunked body is counted as it arrives and refused (HTTPException 413, which the app's
    handler turns into a problem) as soon as it passes the limit.
    """

    def __init__(self, app: ASGIApp, max_bytes: int, respond: Any) -> None:
        self.app, self.max_bytes, self.respond = app, max_bytes, respond

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        length = dict(scope.get("headers") or []).get(b"content-length")
        if length is not None and length.isdigit() and int(length) > self.max_bytes:
            await self.respond(scope, receive, send, too_large(int(length), self.max_bytes))
            return
        seen = 0

        async def counted() -> Message:
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.max_bytes:
                    raise HTTPException(413, too_large(seen, self.max_bytes))
            return message

        await self.app(scope, counted, send)
