"""Stable time-step bounds of the explicit integrator, one function per limit.

LIGGGHTS integrates translation and rotation with velocity Verlet (``fix nve/sphere``). For a linear
system with highest angular frequency omega_max that scheme is stable for ``dt < 2 / omega_max``; a
damping ratio zeta lowers the limit to ``(2 / omega_max)(sqrt(1 + zeta^2) - zeta)``. Every bound here
is such a *critical* step (where the run goes unstable), not a recommended one: ``numerics.dt_s =
"auto"`` takes :data:`AUTO_DT_SAFETY` times the smallest (see :func:`engine.spec.timestep_bounds`, which
decides which bounds apply to a scene, and docs/timestep.md).

The bounds:

* :func:`p_wave_timestep` and :func:`rayleigh_timestep` (in :mod:`engine.physics`): the reference's
  eq. 4 and the Rayleigh-wave time, both from the material alone.
* :func:`bond_lattice_timestep`: the highest mode of the bonded HCP lattice itself, with its real
  coordination (6 neighbours in a layer, 3 more in each adjacent layer), translations and rotations
  coupled through the parallel bonds' normal, shear, twisting and bending stiffness. It is the largest
  eigenvalue of M^-1/2 K M^-1/2 of a lattice patch, computed once per (layers, kt/kn, lambda) and
  scaled; :func:`bond_axial_timestep` is the same with the normal springs and translations only.
* :func:`hertz_timestep`: a Hertz-Mindlin contact at the peak overlap of an impact at a given speed,
  normal and tangential (with the rolling the tangential mode excites), with the contact's damping.
* :func:`combined_timestep`: bonds and contacts acting on the same particles (a particle pinched by
  its neighbours while its bonds still hold), as springs in parallel.
* :func:`buoyancy_timestep` and :func:`drag_timestep`: the water's restoring and drag terms (they never
  govern for ice, but a scene with water has them).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import eigsh

from engine import physics

AUTO_DT_SAFETY = 0.5
"""``dt = "auto"`` is at most this fraction of the smallest critical step (checked by
bench/bench_stability.py)."""

BOND_STEPS_PER_PERIOD = 32
"""``dt = "auto"`` also takes at least this many steps per period of the fastest mode of a bonded
sheet (:func:`bond_break_timestep`): a stable step is not yet an accurate one. A bond's break test is
taken once a step, so a bond breaks up to a step after its stress reached the strength; at half the
critical step (3 steps per period) a small T61 sheet's ensemble fails differently from the
reference's dt = 1e-5 s (docs/timestep.md). 20 steps per period passed the 32-run equivalence on
T61, but one scene of the 500-scene stability sweep (s085, a weak 3-layer sheet hit at 1.19 m/s)
breaks 40 % more bonds from 1.06 x that step on, with every step from 0.16 to 1 x it alike: a margin
of 1.06 where the sweep asks 1.5. At 32 (dt = 2.55e-5 s on T61) that scene departs from 1.7 x auto
(docs/benchmarks/scene_dt_s085.md)."""


SPHERE_INERTIA_FACTOR = 0.4
"""Moment of inertia of a solid sphere, in units of m r^2."""

_PATCH_CELLS = 16  # lattice patch of about 10 x 10 particles per layer for the eigenvalue


def damped_verlet_factor(zeta: float) -> float:
    """sqrt(1 + zeta^2) - zeta: how much a damping ratio ``zeta`` lowers the Verlet limit 2/omega."""
    if zeta < 0:
        raise ValueError(f"damping ratio must be >= 0, got {zeta}")
    return math.sqrt(1.0 + zeta * zeta) - zeta


def _skew(r: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])


def bond_stiffness_matrix(
    n: np.ndarray, arm_a_m: float, arm_b_m: float, kn_a: float, kt_a: float, kn_i: float, kt_j: float
) -> np.ndarray:
    """12 x 12 stiffness of one parallel bond, dofs (u_a, theta_a, u_b, theta_b) in m and rad.

    ``n``: unit axis from a to b; the contact point lies ``arm_a_m`` from a and ``arm_b_m`` from b along
    it. Strains: the relative displacement of the two material points at the contact,
    u_c = (u_b + theta_b x r_b) - (u_a + theta_a x r_a), and the relative rotation w = theta_b - theta_a;
    energy 1/2 [kn A (u_c.n)^2 + kt A |u_c,s|^2 + kt J (w.n)^2 + kn I |w_s|^2] (Potyondy & Cundall
    2004, the same increments as engine/native/src/bond_kernel.h). kn_a = kn A, kt_a = kt A (N/m),
    kn_i = kn I, kt_j = kt J (N m/rad).
    """
    n = np.asarray(n, dtype=np.float64)
    ra, rb = arm_a_m * n, -arm_b_m * n
    eye = np.eye(3)
    nn = np.outer(n, n)
    b = np.zeros((6, 12))
    # theta x r = -[r]x theta
    b[0:3, 0:3] = -eye
    b[0:3, 3:6] = _skew(ra)
    b[0:3, 6:9] = eye
    b[0:3, 9:12] = -_skew(rb)
    b[3:6, 3:6] = -eye
    b[3:6, 9:12] = eye
    dmat = np.zeros((6, 6))
    dmat[0:3, 0:3] = kn_a * nn + kt_a * (eye - nn)
    dmat[3:6, 3:6] = kt_j * nn + kn_i * (eye - nn)
    return np.asarray(b.T @ dmat @ b)


# _patch_eigenvalue of the spec's default bonds (kt = kn, lambda = 1, cutoff 1.1) for 1 to 8 layers,
# (full, axial only): each costs 0.05-1 s to compute, and the service validates specs on request.
# tests/engine/test_timestep.py recomputes every entry.
KNOWN_EIGENVALUES: dict[tuple[int, float, float, float, bool], float] = {
    (1, 1.0, 1.0, 1.1, False): 29.82391934960448,
    (2, 1.0, 1.0, 1.1, False): 36.044127392243404,
    (3, 1.0, 1.0, 1.1, False): 41.188091412322585,
    (4, 1.0, 1.0, 1.1, False): 41.731468692694804,
    (5, 1.0, 1.0, 1.1, False): 41.95000150480121,
    (6, 1.0, 1.0, 1.1, False): 42.05959852494884,
    (7, 1.0, 1.0, 1.1, False): 42.12151664361173,
    (8, 1.0, 1.0, 1.1, False): 42.16002843765683,
    (1, 1.0, 1.0, 1.1, True): 5.942596096813899,
    (2, 1.0, 1.0, 1.1, True): 6.771671125132434,
    (3, 1.0, 1.0, 1.1, True): 7.334141202893784,
    (4, 1.0, 1.0, 1.1, True): 7.541808829416539,
    (5, 1.0, 1.0, 1.1, True): 7.657075501883966,
    (6, 1.0, 1.0, 1.1, True): 7.7416048306308,
    (7, 1.0, 1.0, 1.1, True): 7.7931463815854505,
    (8, 1.0, 1.0, 1.1, True): 7.82711158045318,
}


def _lattice_eigenvalue(layers: int, kt_over_kn: float, lam: float, cutoff: float, axial_only: bool) -> float:
    """:func:`_patch_eigenvalue`, from :data:`KNOWN_EIGENVALUES` where it holds the arguments."""
    known = KNOWN_EIGENVALUES.get((layers, kt_over_kn, lam, cutoff, axial_only))
    return known if known is not None else _patch_eigenvalue(layers, kt_over_kn, lam, cutoff, axial_only)


@lru_cache(maxsize=64)
def _patch_eigenvalue(layers: int, kt_over_kn: float, lam: float, cutoff: float, axial_only: bool) -> float:
    """Largest eigenvalue of M^-1/2 K M^-1/2 for a patch of HCP lattice with d = 1 m, m = 1 kg and
    kn A = 1 N/m, in 1/s^2 (so the real one is this times kn A / m)."""
    from engine.scene.hcp import hcp_sheet  # the lattice itself, not a copy of it

    xyz = hcp_sheet(float(_PATCH_CELLS), float(_PATCH_CELLS), layers=layers, diameter_m=1.0)
    n_p = xyz.shape[0]
    r = 0.5
    rb = lam * r
    area = math.pi * rb * rb
    kn = 1.0 / area
    kt = kt_over_kn * kn
    kn_a, kt_a = kn * area, kt * area
    kn_i, kt_j = kn * math.pi * rb**4 / 4.0, kt * math.pi * rb**4 / 2.0
    if axial_only:
        kt_a = kn_i = kt_j = 0.0
    rows: list[np.ndarray] = []
    cols: list[np.ndarray] = []
    vals: list[np.ndarray] = []
    from scipy.spatial import cKDTree

    pairs = cKDTree(xyz).query_pairs(cutoff * 2 * r, output_type="ndarray")
    for i, j in pairs:
        d = xyz[j] - xyz[i]
        length = float(np.linalg.norm(d))
        k = bond_stiffness_matrix(d / length, 0.5 * length, 0.5 * length, kn_a, kt_a, kn_i, kt_j)
        idx = np.r_[6 * i : 6 * i + 6, 6 * j : 6 * j + 6]
        rows.append(np.repeat(idx, 12))
        cols.append(np.tile(idx, 12))
        vals.append(k.ravel())
    kmat = sp.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(6 * n_p, 6 * n_p)
    )
    inertia = SPHERE_INERTIA_FACTOR * r * r
    inv_sqrt_m = np.tile(np.r_[np.ones(3), np.full(3, 1.0 / math.sqrt(inertia))], n_p)
    scale = sp.diags(inv_sqrt_m)
    a = (scale @ kmat @ scale).tocsc()
    if axial_only:
        # rotations carry no stiffness here; keep only the translational dofs
        keep = np.concatenate([np.arange(6 * p, 6 * p + 3) for p in range(n_p)])
        a = a[keep][:, keep]
    # a fixed start vector: ARPACK's default is random, which made the bound differ in its last bits
    # from one process to the next (and so the auto dt and the spec's runs)
    v0 = np.ones(a.shape[0])
    lam_max = eigsh(a, k=1, which="LA", return_eigenvectors=False, tol=1e-8, v0=v0)[0]
    return float(lam_max)


def bond_lattice_timestep(
    layers: int,
    mass_kg: float,
    kn_pa_m: float,
    kt_pa_m: float,
    bond_radius_m: float,
    particle_radius_m: float,
    cutoff: float = 1.1,
    damping: float = 0.0,
) -> float:
    """Critical step, s, of a bonded HCP sheet of equal spheres: 2 / omega_max of its highest mode
    (translations and rotations, all four bond stiffnesses), times the damping factor of a bond
    damping ratio ``damping``."""
    lam = bond_radius_m / particle_radius_m
    area = math.pi * bond_radius_m**2
    ev = _lattice_eigenvalue(layers, round(kt_pa_m / kn_pa_m, 12), round(lam, 12), cutoff, False)
    # Rotational terms scale with r^2 on both sides (stiffness and inertia), so the patch of d = 1 m
    # carries over to any d once kn A / m is applied.
    omega = math.sqrt(ev * kn_pa_m * area / mass_kg)
    return 2.0 / omega * damped_verlet_factor(damping)


def bond_axial_timestep(layers: int, mass_kg: float, kn_pa_m: float, bond_radius_m: float) -> float:
    """Critical step, s, of the lattice's normal springs alone (translations only): the axial limit."""
    area = math.pi * bond_radius_m**2
    ev = _lattice_eigenvalue(layers, 1.0, 1.0, 1.1, True)
    return 2.0 / math.sqrt(ev * kn_pa_m * area / mass_kg)


