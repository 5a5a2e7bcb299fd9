"""Field cases: level ice of field strength on the Confederation Bridge cone (the CB-... presets).

The reference's ice is weak (sigma_max = 90 kPa) so that it rubbles; design loads come from ice of field
strength. These cases put level ice of flexural strength 0.5 and 0.7 MPa (a range reported for the
Northumberland Strait's first-year ice; docs/loads.md) and thickness 0.5, 0.75 and 1.0 m on the
Confederation Bridge pier's cone (the 52/78 degree profile, 14 m at the waterline, as the reference's
52 degree cases) at 0.1, 0.5 and 1 m/s.

- Name: ``CB<h in cm>-F<sigma_f in 0.1 MPa>-V<speed in 0.1 m/s>``, e.g. ``CB100-F05-V05`` is 1.0 m of
  0.5 MPa ice at 0.5 m/s.
- One layer of d = h for every thickness (one layer is what the reference's 1 m cases use; more layers
  at the same h cost (w)^3 to (w)^4 as much, and the convergence in d is issue 28's item 4).
- The bond strength sigma_max of each (thickness, sigma_f) is calibrated by ``rubble calibrate``'s
  three-point bending test (engine.calibration): sigma_max = sigma_f / :data:`SIGMA_F_PER_SIGMA_MAX`
  (rounded to 100 Pa); bench/bench_calibration.py measures the ratio at every thickness and the sigma_f
  each case's sigma_max gives (docs/benchmarks/calibration.md). tau_max = sigma_max, as in the
  reference.
- The sheet: 40 m across (2.9 cone diameters) and 40 m along the travel. The cone travels
  :data:`TRAVEL_M` into it (so the run lasts TRAVEL_M / speed plus the approach), leaving
  :data:`INTACT_M` of intact sheet to the far wall at the end: a shortened sheet (the reference's are
  50-100 m) to keep the cost of thin ice and slow speeds within reach; docs/loads.md says what that does.
- Variants of the 1 m cases (:data:`VARIANTS`), one change each, named by a suffix: ``-S30`` a 30 deg
  cone (the reference's other slope) instead of the Confederation Bridge's, ``-L60`` and ``-L100`` a 60
  or 100 m sheet, so that the cone travels 35 or 75 m instead of 15 m with the same 25 m left to the far
  wall (the steady-state check).
- The rest is the reference's Table 1 (E = 1 GPa, the frictions, water), the time step auto with the
  midstep break test (the default, shown equivalent to the reference's protocol on a 30 m sheet),
  and ``analysis.flexural_strength_pa`` = sigma_f, so every run also has the ISO 19906 and Ralston
  loads for its geometry.

Data only (no engine imports above engine.table2's level): engine.spec checks preset names against
:data:`FIELD_CASES`, engine.presets builds their specs.
"""

from __future__ import annotations

from dataclasses import dataclass

THICKNESSES_M = (0.5, 0.75, 1.0)
FLEXURAL_STRENGTHS_PA = (5e5, 7e5)
SPEEDS_M_S = (0.1, 0.5, 1.0)
TRAVEL_M = 15.0
"""How far the cone travels into the sheet, m: about 1.5 flexural lengths of 1 m ice beyond its own
waterline radius."""
APPROACH_S = 1.0
"""Simulated time before the travel counts (the cone starts 0.5 m from the sheet), s."""
SHEET_LENGTH_M = 40.0
SHEET_WIDTH_M = 40.0
INTACT_M = SHEET_LENGTH_M - TRAVEL_M
"""Intact sheet between the cone's waterline and the far wall at the end of the travel, m."""
LONG_SHEETS_M = (60.0, 100.0)
"""The steady-state variants' sheet lengths, m (the cone travels each less :data:`INTACT_M`)."""
SLOPE_DEG = 52.0
"""The Confederation Bridge cone's slope at the waterline (78 deg above 4 m), deg."""

