"""A case folder's files over HTTP: listing, ETag / If-None-Match (304), single byte ranges (206, 416).

Only plain files directly in the case folder are served, by a name that cannot leave it (no slashes,
no leading dot, resolved inside the folder). ``log`` names the newest LIGGGHTS log of the run.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import mimetypes
import re
from collections.abc import Iterator
from pathlib import Path

from fastapi import Request, Response
from fastapi.responses import JSONResponse, StreamingResponse

NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.\-]{0,127}$")
ALIASES = {
    "log": "the newest LIGGGHTS log (log.in.case, or log.in.resume.K after a resume)",
    "vtk.zip": "the ParaView files (vtk/*.vtp, *.pvd), zipped on first request",
}
TYPES = {".h5": "application/x-hdf5", ".stl": "model/stl", ".json": "application/json"}
FILES = {
    "results.h5": "everything the run produced, in HDF5: metrics, frames, bonds, loads, pile",
    "in.case": "the LIGGGHTS deck, commented",
    "particles.data": "the initial particles (LIGGGHTS data file)",
    "cone.stl": "the cone's mesh",
    "spec.json": "the spec the case ran",
    "spec_hash.txt": "the spec's hash",
    "summary.json": "the run's summary: steps, wall time, final metrics",
    "render.json": "what the renderer wrote",
    "breaks.txt": "the break events: time and position",
    "bonds.txt": "bond statistics per output step",
    "bonds_initial.txt": "every bond as formed",
    "checkpoint.restart": "the last checkpoint (a lost worker's case resumes from it)",
    "failure.txt": "why the run failed",
    "STOP": "asks the run to stop at its next checkpoint",
}
"""What each file of a run folder is (the artifacts list and the viewer's downloads say it)."""


def describe(name: str) -> str:
    """One line on what the file ``name`` of a run folder holds ('' for one without a description)."""
    if name in FILES or name in ALIASES:
        return FILES.get(name) or ALIASES[name]
    if name.startswith("log."):
        return "a LIGGGHTS log"
    if re.fullmatch(r"metrics\.\d+\.txt", name):
        return "LIGGGHTS' metric output (raw; results.h5 holds it)"
    if name.endswith(".restart"):
        return "a checkpoint (resume)"
    return ""


CHUNK = 1 << 16


class ArtifactError(Exception):
    def __init__(self, status: int, detail: str) -> None:
        super().__init__(detail)
        self.status = status
        self.detail = detail


def listing(folder: Path) -> list[Path]:
    if not folder.is_dir():
        return []
    return sorted(p for p in folder.iterdir() if p.is_file() and not p.is_symlink() and NAME.match(p.name))


def resolve(folder: Path, name: str) -> Path:
    """The file ``name`` in ``folder``; ArtifactError 404 for anything else (traversal included)."""
    if name == "log":
        logs = sorted(folder.glob("log.in.*"), key=lambda p: p.stat().st_mtime) if folder.is_dir() else []
        if not logs:
            raise ArtifactError(404, "this case has no log yet")
        return logs[-1]
    if name == "vtk.zip" and not (folder / name).is_file() and (folder / "results.h5").is_file():
        # On demand: the render module zips (and if needed writes) the VTK files of a finished run.
        from engine.render import zip_vtk

        zip_vtk(folder)
    if not NAME.match(name):
        raise ArtifactError(404, f"no artifact {name!r}")
    path = (folder / name).resolve()
    if path.parent != folder.resolve() or not path.is_file() or (folder / name).is_symlink():
        raise ArtifactError(404, f"no artifact {name!r}")
    return path


def etag_of(path: Path) -> str:
    st = path.stat()
    h = hashlib.sha1(f"{path.name}:{st.st_size}:{st.st_mtime_ns}".encode()).hexdigest()[:20]
    return f'"{h}"'


def modified_of(path: Path) -> dt.datetime:
    return dt.datetime.fromtimestamp(path.stat().st_mtime, tz=dt.UTC)


def _media_type(path: Path) -> str:
    if path.suffix in TYPES:
        return TYPES[path.suffix]
    guess = mimetypes.guess_type(path.name)[0]
    return guess or "text/plain; charset=utf-8"


def _offset(digits: str) -> int:
    """A byte position from its digits; past 18 digits (beyond any file, and beyond what Python turns
    into an int without a limit) it is 10**18."""
    return int(digits) if len(digits) <= 18 else 10**18


def _parse_range(header: str, size: int) -> tuple[int, int] | None:
    """(start, end inclusive) of a single ``bytes=`` range; None when it is not one we serve."""
    m = re.fullmatch(r"\s*bytes=(\d*)-(\d*)\s*", header)
    if not m or (not m[1] and not m[2]):
        return None
    if m[1]:
        start = _offset(m[1])
        end = _offset(m[2]) if m[2] else size - 1
    else:
        n = _offset(m[2])
        if n == 0:
            raise ArtifactError(416, "empty suffix range")
        start, end = max(0, size - n), size - 1
    if start >= size or end < start:
        raise ArtifactError(416, f"range {header.strip()} is outside the {size} bytes")
    return start, min(end, size - 1)


def _read(path: Path, start: int, length: int) -> Iterator[bytes]:
    with path.open("rb") as f:
        f.seek(start)
        left = length
        while left > 0:
            data = f.read(min(CHUNK, left))
            if not data:
                break
            left -= len(data)
            yield data


def serve(request: Request, path: Path) -> Response:
    size = path.stat().st_size
    etag = etag_of(path)
    headers = {
        "ETag": etag,
        "Last-Modified": modified_of(path).strftime("%a, %d %b %Y %H:%M:%S GMT"),
        "Accept-Ranges": "bytes",
        "Cache-Control": "no-cache",
        "Content-Disposition": f'inline; filename="{path.name}"',
    }
    inm = request.headers.get("if-none-match")
    if inm and (inm.strip() == "*" or etag in [t.strip().removeprefix("W/") for t in inm.split(",")]):
        return Response(status_code=304, headers=headers)
    rng = request.headers.get("range")
    if_range = request.headers.get("if-range")
    if rng and (not if_range or if_range.strip() == etag):
        try:
            span = _parse_range(rng, size)
        except ArtifactError as exc:
            body = {
                "type": "about:blank",
                "title": "Range not satisfiable",
                "status": 416,
                "detail": exc.detail,
                "instance": request.url.path,
                "errors": [{"field": "header.Range", "message": exc.detail}],
            }
            return JSONResponse(
                body,
                status_code=416,
                media_type="application/problem+json",
                headers={**headers, "Content-Range": f"bytes */{size}"},
            )
        if span is not None:
            start, end = span
            length = end - start + 1
            headers.update({"Content-Range": f"bytes {start}-{end}/{size}", "Content-Length": str(length)})
            return _body(request, path, start, length, 206, headers)
    headers["Content-Length"] = str(size)
    return _body(request, path, 0, size, 200, headers)


def _body(
    request: Request, path: Path, start: int, length: int, status: int, headers: dict[str, str]
) -> Response:
    """The bytes, or for HEAD the same status and headers (Content-Length included) without them."""
    if request.method == "HEAD":
        return Response(status_code=status, media_type=_media_type(path), headers=headers)
    return StreamingResponse(
        _read(path, start, length), status_code=status, media_type=_media_type(path), headers=headers
    )
