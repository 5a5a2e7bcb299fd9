"""Tests for engine.scene: HCP packing, cone meshes and LIGGGHTS data files."""

from __future__ import annotations

import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from engine.scene.cone import (
    cone_mesh,
    confederation_cone,
    distance_to_mesh,
    side_facet_slopes_deg,
    signed_distance_cone,
    write_stl,
)
from engine.scene.datafile import box_around, read_granular_data, write_granular_data
from engine.scene.hcp import diameter_for_thickness, hcp_sheet, sheet_thickness

LIGGGHTS = shutil.which("liggghts")
needs_liggghts = pytest.mark.skipif(LIGGGHTS is None, reason="liggghts not installed")


def _neighbour_counts(p: np.ndarray, d: float) -> np.ndarray:
    """Number of other centres at distance d (within 1e-9 d) of each centre."""
    tree = cKDTree(p)
    pairs = tree.query_pairs(d * (1.0 + 1e-9), output_type="ndarray")
    counts = np.zeros(len(p), dtype=int)
    np.add.at(counts, pairs[:, 0], 1)
    np.add.at(counts, pairs[:, 1], 1)
    return counts


# --------------------------------------------------------------------------- HCP


def test_diameter_for_thickness_matches_table2() -> None:
    assert diameter_for_thickness(1.0, 1) == pytest.approx(1.0)
    assert diameter_for_thickness(0.5, 1) == pytest.approx(0.5)
    assert diameter_for_thickness(1.0, 3) == pytest.approx(0.38, abs=5e-4)  # Table 2: 0.38 m
    for h, w in [(1.0, 3), (2.0, 5), (0.7, 2)]:
        assert sheet_thickness(diameter_for_thickness(h, w), w) == pytest.approx(h)


def test_one_layer_count_close_to_study() -> None:
    p = hcp_sheet(100.0, 50.0, layers=1, diameter_m=1.0)
    assert p.shape[1] == 3
    # study: 5729 (its lattice lets centres reach the footprint edge); ours keeps spheres fully inside
    assert 5600 <= len(p) <= 5800
    assert abs(len(p) - 5729) / 5729 < 0.02


def test_three_layer_count_close_to_study() -> None:
    p = hcp_sheet(50.0, 40.0, thickness_m=1.0, layers=3, diameter_m=0.38)
    assert abs(len(p) - 48048) / 48048 < 0.02


@pytest.mark.parametrize("rows_along", ["x", "y"])
@pytest.mark.parametrize("layers", [1, 2, 3])
def test_spheres_inside_footprint_and_origin(layers: int, rows_along: str) -> None:
    d, length, width = 0.5, 12.0, 7.0
    origin = (3.0, -2.0, 10.0)
    p = hcp_sheet(length, width, layers=layers, diameter_m=d, origin=origin, rows_along=rows_along)  # type: ignore[arg-type]
    r = 0.5 * d
    tol = 1e-9
    assert np.all(p[:, 0] - r >= origin[0] - tol) and np.all(p[:, 0] + r <= origin[0] + length + tol)
    assert np.all(p[:, 1] - r >= origin[1] - tol) and np.all(p[:, 1] + r <= origin[1] + width + tol)
    assert p[:, 2].min() == pytest.approx(origin[2])
    # centred: equal slack on both sides
    for ax, ext in ((0, length), (1, width)):
        lo = p[:, ax].min() - r - origin[ax]
        hi = origin[ax] + ext - (p[:, ax].max() + r)
        assert lo == pytest.approx(hi, abs=1e-9)


@pytest.mark.parametrize("layers", [1, 2, 3, 4])
def test_nearest_neighbours_exactly_d_and_no_overlap(layers: int) -> None:
    d = 0.38
    p = hcp_sheet(8.0, 6.0, layers=layers, diameter_m=d)
    dist, _ = cKDTree(p).query(p, k=2)
    nn = dist[:, 1]
    assert nn.min() == pytest.approx(d, rel=1e-9)
    assert nn.max() == pytest.approx(d, rel=1e-9)  # every sphere touches at least one other


def test_layer_spacing_and_thickness() -> None:
    d = 0.38
    p = hcp_sheet(6.0, 6.0, layers=3, diameter_m=d)
    zs = np.unique(np.round(p[:, 2], 9))
    assert len(zs) == 3
    assert np.diff(zs) == pytest.approx([d * math.sqrt(2.0 / 3.0)] * 2)
    thickness = p[:, 2].max() - p[:, 2].min() + d
    assert thickness == pytest.approx(sheet_thickness(d, 3))
    assert thickness == pytest.approx(1.0, abs=1e-3)


