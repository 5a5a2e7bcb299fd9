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

End. A run goes for ``numerics.duration_s`` or, if sooner, until the cone's front comes within
:data:`FAR_WALL_MARGIN_D` particle diameters of the far-end wall (:class:`RunEnd`): the scene's
``derived.steps`` is that run's step count.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import trimesh
from numpy.typing import NDArray
from scipy.optimize import brentq

from engine import physics
from engine.scene.cone import cone_mesh, signed_distance_cone, write_stl
from engine.scene.counts import case_counts
from engine.scene.datafile import Box, write_granular_data
from engine.scene.hcp import ROW_SPACING_FACTOR, hcp_sheet
from engine.spec import CaseSpec, Derived, derive

WATER_LEVEL_Z_M = 100.0
"""Height of the waterline in the deck's frame, m."""

HEADROOM_M = 20.0
"""Room above the cone's top for rubble, m (a particle leaving the box is lost and stops the run)."""

FAR_WALL_MARGIN_D = 2.0
"""A run ends when the cone's front, at the ice's underside, is this many particle diameters from the
far-end wall. Closer, the ice left between a cone driven at constant speed and a rigid wall has nowhere
to go: it is crushed and flung out at speeds no physics in the scene gives, and the guards stop the run
as a numerical instability whatever the time step (T61 on a 20 m sheet: at t = 42.5 s with half the
auto time step, its waterline front 0.2 m from the wall)."""


@dataclass(frozen=True)
class RunEnd:
    """How long a case's run goes, s: the spec's duration or, if sooner, until the cone's front at the
    ice's underside is :data:`FAR_WALL_MARGIN_D` particle diameters from the far-end wall.

    ``far_wall_s`` is ``math.inf`` where the cone cannot get that far within the spec's duration (then
    it is not computed). ``steps`` is the run's step count at ``dt_s``: the spec's, or as many whole
    steps as fit before ``far_wall_s`` (the cone never passes the margin).
    """

    requested_s: float
    far_wall_s: float
    dt_s: float
    steps: int

    @property
    def at_far_wall(self) -> bool:
        """Whether the run ends where the cone reaches the far end of the sheet (before the spec's end)."""
        return self.far_wall_s < self.requested_s

    @property
    def duration_s(self) -> float:
        """The simulated time the run ends at, s (its last step)."""
        return self.steps * self.dt_s

    def note(self) -> str | None:
        """One line for a run that ends at the far end of the sheet; None for one that runs its full time."""
        if not self.at_far_wall:
            return None
        return (
            f"the cone reached the far end of the sheet at t = {self.duration_s:.4g} s (its front "
            f"{FAR_WALL_MARGIN_D:g} particle diameters from the far-end wall); the run ended there, "
            f"not at the {self.requested_s:g} s asked for"
        )


def _run_end(spec: CaseSpec, der: Derived, far_wall_s: float) -> RunEnd:
    requested = spec.numerics.duration_s
    if far_wall_s < requested:
        # whole steps, none past the margin (1e-9: a time that is a whole number of steps); at least one
        steps = max(1, math.floor(far_wall_s / der.dt_s + 1e-9))
        return RunEnd(requested, far_wall_s, der.dt_s, min(steps, der.steps))
    return RunEnd(requested, far_wall_s, der.dt_s, der.steps)


def _far_wall_reachable(spec: CaseSpec, der: Derived) -> bool:
    """False where the cone surely stays short of the margin within the spec's duration (no scene
    needed). The sheet's first spheres are within d of x = 0 and the far-end wall at length + d/2;
    the cone's front at the ice's underside leads the face it touches them with by less than the
    sheet's thickness and a diameter along the slope."""
    d = der.diameter_m
    lead = (spec.sheet.thickness_m + d) / math.tan(math.radians(spec.cone.slope_deg))
    travel = spec.motion.cone_speed_m_s * spec.numerics.duration_s
    return travel > spec.sheet.length_m - (FAR_WALL_MARGIN_D + 1.0) * d - lead


