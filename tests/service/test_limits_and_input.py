"""Limits with clear errors, deck injection and path traversal, through the real API (SQLite, Redis).

Every limit is a setting (RUBBLE_MAX_*): a case over one is refused with a 422 problem whose error names
the field, the value, the limit and the setting. Strings that could start a LIGGGHTS command, comment,
continuation or substitution are refused wherever a spec, an override or a sweep carries them; artifact
and preview names cannot leave the case's folder.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from engine.examples import tiny_case as tiny
from jobs.settings import load_settings
from service.security import SAFE_TEXT

API = "/api/v1"
PROBLEM = "application/problem+json"


@contextlib.contextmanager
def api(tmp_path: Path, redis_url: str, **overrides: Any) -> Iterator[TestClient]:
    from service.app import create_app

    settings = load_settings(data_dir=tmp_path / "data", redis_url=redis_url, **overrides)
    with TestClient(create_app(settings, reaper=False)) as client:
        client.app_settings = settings  # type: ignore[attr-defined]
        yield client


def refused(r: Any, field: str, *words: str) -> dict[str, Any]:
    """A 422 problem with an error on ``field`` whose message has each of ``words``."""
    assert r.status_code == 422, r.text
    assert r.headers["content-type"].startswith(PROBLEM)
    prob = r.json()
    hits = [e for e in prob["errors"] if e["field"] == field]
    assert hits, prob
    for w in words:
        assert any(w in e["message"] for e in hits), (w, hits)
    return dict(prob)


# --- limits ------------------------------------------------------------------------------------------

# (setting, its value, the field named, words of the message); the tiny case has 149 particles,
# 398 bonds, 10,000 steps of 1e-4 s, 1 s simulated, 3 frames and an estimate of 5.6 s of wall time.
LIMITS = [
    ({"max_particles": 100}, "sheet.length_m", ["149 particles", "limit of 100"]),
    ({"max_bonds": 300}, "sheet.length_m", ["398 bonds", "limit of 300", "RUBBLE_MAX_BONDS"]),
    ({"max_steps": 5000}, "numerics.duration_s", ["10000 time steps", "limit of 5000", "RUBBLE_MAX_STEPS"]),
    ({"max_duration_s": 0.5}, "numerics.duration_s", ["1 s of simulated", "0.5", "RUBBLE_MAX_DURATION_S"]),
    (
        {"max_frames": 2},
        "numerics.output_interval_s",
        ["3 particle frames", "limit of 2", "RUBBLE_MAX_FRAMES"],
    ),
    (
        {"max_run_wall_s": 5, "min_run_wall_s": 1},
        "numerics.duration_s",
        ["wall time", "limit of 5 s", "RUBBLE_MAX_RUN_WALL_S"],
    ),
    ({"max_ranks": 1}, "numerics.ranks", ["2 ranks", "limit of 1"]),
]


@pytest.mark.parametrize(("limit", "field", "words"), LIMITS, ids=[next(iter(x[0])) for x in LIMITS])
def test_each_limit_refuses_with_the_field_and_the_limit(
    tmp_path: Path, redis_url: str, limit: dict[str, Any], field: str, words: list[str]
) -> None:
    spec = tiny()
    if "max_ranks" in limit:
        spec["numerics"]["ranks"] = 2
    with api(tmp_path, redis_url, **limit) as c:
        prob = refused(c.post(f"{API}/cases", json={"spec": spec}), field, *words)
        assert prob["title"] == "Invalid case"
        rep = c.post(f"{API}/cases:validate", json={"spec": spec}).json()
        assert not rep["valid"] and field in [e["field"] for e in rep["errors"]]
        assert c.get(f"{API}/cases").json()["total"] == 0  # nothing was queued
    with api(tmp_path, redis_url) as c:  # the default limits take the same case
        r = c.post(f"{API}/cases", json={"spec": spec})
        assert r.status_code == 202, r.text


def test_limits_come_from_the_environment(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    for name, value in {
        "MAX_BONDS": "7",
        "MAX_STEPS": "8",
        "MAX_DURATION_S": "9.5",
        "MAX_FRAMES": "10",
    }.items():
        monkeypatch.setenv(f"RUBBLE_{name}", value)
    monkeypatch.setenv("RUBBLE_MAX_BODY_BYTES", "2048")
    s = load_settings(data_dir=tmp_path)
    assert (s.max_bonds, s.max_steps, s.max_duration_s, s.max_frames, s.max_body_bytes) == (
        7,
        8,
        9.5,
        10,
        2048,
    )


def test_sweep_size_is_refused_before_the_grid_is_built(tmp_path: Path, redis_url: str) -> None:
    with api(tmp_path, redis_url, max_sweep_points=10) as c:
        body = {
            "base": {"spec": tiny()},
            "grid": {"bonds.sigma_max_pa": [8e4, 9e4, 1e5], "sheet.seed": [1, 2, 3, 4]},
        }
        refused(
            c.post(f"{API}/sweeps", json=body), "grid", "12 points", "limit of 10", "RUBBLE_MAX_SWEEP_POINTS"
        )
        # 40^6 = 4.1e9 points: refused at once, not expanded
        huge = {"base": {"spec": tiny()}, "grid": {f"sheet.{k}": list(range(40)) for k in ("seed",)}}
        huge["grid"].update({f"bonds.{k}": [0.1 * i for i in range(1, 41)] for k in ("damping",)})
        huge["grid"].update({"numerics.duration_s": [0.1 * i for i in range(1, 41)]})
        huge["grid"].update(
            {
                "cone.friction": [0.1 * i for i in range(40)],
                "particles.friction": [0.1 * i for i in range(40)],
            }
        )
        huge["grid"].update({"water.density_kg_m3": [1000 + i for i in range(40)]})
        refused(c.post(f"{API}/sweeps", json=huge), "grid", "4096000000 points")
        refused(c.post(f"{API}/sweeps", json={"matrix": "reference"}), "grid", "14 points", "limit of 10")
        ok = c.post(f"{API}/sweeps", json={"base": {"spec": tiny()}, "grid": {"sheet.seed": [1, 2]}})
        assert ok.status_code == 202 and ok.json()["total"] == 2


def test_a_large_body_gets_413_before_it_is_read(tmp_path: Path, redis_url: str) -> None:
    with api(tmp_path, redis_url, max_body_bytes=4096) as c:
        spec = tiny()
        spec["name"] = "x" * 10  # fits
        assert c.post(f"{API}/cases:validate", json={"spec": spec}).status_code == 200
        big = {"spec": tiny(), "overrides": {f"sheet.k{i}": i for i in range(500)}}
        r = c.post(f"{API}/cases", json=big)
        assert r.status_code == 413 and r.headers["content-type"].startswith(PROBLEM)
        prob = r.json()
        assert prob["errors"][0]["field"] == "(body)"
        assert "limit of 4096 bytes" in prob["detail"] and "RUBBLE_MAX_BODY_BYTES" in prob["detail"]

        # without a Content-Length (chunked): counted as it arrives, refused past the limit
        def chunks() -> Iterator[bytes]:
            yield b'{"spec": {"name": "'
            for _ in range(100):
                yield b"y" * 100
            yield b'"}}'

        r = c.post(f"{API}/cases", content=chunks(), headers={"content-type": "application/json"})
        assert r.status_code == 413 and r.json()["errors"][0]["field"] == "(body)", r.text
        assert c.get(f"{API}/cases").json()["total"] == 0


# --- deck injection ----------------------------------------------------------------------------------

BAD_STRINGS = [
    "a\nshell touch /tmp/pwned",
    "a\rprint x",
    "a # comment",
    "a$x",
    "${HOME}",
    "a &",
    "a'b",
    'a"b',
    "a;b",
    "a\\b",
    "a\x00b",
    "a`id`",
]


@pytest.mark.parametrize("bad", BAD_STRINGS, ids=[repr(b) for b in BAD_STRINGS])
def test_strings_that_could_inject_deck_commands_are_refused(
    tmp_path: Path, redis_url: str, bad: str
) -> None:
    with api(tmp_path, redis_url) as c:
        spec = tiny()
        spec["name"] = bad
        refused(c.post(f"{API}/cases", json={"spec": spec}), "name")
        spec = tiny()
        spec["preset"] = bad  # the preset reaches the deck's title line
        refused(c.post(f"{API}/cases", json={"spec": spec}), "preset", "not allowed")
        refused(c.post(f"{API}/cases", json={"preset": "T61", "overrides": {"preset": bad}}), "preset")
        refused(c.post(f"{API}/cases", json={"spec": tiny(), "name": bad}), "name")
        r = c.post(f"{API}/cases", json={"preset": "T61", "overrides": [f"preset={bad}"], "force": True})
        if r.status_code == 202:  # YAML read 'a # comment' as 'a': what reaches the deck is plain
            assert SAFE_TEXT.match(r.json()["preset"])
            c.post(f"{API}/cases/{r.json()['id']}/cancel")
            assert c.delete(f"{API}/cases/{r.json()['id']}").status_code == 204
        else:
            assert r.status_code == 422 and r.json()["errors"][0]["field"].startswith(("overrides", "preset"))
        refused(c.post(f"{API}/sweeps", json={"name": bad, "base": {"spec": tiny()}}), "name")
        rep = c.post(f"{API}/cases:validate", json={"spec": {**tiny(), "preset": bad}}).json()
        assert not rep["valid"] and [e["field"] for e in rep["errors"]] == ["preset"]
        assert c.get(f"{API}/cases").json()["total"] == 0
        assert not list((tmp_path / "data" / "cases").glob("*/in.case"))


def test_a_long_or_unknown_preset_is_refused_not_truncated_by_the_db(tmp_path: Path, redis_url: str) -> None:
    """A spec's preset label names a preset of the reference (the ?preset= filter relies on it)."""
    with api(tmp_path, redis_url) as c:
        refused(c.post(f"{API}/cases", json={"spec": {**tiny(), "preset": "T" * 25}}), "preset", "1 to 24")
        refused(c.post(f"{API}/cases", json={"spec": {**tiny(), "preset": "T61-short"}}), "preset", "unknown")
        r = c.post(f"{API}/cases", json={"spec": {**tiny(), "preset": "T61"}})
        assert r.status_code == 202 and r.json()["preset"] == "T61"


