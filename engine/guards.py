"""Run-time guards: the limits a case's run is held to, and the one-line reasons when it breaks them.

The native driver checks every :data:`GUARD_EVERY_STEPS` steps (``fix rubble/guard``, see
engine/native/src/run_guard.h): non-finite positions, velocities or spins; particles outside a fixed
face of the box (sides, front, top; the floor and the back shrink-wrap); a particle faster than
:func:`GuardLimits.speed_max_m_s`; a total kinetic energy above :func:`GuardLimits.energy_max_j`. The
bond model stops a run on a bond stretched past ``max_stretch`` and LIGGGHTS on lost atoms
(``thermo_modify lost error``). :func:`explain` turns any of these errors into one line: with a time
step that will help, or, where the particle is jammed between the cone and a wall the cone has come
close to (:data:`JAM_DISTANCE_D`), saying so (a smaller time step does not help there).

The limits are physical budgets, deliberately loose (a run that breaks them has no physical cause to):

* speed: twice the cone's speed plus a free fall from the cone's top (ice that rode up and comes down),
  plus 1 m/s;
* kinetic energy: every particle moving at that speed would be 1/2 M v^2; the budget is the whole
  sheet's weight falling the cone's full height plus moving at twice the cone's speed, which a
  rubbling run cannot exceed (the cone supplies work at its speed and gravity releases at most that
  potential energy; contacts with e = 0.01 and water only take energy away).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from engine import loads, physics
from engine.spec import AUTO_DT_SAFETY, CaseSpec, Derived

if TYPE_CHECKING:
    from engine.scene.build import Scene

GUARD_EVERY_STEPS = 10
"""Steps between two guard checks (cost: one pass over the particles and two reductions)."""

MAX_BOND_STRETCH = 0.5
"""An intact bond longer than (1 + this)(r_a + r_b) stops the run (the bond model's guard)."""

AUTO_FRACTION_TEXT = f"{AUTO_DT_SAFETY:g} x"


@dataclass(frozen=True)
class GuardLimits:
    """Limits of one case's run: speed in m/s, kinetic energy in J, checks every ``every`` steps."""

    speed_max_m_s: float
    energy_max_j: float
    every: int = GUARD_EVERY_STEPS
    max_stretch: float = MAX_BOND_STRETCH


def fall_speed(height_m: float) -> float:
    """Speed, m/s, after a free fall of ``height_m``."""
    return math.sqrt(2.0 * physics.GRAVITY_M_S2 * max(height_m, 0.0))


def _cone_height_m(spec: CaseSpec) -> float:
    """The cone's full height, m: the fall the guards' budgets allow."""
    return spec.cone.height_above_m + spec.cone.depth_below_m


def energy_per_kg(spec: CaseSpec) -> float:
    """The kinetic energy budget per kg of sheet, J/kg: a fall of the cone's height plus moving at twice
    the cone's speed, g H + 1/2 (2 v)^2."""
    return physics.GRAVITY_M_S2 * _cone_height_m(spec) + 0.5 * (2.0 * spec.motion.cone_speed_m_s) ** 2


def limits_for(spec: CaseSpec, n_particles: int, derived: Derived) -> GuardLimits:
    """The guard limits of a case with ``n_particles`` particles."""
    speed = 2.0 * spec.motion.cone_speed_m_s + fall_speed(_cone_height_m(spec)) + 1.0
    energy = n_particles * derived.particle_mass_kg * energy_per_kg(spec)
    return GuardLimits(speed_max_m_s=speed, energy_max_j=energy)


_PATTERNS = [
    (re.compile(r"rubble guard: (.*?); time step"), "numerical instability: {0}"),
    (
        re.compile(r"Lost atoms: original (\d+) current (\d+)"),
        "numerical instability: particles left the box (lost atoms: {0} at the start, {1} now)",
    ),
    (
        re.compile(r"rubble_bonds: (bond \d+-\d+ stretched by \S+ \(r_a \+ r_b\) at step \d+)"),
        "numerical instability: {0}",
    ),
    (
        re.compile(r"rubble_bonds: (bond partner \d+ of atom \d+ is beyond the ghost cutoff at step \d+)"),
        "numerical instability: {0}",
    ),
]


INSTABILITY_PREFIX = "numerical instability: "
"""How :func:`explain` starts the reason of a guard stop (what RunError carries)."""

JAM_PREFIX = "ice jammed between the cone and the "
"""How :func:`explain` starts the reason of a guard stop caused by ice jammed against a wall."""

FALL_PREFIX = "ice fell below the cone with the water off: "
"""How :func:`explain` starts the reason of a guard stop of a sheet that nothing holds up."""

JAM_DISTANCE_D = 5.0
"""Particle diameters: a cone within this of a wall, and a particle within this of the same wall (or
nearer to it than the cone's axis), make a guard stop a jam of ice between them, not a time step
problem (a cone driven at constant speed crushes what it traps against a rigid wall)."""

_TIME = re.compile(r"\bt = (\S+?) s\b")
_STEP = re.compile(r"at step (\d+)")
_ENERGY = re.compile(r"rubble guard: kinetic energy|numerical instability: kinetic energy")
_WHERE = re.compile(r"at x = \(([^,]+), ([^,]+), ([^)]+)\) m")


def is_instability(reason: str) -> bool:
    """Whether a failure reason is one of the guards' (an unstable run, not a bad deck or a crash):
    a raw guard message from the log, or the one-line reason :func:`explain` made of it."""
    return reason.startswith((INSTABILITY_PREFIX, JAM_PREFIX, FALL_PREFIX)) or any(
        pattern.search(reason) for pattern, _ in _PATTERNS
    )


def _when_and_where(reason: str, dt_s: float) -> tuple[float | None, tuple[float, float] | None]:
    """The simulated time, s, and the plan position (x, y), m, a guard message names (None if not)."""
    t: float | None = None
    m = _TIME.search(reason)
    if m:
        t = float(m.group(1))
    else:
        m = _STEP.search(reason)
        if m:
            t = int(m.group(1)) * dt_s
    where = _position(reason)
    return t, (where[:2] if where else None)


def _position(reason: str) -> tuple[float, float, float] | None:
    """The position (x, y, z), m, in the deck's frame that a guard message names (None if none)."""
    w = _WHERE.search(reason)
    return (float(w.group(1)), float(w.group(2)), float(w.group(3))) if w else None


def fell_below_cone(reason: str, scene: Scene) -> bool:
    """Whether a guard stop is a sheet falling in a scene without water: a particle below the cone's
    bottom, or the kinetic energy guard once the sheet can have fallen the cone's height.

    Without buoyancy the sheet falls from the start (1.2 s takes it 7 m down); past the cone's bottom
    it outruns the speed limit, or the whole sheet's fall outgrows the energy budget (the sheet's
    weight over the cone's height), at any time step, which is the scene, not the step.
    """
    if scene.spec.water.enabled:
        return False
    if _ENERGY.search(reason):
        # a free fall's 1/2 (g t)^2 per kg outgrows the budget only after t = sqrt(2 e) / g: a stop
        # sooner is not a fall's
        t, _ = _when_and_where(reason, scene.derived.dt_s)
        return t is not None and t >= math.sqrt(2.0 * energy_per_kg(scene.spec)) / physics.GRAVITY_M_S2
    where = _position(reason)
    return where is not None and where[2] < scene.water_level_z_m - scene.spec.cone.depth_below_m


def wall_jam(reason: str, scene: Scene) -> str | None:
    """The wall a guard stop's particle was jammed against by the cone, worded for :func:`explain`
    (``"far-end wall (...)"``), or None.

    Far-end wall: the cone's front (at the ice's underside) within :data:`JAM_DISTANCE_D` diameters of
    it, or past it, at the time of the finding; side walls: the cone's side that close to one. The
    particle (where the message names one) must be near that wall too: within that distance, or
    nearer to it than the cone's axis (ice trapped between the two). Positions in the deck's frame;
    x and y are the spec's.
    """
    t, where = _when_and_where(reason, scene.derived.dt_s)
    if t is None:
        return None
    near = JAM_DISTANCE_D * scene.derived.diameter_m
    v = scene.spec.motion.cone_speed_m_s
    axis_x = scene.cone_axis_x_m + v * t
    to_far = scene.far_wall_x_m - (scene.cone_front_x_m + v * t)
    if to_far < near and (where is None or where[0] >= min(scene.far_wall_x_m - near, axis_x)):
        state = f"{to_far:.2g} m from it" if to_far >= 0 else f"{-to_far:.2g} m past it"
        return f"far-end wall (the cone's front {state} at t = {t:.4g} s)"
    if where is None or abs(where[0] - axis_x) > scene.cone_half_width_m + near:
        return None  # side walls: only ice beside the cone is trapped by it
    for wall_y, sign in ((scene.side_walls_y_m[1], 1.0), (scene.side_walls_y_m[0], -1.0)):
        to_side = sign * wall_y - scene.cone_half_width_m
        if to_side < near and sign * (wall_y - where[1]) < near:
            return f"side wall at y = {wall_y:.4g} m (the cone's side {max(to_side, 0.0):.2g} m from it)"
    return None


def auto_text(derived: Derived) -> str:
    """What sets 'auto', in words: "0.5 x the bonds_and_contacts bound 0.000259 s" or "the
    bond_breaks accuracy limit" (engine.spec.derive)."""
    if derived.dt_auto_by in derived.dt_accuracy_s:
        return f"the {derived.dt_auto_by} accuracy limit"
    bound = derived.dt_bounds_s[derived.dt_governing]
    return f"{AUTO_FRACTION_TEXT} the {derived.dt_governing} bound {bound:.3g} s"


def _dt_advice(derived: Derived) -> str:
    """A time step to try after a genuine instability: at most half the one in use ('auto' only where
    it is that much smaller: a marginally smaller step would fail the same way)."""
    dt, auto = derived.dt_s, derived.dt_auto_s
    bound = derived.dt_bounds_s[derived.dt_governing]
    text = f"; time step {dt:.3g} s"
    if dt > auto * (1 + 1e-9):
        text += f" is above 'auto' ({auto:.3g} s, {auto_text(derived)}): "
        if auto <= dt / 2:
            return text + "try numerics.dt_s = 'auto'"
        return text + f"try numerics.dt_s = {dt / 2:.3g} s (half of it; 'auto' is not much smaller)"
    return text + (
        f" ('auto' or below, {derived.dt_governing} bound {bound:.3g} s): try numerics.dt_s = "
        f"{dt / 2:.3g} s and please report the case"
    )


def explain(reason: str, derived: Derived | None, scene: Scene | None = None) -> str:
    """One line for a failed run: the guard's finding and, for an instability, what to change.

    ``reason`` is what :func:`engine.native.failure_reason` read from the log; ``derived`` the case's
    derived values (for the time step in use and the auto one); ``scene`` (optional) its geometry, to
    tell ice jammed between the cone and a wall (:func:`wall_jam`: the sheet is too short or too narrow
    for the run, a smaller time step does not help) from a time step that is too large. A run above
    auto is always advised on its time step first.
    """
    for pattern, template in _PATTERNS:
        m = pattern.search(reason)
        if not m:
            continue
        text = template.format(*m.groups())
        # a jam only at or below auto: above it the step is the first suspect (the stability sweep's
        # narrow sheets put every particle near a wall the cone is close to)
        at_auto = derived is None or derived.dt_s <= derived.dt_auto_s * (1 + 1e-9)
        if scene is not None and at_auto and fell_below_cone(reason, scene):
            finding = text.removeprefix(INSTABILITY_PREFIX)
            return (
                f"{FALL_PREFIX}{finding}; nothing holds the sheet up (water.enabled = false) and a smaller "
                "time step will not help: turn the water on or end the run sooner (numerics.duration_s)"
            )
        wall = wall_jam(reason, scene) if scene is not None and at_auto else None
        if wall is not None:
            remedy = (
                "make the sheet longer (sheet.length_m) or the run shorter (numerics.duration_s)"
                if wall.startswith("far")
                else "make the sheet wider (sheet.width_m) or the cone narrower"
            )
            finding = text.removeprefix(INSTABILITY_PREFIX)
            return f"{JAM_PREFIX}{wall}: {finding}; a smaller time step will not help: {remedy}"
        if derived is not None:
            text += _dt_advice(derived)
        return text
    return reason


BREAK_OVERSHOOT_MAX = 3.0
"""A bond that first shows a stress above this multiple of its strength broke within one step at a load
the time step does not resolve (a stable run breaks bonds at 1.0-1.2 x their strength)."""


class BreakMonitor:
    """Reads the break log and the metrics as a run writes them and finds breaks with no physical cause.

    Two findings stop a run (:meth:`check` returns the reason, worded like the native guards'):

    * a bond broke before the cone first touched the ice (the sheet starts at rest in equilibrium, so
      only a numerical instability can load it), more than one metrics interval before the first
      non-zero cone force;
    * a bond's stress at its break exceeded :data:`BREAK_OVERSHOOT_MAX` times its strength.

    The files are read incrementally (the run appends to them after each chunk); a resumed run passes
    the metrics of its earlier segments too (the cone may have touched the ice in one of them).
    """

    def __init__(
        self,
        breaks_path: Path,
        metrics_paths: list[Path],
        sigma_max_pa: float,
        tau_max_pa: float,
        metrics_interval_s: float,
        dt_s: float,
        overshoot_max: float = BREAK_OVERSHOOT_MAX,
    ) -> None:
        self.breaks_path = breaks_path
        self.metrics_paths = metrics_paths  # every segment of a resumed run, the current one last
        self.sigma_max, self.tau_max = sigma_max_pa, tau_max_pa
        self.interval, self.dt = metrics_interval_s, dt_s
        self.overshoot_max = overshoot_max
        self._breaks_pos = 0
        self._metrics_pos = dict.fromkeys(metrics_paths, 0)
        self.first_contact_s = math.inf
        self.metrics_until_s = -math.inf
        self._pending: list[tuple[float, str]] = []  # breaks not yet judged against the contact time
        self.reason: str | None = None

    @staticmethod
    def _read_new(path: Path, pos: int) -> tuple[list[str], int]:
        if not path.is_file():
            return [], pos
        with path.open() as f:
            f.seek(pos)
            text = f.read()
        cut = text.rfind("\n") + 1  # only whole lines; the rest is read next time
        return text[:cut].splitlines(), pos + cut

    def check(self) -> str | None:
        """Read what is new; the first finding (kept) or None."""
        if self.reason:
            return self.reason
        lines = []
        for path in self.metrics_paths:
            new, self._metrics_pos[path] = self._read_new(path, self._metrics_pos[path])
            lines += new
        for ln in lines:
            w = ln.split()
            if not w or not w[0].isdigit():
                continue
            t = int(w[0]) * self.dt
            self.metrics_until_s = max(self.metrics_until_s, t)
            if math.isinf(self.first_contact_s) and loads.in_contact([float(v) for v in w[4:7]]):
                self.first_contact_s = t
        lines, self._breaks_pos = self._read_new(self.breaks_path, self._breaks_pos)
        for ln in lines:
            w = ln.split()
            if len(w) < 10 or not w[0].isdigit():
                continue
            t, sigma, tau = float(w[1]), float(w[8]), float(w[9])
            where = f"bond {w[2]}-{w[3]} at x = ({float(w[4]):.4g}, {float(w[5]):.4g}, {float(w[6]):.4g}) m"
            ratio = max(sigma / self.sigma_max, tau / self.tau_max)
            if ratio > self.overshoot_max:
                self.reason = (
                    f"rubble guard: {where} broke at {ratio:.3g} x its strength within one step at "
                    f"t = {t:.6g} s (a stable run breaks bonds at 1.0-1.2 x); time step {self.dt:.3g} s"
                )
                return self.reason
            self._pending.append((t, where))
        still = []
        for t, where in self._pending:
            if t < self.first_contact_s - self.interval and t <= self.metrics_until_s:
                self.reason = (
                    f"rubble guard: {where} broke at t = {t:.6g} s, before the cone touched the ice"
                    + (f" (at {self.first_contact_s:.4g} s)" if math.isfinite(self.first_contact_s) else "")
                    + f": nothing loaded it; time step {self.dt:.3g} s"
                )
                return self.reason
            if t >= self.first_contact_s - self.interval:
                continue  # explained by contact
            still.append((t, where))
        self._pending = still
        return None
