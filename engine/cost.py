"""What a case will cost before it runs: particles, bonds, steps, ranks and the wall time at a
documented throughput.

The throughput is particle-steps per second per MPI rank; the defaults are an order of magnitude
measured on one core (docs/benchmarks/bond_cost.md, docs/service.md "Estimates") and the service
takes its own from its settings (``RUBBLE_BONDED_RATE``, ``RUBBLE_UNBONDED_RATE``). Nothing is built:
the counts are closed forms (engine.scene.counts), whatever the sheet's size.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from engine.spec import CaseSpec, Issue, derive, ranks_for

BONDED_RATE = 2.5e6
"""Bonded particle-steps per second per rank (default)."""
UNBONDED_RATE = 1.0e7
"""Unbonded particle-steps per second per rank (default)."""
START_OVERHEAD_S = 5.0
"""Scene, deck, MPI start and results collection of a small case, s."""
LONG_RUN_S = 3600.0
"""A run estimated above this gets a warning (with what would make it shorter)."""


@dataclass(frozen=True)
class Cost:
    particles: int
    bonds: int
    steps: int
    ranks: int
    dt_s: float
    particle_steps: float
    rate_particle_steps_per_s_per_rank: float
    wall_s: float


def estimate(
    spec: CaseSpec, valid: bool = True, bonded_rate: float = BONDED_RATE, unbonded_rate: float = UNBONDED_RATE
) -> Cost:
    """The case's size and its wall time at the given rates.

    ``valid``: whether engine.validation.validate found no error. Only then is the run's end placed (it
    builds a piece of the sheet and the cone, which a spec with errors may not allow); otherwise the
    steps are the spec's duration's."""
    # the scene's modules (trimesh) only when an estimate is asked for: the service's settings
    # import this module for its default rates
    from engine.scene.build import run_end
    from engine.scene.counts import case_counts

    der = derive(spec)
    # fewer steps than the spec's where the cone reaches the far end of the sheet
    steps = run_end(spec).steps if valid else der.steps
    particles, bonds = case_counts(spec)
    rate = bonded_rate if spec.bonds.enabled else unbonded_rate
    ranks = ranks_for(spec, particles)
    work = float(particles) * steps
    return Cost(
        particles=particles,
        bonds=bonds,
        steps=steps,
        ranks=ranks,
        dt_s=der.dt_s,
        particle_steps=work,
        rate_particle_steps_per_s_per_rank=rate,
        wall_s=START_OVERHEAD_S + work / (rate * ranks),
    )


class Sized(Protocol):
    """What the warnings read of an estimate: a Cost, or the service's Estimate that extends it."""

    @property
    def particles(self) -> int: ...
    @property
    def steps(self) -> int: ...
    @property
    def ranks(self) -> int: ...
    @property
    def wall_s(self) -> float: ...


def _duration(s: float) -> str:
    return f"{s / 3600:.1f} h" if s >= 3600 else f"{s / 60:.0f} min"


def cost_issues(spec: CaseSpec, cost: Sized, rate_setting: str = "the documented rate") -> list[Issue]:
    """Warnings about what a run will cost: a long run, and a fixed step far below 'auto'."""
    der = derive(spec)
    out = []
    if cost.wall_s > LONG_RUN_S:
        out.append(
            Issue(
                "numerics.duration_s",
                f"estimated {_duration(cost.wall_s)} of wall time ({cost.particles} particles, {cost.steps} "
                f"steps, {cost.ranks} rank{'s' if cost.ranks > 1 else ''} at {rate_setting}); a shorter "
                "duration, a smaller sheet or more ranks would shorten it",
                "warning",
            )
        )
    if spec.numerics.dt_s != "auto" and der.dt_auto_s > 2 * der.dt_s:
        factor = der.dt_auto_s / der.dt_s
        out.append(
            Issue(
                "numerics.dt_s",
                f"{der.dt_s:.3g} s is {factor:.1f}x below 'auto' ({der.dt_auto_s:.3g} s), so the run takes "
                f"{factor:.1f}x the steps; that is the reference's protocol (the presets keep it): "
                "numerics.dt_s=auto with numerics.break_test=midstep showed no difference from it "
                "beyond the ensembles' noise (docs/benchmarks/equivalence.md)",
                "warning",
            )
        )
    return out