def test_an_accepted_spec_writes_a_deck_of_plain_words(tmp_path: Path) -> None:
    """Every string field of an accepted spec, once in a deck, stays on its comment line."""
    from engine import deck
    from engine.spec import parse_spec

    spec = parse_spec({**tiny(), "name": "my case-1.2", "preset": "T61"})
    d = deck.Deck(f"rubble case {spec.name} (preset {spec.preset})")
    text = d.text()
    assert text.splitlines()[0] == "# rubble case my case-1.2 (preset T61)"
    for bad in ("a b", "a#b", "a$b", "a&b", "a\nb"):
        with pytest.raises(ValueError):
            deck.word(bad)


# --- path traversal ------------------------------------------------------------------------------------

TRAVERSALS = [
    "..%2Fsecret.txt",
    "..%2F..%2Fother",
    "%2e%2e%2Fsecret.txt",
    "%2e%2e%2F%2e%2e%2Fother",
    "%252e%252e%252Fsecret.txt",
    "..%5Csecret.txt",
    "%2Fetc%2Fpasswd",
    "%2F" + "%2F".join(["..", "..", "etc", "passwd"]),
    "secret.txt%00.h5",
    ".hidden",
    "%2e%2e",
    "%2E%2E%2F%2E%2E%2Fsecret.txt",
    "link-out",
    "link-in",
    "sub",
    "frames",
]


