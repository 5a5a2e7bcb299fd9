"""The case specification: one pydantic model for everything a run needs, in SI units.

A :class:`CaseSpec` is read from YAML or JSON (:func:`load_spec`), from a preset
(:mod:`engine.presets`), and changed by dotted-path overrides (``sheet.length_m=20``). Defaults are the
reference's Table 1. Derived values (particle diameter, bond radius and stiffness) are computed by
:func:`derive`, never typed: the formulas live in :mod:`engine.physics`.

Frame: x is the direction the cone travels (into the sheet, +x), y across the sheet, z up; heights are
relative to the waterline (z = 0). The deck shifts z internally because LIGGGHTS' ``fix buoyancy`` needs
a positive water level.

:func:`validate` returns the errors (which stop a run) and warnings (which do not) with the field path,
the value and the limit, as :class:`Issue` rows.
"""

from __future__ import annotations

import difflib
import hashlib
import json
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, get_args

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from engine import __version__, physics, timestep
from engine.field_cases import FIELD_CASES
from engine.table2 import TABLE_2

SPEC_VERSION = 1

MIN_RESTITUTION = 1e-3
"""The lowest restitution coefficient accepted: below it the contact model's damping number grows
without bound (engine.physics.damping_number_for_restitution)."""

MIN_SHEET_PARTICLES = 3
"""A sheet is at least this many particle diameters long and wide."""

MIN_DT_S = 1e-8
"""The smallest time step accepted, s (a thousandth of the reference's 1e-5 s)."""

UNBREAKABLE_PA = 1e20
"""The largest bond strength accepted, Pa: a bond this strong never breaks in any scene (the named
choice for unbreakable bonds; infinity is not a number the deck can carry)."""


class _Model(BaseModel):
    # Strict: a number is a number (no true for 1, no "20" for 20.0), and every float is finite: the
    # deck writes each value as text and a run needs real numbers (an int is still a valid float).
    model_config = ConfigDict(extra="forbid", validate_assignment=True, strict=True, allow_inf_nan=False)


class Sheet(_Model):
    """The level ice sheet (reference Table 2: length, width, thickness, layers)."""

    length_m: float = Field(
        100.0, ge=0.1, le=2000, description="Sheet length along the cone's travel (x), m."
    )
    width_m: float = Field(50.0, ge=0.1, le=2000, description="Sheet width across the travel (y), m.")
    thickness_m: float = Field(
        1.0, ge=0.05, le=20, description="Sheet thickness h, m; d follows from h and w."
    )
    layers: int = Field(1, ge=1, le=8, description="Number of particle layers w (HCP, ABAB stacking).")
    packing: Literal["hcp"] = Field("hcp", description="Particle packing (the reference uses HCP).")
    gap_to_cone_m: float = Field(
        0.5, ge=0, le=100, description="Clearance between the cone's waterline edge and the sheet's front, m."
    )
    jitter_m: float = Field(
        0.0,
        ge=0,
        le=1e-3,
        description="Each particle moved horizontally by a random amount up to this, m (perturbed initial "
        "conditions for ensembles); 0 = the exact lattice.",
    )
    seed: int = Field(0, ge=0, le=2**31 - 1, description="Seed of the jitter's random numbers.")


class Particles(_Model):
    """Ice particles (reference Table 1)."""

    youngs_modulus_pa: float = Field(1e9, gt=5e6, le=1e12, description="Young's modulus E, Pa.")
    poisson_ratio: float = Field(0.3, ge=0.0, lt=0.5, description="Poisson's ratio nu.")
    density_kg_m3: float = Field(900.0, ge=100, le=5000, description="Ice density, kg/m^3.")
    friction: float = Field(0.3, ge=0, le=5, description="Ice-ice friction coefficient.")
    restitution: float = Field(0.01, ge=MIN_RESTITUTION, le=1, description="Ice-ice restitution coefficient.")


