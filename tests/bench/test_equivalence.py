"""bench_equivalence's verdicts: a comparison too small to decide says so (issue 23)."""

from __future__ import annotations

import numpy as np

from bench import bench_equivalence as eq


def _row(setting: str, verdict: str) -> dict[str, object]:
    return {"setting": setting, "statistic": "H", "verdict": verdict, "note": ""}


def test_verdicts_within_outside_inconclusive() -> None:
    assert eq.verdict(-3.0, 4.0, 5.0) == "within"
    assert eq.verdict(6.0, 9.0, 5.0) == "outside"
    assert eq.verdict(-9.0, 4.0, 5.0) == "inconclusive"


def test_a_coarser_dt_that_passes_where_a_finer_fails_is_inconclusive() -> None:
    rows = [_row("fine", "inconclusive"), _row("mid", "within"), _row("coarse", "within")]
    eq.apply_ladder(rows, ["fine", "mid", "coarse"])  # type: ignore[arg-type]
    assert [r["verdict"] for r in rows] == ["inconclusive", "inconclusive", "inconclusive"]
    assert rows[1]["note"] == "within, but fine is not"


def test_a_ladder_that_passes_from_the_finest_on_keeps_its_verdicts() -> None:
    rows = [_row("fine", "within"), _row("coarse", "within")]
    eq.apply_ladder(rows, ["fine", "coarse"])  # type: ignore[arg-type]
    assert [r["verdict"] for r in rows] == ["within", "within"]


def test_bootstrap_interval_covers_a_known_difference() -> None:
    rng = np.random.default_rng(0)
    ref = rng.normal(100.0, 5.0, 200)
    got = rng.normal(110.0, 5.0, 200)
    diff, lo, hi = eq.boot_diff(ref, got, 2000, np.random.default_rng(1))
    assert lo < 10.0 < hi and abs(diff - 10.0) < 2.0
    assert eq.n_needed(ref, got, 5.0) < 200


def test_seeds_and_labels() -> None:
    assert eq.parse_seeds("1-3,7,9-10") == [1, 2, 3, 7, 9, 10]
    assert eq.slug("auto, midstep (the default)") == "auto_midstep_the_default"


def test_stored_runs_of_an_earlier_analysis_are_a_group(tmp_path) -> None:
    # the reference's runs kept only as rows of an earlier NAME_runs.csv, against a setting 10 % higher
    stored = tmp_path / "earlier_runs.csv"
    header = "setting,folder,dt_s,wall_s," + ",".join(eq.STATS)
    lines = [header]
    for label, scale in (("ref: dt = 1e-5", 1.0), ("coarse", 1.1)):
        for k in range(12):
            vals = ",".join(f"{scale * (100.0 + k % 3):g}" for _ in eq.STATS)
            lines.append(f'"{label}",/gone/{label}/seed_{k},1e-05,{10 + k},{vals}')
    stored.write_text("\n".join(lines) + "\n")
    out = tmp_path / "out"
    ref, coarse = f"reference: dt = 1e-5={stored}#ref: dt = 1e-5", f"coarse={stored}#coarse"
    groups = ["--group", ref, "--group", coarse]
    rc = eq.main([*groups, "--boot", "500", "--out", str(out), "--name", "eq"])
    assert rc == 0
    rows = list(__import__("csv").DictReader((out / "eq.csv").open()))
    assert {r["setting"] for r in rows} == {"coarse"} and len(rows) == len(eq.STATS)
    assert all(abs(float(r["diff_pct"]) - 10.0) < 0.01 and r["verdict"] == "outside" for r in rows)
    assert all(r["walls_side_by_side"] == "True" for r in rows)  # both from the one earlier analysis
    assert not eq.same_source({"ref": ("a.csv", "x")}, "new", "ref")  # run now against stored
    assert "read from earlier_runs.csv, setting 'ref: dt = 1e-5'" in (out / "eq.md").read_text()
    assert eq.main(["--group", f"reference={stored}#nothing", "--out", str(out)]) == 2


def test_items_with_one_label_join_into_one_ensemble(tmp_path) -> None:
    # an earlier analysis's 12 runs per setting, extended by 12 new seeds each (here: a second CSV)
    header = "setting,folder,dt_s,wall_s," + ",".join(eq.STATS)
    for name, base in (("first_runs.csv", 100.0), ("second_runs.csv", 104.0)):
        lines = [header]
        for label, scale in (("ref", 1.0), ("coarse", 1.1)):
            for k in range(12):
                vals = ",".join(f"{scale * (base + k % 3):g}" for _ in eq.STATS)
                lines.append(f"{label},/gone/{label}/seed_{k},1e-05,10,{vals}")
        (tmp_path / name).write_text("\n".join(lines) + "\n")
    first, second = tmp_path / "first_runs.csv", tmp_path / "second_runs.csv"
    out = tmp_path / "out"
    items = [f"ref={first}#ref", f"coarse={first}#coarse", f"ref={second}#ref", f"coarse={second}#coarse"]
    argv = [x for item in items for x in ("--group", item)]
    assert eq.main([*argv, "--boot", "500", "--out", str(out), "--name", "eq"]) == 0
    rows = list(__import__("csv").DictReader((out / "eq.csv").open()))
    assert {(r["setting"], r["n"], r["n_ref"]) for r in rows} == {("coarse", "24", "24")}
    assert all(abs(float(r["diff_pct"]) - 10.0) < 0.01 for r in rows)
    assert all(r["walls_side_by_side"] == "False" for r in rows)  # two sources: not one call's walls
    md = (out / "eq.md").read_text()
    assert "12 read from first_runs.csv (setting 'ref') + 12 read from second_runs.csv (setting 'ref')" in md
