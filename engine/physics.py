"""The reference's formulas, in one place.

Everything here is a pure function of SI quantities. Sources: the study in
``shared/reference/ice-rubbling-3d-dem.txt`` (equations 2-5, Tables 1-2), Potyondy & Cundall (2004) for
the parallel bond, the LIGGGHTS 3.8 headers for the contact models, and ``shared/reference/facts.md``.

Contact model. The reference uses Hertz-Mindlin with a restitution coefficient e = 0.01. Stock LIGGGHTS
``model hertz`` refuses e < 0.05, so rubble uses ``model hertz/stiffness``, whose normal force is

    F_n = k_n' sqrt(R* delta) delta + gamma_n' M* sqrt(R* delta) d(delta)/dt

with per-type-pair constants k_n', gamma_n' (and k_t', gamma_t' for the tangential part). Choosing
k_n' = 4/3 Y* and k_t' = 8 G* makes the elastic part exactly LIGGGHTS' Hertz-Mindlin. The damping law
differs from LIGGGHTS' Hertz (which scales as delta^1/4), so e depends weakly on the impact speed
(about v^0.1 through the damping number); rubble solves the contact ODE for the damping constant that
gives the requested e at a reference impact speed (the cone speed by default). See
:func:`hertz_stiffness_coefficients` and docs/contact.md.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

GRAVITY_M_S2 = 9.81


# --- Geometry of the sheet (reference Table 2) -------------------------------------------------------


def particle_diameter(thickness_m: float, layers: int) -> float:
    """Particle diameter d, m, of an HCP sheet of ``layers`` layers and thickness h, m.

    d = h / (1 + (w - 1) sqrt(2/3)) (reference Table 2): the outer particle surfaces span h.
    """
    if layers < 1:
        raise ValueError(f"layers must be >= 1, got {layers}")
    return thickness_m / (1.0 + (layers - 1) * math.sqrt(2.0 / 3.0))


def sheet_thickness(diameter_m: float, layers: int) -> float:
    """Thickness h, m, of an HCP sheet of ``layers`` layers of spheres of diameter d, m."""
    return diameter_m * (1.0 + (layers - 1) * math.sqrt(2.0 / 3.0))


def sphere_mass(diameter_m: float, density_kg_m3: float) -> float:
    """Mass, kg, of a sphere."""
    return density_kg_m3 * math.pi * diameter_m**3 / 6.0


# --- Parallel bond (Potyondy & Cundall 2004, reference eqs. 2, 3, 5) ---------------------------------


@dataclass(frozen=True)
class BondSection:
    """Cross-section of a parallel bond of radius ``radius_m``: area m^2, I and J m^4."""

    radius_m: float
    area_m2: float
    inertia_m4: float
    polar_m4: float


def bond_section(r_a_m: float, r_b_m: float, lam: float = 1.0) -> BondSection:
    """R_b = lambda min(r_a, r_b); A = pi R_b^2, I = pi R_b^4 / 4, J = pi R_b^4 / 2."""
    rb = lam * min(r_a_m, r_b_m)
    return BondSection(rb, math.pi * rb**2, math.pi * rb**4 / 4.0, math.pi * rb**4 / 2.0)


def bond_stiffness_per_area(youngs_modulus_pa: float, diameter_m: float) -> float:
    """k_n = E / d, N/m^3 (reference eq. 5; the reference sets k_t = k_n)."""
    return youngs_modulus_pa / diameter_m


def bond_stresses(
    fn_n: float, fs_n: float, mt_nm: float, mb_nm: float, section: BondSection, tension_only: bool = False
) -> tuple[float, float]:
    """Normal and shear stress, Pa, of a bond (reference eqs. 2 and 3).

    sigma = |F_n|/A + |M_b| R_b / I  (= |F_n|/(pi R^2) + 4|M_b|/(pi R^3)),
    tau = |F_s|/A + |M_t| R_b / J  (= |F_s|/(pi R^2) + 2|M_t|/(pi R^3)).
    With ``tension_only`` the signed F_n (tension positive) replaces |F_n|, as in Potyondy & Cundall.
    """
    fn_term = fn_n if tension_only else abs(fn_n)
    sigma = fn_term / section.area_m2 + abs(mb_nm) * section.radius_m / section.inertia_m4
    tau = abs(fs_n) / section.area_m2 + abs(mt_nm) * section.radius_m / section.polar_m4
    return sigma, tau


# --- Contact model --------------------------------------------------------------------------------


def effective_youngs_modulus(e1_pa: float, nu1: float, e2_pa: float, nu2: float) -> float:
    """Y* = 1 / ((1 - nu1^2)/E1 + (1 - nu2^2)/E2), Pa (as LIGGGHTS computes Yeff)."""
    return 1.0 / ((1.0 - nu1**2) / e1_pa + (1.0 - nu2**2) / e2_pa)


def effective_shear_modulus(e1_pa: float, nu1: float, e2_pa: float, nu2: float) -> float:
    """G* = 1 / (2(2 - nu1)(1 + nu1)/E1 + 2(2 - nu2)(1 + nu2)/E2), Pa (as LIGGGHTS computes Geff)."""
    return 1.0 / (2.0 * (2.0 - nu1) * (1.0 + nu1) / e1_pa + 2.0 * (2.0 - nu2) * (1.0 + nu2) / e2_pa)


def _rebound(zeta: float) -> float:
    """Restitution of x'' + zeta sqrt(x) x' + x^1.5 = 0, x(0) = 0, x'(0) = sqrt(4/5).

    This is the hertz/stiffness contact made dimensionless with the elastic peak overlap A and the
    time T = sqrt(M* / (k_n' sqrt(R* A))): e is a function of the damping number zeta alone.
    """
    v0 = math.sqrt(0.8)

    def rhs(_t: float, y: np.ndarray) -> list[float]:
        x = max(y[0], 0.0)
        return [y[1], -zeta * math.sqrt(x) * y[1] - x**1.5]

    def back_at_zero(_t: float, y: np.ndarray) -> float:
        return float(y[0])

    back_at_zero.terminal = True  # type: ignore[attr-defined]
    back_at_zero.direction = -1  # type: ignore[attr-defined]
    # An 8th-order adaptive solver at tight tolerances: e to about 1e-9 relative, and several times
    # cheaper than a 4th/5th-order one held to a small maximum step.
    sol = solve_ivp(
        rhs, (0.0, 200.0), [1e-12, v0], method="DOP853", events=back_at_zero, rtol=1e-12, atol=1e-14
    )
    if not sol.t_events[0].size:
        return 0.0
    return float(abs(sol.y_events[0][0][1]) / v0)


_DAMPING_LOCK = threading.Lock()


def damping_number_for_restitution(restitution: float) -> float:
    """The damping number zeta of :func:`_rebound` that gives ``restitution`` (0 < e <= 1).

    About a tenth of a second of ODE solving the first time for each e, then cached. Threads (the service's
    request handlers) asking at once wait for the first one instead of all solving it.
    """
    known = KNOWN_DAMPING_NUMBERS.get(restitution)
    if known is not None:
        return known
    with _DAMPING_LOCK:
        return _damping_number(restitution)


# _damping_number of the spec's default restitution (ice-ice and ice-cone), which would otherwise cost
# a tenth of a second of the first request that validates a spec; tests/engine/test_physics.py
# recomputes it.
KNOWN_DAMPING_NUMBERS: dict[float, float] = {0.01: 3.5643051260466194}


@lru_cache(maxsize=64)
def _damping_number(restitution: float) -> float:
    if not 0.0 < restitution <= 1.0:
        raise ValueError(f"restitution must be in (0, 1], got {restitution}")
    if restitution >= _rebound(0.0):
        return 0.0  # elastic to the ODE's tolerance (it gives 1 - 2e-12 undamped)
    hi = 1.0
    while _rebound(hi) > restitution:
        hi *= 2.0
        if hi > 1e4:
            raise ValueError(f"restitution {restitution} is below what the contact model can reach")
    return float(brentq(lambda z: _rebound(z) - restitution, 0.0, hi, xtol=1e-10, rtol=1e-10))


def hertz_peak_overlap(y_eff_pa: float, r_eff_m: float, m_eff_kg: float, impact_speed_m_s: float) -> float:
    """Peak overlap, m, of an undamped Hertz impact: 1/2 M v^2 = (2/5)(4/3 Y*) sqrt(R*) A^(5/2)."""
    kn = 4.0 / 3.0 * y_eff_pa
    return (5.0 * m_eff_kg * impact_speed_m_s**2 / (4.0 * kn * math.sqrt(r_eff_m))) ** 0.4


@dataclass(frozen=True)
class HertzStiffness:
    """Per-type-pair constants of LIGGGHTS ``model hertz/stiffness`` (kn, kt in Pa; gamman, gammat in
    1/(m s), multiplied there by M* sqrt(R* delta))."""

    kn: float
    kt: float
    gamman: float
    gammat: float


def hertz_stiffness_coefficients(
    youngs_modulus_pa: float,
    poisson_ratio: float,
    restitution: float,
    r_eff_m: float,
    m_eff_kg: float,
    impact_speed_m_s: float,
    other_youngs_modulus_pa: float | None = None,
    other_poisson_ratio: float | None = None,
) -> HertzStiffness:
    """Constants that make ``hertz/stiffness`` Hertz-Mindlin elastic with restitution ``restitution``
    at ``impact_speed_m_s``.

    r_eff_m, m_eff_kg: effective radius and mass of the pair (r/2 and m/2 for two equal spheres; r and
    m against a wall). The second material defaults to the first (the reference gives the cone the
    ice's contact properties).
    """
    e2 = youngs_modulus_pa if other_youngs_modulus_pa is None else other_youngs_modulus_pa
    nu2 = poisson_ratio if other_poisson_ratio is None else other_poisson_ratio
    y_eff = effective_youngs_modulus(youngs_modulus_pa, poisson_ratio, e2, nu2)
    g_eff = effective_shear_modulus(youngs_modulus_pa, poisson_ratio, e2, nu2)
    kn = 4.0 / 3.0 * y_eff
    kt = 8.0 * g_eff
    zeta = damping_number_for_restitution(restitution)
    amp = hertz_peak_overlap(y_eff, r_eff_m, m_eff_kg, impact_speed_m_s)
    gamman = zeta / ((r_eff_m * amp) ** 0.25 * math.sqrt(m_eff_kg / kn))
    # Tangential damping in the same proportion as LIGGGHTS' Hertz-Mindlin: sqrt(S_t / S_n).
    gammat = gamman * math.sqrt(8.0 * g_eff / (2.0 * y_eff))
    return HertzStiffness(kn=kn, kt=kt, gamman=gamman, gammat=gammat)


# --- Water ----------------------------------------------------------------------------------------


def flexural_length(
    youngs_modulus_pa: float, poisson_ratio: float, thickness_m: float, water_density_kg_m3: float
) -> float:
    """Characteristic length, m, of a floating elastic plate: (E h^3 / (12 (1 - nu^2) rho_w g))^(1/4).

    Deflections of a floating ice sheet under a line or point load decay over a few of these lengths
    (Hetenyi's beam on an elastic foundation); 9.9 m for E = 1 GPa, nu = 0.3, h = 1 m, rho_w = 1010.
    """
    rigidity = youngs_modulus_pa * thickness_m**3 / (12.0 * (1.0 - poisson_ratio**2))
    return float((rigidity / (water_density_kg_m3 * GRAVITY_M_S2)) ** 0.25)


def sphere_draft(radius_m: float, density_kg_m3: float, water_density_kg_m3: float) -> float:
    """Depth, m, to which a floating sphere sinks: the cap volume pi h^2 (3r - h)/3 equals the share
    rho/rho_w of the sphere's volume. Raises if the sphere does not float."""
    frac = density_kg_m3 / water_density_kg_m3
    if frac >= 1.0:
        raise ValueError("the sphere is not lighter than water")
    target = frac * 4.0 / 3.0 * math.pi * radius_m**3
    return float(brentq(lambda h: math.pi * h * h * (3 * radius_m - h) / 3.0 - target, 0.0, 2 * radius_m))


def submerged_cap_volume(depth_m: np.ndarray | float, radius_m: float) -> np.ndarray:
    """Submerged volume, m^3, of spheres of ``radius_m`` whose lowest point is ``depth_m`` under water
    (clipped to [0, 2r]): pi h^2 (3r - h) / 3. This is the volume LIGGGHTS' fix buoyancy uses."""
    h = np.clip(np.asarray(depth_m, dtype=np.float64), 0.0, 2.0 * radius_m)
    return np.asarray(math.pi * h * h * (3.0 * radius_m - h) / 3.0)


def floating_offset(
    heights_m: np.ndarray, radius_m: float, density_kg_m3: float, water_density_kg_m3: float
) -> float:
    """Vertical shift, m, that makes a rigid set of spheres (centres at ``heights_m`` relative to the
    waterline before the shift) float: the buoyancy of their submerged caps equals their weight."""
    z = np.asarray(heights_m, dtype=np.float64)
    weight = z.size * density_kg_m3 * 4.0 / 3.0 * math.pi * radius_m**3

    def excess(shift: float) -> float:
        depth = -(z + shift - radius_m)
        return float(submerged_cap_volume(depth, radius_m).sum() * water_density_kg_m3 - weight)

    lo = -(z.max() + radius_m) - 1e-9  # everything under water
    hi = -(z.min() - radius_m)  # everything above
    return float(brentq(excess, lo, hi, xtol=1e-12))


# --- Time step bounds (more in the accuracy issue) ------------------------------------------------


def p_wave_speed(youngs_modulus_pa: float, poisson_ratio: float, density_kg_m3: float) -> float:
    """v_p = sqrt(E (1 - nu) / ((1 + nu)(1 - 2 nu) rho)), m/s (reference eq. 4)."""
    nu = poisson_ratio
    return math.sqrt(youngs_modulus_pa * (1 - nu) / ((1 + nu) * (1 - 2 * nu) * density_kg_m3))


def p_wave_timestep(
    diameter_m: float, youngs_modulus_pa: float, poisson_ratio: float, density_kg_m3: float
) -> float:
    """Reference eq. 4: dt <= d_min / v_p, s (3.107e-4 s for d = 0.38 m, E = 1 GPa, nu = 0.3)."""
    return diameter_m / p_wave_speed(youngs_modulus_pa, poisson_ratio, density_kg_m3)


def rayleigh_timestep(
    radius_m: float, youngs_modulus_pa: float, poisson_ratio: float, density_kg_m3: float
) -> float:
    """Rayleigh time pi r sqrt(rho/G) / (0.1631 nu + 0.8766), s, G = E / (2(1 + nu))."""
    g = youngs_modulus_pa / (2 * (1 + poisson_ratio))
    return math.pi * radius_m * math.sqrt(density_kg_m3 / g) / (0.1631 * poisson_ratio + 0.8766)
