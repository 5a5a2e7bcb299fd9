"""Run-time guards: the limits a case's run is held to, and the one-line reasons when it breaks them.

The native driver checks every :data:`GUARD_EVERY_STEPS` steps (``fix rubble/guard``, see
engine/native/src/run_guard.h): non-finite positions, velocities or spins; particles outside the box;
a particle faster than :func:`GuardLimits.speed_max_m_s`; a total kinetic energy above
:func:`GuardLimits.energy_max_j`. The bond model stops a run on a bond stretched past
``max_stretch`` and LIGGGHTS on lost atoms (``thermo_modify lost error``). :func:`explain` turns any of
these errors into one line with a suggested time step.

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

from engine import physics
from engine.spec import AUTO_DT_SAFETY, CaseSpec, Derived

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


def limits_for(spec: CaseSpec, n_particles: int, derived: Derived) -> GuardLimits:
    """The guard limits of a case with ``n_particles`` particles."""
    height = spec.cone.height_above_m + spec.cone.depth_below_m
    v_cone = spec.motion.cone_speed_m_s
    speed = 2.0 * v_cone + fall_speed(height) + 1.0
    mass = n_particles * derived.particle_mass_kg
    energy = mass * physics.GRAVITY_M_S2 * height + 0.5 * mass * (2.0 * v_cone) ** 2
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
"""How :func:`explain` starts the reason of every guard stop (what RunError carries)."""


def is_instability(reason: str) -> bool:
    """Whether a failure reason is one of the guards' (an unstable run, not a bad deck or a crash):
    a raw guard message from the log, or the one-line reason :func:`explain` made of it."""
    return reason.startswith(INSTABILITY_PREFIX) or any(pattern.search(reason) for pattern, _ in _PATTERNS)


def explain(reason: str, derived: Derived | None) -> str:
    """One line for a failed run: the guard's finding and, for an instability, a time step to try.

    ``reason`` is what :func:`engine.native.failure_reason` read from the log; ``derived`` the case's
    derived values (for the time step in use and the auto one).
    """
    for pattern, template in _PATTERNS:
        m = pattern.search(reason)
        if not m:
            continue
        text = template.format(*m.groups())
        if derived is not None:
            bound = derived.dt_bounds_s[derived.dt_governing]
            text += f"; time step {derived.dt_s:.3g} s"
            if derived.dt_s > derived.dt_auto_s * (1 + 1e-9):
                text += (
                    f" is above 'auto' ({derived.dt_auto_s:.3g} s, {AUTO_FRACTION_TEXT} the "
                    f"{derived.dt_governing} bound {bound:.3g} s): "
                    f"try numerics.dt_s = 'auto' or {derived.dt_s / 2:.3g} s"
                )
            else:
                text += (
                    f" ('auto' or below, {derived.dt_governing} bound {bound:.3g} s): try numerics.dt_s = "
                    f"{derived.dt_s / 2:.3g} s and please report the case"
                )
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
            if math.isinf(self.first_contact_s) and any(float(v) != 0.0 for v in w[4:7]):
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
