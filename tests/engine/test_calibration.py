"""Three-point bending of a bonded strip: the lattice's modulus and a strength that scales with sigma_max."""

import pytest

from engine import calibration


@pytest.fixture(scope="module")
def strong(tmp_path_factory: pytest.TempPathFactory) -> calibration.BendResult:
    return calibration.bend(calibration.BendTest(sigma_max_pa=9e4), tmp_path_factory.mktemp("strong"))


def test_bending_gives_the_lattice_modulus_and_a_strength_proportional_to_sigma_max(tmp_path, strong) -> None:
    weak = calibration.bend(calibration.BendTest(sigma_max_pa=4.5e4), tmp_path / "weak")
    # the lattice's modulus: the same for both strengths, above kn d = E (shear springs and the bonds'
    # bending stiffness add to the normal springs)
    assert weak.effective_modulus_pa == pytest.approx(strong.effective_modulus_pa, rel=0.02)
    assert 1e9 < strong.effective_modulus_pa < 1.5e9
    assert weak.broken_bonds > 0 and strong.broken_bonds > 0  # it did break
    # brittle, linear-elastic bonds: sigma_f / sigma_max is a property of the geometry
    ratio_weak = weak.flexural_strength_pa / 4.5e4
    ratio_strong = strong.flexural_strength_pa / 9e4
    assert ratio_weak == pytest.approx(ratio_strong, rel=0.03)
    assert 1.2 < ratio_strong < 2.0
    assert strong.deflection_at_peak_m == pytest.approx(2 * weak.deflection_at_peak_m, rel=0.05)
    # choosing sigma_max for a target flexural strength
    assert calibration.sigma_max_for(2 * strong.flexural_strength_pa, strong) == pytest.approx(1.8e5)


def test_lines_are_whole_rows_and_the_strength_is_per_metre_of_them(tmp_path, strong) -> None:
    # 12 m of d = 1 m: rows of 12 and 11 particles (offset by d/2), every one on the load line
    assert strong.width_m == pytest.approx(11.5, abs=0.51) and strong.span_m == pytest.approx(
        12.124, abs=1e-3
    )
    # an 8 m strip: per metre of rows its strength and modulus are those of the 12 m strip, less the
    # free edges' share (a few %); per row on the load line (the earlier test) they would not be
    narrow = calibration.bend(calibration.BendTest(width_m=8.0, sigma_max_pa=9e4), tmp_path / "narrow")
    assert narrow.width_m < strong.width_m - 3
    assert narrow.flexural_strength_pa == pytest.approx(strong.flexural_strength_pa, rel=0.04)
    assert narrow.flexural_strength_pa < strong.flexural_strength_pa
    assert narrow.effective_modulus_pa == pytest.approx(strong.effective_modulus_pa, rel=0.04)
