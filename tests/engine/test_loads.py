"""Load statistics and the analytic cone loads against hand values."""

import math

import numpy as np
import pytest

from engine import loads, physics


def test_statistics_of_a_known_signal() -> None:
    t = np.arange(0.0, 20.0, 0.01)
    f = 3e5 + 1e5 * np.sin(2 * math.pi * 0.7 * t)
    s = loads.load_statistics(t, f)
    assert s.mean == pytest.approx(3e5, rel=1e-6)
    assert s.peak == pytest.approx(4e5, rel=1e-4)
    assert s.std == pytest.approx(1e5 / math.sqrt(2), rel=1e-3)
    assert s.dominant_frequency_hz == pytest.approx(0.7, abs=0.05)
    # the 1 s moving mean of a 0.7 Hz sine: 3e5 + 1e5 * max over phase of sin averaged over 0.7 periods
    # = 3e5 + 1e5 * sin(pi * 0.7) / (pi * 0.7)
    assert s.peak_window == pytest.approx(3e5 + 1e5 * math.sin(0.7 * math.pi) / (0.7 * math.pi), rel=1e-3)
    # a window from t_from on, and a signed peak (pushing the cone back is negative x)
    later = loads.load_statistics(t, -f, t_from_s=10.0)
    assert later.peak == pytest.approx(-4e5, rel=1e-4)
    assert later.peak_window < -3e5
    assert math.isnan(loads.load_statistics([0.0], [1.0]).dominant_frequency_hz)
    assert loads.load_statistics(t, f).as_dict("n")["peak_1s_n"] == s.peak_window
    # another window is named after itself, not after the default
    half = loads.series_statistics(t, f, window_s=0.5).as_dict("n")
    assert "peak_1s_n" not in half
    x = 0.35 * math.pi  # half a second of a 0.7 Hz sine
    assert half["peak_0p5s_n"] == pytest.approx(3e5 + 1e5 * math.sin(x) / x, rel=1e-3)


def test_windowed_peak_sees_a_sustained_load_not_a_spike() -> None:
    t = np.arange(0.0, 10.0, 0.01)
    spike = np.where(np.abs(t - 3.0) < 0.005, 1e6, 1e5)  # one sample of 1 MN on 0.1 MN
    block = np.where((t >= 5.0) & (t < 6.5), 4e5, 1e5)  # 1.5 s of 0.4 MN
    assert loads.windowed_peak(t, spike) == pytest.approx(1e5 + 9e5 / 100, rel=1e-9)
    assert loads.windowed_peak(t, block) == pytest.approx(4e5, rel=1e-9)
    # a series shorter than the window has no windowed peak; per-frame series (0.5 s) take 2 samples
    assert math.isnan(loads.windowed_peak(t[:50], block[:50]))
    frames = np.arange(0.0, 5.0, 0.5)
    assert loads.windowed_peak(frames, [0, 0, 1, 3, 0, 0, 0, 0, 0, 0]) == pytest.approx(2.0)


CASE = loads.IceCase(14.0, 6.0, 52.0, 1.0, 5e5, 1e9, 0.3, 900.0, 1010.0, 0.3, 0.3, rubble_height_m=5.0)


def test_iso_terms_hand_values() -> None:
    out = loads.iso19906_croasdale(CASE)
    g, a, mu = physics.GRAVITY_M_S2, math.radians(52), 0.3
    ht = 1.5 * 14 * 1.0**2 * 900 * g * math.cos(a) / (math.sin(a) - mu * math.cos(a))
    assert out.terms_n["H_T"] == pytest.approx(ht)
    xi = (math.sin(a) + mu * math.cos(a)) / (math.cos(a) - mu * math.sin(a))
    lc = 14 + math.pi**2 / 4 * physics.flexural_length(1e9, 0.3, 1.0, 1010)
    assert out.terms_n["H_B"] == pytest.approx(0.68 * xi * 5e5 * (1010 * g / 1e9) ** 0.25 * lc)
    total = sum(out.terms_n.values()) / (1 - out.terms_n["H_B"] / (5e5 * lc * 1.0))
    assert out.horizontal_n == pytest.approx(total)
    # no rubble: push-through, ride-up of rubble and lifting vanish (ride-up of the sheet remains 0 too)
    bare = loads.iso19906_croasdale(loads.IceCase(**{**CASE.__dict__, "rubble_height_m": 0.0}))
    assert bare.terms_n["H_P"] == 0 and bare.terms_n["H_L"] == 0 and bare.terms_n["H_R"] == 0


def test_ralston_breaking_load_grows_with_strength_and_ride_up_with_the_cone() -> None:
    base = loads.ralston(CASE)
    strong = loads.ralston(loads.IceCase(**{**CASE.__dict__, "flexural_strength_pa": 1e6}))
    assert strong.terms_n["H_B"] > base.terms_n["H_B"]
    assert strong.terms_n["H_R"] == pytest.approx(base.terms_n["H_R"])  # ride-up has no sigma_f
    narrow_top = loads.ralston(loads.IceCase(**{**CASE.__dict__, "top_diameter_m": 2.0}))
    assert narrow_top.terms_n["H_R"] > base.terms_n["H_R"]
    assert base.horizontal_n == pytest.approx(base.terms_n["H_B"] + base.terms_n["H_R"])
    # the magnitude an ice engineer expects for a 14 m cone in 1 m ice: MN, not kN or GN
    assert 1e6 < base.horizontal_n < 2e7 and 1e6 < loads.iso19906_croasdale(CASE).horizontal_n < 2e7
