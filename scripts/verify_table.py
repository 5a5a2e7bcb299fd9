#!/usr/bin/env python3
"""README's verification table, generated from a saved ``rubble verify --json`` (docs/verify.json).

The table sits in README.md between ``<!-- verify-table:start -->`` and ``<!-- verify-table:end -->``:
one row per case, how many of its checks passed and the check closest to its tolerance, as
``rubble verify`` measured them (relative errors, or in the check's unit for absolute ones). Typing it
by hand let it drift from the runs; this writes it (the JSON holds every check).

Usage::

    .venv/bin/rubble verify --json > docs/verify.json     # re-measure (about 10 s)
    .venv/bin/python scripts/verify_table.py               # rewrite README's table from it
    .venv/bin/python scripts/verify_table.py --check       # exit 1 if README disagrees (the test)
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
START, END = "<!-- verify-table:start -->", "<!-- verify-table:end -->"


def _value(c: dict[str, object], key: str) -> str:
    unit = f" {c['unit']}" if c["mode"] == "abs" and c["unit"] else ""
    return f"{float(c[key]):.2g}{unit}"  # type: ignore[arg-type]


def table(checks: list[dict[str, object]]) -> str:
    """The markdown table: per case, how many checks passed and the one closest to its tolerance."""
    lines = ["| case | checks passed | closest to its tolerance: error (tolerance) |", "|---|---|---|"]
    for case in dict.fromkeys(str(c["case"]) for c in checks):
        mine = [c for c in checks if c["case"] == case]
        passed = sum(bool(c["passed"]) for c in mine)
        graded = [c for c in mine if float(c["tolerance"]) > 0]  # type: ignore[arg-type]
        worst = max(graded, key=lambda c: float(c["error"]) / float(c["tolerance"]))  # type: ignore[arg-type]
        kind = "" if worst["mode"] == "abs" else ", relative"
        lines.append(
            f"| {case} | {passed} of {len(mine)} | {worst['quantity']}: {_value(worst, 'error')} "
            f"({_value(worst, 'tolerance')}{kind}) |"
        )
    return "\n".join(lines)


def block(checks: list[dict[str, object]], source: str) -> str:
    return f"{START}\n{table(checks)}\n\nGenerated from `{source}` by `scripts/verify_table.py`.\n{END}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", type=Path, default=REPO / "docs" / "verify.json")
    ap.add_argument("--readme", type=Path, default=REPO / "README.md")
    ap.add_argument("--check", action="store_true", help="exit 1 if README's table is not the JSON's")
    args = ap.parse_args(argv)
    checks = json.loads(args.json.read_text())
    text = args.readme.read_text()
    if START not in text or END not in text:
        print(f"{args.readme}: no {START} ... {END} block", file=sys.stderr)
        return 2
    head, rest = text.split(START, 1)
    _, tail = rest.split(END, 1)
    new = head + block(checks, args.json.relative_to(REPO).as_posix()) + tail
    if args.check:
        if new != text:
            print(f"{args.readme}: the verification table differs from {args.json}; run {__file__}")
            return 1
        return 0
    args.readme.write_text(new)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
