"""Reading a run's ``results.h5``: the one reader that the service, the renderer and the benchmarks use.

>>> from engine.results import Results
>>> with Results("runs/T61/results.h5") as r:        # one open file for several reads
...     m = r.metrics()                              # MetricSeries: arrays with their units
...     peak = abs(m["force_x"]).max()               # N
...     last = r.frame(-1)                           # Frame: positions (N, 3) m, ...
>>> Results("runs/T61/results.h5").first_contact_s   # or one read, the file opened for it

A :class:`Results` opened with ``with`` keeps the file open until the block ends; used without, each
call opens the file for its own read. Heights are relative to the waterline, x and y as in the spec's
frame; SI units (s, m, N, m^3; counts as "1"). Names of groups and datasets: :mod:`layout`.

Shapes: ``N`` particles, ``B`` bonds (as formed), ``F`` frames, ``K`` metrics rows.
"""

from __future__ import annotations

import contextlib
import json
import math
from collections.abc import Iterator
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from types import TracebackType
from typing import Any

import h5py
import numpy as np
from numpy.typing import NDArray

from engine import loads as ld
from engine.results import layout as L

Array = NDArray[Any]


@dataclass(frozen=True)
class RunInfo:
    """The attributes of ``/``: what ran and how."""

    engine_version: str
    spec: dict[str, Any]
    """The spec as run (canonical JSON, parsed; without its name)."""
    spec_hash: str
    dt_s: float
    water_level_z_m: float
    """The waterline in the deck's frame, m (results' heights are relative to it)."""
    z_max_0_m: float
    """Highest particle centre at t = 0, m above the waterline."""
    particles: int
    bonds: int
    end_note: str | None
    """Set only for a run that ended where the cone reached the far end of the sheet."""


@dataclass(frozen=True)
class MetricSeries:
    """Series of one time base, each ``(K,)`` (``/metrics``) or ``(F,)`` (``/metrics/frames``), and their
    units (``"s"``, ``"m"``, ``"N"``, ``"m^3"``, ``"1"``); ``values["time"]`` is the time base, s."""

    values: dict[str, NDArray[np.float64]]
    units: dict[str, str]

    def __getitem__(self, name: str) -> NDArray[np.float64]:
        return self.values[name]

    def __contains__(self, name: object) -> bool:
        return name in self.values

    def __len__(self) -> int:
        return len(self.values["time"]) if "time" in self.values else 0

    @property
    def time(self) -> NDArray[np.float64]:
        """The time base, s."""
        return self.values["time"]

    def lists(self) -> dict[str, list[float]]:
        """Every series as a list of floats (for JSON and CSV), in the file's order."""
        return {k: [float(x) for x in v] for k, v in self.values.items()}

    def window(self, t0_s: float, t1_s: float) -> dict[str, NDArray[np.float64]]:
        """Every series over ``t0_s <= time <= t1_s``."""
        sel = (self.time >= t0_s) & (self.time <= t1_s)
        return {k: v[sel] for k, v in self.values.items()}


@dataclass(frozen=True)
class Particles:
    """``/particles``: the particles as placed."""

    id: NDArray[np.int64]  # (N,) atom ids, in the order of every per-particle array
    radius_m: NDArray[np.float64]  # (N,)
    initial_position_m: NDArray[np.float64]  # (N, 3)

    @property
    def diameter_m(self) -> float:
        """The (one) particle diameter, m; NaN for an empty sheet."""
        return float(2.0 * self.radius_m[0]) if len(self.radius_m) else math.nan


@dataclass(frozen=True)
class Frame:
    """One particle frame ``/frames/*[index]``."""

    index: int  # 0 .. F-1
    step: int
    time_s: float
    position_m: NDArray[np.float64]  # (N, 3)
    velocity_m_s: NDArray[np.float32]  # (N, 3)
    angular_velocity_rad_s: NDArray[np.float32]  # (N, 3)
    bond_count: NDArray[np.int8]  # (N,) intact bonds per particle
    fragment: NDArray[np.int32]  # (N,) fragment label per particle
    bond_ratio: NDArray[np.float32] | None  # (B,) stress ratio, NaN once broken; None without bond frames


