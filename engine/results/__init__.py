"""One HDF5 file per run (``results.h5``): what the run wrote, in one place, plus its metrics.

- :mod:`engine.results.layout`: the file's groups, datasets and attributes, named once;
- :mod:`engine.results.write`: :func:`collect` gathers a finished run folder into the file;
- :mod:`engine.results.read`: :class:`Results`, the typed reader every other module uses (the service,
  the renderer, the benchmarks); nothing else opens the file with h5py.

docs/results.md has the full table of the file's contents.
"""

from engine.results import layout
from engine.results.read import (
    FINAL_METRIC_LABELS,
    Bonds,
    ConeTrack,
    Frame,
    Frames,
    Loads,
    MetricSeries,
    Particles,
    Results,
    RunInfo,
    final_metrics,
    read_analysis,
    read_metrics,
    read_metrics_with_units,
    spec_of,
)
from engine.results.write import (
    CRITERIA,
    PILE_ZONE_M,
    SECTORS,
    SIZE_BINS,
    bond_frame_ratio,
    collect,
    frame_files,
    metrics_table,
)

__all__ = [
    "CRITERIA",
    "FINAL_METRIC_LABELS",
    "PILE_ZONE_M",
    "SECTORS",
    "SIZE_BINS",
    "Bonds",
    "ConeTrack",
    "Frame",
    "Frames",
    "Loads",
    "MetricSeries",
    "Particles",
    "Results",
    "RunInfo",
    "bond_frame_ratio",
    "collect",
    "final_metrics",
    "frame_files",
    "layout",
    "metrics_table",
    "read_analysis",
    "read_metrics",
    "read_metrics_with_units",
    "spec_of",
]
