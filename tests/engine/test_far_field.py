"""Far-field freezing: frozen ice holds still until released, and a margin that covers the sheet
changes nothing."""

from pathlib import Path

import numpy as np
import pytest

from engine import outputs, results
from engine.run import run_case


def _frames(folder: Path) -> list[outputs.DumpFrame]:
    return [outputs.read_dump(f)[0] for _step, f in results.frame_files(folder)]


def _log(folder: Path) -> np.ndarray:
    return np.loadtxt(folder / "farfield.txt", ndmin=2)


def _deck(folder: Path) -> str:
    """The deck a run in ``folder`` ran (run_case writes it there)."""
    return (folder / "in.case").read_text()


def _far(tiny_spec, **changes: object):
    """The tiny case with the far field on, 3 m margin (most of the sheet frozen), and ``changes``."""
    return tiny_spec(numerics__far_field__enabled="true", numerics__far_field__margin_m=3, **changes)


def test_held_frozen_ice_holds_still_and_is_released_as_the_cone_comes(tiny_spec, tmp_path: Path) -> None:
    spec = _far(
        tiny_spec,
        numerics__duration_s=2,
        numerics__far_field__rigid="false",
    )
    run_case(spec, tmp_path)
    log = _log(tmp_path)  # step time active frozen
    assert (log[:, 2] + log[:, 3] == 149).all()
    assert 0 < log[0, 2] < 40  # most of the sheet starts frozen
    assert np.all(np.diff(log[:, 3]) <= 0) and log[-1, 3] < log[0, 3]  # released, never re-frozen
    frames = _frames(tmp_path)
    first, last = frames[0], frames[-1]
    # particles still frozen at the end have not moved at all
    still = int(log[-1, 3])
    moved = np.linalg.norm(
        np.c_[last["x"] - first["x"], last["y"] - first["y"], last["z"] - first["z"]], axis=1
    )
    assert int((moved == 0.0).sum()) >= still
    assert (moved > 1e-3).any()  # and the ice near the cone did move


def test_a_margin_that_covers_the_sheet_changes_nothing(tiny_spec, tmp_path: Path) -> None:
    base = run_case(tiny_spec(numerics__duration_s=1), tmp_path / "off")
    wide = run_case(
        tiny_spec(
            numerics__duration_s=1, numerics__far_field__enabled="true", numerics__far_field__margin_m=100
        ),
        tmp_path / "on",
    )
    assert _log(tmp_path / "on")[:, 3].max() == 0
    a, b = _frames(tmp_path / "off")[-1], _frames(tmp_path / "on")[-1]
    for c in ("x", "y", "z", "vx", "vz"):
        np.testing.assert_array_equal(a[c], b[c])
    assert base.final_metrics == wide.final_metrics


@pytest.mark.parametrize("rigid", [False, True])
def test_skipping_bonds_between_frozen_particles_changes_nothing(
    tiny_spec, tmp_path: Path, rigid: bool
) -> None:
    # Held ice: those bonds see no motion at all, so skipping them changes no bit. Rigid ice: a
    # rigid motion moves their ends together up to round-off, so only round-off may differ; that
    # is compared before the cone's contact, which would amplify it (fracture is chaotic).
    from engine import native
    from engine.run import prepare

    spec = _far(
        tiny_spec,
        numerics__duration_s=0.4 if rigid else 1.5,
        numerics__far_field__rigid=str(rigid).lower(),
    )
    finals = []
    for name, keep_skip in (("skip", True), ("all", False)):
        folder = tmp_path / name
        _scene, plan, deck = prepare(spec, folder)
        text = deck.read_text()
        assert "skip_group frozen" in text
        assert (" rigid yes" in text) == rigid
        if not keep_skip:
            deck.write_text(text.replace(" skip_group frozen", ""))
        assert native.launch(deck, ranks=plan.ranks, cwd=folder, log_name="log").ok
        finals.append(_frames(folder)[-1])
    for c in ("x", "y", "z", "vx", "vy", "vz", "omegax"):
        if rigid:
            np.testing.assert_allclose(finals[0][c], finals[1][c], rtol=1e-8, atol=1e-9)  # 9 printed digits
        else:
            np.testing.assert_array_equal(finals[0][c], finals[1][c])


def test_damped_band_slows_only_the_ice_before_the_frozen_edge(tiny_spec, tmp_path: Path) -> None:
    from engine.run import prepare

    runs = {}
    for name, band in (("plain", 0.0), ("band", 2.0)):
        spec = _far(
            tiny_spec,
            numerics__duration_s=1.5,
            numerics__far_field__band_m=band,
            numerics__far_field__band_damping_per_s=50,
        )
        _scene, _plan, deck = prepare(spec, tmp_path / f"deck-{name}")
        assert (" band 2 damp 50" in deck.read_text()) == (band > 0)
        run_case(spec, tmp_path / name)
        runs[name] = _frames(tmp_path / name)[-1]
    a, b = runs["plain"], runs["band"]
    speed = {k: np.sqrt(r["vx"] ** 2 + r["vy"] ** 2 + r["vz"] ** 2) for k, r in runs.items()}
    assert not np.array_equal(a["z"], b["z"])  # the band acted
    assert speed["band"].sum() < speed["plain"].sum()  # and it takes energy out