@dataclass(frozen=True)
class Frames:
    """Every particle frame, stacked (``/frames``)."""

    step: NDArray[np.int64]  # (F,)
    time_s: NDArray[np.float64]  # (F,)
    position_m: NDArray[np.float64]  # (F, N, 3)
    velocity_m_s: NDArray[np.float32]  # (F, N, 3)
    angular_velocity_rad_s: NDArray[np.float32]  # (F, N, 3)
    bond_count: NDArray[np.int8]  # (F, N)
    fragment: NDArray[np.int32]  # (F, N)
    bond_ratio: NDArray[np.float32] | None  # (F, B), NaN once broken; None without bond frames

    def __len__(self) -> int:
        return len(self.time_s)


@dataclass(frozen=True)
class Bonds:
    """``/bonds``: every bond as formed at step 0, and when and how it broke. Empty ``(0, ...)`` arrays
    for a run without bonds."""

    pairs: NDArray[np.int32]  # (B, 2) particle indices (rows of the per-particle arrays)
    tags: NDArray[np.int32]  # (B, 2) atom ids
    broken_step: NDArray[np.int64]  # (B,), -1 while intact
    broken_time_s: NDArray[np.float64]  # (B,), NaN while intact
    criterion: NDArray[np.int8]  # (B,): 0 intact, 1 sigma, 2 tau, 3 both (layout.CRITERIA)
    break_position_m: NDArray[np.float64]  # (B, 3), NaN while intact

    def __len__(self) -> int:
        return len(self.pairs)

    def broken_by(self, step: int) -> NDArray[np.bool_]:
        """``(B,)`` mask of the bonds broken at or before ``step``."""
        return np.asarray((self.broken_step >= 0) & (self.broken_step <= step))

    @property
    def first_break_s(self) -> float:
        """When the first bond broke, s; NaN if none did."""
        bt = self.broken_time_s
        return float(np.nanmin(bt)) if np.isfinite(bt).any() else math.nan


@dataclass(frozen=True)
class ConeTrack:
    """``/cone`` at the metrics interval: where the cone's axis was and the ice's force on it."""

    time_s: NDArray[np.float64]  # (K,)
    position_m: NDArray[np.float64]  # (K, 3) the axis at the waterline
    force_n: NDArray[np.float64]  # (K, 3) the ice's force on the cone

    def axis_x_at(self, t_s: float) -> float:
        """The axis' x at ``t_s``, m (linear between the records, held outside them; 0 with none)."""
        if len(self.time_s) == 0:
            return 0.0
        return float(np.interp(t_s, self.time_s, self.position_m[:, 0]))


@dataclass(frozen=True)
class Loads:
    """``/loads``: the simulated loads' statistics from first contact on, and the analytic ones."""

    first_contact_s: float
    """When the ice first touched the cone, s (engine.loads.in_contact); inf if it never did."""
    horizontal: dict[str, float]
    """engine.loads.SeriesStatistics of force_x (mean_n, peak_n, peak_1s_n, std_n,
    dominant_frequency_hz); empty without contact."""
    vertical: dict[str, float]
    """The same of force_z."""
    ride_up: dict[str, float]
    """The same of the ride-up height per frame (mean_m, peak_m, ...); empty without contact or in a
    file written before it."""
    rubble_volume: dict[str, float]
    """The same of the pile's solid rubble volume per frame (mean_m3, ...)."""
    analytic: dict[str, dict[str, float | str]]
    """Per method (``iso19906``, ``ralston``): method, horizontal_n, rubble_height_m and its terms
    (N); empty unless the spec gave a flexural strength."""


def _str(v: Any) -> str:
    return v.decode() if isinstance(v, bytes) else str(v)


