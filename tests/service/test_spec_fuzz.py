"""Property-based: whatever number-like value any numeric field of CaseSpec gets, the service and the
CLI answer with a field error or accept a case that can run, never a 500 or a traceback.

Values drawn: finite extremes, +-inf and NaN (as raw JSON tokens), subnormals, the fields' own limits
and their neighbours, booleans, strings, and digit strings too long for Python's int. Each goes through
``POST /cases:validate`` and ``POST /cases`` of the real API (uvicorn, SQLite, a private Redis) and
``rubble show`` (``cli.main.main`` in this process); an accepted case's scene and deck are then built
as its worker would (sheets up to 20,000 particles: larger ones cost seconds each). Bounded: every
field with every class of value (a deterministic pass, which is what caught an infinite sigma_max that
random draws missed) and 100 derandomized random draws; about half a minute.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import tempfile
import types
import typing
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydantic import BaseModel

from cli import main as cli
from engine.examples import tiny_case as tiny
from engine.run import prepare
from engine.spec import CaseSpec, parse_spec
from jobs import local
from jobs.settings import load_settings
from service.local import ApiServer

API = "/api/v1"


def _numeric_fields(model: type[BaseModel], prefix: str = "") -> dict[str, tuple[float | None, float | None]]:
    """Dotted path -> (lower, upper) limit of every int or float field (None where open)."""
    out: dict[str, tuple[float | None, float | None]] = {}
    for name, field in model.model_fields.items():
        ann = field.annotation
        if isinstance(ann, type) and issubclass(ann, BaseModel):
            out |= _numeric_fields(ann, f"{prefix}{name}.")
            continue
        args = typing.get_args(ann) if isinstance(ann, types.UnionType) or typing.get_origin(ann) else (ann,)
        if not any(a in (int, float) for a in args):
            continue
        lo = hi = None
        for m in field.metadata:
            for attr in ("ge", "gt"):
                lo = getattr(m, attr) if getattr(m, attr, None) is not None else lo
            for attr in ("le", "lt"):
                hi = getattr(m, attr) if getattr(m, attr, None) is not None else hi
        out[prefix + name] = (lo, hi)
    return out


FIELDS = _numeric_fields(CaseSpec)
SPECIAL = [
    0,
    -0.0,
    1,
    -1,
    5e-324,
    -5e-324,
    2.2250738585072014e-308,
    1e-308,
    1e308,
    -1e308,
    1.7976931348623157e308,
]
NONFINITE = ["Infinity", "-Infinity", "NaN"]  # raw JSON tokens (Python's json reads them)
LONG_DIGITS = "9" * 5000


@st.composite
def draws(draw: st.DrawFn) -> tuple[str, str]:
    """(field path, the value as JSON text)."""
    path = draw(st.sampled_from(sorted(FIELDS)))
    lo, hi = FIELDS[path]
    near = [
        x
        for b in (lo, hi)
        if b is not None
        for x in (b, math.nextafter(b, -math.inf), math.nextafter(b, math.inf))
    ]
    value = draw(
        st.one_of(
            st.sampled_from(SPECIAL + near).map(json.dumps),
            st.sampled_from(NONFINITE),
            st.floats(allow_nan=False, allow_infinity=False).map(json.dumps),
            st.floats(min_value=-1e-300, max_value=1e-300, allow_subnormal=True).map(json.dumps),
            st.integers(min_value=-(10**40), max_value=10**40).map(str),
            st.booleans().map(json.dumps),
            st.text(max_size=8).map(json.dumps),
            st.just(json.dumps(LONG_DIGITS)),
            st.just(json.dumps("1e" + LONG_DIGITS)),
        )
    )
    return path, value


@pytest.fixture(scope="module")
def http() -> Iterator[httpx.Client]:
    from service.app import create_app

    with tempfile.TemporaryDirectory() as tmp, local.redis_server() as redis_url:
        cfg = load_settings(data_dir=Path(tmp) / "data", redis_url=redis_url)
        server = ApiServer(create_app(cfg, reaper=False))
        with server, httpx.Client(base_url=f"{server.url}{API}", timeout=60) as client:
            yield client


def _post(http: httpx.Client, route: str, path: str, value: str) -> httpx.Response:
    body = f'{{"spec": {json.dumps(tiny())}, "overrides": {{"{path}": {value}}}}}'
    return http.post(route, content=body.encode(), headers={"content-type": "application/json"})


def _runs(spec: dict[str, Any]) -> None:
    """The stored spec reads back and its scene and deck are made (what a worker does before LIGGGHTS)."""
    case = parse_spec(spec)
    with tempfile.TemporaryDirectory() as tmp:
        prepare(case, Path(tmp) / "case")


def _edge_values(path: str) -> list[str]:
    """Every value of the classes above for one field, as JSON text."""
    lo, hi = FIELDS[path]
    near = [
        x
        for b in (lo, hi)
        if b is not None
        for x in (b, math.nextafter(b, -math.inf), math.nextafter(b, math.inf))
    ]
    texts = [json.dumps(v) for v in SPECIAL + near] + NONFINITE
    return texts + ["true", "false", '"20"', '""', json.dumps(LONG_DIGITS), json.dumps("1e" + LONG_DIGITS)]


@pytest.mark.parametrize("path", sorted(FIELDS))
def test_every_edge_value_of_each_numeric_field(http: httpx.Client, path: str) -> None:
    """Each field with each class of value: its limits and their neighbours, extremes, infinities,
    subnormals, booleans, strings and long digit strings (deterministic: every field, every class)."""
    for value in _edge_values(path):
        _check(http, path, value)


# derandomized: the same draws on every run, so CI cannot fail at random on a draw it never made before
@settings(
    max_examples=100,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(draw=draws())
def test_random_values_of_any_numeric_field(http: httpx.Client, draw: tuple[str, str]) -> None:
    _check(http, *draw)


def _check(http: httpx.Client, path: str, value: str) -> None:
    """A field error or a case that runs, from the API (validate and submit) and from ``rubble show``."""
    rep = _post(http, "/cases:validate", path, value)
    assert rep.status_code in (200, 422), (path, value, rep.status_code, rep.text[:300])
    assert rep.headers["content-type"].startswith(
        "application/" + ("json" if rep.status_code == 200 else "problem+json")
    )
    created = _post(http, "/cases", path, value)
    assert created.status_code in (200, 202, 422), (path, value, created.status_code, created.text[:300])
    valid = rep.status_code == 200 and rep.json()["valid"]
    assert (created.status_code != 422) == valid, (path, value, rep.text[:300], created.text[:300])
    if created.status_code == 422:
        errors = created.json()["errors"]  # the field itself, or the one a cross-check names
        assert errors and all(e["field"] and e["message"] for e in errors), created.text
    else:
        stored = http.get(f"/cases/{created.json()['id']}").json()
        if rep.json()["estimate"]["particles"] <= 20_000:
            _runs(stored["spec"])

    # the CLI: one line on stderr and exit 2, or the spec printed and exit 0; never a traceback
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
        f.write(json.dumps(tiny()))
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main(["show", f.name, "--set", f"{path}={_yaml(value)}"])
    Path(f.name).unlink()
    assert code in (0, 2), (path, value, code, err.getvalue())
    if code == 2:
        assert err.getvalue().count("\n") == 1 and err.getvalue().startswith("rubble show: "), err.getvalue()


def _yaml(json_text: str) -> str:
    """The same value as an override's YAML."""
    return {"Infinity": ".inf", "-Infinity": "-.inf", "NaN": ".nan"}.get(json_text, json_text)
