"""A small typed client of the rubble REST API (``/api/v1``); no engine logic.

>>> c = RubbleClient("http://127.0.0.1:8000")          # or $RUBBLE_URL
>>> case = c.submit(preset="T61", overrides={"numerics.duration_s": 5})
>>> final = c.wait(case["id"], on_update=print)      # server-sent events, polling as a fallback
>>> c.download(case["id"], "results.h5", "T61.h5")

Errors come back as :class:`ApiError`: the HTTP status, the RFC 9457 problem document and a one-line
message with each invalid field's path.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import httpx

from jobs.status import TERMINAL

DEFAULT_URL = "http://127.0.0.1:8000"

Json = dict[str, Any]


class ApiError(RuntimeError):
    """An error answer of the API: ``status``, ``problem`` (the problem+json body, if any)."""

    def __init__(self, status: int, problem: Json | None, text: str = "") -> None:
        self.status = status
        self.problem = problem or {}
        p = self.problem
        msg = f"HTTP {status}: {p.get('title', text.strip()[:200] or 'error')}"
        if p.get("errors"):
            msg += ": " + "; ".join(f"{e['field']}: {e['message']}" for e in p["errors"])
        elif p.get("detail"):
            msg += f": {p['detail']}"
        super().__init__(msg)


def default_url() -> str:
    return os.environ.get("RUBBLE_URL", DEFAULT_URL)


def parse_sse(lines: Iterator[str]) -> Iterator[tuple[str, Json]]:
    """(event, data) pairs of a text/event-stream whose data are JSON."""
    event, data = "message", list[str]()
    for line in lines:
        if line == "":
            if data:
                yield event, json.loads("\n".join(data))
            event, data = "message", []
        elif line.startswith("event:"):
            event = line[6:].strip()
        elif line.startswith("data:"):
            data.append(line[5:].strip())


class RubbleClient:
    def __init__(
        self, url: str | None = None, timeout_s: float = 30.0, http: httpx.Client | None = None
    ) -> None:
        self.url = (url or default_url()).rstrip("/")
        self.http = http or httpx.Client(base_url=self.url + "/api/v1", timeout=timeout_s)

    def close(self) -> None:
        self.http.close()

    def __enter__(self) -> RubbleClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- plumbing
    def _check(self, r: httpx.Response) -> httpx.Response:
        if r.status_code >= 400:
            try:
                problem = r.json()
            except ValueError:
                problem = None
            raise ApiError(r.status_code, problem if isinstance(problem, dict) else None, r.text)
        return r

    def _get(self, path: str, **params: Any) -> Any:
        return self._check(
            self.http.get(path, params={k: v for k, v in params.items() if v is not None})
        ).json()

    def _post(self, path: str, body: Json | None = None) -> Any:
        return self._check(self.http.post(path, json=body)).json()

    # --- cases
    @staticmethod
    def case_request(
        spec: Json | None = None,
        preset: str | None = None,
        overrides: dict[str, Any] | list[str] | None = None,
        name: str | None = None,
        force: bool = False,
    ) -> Json:
        body: Json = {"force": force}
        if spec is not None:
            body["spec"] = spec
        if preset is not None:
            body["preset"] = preset
        if overrides:
            body["overrides"] = overrides
        if name:
            body["name"] = name
        return body

    def submit(self, **request: Any) -> Json:
        """Submit a case: ``spec=`` or ``preset=``, ``overrides=``, ``name=``, ``force=``."""
        out: Json = self._post("/cases", self.case_request(**request))
        return out

    def validate(self, **request: Any) -> Json:
        out: Json = self._post("/cases:validate", self.case_request(**request))
        return out

    def case(self, case_id: str) -> Json:
        out: Json = self._get(f"/cases/{case_id}")
        return out

    def cases(
        self, status: list[str] | None = None, preset: str | None = None, limit: int = 50, offset: int = 0
    ) -> Json:
        out: Json = self._get("/cases", status=status, preset=preset, limit=limit, offset=offset)
        return out

    def cancel(self, case_id: str) -> Json:
        out: Json = self._post(f"/cases/{case_id}/cancel")
        return out

    def delete(self, case_id: str) -> None:
        self._check(self.http.delete(f"/cases/{case_id}"))

    def metrics(self, case_id: str) -> Json:
        out: Json = self._get(f"/cases/{case_id}/metrics")
        return out

    def metrics_csv(self, case_id: str) -> str:
        return self._check(self.http.get(f"/cases/{case_id}/metrics", params={"format": "csv"})).text

    def artifacts(self, case_id: str) -> list[Json]:
        out: list[Json] = self._get(f"/cases/{case_id}/artifacts")["items"]
        return out

    def previews(self, case_id: str) -> list[Json]:
        """The preview images of a case (PNG, GIF) the worker rendered."""
        out: list[Json] = self._get(f"/cases/{case_id}/previews")["items"]
        return out

    def download(self, case_id: str, name: str, dest: Path | str, kind: str = "artifacts") -> Path:
        """Save one artifact (``kind="previews"``: one preview image) to ``dest`` (streamed)."""
        dest = Path(dest)
        dest.parent.mkdir(parents=True, exist_ok=True)
        with self.http.stream("GET", f"/cases/{case_id}/{kind}/{name}") as r:
            if r.status_code >= 400:
                r.read()
                self._check(r)
            tmp = dest.with_name(dest.name + ".part")
            with tmp.open("wb") as f:
                for chunk in r.iter_bytes():
                    f.write(chunk)
            tmp.replace(dest)
        return dest

    def events(self, case_id: str, interval_s: float = 0.5) -> Iterator[tuple[str, Json]]:
        """Server-sent events of a case: ``progress`` updates, then ``end``."""
        with self.http.stream(
            "GET",
            f"/cases/{case_id}/events",
            params={"interval": interval_s},
            timeout=httpx.Timeout(30, read=60),
        ) as r:
            if r.status_code >= 400:
                r.read()
                self._check(r)
            yield from parse_sse(r.iter_lines())

    def wait(
        self,
        case_id: str,
        on_update: Callable[[Json], None] | None = None,
        timeout_s: float | None = None,
        poll_s: float = 1.0,
    ) -> Json:
        """Follow a case until it ends (events; plain polling if the stream breaks); returns the case."""
        t0 = time.monotonic()
        try:
            for name, data in self.events(case_id):
                if on_update:
                    on_update(data)
                if name == "end":
                    return self.case(case_id)
                if timeout_s is not None and time.monotonic() - t0 > timeout_s:
                    raise TimeoutError(f"case {case_id} still {data['status']} after {timeout_s:g} s")
        except httpx.HTTPError:
            pass
        while True:
            c = self.case(case_id)
            if on_update:
                on_update(c)
            if c["status"] in TERMINAL:
                return c
            if timeout_s is not None and time.monotonic() - t0 > timeout_s:
                raise TimeoutError(f"case {case_id} still {c['status']} after {timeout_s:g} s")
            time.sleep(poll_s)

    # --- sweeps, presets, health
    def sweep(
        self,
        base: Json | None = None,
        grid: dict[str, list[Any]] | None = None,
        matrix: str | None = None,
        name: str = "sweep",
        force: bool = False,
    ) -> Json:
        body: Json = {"name": name, "grid": grid or {}, "force": force}
        if base is not None:
            body["base"] = base
        if matrix is not None:
            body["matrix"] = matrix
        out: Json = self._post("/sweeps", body)
        return out

    def sweep_status(self, sweep_id: str) -> Json:
        out: Json = self._get(f"/sweeps/{sweep_id}")
        return out

    def presets(self) -> list[Json]:
        out: list[Json] = self._get("/presets")
        return out

    def health(self) -> Json:
        r = self.http.get("/health")
        if r.status_code not in (200, 503):
            self._check(r)
        out: Json = r.json()
        return out