def hertz_timestep(
    youngs_modulus_pa: float,
    poisson_ratio: float,
    restitution: float,
    r_eff_m: float,
    m_eff_kg: float,
    impact_speed_m_s: float,
) -> float:
    """Critical step, s, of a Hertz-Mindlin contact at the peak overlap of an impact at
    ``impact_speed_m_s`` (the stiffest it gets), with the damping rubble gives it for ``restitution``.

    Normal: tangent stiffness dF/d(delta) = 2 Y* sqrt(R* delta) on the mass M*. Tangential: Mindlin
    8 G* sqrt(R* delta), where the contact point also moves by rolling, which for solid spheres makes
    the mode 3.5 times stiffer per unit mass (1/M* + r^2/I* summed over the bodies). Each with its
    damping ratio at that overlap; the smaller step is returned.
    """
    y_eff = physics.effective_youngs_modulus(
        youngs_modulus_pa, poisson_ratio, youngs_modulus_pa, poisson_ratio
    )
    g_eff = physics.effective_shear_modulus(
        youngs_modulus_pa, poisson_ratio, youngs_modulus_pa, poisson_ratio
    )
    coef = physics.hertz_stiffness_coefficients(
        youngs_modulus_pa, poisson_ratio, restitution, r_eff_m, m_eff_kg, impact_speed_m_s
    )
    delta = physics.hertz_peak_overlap(y_eff, r_eff_m, m_eff_kg, impact_speed_m_s)
    root = math.sqrt(r_eff_m * delta)
    out = []
    for stiff, gamma, mass_factor in (
        (2.0 * y_eff * root, coef.gamman, 1.0),
        (8.0 * g_eff * root, coef.gammat, 3.5),
    ):
        k_per_m = stiff * mass_factor / m_eff_kg
        c_per_m = gamma * root * mass_factor
        omega = math.sqrt(k_per_m)
        zeta = c_per_m / (2.0 * omega)
        out.append(2.0 / omega * damped_verlet_factor(zeta))
    return min(out)


