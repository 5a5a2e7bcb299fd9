"""LIGGGHTS input decks for a floating HCP ice sheet pushed against a moving faceted cone.

The scene (SI units, LIGGGHTS frame, metres):

* The sheet footprint is ``[0, L] x [0, W]``; the water surface is the plane ``z = waterline_z``
  (``fix buoyancy`` needs a level > 0, so the waterline is at 10 m, not 0). The sheet floats at its
  draft: the lowest layer's centre height is solved from "buoyancy = weight" for the actual spheres
  (:func:`floating_base_z`).
* The cone (from :mod:`engine.scene.cone`, axis vertical, waterline of the cone at ``waterline_z``)
  sits at ``y = W/2`` in front of the sheet (``x < 0``), ``cone_gap_m`` short of touching the nearest
  sphere, and moves in ``+x`` at ``cone_speed`` via ``fix move/mesh ... linear``.
* Side walls ``y = 0`` and ``y = W`` and a far-end wall ``x = L`` (primitive ``wall/gran`` planes),
  gravity along ``-z``, ``fix buoyancy``, Stokes water drag (``fix viscous``) and ``fix nve/sphere``.
* Contact: ``pair_style gran model hertz/stiffness tangential history`` with per-type-pair
  ``kn kt gamman gammat`` (stock ``model hertz`` refuses restitution < 0.05; the study uses 0.01).
  Atom type 1 = ice, type 2 = cone and walls.

Deck-building gotchas (LIGGGHTS 3.8.0, checked by running it):

* ``hertz/stiffness`` reads ``kn kt gamman gammat`` (``fix property/global <name> peratomtypepair n ...``)
  and scales them by ``sqrt(R* delta)`` (and ``M*`` for the dampings); ``tangential history`` still
  needs ``coefficientFriction`` (error otherwise). ``youngsModulus``/``poissonsRatio``/
  ``coefficientRestitution`` are not read by this model (kept for ``fix check/timestep/gran``). Walls
  must name the same models as the pair style.
* ``fix mesh/surface`` reads ASCII STL only; every element centre must stay inside the box for the
  whole run (``boundary f``), so the box is sized around the cone's full travel.
* ``fix move/mesh mesh <id> linear vx vy vz``: its ``group-ID`` is ignored; placing it before or after the
  ``fix wall/gran`` that uses the mesh both work.
* ``fix buoyancy`` requires ``fix gravity`` along the same axis and ``level`` > 0 (``level 0`` is an
  ERROR: "'level' > 0 required"), hence the waterline at z = 10 m.
* Data file: ``atom-ID atom-type diameter density x y z`` with ``2 atom types`` declared even though no
  atom has type 2 (the cone's material type).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from engine.physics import floating_offset, hertz_stiffness_coefficients
from engine.scene.build import cone_axis_for_gap
from engine.scene.cone import cone_mesh, write_stl
from engine.scene.datafile import write_granular_data
from engine.scene.hcp import hcp_sheet

GRAVITY = 9.81  # m/s^2


@dataclass
class SceneSpec:
    """Parameters of one bench scene (SI units; defaults are the study's Table 1)."""

    name: str
    length_m: float
    width_m: float
    layers: int
    diameter_m: float
    waterline_z: float = 10.0
    rho_ice: float = 900.0
    rho_water: float = 1010.0
    youngs_modulus: float = 1e9
    poisson: float = 0.3
    friction: float = 0.3
    restitution: float = 0.01
    water_viscosity: float = 0.00188
    cone_speed: float = 0.5
    cone_slope_deg: float = 52.0
    cone_upper_slope_deg: float | None = 78.0
    cone_upper_start_m: float | None = 4.0
    cone_diameter_m: float = 14.0
    cone_depth_m: float = 4.0
    cone_height_m: float = 11.0
    cone_facets: int = 12
    cone_gap_m: float = 1e-3
    timestep: float = 1e-5
    skin_factor: float = 0.3
    extra: dict[str, float] = field(default_factory=dict)


@dataclass
class SceneFiles:
    """What :func:`build_scene` wrote and computed (paths absolute, lengths in metres)."""

    data: Path
    stl: Path
    n_particles: int
    box: tuple[tuple[float, float], tuple[float, float], tuple[float, float]]
    base_z: float
    cone_axis_x: float
    n_touching_pairs: int
    """Pairs closer than 1.1 d: the bonds ``rubble_bonds ... cutoff 1.1`` forms at step 0."""


def floating_base_z(
    rel_z: NDArray[np.float64], diameter: float, rho_ice: float, rho_water: float, waterline_z: float
) -> float:
    """Centre height (m) of the lowest layer at which a sheet floats (buoyancy = weight).

    Args:
        rel_z: ``(N,)`` particle centre heights relative to the lowest layer (m).
        diameter: sphere diameter (m).
        rho_ice, rho_water: densities (kg/m^3).
        waterline_z: water level (m).
    """
    return waterline_z + floating_offset(rel_z, 0.5 * diameter, rho_ice, rho_water)


def contact_coefficients(spec: SceneSpec) -> dict[str, tuple[float, float, float, float]]:
    """``(kn, kt, gamman, gammat)`` for pairs ice-ice ``"11"`` and ice-cone/wall ``"12"``
    (:func:`engine.physics.hertz_stiffness_coefficients`, restitution at the cone speed)."""
    r = 0.5 * spec.diameter_m
    m = spec.rho_ice * math.pi * spec.diameter_m**3 / 6.0
    out: dict[str, tuple[float, float, float, float]] = {}
    for pair, (r_eff, m_eff) in {"11": (0.5 * r, 0.5 * m), "12": (r, m)}.items():
        h = hertz_stiffness_coefficients(
            youngs_modulus_pa=spec.youngs_modulus,
            poisson_ratio=spec.poisson,
            restitution=spec.restitution,
            r_eff_m=r_eff,
            m_eff_kg=m_eff,
            impact_speed_m_s=spec.cone_speed,
        )
        out[pair] = (h.kn, h.kt, h.gamman, h.gammat)
    return out


def build_scene(spec: SceneSpec, workdir: Path, run_steps: int = 0) -> SceneFiles:
    """Write ``sheet.data`` and ``cone.stl`` for ``spec`` into ``workdir``.

    Args:
        spec: scene parameters.
        workdir: output directory (created).
        run_steps: total steps the deck will run; the box leaves room for the cone's travel.
    """
    workdir.mkdir(parents=True, exist_ok=True)
    d, r = spec.diameter_m, 0.5 * spec.diameter_m
    rel = hcp_sheet(spec.length_m, spec.width_m, layers=spec.layers, diameter_m=d)
    base = floating_base_z(rel[:, 2], d, spec.rho_ice, spec.rho_water, spec.waterline_z)
    pos = rel + np.array([0.0, 0.0, base])

    cone = cone_mesh(
        waterline_diameter_m=spec.cone_diameter_m,
        slope_deg=spec.cone_slope_deg,
        depth_below_m=spec.cone_depth_m,
        height_above_m=spec.cone_height_m,
        facets=spec.cone_facets,
        upper_slope_deg=spec.cone_upper_slope_deg,
        upper_start_height_m=spec.cone_upper_start_m,
    )
    cone.apply_translation([0.0, 0.5 * spec.width_m, spec.waterline_z])
    front = pos[pos[:, 0] < pos[:, 0].min() + 2.0 * d]
    ax = cone_axis_for_gap(cone, front, r, spec.cone_gap_m, xtol_m=1e-7)
    cone.apply_translation([ax, 0.0, 0.0])

    travel = spec.cone_speed * spec.timestep * run_steps
    margin = 1.0 + 2.0 * d
    lo = np.minimum(cone.bounds[0], pos.min(axis=0) - r) - margin
    hi = np.maximum(cone.bounds[1] + [travel, 0.0, 0.0], pos.max(axis=0) + r) + margin
    hi[2] = max(hi[2], spec.waterline_z + spec.cone_height_m + margin)
    box = ((float(lo[0]), float(hi[0])), (float(lo[1]), float(hi[1])), (float(lo[2]), float(hi[2])))

    data = write_granular_data(
        workdir / "sheet.data",
        pos,
        d,
        spec.rho_ice,
        box,
        types=1,
        n_atom_types=2,
        title=f"rubble bench {spec.name}: {spec.layers}-layer HCP sheet, d={d} m",
    )
    stl = write_stl(cone, workdir / "cone.stl")
    pairs = len(cKDTree(pos).query_pairs(1.1 * d))
    return SceneFiles(data.resolve(), stl.resolve(), pos.shape[0], box, base, ax, pairs)


def deck_text(
    spec: SceneSpec,
    files: SceneFiles,
    warmup_steps: int,
    steps: int,
    bonds_line: str | None = None,
    thermo_every: int = 0,
) -> str:
    """LIGGGHTS input: setup, ``run warmup_steps``, then ``run steps`` (both timed by LIGGGHTS).

    ``bonds_line`` (e.g. ``rubble_bonds ...``) is inserted after the setup, before the first run.
    """
    d = spec.diameter_m
    c = contact_coefficients(spec)

    def pair_matrix(idx: int) -> str:
        ii, ij = c["11"][idx], c["12"][idx]
        return f"{ii:.8g} {ij:.8g} {ij:.8g} {ij:.8g}"  # type-2/type-2 never meet; any value works

    drag = 3.0 * math.pi * spec.water_viscosity * d  # Stokes drag coefficient, N s/m
    lines = [
        f"# rubble bench deck: {spec.name}, {files.n_particles} particles",
        "units si",
        "atom_style granular",
        "atom_modify map array",
        "boundary f f f",
        "newton off",
        "communicate single vel yes",
        "processors 1 * 1",  # across the travel, as engine.deck (docs/performance.md)
        f"read_data {files.data}",
        f"neighbor {spec.skin_factor * d:.6g} bin",
        "neigh_modify delay 0",
        "",
        f"fix m1 all property/global youngsModulus peratomtype {spec.youngs_modulus:g} "
        f"{spec.youngs_modulus:g}",
        f"fix m2 all property/global poissonsRatio peratomtype {spec.poisson:g} {spec.poisson:g}",
        f"fix m3 all property/global coefficientFriction peratomtypepair 2 "
        f"{spec.friction:g} {spec.friction:g} {spec.friction:g} {spec.friction:g}",
        f"fix m4 all property/global coefficientRestitution peratomtypepair 2 "
        f"{spec.restitution:g} {spec.restitution:g} {spec.restitution:g} {spec.restitution:g}",
        f"fix k1 all property/global kn peratomtypepair 2 {pair_matrix(0)}",
        f"fix k2 all property/global kt peratomtypepair 2 {pair_matrix(1)}",
        f"fix k3 all property/global gamman peratomtypepair 2 {pair_matrix(2)}",
        f"fix k4 all property/global gammat peratomtypepair 2 {pair_matrix(3)}",
        "pair_style gran model hertz/stiffness tangential history",
        "pair_coeff * *",
        f"timestep {spec.timestep:g}",
        "",
        f"fix grav all gravity {GRAVITY} vector 0.0 0.0 -1.0",
        f"fix buoy all buoyancy level {spec.waterline_z:g} dim z density {spec.rho_water:g}",
        f"fix drag all viscous {drag:.6g}",
        "",
        f"fix cone all mesh/surface file {files.stl} type 2",
        "fix conewall all wall/gran model hertz/stiffness tangential history mesh n_meshes 1 meshes cone",
        "fix side0 all wall/gran model hertz/stiffness tangential history primitive type 2 yplane 0.0",
        f"fix side1 all wall/gran model hertz/stiffness tangential history primitive type 2 "
        f"yplane {spec.width_m:.10g}",
        f"fix farend all wall/gran model hertz/stiffness tangential history primitive type 2 "
        f"xplane {spec.length_m:.10g}",
        f"fix movecone all move/mesh mesh cone linear {spec.cone_speed:g} 0.0 0.0",
        "",
        "fix integr all nve/sphere",
        f"thermo {thermo_every}",
        "thermo_style custom step atoms ke",
        "thermo_modify lost warn norm no",
    ]
    if bonds_line:
        lines += ["", bonds_line]
    lines += ["", f"run {warmup_steps}", f"run {steps}", ""]
    return "\n".join(lines)