def _finite(x: Any) -> float | None:
    v = float(x)
    return v if np.isfinite(v) else None


class Results:
    """A run's ``results.h5``, read by name and shape (see the module's docstring).

    Args:
        path: the file, or the run folder that holds it.
    """

    def __init__(self, path: Path | str) -> None:
        p = Path(path)
        self.path = p / L.FILE_NAME if p.is_dir() else p
        self._h: h5py.File | None = None

    # --- the file -----------------------------------------------------------------------------------

    def __enter__(self) -> Results:
        self._h = h5py.File(self.path, "r")
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def close(self) -> None:
        if self._h is not None:
            self._h.close()
            self._h = None

    @contextlib.contextmanager
    def _file(self) -> Iterator[h5py.File]:
        """The open file (inside ``with``), or the file opened for one read."""
        if self._h is not None:
            yield self._h
            return
        with h5py.File(self.path, "r") as h:
            yield h

    def has(self, *names: str) -> bool:
        """Whether the file holds the group or dataset ``layout.path(*names)`` (files written before a
        group existed lack it)."""
        with self._file() as h:
            return L.path(*names) in h

    # --- what ran -----------------------------------------------------------------------------------

    @cached_property
    def info(self) -> RunInfo:
        """The attributes of ``/``."""
        R = L.Root
        with self._file() as h:
            a = h.attrs
            return RunInfo(
                engine_version=_str(a.get(R.ENGINE_VERSION, "")),
                spec=dict(json.loads(a[R.SPEC])),
                spec_hash=_str(a.get(R.SPEC_HASH, "")),
                dt_s=float(a[R.DT_S]),
                water_level_z_m=float(a[R.WATER_LEVEL_Z_M]),
                z_max_0_m=float(a[R.Z_MAX_0_M]),
                particles=int(a[R.PARTICLES])
                if R.PARTICLES in a
                else int(h[L.path(L.Particles.GROUP, L.Particles.ID)].shape[0]),
                bonds=int(a.get(R.BONDS, 0)),
                end_note=_str(a[R.END_NOTE]) if R.END_NOTE in a else None,
            )

    @property
    def spec(self) -> dict[str, Any]:
        """The spec as run (a dict; engine.spec.parse_spec makes it a CaseSpec)."""
        return self.info.spec

    # --- metrics --------------------------------------------------------------------------------------

    def _series(self, group: str) -> MetricSeries:
        with self._file() as h:
            g = h[group]
            values: dict[str, NDArray[np.float64]] = {}
            units: dict[str, str] = {}
            for k, v in g.items():
                if isinstance(v, h5py.Dataset):
                    values[k] = np.asarray(v[:])
                    if L.UNITS in v.attrs:
                        units[k] = _str(v.attrs[L.UNITS])
        return MetricSeries(values, units)

    def metrics(self) -> MetricSeries:
        """``/metrics``: time (s), z_max, z_min (m above the waterline), sum_abs_dz (m), broken_bonds,
        force_x, force_y, force_z (N, the ice's on the cone), each ``(K,)``, with their units."""
        return self._series(L.Metrics.GROUP)

    def frame_metrics(self) -> MetricSeries:
        """``/metrics/frames``: time (s), fragments, largest_fragment, pile_height (m), rubble_volume
        (m^3), each ``(F,)``, with their units."""
        return self._series(L.path(L.Metrics.GROUP, L.Metrics.FRAMES))

    def final_metrics(self) -> dict[str, float]:
        """The last value of each headline metric, for summaries: time_s, z_max_m, z_min_m,
        sum_abs_dz_m, broken_bonds, peak_force_x_n, fragments, largest_fragment, pile_height_m."""
        m, f = self.metrics(), self.frame_metrics()
        return {
            "time_s": float(m["time"][-1]),
            "z_max_m": float(m["z_max"][-1]),
            "z_min_m": float(m["z_min"][-1]),
            "sum_abs_dz_m": float(m["sum_abs_dz"][-1]),
            "broken_bonds": float(m["broken_bonds"][-1]),
            "peak_force_x_n": float(np.max(np.abs(m["force_x"]))) if len(m["force_x"]) else 0.0,
            "fragments": float(f["fragments"][-1]),
            "largest_fragment": float(f["largest_fragment"][-1]),
            "pile_height_m": float(f["pile_height"][-1]),
        }

    # --- particles and frames -----------------------------------------------------------------------

    def particles(self) -> Particles:
        P = L.Particles
        with self._file() as h:
            g = h[P.GROUP]
            return Particles(
                np.asarray(g[P.ID][:]), np.asarray(g[P.RADIUS][:]), np.asarray(g[P.INITIAL_POSITION][:])
            )

    @property
    def frame_count(self) -> int:
        """F, the number of particle frames."""
        with self._file() as h:
            return int(h[L.path(L.Frames.GROUP, L.Frames.TIME)].shape[0])

    def frame_times(self) -> NDArray[np.float64]:
        """``(F,)`` the frames' times, s."""
        with self._file() as h:
            return np.asarray(h[L.path(L.Frames.GROUP, L.Frames.TIME)][()])

    def frame_steps(self) -> NDArray[np.int64]:
        """``(F,)`` the frames' steps."""
        with self._file() as h:
            return np.asarray(h[L.path(L.Frames.GROUP, L.Frames.STEP)][()])

    def frame(self, k: int) -> Frame:
        """Frame ``k`` (negative counts from the end: -1 is the last); IndexError outside 0..F-1."""
        F = L.Frames
        with self._file() as h:
            g = h[F.GROUP]
            nf = int(g[F.TIME].shape[0])
            i = k + nf if k < 0 else k
            if not 0 <= i < nf:
                raise IndexError(f"{self.path} has no frame {k} ({nf} frames)")
            return Frame(
                index=i,
                step=int(g[F.STEP][i]),
                time_s=float(g[F.TIME][i]),
                position_m=np.asarray(g[F.POSITION][i]),
                velocity_m_s=np.asarray(g[F.VELOCITY][i]),
                angular_velocity_rad_s=np.asarray(g[F.ANGULAR_VELOCITY][i]),
                bond_count=np.asarray(g[F.BOND_COUNT][i]),
                fragment=np.asarray(g[F.FRAGMENT][i]),
                bond_ratio=np.asarray(g[F.BOND_RATIO][i]) if F.BOND_RATIO in g else None,
            )

    def frames(self) -> Frames:
        """Every frame at once (F x N x 3 positions and velocities: mind the memory of a long run)."""
        F = L.Frames
        with self._file() as h:
            g = h[F.GROUP]
            return Frames(
                step=np.asarray(g[F.STEP][:]),
                time_s=np.asarray(g[F.TIME][:]),
                position_m=np.asarray(g[F.POSITION][:]),
                velocity_m_s=np.asarray(g[F.VELOCITY][:]),
                angular_velocity_rad_s=np.asarray(g[F.ANGULAR_VELOCITY][:]),
                bond_count=np.asarray(g[F.BOND_COUNT][:]),
                fragment=np.asarray(g[F.FRAGMENT][:]),
                bond_ratio=np.asarray(g[F.BOND_RATIO][:]) if F.BOND_RATIO in g else None,
            )

    def bond_ratios(self) -> NDArray[np.float32] | None:
        """``(F, B)`` every frame's bond stress ratios (NaN once broken), without the rest of the frames;
        None without bond frames."""
        F = L.Frames
        with self._file() as h:
            g = h[F.GROUP]
            return np.asarray(g[F.BOND_RATIO][:]) if F.BOND_RATIO in g else None

    # --- bonds, cone, loads -------------------------------------------------------------------------

    def bonds(self) -> Bonds:
        B = L.Bonds
        with self._file() as h:
            g = h.get(B.GROUP, {})
            pairs = np.asarray(g[B.PAIRS][:]) if B.PAIRS in g else np.zeros((0, 2), np.int32)
            nb = len(pairs)

            def get(name: str, empty: Array) -> Array:
                return np.asarray(g[name][:]) if name in g else empty

            return Bonds(
                pairs=pairs,
                tags=get(B.TAGS, np.zeros((0, 2), np.int32)),
                broken_step=get(B.BROKEN_STEP, np.full(nb, -1, np.int64)),
                broken_time_s=get(B.BROKEN_TIME, np.full(nb, np.nan)),
                criterion=get(B.CRITERION, np.zeros(nb, np.int8)),
                break_position_m=get(B.BREAK_POSITION, np.full((nb, 3), np.nan)),
            )

    def cone(self) -> ConeTrack:
        C = L.Cone
        with self._file() as h:
            g = h[C.GROUP]
            return ConeTrack(
                np.asarray(g[C.TIME][:]), np.asarray(g[C.POSITION][:]), np.asarray(g[C.FORCE][:])
            )

    def loads(self) -> Loads | None:
        """``/loads``; None for a file written before it existed."""
        G = L.Loads
        with self._file() as h:
            if G.GROUP not in h:
                return None
            g = h[G.GROUP]
            analytic: dict[str, dict[str, float | str]] = {}
            if G.ANALYTIC in g:
                for name, sub in g[G.ANALYTIC].items():
                    analytic[name] = {
                        k: (v if isinstance(v, str) else float(v)) for k, v in sub.attrs.items()
                    }
            stats = {
                name: ({k: float(v) for k, v in g[name].attrs.items()} if name in g else {})
                for name in G.SERIES
            }
            return Loads(
                first_contact_s=float(g.attrs[G.FIRST_CONTACT]),
                horizontal=stats[G.HORIZONTAL],
                vertical=stats[G.VERTICAL],
                ride_up=stats[G.RIDE_UP],
                rubble_volume=stats[G.RUBBLE_VOLUME],
                analytic=analytic,
            )

    @property
    def first_contact_s(self) -> float:
        """When the ice first touched the cone, s; ``math.inf`` if it never did. The value the run
        stored (``/loads``), or for a file without it the same rule (engine.loads.first_contact_s) on
        the cone's force."""
        loads = self.loads()
        if loads is not None:
            return loads.first_contact_s
        cone = self.cone()
        return ld.first_contact_s(cone.time_s, cone.force_n)

    # --- pile, slabs, events ------------------------------------------------------------------------

    def _arrays(self, group: str) -> dict[str, Array]:
        with self._file() as h:
            if group not in h:
                return {}
            return {k: np.asarray(v[()]) for k, v in h[group].items() if isinstance(v, h5py.Dataset)}

    def pile(self) -> dict[str, Array]:
        """``/pile`` (empty for files before it): time_s ``(F,)``, sector_deg ``(S,)``, height_profile
        ``(F, S)`` m, solid_volume and bulk_volume (m^3), porosity, ride_up (m), cleared, cleared_share,
        each ``(F,)``."""
        return self._arrays(L.Pile.GROUP)

    def slabs(self) -> dict[str, Array]:
        """``/slabs`` (empty for files before it): time_s, count, largest_size, largest_tilt_deg,
        largest_heading_deg ``(F,)``, largest_centroid_m ``(F, 3)``, size_bins ``(C,)`` (lower bounds,
        particles) and size_distribution ``(F, C)``."""
        return self._arrays(L.Slabs.GROUP)

    def events(self) -> list[dict[str, Any]]:
        """``/events``: formation events, each time_s, kind, value (NaN as None) and detail."""
        E = L.Events
        with self._file() as h:
            if E.GROUP not in h:
                return []
            g = h[E.GROUP]
            kinds, details = g[E.KIND].asstr()[:], g[E.DETAIL].asstr()[:]
            return [
                {"time_s": float(t), "kind": str(k), "value": _finite(v), "detail": str(d)}
                for t, k, v, d in zip(g[E.TIME][:], kinds, g[E.VALUE][:], details, strict=True)
            ]

    def analysis(self) -> dict[str, Any]:
        """Loads, pile, slabs and events as plain JSON-able values (NaN as None), for the API.

        Keys: ``loads`` (first_contact_s; statistics of the horizontal and vertical loads, the ride-up
        height and the rubble volume; analytic methods when computed), ``pile`` (time_s, sector_deg,
        height_profile of the last frame, ride_up, porosity, solid and bulk volume, cleared per
        frame), ``slabs`` (time_s, count, largest_size,
        largest_tilt_deg, size_bins, size_distribution of the last frame) and ``events``. Files written
        before these groups existed give empty sections.
        """

        def listed(x: Array) -> list[float | None]:
            return [_finite(v) for v in x]

        out: dict[str, Any] = {"loads": {}, "pile": {}, "slabs": {}, "events": self.events()}
        loads = self.loads()
        if loads is not None:
            out["loads"] = {
                "first_contact_s": _finite(loads.first_contact_s),
                **{name: {k: _finite(v) for k, v in getattr(loads, name).items()} for name in L.Loads.SERIES},
            }
            if loads.analytic:
                out["loads"]["analytic"] = {
                    name: {k: (v if isinstance(v, str) else _finite(v)) for k, v in sub.items()}
                    for name, sub in loads.analytic.items()
                }
        pile = self.pile()
        if pile:
            out["pile"] = {
                "time_s": listed(pile[L.Pile.TIME]),
                "sector_deg": listed(pile[L.Pile.SECTOR]),
                "height_profile_last": listed(pile["height_profile"][-1]),
                **{
                    k: listed(pile[k])
                    for k in ("ride_up", "porosity", "solid_volume", "bulk_volume", "cleared")
                },
            }
        slabs = self.slabs()
        if slabs:
            S = L.Slabs
            out["slabs"] = {
                **{k: listed(slabs[k]) for k in (S.TIME, S.COUNT, S.LARGEST_SIZE, S.LARGEST_TILT)},
                "size_bins": [int(v) for v in slabs[S.SIZE_BINS]],
                "size_distribution_last": [int(v) for v in slabs[S.SIZE_DISTRIBUTION][-1]],
            }
        return out


