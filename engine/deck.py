"""LIGGGHTS input decks, written as readable, commented text.

A :class:`Deck` is a list of commented sections; the functions below add the sections rubble uses.
Spec values reach LIGGGHTS only through this module: numbers are formatted by :func:`num` and every
word (file names, group ids) passes :func:`word`, which refuses anything that could start a new
command, a comment or a variable substitution. Nothing here touches a shell.

Conventions: SI units; atom type 1 is ice, type 2 the structure (cone and walls); the LIGGGHTS frame
has z up.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from engine import physics

if TYPE_CHECKING:
    from engine.guards import GuardLimits
    from engine.scene.build import Scene, SceneFiles
    from engine.spec import CaseSpec, Derived

ICE_TYPE = 1
STRUCTURE_TYPE = 2
N_TYPES = 2

_WORD = re.compile(r"^[A-Za-z0-9_.\-/]+$")


def num(x: float) -> str:
    """A number as LIGGGHTS reads it back exactly (shortest round-trip repr)."""
    v = float(x)
    if not math.isfinite(v):
        raise ValueError(f"not a finite number: {x!r}")
    if v == int(v) and abs(v) < 1e15:
        return str(int(v))
    return repr(v)


def word(s: str) -> str:
    """A deck word: letters, digits and ``_ . - /`` only (no spaces, ``#``, ``$``, ``&``, quotes)."""
    if not _WORD.match(s):
        raise ValueError(f"not allowed in a LIGGGHTS deck: {s!r}")
    return s


class Deck:
    """A LIGGGHTS input script built from commented sections."""

    def __init__(self, title: str) -> None:
        if any(c in title for c in "\n\r"):
            raise ValueError(f"a deck title is one line, got {title!r}")  # it is written after '#'
        self.title = title
        self._sections: list[tuple[str, list[str]]] = []

    def add(self, comment: str, *lines: str) -> None:
        """Append a section: a comment (may span lines) and its commands."""
        for line in lines:
            if "\n" in line or "\r" in line:
                raise ValueError(f"a deck line may not contain a line break: {line!r}")
        self._sections.append((comment, list(lines)))

    def text(self) -> str:
        out = [f"# {self.title}", "# Written by rubble (engine/deck.py). SI units.", ""]
        for comment, lines in self._sections:
            out.extend(f"# {c}" if c else "#" for c in comment.splitlines())
            out.extend(lines)
            out.append("")
        return "\n".join(out)

    def write(self, path: Path) -> Path:
        path.write_text(self.text())
        return path


def header(deck: Deck, processors: Sequence[int] | None = None) -> None:
    """Units, atom style and the communication the bond model needs."""
    lines = [
        "units si",
        "atom_style granular",
        "atom_modify map array",
        "boundary mf f mf",
        "newton off",
        "communicate single vel yes",
    ]
    if processors:
        lines.append("processors " + " ".join(str(int(p)) for p in processors))
    deck.add(
        "Granular spheres; the bond model looks partners up by tag (map array) and needs ghost "
        "velocities (communicate vel yes). Non-periodic box whose floor and back (-x, behind the cone) "
        "shrink-wrap (never inside where they start): ice pushed down under the cone and the sheet (a "
        "keel; strong field ice goes more than 3 m under a 4 m deep cone) moves the floor down; a free "
        "piece thrown backwards keeps its speed (the reference's Stokes drag slows a 1 m sphere over "
        "hours), and at 0.1 m/s one at 1.8 m/s reached a fixed back 60 m behind the sheet and stopped the "
        "run as if unstable. Fixed faces deep or long enough for any of these cost empty neighbour bins "
        "(a floor 20 m down: +10 % of T63's memory).",
        *lines,
    )


def box(deck: Deck, lo: Sequence[float], hi: Sequence[float]) -> None:
    """An empty simulation box (for scenes that create their atoms with create_atoms)."""
    deck.add(
        "Simulation box, m.",
        "region domain block "
        + " ".join(num(v) for pair in zip(lo, hi, strict=True) for v in pair)
        + " units box",
        f"create_box {N_TYPES} domain",
    )


def read_data(deck: Deck, data_file: str) -> None:
    deck.add("Particles: id type diameter density x y z (and velocities).", f"read_data {word(data_file)}")


@dataclass(frozen=True)
class ContactMaterial:
    """Contact properties of ice against ice and against the structure (reference Table 1)."""

    youngs_modulus_pa: float = 1e9
    poisson_ratio: float = 0.3
    friction_ice: float = 0.3
    friction_structure: float = 0.3
    restitution_ice: float = 0.01
    restitution_structure: float = 0.01


def contact_model(
    deck: Deck,
    material: ContactMaterial,
    radius_m: float,
    density_kg_m3: float,
    impact_speed_m_s: float,
) -> physics.HertzStiffness:
    """Hertz-Mindlin contacts through ``model hertz/stiffness`` (see engine.physics for why).

    The damping constants give the requested restitution for spheres of ``radius_m`` and
    ``density_kg_m3`` meeting at ``impact_speed_m_s``. Returns the ice-ice constants.
    """
    m = physics.sphere_mass(2 * radius_m, density_kg_m3)
    e, nu = material.youngs_modulus_pa, material.poisson_ratio
    ii = physics.hertz_stiffness_coefficients(
        e, nu, material.restitution_ice, radius_m / 2, m / 2, impact_speed_m_s
    )
    iw = physics.hertz_stiffness_coefficients(
        e, nu, material.restitution_structure, radius_m, m, impact_speed_m_s
    )

    def pair(a: float, b: float) -> str:
        # matrix over types (1 ice, 2 structure): 11 12 21 22; 22 never meets (no structure atoms).
        return f"{N_TYPES} {num(a)} {num(b)} {num(b)} {num(b)}"

    deck.add(
        f"Hertz-Mindlin contact (hertz/stiffness: kn = 4/3 Y*, kt = 8 G*, damping for e = "
        f"{material.restitution_ice:g} ice-ice and {material.restitution_structure:g} ice-structure\n"
        f"at {impact_speed_m_s:g} m/s; stock 'hertz' refuses e < 0.05). Type 1 ice, type 2 structure.",
        f"fix m_E all property/global youngsModulus peratomtype {num(e)} {num(e)}",
        f"fix m_nu all property/global poissonsRatio peratomtype {num(nu)} {num(nu)}",
        "fix m_mu all property/global coefficientFriction peratomtypepair "
        + pair(material.friction_ice, material.friction_structure),
        f"fix m_kn all property/global kn peratomtypepair {pair(ii.kn, iw.kn)}",
        f"fix m_kt all property/global kt peratomtypepair {pair(ii.kt, iw.kt)}",
        f"fix m_gn all property/global gamman peratomtypepair {pair(ii.gamman, iw.gamman)}",
        f"fix m_gt all property/global gammat peratomtypepair {pair(ii.gammat, iw.gammat)}",
        "pair_style gran model hertz/stiffness tangential history",
        "pair_coeff * *",
    )
    return ii


def case_contacts(deck: Deck, spec: CaseSpec, der: Derived) -> physics.HertzStiffness:
    """The contacts of a case: its ice and cone materials, its particles, damped for its cone speed."""
    material = ContactMaterial(
        youngs_modulus_pa=spec.particles.youngs_modulus_pa,
        poisson_ratio=spec.particles.poisson_ratio,
        friction_ice=spec.particles.friction,
        friction_structure=spec.cone.friction,
        restitution_ice=spec.particles.restitution,
        restitution_structure=spec.cone.restitution,
    )
    radius, rho, speed = der.radius_m, spec.particles.density_kg_m3, spec.motion.cone_speed_m_s
    return contact_model(deck, material, radius, rho, speed)


def neighbor(deck: Deck, skin_m: float) -> None:
    deck.add("Neighbour lists: skin, m.", f"neighbor {num(skin_m)} bin", "neigh_modify delay 0")


def timestep(deck: Deck, dt_s: float) -> None:
    deck.add("Time step, s.", f"timestep {num(dt_s)}")


def gravity(deck: Deck) -> None:
    deck.add("Gravity.", f"fix gravity all gravity {num(physics.GRAVITY_M_S2)} vector 0 0 -1")


def structure(deck: Deck, scene: Scene, stl: str, stress: bool = True) -> None:
    """The cone (type 2) from ``stl``, moving +x at the cone speed, the side walls and the far-end wall.

    ``stress``: the cone as ``mesh/surface/stress`` with its force on record (a case's metrics); False
    for plain ``mesh/surface`` (the bench decks, which record no force)."""
    spec = scene.spec
    wall = "wall/gran model hertz/stiffness tangential history"
    mesh = (
        f"fix cone all mesh/surface/stress file {word(stl)} type {STRUCTURE_TYPE} "
        f"reference_point {num(scene.cone_axis_x_m)} 0 {num(scene.water_level_z_m)}"
        if stress
        else f"fix cone all mesh/surface file {word(stl)} type {STRUCTURE_TYPE}"
    )
    deck.add(
        f"The cone (type {STRUCTURE_TYPE}), "
        + ("its force on record (mesh/surface/stress), " if stress else "")
        + f"moving +x at {spec.motion.cone_speed_m_s:g} m/s.\nSide walls at y = {scene.side_walls_y_m[0]:g}, "
        f"{scene.side_walls_y_m[1]:g} m and the far-end wall at x = {scene.far_wall_x_m:g} m.",
        mesh,
        f"fix cone_contact all {wall} mesh n_meshes 1 meshes cone",
        f"fix cone_motion all move/mesh mesh cone linear {num(spec.motion.cone_speed_m_s)} 0 0",
        f"fix wall_y0 all {wall} primitive type {STRUCTURE_TYPE} yplane {num(scene.side_walls_y_m[0])}",
        f"fix wall_y1 all {wall} primitive type {STRUCTURE_TYPE} yplane {num(scene.side_walls_y_m[1])}",
        f"fix wall_far all {wall} primitive type {STRUCTURE_TYPE} xplane {num(scene.far_wall_x_m)}",
    )


@dataclass(frozen=True)
class BondModel:
    """Parallel-bond parameters for the native driver's ``rubble_bonds`` directive (SI)."""

    kn_pa_m: float
    kt_pa_m: float
    sigma_max_pa: float
    tau_max_pa: float
    radius_multiplier: float = 1.0
    criterion: str = "abs"
    damping: float = 0.0
    cutoff: float = 1.1
    form_step: int = 0
    max_bonds: int = 12
    max_stretch: float = 0.5
    ratio_every: int = 0
    """> 0: per-atom stress ratios also every this many steps (the far field's release check reads
    them); 0: only with outputs. The break test is exact every step either way."""
    precision: str = "double"
    """The bond batch's arithmetic: 'double', or 'mixed' (single-precision increments and loads
    added to a double state; docs/native.md)."""
    contacts: str = "native"
    """Who computes the Hertz-Mindlin contacts of bonded and once-bonded pairs: 'native' (the
    driver, next to the bonds) or 'liggghts' (the pair style); docs/native.md."""
    break_test: str = "midstep"
    """When the break test is taken: 'midstep' (half a step on) or 'step' (the step's state, the
    reference's); engine/native/src/bond_kernel.h."""


def bonds(
    deck: Deck,
    model: BondModel,
    stats_file: str = "bonds.txt",
    breaks_file: str = "breaks.txt",
    group: str = "all",
    append: bool = False,
    skip_group: str | None = None,
) -> None:
    """Potyondy & Cundall parallel bonds between all particles closer than cutoff (r_i + r_j).

    ``skip_group``: bonds with both ends in this group are not computed (the frozen far field)."""
    deck.add(
        "Parallel bonds (native driver): R_b = lambda min(r_i, r_j), stiffness per area kn, kt (N/m^3),\n"
        "strengths sigma_max, tau_max (Pa), breakage by reference eqs. 2-3.",
        "rubble_bonds"
        f" kn {num(model.kn_pa_m)} kt {num(model.kt_pa_m)}"
        f" sigma_max {num(model.sigma_max_pa)} tau_max {num(model.tau_max_pa)}"
        f" lambda {num(model.radius_multiplier)} criterion {word(model.criterion)}"
        f" damping {num(model.damping)} break_test {word(model.break_test)}"
        f" cutoff {num(model.cutoff)} form_step {int(model.form_step)}"
        f" max_bonds {int(model.max_bonds)} max_stretch {num(model.max_stretch)}"
        f" ratio_every {int(model.ratio_every)} precision {word(model.precision)}"
        f" contacts {word(model.contacts)} group {word(group)}"
        f" stats {word(stats_file)} breaks {word(breaks_file)} append {'yes' if append else 'no'}"
        + (f" skip_group {word(skip_group)}" if skip_group else ""),
    )


def dump_particles(
    deck: Deck, every: int, file_name: str, group: str = "all", extra: Sequence[str] = (), digits: int = 17
) -> None:
    """Per-particle text dump every ``every`` steps: id, type, radius, position, velocity, angular
    velocity, then ``extra`` columns (e.g. ``f_rubbleBondCount``), reals with ``digits`` digits."""
    cols = ["id", "type", "radius", "x", "y", "z", "vx", "vy", "vz", "omegax", "omegay", "omegaz"]
    cols += [word(c) for c in extra]
    fmt = " ".join("%d" if c in ("id", "type") else f"%.{int(digits)}g" for c in cols)
    deck.add(
        "Particle output, sorted by id.",
        f"dump particles {word(group)} custom {int(every)} {word(file_name)} {' '.join(cols)}",
        f'dump_modify particles sort id format "{fmt}"',
    )


# --- a whole case ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class RunPlan:
    """Steps and output cadence of a case run (all in steps of the case's dt)."""

    total_steps: int
    frame_every: int
    metrics_every: int
    chunk_every: int
    checkpoint_file: str = "checkpoint.restart"
    checkpoint_wall_s: float = 300.0
    stop_file: str = "STOP"
    resume: bool = False
    segment: int = 0
    """0 for a fresh run, k for the k-th resume: names the metrics file of this part of the run."""
    bond_frames: bool = True
    guard: GuardLimits | None = None
    """Run-time guards (engine.guards); None runs without them."""
    far_field_every: int = 0
    ranks: int = 1
    """Far-field release check every this many steps (divides frame_every); 0: no far-field freezing."""

    @property
    def final_frame(self) -> bool:
        """Whether the run needs a frame of its own at its last step (the frame interval does not
        divide it: with an 'auto' dt, or a run that ends where the cone reaches the far wall)."""
        return self.total_steps > 0 and self.total_steps % self.frame_every != 0

    @property
    def final_metrics(self) -> bool:
        """Whether the run needs a metrics row of its own at its last step (as :attr:`final_frame`)."""
        return self.total_steps > 0 and self.total_steps % self.metrics_every != 0


def case_deck(scene: Scene, files: SceneFiles, plan: RunPlan) -> Deck:
    """The full deck of a case: scene, contacts, water, cone, walls, bonds, outputs, chunked run."""
    spec, der = scene.spec, scene.derived
    d = Deck(f"rubble case {spec.name}" + (f" (preset {spec.preset})" if spec.preset else ""))
    ranks = plan.ranks
    far = plan.far_field_every > 0
    # Ranks split the box across the travel (y), never along it: the box reaches a sheet length
    # behind the cone, so an x split leaves the first rank the empty water and the cone, and as the
    # pile grows at the cone it stays on one rank. Across, each rank holds half of the sheet, of
    # the pile (symmetric about the cone's axis) and of the frozen far field. docs/performance.md.
    header(d, (1, ranks, 1) if ranks > 1 else None)
    if plan.resume:
        d.add(
            "Continue from the last checkpoint (positions, velocities, contacts, bond state).",
            f"read_restart {word(plan.checkpoint_file)}",
        )
    else:
        read_data(d, files.data.name)
    neighbor(d, spec.numerics.neighbor_skin_d * der.diameter_m)
    if far:
        groups = [] if plan.resume else ["group active type 1", "group frozen subtract all active"]
        d.add(
            "Far field (docs/performance.md): frozen particles are not integrated and their pairs with each\n"
            "other are not in the neighbour lists (groups come from the restart on resume).",
            *groups,
            "neigh_modify exclude group frozen frozen",
        )
    case_contacts(d, spec, der)
    timestep(d, der.dt_s)
    gravity(d)
    if spec.water.enabled:
        level = scene.water_level_z_m
        lines = [
            f"fix buoyancy all buoyancy level {num(level)} dim z density {num(spec.water.density_kg_m3)}"
        ]
        comment = f"Water: buoyancy of the submerged caps (waterline at z = {level:g} m in this frame)."
        if spec.water.drag and spec.water.viscosity_pa_s > 0:
            comment += (
                "\nStokes drag on submerged particles (native): F = -3 pi mu d v phi,"
                " T = -pi mu d^3 omega phi,\nphi = h^2 (3r - h) / (4 r^3) the submerged volume fraction,"
                " h = clamp(level - z + r, 0, 2r)."
            )
            lines.append(f"rubble_drag level {num(level)} viscosity {num(spec.water.viscosity_pa_s)}")
        d.add(comment, *lines)
    structure(d, scene, files.stl.name)
    d.add("Integrate translation and rotation.", f"fix integrate {'active' if far else 'all'} nve/sphere")
    if plan.guard is not None:
        g = plan.guard
        d.add(
            f"Guards (engine/guards.py): every {g.every} steps, stop on non-finite values, particles\n"
            f"outside the box's fixed faces, a speed above {g.speed_max_m_s:.3g} m/s or a kinetic energy "
            f"above {g.energy_max_j:.3g} J.",
            f"fix guard all rubble/guard every {int(g.every)} speed {num(g.speed_max_m_s)} "
            f"energy {num(g.energy_max_j)}",
        )
    if spec.bonds.enabled:
        bonds(
            d,
            BondModel(
                kn_pa_m=der.kn_pa_m,
                kt_pa_m=der.kt_pa_m,
                sigma_max_pa=spec.bonds.sigma_max_pa,
                tau_max_pa=der.tau_max_pa,
                radius_multiplier=spec.bonds.radius_multiplier,
                criterion=spec.bonds.criterion,
                damping=spec.bonds.damping,
                cutoff=spec.bonds.cutoff,
                ratio_every=plan.far_field_every if far else 0,
                precision=spec.numerics.bond_precision,
                contacts=spec.numerics.bonded_contacts,
                break_test=spec.numerics.break_test,
                max_stretch=plan.guard.max_stretch if plan.guard is not None else 0.5,
            ),
            append=plan.resume,
            skip_group="frozen" if far else None,
        )
    if far:
        ff = spec.numerics.far_field
        ratio = f" ratio {num(ff.release_ratio)}" if spec.bonds.enabled else ""
        # The whole far field goes when a frozen particle carries load_release_ratio x one bond's
        # strength (sigma_max A, the smallest bond of the sheet's particles).
        load_n = 0.0
        if spec.bonds.enabled and ff.load_release_ratio > 0:
            r_m = der.diameter_m / 2
            area = physics.bond_section(r_m, r_m, spec.bonds.radius_multiplier).area_m2
            load_n = ff.load_release_ratio * spec.bonds.sigma_max_pa * area
        d.add(
            f"Freeze the ice farther than {der.far_field_margin_m:.3g} m from the cone's waterline circle; "
            f"release it every\n{plan.far_field_every} steps as the cone comes within that distance"
            + (f" or a bond stress ratio reaches {ff.release_ratio:g}" if ratio else "")
            + (
                f";\nall of it when a frozen particle's horizontal load reaches {load_n:.4g} N "
                f"({ff.load_release_ratio:g} sigma_max A)."
                if load_n > 0
                else "."
            ),
            f"fix farfield all rubble/farfield active active frozen frozen every {int(plan.far_field_every)} "
            f"cone_x {num(scene.cone_axis_x_m)} cone_v {num(spec.motion.cone_speed_m_s)} "
            f"radius {num(spec.cone.waterline_diameter_m / 2)} margin {num(der.far_field_margin_m)}{ratio} "
            f"initial {'no' if plan.resume else 'yes'} log farfield.txt"
            + (" rigid yes" if ff.rigid else "")
            + (f" load {num(load_n)}" if load_n > 0 else "")
            + (
                f" freeze_box -1e30 {num(scene.far_wall_x_m - ff.wall_band_m)}"
                f" {num(scene.side_walls_y_m[0] + ff.wall_band_m)}"
                f" {num(scene.side_walls_y_m[1] - ff.wall_band_m)}"
                if ff.wall_band_m > 0
                else ""
            )
            + (
                f" band {num(min(ff.band_m, der.far_field_margin_m))} damp {num(ff.band_damping_per_s)}"
                if ff.band_m > 0
                else ""
            ),
        )
    z0 = scene.positions[:, 2].max()
    names = ["step", "z_max", "z_min", "sum_abs_dz", "cone_fx", "cone_fy", "cone_fz", "cone_x"]
    sources = [
        "step",
        "c_z_max",
        "c_z_min",
        "c_sum_abs_dz",
        "f_cone[1]",
        "f_cone[2]",
        "f_cone[3]",
        "f_cone[7]",
    ]
    d.add(
        "Rubble metrics (reference): z_max, z_min and sum |z_p - z_max(0)| on particle centres, and the\n"
        "force of the ice on the cone, every metrics interval (deck frame heights, 15 digits).",
        "compute z_max all reduce max z",
        "compute z_min all reduce min z",
        f"variable abs_dz atom abs(z-{num(z0)})",
        "compute sum_abs_dz all reduce sum v_abs_dz",
        *(f"variable m_{n} equal {src}" for n, src in zip(names, sources, strict=True)),
        f'fix metrics all print {plan.metrics_every} "{" ".join("${m_" + n + "}" for n in names)}" '
        f'file metrics.{int(plan.segment)}.txt screen no title "{" ".join(names)}"',
    )
    if plan.final_metrics:
        # A fix print fires on multiples of its interval: with the run's step count as the interval it
        # fires once, at the last step (a second file: two fix prints on one file would truncate it).
        d.add(
            f"The metrics at the last step too ({plan.total_steps} is not a multiple of "
            f"{plan.metrics_every}).",
            f'fix metrics_final all print {plan.total_steps} "{" ".join("${m_" + n + "}" for n in names)}" '
            f'file metrics_final.{int(plan.segment)}.txt screen no title "{" ".join(names)}"',
        )
    extra = ["f_rubbleBondCount", "f_rubbleBondRatio"] if spec.bonds.enabled else []
    cols = ["id", "x", "y", "z", "vx", "vy", "vz", "omegax", "omegay", "omegaz", *extra]
    fmt = " ".join("%d" if c == "id" else "%.9g" for c in cols)
    d.add(
        "Particle frames, one file per frame; a particle leaving the box through a fixed face (sides, top) "
        "stops the run at the next frame.",
        f"dump frames all custom {plan.frame_every} frames/particles.*.txt {' '.join(cols)}",
        f'dump_modify frames sort id format "{fmt}"',
        f"thermo {plan.frame_every}",
        "thermo_style custom step atoms ke",
        "thermo_modify lost error",
    )
    run = (
        f"rubble_run upto {plan.total_steps} every {plan.chunk_every} checkpoint {word(plan.checkpoint_file)}"
        f" checkpoint_wall {num(plan.checkpoint_wall_s)} stopfile {word(plan.stop_file)}"
    )
    if spec.bonds.enabled:
        if not plan.resume:
            d.add(
                "Every bond as formed (the list never grows: broken bonds never re-form).",
                "run 0",
                "rubble_dump_bonds bonds_initial.txt",
            )
        if plan.bond_frames:
            run += f" bonds_every {plan.frame_every} bonds_prefix frames/bonds"
    end = scene.end
    d.add(
        "Run in chunks: progress, bond statistics and break events after each; checkpoints."
        + (
            f"\nThe run ends at t = {end.duration_s:.6g} s, where the cone's front reaches the far end of "
            f"the sheet\n(the spec asks for {end.requested_s:g} s; engine/scene/build.py RunEnd)."
            if end.at_far_wall
            else ""
        ),
        run,
    )
    if plan.final_frame:
        # Only reached when the run was not stopped (the driver ends the deck at a stop); a resumed run
        # that stopped at its last step writes it on resume.
        lines = [
            f"write_dump all custom frames/particles.{plan.total_steps}.txt {' '.join(cols)} "
            f'modify sort id format "{fmt}"'
        ]
        if spec.bonds.enabled and plan.bond_frames:
            lines.append(f"rubble_dump_bonds frames/bonds.{plan.total_steps}.txt")
        d.add(
            f"The last frame, at the last step ({plan.total_steps} is not a multiple of {plan.frame_every}).",
            *lines,
        )
    return d