def hertz_contact_time(
    youngs_modulus_pa: float, poisson_ratio: float, r_eff_m: float, m_eff_kg: float, impact_speed_m_s: float
) -> float:
    """Duration, s, of an elastic Hertz impact: 2.868 (M*^2 / (R* Y*^2 v))^(1/5) (Johnson 1985)."""
    y_eff = physics.effective_youngs_modulus(
        youngs_modulus_pa, poisson_ratio, youngs_modulus_pa, poisson_ratio
    )
    return 2.868 * (m_eff_kg**2 / (r_eff_m * y_eff**2 * impact_speed_m_s)) ** 0.2


def bond_break_timestep(critical_s: float) -> float:
    """The largest step, s, that takes :data:`BOND_STEPS_PER_PERIOD` steps per period of the mode whose
    critical step is ``critical_s`` (period = pi x critical step, as omega = 2 / critical step): an
    accuracy limit for the bond breaks, not a stability one."""
    return math.pi * critical_s / BOND_STEPS_PER_PERIOD


def combined_timestep(*critical_steps_s: float) -> float:
    """Critical step, s, of stiffnesses acting together: 1 / sqrt(sum 1/dt_i^2).

    By Weyl's inequality the largest eigenvalue of a sum of stiffness matrices is at most the sum of
    their largest eigenvalues, and omega^2 = (2/dt)^2, so this is a safe (never too large) step for
    bonds and contacts loading the same particles at once.
    """
    return 1.0 / math.sqrt(sum(1.0 / d**2 for d in critical_steps_s))


CONTACT_COORDINATION = {1: 1.0, 2: 2.0}
"""How many times stiffer the contacts of a particle pinched by its neighbours are than one impact's,
by layer count (1 layer; 2 and more): a loose particle in a multi-layer sheet has neighbours above and
below too (docs/timestep.md, docs/benchmarks/stability.md)."""


def contact_coordination(layers: int) -> float:
    return CONTACT_COORDINATION[1 if layers <= 1 else 2]


def buoyancy_timestep(radius_m: float, mass_kg: float, water_density_kg_m3: float) -> float:
    """Critical step, s, of a floating sphere's heave: restoring stiffness rho_w g pi r^2 (the
    waterplane at the centre, the largest)."""
    k = water_density_kg_m3 * physics.GRAVITY_M_S2 * math.pi * radius_m**2
    return 2.0 / math.sqrt(k / mass_kg)


def drag_timestep(diameter_m: float, mass_kg: float, viscosity_pa_s: float) -> float:
    """Critical step, s, of explicit Stokes drag 3 pi mu d v: 2 m / c."""
    c = 3.0 * math.pi * viscosity_pa_s * diameter_m
    return math.inf if c == 0 else 2.0 * mass_kg / c
