"""A case's scene: the floating sheet, the cone at its start, the walls and the box.

Frames. The spec's frame has the waterline at z = 0. LIGGGHTS' ``fix buoyancy`` needs a positive water
level, so the deck's frame is the spec's frame shifted up by :data:`WATER_LEVEL_Z_M`; every height the
results report is relative to the waterline again. x: along the sheet, its front edge at x = 0, the
cone approaching from x < 0 and moving in +x; y: across, the cone axis at y = 0.

Placement. The sheet (HCP, :func:`engine.scene.hcp.hcp_sheet`) floats at the height where the
buoyancy of its spheres' submerged caps equals their weight (:func:`engine.physics.floating_offset`),
so it does not bounce at t = 0. The cone is placed so that the sphere nearest to it is
``sheet.gap_to_cone_m`` from its faces. Side walls stand half a particle diameter beyond the sheet's
sides and the far-end wall half a diameter beyond its far end; the front is open water.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh
from numpy.typing import NDArray
from scipy.optimize import brentq

from engine import physics
from engine.scene.cone import cone_mesh, signed_distance_cone, write_stl
from engine.scene.datafile import Box, write_granular_data
from engine.scene.hcp import hcp_sheet
from engine.spec import CaseSpec, Derived, derive

WATER_LEVEL_Z_M = 100.0
"""Height of the waterline in the deck's frame, m."""

HEADROOM_M = 20.0
"""Room above the cone's top for rubble, m (a particle leaving the box is lost and stops the run)."""


@dataclass
class Scene:
    """Everything the deck needs, in the deck's frame (m). ``positions`` is ``(N, 3)``."""

    spec: CaseSpec
    derived: Derived
    positions: NDArray[np.float64]
    cone: trimesh.Trimesh
    cone_axis_x_m: float
    side_walls_y_m: tuple[float, float]
    far_wall_x_m: float
    box: Box
    water_level_z_m: float = WATER_LEVEL_Z_M

    @property
    def n_particles(self) -> int:
        return int(self.positions.shape[0])

    @property
    def cone_top_radius_m(self) -> float:
        """Horizontal radius of the cone's top (its highest vertices around the axis), m."""
        v = np.asarray(self.cone.vertices)
        top = v[v[:, 2] >= v[:, 2].max() - 1e-9]
        return float(np.hypot(top[:, 0] - self.cone_axis_x_m, top[:, 1]).max())

    @property
    def initial_z_max_m(self) -> float:
        """Highest particle centre at t = 0, relative to the waterline (the reference's z_max^0)."""
        return float(self.positions[:, 2].max() - self.water_level_z_m)


def cone_axis_for_gap(
    mesh: trimesh.Trimesh, front: NDArray[np.float64], radius: float, gap: float, xtol_m: float = 1e-9
) -> float:
    """x of the cone axis (m) at which the nearest of the ``front`` sphere centres is radius + gap away
    from ``mesh`` (the cone in its local frame, moved along x), to within ``xtol_m``."""

    def clearance(ax: float) -> float:
        m = mesh.copy()
        m.apply_translation([ax, 0.0, 0.0])
        return float(signed_distance_cone(m, front).min() - radius - gap)

    far = float(front[:, 0].min() - mesh.bounds[1, 0] - 2.0 * radius - gap - 1.0)
    return float(brentq(clearance, far, float(front[:, 0].min()), xtol=xtol_m))


