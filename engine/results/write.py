"""Writing a run's ``results.h5`` (:func:`collect`): what the run wrote, in one place, plus its metrics.

The names come from :mod:`engine.results.layout`; :mod:`engine.results.read` reads them back.

Schema (docs/results.md has the full table). Heights are relative to the waterline; x, y as in the
spec's frame. Time in s, lengths in m, forces in N.

- ``/`` attributes: ``engine_version``, ``spec`` (canonical JSON), ``spec_hash``, ``dt_s``,
  ``water_level_z_m`` (deck frame), ``z_max_0_m``, ``particles``, ``bonds``; ``end_note`` only for a
  run that ended where the cone reached the far end of the sheet (before the spec's duration).
- The last frame and the last metrics row are at the run's last step, whether or not the intervals
  divide the run.
- ``/particles``: ``id`` (N,), ``radius_m`` (N,), ``initial_position_m`` (N, 3).
- ``/frames``: ``step`` (F,), ``time_s`` (F,), ``position_m`` (F, N, 3), ``velocity_m_s`` (F, N, 3),
  ``angular_velocity_rad_s`` (F, N, 3), ``bond_count`` (F, N), ``fragment`` (F, N), and
  ``bond_ratio`` (F, B) when bond frames were written.
- ``/bonds``: ``pairs`` (B, 2) particle indices, ``tags`` (B, 2) atom ids, ``broken_step`` (B,)
  (-1 while intact), ``broken_time_s`` (B,), ``criterion`` (B,) (0 intact, 1 sigma, 2 tau, 3 both),
  ``break_position_m`` (B, 3).
- ``/cone``: ``time_s`` (K,), ``position_m`` (K, 3) (axis at the waterline), ``force_n`` (K, 3) (the
  ice's force on the cone).
- ``/metrics`` (each dataset carries its ``units`` attribute): ``time`` (K,), ``z_max``, ``z_min``,
  ``sum_abs_dz``, ``broken_bonds``, ``force_x``, ``force_y``, ``force_z`` — at the metrics interval;
  and ``/metrics/frames``: ``time`` (F,), ``fragments``, ``largest_fragment``, ``pile_height``,
  ``rubble_volume``.

Arrays are chunked by frame and gzip-compressed.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import h5py
import numpy as np
from numpy.typing import NDArray

from engine import __version__, metrics
from engine import loads as ld
from engine import pile as pl
from engine.outputs import read_dump, read_table
from engine.results import layout as L
from engine.scene.build import Scene, cone_waterline_circumradius
from engine.scene.cone import signed_distance_cone
from engine.spec import canonical_json, spec_hash

PILE_ZONE_M = 10.0
"""Horizontal distance from the cone's waterline circle within which the pile height is measured."""

CRITERIA = L.CRITERIA


def frame_files(folder: Path, prefix: str = "particles") -> list[tuple[int, Path]]:
    """A run's frame files ``folder/frames/PREFIX.STEP.txt`` as ``(step, path)``, by step."""
    files = [(int(f.stem.split(".")[-1]), f) for f in (folder / "frames").glob(f"{prefix}.*.txt")]
    return sorted(files)


def metrics_table(folder: Path) -> NDArray[np.float64]:
    """The metrics of every run segment, later segments replacing the rows they repeat, and the row at
    the last step (``metrics_final.K.txt``, where the metrics interval does not divide the run).

    ``(K, 8)``: step, z_max, z_min, sum_abs_dz (deck frame, m), the mesh's force fx, fy, fz (N, the
    cone's on the ice) and the cone's axis x (m); also read while a run is going (bench_reproduction)."""
    rows: dict[int, NDArray[np.float64]] = {}
    segments = sorted(folder.glob("metrics.*.txt"), key=lambda p: int(p.stem.split(".")[-1]))
    finals = sorted(folder.glob("metrics_final.*.txt"), key=lambda p: int(p.stem.split(".")[-1]))
    for f in segments + finals:
        for line in f.read_text().splitlines():
            if line[:1].isdigit():  # skips the title line
                r = np.array(line.split(), dtype=np.float64)
                rows[int(r[0])] = r
    if not rows:
        return np.zeros((0, 8))
    return np.array([rows[k] for k in sorted(rows)])


