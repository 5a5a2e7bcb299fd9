"""The layout of ``results.h5``: every group, dataset and attribute name, in one place.

The writer (:mod:`engine.results.write`) and the reader (:mod:`engine.results.read`) both take their
names from here; nothing else spells them. docs/results.md has the table with shapes and units.
Heights are relative to the waterline, x and y as in the spec's frame; SI units.
"""

from __future__ import annotations

FILE_NAME = "results.h5"
UNITS = "units"
"""The attribute that carries a dataset's unit (``"s"``, ``"m"``, ``"N"``, ``"m^3"``, ``"1"``)."""


class Root:
    """Attributes of ``/``."""

    ENGINE_VERSION = "engine_version"
    SPEC = "spec"  # canonical JSON
    SPEC_HASH = "spec_hash"
    DT_S = "dt_s"
    WATER_LEVEL_Z_M = "water_level_z_m"  # the waterline in the deck's frame
    Z_MAX_0_M = "z_max_0_m"
    PARTICLES = "particles"
    BONDS = "bonds"
    END_NOTE = "end_note"  # only for a run that ended where the cone reached the far end


class Particles:
    GROUP = "particles"
    ID = "id"  # (N,)
    RADIUS = "radius_m"  # (N,)
    INITIAL_POSITION = "initial_position_m"  # (N, 3)


class Frames:
    GROUP = "frames"
    STEP = "step"  # (F,)
    TIME = "time_s"  # (F,)
    POSITION = "position_m"  # (F, N, 3)
    VELOCITY = "velocity_m_s"  # (F, N, 3)
    ANGULAR_VELOCITY = "angular_velocity_rad_s"  # (F, N, 3)
    BOND_COUNT = "bond_count"  # (F, N)
    FRAGMENT = "fragment"  # (F, N)
    BOND_RATIO = "bond_ratio"  # (F, B), only when bond frames were written


class Bonds:
    GROUP = "bonds"
    PAIRS = "pairs"  # (B, 2) particle indices
    TAGS = "tags"  # (B, 2) atom ids
    BROKEN_STEP = "broken_step"  # (B,), -1 while intact
    BROKEN_TIME = "broken_time_s"  # (B,), NaN while intact
    CRITERION = "criterion"  # (B,): 0 intact, 1 sigma, 2 tau, 3 both
    BREAK_POSITION = "break_position_m"  # (B, 3)
    BROKEN = (BROKEN_STEP, BROKEN_TIME, CRITERION, BREAK_POSITION)
    """Written only where the run formed bonds (an unbonded run's /bonds holds pairs and tags)."""


CRITERIA = {"sigma": 1, "tau": 2, "both": 3}
"""``/bonds/criterion`` codes of the criteria ``breaks.txt`` names (0: intact)."""


class Cone:
    GROUP = "cone"
    TIME = "time_s"  # (K,)
    POSITION = "position_m"  # (K, 3), the axis at the waterline
    FORCE = "force_n"  # (K, 3), the ice's force on the cone


class Metrics:
    GROUP = "metrics"
    FRAMES = "frames"  # the subgroup of per-frame series
    UNITS = {
        "time": "s",
        "z_max": "m",
        "z_min": "m",
        "sum_abs_dz": "m",
        "broken_bonds": "1",
        "force_x": "N",
        "force_y": "N",
        "force_z": "N",
    }
    """The series at the metrics interval, each (K,), in this order, with their units."""
    FRAME_UNITS = {
        "time": "s",
        "fragments": "1",
        "largest_fragment": "1",
        "pile_height": "m",
        "rubble_volume": "m^3",
    }
    """The series of ``/metrics/frames``, each (F,), with their units."""


class Pile:
    GROUP = "pile"
    TIME = "time_s"  # (F,)
    SECTOR = "sector_deg"  # (S,)
    UNITS = {
        "height_profile": "m",  # (F, S)
        "solid_volume": "m^3",
        "bulk_volume": "m^3",
        "porosity": "1",
        "ride_up": "m",
        "cleared": "1",
        "cleared_share": "1",
    }


class Slabs:
    GROUP = "slabs"
    TIME = "time_s"  # (F,)
    COUNT = "count"  # (F,)
    LARGEST_SIZE = "largest_size"  # (F,)
    LARGEST_CENTROID = "largest_centroid_m"  # (F, 3)
    LARGEST_TILT = "largest_tilt_deg"  # (F,)
    LARGEST_HEADING = "largest_heading_deg"  # (F,)
    SIZE_BINS = "size_bins"  # (C,) lower bounds of the size classes, particles
    SIZE_DISTRIBUTION = "size_distribution"  # (F, C)


class Events:
    GROUP = "events"
    TIME = "time_s"
    KIND = "kind"
    VALUE = "value"
    DETAIL = "detail"


class Loads:
    GROUP = "loads"
    FIRST_CONTACT = "first_contact_s"  # attribute of /loads; inf if the ice never touched the cone
    # subgroups, each with engine.loads.SeriesStatistics' attributes from first contact on, named with
    # the series' unit: mean_n, peak_n, peak_1s_n, std_n, dominant_frequency_hz (N for the loads, m
    # for the ride-up height, m3 for the rubble volume)
    HORIZONTAL = "horizontal"  # the cone's horizontal load (force_x)
    VERTICAL = "vertical"  # force_z
    RIDE_UP = "ride_up"  # /pile/ride_up per frame, m
    RUBBLE_VOLUME = "rubble_volume"  # /pile/solid_volume per frame, m^3
    SERIES = (HORIZONTAL, VERTICAL, RIDE_UP, RUBBLE_VOLUME)
    ANALYTIC = "analytic"  # subgroups iso19906, ralston (only with a flexural strength)


def path(*names: str) -> str:
    """An HDF5 path from its parts: ``path(Frames.GROUP, Frames.TIME)`` is ``"frames/time_s"``."""
    return "/".join(names)