class Bonds(_Model):
    """Parallel bonds (Potyondy & Cundall 2004; reference eqs. 2, 3, 5)."""

    enabled: bool = Field(True, description="Bond all adjacent particles at the start.")
    radius_multiplier: float = Field(1.0, ge=0.1, le=2, description="lambda: R_b = lambda min(r_i, r_j).")
    kn_pa_m: float | None = Field(
        None, ge=1e3, le=1e16, description="Normal stiffness per area, N/m^3; default E/d."
    )
    kt_pa_m: float | None = Field(
        None, ge=1e3, le=1e16, description="Tangential stiffness per area, N/m^3; default kn."
    )
    sigma_max_pa: float = Field(
        9e4,
        ge=1,
        le=UNBREAKABLE_PA,
        description="Normal strength sigma_max, Pa (UNBREAKABLE_PA: never breaks).",
    )
    tau_max_pa: float | None = Field(
        None, ge=1, le=UNBREAKABLE_PA, description="Shear strength tau_max, Pa; default sigma_max."
    )
    criterion: Literal["abs", "tension"] = Field(
        "abs", description="'abs': sigma from |Fn| (reference eq. 2); 'tension': signed Fn (P&C)."
    )
    damping: float = Field(0.0, ge=0, le=1, description="Bond damping, fraction of critical; 0 = off.")
    cutoff: float = Field(1.1, ge=1.0, le=1.5, description="Bond pairs closer than cutoff (r_i + r_j).")


class Cone(_Model):
    """The conical pier (Confederation Bridge: 52 deg with 78 deg near the top; or 30 deg)."""

    slope_deg: float = Field(
        52.0, gt=5, lt=85, description="Slope of the cone face from the horizontal, deg."
    )
    upper_slope_deg: float | None = Field(78.0, gt=5, lt=90, description="Steeper upper part, deg, or none.")
    upper_start_m: float | None = Field(
        4.0,
        ge=0,
        le=200,
        description="Height above the waterline where the upper slope starts, m (an assumption); below "
        "height_above_m.",
    )
    waterline_diameter_m: float = Field(14.0, gt=0.5, le=200, description="Diameter at the waterline, m.")
    depth_below_m: float = Field(4.0, gt=0, le=100, description="Depth of the cone below the waterline, m.")
    height_above_m: float = Field(
        11.0, gt=0, le=200, description="Height of the cone above the waterline, m."
    )
    facets: int = Field(12, ge=6, le=256, description="Number of facets (the reference uses 12; 64 tested).")
    meets: Literal["edge", "facet"] = Field("edge", description="The sheet meets a facet edge or a facet.")
    friction: float = Field(0.3, ge=0, le=5, description="Ice-cone friction coefficient.")
    restitution: float = Field(
        0.01, ge=MIN_RESTITUTION, le=1, description="Ice-cone restitution coefficient."
    )


class Water(_Model):
    """Sea water: buoyancy by submerged volume and drag (reference: viscosity 0.00188 N s/m^2)."""

    enabled: bool = Field(True, description="Gravity acts either way; this adds buoyancy and drag.")
    density_kg_m3: float = Field(1010.0, ge=500, le=2000, description="Water density, kg/m^3.")
    viscosity_pa_s: float = Field(0.00188, ge=0, le=10, description="Dynamic viscosity, N s/m^2.")
    drag: bool = Field(True, description="Stokes drag 3 pi mu d v on submerged particles.")


class Motion(_Model):
    cone_speed_m_s: float = Field(0.5, ge=0.001, le=10, description="Speed of the cone into the sheet, m/s.")


