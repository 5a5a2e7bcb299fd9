"""Every preset's scene and deck; the full-size decks are accepted by LIGGGHTS."""

import os
from pathlib import Path

import pytest

from engine import deck as dk
from engine import native, presets
from engine.run import plan_for
from engine.scene.build import HEADROOM_M, build_scene, write_scene
from engine.scene.cone import signed_distance_cone
from engine.spec import apply_overrides


# every reference preset, and one field case per thickness (the field cases differ in little else)
@pytest.mark.parametrize(
    "name", presets.reference_names() + ["CB050-F05-V05", "CB075-F07-V10", "CB100-F05-V01"]
)
def test_preset_scene_and_deck(name: str, tmp_path: Path) -> None:
    spec = presets.preset(name)
    scene = build_scene(spec)
    r = scene.derived.radius_m
    # the sheet clears the cone by the requested gap and lies inside the walls
    gap = signed_distance_cone(scene.cone, scene.positions[scene.positions[:, 0] < 3.0]).min() - r
    assert gap == pytest.approx(spec.sheet.gap_to_cone_m, abs=1e-6)
    assert scene.positions[:, 1].min() - r > scene.side_walls_y_m[0]
    assert scene.positions[:, 1].max() + r < scene.side_walls_y_m[1]
    assert scene.positions[:, 0].max() + r < scene.far_wall_x_m
    # room for a pile over the cone; the floor starts under the cone and the sheet and shrink-wraps
    assert scene.box[2][1] == pytest.approx(scene.cone.bounds[1, 2] + HEADROOM_M)
    assert scene.box[2][0] < min(scene.cone.bounds[0, 2], scene.positions[:, 2].min()) - r
    files = write_scene(scene, tmp_path)
    text = dk.case_deck(scene, files, plan_for(scene)).text()
    assert ("rubble_bonds" in text) == spec.bonds.enabled
    assert f"timestep {dk.num(scene.derived.dt_s)}" in text
    assert f"upto {scene.derived.steps}" in text


@pytest.mark.parametrize("name", ["T61", "T63"])
def test_full_size_deck_is_accepted_by_liggghts(name: str, tmp_path: Path) -> None:
    scene = build_scene(presets.preset(name))
    files = write_scene(scene, tmp_path)
    (tmp_path / "frames").mkdir()
    plan = plan_for(scene)
    assert plan.ranks == min(os.cpu_count() or 1, scene.n_particles // 2500)  # numerics.ranks = auto
    deck = dk.case_deck(scene, files, plan)
    # several ranks split the box across the travel (y), so the pile at the cone is shared
    assert (f"processors 1 {plan.ranks} 1" in deck.text()) == (plan.ranks > 1)
    text = deck.text().replace(f"rubble_run upto {plan.total_steps}", "rubble_run upto 20")
    path = tmp_path / "in.case"
    path.write_text(text)
    result = native.launch(path, ranks=plan.ranks, cwd=tmp_path)
    assert result.ok, native.failure_reason(result)
    stats = (tmp_path / "bonds.txt").read_text().splitlines()
    assert int(float(stats[-1].split()[2])) == (16703 if name == "T61" else 235752)


def test_neighbour_skin_follows_the_spec(tmp_path: Path) -> None:
    for skin_d, d_m, name in [(0.3, 1.0, "T61"), (0.1, 1.0, "T61"), (0.6, 0.5, "T65")]:
        spec = apply_overrides(presets.preset(name), [f"numerics.neighbor_skin_d={skin_d}"])
        scene = build_scene(spec)
        files = write_scene(scene, tmp_path / f"{name}-{skin_d}")
        lines = dk.case_deck(scene, files, plan_for(scene)).text().splitlines()
        assert f"neighbor {skin_d * d_m:g} bin" in lines


def _t61_deck_lines(folder: Path, override: str) -> tuple[list[str], int]:
    """T61's case deck with one override: its lines, and the index of its one rubble_bonds line."""
    scene = build_scene(apply_overrides(presets.preset("T61"), [override]))
    lines = dk.case_deck(scene, write_scene(scene, folder), plan_for(scene)).text().splitlines()
    bond_lines = [k for k, ln in enumerate(lines) if ln.startswith("rubble_bonds")]
    assert len(bond_lines) == 1
    return lines, bond_lines[0]


def test_bond_precision_reaches_the_bond_directive(tmp_path: Path) -> None:
    for precision in ("double", "mixed"):
        lines, k = _t61_deck_lines(tmp_path / precision, f"numerics.bond_precision={precision}")
        assert f" precision {precision} " in lines[k]


def test_bonded_contacts_reach_the_bond_directive(tmp_path: Path) -> None:
    for contacts in ("native", "liggghts"):
        lines, k = _t61_deck_lines(tmp_path / contacts, f"numerics.bonded_contacts={contacts}")
        assert f" contacts {contacts} " in lines[k]
        # The driver's contacts need the pair style (and its constants) defined before the bonds.
        assert any(ln.startswith("pair_style gran") for ln in lines[:k])


def test_lattice_gap_spaces_the_neighbours_and_is_limited_by_the_bond_strength() -> None:
    from scipy.spatial import cKDTree

    from engine.validation import validate

    touching = build_scene(presets.preset("T61"))
    spec = apply_overrides(presets.preset("T61"), ["numerics.lattice_gap_d=1e-6"])
    gapped = build_scene(spec)
    d = gapped.derived.diameter_m
    assert gapped.n_particles == touching.n_particles
    for scene, want in [(touching, d), (gapped, d * (1 + 1e-6))]:
        dist, _ = cKDTree(scene.positions).query(scene.positions, k=2)
        nearest = dist[:, 1]
        assert nearest.min() == pytest.approx(want, rel=1e-12)
        assert nearest.max() == pytest.approx(want, rel=1e-12)
    # the stretched sheet stays centred where the touching one was
    mid_gapped = 0.5 * (gapped.positions.min(axis=0) + gapped.positions.max(axis=0))
    mid_touching = 0.5 * (touching.positions.min(axis=0) + touching.positions.max(axis=0))
    assert mid_gapped == pytest.approx(mid_touching, abs=1e-9)
    assert not [i for i in validate(spec) if i.severity == "error"]
    # T61's bonds (k_n = 1e9 Pa/m, sigma_max = 9e4 Pa) would carry 10 % of their strength after 9e-6 d
    too_wide = apply_overrides(presets.preset("T61"), ["numerics.lattice_gap_d=2e-5"])
    errors = [i for i in validate(too_wide) if i.severity == "error"]
    assert [i.field for i in errors] == ["numerics.lattice_gap_d"]
    assert "10 % of sigma_max" in errors[0].message
