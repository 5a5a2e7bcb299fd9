"""Faceted conical bridge-pier meshes (upward-breaking cones) for LIGGGHTS ``fix mesh/surface``.

Local frame (metres): the cone axis is the ``z`` axis, the waterline is ``z = 0``, ``z`` points up.
The ice sheet lies on the ``+x`` side of the cone (the cone moves in ``+x`` into the ice), so the part of
the cone that meets the ice first is the one facing ``+x``.

Interpretation of the parameters (the reference study gives only "diameter at waterline ~14 m",
"slope 52 deg (78 deg near the top)", "4 m below, 11 m above the waterline", "12 facets"):

* **Upward-sloping**: the radius shrinks with height, so the ice is pushed *up* the face and fails in
  flexure (an "upward-breaking" cone, as on the Confederation Bridge).
* **Slope** ``alpha`` is measured from the horizontal, on the facets: every side facet is a planar
  trapezoid whose steepest line rises at ``alpha`` (its outward normal is tilted ``alpha`` from the
  vertical). The edges between facets, being further out, are slightly less steep:
  ``tan(alpha_edge) = tan(alpha) * cos(pi / facets)``.
* **Waterline diameter** ``D`` is the width across flats at ``z = 0``: the facets are tangent to the
  circle of diameter ``D`` (apothem ``D/2``); the vertices lie on the circumscribed circle of radius
  ``D / (2 cos(pi / facets))``.
* **Two slopes** (optional): ``slope_deg`` applies from the bottom up to ``upper_start_height_m``,
  ``upper_slope_deg`` (steeper, e.g. 78 deg) above it. The study gives no height for the knee;
  :data:`CONFEDERATION_UPPER_START_M` (4 m, where the 52 deg part narrows to ~8 m across) is an
  assumption.
* **Clipping**: if the apothem would reach ``min_top_radius_m`` below the requested top, the cone is cut
  there (the slope is kept, the height is reduced) and closed with a small flat top. E.g. a single-slope
  52 deg cone of ``D = 14 m`` comes to a point 5.47 m above the waterline.
* **Orientation**: by default a vertex edge (the join of two facets) points at the ice (``+x``);
  ``facet_facing_ice=True`` rotates the cone by ``pi / facets`` so the centre of a facet faces ``+x``.
* The mesh is closed (flat bottom and top caps as triangle fans), watertight, with outward normals.

The actual geometry is recorded in ``mesh.metadata["cone"]`` (see :func:`cone_mesh`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

CONFEDERATION_WATERLINE_DIAMETER_M: float = 14.0
CONFEDERATION_SLOPE_DEG: float = 52.0
CONFEDERATION_UPPER_SLOPE_DEG: float = 78.0
CONFEDERATION_UPPER_START_M: float = 4.0
"""Assumed height (m above the waterline) of the 52->78 deg knee; not given by the study."""


def _apothem_profile(
    waterline_diameter_m: float,
    slope_deg: float,
    depth_below_m: float,
    height_above_m: float,
    upper_slope_deg: float | None,
    upper_start_height_m: float | None,
    min_top_radius_m: float,
) -> tuple[list[tuple[float, float]], bool]:
    """Profile of the cone as ``[(z, apothem), ...]`` from bottom to top (m), and whether it was clipped."""
    a0 = 0.5 * waterline_diameter_m
    cot_lo = 1.0 / math.tan(math.radians(slope_deg))

    def lower(z: float) -> float:
        return a0 - z * cot_lo

    profile: list[tuple[float, float]] = [(-depth_below_m, lower(-depth_below_m))]
    segments: list[tuple[float, float, float]] = []  # (z_start, apothem_start, cot) going up
    if upper_slope_deg is not None:
        z_knee = CONFEDERATION_UPPER_START_M if upper_start_height_m is None else upper_start_height_m
        if not -depth_below_m < z_knee < height_above_m:
            raise ValueError("upper_start_height_m must lie between the bottom and the top of the cone")
        cot_up = 1.0 / math.tan(math.radians(upper_slope_deg))
        segments.append((-depth_below_m, lower(-depth_below_m), cot_lo))
        segments.append((z_knee, lower(z_knee), cot_up))
    else:
        segments.append((-depth_below_m, lower(-depth_below_m), cot_lo))

    clipped = False
    z_top = height_above_m
    for idx, (zs, a_s, cot) in enumerate(segments):
        z_end = segments[idx + 1][0] if idx + 1 < len(segments) else z_top
        a_end = a_s - (z_end - zs) * cot
        if a_end <= min_top_radius_m:
            # cut where the apothem reaches the minimum top radius
            z_cut = zs + (a_s - min_top_radius_m) / cot
            if z_cut <= zs:
                raise ValueError("cone too narrow: the bottom is already at the minimum top radius")
            profile.append((z_cut, min_top_radius_m))
            clipped = True
            break
        if idx + 1 < len(segments):
            profile.append((z_end, a_end))
        else:
            profile.append((z_top, a_end))
    return profile, clipped


def cone_mesh(
    waterline_diameter_m: float = CONFEDERATION_WATERLINE_DIAMETER_M,
    slope_deg: float = CONFEDERATION_SLOPE_DEG,
    depth_below_m: float = 4.0,
    height_above_m: float = 11.0,
    facets: int = 12,
    upper_slope_deg: float | None = None,
    upper_start_height_m: float | None = None,
    facet_facing_ice: bool = False,
    min_top_radius_m: float = 0.25,
) -> trimesh.Trimesh:
    """Closed, faceted, upward-sloping cone (see the module docstring for the conventions).

    Args:
        waterline_diameter_m: width across flats at the waterline ``z = 0`` (m).
        slope_deg: facet slope from the horizontal (deg, 0 < slope < 90) of the (lower) cone.
        depth_below_m: depth of the flat bottom below the waterline (m, >= 0).
        height_above_m: height of the flat top above the waterline (m, > 0), unless clipped.
        facets: number of side facets (>= 3).
        upper_slope_deg: slope (deg) of an optional steeper upper part, or ``None`` for one slope.
        upper_start_height_m: height (m above the waterline) where the upper slope starts; defaults to
            :data:`CONFEDERATION_UPPER_START_M` when ``upper_slope_deg`` is given.
        facet_facing_ice: if ``True`` a facet centre faces ``+x`` (the ice), else an edge does.
        min_top_radius_m: smallest allowed apothem of the top cap (m); the cone is cut lower if needed.

    Returns:
        A watertight :class:`trimesh.Trimesh` in the local frame, with ``metadata["cone"]`` holding
        ``profile`` (``[(z, apothem), ...]`` bottom to top, m), ``z_bottom``, ``z_top``, ``clipped``,
        ``facets``, ``slope_deg``, ``upper_slope_deg``, ``waterline_diameter_m``, ``rotation_rad``
        (angle of the first vertex from ``+x``).
    """
    if facets < 3:
        raise ValueError("facets must be >= 3")
    if not 0.0 < slope_deg < 90.0:
        raise ValueError("slope_deg must be in (0, 90)")
    if upper_slope_deg is not None and not 0.0 < upper_slope_deg < 90.0:
        raise ValueError("upper_slope_deg must be in (0, 90)")
    if waterline_diameter_m <= 0.0 or depth_below_m < 0.0 or height_above_m <= 0.0:
        raise ValueError("waterline_diameter_m and height_above_m must be > 0, depth_below_m >= 0")
    if min_top_radius_m <= 0.0:
        raise ValueError("min_top_radius_m must be > 0")

    profile, clipped = _apothem_profile(
        waterline_diameter_m,
        slope_deg,
        depth_below_m,
        height_above_m,
        upper_slope_deg,
        upper_start_height_m,
        min_top_radius_m,
    )

    n = facets
    half = math.pi / n
    # vertex angles: an edge at +x by default; a facet centre at +x when facet_facing_ice
    rotation = half if facet_facing_ice else 0.0
    theta = rotation + 2.0 * math.pi * np.arange(n) / n
    to_circum = 1.0 / math.cos(half)

    rings = []
    for z, apothem in profile:
        rc = apothem * to_circum
        rings.append(np.column_stack([rc * np.cos(theta), rc * np.sin(theta), np.full(n, z)]))
    verts = np.vstack(rings + [np.array([[0.0, 0.0, profile[0][0]], [0.0, 0.0, profile[-1][0]]])])
    bottom_c = len(verts) - 2
    top_c = len(verts) - 1

    faces: list[tuple[int, int, int]] = []
    for ring in range(len(profile) - 1):
        lo, hi = ring * n, (ring + 1) * n
        for k in range(n):
            k1 = (k + 1) % n
            # counter-clockwise seen from outside -> outward normals
            faces.append((lo + k, lo + k1, hi + k1))
            faces.append((lo + k, hi + k1, hi + k))
    top = (len(profile) - 1) * n
    for k in range(n):
        k1 = (k + 1) % n
        faces.append((bottom_c, k1, k))  # bottom cap, normal -z
        faces.append((top_c, top + k, top + k1))  # top cap, normal +z

    mesh = trimesh.Trimesh(vertices=verts, faces=np.asarray(faces, dtype=np.int64), process=True)
    if mesh.volume < 0.0:  # defensive: never expected with the winding above
        mesh.invert()
    meta: dict[str, Any] = {
        "profile": [(float(z), float(a)) for z, a in profile],
        "z_bottom": float(profile[0][0]),
        "z_top": float(profile[-1][0]),
        "clipped": clipped,
        "facets": n,
        "slope_deg": float(slope_deg),
        "upper_slope_deg": None if upper_slope_deg is None else float(upper_slope_deg),
        "waterline_diameter_m": float(waterline_diameter_m),
        "rotation_rad": rotation,
    }
    mesh.metadata["cone"] = meta
    return mesh


def confederation_cone(facets: int = 12, facet_facing_ice: bool = False) -> trimesh.Trimesh:
    """The study's 52/78 deg cone: D = 14 m, 4 m below and 11 m above the waterline (knee assumed)."""
    return cone_mesh(
        waterline_diameter_m=CONFEDERATION_WATERLINE_DIAMETER_M,
        slope_deg=CONFEDERATION_SLOPE_DEG,
        depth_below_m=4.0,
        height_above_m=11.0,
        facets=facets,
        upper_slope_deg=CONFEDERATION_UPPER_SLOPE_DEG,
        upper_start_height_m=CONFEDERATION_UPPER_START_M,
        facet_facing_ice=facet_facing_ice,
    )