class FarField(_Model):
    """Far-field freezing (docs/performance.md): intact ice far from the cone is held still and skipped."""

    enabled: bool = Field(False, description="Freeze the far field and release it as the cone approaches.")
    margin_m: float | None = Field(
        None,
        ge=0.1,
        le=1000,
        description="Ice within this distance of the cone's waterline circle moves, m; default "
        "FAR_FIELD_MARGIN_LENGTHS flexural lengths of the sheet.",
    )
    check_interval_s: float = Field(
        0.05, ge=1e-4, le=10, description="Release check every this many s of simulated time."
    )
    release_ratio: float = Field(
        0.5, ge=0.01, le=1, description="A frozen particle whose bond stress ratio reaches this is released."
    )
    band_m: float = Field(
        0.0,
        ge=0,
        le=1000,
        description="Width of a damped band just before the frozen ice, m (0: none; at most the margin).",
    )
    band_damping_per_s: float = Field(
        2.0, ge=0, le=1000, description="Viscous damping rate at the band's frozen side, 1/s."
    )
    rigid: bool = Field(
        True,
        description="Frozen ice moves as one rigid body (carries the load on to the walls); false: "
        "held in place (an anchor, not accurate in a bounded sheet).",
    )
    wall_band_m: float = Field(
        0.0,
        ge=0,
        le=1000,
        description="Ice within this distance of the side and far walls is never frozen, m (0: none).",
    )
    load_release_ratio: float = Field(
        0.25,
        ge=0,
        le=10,
        description="The whole far field is released when a frozen particle's horizontal load (walls, "
        "cone, moving ice) reaches this fraction of one bond's strength sigma_max A (0: never).",
    )


BondPrecision = Literal["double", "mixed"]
"""The bond model's arithmetic (numerics.bond_precision; the driver's ``rubble_bonds precision``)."""
BOND_PRECISIONS: tuple[str, ...] = get_args(BondPrecision)

BondedContacts = Literal["native", "liggghts"]
"""Who computes the Hertz-Mindlin contacts of bonded (and once bonded) neighbours
(numerics.bonded_contacts; the driver's ``rubble_bonds contacts``)."""
BONDED_CONTACTS: tuple[str, ...] = get_args(BondedContacts)

BreakTest = Literal["midstep", "step"]
"""When a bond's break test is taken (numerics.break_test; the driver's ``rubble_bonds break_test``):
on the step's own state ('step', the reference's: the bond is removed in the first state past its
strength) or on the state half a step on ('midstep': removed in the state nearest to it);
engine/native/src/bond_kernel.h, docs/timestep.md."""
BREAK_TESTS: tuple[str, ...] = get_args(BreakTest)

FAR_FIELD_MARGIN_LENGTHS = 3.0
"""Default far-field margin in flexural lengths: a floating sheet's deflection decays as e^(-x/l)."""


class Numerics(_Model):
    dt_s: float | Literal["auto"] = Field("auto", description="Time step, s, or 'auto' (stability bounds).")
    duration_s: float = Field(100.0, ge=1e-3, le=10_000, description="Simulated time, s.")
    output_interval_s: float = Field(0.5, ge=1e-4, le=1000, description="Particle frames every this many s.")
    force_interval_s: float = Field(
        0.01, ge=1e-5, le=100, description="Cone force and metrics every this many s."
    )
    ranks: int | Literal["auto"] = Field(
        "auto", description="MPI ranks, or 'auto': one per 2,500 particles, at most one per core."
    )
    checkpoint_wall_s: float = Field(
        300.0, ge=1e-6, le=1e6, description="Checkpoint at most every this many s of wall time."
    )
    neighbor_skin_d: float = Field(
        0.3,
        ge=0.05,
        le=2.0,
        description="Neighbour-list skin, in particle diameters.",
    )
    lattice_gap_d: float = Field(
        0.0,
        ge=0.0,
        le=1e-4,
        description="Neighbours in the intact sheet start this many particle diameters apart beyond "
        "touching (bonds form at that length); 0 = touching, as the reference. A gap saves neighbour "
        "work; what it costs in accuracy: docs/timestep.md.",
    )
    bond_precision: BondPrecision = Field(
        "double",
        description="Arithmetic of the bond model: 'double', or 'mixed' (single-precision increments "
        "and loads added to a double state: cheaper bonds; cost and accuracy in docs/native.md).",
    )
    bonded_contacts: BondedContacts = Field(
        "native",
        description="Who computes the contacts of bonded (and once bonded) neighbours: 'native' (the "
        "bond model, next to the bond: the same Hertz-Mindlin forces to round-off, for less) or "
        "'liggghts' (its pair style, as for all other pairs; docs/native.md).",
    )
    break_test: BreakTest = Field(
        "midstep",
        description="When a bond's break test is taken: 'midstep' (on the state half a step on: a bond "
        "is removed in the state nearest to its strength) or 'step' (on the step's state, as the "
        "reference and its presets: removed in the first state past it). They differ by O(dt); "
        'docs/timestep.md ("Accuracy") compares them.',
    )
    far_field: FarField = FarField()

    @field_validator("ranks")
    @classmethod
    def _ranks_range(cls, v: int | str) -> int | str:
        if isinstance(v, int) and not 1 <= v <= 256:
            raise ValueError(f"ranks must be 'auto' or in 1..256, got {v}")
        return v

    @field_validator("dt_s")
    @classmethod
    def _dt_positive(cls, v: float | str) -> float | str:
        if isinstance(v, float | int) and not (MIN_DT_S <= float(v) <= 0.1):
            raise ValueError(f"dt_s must be 'auto' or in [{MIN_DT_S:g}, 0.1] s, got {v}")
        return v