def _bond_table(folder: Path, tag_index: dict[int, int]) -> dict[str, Any]:
    path = folder / "bonds_initial.txt"
    if not path.is_file():
        z = np.zeros((0, 2), dtype=np.int64)
        return {"tags": z, "pairs": z}
    t = read_table(path)
    tags = np.column_stack([np.asarray(t["tag_a"]), np.asarray(t["tag_b"])]).astype(np.int64)
    pairs = np.vectorize(tag_index.__getitem__)(tags) if len(tags) else tags
    nb = len(tags)
    broken_step = np.full(nb, -1, dtype=np.int64)
    broken_time = np.full(nb, np.nan)
    criterion = np.zeros(nb, dtype=np.int8)
    where = np.full((nb, 3), np.nan)
    index = {(int(a), int(b)): k for k, (a, b) in enumerate(tags)}
    brk = folder / "breaks.txt"
    if brk.is_file():
        e = read_table(brk)
        if e:
            for k in range(len(np.asarray(e["step"]))):
                key = (int(np.asarray(e["tag_a"])[k]), int(np.asarray(e["tag_b"])[k]))
                idx = index.get(key)
                if idx is None:
                    continue
                broken_step[idx] = int(np.asarray(e["step"])[k])
                broken_time[idx] = float(np.asarray(e["time"])[k])
                criterion[idx] = CRITERIA.get(str(list(e["criterion"])[k]), 0)
                where[idx] = [float(np.asarray(e[c])[k]) for c in ("x", "y", "z")]
    return {
        "tags": tags,
        "pairs": pairs,
        "broken_step": broken_step,
        "broken_time_s": broken_time,
        "criterion": criterion,
        "break_position_m": where,
        "index": index,
    }


def bond_frame_ratio(
    table: dict[str, Any], tags: NDArray[np.int64], index: dict[tuple[int, int], int]
) -> NDArray[np.float64]:
    """One bond frame's stress ratios in the order of ``tags`` ``(B, 2)``, the bonds as formed.

    ``table``: the frame's columns (``tag_a``, ``tag_b``, ``ratio``); ``index``: (tag_a, tag_b) ->
    row of ``tags``. A bond missing from the frame is NaN; rows of bonds not in ``tags`` are ignored.
    """
    frame_tags = np.column_stack([np.asarray(table["tag_a"]), np.asarray(table["tag_b"])])
    values = np.asarray(table["ratio"], dtype=np.float64)
    if np.array_equal(frame_tags, tags):
        return values.copy()  # the usual case: every bond as formed, in the same (tag) order
    out = np.full(len(tags), np.nan)
    idx = np.array([index.get((int(a), int(b)), -1) for a, b in frame_tags.astype(np.int64)], dtype=np.int64)
    sel = idx >= 0
    out[idx[sel]] = values[sel]
    return out