def test_artifact_names_cannot_leave_the_case_folder(tmp_path: Path, redis_url: str) -> None:
    with api(tmp_path, redis_url) as c:
        settings = c.app_settings  # type: ignore[attr-defined]
        case = c.post(f"{API}/cases", json={"spec": tiny()}).json()
        folder = settings.cases_dir / case["id"]
        (folder / "previews").mkdir(parents=True)
        (folder / "sub").mkdir()
        (folder / "in.case").write_text("# deck\n")
        (folder / ".hidden").write_text("not served")
        (folder / "previews" / "a.png").write_bytes(b"\x89PNG")
        (settings.cases_dir / "secret.txt").write_text("not yours")
        (settings.data_dir / "other").write_text("not yours")
        outside = tmp_path / "outside.txt"
        outside.write_text("not yours")
        os.symlink(outside, folder / "link-out")
        os.symlink(folder / "in.case", folder / "link-in")
        os.symlink(outside, folder / "previews" / "b.png")

        names = [a["name"] for a in c.get(f"{API}/cases/{case['id']}/artifacts").json()["items"]]
        assert names == ["in.case"]  # no symlinks, no hidden files, no folders
        assert [p["name"] for p in c.get(f"{API}/cases/{case['id']}/previews").json()["items"]] == ["a.png"]
        tried = 0
        for name in TRAVERSALS:
            for route in ("artifacts", "previews"):
                suffix = ".png" if route == "previews" and not name.endswith(".png") else ""
                r = c.get(f"{API}/cases/{case['id']}/{route}/{name}{suffix}")
                tried += 1
                assert r.status_code in (404, 422), (route, name, r.status_code)
                assert r.headers["content-type"].startswith(PROBLEM)
                assert b"not yours" not in r.content and b"not served" not in r.content
        r = c.get(f"{API}/cases/{case['id']}/previews/b.png")  # a symlinked preview
        assert r.status_code == 404 and b"not yours" not in r.content
        # absolute paths and dot segments in the raw URL, sent as written to the API on uvicorn
        raws = [
            f"/api/v1/cases/{case['id']}/artifacts//etc/passwd",
            f"/api/v1/cases/{case['id']}/artifacts/../../secret.txt",
            f"/api/v1/cases/{case['id']}/artifacts/..",
            f"/api/v1/cases/{case['id']}/previews/../in.case",
            f"/api/v1/cases/{case['id']}/previews/../../secret.txt",
            f"/api/v1/cases/{case['id']}/artifacts/%2e%2e/%2e%2e/secret.txt",
            "/api/v1/cases/..%2F..%2Fdata/artifacts/other",
            "/api/v1/cases/%2e%2e/artifacts/secret.txt",
            "/api/v1/cases/../artifacts/secret.txt",
        ]
        for status, body in raw_gets(settings, raws):
            tried += 1
            assert status != 200 or b"not yours" not in body
            assert b"not yours" not in body and b"not served" not in body
        assert c.get(f"{API}/cases/{case['id']}/artifacts/in.case").content == b"# deck\n"
        assert tried >= 40


