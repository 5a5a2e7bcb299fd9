"""bench.lib.decks: the bench scenes' stock-LIGGGHTS decks are the engine's scene and deck sections."""

from __future__ import annotations

from pathlib import Path

from bench.lib.decks import build_files, deck_text, scene_spec
from engine import deck as dk
from engine.run import plan_for


def _commands(text: str) -> list[str]:
    return [ln for ln in text.splitlines() if ln and not ln.startswith("#")]


def test_a_bench_deck_is_the_case_scene_without_driver_commands(tmp_path: Path) -> None:
    spec = scene_spec("small d=1m", length_m=12.0, width_m=8.0, layers=2, diameter_m=1.0)
    files = build_files(spec, tmp_path, run_steps=300, name="small d=1m")
    assert files.data.is_absolute() and files.data.is_file() and files.stl.is_file()
    assert files.scene.derived.diameter_m == 1.0 and files.scene.derived.dt_s == 1e-5
    assert files.n_particles > 0 and files.n_touching_pairs > files.n_particles  # a bonded lattice
    bonds = "rubble_bonds sigma_max 9e4 tau_max 9e4"
    text = deck_text(files, 100, 200, bonds_line=bonds)
    cmds = _commands(text)
    assert text.startswith("# rubble bench deck: small d=1m, ")
    assert [c for c in cmds if c.startswith("rubble")] == [bonds]  # nothing else stock LIGGGHTS lacks
    assert cmds[-2:] == ["run 100", "run 200"] and cmds.index(bonds) < cmds.index("run 100")
    assert f"read_data {files.data}" in cmds and "processors 1 * 1" in cmds
    assert _commands(deck_text(files, 100, 200)) == [c for c in cmds if c != bonds]
    # the contacts, neighbour lists, time step, gravity and walls are a case deck's, line for line
    case = _commands(dk.case_deck(files.scene, files.scene_files(), plan_for(files.scene)).text())
    shared = [c for c in cmds if c.startswith(("fix m_", "pair_", "neighbor", "neigh_modify", "timestep"))]
    shared += [c for c in cmds if c.startswith(("fix gravity", "fix cone_", "fix wall_"))]
    assert shared and all(c in case for c in shared)
    assert "fix cone all mesh/surface file" in text and "viscous" in text and "buoyancy level 100 " in text
