"""One HDF5 file per run (``results.h5``): what the run wrote, in one place, plus its metrics.

Schema (docs/results.md has the full table). Heights are relative to the waterline; x, y as in the
spec's frame. Time in s, lengths in m, forces in N.

- ``/`` attributes: ``engine_version``, ``spec`` (canonical JSON), ``spec_hash``, ``dt_s``,
  ``water_level_z_m`` (deck frame), ``z_max_0_m``, ``particles``, ``bonds``.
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

import json
from pathlib import Path
from typing import Any

import h5py
import numpy as np
from numpy.typing import NDArray

from engine import __version__, metrics
from engine.outputs import read_dump, read_table
from engine.scene.build import Scene, cone_waterline_circumradius
from engine.spec import canonical_json, spec_hash

PILE_ZONE_M = 10.0
"""Horizontal distance from the cone's waterline circle within which the pile height is measured."""

CRITERIA = {"sigma": 1, "tau": 2, "both": 3}


def _frame_files(folder: Path, prefix: str) -> list[tuple[int, Path]]:
    files = [(int(f.stem.split(".")[-1]), f) for f in (folder / "frames").glob(f"{prefix}.*.txt")]
    return sorted(files)


def _metrics_table(folder: Path) -> NDArray[np.float64]:
    """The metrics of every run segment, later segments replacing the rows they repeat."""
    rows: dict[int, NDArray[np.float64]] = {}
    for f in sorted(folder.glob("metrics.*.txt"), key=lambda p: int(p.stem.split(".")[-1])):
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


def collect(folder: Path, scene: Scene) -> Path:
    """Gather a finished run in ``folder`` into ``folder/results.h5``; returns its path."""
    spec, der = scene.spec, scene.derived
    zw = scene.water_level_z_m
    frames = []
    for _step, f in _frame_files(folder, "particles"):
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
    m = _metrics_table(folder)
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

    ratio = None
    if has_bonds and spec.outputs.bond_frames and nb:
        ratio = np.full((len(frames), nb), np.nan, dtype=np.float32)
        by_step = dict(_frame_files(folder, "bonds"))
        by_step.setdefault(0, folder / "bonds_initial.txt")  # the bonds as formed, at step 0
        for k, st in enumerate(steps):
            bond_file = by_step.get(int(st))
            if bond_file is None:
                continue
            t = read_table(bond_file)
            if not t:
                continue
            idx = [
                bonds["index"].get((int(a), int(b)), -1)
                for a, b in zip(np.asarray(t["tag_a"]), np.asarray(t["tag_b"]), strict=True)
            ]
            sel = np.array(idx) >= 0
            ratio[k, np.array(idx)[sel]] = np.asarray(t["ratio"])[sel]
        broken = bonds["broken_step"]
        for k, st in enumerate(steps):
            ratio[k, (broken >= 0) & (broken <= st)] = np.nan  # a broken bond carries no stress

    out = folder / "results.h5"
    tmp = folder / "results.h5.tmp"
    comp: dict[str, Any] = {"compression": "gzip", "compression_opts": 4}
    with h5py.File(tmp, "w") as h:
        h.attrs["engine_version"] = __version__
        h.attrs["spec"] = canonical_json(spec)
        h.attrs["spec_hash"] = spec_hash(spec)
        h.attrs["dt_s"] = der.dt_s
        h.attrs["water_level_z_m"] = zw
        h.attrs["z_max_0_m"] = scene.initial_z_max_m
        h.attrs["particles"] = n
        h.attrs["bonds"] = nb
        g = h.create_group("particles")
        g["id"] = ids
        g["radius_m"] = np.full(n, der.radius_m)
        g["initial_position_m"] = pos[0]
        g = h.create_group("frames")
        g["step"] = steps
        g["time_s"] = times
        chunk3 = (1, n, 3)
        g.create_dataset("position_m", data=pos, chunks=chunk3, **comp)
        g.create_dataset("velocity_m_s", data=vel.astype(np.float32), chunks=chunk3, **comp)
        g.create_dataset("angular_velocity_rad_s", data=omg.astype(np.float32), chunks=chunk3, **comp)
        g.create_dataset("bond_count", data=counts, chunks=(1, n), **comp)
        g.create_dataset("fragment", data=frag, chunks=(1, n), **comp)
        if ratio is not None:
            g.create_dataset("bond_ratio", data=ratio, chunks=(1, nb), **comp)
        g = h.create_group("bonds")
        g["pairs"] = pairs.astype(np.int32)
        g["tags"] = bonds["tags"].astype(np.int32)
        for key in ("broken_step", "broken_time_s", "criterion", "break_position_m"):
            if key in bonds:
                g[key] = bonds[key]
        g = h.create_group("cone")
        g["time_s"] = m_steps * der.dt_s
        g["position_m"] = np.column_stack([cone_x, np.zeros_like(cone_x), np.zeros_like(cone_x)])
        g["force_n"] = -m[:, 4:7]  # the mesh reports the force the ice exerts on it
        g = h.create_group("metrics")
        broken = (
            metrics.broken_count(bonds["broken_step"][bonds["broken_step"] >= 0], m_steps)
            if nb
            else np.zeros(len(m_steps), np.int64)
        )
        series = {
            "time": (m_steps * der.dt_s, "s"),
            "z_max": (m[:, 1] - zw, "m"),
            "z_min": (m[:, 2] - zw, "m"),
            "sum_abs_dz": (m[:, 3], "m"),
            "broken_bonds": (broken, "1"),
            "force_x": (-m[:, 4], "N"),
            "force_y": (-m[:, 5], "N"),
            "force_z": (-m[:, 6], "N"),
        }
        for name, (values, unit) in series.items():
            g[name] = values
            g[name].attrs["units"] = unit
        f = g.create_group("frames")
        for name, (values, unit) in {
            "time": (times, "s"),
            "fragments": (n_frag, "1"),
            "largest_fragment": (largest, "1"),
            "pile_height": (pile, "m"),
            "rubble_volume": (volume, "m^3"),
        }.items():
            f[name] = values
            f[name].attrs["units"] = unit
    tmp.replace(out)
    return out


def final_metrics(path: Path) -> dict[str, float]:
    """The last value of each headline metric, for summaries."""
    with h5py.File(path, "r") as h:
        m = h["metrics"]
        out = {
            "time_s": float(m["time"][-1]),
            "z_max_m": float(m["z_max"][-1]),
            "z_min_m": float(m["z_min"][-1]),
            "sum_abs_dz_m": float(m["sum_abs_dz"][-1]),
            "broken_bonds": float(m["broken_bonds"][-1]),
            "peak_force_x_n": float(np.max(np.abs(m["force_x"][:]))) if len(m["force_x"]) else 0.0,
            "fragments": float(m["frames"]["fragments"][-1]),
            "largest_fragment": float(m["frames"]["largest_fragment"][-1]),
            "pile_height_m": float(m["frames"]["pile_height"][-1]),
        }
    return out


def read_metrics(path: Path) -> dict[str, NDArray[np.float64]]:
    """The ``/metrics`` series of a results file as arrays."""
    with h5py.File(path, "r") as h:
        return {k: np.asarray(v[:]) for k, v in h["metrics"].items() if isinstance(v, h5py.Dataset)}


def spec_of(path: Path) -> dict[str, Any]:
    with h5py.File(path, "r") as h:
        return dict(json.loads(h.attrs["spec"]))


__all__ = ["collect", "final_metrics", "read_metrics", "spec_of"]