SIGMA_F_PER_SIGMA_MAX = 1.6217
"""sigma_f / sigma_max of one bonded layer, measured by the three-point bending test (engine.calibration)
on a strip 12 h wide with a span of 12 h (h = d, E = 1 GPa, kn = kt = E/d; docs/benchmarks/calibration.md).
With the strip scaled with the thickness the test is the same at every h (kn = E/d makes the lattice
scale-free, and the loading stays quasi-static by the same margin), so one ratio serves all three."""


def calibration_strip_m(thickness_m: float) -> tuple[float, float]:
    """(span, width), m, of the bending strip that calibrates a field case of this thickness."""
    return 12.0 * thickness_m, 12.0 * thickness_m


@dataclass(frozen=True)
class FieldCase:
    """One field case (SI)."""

    thickness_m: float
    flexural_strength_pa: float
    cone_speed_m_s: float
    slope_deg: float = SLOPE_DEG
    """52: the Confederation Bridge profile (52/78 deg); else a single slope (engine.presets)."""
    sheet_length_m: float = SHEET_LENGTH_M

    @property
    def name(self) -> str:
        name = (
            f"CB{round(self.thickness_m * 100):03d}-F{round(self.flexural_strength_pa / 1e5):02d}"
            f"-V{round(self.cone_speed_m_s * 10):02d}"
        )
        if self.slope_deg != SLOPE_DEG:
            name += f"-S{round(self.slope_deg):02d}"
        if self.sheet_length_m != SHEET_LENGTH_M:
            name += f"-L{round(self.sheet_length_m):02d}"
        return name

    @property
    def base(self) -> str:
        """The name of the matrix case this one varies (its own name for a matrix case)."""
        return FieldCase(self.thickness_m, self.flexural_strength_pa, self.cone_speed_m_s).name

    @property
    def travel_m(self) -> float:
        """How far the cone travels into the sheet, m (:data:`INTACT_M` short of the far wall)."""
        return self.sheet_length_m - INTACT_M

    @property
    def layers(self) -> int:
        return 1

    @property
    def sigma_max_pa(self) -> float:
        """The bond strength that gives :attr:`flexural_strength_pa` (the calibration's ratio)."""
        return round(self.flexural_strength_pa / SIGMA_F_PER_SIGMA_MAX, -2)

    @property
    def duration_s(self) -> float:
        return APPROACH_S + self.travel_m / self.cone_speed_m_s

    @property
    def cone_text(self) -> str:
        if self.slope_deg == SLOPE_DEG:
            return "52/78 deg (Confederation Bridge)"
        return f"{self.slope_deg:g} deg"

    def describe(self) -> str:
        return (
            f"{self.name}: field case, {self.sheet_length_m:g} x {SHEET_WIDTH_M:g} m sheet, h = "
            f"{self.thickness_m:g} m in 1 layer, sigma_f = {self.flexural_strength_pa / 1e6:g} MPa "
            f"(sigma_max = {self.sigma_max_pa:.4g} Pa, calibrated); {self.cone_text} cone "
            f"at {self.cone_speed_m_s:g} m/s for {self.travel_m:g} m; {self.duration_s:g} s"
        )


MATRIX: dict[str, FieldCase] = {
    c.name: c
    for c in (FieldCase(h, sf, v) for h in THICKNESSES_M for sf in FLEXURAL_STRENGTHS_PA for v in SPEEDS_M_S)
}
"""Thickness x strength x speed on the Confederation Bridge cone (18 cases)."""
VARIANTS: dict[str, FieldCase] = {
    c.name: c
    for m in MATRIX.values()
    if m.thickness_m == 1.0
    for c in (
        FieldCase(m.thickness_m, m.flexural_strength_pa, m.cone_speed_m_s, slope_deg=30.0),
        *(
            FieldCase(m.thickness_m, m.flexural_strength_pa, m.cone_speed_m_s, sheet_length_m=length)
            for length in LONG_SHEETS_M
        ),
    )
}
"""The 1 m cases on a 30 deg cone (-S30) and on the longer sheets (-L60, -L100)."""
FIELD_CASES: dict[str, FieldCase] = {**MATRIX, **VARIANTS}
