"""Rubble pile geometry, slabs and formation mechanisms, from particle frames (plain arrays, SI).

Frames are particle centres ``(N, 3)`` with z relative to the waterline, m; the cone is given by its
axis position ``(x, y)`` and waterline radius. The cone moves +x into the sheet, so ice that has gone
round it lies at x below the axis.

Geometry (:func:`pile_geometry`):

* height profile: the highest particle top in each of ``sectors`` angular sectors around the cone's
  axis, within ``zone_m`` of its waterline circle (angle 0 = +x, the sheet ahead of the cone);
* pile volume and porosity: particles displaced by more than d/2 from their level-sheet height and
  within the zone are rubble; their solid volume, and the bulk volume of their envelope on a grid of
  d x d columns (from the lowest bottom to the highest top in each column); porosity =
  1 - solid/bulk;
* ride-up: the highest particle top within ``contact_m`` of the cone's surface (the caller gives the
  distance to the surface, see :func:`engine.scene.cone.signed_distance_cone`);
* clearance: particles that have passed the cone's widest point (x below the axis), and their share.

Slabs (:func:`slabs`): fragments of intact bonds other than the parent sheet (the largest fragment),
with at least ``min_size`` particles; for the largest slab, its centroid and orientation from the
principal axes of its particles: ``tilt_deg`` of its plane from the horizontal (the smallest-variance
axis against z) and ``heading_deg`` of its longest axis in the horizontal plane.

Mechanisms (:func:`mechanism_events`), after the reference's observations (slabs flex, break, rotate,
slide and collapse), each an event with time, kind and a value:

* ``rotation``: the largest slab tilts by more than ``rotation_deg`` (default 30 deg) from one frame
  to a later one while it is the same slab (most of its particles shared);
* ``sliding``: the largest slab's centroid rises by more than d/2 between frames with a tilt below
  ``rotation_deg`` (ice riding up the cone's face without turning over);
* ``collapse``: z_max drops by more than d within ``collapse_window_s`` (default 1 s) (a pile or
  ride-up sheet falls back).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray


@dataclass(frozen=True)
class PileGeometry:
    """One frame's pile: profile (sector angles, deg; heights, m, NaN where no ice), volumes m^3,
    porosity, ride-up height m, clearance count and share."""

    sector_deg: list[float]
    height_m: list[float]
    solid_volume_m3: float
    bulk_volume_m3: float
    porosity: float
    ride_up_m: float
    cleared: int
    cleared_share: float

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


RIDE_UP_CONTACT_D = 0.1
"""Default gap (in particle diameters) between a particle's surface and the cone's within which it
counts as on the cone for the ride-up."""


def height_profile(
    positions: ArrayLike,
    radius_m: float,
    cone_xy: tuple[float, float],
    cone_radius_m: float,
    zone_m: float,
    sectors: int = 24,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Highest particle top, m, per angular sector around the cone within ``zone_m`` of its waterline
    circle: (sector centre angles in deg, heights; NaN for an empty sector)."""
    p = np.asarray(positions, dtype=np.float64)
    dx, dy = p[:, 0] - cone_xy[0], p[:, 1] - cone_xy[1]
    rho = np.hypot(dx, dy)
    near = rho <= cone_radius_m + zone_m
    ang = np.degrees(np.arctan2(dy, dx)) % 360.0
    k = np.minimum((ang / (360.0 / sectors)).astype(np.int64), sectors - 1)
    heights = np.full(sectors, np.nan)
    for s in range(sectors):
        sel = near & (k == s)
        if sel.any():
            heights[s] = p[sel, 2].max() + radius_m
    centres = (np.arange(sectors) + 0.5) * 360.0 / sectors
    return centres, heights


def pile_volume(
    positions: ArrayLike,
    z_level: ArrayLike,
    diameter_m: float,
    cone_xy: tuple[float, float],
    cone_radius_m: float,
    zone_m: float,
) -> tuple[float, float, float]:
    """Solid and bulk volume, m^3, and porosity of the rubble within ``zone_m`` of the cone.

    Rubble: particles more than d/2 from their level-sheet height ``z_level`` (``(N,)``, m). Bulk: d x d
    columns, each from its lowest particle bottom to its highest top. Porosity NaN without rubble.
    """
    p = np.asarray(positions, dtype=np.float64)
    dz = np.abs(p[:, 2] - np.asarray(z_level, dtype=np.float64))
    rho = np.hypot(p[:, 0] - cone_xy[0], p[:, 1] - cone_xy[1])
    rub = (dz > 0.5 * diameter_m) & (rho <= cone_radius_m + zone_m)
    n = int(rub.sum())
    solid = n * math.pi * diameter_m**3 / 6.0
    if n == 0:
        return 0.0, 0.0, float("nan")
    q = p[rub]
    r = 0.5 * diameter_m
    cells = np.floor(q[:, :2] / diameter_m).astype(np.int64)
    keys, inv = np.unique(cells, axis=0, return_inverse=True)
    inv = inv.ravel()
    top = np.full(len(keys), -np.inf)
    bot = np.full(len(keys), np.inf)
    np.maximum.at(top, inv, q[:, 2] + r)
    np.minimum.at(bot, inv, q[:, 2] - r)
    bulk = float(((top - bot) * diameter_m**2).sum())
    return solid, bulk, float(1.0 - solid / bulk) if bulk > 0 else float("nan")


