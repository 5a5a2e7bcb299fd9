"""Rubble metrics, as the reference defines them and a few more, on plain arrays.

Heights are particle centres relative to the waterline, m (the reference's metrics are on centres,
"thereby removing diameter from the calculation"):

- z_max(t) = max_p z_p(t), z_min(t) = min_p z_p(t);
- sum |dz|(t) = sum_p |z_p(t) - z_max(0)|, z_max(0) the highest centre of the floating sheet.

Beyond the reference: broken bonds, fragments (connected components of intact bonds, a loose particle
being a fragment of one) and the largest fragment, the rubble pile height near the cone (the highest
particle top within ``zone`` metres of the cone's waterline circle, horizontally), and the rubble
volume (the solid volume of particles displaced by more than half a diameter from their level-sheet
height).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components


def z_max(z: ArrayLike) -> NDArray[np.float64]:
    """Highest centre per frame: ``z`` is ``(F, N)`` (or ``(N,)``), m."""
    return np.asarray(np.max(np.asarray(z, dtype=np.float64), axis=-1))


def z_min(z: ArrayLike) -> NDArray[np.float64]:
    """Lowest centre per frame, m."""
    return np.asarray(np.min(np.asarray(z, dtype=np.float64), axis=-1))


def sum_abs_dz(z: ArrayLike, z_max_0: float) -> NDArray[np.float64]:
    """sum_p |z_p - z_max(0)| per frame, m."""
    return np.asarray(np.abs(np.asarray(z, dtype=np.float64) - z_max_0).sum(axis=-1))


def broken_count(break_steps: ArrayLike, steps: ArrayLike) -> NDArray[np.int64]:
    """Bonds broken at or before each of ``steps``, from the steps at which bonds broke."""
    b = np.sort(np.asarray(break_steps, dtype=np.int64))
    return np.searchsorted(b, np.asarray(steps, dtype=np.int64), side="right").astype(np.int64)


def fragments(n_particles: int, pairs: ArrayLike, intact: ArrayLike) -> tuple[int, NDArray[np.int32]]:
    """Connected components of the intact bonds.

    ``pairs`` is ``(B, 2)`` particle indices (0-based), ``intact`` ``(B,)`` booleans. Returns the
    number of fragments and each particle's fragment label (labels ordered by first particle).
    """
    p = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    keep = np.asarray(intact, dtype=bool)
    p = p[keep]
    graph = coo_matrix((np.ones(len(p)), (p[:, 0], p[:, 1])), shape=(n_particles, n_particles))
    n, labels = connected_components(graph, directed=False)
    return int(n), labels.astype(np.int32)


def fragment_sizes(labels: ArrayLike) -> NDArray[np.int64]:
    """Particles per fragment, largest first."""
    counts = np.bincount(np.asarray(labels, dtype=np.int64))
    return np.sort(counts[counts > 0])[::-1]


def pile_height(
    positions: ArrayLike, radius_m: float, cone_xy: tuple[float, float], cone_radius_m: float, zone_m: float
) -> float:
    """Highest particle top, m above the waterline, within ``zone_m`` of the cone's waterline circle.

    ``positions`` is ``(N, 3)`` with z relative to the waterline.
    """
    p = np.asarray(positions, dtype=np.float64)
    rho = np.hypot(p[:, 0] - cone_xy[0], p[:, 1] - cone_xy[1])
    near = rho <= cone_radius_m + zone_m
    if not near.any():
        return float("nan")
    return float(p[near, 2].max() + radius_m)


def rubble_volume(z: ArrayLike, z_level: ArrayLike, diameter_m: float) -> float:
    """Solid volume, m^3, of particles more than d/2 above or below their level-sheet height."""
    dz = np.abs(np.asarray(z, dtype=np.float64) - np.asarray(z_level, dtype=np.float64))
    return float((dz > 0.5 * diameter_m).sum() * math.pi * diameter_m**3 / 6.0)
