"""The time-step bounds against hand values, and 'auto' against every bound of every preset."""

import math

import numpy as np
import pytest

from engine import physics, presets, timestep
from engine import spec as sp
from engine.validation import validate


def test_bond_matrix_is_symmetric_and_rigid_motions_cost_nothing() -> None:
    n = np.array([0.6, 0.0, 0.8])
    k = timestep.bond_stiffness_matrix(n, 0.5, 0.5, 3.0, 2.0, 0.7, 0.4)
    assert np.allclose(k, k.T)
    # rigid translation and rigid rotation about a's centre (b moves by theta x (L n))
    for e in np.eye(3):
        q = np.r_[e, 0, 0, 0, e, 0, 0, 0]
        assert np.allclose(k @ q, 0)
        theta = e
        q = np.r_[np.zeros(3), theta, np.cross(theta, 1.0 * n), theta]
        assert np.allclose(k @ q, 0, atol=1e-12)
    assert np.linalg.eigvalsh(k).min() > -1e-12


def test_two_bonded_spheres_axial_mode_is_the_hand_value() -> None:
    # stretching: force kn A (u_b - u_a) on each, eigenvalue of M^-1 K = 2 kn A / m (m = 1)
    k = timestep.bond_stiffness_matrix(np.array([1.0, 0, 0]), 0.5, 0.5, 1.0, 0.0, 0.0, 0.0)
    assert np.linalg.eigvalsh(k).max() == pytest.approx(2.0)


def test_lattice_axial_bound_of_one_layer_is_the_triangular_lattice_value() -> None:
    # in-plane triangular lattice: sum over the 6 bonds of (n.e)^2 = 3, the zone-boundary mode
    # doubles it: omega_max^2 = 6 kn A / m, dt = 2 / omega_max
    m, kn, rb = 471.2, 1e9, 0.5
    expected = 2.0 / math.sqrt(6.0 * kn * math.pi * rb**2 / m)
    assert timestep.bond_axial_timestep(1, m, kn, rb) == pytest.approx(expected, rel=0.02)
    # a finite patch has slightly lower frequencies: never a smaller (stricter) step than the lattice
    assert timestep.bond_axial_timestep(1, m, kn, rb) >= expected * 0.999


def test_rotations_make_the_lattice_stiffer_and_more_layers_too() -> None:
    m, kn, rb, r = 1.0, 1.0, 0.5, 0.5
    one = timestep.bond_lattice_timestep(1, m, kn, kn, rb, r)
    three = timestep.bond_lattice_timestep(3, m, kn, kn, rb, r)
    assert one < timestep.bond_axial_timestep(1, m, kn, rb)
    assert three < one
    # bond damping lowers the step by sqrt(1 + z^2) - z
    damped = timestep.bond_lattice_timestep(1, m, kn, kn, rb, r, damping=0.75)
    assert damped == pytest.approx(one * 0.5)


def test_damped_verlet_factor_hand_values() -> None:
    assert timestep.damped_verlet_factor(0.0) == 1.0
    assert timestep.damped_verlet_factor(0.75) == pytest.approx(0.5)
    with pytest.raises(ValueError):
        timestep.damped_verlet_factor(-0.1)


def test_p_wave_and_rayleigh_hand_values() -> None:
    # reference eq. 4: 3.107e-4 s for d = 0.38 m, E = 1 GPa, nu = 0.3, rho = 900
    assert physics.p_wave_timestep(0.38, 1e9, 0.3, 900) == pytest.approx(3.107e-4, rel=1e-3)
    g = 1e9 / 2.6
    hand = math.pi * 0.5 * math.sqrt(900 / g) / (0.1631 * 0.3 + 0.8766)
    assert physics.rayleigh_timestep(0.5, 1e9, 0.3, 900) == pytest.approx(hand)
    assert hand == pytest.approx(2.60e-3, rel=1e-2)


def test_hertz_bound_without_damping_is_two_over_omega_at_peak_overlap() -> None:
    e, nu, r, m, v = 1e9, 0.3, 0.25, 235.6, 0.5
    y = e / (2 * (1 - nu**2))
    g = e / (4 * (2 - nu) * (1 + nu))
    delta = (5 * m * v**2 / (4 * (4 / 3 * y) * math.sqrt(r))) ** 0.4
    normal = 2 / math.sqrt(2 * y * math.sqrt(r * delta) / m)
    tangential = 2 / math.sqrt(3.5 * 8 * g * math.sqrt(r * delta) / m)
    assert timestep.hertz_timestep(e, nu, 1.0, r, m, v) == pytest.approx(min(normal, tangential), rel=1e-9)
    # e = 0.01 is heavily damped: the step is smaller
    assert timestep.hertz_timestep(e, nu, 0.01, r, m, v) < 0.7 * min(normal, tangential)
    # faster impacts overlap more and are stiffer
    assert timestep.hertz_timestep(e, nu, 0.01, r, m, 10 * v) < timestep.hertz_timestep(e, nu, 0.01, r, m, v)


def test_hertz_contact_time_hand_value() -> None:
    e, nu, r, m, v = 1e9, 0.3, 0.25, 235.6, 0.5
    y = e / (2 * (1 - nu**2))
    hand = 2.868 * (m**2 / (r * y**2 * v)) ** 0.2
    assert timestep.hertz_contact_time(e, nu, r, m, v) == pytest.approx(hand)