def collect(folder: Path, scene: Scene) -> Path:
    """Gather a finished run in ``folder`` into ``folder/results.h5``; returns its path."""
    spec, der = scene.spec, scene.derived
    zw = scene.water_level_z_m
    frames = []
    for _step, f in frame_files(folder, "particles"):
        frames.extend(read_dump(f))
    if not frames:
        raise FileNotFoundError(f"{folder}: the run wrote no particle frames")
    ids = frames[0]["id"].astype(np.int64)
    n = ids.size
    tag_index = {int(t): k for k, t in enumerate(ids)}
    steps = np.array([fr.step for fr in frames], dtype=np.int64)
    times = steps * der.dt_s

    def stack(cols: tuple[str, str, str], shift_z: float = 0.0) -> NDArray[np.float64]:
        out = np.empty((len(frames), n, 3))
        for k, fr in enumerate(frames):
            if fr["id"].size != n:
                raise ValueError(
                    f"frame at step {fr.step} has {fr['id'].size} particles, not {n} (lost atoms?)"
                )
            out[k] = np.column_stack([fr[c] for c in cols])
        out[:, :, 2] -= shift_z
        return out

    pos = stack(("x", "y", "z"), zw)
    vel = stack(("vx", "vy", "vz"))
    omg = stack(("omegax", "omegay", "omegaz"))
    has_bonds = spec.bonds.enabled and "f_rubbleBondCount" in frames[0].columns
    counts = (
        np.array([fr["f_rubbleBondCount"] for fr in frames]).astype(np.int8)
        if has_bonds
        else np.zeros((len(frames), n), np.int8)
    )
    bonds = _bond_table(folder, tag_index)
    pairs = bonds["pairs"]
    nb = len(pairs)

    # Fragments per frame: bonds never re-form, so a bond is intact at a step if it had not broken by then.
    frag = np.zeros((len(frames), n), dtype=np.int32)
    n_frag = np.zeros(len(frames), dtype=np.int64)
    largest = np.zeros(len(frames), dtype=np.int64)
    for k, st in enumerate(steps):
        intact = (bonds["broken_step"] < 0) | (bonds["broken_step"] > st) if nb else np.zeros(0, bool)
        n_frag[k], frag[k] = metrics.fragments(n, pairs, intact)
        largest[k] = metrics.fragment_sizes(frag[k])[0]

    z_level = pos[0, :, 2]
    cone_r = cone_waterline_circumradius(spec)
    m = metrics_table(folder)
    m_steps = m[:, 0].astype(np.int64)
    cone_x = m[:, 7]
    # the cone at each frame: its axis moves at the cone speed from where it started
    frame_cone_x = scene.cone_axis_x_m + spec.motion.cone_speed_m_s * times
    pile = np.array(
        [
            metrics.pile_height(pos[k], der.radius_m, (frame_cone_x[k], 0.0), cone_r, PILE_ZONE_M)
            for k in range(len(frames))
        ]
    )
    volume = np.array(
        [metrics.rubble_volume(pos[k, :, 2], z_level, der.diameter_m) for k in range(len(frames))]
    )

    geometry, frame_slabs = _pile_and_slabs(scene, pos, frag, frame_cone_x, cone_r)

    ratio = None
    if has_bonds and spec.outputs.bond_frames and nb:
        ratio = np.full((len(frames), nb), np.nan, dtype=np.float32)
        by_step = dict(frame_files(folder, "bonds"))
        by_step.setdefault(0, folder / "bonds_initial.txt")  # the bonds as formed, at step 0
        for k, st in enumerate(steps):
            bond_file = by_step.get(int(st))
            if bond_file is None:
                continue
            t = read_table(bond_file)
            if not t:
                continue
            ratio[k] = bond_frame_ratio(t, bonds["tags"], bonds["index"])
        broken = bonds["broken_step"]
        for k, st in enumerate(steps):
            ratio[k, (broken >= 0) & (broken <= st)] = np.nan  # a broken bond carries no stress

    out = folder / L.FILE_NAME
    tmp = folder / (L.FILE_NAME + ".tmp")
    comp: dict[str, Any] = {"compression": "gzip", "compression_opts": 4}
    force = -m[:, 4:7]  # the mesh reports the force the ice exerts on it: the cone's on the ice, negated
    t_metrics = m_steps * der.dt_s
    with h5py.File(tmp, "w") as h:
        R = L.Root
        h.attrs[R.ENGINE_VERSION] = __version__
        h.attrs[R.SPEC] = canonical_json(spec)
        h.attrs[R.SPEC_HASH] = spec_hash(spec)
        h.attrs[R.DT_S] = der.dt_s
        h.attrs[R.WATER_LEVEL_Z_M] = zw
        h.attrs[R.Z_MAX_0_M] = scene.initial_z_max_m
        h.attrs[R.PARTICLES] = n
        h.attrs[R.BONDS] = nb
        note = scene.end.note()
        if note:
            h.attrs[R.END_NOTE] = note  # the run ended before the spec's duration, and why
        P = L.Particles
        g = h.create_group(P.GROUP)
        g[P.ID] = ids
        g[P.RADIUS] = np.full(n, der.radius_m)
        g[P.INITIAL_POSITION] = pos[0]
        F = L.Frames
        g = h.create_group(F.GROUP)
        g[F.STEP] = steps
        g[F.TIME] = times
        chunk3 = (1, n, 3)
        g.create_dataset(F.POSITION, data=pos, chunks=chunk3, **comp)
        g.create_dataset(F.VELOCITY, data=vel.astype(np.float32), chunks=chunk3, **comp)
        g.create_dataset(F.ANGULAR_VELOCITY, data=omg.astype(np.float32), chunks=chunk3, **comp)
        g.create_dataset(F.BOND_COUNT, data=counts, chunks=(1, n), **comp)
        g.create_dataset(F.FRAGMENT, data=frag, chunks=(1, n), **comp)
        if ratio is not None:
            g.create_dataset(F.BOND_RATIO, data=ratio, chunks=(1, nb), **comp)
        B = L.Bonds
        g = h.create_group(B.GROUP)
        g[B.PAIRS] = pairs.astype(np.int32)
        g[B.TAGS] = bonds["tags"].astype(np.int32)
        for key in B.BROKEN:
            if key in bonds:
                g[key] = bonds[key]
        C = L.Cone
        g = h.create_group(C.GROUP)
        g[C.TIME] = t_metrics
        g[C.POSITION] = np.column_stack([cone_x, np.zeros_like(cone_x), np.zeros_like(cone_x)])
        g[C.FORCE] = force
        M = L.Metrics
        g = h.create_group(M.GROUP)
        broken = (
            metrics.broken_count(bonds["broken_step"][bonds["broken_step"] >= 0], m_steps)
            if nb
            else np.zeros(len(m_steps), np.int64)
        )
        series = {
            "time": t_metrics,
            "z_max": m[:, 1] - zw,
            "z_min": m[:, 2] - zw,
            "sum_abs_dz": m[:, 3],
            "broken_bonds": broken,
            "force_x": force[:, 0],
            "force_y": force[:, 1],
            "force_z": force[:, 2],
        }
        _write_series(g, series, M.UNITS)
        per_frame = {
            "time": times,
            "fragments": n_frag,
            "largest_fragment": largest,
            "pile_height": pile,
            "rubble_volume": volume,
        }
        _write_series(g.create_group(M.FRAMES), per_frame, M.FRAME_UNITS)
        _write_pile(h, geometry, frame_slabs, times, frag)
        events = pl.mechanism_events(times, frame_slabs, t_metrics, m[:, 1] - zw, der.diameter_m)
        E = L.Events
        g = h.create_group(E.GROUP)
        g[E.TIME] = np.array([e.time_s for e in events], dtype=np.float64)
        g[E.KIND] = np.array([e.kind for e in events], dtype=h5py.string_dtype())
        g[E.VALUE] = np.array([e.value for e in events], dtype=np.float64)
        g[E.DETAIL] = np.array([e.detail for e in events], dtype=h5py.string_dtype())
        _write_loads(
            h,
            scene,
            t_metrics,
            force,
            pile,
            times,
            np.array([x.ride_up_m for x in geometry]),
            np.array([x.solid_volume_m3 for x in geometry]),
        )
    tmp.replace(out)
    return out