class Outputs(_Model):
    bond_frames: bool = Field(True, description="Per-bond state with each particle frame (bond view).")


class Analysis(_Model):
    """Inputs of the analytic loads computed beside the simulated one (engine.loads)."""

    flexural_strength_pa: float | None = Field(
        None,
        ge=1e3,
        le=1e8,
        description="Flexural strength sigma_f for ISO 19906 and Ralston, Pa; none: skip them.",
    )
    rubble_height_m: float | None = Field(
        None,
        ge=0,
        le=100,
        description="Rubble height h_r for ISO 19906, m; none: the simulated mean pile height.",
    )
    rubble_porosity: float = Field(0.3, ge=0, lt=1, description="Rubble porosity e for ISO 19906.")


PRESET_PATTERN = re.compile(r"^[A-Za-z0-9_.\-]{1,24}$")
"""A preset's name (it is written into the deck's first line); the API checks the same."""
PRESET_RULE = "1 to 24 of A-Z a-z 0-9 _ . -"


class CaseSpec(_Model):
    """A complete case."""

    name: str = Field("case", min_length=1, max_length=80, pattern=r"^[A-Za-z0-9_.\- ]+$")
    preset: str | None = Field(
        None, description=f"The preset this case started from, if any ({PRESET_RULE})."
    )
    spec_version: Literal[1] = Field(1, description="The spec format's version (1).")
    sheet: Sheet = Sheet()
    particles: Particles = Particles()
    bonds: Bonds = Bonds()
    cone: Cone = Cone()
    water: Water = Water()
    motion: Motion = Motion()
    numerics: Numerics = Numerics()
    outputs: Outputs = Outputs()
    analysis: Analysis = Analysis()

    @field_validator("preset")
    @classmethod
    def _preset_is_a_word(cls, v: str | None) -> str | None:
        # it is written into the deck's first line: no line breaks, no deck syntax
        if v is not None and not PRESET_PATTERN.match(v):
            raise ValueError(f"{v!r} is not allowed: a preset is {PRESET_RULE}")
        if v is not None and v not in TABLE_2 and v not in FIELD_CASES:
            raise ValueError(
                f"unknown preset {v!r}; known: {', '.join(TABLE_2)} and the field cases "
                f"{', '.join(list(FIELD_CASES)[:2])}, ... (rubble presets)"
            )
        return v


# --- derived values --------------------------------------------------------------------------------


@dataclass(frozen=True)
class Derived:
    """Values that follow from a spec (never typed by a user)."""

    diameter_m: float
    radius_m: float
    particle_mass_kg: float
    bond_radius_m: float
    kn_pa_m: float
    kt_pa_m: float
    tau_max_pa: float
    dt_s: float
    dt_bounds_s: dict[str, float]
    """Critical (stability) steps, s, by name (engine.timestep)."""
    dt_governing: str
    """The smallest critical step's name."""
    dt_auto_s: float
    dt_accuracy_s: dict[str, float]
    """Accuracy limits, s, that 'auto' also keeps to (``bond_breaks``: bonded sheets); not critical steps."""
    dt_auto_by: str
    """What sets 'auto': an accuracy limit's name, or the governing critical step's (then auto is
    AUTO_DT_SAFETY of it)."""
    steps: int
    far_field_margin_m: float

    def as_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


