"""engine.cost: a case's size and wall time before it runs, and the warnings about what it will cost."""

from __future__ import annotations

from engine import cost, examples, presets
from engine.spec import apply_overrides, derive, parse_spec


def test_a_preset_at_the_reference_step_is_warned_of_its_cost_and_offered_auto() -> None:
    t61 = presets.preset("T61")  # dt = 1e-5 s for 100 s: 10 M steps
    c = cost.estimate(t61)
    assert c.steps == 10_000_000 and c.particles == 5672 and c.ranks == 2
    assert c.wall_s == cost.START_OVERHEAD_S + 5672 * 10_000_000 / (cost.BONDED_RATE * 2)
    warned = {i.field: i.message for i in cost.cost_issues(t61, c)}
    assert "estimated 3.2 h of wall time" in warned["numerics.duration_s"]
    factor = derive(t61).dt_auto_s / 1e-5
    assert (
        f"{factor:.1f}x below 'auto'" in warned["numerics.dt_s"]
        and "numerics.dt_s=auto" in warned["numerics.dt_s"]
    )


def test_a_short_run_at_auto_gets_no_cost_warning() -> None:
    tiny = parse_spec(examples.tiny_case(1.0))
    assert cost.cost_issues(tiny, cost.estimate(tiny)) == []
    # a fixed step near auto is not "far below" it either
    near = apply_overrides(tiny, [f"numerics.dt_s={0.6 * derive(tiny).dt_auto_s}"])
    assert cost.cost_issues(near, cost.estimate(near)) == []


def test_the_rate_sets_the_wall_time() -> None:
    t52 = presets.preset("T52")  # unbonded: the unbonded rate
    slow, fast = cost.estimate(t52, unbonded_rate=1e6), cost.estimate(t52, unbonded_rate=1e7)
    assert slow.rate_particle_steps_per_s_per_rank == 1e6
    assert (slow.wall_s - cost.START_OVERHEAD_S) == 10 * (fast.wall_s - cost.START_OVERHEAD_S)