SECTORS = 24
"""Angular sectors of the pile's height profile around the cone."""

SIZE_BINS = np.array([1, 2, 4, 8, 16, 32, 64, 128, 256, 512, 1024, 2**62], dtype=np.int64)
"""Fragment size classes (particles): [1, 2), [2, 4), ... for the size distribution per frame."""


def _write_series(g: h5py.Group, series: dict[str, Any], units: dict[str, str]) -> None:
    """One dataset per series, each with its ``units`` attribute (every name in ``units``, in order)."""
    if set(series) != set(units):
        raise ValueError(f"series {sorted(series)} are not the layout's {sorted(units)}")
    for name, unit in units.items():
        g[name] = series[name]
        g[name].attrs[L.UNITS] = unit


def _pile_and_slabs(
    scene: Scene,
    pos: NDArray[np.float64],
    frag: NDArray[np.int32],
    frame_cone_x: NDArray[np.floating[Any]],
    cone_r: float,
) -> tuple[list[pl.PileGeometry], list[list[pl.Slab]]]:
    der = scene.derived
    z_level = pos[0, :, 2]
    mesh0 = scene.cone.copy()
    mesh0.apply_translation([0.0, 0.0, -scene.water_level_z_m])  # waterline frame, as pos
    geometry, frame_slabs = [], []
    reach = (0.5 + pl.RIDE_UP_CONTACT_D) * der.diameter_m * (1.0 + 1e-9)
    for k in range(len(pos)):
        mesh = mesh0.copy()
        mesh.apply_translation([frame_cone_x[k] - scene.cone_axis_x_m, 0.0, 0.0])
        near = np.hypot(pos[k, :, 0] - frame_cone_x[k], pos[k, :, 1]) < cone_r + 2 * PILE_ZONE_M
        dist = np.full(len(pos[k]), np.inf)
        if near.any():
            # exact only where it decides the ride-up (centre within r + the contact gap)
            dist[near] = signed_distance_cone(mesh, pos[k, near], exact_within_m=reach)
        geometry.append(
            pl.pile_geometry(
                pos[k],
                z_level,
                der.diameter_m,
                (frame_cone_x[k], 0.0),
                cone_r,
                PILE_ZONE_M,
                dist,
                sectors=SECTORS,
            )
        )
        frame_slabs.append(pl.slabs(pos[k], frag[k]))
    return geometry, frame_slabs