AUTO_DT_SAFETY = timestep.AUTO_DT_SAFETY
"""'auto' takes this fraction of the smallest critical step (engine.timestep, docs/timestep.md)."""


def impact_speed(spec: CaseSpec) -> float:
    """Impact speed, m/s, for the contact bound: the cone's speed or a fall from the cone's top,
    whichever is faster (ice that rode up comes down on the pile)."""
    fall = math.sqrt(2.0 * physics.GRAVITY_M_S2 * spec.cone.height_above_m)
    return max(spec.motion.cone_speed_m_s, fall)


def timestep_bounds(spec: CaseSpec) -> dict[str, float]:
    """Critical time steps, s, of every limit that applies to the scene (engine.timestep).

    Keys: ``p_wave`` (reference eq. 4), ``rayleigh``, ``hertz_contact`` (at :func:`impact_speed`),
    with bonds ``bond_axial``, ``bond_lattice`` (the bonded lattice's highest mode, rotations
    included) and ``bonds_and_contacts`` (the lattice together with the contacts of a particle pinched
    by its neighbours at the cone's speed), with water ``buoyancy`` and, with drag, ``drag``.
    """
    p = spec.particles
    d = physics.particle_diameter(spec.sheet.thickness_m, spec.sheet.layers)
    r = d / 2
    m = physics.sphere_mass(d, p.density_kg_m3)
    e, nu, rho = p.youngs_modulus_pa, p.poisson_ratio, p.density_kg_m3
    restitution = min(p.restitution, spec.cone.restitution)

    def contact(speed_m_s: float) -> float:
        # sphere-sphere (R* = r/2, M* = m/2) and sphere-cone (R* = r, M* = m): the stricter
        return min(
            timestep.hertz_timestep(e, nu, p.restitution, r / 2, m / 2, speed_m_s),
            timestep.hertz_timestep(e, nu, restitution, r, m, speed_m_s),
        )

    bounds = {
        "p_wave": physics.p_wave_timestep(d, e, nu, rho),
        "rayleigh": physics.rayleigh_timestep(r, e, nu, rho),
        "hertz_contact": contact(impact_speed(spec)),
    }
    if spec.bonds.enabled:
        b = spec.bonds
        kn = b.kn_pa_m or physics.bond_stiffness_per_area(e, d)
        kt = b.kt_pa_m or kn
        rb = b.radius_multiplier * r
        bounds["bond_axial"] = timestep.bond_axial_timestep(spec.sheet.layers, m, kn, rb)
        bounds["bond_lattice"] = timestep.bond_lattice_timestep(
            spec.sheet.layers, m, kn, kt, rb, r, cutoff=b.cutoff, damping=b.damping
        )
        # bonds and the contacts of a particle pinched by its neighbours (cone speed) together
        pinched = contact(spec.motion.cone_speed_m_s) / math.sqrt(
            timestep.contact_coordination(spec.sheet.layers)
        )
        bounds["bonds_and_contacts"] = timestep.combined_timestep(bounds["bond_lattice"], pinched)
    if spec.water.enabled:
        bounds["buoyancy"] = timestep.buoyancy_timestep(r, m, spec.water.density_kg_m3)
        if spec.water.drag and spec.water.viscosity_pa_s > 0:
            bounds["drag"] = timestep.drag_timestep(d, m, spec.water.viscosity_pa_s)
    return bounds


def accuracy_limits(bounds: dict[str, float]) -> dict[str, float]:
    """Accuracy limits of the time step, s, for a scene with these critical steps: ``bond_breaks``
    (bonded sheets: :data:`engine.timestep.BOND_STEPS_PER_PERIOD` steps per period of the fastest
    mode of the bonds and contacts together)."""
    if "bonds_and_contacts" not in bounds:
        return {}
    return {"bond_breaks": timestep.bond_break_timestep(bounds["bonds_and_contacts"])}


def governing_bound(bounds: dict[str, float]) -> str:
    """The name of the smallest bound."""
    return min(bounds, key=lambda k: bounds[k])