def run_end(spec: CaseSpec) -> RunEnd:
    """How long the run of ``spec`` goes, at the same small cost for any sheet (milliseconds; where the
    cone may reach the far end, a piece of the sheet and the cone are placed). :func:`build_scene` takes
    its step count from here, so the validation, an estimate and the run agree."""
    der = derive(spec)
    if not _far_wall_reachable(spec, der):
        return _run_end(spec, der, math.inf)
    x_far = spec.sheet.length_m + 0.5 * der.diameter_m  # as build_scene's far-end wall
    front = _start_front(spec, der)
    return _run_end(
        spec, der, (x_far - FAR_WALL_MARGIN_D * der.diameter_m - front) / spec.motion.cone_speed_m_s
    )


def _cone_outline(mesh: trimesh.Trimesh, z_m: float) -> NDArray[np.float64]:
    """Points ``(n, 2)`` (x, y) of ``mesh`` at heights z >= ``z_m``: its vertices there and where its
    edges cross that height (the cone's horizontal extent above it is theirs)."""
    v = np.asarray(mesh.vertices)
    pts = [v[v[:, 2] >= z_m, :2]]
    e = np.asarray(mesh.edges_unique)
    a, b = v[e[:, 0]], v[e[:, 1]]
    cross = (a[:, 2] - z_m) * (b[:, 2] - z_m) < 0
    if cross.any():
        a, b = a[cross], b[cross]
        f = (z_m - a[:, 2]) / (b[:, 2] - a[:, 2])
        pts.append(a[:, :2] + f[:, None] * (b[:, :2] - a[:, :2]))
    return np.vstack(pts)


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
    cone_front_x_m: float
    """Foremost x of the cone at t = 0 at and above the ice's underside, m (it moves at the cone speed)."""
    cone_half_width_m: float
    """Largest |y| of the cone at and above the ice's underside, m."""
    end: RunEnd
    """How long the run goes; ``derived.steps`` is its step count."""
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


def _sheet(
    spec: CaseSpec, der: Derived, length_m: float, width_m: float, jitter: bool = True
) -> NDArray[np.float64]:
    """The sheet's sphere centres (deck frame, m) for a ``length_m`` x ``width_m`` footprint."""
    s = spec.sheet
    d, r = der.diameter_m, der.radius_m
    rel = hcp_sheet(length_m, width_m, layers=s.layers, diameter_m=d, origin=(0.0, -width_m / 2, 0.0))
    # At its floating height (also without water, so a dry case starts from the same place).
    shift = physics.floating_offset(rel[:, 2], r, spec.particles.density_kg_m3, spec.water.density_kg_m3)
    pos = rel + np.array([0.0, 0.0, shift + WATER_LEVEL_Z_M])
    gap = spec.numerics.lattice_gap_d
    if gap > 0:
        # The lattice stretched about the sheet's middle (plan view and height): every neighbour
        # distance grows from d to d (1 + gap), the sheet stays centred in its footprint. (The
        # footprint's middle in x: a piece of the sheet, :func:`_start_front`, stretches as the sheet.)
        mid = 0.5 * (pos.min(axis=0) + pos.max(axis=0))
        if length_m != s.length_m:
            mid[0] = 0.5 * s.length_m
        pos = mid + (pos - mid) * (1.0 + gap)
    if jitter and s.jitter_m > 0:
        # Horizontal only: the sheet stays at its floating height (bonds form at the jittered lengths).
        rng = np.random.default_rng(s.seed)
        pos[:, :2] += rng.uniform(-s.jitter_m, s.jitter_m, size=(pos.shape[0], 2))
    return pos


def _placed_cone(spec: CaseSpec, pos: NDArray[np.float64], d: float) -> tuple[trimesh.Trimesh, float]:
    """The cone (deck frame) moved to its start in front of the sheet ``pos``, and its axis x, m."""
    c = spec.cone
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
    ax = cone_axis_for_gap(cone, front, 0.5 * d, spec.sheet.gap_to_cone_m)
    cone.apply_translation([ax, 0.0, 0.0])
    return cone, ax


