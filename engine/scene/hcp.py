"""Hexagonal close packed (HCP) ice sheets of equal spheres.

Frame and conventions (all lengths in metres):

* ``x`` runs along the sheet length. The cone starts in front of the sheet at the ``x = origin_x`` end
  (i.e. it comes from ``-x``) and moves in ``+x`` into the ice; the far end of the sheet is at
  ``x = origin_x + length``.
* ``y`` runs across the sheet (its width), ``z`` points up.
* The footprint is the rectangle ``[ox, ox + length] x [oy, oy + width]``; every sphere lies *fully*
  inside it (centre +- r). The lattice is centred in the footprint so the slack is split evenly between
  the two sides of each direction (the sheet is symmetric about ``y = oy + width/2`` up to one row).
* The lowest layer's centres lie at ``z = oz``; layer ``k`` (0-based) is at ``oz + k * d * sqrt(2/3)``.

Packing: each layer is a triangular lattice with close-packed rows along ``x`` (neighbours in a row
``d`` apart, rows ``d*sqrt(3)/2`` apart in ``y``, odd rows shifted by ``d/2``). Layers stack ABAB: the
B layer is the A layer translated by ``(d/2, d*sqrt(3)/6, d*sqrt(2/3))`` so each B sphere sits in a
hollow of three A spheres. Touching neighbours are exactly ``d`` apart; an interior sphere has 6
neighbours in its own layer and 3 in each adjacent layer (12 in the middle layer of 3).

Thickness of a sheet with ``w`` layers: ``h = d * (1 + (w - 1) * sqrt(2/3))`` (outer surface to outer
surface), hence ``d = h / (1 + (w - 1) * sqrt(2/3))`` as in Table 2 of the reference study.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from engine import physics

LAYER_SPACING_FACTOR: float = math.sqrt(2.0 / 3.0)
"""Vertical centre-to-centre distance between HCP layers, in units of the diameter ``d``."""

ROW_SPACING_FACTOR: float = math.sqrt(3.0) / 2.0
"""In-layer distance between adjacent close-packed rows, in units of ``d``."""

_EPS: float = 1e-9  # relative tolerance (in units of d) for the "fully inside" test


def diameter_for_thickness(thickness_m: float, layers: int) -> float:
    """Sphere diameter (m) that makes a ``layers``-layer HCP sheet exactly ``thickness_m`` thick:
    ``d = h / (1 + (w - 1) sqrt(2/3))`` (reference Table 2; the formula lives in engine.physics)."""
    if thickness_m <= 0.0:
        raise ValueError(f"thickness_m must be > 0, got {thickness_m}")
    return physics.particle_diameter(thickness_m, layers)


def sheet_thickness(diameter_m: float, layers: int) -> float:
    """Thickness (m) of a ``layers``-layer HCP sheet of spheres of diameter ``diameter_m`` (m)."""
    if layers < 1:
        raise ValueError(f"layers must be >= 1, got {layers}")
    return physics.sheet_thickness(diameter_m, layers)


def _layer_points(
    length_m: float,
    width_m: float,
    d: float,
    shift_x: float,
    shift_y: float,
    rows_along: Literal["x", "y"],
) -> NDArray[np.float64]:
    """In-plane centres of one triangular layer fully inside ``[0, L] x [0, W]``.

    ``shift_x``/``shift_y`` translate the lattice (m) in the lattice's own frame (row direction, row
    normal). Returns an ``(n, 2)`` array of ``(x, y)`` in metres.
    """
    along, across = (length_m, width_m) if rows_along == "x" else (width_m, length_m)
    r = 0.5 * d
    dy = d * ROW_SPACING_FACTOR
    tol = _EPS * d
    # anchor the A lattice at (r, r): its first sphere touches both footprint edges
    shift_x += r
    shift_y += r
    # rows: j such that r <= shift_y + j*dy <= across - r
    j_lo = math.ceil((r - shift_y - tol) / dy)
    j_hi = math.floor((across - r - shift_y + tol) / dy)
    pts: list[NDArray[np.float64]] = []
    for j in range(j_lo, j_hi + 1):
        v = shift_y + j * dy
        u0 = shift_x + (j % 2) * 0.5 * d
        i_lo = math.ceil((r - u0 - tol) / d)
        i_hi = math.floor((along - r - u0 + tol) / d)
        if i_hi < i_lo:
            continue
        u = u0 + d * np.arange(i_lo, i_hi + 1, dtype=np.float64)
        pts.append(np.column_stack([u, np.full_like(u, v)]))
    if not pts:
        return np.empty((0, 2), dtype=np.float64)
    uv = np.vstack(pts)
    return uv if rows_along == "x" else uv[:, ::-1].copy()


def hcp_sheet(
    length_m: float,
    width_m: float,
    thickness_m: float | None = None,
    layers: int = 1,
    diameter_m: float | None = None,
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0),
    rows_along: Literal["x", "y"] = "x",
    centre: bool = True,
) -> NDArray[np.float64]:
    """Sphere centres of a level HCP ice sheet (ABAB stacking).

    Give ``diameter_m``, ``thickness_m`` or both. With only the thickness the diameter follows from
    :func:`diameter_for_thickness`; with both, the thickness is a check (the study rounds ``d``, e.g.
    0.38 m for a "~1 m" 3-layer sheet) and must agree with the diameter within 2 %.

    Args:
        length_m: footprint length along ``x`` (m), the cone's direction of travel.
        width_m: footprint width along ``y`` (m).
        thickness_m: nominal sheet thickness ``h`` (m), or ``None``.
        layers: number of particle layers ``w`` (>= 1).
        diameter_m: sphere diameter ``d`` (m), or ``None`` to derive it from ``thickness_m``.
        origin: ``(ox, oy, oz)`` (m): footprint corner in ``x``/``y``; centre height of the lowest layer.
        rows_along: direction of the close-packed rows, ``"x"`` (default) or ``"y"``.
        centre: centre the lattice inside the footprint (split the slack evenly), default ``True``.

    Returns:
        ``(N, 3)`` float64 array of centres ``(x, y, z)`` in metres, ordered layer by layer (lowest
        first), row by row, then along the row.

    Raises:
        ValueError: on non-positive sizes, ``layers < 1``, neither ``d`` nor ``h`` given, or ``d`` and
            ``h`` inconsistent.
    """
    if layers < 1:
        raise ValueError(f"layers must be >= 1, got {layers}")
    if length_m <= 0.0 or width_m <= 0.0:
        raise ValueError("length_m and width_m must be > 0")
    if diameter_m is None:
        if thickness_m is None:
            raise ValueError("give diameter_m or thickness_m")
        d = diameter_for_thickness(thickness_m, layers)
    else:
        d = float(diameter_m)
        if d <= 0.0:
            raise ValueError(f"diameter_m must be > 0, got {d}")
        if thickness_m is not None:
            h = sheet_thickness(d, layers)
            if abs(h - thickness_m) > 0.02 * thickness_m:
                raise ValueError(
                    f"diameter {d} m with {layers} layers gives thickness {h:.4f} m, "
                    f"not {thickness_m} m (use diameter_for_thickness)"
                )
    if d > min(length_m, width_m):
        raise ValueError("diameter larger than the footprint")

    dz = d * LAYER_SPACING_FACTOR
    b_shift = (0.5 * d, d * math.sqrt(3.0) / 6.0)  # B-layer translation in the lattice frame
    layers_xyz: list[NDArray[np.float64]] = []
    for k in range(layers):
        sx, sy = (0.0, 0.0) if k % 2 == 0 else b_shift
        uv = _layer_points(length_m, width_m, d, sx, sy, rows_along)
        z = np.full((uv.shape[0], 1), k * dz)
        layers_xyz.append(np.hstack([uv, z]))
    xyz = np.vstack(layers_xyz)

    if centre and xyz.shape[0] > 0:
        r = 0.5 * d
        for axis, extent in ((0, length_m), (1, width_m)):
            lo = xyz[:, axis].min() - r
            hi = xyz[:, axis].max() + r
            xyz[:, axis] += 0.5 * (extent - (hi - lo)) - lo
    xyz += np.asarray(origin, dtype=np.float64)
    return xyz
