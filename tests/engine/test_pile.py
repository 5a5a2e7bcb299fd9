"""Pile geometry, slabs and mechanism events on arrays whose answers are known."""

import math

import numpy as np
import pytest

from engine import pile

D = 1.0


def _column(x: float, y: float, levels: int, z0: float = 0.0) -> np.ndarray:
    return np.array([[x, y, z0 + k * D] for k in range(levels)])


def test_profile_volume_and_porosity_of_a_known_stack() -> None:
    # three stacks of spheres 2 m ahead of a cone of radius 2 at the origin, in sector 0 (+x)
    rubble = np.vstack([_column(4.2, 0.1, 3, 1.0), _column(5.2, 0.1, 2, 1.0)])
    level = np.array([[20.0, 0.0, 0.0]])  # an undisturbed particle far away
    pos = np.vstack([rubble, level])
    z_level = np.zeros(len(pos))
    ang, h = pile.height_profile(pos, 0.5, (0.0, 0.0), 2.0, zone_m=5.0, sectors=4)
    assert list(ang) == [45.0, 135.0, 225.0, 315.0]
    assert h[0] == pytest.approx(3.0 + 0.5) and np.isnan(h[1:]).all()
    solid, bulk, por = pile.pile_volume(pos, z_level, D, (0.0, 0.0), 2.0, zone_m=5.0)
    assert solid == pytest.approx(5 * math.pi / 6)
    assert bulk == pytest.approx(3.0 + 2.0)  # two 1 x 1 columns, 3 m and 2 m tall
    assert por == pytest.approx(1 - math.pi / 6)


def test_ride_up_and_clearance() -> None:
    pos = np.array([[1.0, 0.0, 2.0], [3.0, 0.0, 0.0], [-1.0, 4.0, 0.0]])
    dist = np.array([0.5, 3.0, 3.0])  # only the first touches the cone (centre r from the surface)
    g = pile.pile_geometry(pos, np.zeros(3), D, (0.0, 0.0), 2.0, 5.0, surface_distance_m=dist)
    assert g.ride_up_m == pytest.approx(2.5)
    assert g.cleared == 1 and g.cleared_share == pytest.approx(1 / 3)


def test_orientation_of_level_and_tilted_plates() -> None:
    xs, ys = np.meshgrid(np.arange(6.0), np.arange(3.0))
    flat = np.c_[xs.ravel(), ys.ravel(), np.zeros(xs.size)]
    tilt, heading = pile.orientation(flat)
    assert tilt == pytest.approx(0.0, abs=1e-9) and heading == pytest.approx(0.0, abs=1e-9)
    a = math.radians(40)
    tilted = np.c_[flat[:, 0] * math.cos(a), flat[:, 1], flat[:, 0] * math.sin(a)]
    assert pile.orientation(tilted)[0] == pytest.approx(40.0)


def test_slabs_exclude_the_parent_sheet_and_small_bits() -> None:
    pos = np.arange(30.0).reshape(10, 3)
    labels = np.array([0, 0, 0, 0, 0, 1, 1, 1, 2, 3])  # sheet of 5, slab of 3, two loose
    out = pile.slabs(pos, labels, min_size=3)
    assert len(out) == 1 and out[0].size == 3 and list(out[0].members) == [5, 6, 7]


def _slab(members: list[int], tilt: float, z: float) -> pile.Slab:
    return pile.Slab(np.array(members), (0.0, 0.0, z), tilt, 0.0)


def test_events_rotation_sliding_and_collapse() -> None:
    times = [1.0, 2.0, 3.0, 4.0]
    frames = [
        [_slab([1, 2, 3, 4], 2.0, 0.0)],
        [_slab([1, 2, 3, 4], 5.0, 0.8)],  # rose 0.8 m > d/2 while level: sliding
        [_slab([1, 2, 3], 50.0, 1.0)],  # same slab (most shared), turned by 48 deg: rotation
        [_slab([7, 8, 9], 80.0, 0.0)],  # another slab: no event of its own yet
    ]
    tz = np.arange(0.0, 5.0, 0.1)
    zm = np.where(tz < 3.5, 3.0, 1.5)  # z_max falls 1.5 m at 3.5 s: collapse
    ev = pile.mechanism_events(times, frames, tz, zm, D)
    kinds = [(e.kind, e.time_s) for e in ev]
    assert kinds == [("sliding", 2.0), ("rotation", 3.0), ("collapse", pytest.approx(3.5))]
    assert ev[1].value == pytest.approx(48.0)
    # without the drop, no collapse
    assert not [
        e for e in pile.mechanism_events(times, frames, tz, np.full_like(tz, 3.0), D) if e.kind == "collapse"
    ]