def raw_gets(settings: Any, paths: list[str]) -> list[tuple[int, bytes]]:
    """GET each path exactly as written (no client folds its dot segments) from the API on uvicorn."""
    import http.client

    from service.app import create_app
    from service.local import ApiServer

    out = []
    with ApiServer(create_app(settings, reaper=False)) as server:
        for path in paths:
            conn = http.client.HTTPConnection("127.0.0.1", server.port, timeout=10)
            conn.putrequest("GET", path, skip_accept_encoding=True)
            conn.endheaders()
            resp = conn.getresponse()
            out.append((resp.status, resp.read()))
            conn.close()
    return out


def test_events_stream_rejects_bad_input(tmp_path: Path, redis_url: str) -> None:
    """The one operation the schemathesis run leaves out (a queued case's stream lasts until it ends)."""
    with api(tmp_path, redis_url) as c:
        refused(c.get(f"{API}/cases/nope/events", params={"interval": 0}), "query.interval")
        refused(c.get(f"{API}/cases/nope/events", params={"interval": "nan"}), "query.interval")
        refused(c.get(f"{API}/cases/a%20b/events"), "path.case_id")
        r = c.get(f"{API}/cases/0123456789abcdef/events")
        assert r.status_code == 404 and r.json()["errors"][0]["field"] == "path.case_id"


def test_query_values_out_of_range_are_422_not_500(tmp_path: Path, redis_url: str) -> None:
    with api(tmp_path, redis_url) as c:
        refused(c.get(f"{API}/cases", params={"offset": 10**30}), "query.offset")
        refused(c.get(f"{API}/cases", params={"created_before": "0.5"}), "query.created_before")
        refused(
            c.get(f"{API}/cases", params={"created_after": "9999-12-31T23:59:59-23:59"}),
            "query.created_after",
        )
        refused(
            c.get(f"{API}/cases", params={"created_after": "0001-01-01T00:00:00+23:59"}),
            "query.created_after",
        )
        refused(c.get(f"{API}/cases", params={"preset": "T\x0061"}), "query.preset")
        refused(c.get(f"{API}/cases/a%00b"), "path.case_id")
        refused(c.post(f"{API}/cases", json={"preset": "T61", "force": 0}), "force")
        refused(
            c.post(f"{API}/cases", json={"preset": "T61", "overrides": ["sheet.length_m=["]}), "overrides"
        )
        refused(c.post(f"{API}/cases", json={"preset": "T61", "overrides": {"": 1}}), "overrides")
        r = c.post(f"{API}/cases", content=b"\xff\xfe{", headers={"content-type": "application/json"})
        assert r.status_code == 422 and r.json()["errors"][0]["field"] == "(body)", r.text
        refused(c.post(f"{API}/cases", content=b"{", headers={"content-type": "application/json"}), "(body)")
        r = c.request("TRACE", f"{API}/cases")
        assert r.status_code == 405 and set(r.headers["allow"].split(", ")) >= {"GET", "POST"}
        assert r.json()["errors"][0]["field"] == "(method)"


def test_every_string_field_of_a_spec_refuses_an_injected_command(tmp_path: Path, redis_url: str) -> None:
    """Each string of a full spec (names, preset, the words of Literal fields, 'auto'), one at a time."""
    from engine.spec import parse_spec

    full = parse_spec({**tiny(), "preset": "T61"}).model_dump(mode="json")
    full["numerics"].update(dt_s="auto", ranks="auto")

    def strings(node: Any, path: str) -> Iterator[str]:
        if isinstance(node, str):
            yield path
        elif isinstance(node, dict):
            for k, v in node.items():
                yield from strings(v, f"{path}.{k}" if path else k)

    paths = list(strings(full, ""))
    assert {"name", "preset", "sheet.packing", "bonds.criterion", "cone.meets", "numerics.dt_s"} <= set(paths)
    with api(tmp_path, redis_url) as c:
        for path in paths:
            spec: dict[str, Any] = parse_spec(full).model_dump(mode="json")
            node = spec
            *parents, leaf = path.split(".")
            for k in parents:
                node = node[k]
            node[leaf] = "hcp\nshell touch /tmp/pwned"
            r = c.post(f"{API}/cases", json={"spec": spec})
            assert r.status_code == 422, (path, r.text)
            assert path in [e["field"] for e in r.json()["errors"]], (path, r.json())
        assert c.get(f"{API}/cases").json()["total"] == 0
