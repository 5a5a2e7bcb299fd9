"""Benchmark rows to and from files: one CSV writer and one reader for every bench script."""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any


def write_csv(
    path: Path,
    rows: Sequence[Mapping[str, Any]],
    fieldnames: Sequence[str] | None = None,
    float_format: str | None = None,
) -> None:
    """``rows`` as CSV with a header: the columns ``fieldnames`` (default: the first row's keys).

    A missing value or ``None`` is written as an empty cell; floats with ``float_format`` (e.g.
    ``".6g"``) where given.
    """
    if float_format is not None:
        fmt = float_format
        rows = [{k: format(v, fmt) if isinstance(v, float) else v for k, v in r.items()} for r in rows]
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(fieldnames if fieldnames is not None else rows[0]))
        w.writeheader()
        w.writerows(rows)


PROVENANCE_COLUMNS = frozenset({"commit", "run", "cpu"})
"""Where and when a row ran: always read back as text (a commit such as 4344623 is not a number)."""


def read_rows(path: Path, text_columns: frozenset[str] = frozenset()) -> list[dict[str, Any]]:
    """The rows of a CSV written by :func:`write_csv`: an empty cell is ``None``, a cell of
    ``text_columns`` or PROVENANCE_COLUMNS stays a string, any other is a float where it parses as one
    (else a string)."""
    text_columns = text_columns | PROVENANCE_COLUMNS
    out: list[dict[str, Any]] = []
    with path.open() as fh:
        for raw in csv.DictReader(fh):
            row: dict[str, Any] = {}
            for k, v in raw.items():
                if k in text_columns:
                    row[k] = v
                    continue
                try:
                    row[k] = float(v) if v not in ("", None) else None
                except ValueError:
                    row[k] = v
            out.append(row)
    return out


def fmt(x: str | int | float | None, spec: str = ".3e") -> str:
    """Format a value for the table, a dash for a missing one."""
    return "-" if x is None else format(x, spec)