def side_facet_slopes_deg(mesh: trimesh.Trimesh) -> np.ndarray:
    """Slope from the horizontal (deg) of every non-horizontal face, from its normal: ``acos(|n_z|)``.

    Args:
        mesh: a triangle mesh.

    Returns:
        ``(m,)`` array of slopes (deg) of the faces whose normal is not vertical.
    """
    nz = np.abs(mesh.face_normals[:, 2])
    side = nz < 1.0 - 1e-9
    return np.degrees(np.arccos(np.clip(nz[side], 0.0, 1.0)))


def write_stl(
    mesh: trimesh.Trimesh, path: str | Path, translate: tuple[float, float, float] | None = None
) -> Path:
    """Write ``mesh`` as an ASCII STL (the only STL flavour LIGGGHTS reads).

    Args:
        mesh: the mesh to write (not modified).
        path: output file path.
        translate: optional ``(dx, dy, dz)`` offset (m) applied to the written copy, e.g. to place the
            cone in the simulation frame; LIGGGHTS' ``fix mesh/surface ... move`` does the same.

    Returns:
        The path written.
    """
    out = Path(path)
    m = mesh.copy()
    if translate is not None:
        m.apply_translation(np.asarray(translate, dtype=np.float64))
    text = trimesh.exchange.stl.export_stl_ascii(m)
    out.write_text(text)
    return out