def test_water_bounds_hand_values() -> None:
    k = 1010 * physics.GRAVITY_M_S2 * math.pi * 0.25
    assert timestep.buoyancy_timestep(0.5, 471.2, 1010) == pytest.approx(2 / math.sqrt(k / 471.2))
    assert timestep.drag_timestep(1.0, 471.2, 0.00188) == pytest.approx(2 * 471.2 / (3 * math.pi * 0.00188))
    assert timestep.drag_timestep(1.0, 471.2, 0.0) == math.inf


@pytest.mark.parametrize("name", presets.reference_names())
def test_auto_is_below_every_bound_of_every_preset(name: str) -> None:
    preset = presets.preset(name)
    assert preset.numerics.dt_s == 1e-5  # presets keep the reference's protocol
    auto = sp.apply_overrides(preset, ["numerics.dt_s=auto"])
    der = sp.derive(auto)
    assert der.dt_s == der.dt_auto_s
    assert all(der.dt_s < b for b in der.dt_bounds_s.values())
    stable = sp.AUTO_DT_SAFETY * der.dt_bounds_s[der.dt_governing]
    expected = {"p_wave", "rayleigh", "hertz_contact", "buoyancy", "drag"}
    if preset.bonds.enabled:
        expected |= {"bond_axial", "bond_lattice", "bonds_and_contacts"}
        # bonds and pinched contacts together are never less strict than the lattice alone
        assert der.dt_bounds_s["bonds_and_contacts"] < der.dt_bounds_s["bond_lattice"]
        # bonded: the accuracy limit sets auto, 32 steps per period of the fastest mode (below the
        # stability rule's 0.5 x the critical step: pi / 32 = 0.098 of it)
        assert timestep.BOND_STEPS_PER_PERIOD == 32
        limit = math.pi / 32 * der.dt_bounds_s["bonds_and_contacts"]
        assert der.dt_accuracy_s == {"bond_breaks": pytest.approx(limit)}
        assert der.dt_auto_by == "bond_breaks" and der.dt_s == pytest.approx(limit) and der.dt_s < stable
    else:
        assert der.dt_accuracy_s == {} and der.dt_auto_by == der.dt_governing
        assert der.dt_s == pytest.approx(stable)
    assert set(der.dt_bounds_s) == expected
    # the reference's dt = 1e-5 is far below every bound
    assert sp.derive(preset).dt_s < min(der.dt_bounds_s.values())


def test_which_bound_governs() -> None:
    bonded = sp.derive(sp.apply_overrides(presets.preset("T61"), ["numerics.dt_s=auto"]))
    assert bonded.dt_governing == "bonds_and_contacts"
    unbonded = sp.derive(sp.apply_overrides(presets.preset("T52"), ["numerics.dt_s=auto"]))
    assert unbonded.dt_governing == "hertz_contact"
    dry = sp.derive(sp.apply_overrides(presets.preset("T61"), ["water.enabled=false"]))
    assert "buoyancy" not in dry.dt_bounds_s and "drag" not in dry.dt_bounds_s


def test_new_specs_default_to_auto() -> None:
    assert sp.CaseSpec().numerics.dt_s == "auto"


def test_a_dt_above_the_critical_step_is_a_warning_that_names_the_bound() -> None:
    spec = sp.apply_overrides(presets.preset("T61"), ["numerics.dt_s=5e-4"])
    warnings = [i for i in validate(spec) if i.field == "numerics.dt_s"]
    assert len(warnings) == 1 and warnings[0].severity == "warning"
    assert "bonds_and_contacts critical step 0.000259 s" in warnings[0].message
    assert "'auto' gives 2.55e-05 s" in warnings[0].message
    # stable but above the accuracy limit: a warning that says so
    coarse = sp.apply_overrides(presets.preset("T61"), ["numerics.dt_s=1.3e-4"])
    (warning,) = [i for i in validate(coarse) if i.field == "numerics.dt_s"]
    assert warning.severity == "warning"
    assert warning.message.startswith("0.00013 s is above the bond_breaks accuracy limit 2.55e-05 s: stable")
    assert not [i for i in validate(presets.preset("T61")) if i.field == "numerics.dt_s"]


def test_combined_step_is_springs_in_parallel_and_reproducible() -> None:
    assert timestep.combined_timestep(3.0, 4.0) == pytest.approx(1 / math.sqrt(1 / 9 + 1 / 16))
    assert timestep.combined_timestep(2.0) == 2.0
    assert timestep.contact_coordination(1) == 1.0 and timestep.contact_coordination(3) == 2.0
    # the lattice eigenvalue is the same bits every time (fixed ARPACK start vector); kt = kn / 2 is
    # not in the table of known values, so this computes it
    timestep._patch_eigenvalue.cache_clear()
    a = timestep.bond_lattice_timestep(2, 1.0, 1.0, 0.5, 0.5, 0.5)
    timestep._patch_eigenvalue.cache_clear()
    assert timestep.bond_lattice_timestep(2, 1.0, 1.0, 0.5, 0.5, 0.5) == a


def test_known_lattice_eigenvalues_are_what_the_patch_gives() -> None:
    """The table that spares the service the eigenvalue of the default bonds holds the computed values."""
    assert len(timestep.KNOWN_EIGENVALUES) == 16
    for args, known in timestep.KNOWN_EIGENVALUES.items():
        assert timestep._patch_eigenvalue(*args) == pytest.approx(known, rel=1e-10), args
