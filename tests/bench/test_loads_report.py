"""The field-loads report's arithmetic (bench_loads, bench_load_convergence) on rows of known loads."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from bench import bench_load_convergence as conv
from bench import bench_loads as bl
from engine import field_cases as fc


def _run(preset: str, h: float, sf: float, v: float, peak: float, seed: int, **more: float) -> bl.Row:
    return {
        "preset": preset,
        "seed": seed,
        "status": "succeeded",
        "thickness_m": h,
        "sigma_f_pa": sf,
        "speed_m_s": v,
        "horizontal.peak_n": peak,
        **more,
    }


def test_points_take_seeds_per_preset_and_name_a_bad_token() -> None:
    assert bl.parse_points(["cb100-f07-v05:3", "CB050-F05-V10"], 3) == {
        "CB100-F07-V05": [3],
        "CB050-F05-V10": [1, 2, 3],
    }
    assert bl.parse_points(["CB100-F07-V05:3", "CB100-F07-V05:1"], 3) == {"CB100-F07-V05": [1, 3]}
    with pytest.raises(ValueError, match="CB100-X is not a field case"):
        bl.parse_points(["CB100-X"], 3)
    with pytest.raises(ValueError, match="seeds are whole numbers"):
        bl.parse_points(["CB100-F05-V05:one"], 3)


def test_thickness_exponent_is_fitted_per_speed() -> None:
    # peak = 1 MN h^1.5 at 1 m/s (three thicknesses, two runs each with +-10 %), h^2 at 0.5 m/s
    rows = [
        _run(f"A{h}", h, 5e5, 1.0, 1e6 * h**1.5 * f, seed, iso19906_n=3e6 * h**1.2)
        for h in (0.5, 0.75, 1.0)
        for seed, f in ((1, 0.9), (2, 1.1))
    ] + [_run(f"B{h}", h, 5e5, 0.5, 1e6 * h**2, 1) for h in (0.75, 1.0)]
    pts = bl.by_point(rows)
    b, se, n = bl.exponent(pts, 5e5, 1.0, "horizontal.peak_n")
    assert (b, n) == (pytest.approx(1.5, abs=1e-9), 3) and se > 0
    b, se, n = bl.exponent(pts, 5e5, 0.5, "horizontal.peak_n")
    assert (b, n) == (pytest.approx(2.0, abs=1e-9), 2) and math.isnan(se)  # one run each: no scatter
    assert bl.exponent(pts, 7e5, 1.0, "horizontal.peak_n")[2] == 0
    lines = bl.scaling_section(pts)
    assert any("0.5 MPa, 1 m/s, simulated peak: F ~ h^1.50 +- " in ln for ln in lines)
    assert any("0.5 MPa, 0.5 m/s, simulated peak: F ~ h^2.00 (2 thicknesses)" in ln for ln in lines)
    # +-10 % runs, two per point: a 95 % interval (t, 1 degree of freedom) too wide to decide
    assert any("the simulated peak's exponent is inconclusive against ISO's (1.50 +- " in ln for ln in lines)
    tight = [
        {**r, "horizontal.peak_n": 1e6 * r["thickness_m"] ** 1.5 * (0.999 if r["seed"] == 1 else 1.001)}
        for r in rows
    ]
    assert any("peak's exponent differs from ISO's" in ln for ln in bl.scaling_section(bl.by_point(tight)))
    near = [{**r, "iso19906_n": 3e6 * r["thickness_m"] ** 1.5} for r in tight]
    assert any("peak's exponent agrees with ISO's" in ln for ln in bl.scaling_section(bl.by_point(near)))


def test_cost_of_the_missing_cases_is_measured_against_1_m() -> None:
    rows = [
        _run("CB050-F05-V10", 0.5, 5e5, 1.0, 1.0, 1, particles=7200.0, dt_s=1.25e-5),
        _run("CB100-F05-V10", 1.0, 5e5, 1.0, 1.0, 1, particles=1800.0, dt_s=2.5e-5),
    ]
    assert "(particles / time step): 0.5 m 8.0 times 1 m;" in bl.cost_text(bl.by_point(rows))
    assert "cost model" in bl.cost_text(bl.by_point(rows[:1]))


def test_particle_size_trend_says_when_it_cannot_decide() -> None:
    rows = [
        {"layers": 1, "diameter_m": 1.0, "mean_fx_n": 1e5, "peak_fx_n": 6e5, "peak_1s_fx_n": 2e5},
        {"layers": 2, "diameter_m": 0.55, "mean_fx_n": 2e5, "peak_fx_n": 6.6e5, "peak_1s_fx_n": 4e5},
    ]
    (text, _) = conv.trend(rows)
    assert "mean F_x x 2.00, peak x 1.10, peak of the 1 s mean x 2.00" in text
    assert "between 0.54 and 1.86 is inconclusive" in text
    assert conv.trend(rows[:1]) == []
    # three runs a size: ratios with intervals; the mean doubles (resolved), the peak's change is not
    ens = [
        {
            **r,
            "mean_fx_n": r["mean_fx_n"] * f,
            "peak_fx_n": r["peak_fx_n"] * g,
            "peak_1s_fx_n": r["peak_1s_fx_n"],
        }
        for r in rows
        for f, g in ((0.98, 0.7), (1.0, 1.0), (1.02, 1.3))
    ]
    (text, _) = conv.trend(ens)
    assert "mean F_x x 2.00 +- 0.14 (higher with the finer particles)" in text
    assert "peak x 1.10 +- 1.16 (inconclusive: the interval holds 1 but is too wide" in text
    assert "- 2 layer(s), d = 0.55 m, 3 run(s): mean F_x 0.200 +- 0.010 MN" in conv.layer_summary(ens)[1]


def test_rows_read_back_keep_a_numeric_commit_as_text(tmp_path: Path) -> None:
    path = tmp_path / "runs.csv"
    path.write_text("case,preset,seed,commit,horizontal.peak_n\n0b48,CB100-F05-V10,2,4344623,9.5e5\n")
    (row,) = bl.read_rows(path)
    assert row["commit"] == "4344623" and row["seed"] == 2.0 and row["horizontal.peak_n"] == 9.5e5


def test_keep_reads_back_only_the_runs_of_the_asked_duration(tmp_path: Path) -> None:
    path = tmp_path / "loads_convergence.csv"
    path.write_text(
        "layers,seed,mean_fx_n,duration_s,commit\n1,1,1.2e5,11,0466123\n1,2,1.3e5,7.3,53ba5d2\n2,1,2e5,,x\n"
    )
    (row,) = conv.kept_rows(path, 11.0)
    assert row == {"layers": 1.0, "seed": 1.0, "mean_fx_n": 1.2e5, "duration_s": 11.0, "commit": "0466123"}
    assert conv.kept_rows(tmp_path / "none.csv", 11.0) == []


def test_travel_windows_average_each_5_m_of_travel_after_contact() -> None:
    import numpy as np

    t = np.linspace(0.0, 13.0, 1301)  # 1 m/s from x = -0.5 m; contact at t = 1 s (x = 0.5 m)
    x = -0.5 + t
    f = np.where(t < 6.0, 1.0, 3.0)  # the first 5 m of travel after contact at 1, the next at 3
    w = bl.travel_windows(t, f, x, 1.0)
    assert set(w) == {"fx_travel_05_n", "fx_travel_10_n"}  # 12 m travelled: two whole windows
    assert w["fx_travel_05_n"] == pytest.approx(1.0) and w["fx_travel_10_n"] == pytest.approx(3.0)
    assert bl.travel_windows(t, f, x, math.inf) == {}  # no contact, no windows
    volume = bl.travel_windows(t, 10 * f, x, 1.0, "rubble_travel", "m3")  # another series, its own keys
    assert volume == {"rubble_travel_05_m3": pytest.approx(10.0), "rubble_travel_10_m3": pytest.approx(30.0)}
    assert [bl.window_end_m(k) for k in volume] == [5.0, 10.0]


def test_variants_stay_out_of_the_matrix_trends_and_get_their_own_verdicts() -> None:
    # 52 deg: mean 1 MN +-1 %, ISO 2 MN; 30 deg: mean 0.5 MN +-1 %, ISO 1 MN (ISO's ratio 0.5)
    def pair(preset: str, mean: float, iso: float) -> list[bl.Row]:
        return [
            _run(
                preset,
                1.0,
                5e5,
                1.0,
                2 * mean * f,
                seed,
                **{"horizontal.mean_n": mean * f, "iso19906_n": iso},
            )
            for seed, f in ((1, 0.99), (2, 1.0), (3, 1.01))
        ]

    rows = pair("CB100-F05-V10", 1e6, 2e6) + pair("CB100-F05-V10-S30", 5e5, 1e6)
    pts = bl.by_point(rows)
    assert set(bl.matrix_points(pts)) == {"CB100-F05-V10"}  # the 30 deg runs join no thickness trend
    text = "\n".join(bl.slope_section(pts))
    assert "| CB100-F05-V10-S30 | 3 / 3 | 0.50 +- 0.02 |" in text
    assert "mean: x 0.50 +- 0.02 against ISO's x 0.50: agrees with ISO" in text
    flat = pair("CB100-F05-V10", 1e6, 2e6) + pair("CB100-F05-V10-S30", 1e6, 1e6)
    assert "no slope effect resolved, where ISO predicts one" in "\n".join(
        bl.slope_section(bl.by_point(flat))
    )
    assert bl.slope_verdict(0.8, 0.5, 0.5).endswith(
        "inconclusive (the interval holds both ISO's ratio and 1)"
    )
    assert bl.slope_section(bl.by_point(rows[:3])) == [
        "## Slope: a 30 deg cone against the 52 deg one",
        "",
        "Not run yet (the `-S30` presets).",
        "",
    ]


def test_strength_and_speed_are_read_pair_by_pair_and_pooled() -> None:
    # 0.7 MPa carries 1.4 x the 0.5 MPa load at two thicknesses (ISO 1.3 x); 1 m/s 1.2 x 0.5 m/s; 0.1 m/s
    # the same as 0.5 m/s. Each point: three runs at +-1 %.
    def point(h: float, sf: float, v: float, load: float) -> list[bl.Row]:
        name = fc.FieldCase(h, sf, v).name
        iso = 1e6 * (1.3 if sf == 7e5 else 1.0)
        return [
            _run(name, h, sf, v, load * f, s, **{"horizontal.mean_n": load * f / 3, "iso19906_n": iso})
            for s, f in ((1, 0.99), (2, 1.0), (3, 1.01))
        ]

    rows = []
    for h in (0.75, 1.0):
        rows += point(h, 5e5, 0.5, 1e6 * h) + point(h, 7e5, 0.5, 1.4e6 * h)
    rows += point(1.0, 5e5, 1.0, 1.2e6) + point(1.0, 5e5, 0.1, 1e6)
    text = "\n".join(bl.strength_speed_section(bl.by_point(rows)))
    assert "| CB100-F07-V05 | CB100-F05-V05 | 3 / 3 | 1.40 +- 0.05 | - | 1.40 +- 0.05 | 1.30 |" in text
    assert (
        "CB100-F07-V05 against CB100-F05-V05: peak x 1.40 +- 0.05 against ISO's x 1.30: differs from ISO"
        in text
    )
    assert (
        "Pooled, 0.7 against 0.5 MPa over 2 pairs" in text
        and "peak x 1.40 (95 % interval 1.40 to 1.40)" in text
    )
    assert "; ISO 19906 x 1.30." in text
    assert "CB100-F05-V10 against CB100-F05-V05: peak x 1.20 +- 0.04: the load rises with the speed" in text
    assert "CB100-F05-V01 against CB100-F05-V05: peak x 1.00 +- 0.04: no speed effect resolved;" in text
    assert "Pooled, 1 against 0.5 m/s" not in text  # one pair a speed: nothing to pool
    assert bl.speed_verdict(1.1, 0.5).endswith("(nor ruled out: the interval is wider than +-0.3)")
    assert bl.strength_speed_section(bl.by_point(point(1.0, 5e5, 0.5, 1e6)))[2].startswith("Not run yet")


def test_the_longer_sheet_shows_a_steady_load_or_says_it_cannot(tmp_path: Path) -> None:
    def long_run(preset: str, seed: int, level: list[float]) -> bl.Row:
        windows = [f"{5 * (k + 1):02d}" for k in range(len(level))]
        return _run(
            preset,
            1.0,
            5e5,
            1.0,
            3e6,
            seed,
            fx_mid_third_n=1.0,
            fx_last_third_n=1.0,
            **{f"fx_travel_{w}_n": v for w, v in zip(windows, level, strict=True)},
        )

    base = [
        _run("CB100-F05-V10", 1.0, 5e5, 1.0, 3e6, s, **{"horizontal.mean_n": 1e6 * f})
        for s, f in ((1, 0.98), (2, 1.02))
    ]
    flat = [
        long_run("CB100-F05-V10-L60", s, [5e5] + [1e6 * f] * 6) for s, f in ((1, 0.97), (2, 1.0), (3, 1.03))
    ]
    text = "\n".join(bl.steady_section(bl.by_point(base + flat)))
    assert "| travel | CB100-F05-V10 (40 m, 2 runs) | CB100-F05-V10-L60 (60 m, 3 runs) |" in text
    assert (
        "| 0-5 m | 1.00 +- 0.25 (0-15 m) | 0.50 +- 0.00 |" in text and "| 30-35 m |  | 1.00 +- 0.07 |" in text
    )
    assert "after the first window: +0 +- 0 % per 10 m from 5 to 35 m (6 windows): steady: no trend" in text
    assert "second half of its 35 m of travel: +0 +- 0 % per 10 m from 20 to 35 m (3 windows): steady" in text
    # the first 15 m: (0.5 + 1 + 1) / 3 MN against the 40 m sheet's 1 MN
    assert "Its mean over the first 15 m is 0.83 +- " in text
    # rising over the first 35 m, level over the last 40 of a 100 m sheet: steady in its second half only
    rising = [1 + 0.5 * k for k in range(6)]
    longer = [
        long_run("CB100-F05-V10-L100", s, [5e5] + [1e6 * x * f for x in rising + [3.5] * 8])
        for s, f in ((1, 0.9), (2, 1.0), (3, 1.1))
    ]
    for r in longer:  # the pile grows over the first 35 m and then stays
        r.update({f"rubble_travel_{5 * (k + 1):02d}_m3": 10.0 * min(k + 1, 7) for k in range(15)})
    text = "\n".join(bl.steady_section(bl.by_point(base + flat + longer)))
    assert (
        "L100, the rubble volume (solid, mean over each 5 m): 10 m3 over the first window, 70 m3 over" in text
    )
    assert "L100, the rubble volume" in text and "from 40 to 75 m (7 windows): steady" in text
    assert "L60, the rubble volume" not in text  # the 60 m runs have no pile windows
    assert "CB100-F05-V10-L100 (100 m, 3 runs) |" in text and "| 70-75 m |  |  | 3.50 +- 0.87 |" in text
    assert "L100, after the first window: +" in text and "(14 windows): still rising, not steady." in text
    assert "75 m of travel: +0 +- 0 % per 10 m from 40 to 75 m (7 windows): steady: no trend" in text
    # 3.5 MN against the 40 m sheet's 1 MN
    assert (
        "L100, the mean over the second half of its travel: 3.50 +- 0.87 MN, 3.50 +- 1.24 times CB100-F05-V10"
        in text
    )
    # the 100 m sheet's first 35 m against the 60 m sheet's: rising against level, so a difference
    assert (
        "Its mean over the first 35 m is 2.15 +- " in text
        and "the far wall's distance changes the load" in text
    )
    assert "Its mean over the first 15 m is 0.83 +- " in text  # and against the 40 m sheet too
    rising_60 = [
        long_run("CB100-F05-V10-L60", s, [5e5] + [1e6 * (1 + 0.25 * k) * f for k in range(6)])
        for s, f in ((1, 0.9), (2, 1.0), (3, 1.1))
    ]
    assert ": still rising, not steady." in "\n".join(bl.steady_section(bl.by_point(base + rising_60)))
    # the plot: a load panel and, with pile windows, a rubble-volume panel under it
    from PIL import Image

    bl.plots(base + flat + longer, tmp_path)
    with Image.open(tmp_path / "loads_travel.png") as png:
        two = png.size
    bl.plots(base + flat, tmp_path)
    with Image.open(tmp_path / "loads_travel.png") as png:
        one = png.size
    assert two[1] > 1.8 * one[1] and two[0] == one[0]
    assert bl.steady_verdict(0.05, 0.2).startswith("no trend resolved, but the interval is too wide")
    assert bl.steady_section(bl.by_point(base))[2] == "Not run yet (the `-L60` and `-L100` presets)."


def test_hosts_name_the_cpu_of_each_points_runs() -> None:
    pts = {
        "A": [{"cpu": "family 25 model 1, AVX2"}, {"cpu": "family 26 model 2, AVX-512"}],
        "B": [{"cpu": "family 25 model 1, AVX2"}, {}],
    }
    assert bl.hosts_text(pts) == (
        "Hosts of the runs (the wall times compare only on one host): family 25 model 1, AVX2: A, B; "
        "family 26 model 2, AVX-512: A; not recorded: B."
    )