def test_coordination_single_layer_is_six() -> None:
    d = 1.0
    p = hcp_sheet(20.0, 20.0, layers=1, diameter_m=d)
    counts = _neighbour_counts(p, d)
    c = p[:, :2].mean(axis=0)
    interior = np.all(np.abs(p[:, :2] - c) < 6.0, axis=1)
    assert interior.sum() > 50
    assert np.all(counts[interior] == 6)
    assert counts.max() == 6


def test_coordination_three_layers_is_twelve_in_middle() -> None:
    d = 0.38
    p = hcp_sheet(8.0, 8.0, layers=3, diameter_m=d)
    counts = _neighbour_counts(p, d)
    zs = np.unique(np.round(p[:, 2], 9))
    c = p[:, :2].mean(axis=0)
    interior = np.all(np.abs(p[:, :2] - c) < 2.5, axis=1)
    middle = interior & np.isclose(p[:, 2], zs[1])
    outer = interior & ~np.isclose(p[:, 2], zs[1])
    assert middle.sum() > 20
    assert np.all(counts[middle] == 12)
    assert np.all(counts[outer] == 9)  # 6 in-plane + 3 in the middle layer
    assert counts.max() == 12


def test_abab_stacking() -> None:
    """Layers 0 and 2 are vertically aligned (A), layer 1 is shifted (B): HCP, not FCC."""
    d = 0.5
    p = hcp_sheet(6.0, 6.0, layers=3, diameter_m=d, centre=False)
    zs = np.unique(np.round(p[:, 2], 9))
    a0 = p[np.isclose(p[:, 2], zs[0]), :2]
    b1 = p[np.isclose(p[:, 2], zs[1]), :2]
    a2 = p[np.isclose(p[:, 2], zs[2]), :2]
    assert np.allclose(np.sort(a0, axis=0), np.sort(a2, axis=0))
    dmin, _ = cKDTree(a0).query(b1)
    assert dmin.min() == pytest.approx(d / math.sqrt(3.0))  # over a hollow, not above a sphere


def test_bad_arguments() -> None:
    with pytest.raises(ValueError):
        hcp_sheet(10.0, 10.0, layers=0, diameter_m=1.0)
    with pytest.raises(ValueError):
        hcp_sheet(10.0, 10.0, layers=1)
    with pytest.raises(ValueError):
        hcp_sheet(10.0, 10.0, thickness_m=1.0, layers=3, diameter_m=0.5)  # inconsistent
    p = hcp_sheet(10.0, 10.0, thickness_m=1.0, layers=3)  # diameter derived from the thickness
    assert p[:, 2].max() - p[:, 2].min() + diameter_for_thickness(1.0, 3) == pytest.approx(1.0)


# --------------------------------------------------------------------------- cone


def test_cone_watertight_and_facets() -> None:
    for facets in (12, 64):
        m = cone_mesh(facets=facets, upper_slope_deg=78.0, upper_start_height_m=4.0)
        assert m.is_watertight and m.is_winding_consistent and m.volume > 0
        # 2 side bands x 2 triangles per facet + 2 caps x facets
        assert len(m.faces) == facets * (2 * 2 + 2)
        # side facets: one normal direction per facet per band
        side = np.abs(m.face_normals[:, 2]) < 1.0 - 1e-9
        dirs = np.round(np.degrees(np.arctan2(m.face_normals[side, 1], m.face_normals[side, 0])), 6) % 360
        assert len(np.unique(dirs)) == facets


def test_cone_slopes_measured_from_mesh() -> None:
    m = cone_mesh(slope_deg=52.0, upper_slope_deg=78.0, upper_start_height_m=4.0)
    slopes = np.unique(np.round(side_facet_slopes_deg(m), 6))
    assert slopes == pytest.approx([52.0, 78.0])
    m30 = cone_mesh(slope_deg=30.0, height_above_m=3.0)
    assert np.unique(np.round(side_facet_slopes_deg(m30), 6)) == pytest.approx([30.0])


def test_cone_slope_from_facet_geometry() -> None:
    """Independent of normals: rise over inward run along a facet's centre line."""
    m = cone_mesh(slope_deg=52.0, facets=12, facet_facing_ice=True, height_above_m=3.0)
    # facet centre faces +x: its trace in the y = 0 plane
    z0, z1 = -2.0, 2.0
    x = []
    for z in (z0, z1):
        # the mesh boundary along +x at height z: a convex-hull section
        pts = np.array([[xx, 0.0, z] for xx in np.linspace(0.0, 15.0, 30001)])
        outside = signed_distance_cone(m, pts) > 0
        x.append(pts[np.argmax(outside), 0])
    slope = math.degrees(math.atan2(z1 - z0, x[0] - x[1]))
    assert slope == pytest.approx(52.0, abs=0.05)