def build_scene(spec: CaseSpec) -> Scene:
    """Place the sheet, the cone and the walls for ``spec``."""
    der = derive(spec)
    s, c = spec.sheet, spec.cone
    d, r = der.diameter_m, der.radius_m
    rel = hcp_sheet(s.length_m, s.width_m, layers=s.layers, diameter_m=d, origin=(0.0, -s.width_m / 2, 0.0))
    # At its floating height (also without water, so a dry case starts from the same place).
    shift = physics.floating_offset(rel[:, 2], r, spec.particles.density_kg_m3, spec.water.density_kg_m3)
    pos = rel + np.array([0.0, 0.0, shift + WATER_LEVEL_Z_M])
    gap = spec.numerics.lattice_gap_d
    if gap > 0:
        # The lattice stretched about the sheet's middle (plan view and height): every neighbour
        # distance grows from d to d (1 + gap), the sheet stays centred in its footprint.
        mid = 0.5 * (pos.min(axis=0) + pos.max(axis=0))
        pos = mid + (pos - mid) * (1.0 + gap)
    if s.jitter_m > 0:
        # Horizontal only: the sheet stays at its floating height (bonds form at the jittered lengths).
        rng = np.random.default_rng(s.seed)
        pos[:, :2] += rng.uniform(-s.jitter_m, s.jitter_m, size=(pos.shape[0], 2))

    cone = cone_mesh(
        waterline_diameter_m=c.waterline_diameter_m,
        slope_deg=c.slope_deg,
        depth_below_m=c.depth_below_m,
        height_above_m=c.height_above_m,
        facets=c.facets,
        upper_slope_deg=c.upper_slope_deg,
        upper_start_height_m=c.upper_start_m if c.upper_slope_deg is not None else None,
        facet_facing_ice=c.meets == "facet",
    )
    cone.apply_translation([0.0, 0.0, WATER_LEVEL_Z_M])
    front = pos[pos[:, 0] < pos[:, 0].min() + 2.0 * d]
    ax = cone_axis_for_gap(cone, front, r, s.gap_to_cone_m)
    cone.apply_translation([ax, 0.0, 0.0])

    y_walls = (-s.width_m / 2 - 0.5 * d, s.width_m / 2 + 0.5 * d)
    x_far = s.length_m + 0.5 * d
    travel = spec.motion.cone_speed_m_s * spec.numerics.duration_s
    margin = 2.0 * d + 1.0
    # Behind the cone, room for ice that goes round it and is pushed out backwards between the cone and
    # the side walls (a T61 run to 100 s put a particle 13 m behind the cone's start by t = 39 s):
    # the sheet's length more.
    lo = np.array(
        [
            cone.bounds[0, 0] - margin - s.length_m,
            min(y_walls[0], cone.bounds[0, 1]) - margin,
            cone.bounds[0, 2] - margin,
        ]
    )
    hi = np.array(
        [
            max(x_far, cone.bounds[1, 0] + travel) + margin,
            max(y_walls[1], cone.bounds[1, 1]) + margin,
            cone.bounds[1, 2] + HEADROOM_M,
        ]
    )
    box: Box = ((float(lo[0]), float(hi[0])), (float(lo[1]), float(hi[1])), (float(lo[2]), float(hi[2])))
    return Scene(spec, der, pos, cone, ax, y_walls, x_far, box)


@dataclass(frozen=True)
class SceneFiles:
    data: Path
    stl: Path


def write_scene(scene: Scene, folder: Path) -> SceneFiles:
    """Write the particles (``particles.data``) and the cone (``cone.stl``, deck frame) into ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    der, sheet = scene.derived, scene.spec.sheet
    data = write_granular_data(
        folder / "particles.data",
        scene.positions,
        der.diameter_m,
        scene.spec.particles.density_kg_m3,
        scene.box,
        types=1,
        n_atom_types=2,
        title=f"rubble {scene.spec.name}: {sheet.layers}-layer HCP sheet, d = {der.diameter_m:.6g} m",
    )
    stl = write_stl(scene.cone, folder / "cone.stl")
    return SceneFiles(data, stl)


def estimated_bonds(scene: Scene) -> int:
    """Bonds that will form (pairs closer than cutoff (r_i + r_j)); 0 when bonds are off."""
    if not scene.spec.bonds.enabled:
        return 0
    from scipy.spatial import cKDTree

    return len(cKDTree(scene.positions).query_pairs(scene.spec.bonds.cutoff * scene.derived.diameter_m))


def sheet_particle_count(spec: CaseSpec) -> int:
    """Particles the sheet of ``spec`` holds (without building the scene)."""
    d = derive(spec).diameter_m
    return int(
        hcp_sheet(spec.sheet.length_m, spec.sheet.width_m, layers=spec.sheet.layers, diameter_m=d).shape[0]
    )


def cone_waterline_circumradius(spec: CaseSpec) -> float:
    """Radius, m, of the circle through the cone's edges at the waterline."""
    return spec.cone.waterline_diameter_m / (2.0 * math.cos(math.pi / spec.cone.facets))