def _write_pile(
    h: h5py.File,
    geometry: list[pl.PileGeometry],
    frame_slabs: list[list[pl.Slab]],
    times: NDArray[np.floating[Any]],
    frag: NDArray[np.int32],
) -> None:
    P = L.Pile
    g = h.create_group(P.GROUP)
    g[P.TIME] = times
    g[P.SECTOR] = np.array(geometry[0].sector_deg)
    pile = {
        "height_profile": np.array([x.height_m for x in geometry]),
        "solid_volume": np.array([x.solid_volume_m3 for x in geometry]),
        "bulk_volume": np.array([x.bulk_volume_m3 for x in geometry]),
        "porosity": np.array([x.porosity for x in geometry]),
        "ride_up": np.array([x.ride_up_m for x in geometry]),
        "cleared": np.array([x.cleared for x in geometry], dtype=np.int64),
        "cleared_share": np.array([x.cleared_share for x in geometry]),
    }
    _write_series(g, pile, P.UNITS)
    S = L.Slabs
    g = h.create_group(S.GROUP)
    g[S.TIME] = times
    nan3 = (np.nan, np.nan, np.nan)
    g[S.COUNT] = np.array([len(s) for s in frame_slabs], dtype=np.int64)
    g[S.LARGEST_SIZE] = np.array([s[0].size if s else 0 for s in frame_slabs], dtype=np.int64)
    g[S.LARGEST_CENTROID] = np.array([s[0].centroid_m if s else nan3 for s in frame_slabs])
    g[S.LARGEST_TILT] = np.array([s[0].tilt_deg if s else np.nan for s in frame_slabs])
    g[S.LARGEST_HEADING] = np.array([s[0].heading_deg if s else np.nan for s in frame_slabs])
    g[S.SIZE_BINS] = SIZE_BINS[:-1]
    # every fragment (the parent sheet and loose particles too), counted per size class
    g[S.SIZE_DISTRIBUTION] = np.array(
        [np.histogram(metrics.fragment_sizes(f), bins=SIZE_BINS)[0] for f in frag], dtype=np.int64
    )


def _write_loads(
    h: h5py.File,
    scene: Scene,
    t: NDArray[np.floating[Any]],
    force: NDArray[np.floating[Any]],
    pile_height: NDArray[np.floating[Any]],
    frame_t: NDArray[np.floating[Any]],
    ride_up: NDArray[np.floating[Any]],
    rubble_volume: NDArray[np.floating[Any]],
) -> None:
    """/loads: statistics from first contact on of the simulated loads (``force`` ``(K, 3)``, the ice's
    on the cone, N, at the times ``t`` ``(K,)``), of the ride-up height (m) and of the pile's rubble
    volume (solid, m^3) at the frame times ``frame_t`` ``(F,)``; and the analytic loads."""
    spec = scene.spec
    g = h.create_group(L.Loads.GROUP)
    t0 = ld.first_contact_s(t, force)
    g.attrs[L.Loads.FIRST_CONTACT] = t0
    G = L.Loads
    series = (
        (G.HORIZONTAL, t, force[:, 0], "n"),
        (G.VERTICAL, t, force[:, 2], "n"),
        (G.RIDE_UP, frame_t, ride_up, "m"),
        (G.RUBBLE_VOLUME, frame_t, rubble_volume, "m3"),
    )
    for name, ts, values, unit in series:
        sub = g.create_group(name)
        if np.isfinite(t0):
            for key, val in ld.series_statistics(ts, values, t_from_s=t0).as_dict(unit).items():
                sub.attrs[key] = val
    a = spec.analysis
    if a.flexural_strength_pa is None:
        return
    c = spec.cone
    hr = a.rubble_height_m if a.rubble_height_m is not None else float(np.nanmean(pile_height))
    case = ld.IceCase(
        waterline_diameter_m=c.waterline_diameter_m,
        top_diameter_m=2.0 * scene.cone_top_radius_m,
        slope_deg=c.slope_deg,
        thickness_m=spec.sheet.thickness_m,
        flexural_strength_pa=a.flexural_strength_pa,
        youngs_modulus_pa=spec.particles.youngs_modulus_pa,
        poisson_ratio=spec.particles.poisson_ratio,
        ice_density_kg_m3=spec.particles.density_kg_m3,
        water_density_kg_m3=spec.water.density_kg_m3,
        friction_ice_structure=c.friction,
        friction_ice_ice=spec.particles.friction,
        rubble_height_m=max(hr, 0.0) if np.isfinite(hr) else 0.0,
        rubble_porosity=a.rubble_porosity,
    )
    for method in (ld.iso19906_croasdale(case), ld.ralston(case)):
        name = "iso19906" if method.method.startswith("ISO") else "ralston"
        sub = g.create_group(L.path(L.Loads.ANALYTIC, name))
        sub.attrs["method"] = method.method
        sub.attrs["horizontal_n"] = method.horizontal_n
        sub.attrs["rubble_height_m"] = case.rubble_height_m
        for k, v in method.terms_n.items():
            sub.attrs[k] = v


__all__ = [
    "CRITERIA",
    "PILE_ZONE_M",
    "SECTORS",
    "SIZE_BINS",
    "bond_frame_ratio",
    "collect",
    "frame_files",
    "metrics_table",
]