def test_signed_distance_cone_on_the_waisted_study_cone() -> None:
    """The study's 52/78 deg cone is not convex; inside/outside from its own profile, |distance| from
    the triangle search, and the bounded variant exact wherever it is at most its limit."""
    m = confederation_cone()
    assert not m.is_convex
    meta = m.metadata["cone"]
    zs, aps = np.array(meta["profile"]).T
    facet_angles = meta["rotation_rad"] + math.pi / 12 * (2 * np.arange(12) + 1)
    normals = np.column_stack([np.cos(facet_angles), np.sin(facet_angles)])
    rng = np.random.default_rng(3)
    pts = rng.uniform([-10.0, -10.0, -5.0], [10.0, 10.0, 12.0], size=(4000, 3))
    # inside: within the height range and within the 12-gon of the apothem at that height
    reach = np.max(pts[:, :2] @ normals.T, axis=1)
    inside = (pts[:, 2] > zs[0]) & (pts[:, 2] < zs[-1]) & (reach < np.interp(pts[:, 2], zs, aps))
    assert 200 < inside.sum() < 3800
    d = signed_distance_cone(m, pts)
    assert np.array_equal(d < 0, inside)
    # some of those inside points lie outside a face's plane (the waist): a single convex test fails there
    planes = pts @ m.face_normals.T - np.einsum("ij,ij->i", m.face_normals, m.triangles[:, 0])
    assert (inside & (planes.max(axis=1) > 0)).sum() > 10
    np.testing.assert_allclose(np.abs(d), distance_to_mesh(m, pts), rtol=0, atol=1e-12)
    limit = 0.6
    b = signed_distance_cone(m, pts, exact_within_m=limit)
    exact = d <= limit
    assert 50 < exact.sum() < len(pts) - 50
    np.testing.assert_array_equal(b[exact], d[exact])
    assert np.all(b[~exact] > limit) and np.all(b[~exact] <= d[~exact] + 1e-12)
    with pytest.raises(ValueError, match="exact_within_m"):
        signed_distance_cone(m, pts, exact_within_m=-1.0)


def test_cone_waterline_width_and_orientation() -> None:
    edge = cone_mesh(facets=12, height_above_m=3.0)
    face = cone_mesh(facets=12, height_above_m=3.0, facet_facing_ice=True)
    apothem = 7.0
    # distance across flats at z = 0 is D: the facet plane is 7 m from the axis
    assert signed_distance_cone(face, np.array([[apothem, 0.0, 0.0]]))[0] == pytest.approx(0.0, abs=1e-9)
    # with an edge to the ice, +x reaches the circumradius
    rc = apothem / math.cos(math.pi / 12)
    assert signed_distance_cone(edge, np.array([[rc, 0.0, 0.0]]))[0] == pytest.approx(0.0, abs=1e-9)
    assert face.bounds[1, 0] < edge.bounds[1, 0]


def test_cone_heights_and_clipping() -> None:
    m = confederation_cone()
    assert m.bounds[0, 2] == pytest.approx(-4.0)
    assert m.bounds[1, 2] == pytest.approx(11.0)
    assert not m.metadata["cone"]["clipped"]
    # single 52 deg slope from a 14 m waterline would close 5.47 m up: clipped below 11 m
    c = cone_mesh(slope_deg=52.0, height_above_m=11.0, min_top_radius_m=0.25)
    assert c.metadata["cone"]["clipped"]
    assert c.bounds[1, 2] == pytest.approx((7.0 - 0.25) * math.tan(math.radians(52.0)))
    assert c.is_watertight
    assert np.unique(np.round(side_facet_slopes_deg(c), 6)) == pytest.approx([52.0])


def test_distance_to_mesh_simple() -> None:
    m = cone_mesh(facets=12, height_above_m=3.0, facet_facing_ice=True)
    p = np.array([[0.0, 0.0, 13.0], [0.0, 0.0, -10.0]])
    assert distance_to_mesh(m, p) == pytest.approx([10.0, 6.0])
    assert signed_distance_cone(m, np.array([[0.0, 0.0, 0.0]]))[0] < 0


def test_write_stl_ascii(tmp_path: Path) -> None:
    m = confederation_cone()
    path = write_stl(m, tmp_path / "cone.stl", translate=(1.0, 2.0, 10.0))
    text = path.read_text()
    assert text.startswith("solid")
    assert text.count("facet normal") == len(m.faces)
    import trimesh

    back = trimesh.load(path, file_type="stl")
    assert back.bounds[0] == pytest.approx(m.bounds[0] + [1.0, 2.0, 10.0])


# --------------------------------------------------------------------------- data file