def pile_geometry(
    positions: ArrayLike,
    z_level: ArrayLike,
    diameter_m: float,
    cone_xy: tuple[float, float],
    cone_radius_m: float,
    zone_m: float,
    surface_distance_m: ArrayLike | None = None,
    contact_m: float | None = None,
    sectors: int = 24,
) -> PileGeometry:
    """All of one frame's pile geometry (see the module's docstring). ``surface_distance_m`` ``(N,)``:
    each centre's distance to the cone's surface, m (positive outside); without it ride-up is NaN."""
    p = np.asarray(positions, dtype=np.float64)
    r = 0.5 * diameter_m
    ang, h = height_profile(p, r, cone_xy, cone_radius_m, zone_m, sectors)
    solid, bulk, por = pile_volume(p, z_level, diameter_m, cone_xy, cone_radius_m, zone_m)
    ride = float("nan")
    if surface_distance_m is not None:
        gap = np.asarray(surface_distance_m, dtype=np.float64) - r
        touching = gap <= (contact_m if contact_m is not None else RIDE_UP_CONTACT_D * diameter_m)
        if touching.any():
            ride = float(p[touching, 2].max() + r)
    cleared = int((p[:, 0] < cone_xy[0]).sum())
    return PileGeometry(
        [float(a) for a in ang],
        [float(v) for v in h],
        solid,
        bulk,
        por,
        ride,
        cleared,
        cleared / max(len(p), 1),
    )


@dataclass(frozen=True)
class Slab:
    """A broken-off piece: its particle indices, centroid (m) and orientation (deg)."""

    members: NDArray[np.int64]
    centroid_m: tuple[float, float, float]
    tilt_deg: float
    heading_deg: float

    @property
    def size(self) -> int:
        return int(len(self.members))


def orientation(points: ArrayLike) -> tuple[float, float]:
    """Tilt of a point cloud's plane from the horizontal and heading of its longest axis, deg.

    Principal axes of the centred points: the plane's normal is the smallest-variance axis; tilt =
    angle between it and z (0 for a level slab, 90 for one on edge). Fewer than 3 points: (NaN, NaN).
    """
    q = np.asarray(points, dtype=np.float64)
    if len(q) < 3:
        return float("nan"), float("nan")
    c = q - q.mean(axis=0)
    _, vecs = np.linalg.eigh(c.T @ c)
    normal, longest = vecs[:, 0], vecs[:, 2]
    tilt = math.degrees(math.acos(min(1.0, abs(float(normal[2])))))
    heading = math.degrees(math.atan2(float(longest[1]), float(longest[0]))) % 180.0
    return tilt, heading


def slabs(positions: ArrayLike, labels: ArrayLike, min_size: int = 3) -> list[Slab]:
    """Slabs of one frame, largest first: fragments other than the largest (the parent sheet) with at
    least ``min_size`` particles. ``labels`` ``(N,)``: fragment of each particle
    (:func:`engine.metrics.fragments`)."""
    p = np.asarray(positions, dtype=np.float64)
    lab = np.asarray(labels, dtype=np.int64)
    counts = np.bincount(lab)
    order = np.argsort(counts)[::-1]
    out = []
    for k in order[1:]:
        if counts[k] < min_size:
            break
        members = np.nonzero(lab == k)[0]
        tilt, heading = orientation(p[members])
        c = p[members].mean(axis=0)
        out.append(Slab(members, (float(c[0]), float(c[1]), float(c[2])), tilt, heading))
    return out


@dataclass(frozen=True)
class Event:
    """A formation mechanism seen in a run: time s, kind, value (deg or m) and what it refers to."""

    time_s: float
    kind: str
    value: float
    detail: str = ""

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class _Track:
    members: set[int]
    tilt0: float
    z0: float
    rotated: bool = False
    slid: bool = False
    extra: dict[str, float] = field(default_factory=dict)


def mechanism_events(
    times_s: ArrayLike,
    frame_slabs: list[list[Slab]],
    z_max_t_s: ArrayLike,
    z_max_m: ArrayLike,
    diameter_m: float,
    rotation_deg: float = 30.0,
    collapse_window_s: float = 1.0,
) -> list[Event]:
    """Rotation, sliding and collapse events (module docstring), sorted by time.

    ``frame_slabs``: :func:`slabs` of each frame at ``times_s``; ``z_max_t_s``, ``z_max_m``: the fine
    z_max series. A slab is followed from frame to frame by its particles: the largest slab of a frame
    is the same slab as before when most of its particles were in it.
    """
    events: list[Event] = []
    track: _Track | None = None
    for t, sl in zip(np.asarray(times_s, dtype=np.float64), frame_slabs, strict=True):
        if not sl:
            continue
        s = sl[0]
        members = set(int(i) for i in s.members)
        same = track is not None and len(members & track.members) > 0.5 * min(
            len(members), len(track.members)
        )
        if not same or track is None:
            track = _Track(members, s.tilt_deg, s.centroid_m[2])
            continue
        track.members = members
        if not track.rotated and abs(s.tilt_deg - track.tilt0) > rotation_deg:
            track.rotated = True
            events.append(
                Event(float(t), "rotation", s.tilt_deg - track.tilt0, f"slab of {s.size} particles")
            )
        rise = s.centroid_m[2] - track.z0
        if not track.slid and rise > 0.5 * diameter_m and s.tilt_deg < rotation_deg:
            track.slid = True
            events.append(Event(float(t), "sliding", rise, f"slab of {s.size} particles"))
    tz = np.asarray(z_max_t_s, dtype=np.float64)
    zm = np.asarray(z_max_m, dtype=np.float64)
    j = 0
    last = -math.inf
    for i in range(len(tz)):
        while tz[i] - tz[j] > collapse_window_s:
            j += 1
        window = zm[j : i + 1]
        k = int(np.argmax(window))
        drop = float(window[k] - zm[i])
        if drop > diameter_m and tz[i] - last > collapse_window_s:
            events.append(Event(float(tz[i]), "collapse", drop, f"z_max fell from {window[k]:.2f} m"))
            last = float(tz[i])
    return sorted(events, key=lambda e: e.time_s)