def test_ice_is_released_by_its_bond_load_between_frames(tiny_spec, tmp_path: Path) -> None:
    # The release check reads the per-atom bond stress ratio every check interval (rubble_bonds
    # ratio_every), not only at the frames: with one frame per second, a low release ratio must
    # free more ice than the distance rule alone before the second frame.
    frozen_before_frame = {}
    for name, ratio in (("load", 0.01), ("distance", 1.0)):
        spec = _far(
            tiny_spec,
            numerics__duration_s=1.0,
            numerics__output_interval_s=1.0,
            numerics__far_field__release_ratio=ratio,
            numerics__far_field__load_release_ratio=0,  # the per-particle rule alone
        )
        run_case(spec, tmp_path / name)
        log = _log(tmp_path / name)  # step time active frozen
        before = log[log[:, 1] < 0.999]
        frozen_before_frame[name] = int(before[-1, 3])
    assert frozen_before_frame["load"] < frozen_before_frame["distance"]


def test_rigid_frozen_ice_moves_as_one_body(tiny_spec, tmp_path: Path) -> None:
    # Held ice does not move at all (first test); rigid ice moves, and every pair of particles still
    # frozen at the end keeps its distance: a rigid motion, driven by the load on the body.
    spec = _far(
        tiny_spec,
        numerics__duration_s=1.5,
        numerics__far_field__rigid="true",
        numerics__far_field__load_release_ratio=0,  # keep the body to the end
    )
    run_case(spec, tmp_path)
    log = _log(tmp_path)
    still = int(log[-1, 3])
    assert still > 20
    frames = _frames(tmp_path)
    first, last = frames[0], frames[-1]
    p0 = np.c_[first["x"], first["y"], first["z"]]
    p1 = np.c_[last["x"], last["y"], last["z"]]
    moved = np.linalg.norm(p1 - p0, axis=1)
    # the frozen ones all spin with the body's angular velocity, exactly
    spin = np.c_[last["omegax"], last["omegay"], last["omegaz"]]
    values, counts = np.unique(spin, axis=0, return_counts=True)
    assert counts.max() == still
    body = np.flatnonzero((spin == values[np.argmax(counts)]).all(axis=1))
    d0 = np.linalg.norm(p0[body, None] - p0[None, body], axis=2)
    d1 = np.linalg.norm(p1[body, None] - p1[None, body], axis=2)
    assert np.abs(d1 - d0).max() < 1e-7
    assert moved[body].max() > 1e-4  # and it did move


def test_wall_band_keeps_the_ice_along_the_walls_active(tiny_spec, tmp_path: Path) -> None:
    counts = {}
    for band in (0.0, 1.5):
        spec = _far(
            tiny_spec,
            numerics__duration_s=0.2,
            numerics__far_field__rigid="true",
            numerics__far_field__wall_band_m=band,
        )
        run_case(spec, tmp_path / f"run-{band}")
        assert ("freeze_box" in _deck(tmp_path / f"run-{band}")) == (band > 0)
        counts[band] = int(_log(tmp_path / f"run-{band}")[0, 3])
    assert 0 < counts[1.5] < counts[0.0]


def test_rigid_far_field_on_two_ranks_agrees_with_one(tiny_spec, tmp_path: Path) -> None:
    # The body's sums are reduced over the ranks, in another order than on one rank: round-off only.
    last = {}
    for ranks in (1, 2):
        spec = _far(
            tiny_spec,
            numerics__duration_s=1.5,
            numerics__far_field__rigid="true",
            numerics__far_field__load_release_ratio=0,  # the body to the end
            numerics__ranks=ranks,
        )
        assert run_case(spec, tmp_path / str(ranks)).ranks == ranks
        last[ranks] = _frames(tmp_path / str(ranks))[-1]
    for c in ("x", "y", "z"):
        np.testing.assert_allclose(last[1][c], last[2][c], rtol=1e-8, atol=1e-9)  # 9 printed digits
    assert not np.array_equal(last[1]["z"], _frames(tmp_path / "1")[0]["z"])


def test_the_whole_far_field_is_released_when_it_carries_load(tiny_spec, tmp_path: Path) -> None:
    # load_release_ratio: once any frozen particle's horizontal load (walls, cone, moving ice)
    # reaches that fraction of one bond's strength, all of the far field moves at once. A tiny
    # ratio trips on the first load the frozen ice takes; off (0), release goes particle by
    # particle as the cone comes, and ice stays frozen to the end.
    logs = {}
    for name, ratio in (("off", 0.0), ("tiny", 1e-6)):
        spec = _far(
            tiny_spec,
            numerics__duration_s=1.0,
            numerics__far_field__rigid="true",
            numerics__far_field__load_release_ratio=ratio,
        )
        run_case(spec, tmp_path / name)
        assert (" load " in _deck(tmp_path / name)) == (ratio > 0)
        logs[name] = _log(tmp_path / name)  # step time active frozen
    off, tiny = logs["off"], logs["tiny"]
    assert off[0, 3] == tiny[0, 3] > 20  # the same ice starts frozen
    assert off[-1, 3] > 0  # without the load rule some stays frozen
    assert tiny[-1, 3] == 0  # with it, all of it goes
    gone = int(np.argmax(tiny[:, 3] == 0))
    assert tiny[gone - 1, 3] > 100  # at once, from most of the sheet still frozen
    assert tiny[gone, 1] < 1.0  # before the end of the run
