"""``rubble verify``: small real LIGGGHTS runs whose answers are known in closed form.

Each case writes a deck and a data file into a folder of its own, runs the native driver, reads what
the run wrote, and returns :class:`Check` rows: expected value, measured value, relative (or absolute)
error, tolerance, pass. The cases (issue "Engine foundation"):

1. ``stiffness``: two free bonded spheres oscillate in one of the bond's four modes (axial, shear,
   twisting, bending); the stiffness measured from the period equals the parallel-bond formula.
2. ``strength``: spheres driven apart (fix move) break the bond at sigma_max A (tension),
   tau_max A (shear), tau_max J / R (twist), sigma_max I / R (bending); the last force/torque the
   bond carried is read from the particle dump, not from the bond model.
3. ``cantilever``: a clamped chain of bonded spheres under a tip load deflects as an Euler-Bernoulli
   beam with E = kn d and the bond's I; pulled along its axis it stretches as P L / (E A).
4. ``contact``: a sphere hitting a wall, two spheres hitting each other: restitution 0.01; a sphere
   in water settles at the analytic draft (rho_ice 900, rho_water 1010); a submerged sphere's speed
   and spin decay at the Stokes rates.
5. ``parallel``: a bonded sheet that fractures runs the same on 1 and 2 MPI ranks, and a run
   checkpointed and resumed equals an uninterrupted one.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from engine import deck as dk
from engine import native, physics
from engine.outputs import read_dump, read_table
from engine.scene.datafile import box_around, write_granular_data
from engine.scene.hcp import hcp_sheet
from engine.spec import BOND_PRECISIONS, UNBREAKABLE_PA

E_PA = 1e9
NU = 0.3
RHO_ICE = 900.0
RHO_WATER = 1010.0
D_M = 1.0
R_M = D_M / 2
KN = physics.bond_stiffness_per_area(E_PA, D_M)  # 1e9 N/m^3, reference eq. 5


@dataclass
class Check:
    """One verified quantity. ``mode`` 'rel': |measured/expected - 1| <= tolerance; 'abs':
    |measured - expected| <= tolerance (in ``unit``)."""

    case: str
    quantity: str
    expected: float
    measured: float
    tolerance: float
    unit: str = ""
    mode: str = "rel"

    @property
    def error(self) -> float:
        if self.mode == "abs":
            return abs(self.measured - self.expected)
        if self.expected == 0:
            return math.inf if self.measured != 0 else 0.0
        return abs(self.measured / self.expected - 1.0)

    @property
    def passed(self) -> bool:
        return math.isfinite(self.measured) and self.error <= self.tolerance

    def as_dict(self) -> dict[str, object]:
        return {**asdict(self), "error": self.error, "passed": self.passed}


class VerifyError(RuntimeError):
    """A verification run failed to run (as opposed to running and missing its tolerance)."""


# --- shared scaffolding ------------------------------------------------------------------------


def _deck(
    title: str,
    data_file: str,
    dt_s: float,
    processors: Sequence[int] | None = None,
    restart_file: str | None = None,
    impact_speed_m_s: float = 0.5,
) -> dk.Deck:
    d = dk.Deck(title)
    dk.header(d, processors)
    if restart_file:
        d.add("Continue from a checkpoint.", f"read_restart {dk.word(restart_file)}")
    else:
        dk.read_data(d, data_file)
    dk.neighbor(d, 0.1 * D_M)
    dk.contact_model(d, dk.ContactMaterial(), R_M, RHO_ICE, impact_speed_m_s)
    dk.timestep(d, dt_s)
    return d


def _write_data(
    folder: Path,
    positions: NDArray[np.float64],
    velocities: NDArray[np.float64] | None = None,
    omegas: NDArray[np.float64] | None = None,
    margin: float = 2.0,
) -> str:
    box = box_around(positions, R_M, margin)
    write_granular_data(
        folder / "particles.data", positions, D_M, RHO_ICE, box, 1, dk.N_TYPES, velocities, omegas
    )
    return "particles.data"


def _run(folder: Path, deck: dk.Deck, ranks: int = 1, name: str = "in.rubble") -> native.RunResult:
    path = deck.write(folder / name)
    result = native.launch(path, ranks=ranks, cwd=folder, log_name=f"log.{name}", timeout_s=300)
    if not result.ok:
        raise VerifyError(f"{folder.name}/{name}: {native.failure_reason(result)}")
    return result


def _zero_crossing_period(t: NDArray[np.float64], s: NDArray[np.float64]) -> float:
    """Period of an oscillating, zero-mean signal from its interpolated zero crossings, s."""
    idx = np.nonzero(np.signbit(s[:-1]) != np.signbit(s[1:]))[0]
    if idx.size < 3:
        return math.nan
    tc = t[idx] - s[idx] * (t[idx + 1] - t[idx]) / (s[idx + 1] - s[idx])
    return float(2.0 * (tc[-1] - tc[0]) / (tc.size - 1))


def _series(frames: list, column: str, row: int) -> NDArray[np.float64]:
    return np.array([f[column][row] for f in frames])


def _bond(
    precision: str,
    sigma_max: float = UNBREAKABLE_PA,
    tau_max: float = UNBREAKABLE_PA,
    damping: float = 0.0,
    contacts: str = "native",
) -> dk.BondModel:
    return dk.BondModel(
        kn_pa_m=KN,
        kt_pa_m=KN,
        sigma_max_pa=sigma_max,
        tau_max_pa=tau_max,
        damping=damping,
        precision=precision,
        contacts=contacts,
    )


# --- 1. stiffness --------------------------------------------------------------------------------


def case_stiffness(folder: Path, precision: str = "double") -> list[Check]:
    """Two free spheres 1.05 d apart (no contact), one pair per bond mode, 4,000 steps of 1e-5 s."""
    gap = 1.05 * D_M
    v0, w0 = 1e-3, 1e-3
    pos, vel, omg = [], [], []
    modes = ["axial", "shear", "twist", "bend"]
    for k, mode in enumerate(modes):
        y = 3.0 * k
        pos += [(-gap / 2, y, 0.0), (gap / 2, y, 0.0)]
        va = {"axial": (-v0, 0, 0), "shear": (0, 0, -v0)}.get(mode, (0, 0, 0))
        wa = {"twist": (-w0, 0, 0), "bend": (0, -w0, 0)}.get(mode, (0, 0, 0))
        vel += [va, tuple(-c for c in va)]
        omg += [wa, tuple(-c for c in wa)]
    data = _write_data(folder, np.array(pos), np.array(vel), np.array(omg))
    dt = 1e-5
    d = _deck("verify: bond stiffness from oscillation periods", data, dt)
    d.add("Integrate all spheres.", "fix integrate all nve/sphere")
    dk.bonds(d, _bond(precision))
    dk.dump_particles(d, 1, "particles.dump")
    d.add("Run.", "run 4000")
    _run(folder, d)
    frames = read_dump(folder / "particles.dump")
    t = np.array([f.step for f in frames]) * dt

    m = physics.sphere_mass(D_M, RHO_ICE)
    ip = 0.4 * m * R_M**2
    sec = physics.bond_section(R_M, R_M)
    arm = gap / 2
    checks = []
    for k, mode in enumerate(modes):
        a, b = 2 * k, 2 * k + 1
        if mode == "axial":
            xa = np.stack([_series(frames, c, a) for c in "xyz"], 1)
            xb = np.stack([_series(frames, c, b) for c in "xyz"], 1)
            s = np.linalg.norm(xb - xa, axis=1) - gap
            w = 2 * math.pi / _zero_crossing_period(t, s)
            checks.append(Check("stiffness", "axial kn*A", KN * sec.area_m2, m * w * w / 2, 0.01, "N/m"))
        elif mode == "shear":
            s = (
                _series(frames, "vz", b)
                + arm * _series(frames, "omegay", b)
                - _series(frames, "vz", a)
                + arm * _series(frames, "omegay", a)
            )
            w = 2 * math.pi / _zero_crossing_period(t, s)
            measured = w * w / (2 / m + 2 * arm * arm / ip)
            checks.append(Check("stiffness", "shear kt*A", KN * sec.area_m2, measured, 0.01, "N/m"))
        elif mode == "twist":
            s = _series(frames, "omegax", b) - _series(frames, "omegax", a)
            w = 2 * math.pi / _zero_crossing_period(t, s)
            checks.append(
                Check("stiffness", "twist kt*J", KN * sec.polar_m4, ip * w * w / 2, 0.01, "N m/rad")
            )
        else:
            s = _series(frames, "omegay", b) - _series(frames, "omegay", a)
            w = 2 * math.pi / _zero_crossing_period(t, s)
            checks.append(
                Check("stiffness", "bending kn*I", KN * sec.inertia_m4, ip * w * w / 2, 0.01, "N m/rad")
            )
    return checks


# --- 2. strength ---------------------------------------------------------------------------------


def case_strength(folder: Path, precision: str = "double") -> list[Check]:
    """Bonds loaded at constant rate by prescribed motion until they break (sigma = tau = 9e4 Pa)."""
    gap = 1.05 * D_M
    sigma_max = tau_max = 9e4
    dt = 1e-5
    # Rates chosen so a bond breaks after about 10,000 steps: each step adds 1e-4 of the strength.
    n_break = 10_000
    v = (sigma_max / KN) / (n_break * dt)  # m/s: extension at break sigma_max / kn
    w = (sigma_max / (KN * R_M)) / (2 * n_break * dt)  # rad/s each: relative angle at break sigma/(kn R)
    modes = ["tension", "shear", "twist", "bend"]
    pos = []
    for k in range(len(modes)):
        pos += [(-gap / 2, 3.0 * k, 0.0), (gap / 2, 3.0 * k, 0.0)]
    data = _write_data(folder, np.array(pos))
    d = _deck("verify: bond strength under prescribed motion", data, dt)
    period = 2 * math.pi / w
    d.add(
        "Prescribed motion (no integration): ids 2 (tension) and 4 (shear) translate; 5/6 twist about x\n"
        "and 7/8 bend about y, each sphere spinning about its own centre in opposite senses.",
        "group pull id 2",
        "group slide id 4",
        "group twa id 5",
        "group twb id 6",
        "group bda id 7",
        "group bdb id 8",
        f"fix m_pull pull move linear {dk.num(v)} 0 0",
        f"fix m_slide slide move linear 0 0 {dk.num(v)}",
        f"fix m_twa twa move rotate {dk.num(pos[4][0])} {dk.num(pos[4][1])} 0 -1 0 0 {dk.num(period)}",
        f"fix m_twb twb move rotate {dk.num(pos[5][0])} {dk.num(pos[5][1])} 0 1 0 0 {dk.num(period)}",
        f"fix m_bda bda move rotate {dk.num(pos[6][0])} {dk.num(pos[6][1])} 0 0 -1 0 {dk.num(period)}",
        f"fix m_bdb bdb move rotate {dk.num(pos[7][0])} {dk.num(pos[7][1])} 0 0 1 0 {dk.num(period)}",
    )
    dk.bonds(d, _bond(precision, sigma_max, tau_max))
    d.add(
        "Forces and torques on the driven spheres every step.",
        "group driven id 2 4 6 8",
        "dump loads driven custom 1 loads.dump id fx fy fz tqx tqy tqz",
        'dump_modify loads sort id format "%d %.17g %.17g %.17g %.17g %.17g %.17g"',
    )
    d.add("Run.", f"run {int(1.05 * n_break)}")
    _run(folder, d)
    breaks = read_table(folder / "breaks.txt")
    loads = {f.step: f for f in read_dump(folder / "loads.dump")}
    sec = physics.bond_section(R_M, R_M)
    expected = {
        "tension": ("F at break = sigma_max*A", sigma_max * sec.area_m2, "fx", "sigma", "N"),
        "shear": ("F at break = tau_max*A", tau_max * sec.area_m2, "fz", "tau", "N"),
        "twist": ("T at break = tau_max*J/R", tau_max * sec.polar_m4 / sec.radius_m, "tqx", "tau", "N m"),
        "bend": (
            "T at break = sigma_max*I/R",
            sigma_max * sec.inertia_m4 / sec.radius_m,
            "tqy",
            "sigma",
            "N m",
        ),
    }
    checks = []
    tag_a = np.asarray(breaks.get("tag_a", np.array([])))
    for k, mode in enumerate(modes):
        label, want, col, crit, unit = expected[mode]
        hit = np.nonzero(tag_a == 2 * k + 1)[0]
        if hit.size != 1:
            checks.append(Check("strength", f"{mode}: {label}", want, math.nan, 0.01, unit))
            continue
        step = int(np.asarray(breaks["step"])[hit[0]])
        frame = loads[step - 1]
        row = int(np.nonzero(frame["id"] == 2 * k + 2)[0][0])
        checks.append(Check("strength", f"{mode}: {label}", want, abs(float(frame[col][row])), 0.01, unit))
        criterion = list(breaks["criterion"])[hit[0]]
        checks.append(
            Check("strength", f"{mode}: breaks on {crit}", 1.0, 1.0 if criterion == crit else 0.0, 0.0)
        )
    return checks


# --- 3. cantilever -------------------------------------------------------------------------------


def case_cantilever(folder: Path, precision: str = "double", n_bonds: int = 10) -> list[Check]:
    """Chains of n_bonds + 1 touching spheres; sphere 1 clamped, tip loaded; damped to rest."""
    length = n_bonds * D_M  # clamp centre to tip centre
    sec = physics.bond_section(R_M, R_M)
    e_eff = KN * D_M
    ei = e_eff * sec.inertia_m4
    tip_load = 3e-3 * ei / length**2  # tip deflection about L/1000
    axial_load = 1e-4 * e_eff * sec.area_m2  # strain 1e-4
    n = n_bonds + 1
    pos = [(k * D_M, 0.0, 0.0) for k in range(n)] + [(k * D_M, 4.0, 0.0) for k in range(n)]
    data = _write_data(folder, np.array(pos))
    dt = 5e-5
    m = physics.sphere_mass(D_M, RHO_ICE)
    omega1 = 1.875**2 * math.sqrt(ei / (m / D_M * length**4))
    gamma = 2 * 0.8 * m * omega1  # about 0.8 of critical for the first bending mode
    d = _deck("verify: bonded cantilever under a tip load", data, dt)
    d.add(
        f"Sphere 1 and {n + 1} are clamped (not integrated); tips {n} (bending) and {2 * n} (axial) loaded.\n"
        "Viscous damping brings the chains to rest; bond damping removes the fast rotational ringing.",
        f"group clamp id 1 {n + 1}",
        "group free subtract all clamp",
        f"group tipb id {n}",
        f"group tipa id {2 * n}",
        "fix integrate free nve/sphere",
        f"fix load_b tipb addforce 0 0 {dk.num(-tip_load)}",
        f"fix load_a tipa addforce {dk.num(axial_load)} 0 0",
        f"fix settle free viscous {dk.num(gamma)}",
    )
    dk.bonds(
        d,
        _bond(precision, damping=0.1),
    )
    t_end = 12.0 / omega1
    steps = int(t_end / dt)
    dk.dump_particles(d, max(steps // 50, 1), "particles.dump")
    d.add("Run.", f"run {steps}")
    _run(folder, d)
    frames = read_dump(folder / "particles.dump")
    first, last = frames[0], frames[-1]
    rb, ra = n - 1, 2 * n - 1
    deflection = -(last["z"][rb] - first["z"][rb])
    stretch = last["x"][ra] - first["x"][ra]
    return [
        Check(
            "cantilever",
            f"tip deflection, {n_bonds} bonds: F L^3/(3 E I)",
            tip_load * length**3 / (3 * ei),
            float(deflection),
            0.05,
            "m",
        ),
        Check(
            "cantilever",
            f"axial stretch, {n_bonds} bonds: P L/(E A)",
            axial_load * length / (e_eff * sec.area_m2),
            float(stretch),
            0.01,
            "m",
        ),
    ]


# --- 4. contact and water ------------------------------------------------------------------------


def case_contact(folder: Path, precision: str = "double") -> list[Check]:
    """Restitution against a wall and between spheres at 0.5 m/s; draft of a floating sphere."""
    v_in = 0.5
    gap = 0.01
    pos = np.array([(0.0, 0.0, R_M + gap), (10.0, 0.0, 5.0), (11.0 + 2 * gap, 0.0, 5.0)])
    vel = np.array([(0.0, 0.0, -v_in), (v_in / 2, 0.0, 0.0), (-v_in / 2, 0.0, 0.0)])
    data = _write_data(folder, pos, vel, np.zeros_like(vel))
    dt = 1e-5
    d = _deck("verify: restitution", data, dt, impact_speed_m_s=v_in)
    d.add(
        "Sphere 1 falls (no gravity) on a plane at z = 0 (structure material); 2 and 3 collide head on.",
        "fix integrate all nve/sphere",
        "fix floor all wall/gran model hertz/stiffness tangential history"
        f" primitive type {dk.STRUCTURE_TYPE} zplane 0",
    )
    dk.dump_particles(d, 100, "particles.dump")
    d.add("Run: contact lasts about 15 ms.", "run 8000")
    _run(folder, d)
    last = read_dump(folder / "particles.dump")[-1]
    e_wall = last["vz"][0] / v_in
    e_pair = (last["vx"][2] - last["vx"][1]) / v_in
    checks = [
        Check("contact", "restitution sphere-wall at 0.5 m/s", 0.01, float(e_wall), 0.05),
        # Between two spheres LIGGGHTS' heavily damped contact rebounds about 6 % above the value the
        # contact ODE predicts (0.0106 for 0.01, converged in dt; 0.5 and 0.1 are met within 0.1 %),
        # hence the wider tolerance; against the wall (the ice-cone contact) it is within 0.2 %.
        Check("contact", "restitution sphere-sphere at 0.5 m/s", 0.01, float(e_pair), 0.10),
    ]

    # Floating sphere: gravity, buoyancy with the water level at z = 10 m, critical viscous damping.
    water = folder / "water"
    water.mkdir(exist_ok=True)
    level = 10.0
    draft = physics.sphere_draft(R_M, RHO_ICE, RHO_WATER)
    m = physics.sphere_mass(D_M, RHO_ICE)
    a2 = R_M**2 - (draft - R_M) ** 2  # waterplane radius^2 at rest
    k_heave = RHO_WATER * physics.GRAVITY_M_S2 * math.pi * a2
    gamma = 2 * math.sqrt(k_heave * m)
    data = _write_data(water, np.array([(0.0, 0.0, level + 0.2)]), margin=3.0)
    dtw = 1e-4
    d = _deck("verify: floating sphere", data, dtw)
    d.add(
        f"Gravity and buoyancy (water level z = {level} m, rho_w = {RHO_WATER}); damping to rest.",
        "fix integrate all nve/sphere",
        f"fix gravity all gravity {dk.num(physics.GRAVITY_M_S2)} vector 0 0 -1",
        f"fix water all buoyancy level {dk.num(level)} dim z density {dk.num(RHO_WATER)}",
        f"fix settle all viscous {dk.num(gamma)}",
    )
    dk.dump_particles(d, 1000, "particles.dump")
    d.add("Run 6 s.", f"run {int(6.0 / dtw)}")
    _run(water, d)
    z = read_dump(water / "particles.dump")[-1]["z"][0]
    checks.append(
        Check("contact", "floating draft, rho 900 in 1010", draft, float(level - (z - R_M)), 0.01, "m")
    )

    # Stokes drag of a submerged sphere (no gravity, water level above it): v and omega decay at
    # 3 pi mu d / m and pi mu d^3 / (0.4 m r^2). mu = 10 Pa s makes the decay measurable in 1 s.
    drag = folder / "drag"
    drag.mkdir(exist_ok=True)
    mu, v0, w0 = 10.0, 0.5, 1.0
    data = _write_data(
        drag, np.array([(0.0, 0.0, 0.0)]), np.array([(v0, 0.0, 0.0)]), np.array([(0.0, 0.0, w0)])
    )
    dtd, t_end = 1e-4, 1.0
    d = _deck("verify: Stokes drag", data, dtd)
    d.add(
        "A sphere under water (level z = 5 m), no gravity, native drag.",
        "fix integrate all nve/sphere",
        f"rubble_drag level 5 viscosity {dk.num(mu)}",
    )
    dk.dump_particles(d, int(t_end / dtd), "particles.dump")
    d.add("Run 1 s.", f"run {int(t_end / dtd)}")
    _run(drag, d)
    last = read_dump(drag / "particles.dump")[-1]
    rate_v = -math.log(float(last["vx"][0]) / v0) / t_end
    rate_w = -math.log(float(last["omegaz"][0]) / w0) / t_end
    m = physics.sphere_mass(D_M, RHO_ICE)
    i_p = 0.4 * m * R_M**2
    checks.append(
        Check("contact", "Stokes drag decay 3 pi mu d / m", 3 * math.pi * mu * D_M / m, rate_v, 0.01, "1/s")
    )
    checks.append(
        Check(
            "contact", "rotational drag decay pi mu d^3 / I", math.pi * mu * D_M**3 / i_p, rate_w, 0.01, "1/s"
        )
    )
    return checks


# --- 5. parallel and restart ---------------------------------------------------------------------


def _sheet_deck(
    data: str,
    dt: float,
    processors: Sequence[int] | None,
    restart: str | None,
    upto: int,
    ckpt: str | None,
    precision: str,
    contacts: str = "native",
) -> dk.Deck:
    d = _deck("verify: fracturing sheet", data, dt, processors, restart_file=restart)
    d.add("Integrate, gravity.", "fix integrate all nve/sphere", "fix gravity all gravity 9.81 vector 0 0 -1")
    dk.bonds(d, _bond(precision, 9e4, 9e4, contacts=contacts), append=restart is not None)
    run = f"rubble_run upto {upto} every 500"
    if ckpt:
        run += f" checkpoint {dk.word(ckpt)}"
    d.add("Run, then every bond and every particle at the end.", run, "rubble_dump_bonds bonds_final.txt")
    dk.dump_particles(d, upto, "final.dump")
    d.add("One frame at the last step (a dump writes on multiples of its interval).", "run 0")
    return d


def _sheet_runs(folder: Path, spacing_m: float, variants: Sequence[str], precision: str) -> dict[str, Path]:
    """Run a 12 m x 6 m one-layer sheet whipped by a transverse velocity field (bonds break) as
    'serial', 'two_ranks' (processors 2 1 1), 'resumed' (checkpoint at half time, new process) and/or
    'liggghts_contacts' (serial, the bonded pairs' contacts by LIGGGHTS' pair style, not the driver)."""
    pos = hcp_sheet(12.0, 6.0, layers=1, diameter_m=spacing_m)
    lx, ly = 12.0, 6.0
    vz = 0.3 * np.sin(2 * math.pi * pos[:, 0] / lx) * np.cos(math.pi * pos[:, 1] / ly)
    vel = np.column_stack([np.zeros_like(vz), np.zeros_like(vz), vz])
    dt, steps = 1e-5, 3000
    runs: dict[str, Path] = {}
    for name in variants:
        sub = folder / name
        sub.mkdir(parents=True, exist_ok=True)
        data = _write_data(sub, pos, vel, np.zeros_like(vel))
        if name == "resumed":
            _run(sub, _sheet_deck(data, dt, None, None, steps // 2, "half.restart", precision), 1, "in.first")
            _run(sub, _sheet_deck(data, dt, None, "half.restart", steps, None, precision), 1, "in.second")
        else:
            procs = (2, 1, 1) if name == "two_ranks" else None
            contacts = "liggghts" if name == "liggghts_contacts" else "native"
            _run(sub, _sheet_deck(data, dt, procs, None, steps, None, precision, contacts), 2 if procs else 1)
        runs[name] = sub
    return runs


def _sheet_state(p: Path) -> tuple[NDArray[np.float64], dict[tuple[int, int], int]]:
    f = read_dump(p / "final.dump")[-1]
    xyz = np.column_stack([f["x"], f["y"], f["z"]])
    t = read_table(p / "bonds_final.txt")
    bonds = {
        (int(a), int(b)): int(i)
        for a, b, i in zip(
            np.asarray(t["tag_a"]), np.asarray(t["tag_b"]), np.asarray(t["intact"]), strict=True
        )
    }
    return xyz, bonds


def case_parallel(folder: Path, precision: str = "double") -> list[Check]:
    """Serial vs 2 ranks, and checkpoint + resume vs uninterrupted, on a fracturing sheet.

    The sheet of touching spheres (contacts and bonds, as in a real case) must agree to round-off
    on 2 ranks, and with the bonded pairs' contacts computed by LIGGGHTS' pair style instead of the
    driver (``contacts liggghts``). Resumed from a checkpoint it agrees to 1e-6 m but not bit for
    bit: a checkpointed run makes a set-up after every chunk, which re-evaluates the contacts from
    their stored history (3e-8 m after 1,500 steps here, with either contact code; chunked runs
    without checkpoints are bit-identical). A sheet with 2 % gaps (bonds only, no contacts) shows
    that the bond model itself resumes bit for bit.
    """
    touching = _sheet_runs(
        folder / "touching", D_M, ("serial", "two_ranks", "resumed", "liggghts_contacts"), precision
    )
    gapped = _sheet_runs(folder / "gapped", 1.02 * D_M, ("serial", "resumed"), precision)
    ref_x, ref_b = _sheet_state(touching["serial"])
    broken = sum(1 for v in ref_b.values() if v == 0)
    checks = [Check("parallel", "bonds broken in the serial run (> 0)", 1.0, 1.0 if broken > 0 else 0.0, 0.0)]
    comparisons = (
        (touching, "two_ranks", "2 ranks vs serial", 1e-9),
        (touching, "resumed", "resumed vs uninterrupted", 1e-6),
        (touching, "liggghts_contacts", "contacts by LIGGGHTS' pair vs native", 1e-9),
        (gapped, "resumed", "bonds only: resumed vs uninterrupted", 1e-12),
    )
    for runs, name, label, tol in comparisons:
        rx, rb = _sheet_state(runs["serial"])
        x, b = _sheet_state(runs[name])
        same = sum(1 for k, v in rb.items() if b.get(k) == v)
        checks.append(Check("parallel", f"{label}: bonds in the same state", len(rb), same, 0.0, "", "abs"))
        checks.append(
            Check(
                "parallel",
                f"{label}: max position difference",
                0.0,
                float(np.abs(x - rx).max()),
                tol,
                "m",
                "abs",
            )
        )
    return checks


CASES: dict[str, Callable[[Path, str], list[Check]]] = {
    "stiffness": case_stiffness,
    "strength": case_strength,
    "cantilever": case_cantilever,
    "contact": case_contact,
    "parallel": case_parallel,
}


def run_cases(
    names: Sequence[str] | None = None, workdir: Path | None = None, precision: str = "double"
) -> list[Check]:
    """Run the named cases (all by default) in ``workdir`` (a temporary folder by default), with
    the bond model in ``precision`` ('double' or 'mixed', numerics.bond_precision)."""
    if precision not in BOND_PRECISIONS:
        raise ValueError(f"precision must be one of {BOND_PRECISIONS}, got {precision!r}")
    selected = list(names) if names else list(CASES)
    unknown = [n for n in selected if n not in CASES]
    if unknown:
        raise ValueError(f"unknown verification case(s) {unknown}; known: {list(CASES)}")
    tmp = None
    if workdir is None:
        tmp = tempfile.mkdtemp(prefix="rubble-verify-")
        workdir = Path(tmp)
    checks: list[Check] = []
    try:
        for name in selected:
            folder = workdir / name
            folder.mkdir(parents=True, exist_ok=True)
            checks.extend(CASES[name](folder, precision))
    finally:
        if tmp:
            shutil.rmtree(tmp, ignore_errors=True)
    return checks


def format_table(checks: Sequence[Check]) -> str:
    head = ("case", "quantity", "expected", "measured", "error", "tolerance", "pass")
    rows = [
        (
            c.case,
            c.quantity + (f" [{c.unit}]" if c.unit else ""),
            f"{c.expected:.6g}",
            f"{c.measured:.6g}",
            f"{c.error:.2e}" + ("" if c.mode == "rel" else " abs"),
            f"{c.tolerance:.2e}",
            "yes" if c.passed else "NO",
        )
        for c in checks
    ]
    widths = [max(len(r[k]) for r in [head, *rows]) for k in range(len(head))]
    lines = ["  ".join(v.ljust(w) for v, w in zip(r, widths, strict=True)) for r in [head, *rows]]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="rubble verify", description=__doc__.split("\n\n")[0])
    parser.add_argument("cases", nargs="*", help=f"cases to run (default all): {', '.join(CASES)}")
    parser.add_argument("--json", action="store_true", help="print the table as JSON")
    parser.add_argument("--keep", type=Path, help="run in this folder and keep what the runs wrote")
    parser.add_argument(
        "--precision",
        choices=BOND_PRECISIONS,
        default="double",
        help="the bond model's arithmetic (numerics.bond_precision; default double)",
    )
    args = parser.parse_args(argv)
    try:
        checks = run_cases(args.cases, args.keep, args.precision)
    except (VerifyError, native.NativeError, ValueError) as exc:
        print(f"rubble verify: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps([c.as_dict() for c in checks], indent=2))
    else:
        print(format_table(checks))
        failed = sum(not c.passed for c in checks)
        print(f"\n{len(checks) - failed} passed, {failed} failed")
    return 0 if all(c.passed for c in checks) else 1
