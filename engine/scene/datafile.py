"""LIGGGHTS data files for ``atom_style granular`` (alias of ``sphere``), read by ``read_data``.

Format (LIGGGHTS 3.8 ``read_data``; checked by running ``liggghts`` on the output)::

    <comment line, always skipped>

    N atoms
    T atom types
    xlo xhi xlo xhi
    ylo yhi ylo yhi
    zlo zhi zlo zhi

    Atoms

    atom-ID atom-type diameter density x y z

    Velocities

    atom-ID vx vy vz wx wy wz

Units follow the deck's ``units`` command (SI here: m, kg/m^3, m/s, rad/s). Mass is
``density * pi d^3 / 6``. Keyword lines must be spelled exactly (one space in ``xlo xhi``; the
section names are capitalised). With ``boundary f`` every coordinate must satisfy ``lo <= x < hi``
(strictly below ``hi``), so :func:`box_around` adds a margin.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

Box = tuple[tuple[float, float], tuple[float, float], tuple[float, float]]
"""``((xlo, xhi), (ylo, yhi), (zlo, zhi))`` in metres."""


def box_around(
    points: ArrayLike, radius: float | ArrayLike = 0.0, margin: float | Sequence[float] = 1.0
) -> Box:
    """Axis-aligned box enclosing spheres, grown by ``margin`` (m) on every side.

    Args:
        points: ``(N, 3)`` centres (m).
        radius: sphere radius (m), scalar or ``(N,)``.
        margin: extra space (m) on each side, scalar or ``(3,)`` per axis.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    r = np.broadcast_to(np.asarray(radius, dtype=np.float64), (p.shape[0],))
    m = np.broadcast_to(np.asarray(margin, dtype=np.float64), (3,))
    lo = (p - r[:, None]).min(axis=0) - m
    hi = (p + r[:, None]).max(axis=0) + m
    return (
        (float(lo[0]), float(hi[0])),
        (float(lo[1]), float(hi[1])),
        (float(lo[2]), float(hi[2])),
    )


def write_granular_data(
    path: str | Path,
    positions: ArrayLike,
    diameters: float | ArrayLike,
    densities: float | ArrayLike,
    box: Box,
    types: int | ArrayLike = 1,
    n_atom_types: int = 2,
    velocities: ArrayLike | None = None,
    omegas: ArrayLike | None = None,
    ids: ArrayLike | None = None,
    title: str = "rubble ice sheet (atom_style granular)",
) -> Path:
    """Write a LIGGGHTS ``read_data`` file for ``atom_style granular``.

    Args:
        path: output file.
        positions: ``(N, 3)`` centres (m).
        diameters: sphere diameter(s) (m), scalar or ``(N,)``.
        densities: particle density(ies) (kg/m^3), scalar or ``(N,)``.
        box: ``((xlo, xhi), (ylo, yhi), (zlo, zhi))`` (m); all centres must lie in ``[lo, hi)``.
        types: atom type(s) (1-based), scalar or ``(N,)``.
        n_atom_types: number of atom types declared (>= the largest type; also covers mesh/wall types
            such as the cone's type 2 that no atom carries).
        velocities: optional ``(N, 3)`` translational velocities (m/s); writes a ``Velocities`` section.
        omegas: optional ``(N, 3)`` angular velocities (rad/s); zeros if only ``velocities`` is given.
        ids: optional ``(N,)`` unique positive atom IDs, default ``1..N``.
        title: first (comment) line.

    Returns:
        The path written.

    Raises:
        ValueError: on inconsistent shapes, bad types, or atoms outside the box.
    """
    p = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    n = p.shape[0]
    diam = np.broadcast_to(np.asarray(diameters, dtype=np.float64), (n,))
    dens = np.broadcast_to(np.asarray(densities, dtype=np.float64), (n,))
    typ = np.broadcast_to(np.asarray(types, dtype=np.int64), (n,))
    aid = np.arange(1, n + 1, dtype=np.int64) if ids is None else np.asarray(ids, dtype=np.int64).reshape(n)

    if n and (typ.min() < 1 or typ.max() > n_atom_types):
        raise ValueError(f"atom types must lie in 1..{n_atom_types}")
    if n and (aid.min() < 1 or np.unique(aid).size != n):
        raise ValueError("atom ids must be unique and positive")
    if np.any(diam <= 0.0) or np.any(dens <= 0.0):
        raise ValueError("diameters and densities must be > 0")
    lo = np.array([b[0] for b in box])
    hi = np.array([b[1] for b in box])
    if np.any(hi <= lo):
        raise ValueError(f"empty box {box}")
    if n and (np.any(p < lo) or np.any(p >= hi)):
        raise ValueError("atoms outside the box [lo, hi)")

    lines = [title.replace("\n", " "), ""]
    lines.append(f"{n} atoms")
    lines.append(f"{n_atom_types} atom types")
    for (a, b), name in zip(box, ("x", "y", "z")):
        lines.append(f"{a:.17g} {b:.17g} {name}lo {name}hi")
    lines += ["", "Atoms", ""]
    for i in range(n):
        lines.append(
            f"{aid[i]} {typ[i]} {diam[i]:.17g} {dens[i]:.17g} {p[i, 0]:.17g} {p[i, 1]:.17g} {p[i, 2]:.17g}"
        )
    if velocities is not None or omegas is not None:
        v = np.zeros((n, 3)) if velocities is None else np.asarray(velocities, dtype=np.float64).reshape(n, 3)
        w = np.zeros((n, 3)) if omegas is None else np.asarray(omegas, dtype=np.float64).reshape(n, 3)
        lines += ["", "Velocities", ""]
        for i in range(n):
            vals = " ".join(f"{x:.17g}" for x in (*v[i], *w[i]))
            lines.append(f"{aid[i]} {vals}")
    out = Path(path)
    out.write_text("\n".join(lines) + "\n")
    return out


