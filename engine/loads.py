"""Ice loads on the cone: statistics of the simulated load, and the analytic design loads.

Simulated: :func:`series_statistics` of the horizontal and vertical force series (``/metrics/force_x``,
``force_z`` of results.h5, the ice's force on the cone) and of the ride-up height and rubble volume per
frame: mean, peak, the peak of the 1 s moving mean, standard deviation and the dominant frequency of the
fluctuation (the largest peak of the periodogram, mean removed).

Analytic, for the same geometry (formulas as gathered in shared/reference/facts.md, after the ISO 19906
Croasdale method and Ralston's, both as implemented in OpenFAST IceFloe):

* :func:`iso19906_croasdale`: breaking, push-through, ride-up, lifting and turning terms for an
  upward-breaking cone, F_H = (H_B + H_P + H_R + H_L + H_T) / (1 - H_B/(sigma_f l_c h)).
* :func:`ralston`: plastic-limit breaking load plus ride-up.

Both need a flexural strength sigma_f: given, or calibrated from the bond parameters by a simulated
three-point bending test (engine.calibration). Units SI throughout; angles of cones in degrees at the
API and radians inside.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import ellipe, ellipk

from engine import physics

PEAK_WINDOW_S = 1.0
"""Length of the moving window, s, whose largest mean is the windowed peak: design practice reads a
peak load over about a second, not the largest single sample of a series sampled every few ms."""


@dataclass(frozen=True)
class SeriesStatistics:
    """Statistics of one series from first contact on, in the series' own unit (N, m or m^3; Hz).

    ``peak`` is the largest magnitude with its sign; ``peak_window`` the same of the series' moving mean
    over ``window_s`` (default :data:`PEAK_WINDOW_S`; NaN when the series spans less than one window)."""

    mean: float
    peak: float
    peak_window: float
    std: float
    dominant_frequency_hz: float
    window_s: float = PEAK_WINDOW_S

    def as_dict(self, unit: str) -> dict[str, float]:
        """Keys with the unit's suffix, as results.h5 and the API name them: ``mean_<unit>``,
        ``peak_<unit>``, ``peak_<window>s_<unit>`` (``peak_1s_n`` for the default window of a force;
        ``peak_0p5s_n`` for half a second), ``std_<unit>`` and ``dominant_frequency_hz``."""
        window = f"{self.window_s:g}".replace(".", "p")
        return {
            f"mean_{unit}": self.mean,
            f"peak_{unit}": self.peak,
            f"peak_{window}s_{unit}": self.peak_window,
            f"std_{unit}": self.std,
            "dominant_frequency_hz": self.dominant_frequency_hz,
        }


def in_contact(force_n: ArrayLike) -> NDArray[np.bool_]:
    """Where the ice touches the cone: rows of ``force_n`` ``(..., 3)`` (N) with any component non-zero.

    The one definition of contact, for the run's guard (one metrics row at a time), the results'
    ``/loads`` ``first_contact_s`` and the benchmarks."""
    return np.asarray(np.any(np.asarray(force_n, dtype=np.float64) != 0.0, axis=-1))


def first_contact_index(force_n: ArrayLike) -> int | None:
    """Index of the first row of ``force_n`` ``(K, 3)`` at which the ice touches the cone, None if never."""
    hit = np.flatnonzero(in_contact(force_n))
    return int(hit[0]) if hit.size else None


def first_contact_s(time_s: ArrayLike, force_n: ArrayLike) -> float:
    """Time, s, of the first of the rows ``time_s`` ``(K,)``, ``force_n`` ``(K, 3)`` at which the ice
    touches the cone (:func:`in_contact`); ``math.inf`` if it never does."""
    k = first_contact_index(force_n)
    return math.inf if k is None else float(np.asarray(time_s)[k])


def _signed_peak(x: NDArray[np.float64]) -> float:
    return float(x[np.argmax(np.abs(x))]) if x.size else float("nan")


def windowed_peak(time_s: ArrayLike, values: ArrayLike, window_s: float = PEAK_WINDOW_S) -> float:
    """Largest magnitude (signed) of the moving mean of ``values`` ``(K,)`` over ``window_s``, for an
    evenly sampled series at ``time_s`` ``(K,)``; NaN when the series spans less than one window.

    A window holds round(window_s / sample interval) samples (at least one)."""
    t = np.asarray(time_s, dtype=np.float64)
    y = np.asarray(values, dtype=np.float64)
    if y.size == 0:
        return float("nan")
    dt = float(np.median(np.diff(t))) if t.size > 1 else math.inf
    if not (t[-1] - t[0] + dt >= window_s * (1.0 - 1e-9)):
        return float("nan")
    w = max(1, int(round(window_s / dt)))
    c = np.concatenate([[0.0], np.cumsum(y)])
    return _signed_peak((c[w:] - c[:-w]) / w)


def series_statistics(
    time_s: ArrayLike, values: ArrayLike, t_from_s: float = 0.0, window_s: float = PEAK_WINDOW_S
) -> SeriesStatistics:
    """Mean, peak (largest magnitude, signed), peak of the moving mean over ``window_s``, standard
    deviation and dominant frequency of a series from ``t_from_s`` on. The series must be evenly sampled
    (the metrics or frame interval); non-finite samples are dropped. The dominant frequency is that of
    the largest periodogram peak above the lowest resolvable frequency (NaN with fewer than 8 samples)."""
    t = np.asarray(time_s, dtype=np.float64)
    f = np.asarray(values, dtype=np.float64)
    sel = (t >= t_from_s) & np.isfinite(f)
    t, f = t[sel], f[sel]
    if f.size == 0:
        nan = float("nan")
        return SeriesStatistics(nan, nan, nan, nan, nan, window_s)
    freq = float("nan")
    if f.size >= 8:
        dt = float(np.median(np.diff(t)))
        spec = np.abs(np.fft.rfft(f - f.mean())) ** 2
        nu = np.fft.rfftfreq(f.size, dt)
        if spec.size > 1:
            k = 1 + int(np.argmax(spec[1:]))
            freq = float(nu[k])
    return SeriesStatistics(
        float(f.mean()), _signed_peak(f), windowed_peak(t, f, window_s), float(f.std()), freq, window_s
    )


def load_statistics(time_s: ArrayLike, force_n: ArrayLike, t_from_s: float = 0.0) -> SeriesStatistics:
    """:func:`series_statistics` of a force series, N (keys ``mean_n``, ``peak_n``, ``peak_1s_n``, ...
    with ``as_dict("n")``)."""
    return series_statistics(time_s, force_n, t_from_s)


@dataclass(frozen=True)
class IceCase:
    """What the analytic methods need of a case (SI; angles in degrees)."""

    waterline_diameter_m: float
    top_diameter_m: float
    slope_deg: float
    thickness_m: float
    flexural_strength_pa: float
    youngs_modulus_pa: float
    poisson_ratio: float
    ice_density_kg_m3: float
    water_density_kg_m3: float
    friction_ice_structure: float
    friction_ice_ice: float
    rubble_height_m: float
    rubble_porosity: float = 0.3
    rubble_angle_deg: float = 30.0
    rubble_friction_angle_deg: float = 45.0
    rubble_cohesion_pa: float = 0.0
    ride_up_thickness_m: float | None = None


@dataclass(frozen=True)
class AnalyticLoad:
    """A method's horizontal load, N, and its terms (named as in the method)."""

    method: str
    horizontal_n: float
    terms_n: dict[str, float]

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def _cot(x: float) -> float:
    return 1.0 / math.tan(x)