def test_datafile_round_trip_python(tmp_path: Path) -> None:
    p = hcp_sheet(5.0, 4.0, layers=2, diameter_m=1.0, origin=(0.0, 0.0, 10.0))
    v = np.tile([0.5, 0.0, -0.1], (len(p), 1))
    box = box_around(p, 0.5, 1.0)
    path = write_granular_data(tmp_path / "s.data", p, 1.0, 900.0, box, velocities=v)
    back = read_granular_data(path)
    assert np.allclose(back["positions"], p)
    assert np.allclose(back["velocities"], v)
    assert np.allclose(back["omegas"], 0.0)
    assert np.all(back["types"] == 1)
    assert np.allclose(back["box"], np.array(box))


def test_datafile_rejects_atoms_on_upper_bound(tmp_path: Path) -> None:
    p = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    with pytest.raises(ValueError):
        write_granular_data(tmp_path / "x.data", p, 1.0, 900.0, ((0.0, 1.0), (-1.0, 1.0), (-1.0, 1.0)))
    with pytest.raises(ValueError):
        write_granular_data(tmp_path / "x.data", p, 1.0, 900.0, box_around(p, 0.5), types=3)


@needs_liggghts
def test_datafile_read_by_liggghts(tmp_path: Path) -> None:
    p = hcp_sheet(6.0, 5.0, layers=2, diameter_m=1.0, origin=(0.0, 0.0, 10.0))
    v = np.tile([0.25, 0.0, 0.0], (len(p), 1))
    write_granular_data(tmp_path / "s.data", p, 1.0, 900.0, box_around(p, 0.5, 1.0), velocities=v)
    (tmp_path / "in.read").write_text(
        "units si\natom_style granular\natom_modify map array\nboundary f f f\nnewton off\n"
        "communicate single vel yes\nread_data s.data\n"
        "write_dump all custom dump.txt id type radius mass x y z vx vy vz\n"
    )
    out = subprocess.run(
        [LIGGGHTS, "-echo", "none", "-log", "none", "-in", "in.read"],  # type: ignore[list-item]
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stdout + out.stderr
    assert f"{len(p)} atoms" in out.stdout
    assert f"{len(p)} velocities" in out.stdout
    rows = np.loadtxt(tmp_path / "dump.txt", skiprows=9)
    rows = rows[np.argsort(rows[:, 0])]
    assert np.allclose(rows[:, 2], 0.5)
    assert np.allclose(rows[:, 3], 900.0 * math.pi / 6.0, rtol=1e-5)
    assert np.allclose(rows[:, 4:7], p, atol=1e-5)
    assert np.allclose(rows[:, 7], 0.25)


@needs_liggghts
def test_cone_mesh_loaded_by_liggghts(tmp_path: Path) -> None:
    """LIGGGHTS' mesh checks (angles, neighbours, duplicates) accept the cone, and it moves."""
    m = confederation_cone()
    write_stl(m, tmp_path / "cone.stl", translate=(0.0, 0.0, 10.0))
    p = np.array([[12.0, 0.0, 10.0]])
    write_granular_data(tmp_path / "s.data", p, 1.0, 900.0, ((-12.0, 15.0), (-12.0, 12.0), (4.0, 23.0)))
    (tmp_path / "in.mesh").write_text(
        "units si\natom_style granular\natom_modify map array\nboundary f f f\nnewton off\n"
        "communicate single vel yes\nread_data s.data\n"
        "fix m1 all property/global youngsModulus peratomtype 1e9 1e9\n"
        "fix m2 all property/global poissonsRatio peratomtype 0.3 0.3\n"
        "fix m3 all property/global coefficientFriction peratomtypepair 2 0.3 0.3 0.3 0.3\n"
        "fix k1 all property/global kn peratomtypepair 2 7e8 7e8 7e8 7e8\n"
        "fix k2 all property/global kt peratomtypepair 2 9e8 9e8 9e8 9e8\n"
        "fix k3 all property/global gamman peratomtypepair 2 1e3 1e3 1e3 1e3\n"
        "fix k4 all property/global gammat peratomtypepair 2 1e3 1e3 1e3 1e3\n"
        "pair_style gran model hertz/stiffness tangential history\npair_coeff * *\n"
        "timestep 1e-5\n"
        "fix cone all mesh/surface file cone.stl type 2\n"
        "fix wall all wall/gran model hertz/stiffness tangential history mesh n_meshes 1 meshes cone\n"
        "fix mv all move/mesh mesh cone linear 0.5 0.0 0.0\n"
        "fix integr all nve/sphere\nrun 100\n"
    )
    out = subprocess.run(
        [LIGGGHTS, "-echo", "none", "-log", "none", "-in", "in.mesh"],  # type: ignore[list-item]
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    text = out.stdout + out.stderr
    assert out.returncode == 0, text
    assert f"{len(m.faces)} triangle(s) successful" in text
    assert "ERROR" not in text