def _start_front(spec: CaseSpec, der: Derived) -> float:
    """x, m, of the cone's front at the ice's underside at t = 0 (deck frame), from a piece of the
    sheet, so the run's end costs the same for any sheet: whole diameters shorter and whole 4-row
    periods narrower, its rows near the cone are the sheet's own (engine/scene/counts.py has the
    lattice's periods), and it stands wider than the cone. Without the jitter (at most 1e-4 d)."""
    s, c = spec.sheet, spec.cone
    d = der.diameter_m
    # the cone's widest radius: at its bottom, on a vertex
    apothem = c.waterline_diameter_m / 2 + c.depth_below_m / math.tan(math.radians(c.slope_deg))
    cone_r = apothem / math.cos(math.pi / c.facets)
    period_x, period_y = d, 4.0 * d * ROW_SPACING_FACTOR
    keep_x, keep_y = 4.0 * d, 2.0 * cone_r + 8.0 * d
    length = s.length_m - max(0, math.floor((s.length_m - keep_x) / period_x)) * period_x
    width = s.width_m - max(0, math.floor((s.width_m - keep_y) / period_y)) * period_y
    pos = _sheet(spec, der, length, width, jitter=False)
    cone, _ = _placed_cone(spec, pos, d)
    return float(_cone_outline(cone, float(pos[:, 2].min()) - der.radius_m)[:, 0].max())


def build_scene(spec: CaseSpec) -> Scene:
    """Place the sheet, the cone and the walls for ``spec``."""
    der = derive(spec)
    s = spec.sheet
    d, r = der.diameter_m, der.radius_m
    pos = _sheet(spec, der, s.length_m, s.width_m)
    cone, ax = _placed_cone(spec, pos, d)

    y_walls = (-s.width_m / 2 - 0.5 * d, s.width_m / 2 + 0.5 * d)
    x_far = s.length_m + 0.5 * d
    # The cone's extent at the ice's underside (the cone widens downwards, and the ice it meets is no
    # lower at the start), for the guards; the run's end as run_end gives it (the same piece of sheet).
    outline = _cone_outline(cone, float(pos[:, 2].min()) - r)
    front_x, half_width = float(outline[:, 0].max()), float(np.abs(outline[:, 1]).max())
    end = run_end(spec)
    der = replace(der, steps=end.steps)
    travel = spec.motion.cone_speed_m_s * end.duration_s
    margin = 2.0 * d + 1.0
    # Behind the cone, room for ice that goes round it and is pushed out backwards between the cone and
    # the side walls (a T61 run to 100 s put a particle 13 m behind the cone's start by t = 39 s):
    # the sheet's length more. The deck shrink-wraps this face (engine.deck.header), so a piece that
    # drifts farther moves it instead of stopping the run.
    lo = np.array(
        [
            cone.bounds[0, 0] - margin - s.length_m,
            min(y_walls[0], cone.bounds[0, 1]) - margin,
            # the floor's start: the deck shrink-wraps it (ice pushed under the cone moves it down)
            min(cone.bounds[0, 2], float(pos[:, 2].min())) - margin,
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
    return Scene(
        spec,
        der,
        pos,
        cone,
        ax,
        y_walls,
        x_far,
        box,
        cone_front_x_m=front_x,
        cone_half_width_m=half_width,
        end=end,
    )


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
    """Particles the sheet of ``spec`` holds (closed form, engine/scene/counts.py: nothing is built)."""
    return case_counts(spec)[0]


def cone_waterline_circumradius(spec: CaseSpec) -> float:
    """Radius, m, of the circle through the cone's edges at the waterline."""
    return spec.cone.waterline_diameter_m / (2.0 * math.cos(math.pi / spec.cone.facets))