def iso19906_croasdale(c: IceCase) -> AnalyticLoad:
    """ISO 19906 (A.8.2.4.4.3) Croasdale method for an upward-breaking cone, as in facts.md."""
    g = physics.GRAVITY_M_S2
    a = math.radians(c.slope_deg)
    th = math.radians(c.rubble_angle_deg)
    phi = math.radians(c.rubble_friction_angle_deg)
    mu, mui = c.friction_ice_structure, c.friction_ice_ice
    d, h, hr, e = c.waterline_diameter_m, c.thickness_m, c.rubble_height_m, c.rubble_porosity
    rho_i, rho_w, sf = c.ice_density_kg_m3, c.water_density_kg_m3, c.flexural_strength_pa
    big_l = physics.flexural_length(c.youngs_modulus_pa, c.poisson_ratio, h, rho_w)
    lc = d + math.pi**2 / 4.0 * big_l
    xi = (math.sin(a) + mu * math.cos(a)) / (math.cos(a) - mu * math.sin(a))
    ratio = 1.0 - math.tan(th) / math.tan(a)
    hb = 0.68 * xi * sf * (rho_w * g * h**5 / c.youngs_modulus_pa) ** 0.25 * lc
    hp = d * hr**2 * mui * rho_i * g * (1 - e) * ratio**2 / (2.0 * math.tan(th))
    p = (
        0.5 * mui * (mui + mu) * rho_i * g * (1 - e) * hr**2 * math.sin(a) * (_cot(th) - _cot(a)) * ratio
        + 0.5 * (mui + mu) * rho_i * g * (1 - e) * hr**2 * (math.cos(a) / math.tan(a)) * ratio
        + hr * h * rho_i * g * (math.sin(a) + mu * math.cos(a)) / math.sin(a)
    )
    hrr = d * p / (math.cos(a) - mu * math.sin(a))
    hl = (
        xi
        * d
        * hr
        * ratio
        * (
            0.5 * hr * rho_i * g * (1 - e) * (_cot(th) - _cot(a) + math.tan(phi) * ratio)
            + c.rubble_cohesion_pa
        )
    )
    ht = 1.5 * d * h**2 * rho_i * g * math.cos(a) / (math.sin(a) - mu * math.cos(a))
    total = (hb + hp + hrr + hl + ht) / (1.0 - hb / (sf * lc * h))
    return AnalyticLoad(
        "ISO 19906 (Croasdale)", total, {"H_B": hb, "H_P": hp, "H_R": hrr, "H_L": hl, "H_T": ht}
    )


