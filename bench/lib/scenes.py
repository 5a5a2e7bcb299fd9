"""The named bench scenes, as overrides of a preset (engine.spec.apply_overrides), one definition each."""

from __future__ import annotations

SMALL_SHEET_LENGTH_M = 30.0
SMALL_SHEET_WIDTH_M = 30.0
SMALL_SHEET_JITTER_M = 1e-5
"""Horizontal jitter of the lattice, m: the seed perturbs it (ensembles of seeds)."""

SMALL_SHEET = [
    "sheet.length_m=30",
    "sheet.width_m=30",
    "sheet.gap_to_cone_m=0.5",
    "sheet.jitter_m=1e-5",
    "outputs.bond_frames=false",
]
"""The small-sheet scene of issue 23: T61 physics on 30 m x 30 m, the seed perturbing the lattice
(bench_equivalence's and bench_speed's default scene; bench_convergence's sheet by default)."""
