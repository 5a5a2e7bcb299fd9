"""The reference's formulas against hand values."""

import math

import pytest

from engine import physics


def test_particle_diameter_matches_table_2() -> None:
    assert physics.particle_diameter(1.0, 1) == 1.0
    assert physics.particle_diameter(0.5, 1) == 0.5
    # Table 2 prints 0.38 m for the "~1 m" three-layer sheet.
    assert physics.particle_diameter(1.0, 3) == pytest.approx(0.38, abs=0.002)
    assert physics.sheet_thickness(physics.particle_diameter(1.0, 3), 3) == pytest.approx(1.0)


def test_bond_section_and_reference_stresses() -> None:
    sec = physics.bond_section(0.5, 0.5)
    assert sec.area_m2 == pytest.approx(math.pi * 0.25)
    assert sec.inertia_m4 == pytest.approx(math.pi * 0.5**4 / 4)
    assert sec.polar_m4 == pytest.approx(2 * sec.inertia_m4)
    # eq. 2: sigma = |Fn|/(pi R^2) + 4|Tt|/(pi R^3); eq. 3: tau = |Ft|/(pi R^2) + 2|Tn|/(pi R^3)
    sigma, tau = physics.bond_stresses(-100.0, 30.0, 7.0, 11.0, sec)
    r = 0.5
    assert sigma == pytest.approx(100 / (math.pi * r**2) + 4 * 11 / (math.pi * r**3))
    assert tau == pytest.approx(30 / (math.pi * r**2) + 2 * 7 / (math.pi * r**3))
    sigma_t, _ = physics.bond_stresses(-100.0, 30.0, 7.0, 11.0, sec, tension_only=True)
    assert sigma_t == pytest.approx(-100 / (math.pi * r**2) + 4 * 11 / (math.pi * r**3))
    assert physics.bond_stiffness_per_area(1e9, 0.38) == pytest.approx(2.63e9, rel=1e-3)


def test_p_wave_bound_is_the_reference_value() -> None:
    # Reference: 3.107e-4 s for d_min = 0.38 m, E = 1 GPa, nu = 0.3, rho = 900.
    assert physics.p_wave_timestep(0.38, 1e9, 0.3, 900) == pytest.approx(3.107e-4, rel=1e-3)


def test_rayleigh_time_matches_liggghts_report() -> None:
    # facts.md: LIGGGHTS reports 2.6 ms for d = 1 m and 0.99 ms for d = 0.38 m.
    assert physics.rayleigh_timestep(0.5, 1e9, 0.3, 900) == pytest.approx(2.6e-3, rel=0.01)
    assert physics.rayleigh_timestep(0.19, 1e9, 0.3, 900) == pytest.approx(0.99e-3, rel=0.01)


def test_draft_of_a_floating_sphere() -> None:
    h = physics.sphere_draft(0.5, 900, 1010)
    cap = math.pi * h * h * (1.5 - h) / 3
    assert cap == pytest.approx(900 / 1010 * 4 / 3 * math.pi * 0.125)
    with pytest.raises(ValueError):
        physics.sphere_draft(0.5, 1100, 1010)


def test_restitution_calibration_round_trip() -> None:
    assert physics.damping_number_for_restitution(1.0) == 0.0
    # just below 1 (the fuzz test's edge): elastic, not a root finder's error
    assert physics.damping_number_for_restitution(math.nextafter(1.0, 0.0)) == 0.0
    for e in (0.5, 0.1, 0.01):
        zeta = physics.damping_number_for_restitution(e)
        assert physics._rebound(zeta) == pytest.approx(e, rel=1e-6)
    with pytest.raises(ValueError):
        physics.damping_number_for_restitution(0.0)
    for e, known in physics.KNOWN_DAMPING_NUMBERS.items():
        assert physics._damping_number(e) == pytest.approx(known, rel=1e-9)


def test_hertz_stiffness_elastic_part_is_hertz_mindlin() -> None:
    c = physics.hertz_stiffness_coefficients(1e9, 0.3, 0.01, 0.25, 235.6, 0.5)
    y = 1 / (2 * (1 - 0.3**2) / 1e9)
    g = 1 / (2 * 2 * (2 - 0.3) * 1.3 / 1e9)
    assert c.kn == pytest.approx(4 / 3 * y)
    assert c.kt == pytest.approx(8 * g)
    assert c.gamman > 0 and c.gammat > 0