RALSTON_Y = 2.711


def ralston(c: IceCase) -> AnalyticLoad:
    """Ralston's plastic-limit method (IEC 61400-3 form, as in facts.md): breaking H_B plus ride-up H_R.

    G uses the water density (Ralston's buoyancy term). K and E_k are the complete elliptic integrals of
    the first and second kind of modulus sin(alpha) (scipy's parameter m = sin^2 alpha).
    """
    g = physics.GRAVITY_M_S2
    a = math.radians(c.slope_deg)
    mu = c.friction_ice_structure
    d, dt_top, h, sf = c.waterline_diameter_m, c.top_diameter_m, c.thickness_m, c.flexural_strength_pa
    t_r = c.ride_up_thickness_m if c.ride_up_thickness_m is not None else h
    big_g = c.water_density_kg_m3 * g * d**2 / (4.0 * sf * h)
    x = 1.0 + (3.0 * big_g + RALSTON_Y / 2.0) ** -0.5
    g_r = (math.sin(a) + a / math.cos(a)) / (2.0 * mu * a * math.cos(a) + math.pi / 2.0 * math.sin(a) ** 2)
    hb = (
        (sf * h**2 / 3.0)
        * math.tan(a)
        / (1.0 - g_r * mu)
        * (big_g * (x - 1.0) * (x + 2.0) + (1.0 + RALSTON_Y * x * math.log(x)) / (x - 1.0))
    )
    m = math.sin(a) ** 2
    k_int, e_int = float(ellipk(m)), float(ellipe(m))
    w = c.ice_density_kg_m3 * g * t_r * (d**2 - dt_top**2) / (4.0 * math.cos(a))
    f = mu * k_int * math.cos(a) + math.sin(a)
    hr = w * (math.tan(a) + mu * (e_int - f * g_r * math.cos(a))) / (1.0 - g_r * mu)
    return AnalyticLoad("Ralston", hb + hr, {"H_B": hb, "H_R": hr})
