"""Calibration: a simulated three-point bending test of a bonded beam.

The test gives the flexural strength sigma_f and the effective Young's modulus of the bonded lattice for
given bond parameters (sigma_max, kn, kt, lambda) and layer count, so a user can choose sigma_max for a
target sigma_f (the reference's closing wish). Because the bonds are linear elastic and brittle, the
beam's peak load is proportional to sigma_max at a given geometry: one test fixes the ratio
sigma_f / sigma_max, and :func:`sigma_max_for` scales it.

The beam: an HCP strip of the case's layers and diameter, ``width_m`` wide, its close-packed rows across
it (:func:`_strip`), span about ``span_m`` between two roller supports (one bottom-layer row each, held
in z only), loaded at mid-span by the top-layer row there moving down at a constant ``speed_m_s`` (slow
against the beam's first mode: at 2.5e-4 m/s a 12 m strip of 1 m ice takes about 30 of its periods to
fail; 2e-3 m/s gave peaks up to twice as high through ringing).
No gravity, no water; Hertz-Mindlin contacts as in a case; a light viscous damping (5 % of critical
for the first bending mode) on the free particles keeps the test quasi-static. The load is the force
the beam puts on the loading particles (``fix setforce``'s force before it zeroes it).

Results (:class:`BendResult`): peak load F, sigma_f = 3 F L / (2 b h^2), the effective modulus from the
initial slope k = dF/d(delta), E_eff = k L^3 / (48 I), I = b h^3 / 12, with b the width the rows'
particles represent (particles per row x d) and h the sheet thickness (outer surface to outer surface).

What the ratio sigma_f / sigma_max depends on besides the lattice:

- the width: the strip's free edges are weaker than a sheet's interior, and sigma_f grows with the
  width about as 1/b (2.7 % from 7.5 m to 11.5 m of one layer of d = 1 m), so the 12 m default is within
  about 5 % of a wide sheet's;
- the span against the thickness: 1.34 sigma_max at L/h = 24 and 1.62 at L/h = 12 for one layer of
  d = 1 m (the load line's local stresses add to the bending stress), so strips compare only at the
  same L/h. With kn = E/d and the strip scaled with d, the test gives the same ratio at every d.
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from engine import deck as dk
from engine import native, physics, timestep
from engine.scene.datafile import box_around, write_granular_data
from engine.scene.hcp import hcp_sheet


@dataclass(frozen=True)
class BendTest:
    """A three-point bending test (SI)."""

    layers: int = 1
    thickness_m: float = 1.0
    span_m: float = 12.0
    width_m: float = 12.0
    youngs_modulus_pa: float = 1e9
    poisson_ratio: float = 0.3
    density_kg_m3: float = 900.0
    sigma_max_pa: float = 9e4
    tau_max_pa: float | None = None
    kn_pa_m: float | None = None
    kt_pa_m: float | None = None
    radius_multiplier: float = 1.0
    speed_m_s: float = 2.5e-4


@dataclass(frozen=True)
class BendResult:
    """Peak load N, flexural strength Pa, effective modulus Pa, slope N/m, deflection at the peak m, the
    span L and width b the strength and modulus are for (m; :func:`_strip`), and what was tested."""

    peak_force_n: float
    flexural_strength_pa: float
    effective_modulus_pa: float
    slope_n_m: float
    deflection_at_peak_m: float
    span_m: float
    width_m: float
    particles: int
    broken_bonds: int
    test: dict[str, Any]

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


class CalibrationError(RuntimeError):
    """A bending test that could not be run or read."""


def bend(test: BendTest, folder: Path | None = None, timeout_s: float = 1800.0) -> BendResult:
    """Run one three-point bending test (in ``folder``, or a temporary one) and read its results."""
    if folder is None:
        with tempfile.TemporaryDirectory(prefix="rubble-bend-") as tmp:
            return _bend(test, Path(tmp), timeout_s)
    folder.mkdir(parents=True, exist_ok=True)
    return _bend(test, folder, timeout_s)


@dataclass(frozen=True)
class _Strip:
    positions: np.ndarray  # (N, 3), m
    support: np.ndarray  # (N,) bool: held in z
    load: np.ndarray  # (N,) bool: moved down
    span_m: float  # between the support lines
    width_m: float  # b: the width the particles across the strip represent


def _strip(t: BendTest, d: float) -> _Strip:
    """The strip and its support and load lines. The close-packed rows run across the strip (the sheet's
    lattice turned by 90 degrees), so each line is one whole row of particles, d apart: every particle
    of the width is on it, and a roller is one row. The span is the even number of row spacings nearest
    ``span_m`` (a row at mid-span); b = particles per row x d.

    Rows along the span (the sheet's own orientation) make no clean three-point test: the rows there are
    offset by d/2, so a line through particles of one row misses the next (the earlier test's lines
    took every other row, and its strength followed the number of rows on them, +-10 % between strips
    of 6 and 7 rows), and taking each row's nearest particle puts two bonded particles d/2 apart on
    every support, which clamps it (4x the modulus of a simply supported beam)."""
    s = d * math.sqrt(3.0) / 2.0  # row spacing
    halves = max(1, int(round(t.span_m / (2 * s))))
    span = 2 * halves * s
    pos = hcp_sheet(t.width_m, span + 3 * d, layers=t.layers, diameter_m=d)[:, [1, 0, 2]]
    z_bot, z_top = pos[:, 2].min(), pos[:, 2].max()
    bottom, top = pos[:, 2] < z_bot + 1e-6, pos[:, 2] > z_top - 1e-6
    rows = np.unique(np.round(pos[bottom, 0], 9))
    x_s1 = rows[1]
    x_s2, x_mid = x_s1 + span, x_s1 + span / 2
    support = ((np.abs(pos[:, 0] - x_s1) < s / 2) | (np.abs(pos[:, 0] - x_s2) < s / 2)) & bottom
    # the top layer's row nearest mid-span (on it for odd layer counts; s/3 off for even ones)
    top_rows = np.unique(np.round(pos[top, 0], 9))
    x_load = top_rows[np.argmin(np.abs(top_rows - x_mid))]
    load = (np.abs(pos[:, 0] - x_load) < s / 2) & top
    per_row = np.mean([np.sum(np.abs(pos[bottom, 0] - x) < s / 2) for x in rows])
    return _Strip(pos, support, load, span, float(per_row) * d)


def _bend(t: BendTest, folder: Path, timeout_s: float) -> BendResult:
    d = physics.particle_diameter(t.thickness_m, t.layers)
    r = d / 2
    strip = _strip(t, d)
    pos, support, load, span = strip.positions, strip.support, strip.load, strip.span_m
    length = float(np.ptp(pos[:, 0])) + d
    n = len(pos)
    kn = t.kn_pa_m or physics.bond_stiffness_per_area(t.youngs_modulus_pa, d)
    kt = t.kt_pa_m or kn
    m = physics.sphere_mass(d, t.density_kg_m3)
    dt = timestep.AUTO_DT_SAFETY * min(
        timestep.bond_lattice_timestep(t.layers, m, kn, kt, t.radius_multiplier * r, r),
        physics.p_wave_timestep(d, t.youngs_modulus_pa, t.poisson_ratio, t.density_kg_m3),
    )
    ids = np.arange(1, n + 1)
    if not support.any() or not load.any():
        raise CalibrationError("the strip has no particles on the support or load lines")
    box = box_around(pos, r, margin=(2 * d, 2 * d, max(4 * d, 0.2 * span)))
    write_granular_data(folder / "beam.data", pos, d, t.density_kg_m3, box, 1, dk.N_TYPES)

    b, h = strip.width_m, t.thickness_m
    inertia = b * h**3 / 12.0
    e_guess = kn * d
    # first bending mode of a simply supported beam, for the damping and the loading rate
    mass_per_length = n * m / length
    omega1 = math.pi**2 / span**2 * math.sqrt(e_guess * inertia / mass_per_length)
    f_guess = 2.0 * b * h**2 * t.sigma_max_pa / (3.0 * span)
    delta_guess = f_guess * span**3 / (48.0 * e_guess * inertia)
    travel = 3.0 * delta_guess  # the peak comes at about delta_guess (sigma_f near sigma_max)
    steps = int(math.ceil(travel / t.speed_m_s / dt))
    every = max(1, steps // 2000)

    deck = dk.Deck("rubble calibration: three-point bending of a bonded strip")
    dk.header(deck)
    dk.read_data(deck, "beam.data")
    dk.neighbor(deck, 0.3 * d)
    dk.contact_model(deck, dk.ContactMaterial(t.youngs_modulus_pa, t.poisson_ratio), r, t.density_kg_m3, 0.5)
    dk.timestep(deck, dt)
    sup_ids = " ".join(str(i) for i in ids[support])
    load_ids = " ".join(str(i) for i in ids[load])
    deck.add(
        f"Roller supports (held in z) {span:g} m apart; the load line moves down at {t.speed_m_s:g} m/s.",
        f"group supports id {sup_ids}",
        f"group loadline id {load_ids}",
        "group free subtract all supports loadline",
        "fix integrate all nve/sphere",
        f"fix settle free viscous {dk.num(2 * 0.05 * m * omega1)}",
        "velocity supports set NULL NULL 0.0 units box",
        f"velocity loadline set 0.0 0.0 {dk.num(-t.speed_m_s)} units box",
    )
    dk.bonds(
        deck,
        dk.BondModel(
            kn_pa_m=kn,
            kt_pa_m=kt,
            sigma_max_pa=t.sigma_max_pa,
            tau_max_pa=t.tau_max_pa or t.sigma_max_pa,
            radius_multiplier=t.radius_multiplier,
        ),
    )
    deck.add(
        "Hold the supports in z and the load line entirely; after the bonds, so that setforce sees (and\n"
        "records) their forces too.",
        "fix hold_supports supports setforce NULL NULL 0.0",
        "fix hold_load loadline setforce 0.0 0.0 0.0",
    )
    deck.add(
        "The beam's force on the load line (before setforce zeroes it) and the load line's travel.",
        "variable t equal time",
        "variable fz equal f_hold_load[3]",
        f'fix record all print {every} "${{t}} ${{fz}}" file load.txt screen no title "time fz"',
        f"run {steps}",
    )
    path = deck.write(folder / "in.bend")
    res = native.launch(path, cwd=folder, log_name="log.bend", timeout_s=timeout_s)
    if not res.ok:
        raise CalibrationError(native.failure_reason(res))
    data = np.loadtxt(folder / "load.txt", skiprows=1, ndmin=2)
    time_s, force = data[:, 0], data[:, 1]
    deflection = time_s * t.speed_m_s
    # a running mean over 11 samples (0.5 % of the test) takes the ringing of the strip off the peak
    force = np.convolve(force, np.ones(11) / 11.0, mode="same")
    k_peak = int(np.argmax(force))
    peak = float(force[k_peak])
    # initial slope: fit over the first quarter of the rise to the peak, past the start-up transient
    sel = (deflection > 0.05 * deflection[k_peak]) & (deflection < 0.3 * deflection[k_peak])
    slope = float(np.polyfit(deflection[sel], force[sel], 1)[0]) if sel.sum() >= 3 else float("nan")
    broken = 0
    stats = folder / "bonds.txt"
    if stats.is_file():
        rows = [ln.split() for ln in stats.read_text().splitlines() if ln[:1].isdigit()]
        broken = int(float(rows[-1][3])) if rows else 0
    return BendResult(
        peak_force_n=peak,
        flexural_strength_pa=3.0 * peak * span / (2.0 * b * h**2),
        effective_modulus_pa=slope * span**3 / (48.0 * inertia),
        slope_n_m=slope,
        deflection_at_peak_m=float(deflection[k_peak]),
        span_m=span,
        width_m=b,
        particles=n,
        broken_bonds=broken,
        test=asdict(t),
    )


def sigma_max_for(target_flexural_strength_pa: float, result: BendResult) -> float:
    """sigma_max, Pa, that gives ``target_flexural_strength_pa`` for the geometry of ``result``'s test
    (the peak load of the linear-elastic, brittle lattice scales with sigma_max)."""
    return float(result.test["sigma_max_pa"]) * target_flexural_strength_pa / result.flexural_strength_pa