def derive(spec: CaseSpec) -> Derived:
    p = spec.particles
    d = physics.particle_diameter(spec.sheet.thickness_m, spec.sheet.layers)
    kn = spec.bonds.kn_pa_m or physics.bond_stiffness_per_area(p.youngs_modulus_pa, d)
    kt = spec.bonds.kt_pa_m or kn
    bounds = timestep_bounds(spec)
    accuracy = accuracy_limits(bounds)
    governing = governing_bound(bounds)
    dt_auto, auto_by = AUTO_DT_SAFETY * bounds[governing], governing
    for name, limit in accuracy.items():
        if limit < dt_auto:
            dt_auto, auto_by = limit, name
    dt = dt_auto if spec.numerics.dt_s == "auto" else float(spec.numerics.dt_s)
    return Derived(
        diameter_m=d,
        radius_m=d / 2,
        particle_mass_kg=physics.sphere_mass(d, p.density_kg_m3),
        bond_radius_m=spec.bonds.radius_multiplier * d / 2,
        kn_pa_m=kn,
        kt_pa_m=kt,
        tau_max_pa=spec.bonds.tau_max_pa or spec.bonds.sigma_max_pa,
        dt_s=dt,
        dt_bounds_s=bounds,
        dt_governing=governing,
        dt_auto_s=dt_auto,
        dt_accuracy_s=accuracy,
        dt_auto_by=auto_by,
        far_field_margin_m=spec.numerics.far_field.margin_m
        or FAR_FIELD_MARGIN_LENGTHS
        * physics.flexural_length(
            p.youngs_modulus_pa, p.poisson_ratio, spec.sheet.thickness_m, spec.water.density_kg_m3
        ),
        steps=int(round(spec.numerics.duration_s / dt)),
    )


PARTICLES_PER_RANK = 2_500
"""numerics.ranks = 'auto' gives a rank this many particles at least (docs/benchmarks/performance.md,
"Cost against size")."""


