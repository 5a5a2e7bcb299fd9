"""Three-point bending of a bonded strip: the lattice's modulus and a strength that scales with sigma_max."""

import pytest

from engine import calibration


def test_bending_gives_the_lattice_modulus_and_a_strength_proportional_to_sigma_max(tmp_path) -> None:
    weak = calibration.bend(calibration.BendTest(sigma_max_pa=4.5e4), tmp_path / "weak")
    strong = calibration.bend(calibration.BendTest(sigma_max_pa=9e4), tmp_path / "strong")
    # E_eff = kn d = E for the 1-layer strip (the bond stiffness per area is E / d)
    assert weak.effective_modulus_pa == pytest.approx(1e9, rel=0.05)
    assert strong.effective_modulus_pa == pytest.approx(1e9, rel=0.05)
    assert weak.broken_bonds > 0 and strong.broken_bonds > 0  # it did break
    # brittle, linear-elastic bonds: sigma_f / sigma_max is a property of the geometry
    ratio_weak = weak.flexural_strength_pa / 4.5e4
    ratio_strong = strong.flexural_strength_pa / 9e4
    assert ratio_weak == pytest.approx(ratio_strong, rel=0.03)
    assert 0.5 < ratio_strong < 3.0
    assert strong.deflection_at_peak_m == pytest.approx(2 * weak.deflection_at_peak_m, rel=0.05)
    # choosing sigma_max for a target flexural strength
    assert calibration.sigma_max_for(2 * strong.flexural_strength_pa, strong) == pytest.approx(1.8e5)
