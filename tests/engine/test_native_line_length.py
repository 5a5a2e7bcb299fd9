"""The native plugin's C++ sources keep to the line length the Python code keeps to (ruff: 110)."""

from __future__ import annotations

from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
NATIVE_SRC = REPO / "engine" / "native" / "src"
MAX_LINE = 110


def test_no_native_source_line_is_longer_than_110_characters() -> None:
    sources = sorted(p for p in NATIVE_SRC.rglob("*") if p.is_file() and p.suffix in (".h", ".cpp"))
    assert sources, f"no *.h or *.cpp under {NATIVE_SRC}"
    too_long = [
        f"{p.relative_to(REPO)}:{n}: {len(line)} characters"
        for p in sources
        for n, line in enumerate(p.read_text(encoding="utf-8").splitlines(), start=1)
        if len(line) > MAX_LINE
    ]
    assert not too_long, f"lines longer than {MAX_LINE} characters:\n" + "\n".join(too_long)