def ranks_for(spec: CaseSpec, n_particles: int, cores: int | None = None) -> int:
    """MPI ranks of a run: the spec's number, or for 'auto' one per PARTICLES_PER_RANK particles, at
    least 1 and at most the machine's cores."""
    if spec.numerics.ranks != "auto":
        return int(spec.numerics.ranks)
    cores = cores or os.cpu_count() or 1
    return max(1, min(cores, n_particles // PARTICLES_PER_RANK))


# --- validation --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Issue:
    """One validation finding: the field path, what is wrong, the value and the limit."""

    field: str
    message: str
    severity: Literal["error", "warning"]

    def __str__(self) -> str:
        return f"{self.severity}: {self.field}: {self.message}"


class SpecError(ValueError):
    """A spec that cannot run; ``issues`` lists every error found."""

    def __init__(self, issues: list[Issue]) -> None:
        self.issues = issues
        super().__init__("; ".join(str(i) for i in issues))


def field_names_at(keys: list[str]) -> list[str]:
    """The field names of the spec's section at ``keys`` (``[]``: the top; ``["sheet"]``: Sheet's)."""

    def is_model(m: Any) -> bool:
        return isinstance(m, type) and issubclass(m, BaseModel)

    model: Any = CaseSpec
    for k in keys:
        field = model.model_fields.get(k) if is_model(model) else None
        model = field.annotation if field is not None else None
    return list(model.model_fields) if is_model(model) else []


def did_you_mean(name: str, known: list[str]) -> str:
    """' (did you mean X?)' for the known name closest to a misspelt one, or ''."""
    close = difflib.get_close_matches(name, known, n=1, cutoff=0.6)
    return f" (did you mean {close[0]}?)" if close else ""


def _pydantic_issues(exc: ValidationError) -> list[Issue]:
    out = []
    for err in exc.errors():
        path = ".".join(str(x) for x in err["loc"])
        value = err.get("input")
        msg = str(err["msg"]).removeprefix("Value error, ")
        if err["type"] == "extra_forbidden" and err["loc"]:
            *parent, last = (str(x) for x in err["loc"])
            msg = "no such field" + did_you_mean(last, field_names_at(parent))
        try:
            got = _short(repr(value))
        except ValueError:  # an int of more digits than Python prints
            got = "an integer of over 4,300 digits"
        out.append(Issue(path or "(root)", f"{msg} (got {got})", "error"))
    return out


class _SpecLoader(yaml.SafeLoader):
    """YAML as the spec reads it: YAML 1.2's numbers, so ``1e-4`` is a float as in JSON (YAML 1.1, which
    PyYAML follows, reads a float without a dot as a string)."""


_SpecLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def read_yaml(text: str) -> Any:
    """A YAML document (a spec, an override's value, a sweep's values) as Python data; raises
    :class:`SpecError` on text that is not YAML."""
    try:
        return yaml.load(text, Loader=_SpecLoader)  # noqa: S506 - a SafeLoader
    except yaml.YAMLError as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise SpecError([Issue("(yaml)", f"not YAML: {first}", "error")]) from None
    except ValueError as exc:  # a number YAML reads but Python will not hold (over 4,300 digits)
        raise SpecError([Issue("(yaml)", f"not a value: {_short(str(exc))}", "error")]) from None


def _short(text: str, limit: int = 80) -> str:
    """``text`` cut to ``limit`` characters (a value echoed in an error may be megabytes long)."""
    return text if len(text) <= limit else f"{text[: limit - 15]}... ({len(text)} characters)"


def parse_spec(data: dict[str, Any]) -> CaseSpec:
    """A spec from a dict; raises :class:`SpecError` listing every invalid field."""
    try:
        return CaseSpec.model_validate(data)
    except ValidationError as exc:
        raise SpecError(_pydantic_issues(exc)) from None


def load_spec(path: Path) -> CaseSpec:
    """A spec from a YAML or JSON file."""
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise SpecError([Issue("(file)", f"cannot read {path}: {exc}", "error")]) from None
    if path.suffix == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise SpecError([Issue("(file)", f"{path} is not JSON: {exc}", "error")]) from None
    else:
        data = read_yaml(text)
    if not isinstance(data, dict):
        raise SpecError([Issue("(root)", f"{path} does not hold a mapping", "error")])
    return parse_spec(data)


def _coerce(text: str) -> Any:
    return read_yaml(text)


def set_field(data: dict[str, Any], path: str, value: Any) -> Issue | None:
    """Set the field at dotted ``path`` of a spec's dumped ``data`` in place; an Issue if there is none
    (the one walker of dotted paths: overrides here and the service's requests use it)."""
    keys = path.split(".")
    node: Any = data
    for k in keys[:-1]:
        node = node.get(k) if isinstance(node, dict) else None
    if not isinstance(node, dict) or keys[-1] not in node:
        hint = did_you_mean(keys[-1], list(node)) if isinstance(node, dict) else ""
        return Issue(path, "no such field" + hint, "error")
    node[keys[-1]] = value
    return None


def apply_overrides(spec: CaseSpec, overrides: list[str]) -> CaseSpec:
    """Return a copy with ``a.b=value`` overrides applied (values parsed as YAML scalars)."""
    data = spec.model_dump()
    issues: list[Issue] = []
    for item in overrides:
        if "=" not in item:
            issues.append(Issue(item, "an override is PATH=VALUE, e.g. sheet.length_m=20", "error"))
            continue
        path, raw = item.split("=", 1)
        try:
            value = _coerce(raw)
        except SpecError as exc:
            issues += [Issue(path.strip(), i.message, "error") for i in exc.issues]
            continue
        problem = set_field(data, path.strip(), value)
        if problem is not None:
            issues.append(Issue(path, problem.message, "error"))
    if issues:
        raise SpecError(issues)
    return parse_spec(data)


def canonical_json(spec: CaseSpec) -> str:
    """Sorted-key, compact JSON of the spec without its name: equal physics, equal text."""
    data = spec.model_dump(mode="json", exclude={"name"})
    return json.dumps(data, sort_keys=True, separators=(",", ":"))


def spec_hash(spec: CaseSpec) -> str:
    """SHA-256 of the canonical JSON and the engine version (for caching identical cases)."""
    h = hashlib.sha256()
    h.update(canonical_json(spec).encode())
    h.update(f"|engine={__version__}".encode())
    return h.hexdigest()


def json_schema() -> dict[str, Any]:
    return CaseSpec.model_json_schema()
