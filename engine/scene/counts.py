"""How many particles and bonds a case's sheet has, without building it.

The service refuses a case by its size before anything is made (a 2 km sheet has billions of
particles), so the counts must cost the same for any sheet: microseconds, kilobytes.

Particles. :func:`engine.scene.hcp.hcp_sheet` lays each layer as rows of a triangular lattice; a
row's particle count depends only on the parity of its index (odd rows start half a diameter further
along), so a layer holds ``n_even_rows * n_even + n_odd_rows * n_odd`` particles: the same bounds as
the lattice itself, in closed form.

Bonds. Bonds join pairs closer than ``cutoff (r_i + r_j)``. Lengthening the sheet by one diameter
adds one particle to every row; widening it by two row spacings adds one even and one odd row; the
lattice is otherwise unchanged. For a sheet larger than a few bond reaches in each direction the
count of pairs is therefore exactly bilinear in those two numbers of periods, B(i, j) = B00 + a i + b j
+ c i j, so four small patches of the same lattice with the same edges fix it. Jitter (at most 1e-4
of a diameter) is left out: it moves no pair across the cutoff except in a lattice built exactly at
the cutoff, where the estimate may differ from the built scene by the pairs that sit on it.
"""

from __future__ import annotations

import math

from engine.scene.hcp import ROW_SPACING_FACTOR, hcp_sheet
from engine.spec import CaseSpec, derive

_EPS = 1e-9  # as engine.scene.hcp: the "fully inside" tolerance, in diameters
_PATCH_PERIODS = 4  # a patch spans at least this many periods beyond the bond reach each way


def _count_in(lo_m: float, hi_m: float, start_m: float, step_m: float, tol_m: float) -> int:
    """How many of start + k step (k integer) lie in [lo - tol, hi + tol]."""
    k_lo = math.ceil((lo_m - start_m - tol_m) / step_m)
    k_hi = math.floor((hi_m - start_m + tol_m) / step_m)
    return max(0, k_hi - k_lo + 1)


def _rows_of_parity(j_lo: int, j_hi: int, parity: int) -> int:
    """How many j in [j_lo, j_hi] have j % 2 == parity."""
    if j_hi < j_lo:
        return 0
    first = j_lo if j_lo % 2 == parity else j_lo + 1
    return 0 if first > j_hi else (j_hi - first) // 2 + 1


def layer_particle_count(length_m: float, width_m: float, d: float, shift_x: float, shift_y: float) -> int:
    """Particles of one layer of :func:`engine.scene.hcp._layer_points` (rows along x), lengths in m."""
    r, tol = 0.5 * d, _EPS * d
    dy = d * ROW_SPACING_FACTOR
    sy = shift_y + r
    j_lo = math.ceil((r - sy - tol) / dy)
    j_hi = math.floor((width_m - r - sy + tol) / dy)
    total = 0
    for parity in (0, 1):
        rows = _rows_of_parity(j_lo, j_hi, parity)
        if rows:
            u0 = shift_x + r + parity * 0.5 * d
            total += rows * _count_in(r, length_m - r, u0, d, tol)
    return total


def _b_shift(d: float) -> tuple[float, float]:
    return 0.5 * d, d * math.sqrt(3.0) / 6.0  # as engine.scene.hcp.hcp_sheet's B layer


def sheet_particle_count(length_m: float, width_m: float, layers: int, d: float) -> int:
    """Particles of ``hcp_sheet(length_m, width_m, layers=layers, diameter_m=d)``, in O(layers)."""
    total = 0
    for k in range(layers):
        sx, sy = (0.0, 0.0) if k % 2 == 0 else _b_shift(d)
        total += layer_particle_count(length_m, width_m, d, sx, sy)
    return total


def _pairs(length_m: float, width_m: float, layers: int, d: float, cutoff: float, gap: float) -> int:
    """Bonded pairs of a built (small) sheet, as the scene's lattice forms them."""
    from scipy.spatial import cKDTree

    xyz = hcp_sheet(length_m, width_m, layers=layers, diameter_m=d)
    if xyz.shape[0] < 2:
        return 0
    return len(cKDTree(xyz * (1.0 + gap)).query_pairs(cutoff * d))


def sheet_bond_count(
    length_m: float, width_m: float, layers: int, d: float, cutoff: float, gap: float = 0.0
) -> int:
    """Bonds of the sheet: pairs closer than ``cutoff d`` (the lattice stretched by ``1 + gap``), from
    four patches of at most a few hundred particles and the bilinear law of the module's docstring."""
    period_x, period_y = d, 2.0 * d * ROW_SPACING_FACTOR
    reach = cutoff * d * (1.0 + gap) + d
    keep_x = math.ceil(reach / period_x) + _PATCH_PERIODS
    keep_y = math.ceil(reach / period_y) + _PATCH_PERIODS
    # i, j: whole periods taken off the real sheet, leaving patches of keep_x, keep_y periods or the
    # sheet itself where it is small already
    i = max(0, int((length_m - keep_x * period_x) // period_x))
    j = max(0, int((width_m - keep_y * period_y) // period_y))
    if i == 0 and j == 0:
        return _pairs(length_m, width_m, layers, d, cutoff, gap)
    lx, wy = length_m - i * period_x, width_m - j * period_y
    b00 = _pairs(lx, wy, layers, d, cutoff, gap)
    b10 = _pairs(lx + period_x, wy, layers, d, cutoff, gap)
    b01 = _pairs(lx, wy + period_y, layers, d, cutoff, gap)
    b11 = _pairs(lx + period_x, wy + period_y, layers, d, cutoff, gap)
    return b00 + i * (b10 - b00) + j * (b01 - b00) + i * j * (b11 - b10 - b01 + b00)


def case_counts(spec: CaseSpec) -> tuple[int, int]:
    """(particles, bonds) of the case's sheet; bonds 0 when bonds are off."""
    s = spec.sheet
    d = derive(spec).diameter_m
    particles = sheet_particle_count(s.length_m, s.width_m, s.layers, d)
    if not spec.bonds.enabled or particles == 0:
        return particles, 0
    bonds = sheet_bond_count(
        s.length_m, s.width_m, s.layers, d, spec.bonds.cutoff, spec.numerics.lattice_gap_d
    )
    return particles, bonds