# --- one-call helpers (each opens the file once) ---------------------------------------------------------


FINAL_METRIC_LABELS: dict[str, str] = {
    "time_s": "t (s)",
    "z_max_m": "z_max (m)",
    "z_min_m": "z_min (m)",
    "sum_abs_dz_m": "Σ|Δz| (m)",
    "broken_bonds": "broken bonds",
    "peak_force_x_n": "peak F_x (N)",
    "fragments": "fragments",
    "largest_fragment": "largest fragment (particles)",
    "pile_height_m": "pile height (m)",
}
"""How a person reads each key of :meth:`Results.final_metrics`: its name and unit."""


def final_metrics(path: Path | str) -> dict[str, float]:
    """The last value of each headline metric, for summaries (:meth:`Results.final_metrics`)."""
    with Results(path) as r:
        return r.final_metrics()


def read_metrics(path: Path | str) -> dict[str, NDArray[np.float64]]:
    """The ``/metrics`` series of a results file as arrays (:meth:`Results.metrics`)."""
    return Results(path).metrics().values


def read_metrics_with_units(path: Path | str) -> tuple[dict[str, list[float]], dict[str, str]]:
    """The ``/metrics`` series as lists of floats and their units, ``({name: [...]}, {name: unit})``
    (the API's metrics, JSON or CSV)."""
    m = Results(path).metrics()
    return m.lists(), dict(m.units)


def read_analysis(path: Path | str) -> dict[str, Any]:
    """Loads, pile, slabs and events of a results file as JSON-able values (:meth:`Results.analysis`)."""
    with Results(path) as r:
        return r.analysis()


def spec_of(path: Path | str) -> dict[str, Any]:
    """The spec a results file was run with, as a dict."""
    return Results(path).spec
