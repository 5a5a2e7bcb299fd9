"""Readers of the text files a run leaves: LIGGGHTS custom dumps and the bond model's tables."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray


@dataclass
class DumpFrame:
    """One snapshot of a custom dump: its step and one array per column (rows sorted by id)."""

    step: int
    columns: dict[str, NDArray[np.float64]]

    def __getitem__(self, name: str) -> NDArray[np.float64]:
        return self.columns[name]


def _numbers(rows: list[str], ncols: int) -> NDArray[np.float64]:
    """``rows`` of ``ncols`` whitespace-separated numbers as an (n, ncols) array.

    numpy's C parser: several times faster than splitting in Python, and the same values (both
    round each number correctly). Raises ValueError on a word or a row of another length."""
    if not rows:
        return np.empty((0, ncols))
    data = np.loadtxt(rows, dtype=np.float64, ndmin=2, comments=None)
    if data.shape[1] != ncols:
        raise ValueError(f"expected {ncols} columns, found {data.shape[1]}")
    return data


def read_dump(path: Path) -> list[DumpFrame]:
    """All frames of a LIGGGHTS ``dump custom`` text file."""
    frames: list[DumpFrame] = []
    lines = path.read_text().splitlines()
    i = 0
    while i < len(lines):
        if not lines[i].startswith("ITEM: TIMESTEP"):
            i += 1
            continue
        step = int(lines[i + 1])
        natoms = int(lines[i + 3])
        header = lines[i + 8].split()
        if header[:2] != ["ITEM:", "ATOMS"]:
            raise ValueError(f"{path}: unexpected dump layout at line {i + 9}")
        names = header[2:]
        data = _numbers(lines[i + 9 : i + 9 + natoms], len(names))
        frames.append(DumpFrame(step, {n: data[:, k] for k, n in enumerate(names)}))
        i += 9 + natoms
    return frames


def read_table(path: Path) -> dict[str, NDArray[np.float64] | list[str]]:
    """A whitespace table with a header line (the driver's bond statistics and break events).

    Columns that are not numbers (the break criterion) come back as lists of strings.
    """
    lines = [ln for ln in path.read_text().splitlines() if ln.strip() and not ln.startswith("#")]
    if not lines:
        return {}
    names = lines[0].split()
    try:
        data = _numbers(lines[1:], len(names))
    except ValueError:  # a column of words (the break criterion): column by column
        pass
    else:
        return {name: data[:, k] for k, name in enumerate(names)}
    rows = [ln.split() for ln in lines[1:]]
    out: dict[str, NDArray[np.float64] | list[str]] = {}
    for k, name in enumerate(names):
        col = [r[k] for r in rows]
        try:
            out[name] = np.array(col, dtype=np.float64)
        except ValueError:
            out[name] = col
    return out