def read_granular_data(path: str | Path) -> dict[str, NDArray[np.float64] | NDArray[np.int64]]:
    """Parse a file written by :func:`write_granular_data` (``Atoms`` and optional ``Velocities``).

    Returns:
        Dict with ``ids`` ``(N,)``, ``types`` ``(N,)``, ``diameters`` ``(N,)`` (m), ``densities`` ``(N,)``
        (kg/m^3), ``positions`` ``(N, 3)`` (m), ``box`` ``(3, 2)`` (m) and, if present, ``velocities``
        ``(N, 3)`` (m/s) and ``omegas`` ``(N, 3)`` (rad/s), in the order of the ``Atoms`` section.
    """
    text = Path(path).read_text().splitlines()
    n = 0
    box = np.zeros((3, 2))
    sections: dict[str, list[str]] = {}
    current: str | None = None
    for raw in text[1:]:
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        if line in ("Atoms", "Velocities"):
            current = line
            sections[current] = []
            continue
        if current is None:
            if line.endswith(" atoms"):
                n = int(line.split()[0])
            for k, name in enumerate(("x", "y", "z")):
                if line.endswith(f"{name}lo {name}hi"):
                    box[k] = [float(v) for v in line.split()[:2]]
        else:
            sections[current].append(line)
    atoms = np.array([s.split() for s in sections.get("Atoms", [])], dtype=np.float64).reshape(-1, 7)
    if atoms.shape[0] != n:
        raise ValueError(f"header says {n} atoms, Atoms section has {atoms.shape[0]}")
    out: dict[str, NDArray[np.float64] | NDArray[np.int64]] = {
        "ids": atoms[:, 0].astype(np.int64),
        "types": atoms[:, 1].astype(np.int64),
        "diameters": atoms[:, 2],
        "densities": atoms[:, 3],
        "positions": atoms[:, 4:7],
        "box": box,
    }
    if "Velocities" in sections:
        vel = np.array([s.split() for s in sections["Velocities"]], dtype=np.float64).reshape(-1, 7)
        order = {int(i): k for k, i in enumerate(vel[:, 0])}
        idx = np.array([order[int(i)] for i in out["ids"]])
        out["velocities"] = vel[idx, 1:4]
        out["omegas"] = vel[idx, 4:7]
    return out