def _closest_on_triangles(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Closest points on triangles ``(a, b, c)`` to points ``p`` (``(k, 3)``, broadcast); Ericson's method."""
    ab, ac, ap = b - a, c - a, p - a
    d1 = np.einsum("ij,ij->i", ab, ap)
    d2 = np.einsum("ij,ij->i", ac, ap)
    bp = p - b
    d3 = np.einsum("ij,ij->i", ab, bp)
    d4 = np.einsum("ij,ij->i", ac, bp)
    cp = p - c
    d5 = np.einsum("ij,ij->i", ab, cp)
    d6 = np.einsum("ij,ij->i", ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = 1.0 / (va + vb + vc)
        v_in = vb * denom
        w_in = vc * denom
        out = a + ab * v_in[:, None] + ac * w_in[:, None]  # interior (face region)
        # edge regions
        t_ab = d1 / (d1 - d3)
        t_ac = d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    m_bc = (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0)
    out = np.where(m_bc[:, None], b + (c - b) * t_bc[:, None], out)
    m_ac = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
    out = np.where(m_ac[:, None], a + ac * t_ac[:, None], out)
    m_ab = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
    out = np.where(m_ab[:, None], a + ab * t_ab[:, None], out)
    # vertex regions
    out = np.where(((d6 >= 0) & (d5 <= d6))[:, None], c, out)
    out = np.where(((d3 >= 0) & (d4 <= d3))[:, None], b, out)
    out = np.where(((d1 <= 0) & (d2 <= 0))[:, None], a, out)
    return out


def distance_to_mesh(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """Euclidean distance (m) from each point to the surface of ``mesh`` (brute force, small meshes).

    Does not need trimesh's optional ``rtree`` dependency.

    Args:
        mesh: triangle mesh (a few hundred faces at most is intended).
        points: ``(N, 3)`` query points (m).

    Returns:
        ``(N,)`` unsigned distances (m).
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    tri = np.asarray(mesh.triangles, dtype=np.float64)
    best = np.full(p.shape[0], np.inf)
    for a, b, c in tri:
        q = _closest_on_triangles(p, a[None, :], b[None, :], c[None, :])
        best = np.minimum(best, np.linalg.norm(p - q, axis=1))
    return best


def _slab_planes(mesh: trimesh.Trimesh) -> list[tuple[np.ndarray, np.ndarray]]:
    """The planes ``(normals (k, 3), offsets (k,))`` of each slab of a stacked mesh: the part between
    two consecutive vertex heights, bounded by its side faces and the two horizontal planes."""
    levels = np.unique(np.round(mesh.vertices[:, 2], 9))
    normals = np.asarray(mesh.face_normals, dtype=np.float64)
    tri = np.asarray(mesh.triangles, dtype=np.float64)
    side = np.abs(normals[:, 2]) < 1.0 - 1e-9
    z_lo, z_hi = tri[:, :, 2].min(axis=1), tri[:, :, 2].max(axis=1)
    tol = 1e-7
    slabs, assigned = [], np.zeros(len(tri), dtype=bool)
    for z0, z1 in zip(levels[:-1], levels[1:], strict=True):
        sel = side & (z_lo >= z0 - tol) & (z_hi <= z1 + tol)
        assigned |= sel
        n = np.vstack([normals[sel], [[0.0, 0.0, -1.0], [0.0, 0.0, 1.0]]])
        o = np.concatenate([np.einsum("ij,ij->i", normals[sel], tri[sel, 0]), [-z0, z1]])
        slabs.append((n, o))
    if not assigned[side].all():
        raise ValueError("mesh is not a stack of slabs between its vertex heights (side faces span several)")
    return slabs


def signed_distance_cone(
    mesh: trimesh.Trimesh, points: np.ndarray, exact_within_m: float | None = None
) -> np.ndarray:
    """Signed distance (m) to a cone made by :func:`cone_mesh`: positive outside, negative inside.

    The cone need not be convex (a steeper upper part makes a waist); it is a stack of convex slabs,
    one between each two of its vertex heights, and that is all this needs. For each slab the largest
    signed distance to its planes is negative exactly inside it and never exceeds the true distance
    outside it; the smallest of these over the slabs says inside or outside and bounds the distance
    from below. The exact distance is the closest point over the mesh's triangles.

    Args:
        mesh: a watertight stacked mesh with outward normals, as :func:`cone_mesh` makes (moved or
            not).
        points: ``(N, 3)`` query points (m).
        exact_within_m: if given (>= 0), only distances up to this value are exact: a point whose
            bound exceeds it gets the bound (a value between ``exact_within_m`` and its true
            distance), so it still compares as farther; the triangle search is then made only for
            the points near the surface.

    Returns:
        ``(N,)`` signed distances (m).
    """
    if exact_within_m is not None and not exact_within_m >= 0.0:
        raise ValueError(f"exact_within_m must be >= 0, got {exact_within_m}")
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    bound = np.full(len(p), np.inf)
    for n, o in _slab_planes(mesh):
        bound = np.minimum(bound, (p @ n.T - o).max(axis=1))
    inside = bound < 0.0
    if exact_within_m is None:
        dist = distance_to_mesh(mesh, p)
    else:
        dist = bound.copy()
        near = bound <= exact_within_m
        dist[near] = distance_to_mesh(mesh, p[near])
    return np.where(inside, -dist, dist)
