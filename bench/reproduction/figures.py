"""bench_reproduction's figures (matplotlib, Agg): series against the reference's, snapshots near the cone."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # off-screen, as the script
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np

from bench.reproduction.runs import (
    COLOURS,
    IMAGES,
    Member,
    common_t,
    slab_volume,
    usable,
)
from engine.results import Results

# --- figures ---------------------------------------------------------------------------------------


def _plot_members(
    ax: Any,
    runs: dict[str, list[Member]],
    name: str,
    fn: Callable[[Member], Any],
    style: str = "-",
    label_extra: str = "",
    x: str = "m",
) -> bool:
    ms = usable(runs, name)
    for i, m in enumerate(ms):
        t = m.m["time"] if x == "m" else m.f["time"]
        lab = (
            f"{name}{label_extra}" + (f" #{i + 1}" if len(ms) > 1 else "") if i == 0 or len(ms) > 1 else None
        )
        ax.plot(
            t, fn(m), style, color=COLOURS.get(name), lw=1.0, alpha=0.9 if len(ms) == 1 else 0.6, label=lab
        )
    return bool(ms)


def _finish(fig: Any, path: Path) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fig_zmax_zmin(runs: dict[str, list[Member]], names: Sequence[str], title: str, path: Path) -> bool:
    if not any(usable(runs, n) for n in names):
        return False
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for n in names:
        _plot_members(ax, runs, n, lambda m: m.m["z_max"], "-", " z_max")
        _plot_members(ax, runs, n, lambda m: m.m["z_min"], "--", " z_min")
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel("time t, s")
    ax.set_ylabel("particle centre height above waterline, m")
    ax.set_title(title)
    ax.legend(fontsize=8, ncol=2)
    ax.grid(alpha=0.3)
    _finish(fig, path)
    return True


def fig_sum(runs: dict[str, list[Member]], names: Sequence[str], title: str, path: Path) -> bool:
    if not any(usable(runs, n) for n in names):
        return False
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for n in names:
        _plot_members(ax, runs, n, lambda m: m.m["sum_abs_dz"])
    ax.set_xlabel("time t, s")
    ax.set_ylabel("Σ|z_p − z_max(0)|, m")
    ax.set_title(title)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    _finish(fig, path)
    return True


def fig_slope(runs: dict[str, list[Member]], path: Path) -> bool:
    pairs = [("T52", "T53"), ("T61", "T62")]
    if not any(usable(runs, n) for p in pairs for n in p):
        return False
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), sharey=True)
    for ax, (a, b) in zip(axes, pairs):
        for n in (a, b):
            _plot_members(ax, runs, n, lambda m: m.m["z_max"], "-", " z_max")
            _plot_members(ax, runs, n, lambda m: m.m["z_min"], "--", " z_min")
        ax.axhline(0, color="k", lw=0.5)
        ax.set_xlabel("time t, s")
        ax.set_title(f"{a} (52°) vs {b} (30°), {'unbonded' if a == 'T52' else 'bonded'}")
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
        else:
            ax.text(0.5, 0.5, "not run", transform=ax.transAxes, ha="center")
    axes[0].set_ylabel("particle centre height above waterline, m")
    _finish(fig, path)
    return True


def fig_sigma(runs: dict[str, list[Member]], path: Path) -> bool:
    names = ["T40", "T61", "T47"]
    if not any(usable(runs, n) for n in names):
        return False
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    lab = {"T40": " (8e4 Pa)", "T61": " (9e4 Pa)", "T47": " (1e5 Pa)"}
    for n in names:
        _plot_members(axes[0], runs, n, lambda m: m.m["z_max"], "-", lab[n])
        _plot_members(axes[1], runs, n, lambda m: m.m["broken_bonds"], "-", lab[n])
        _plot_members(axes[2], runs, n, lambda m: m.f["fragments"], "-", lab[n] + " fragments", x="f")
        _plot_members(
            axes[2],
            runs,
            n,
            lambda m: m.f.get("slab_largest_size", m.f["time"] * np.nan),
            ":",
            lab[n] + " largest slab",
            x="f",
        )
    axes[0].set_ylabel("z_max, m above waterline")
    axes[1].set_ylabel("bonds broken")
    axes[2].set_ylabel("fragments / largest slab, particles")
    axes[2].set_yscale("symlog", linthresh=10)
    for ax, t in zip(axes, ("highest particle", "bonds broken", "fragments and largest slab")):
        ax.set_xlabel("time t, s")
        ax.set_title(t)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    _finish(fig, path)
    return True


def fig_thickness(runs: dict[str, list[Member]], path: Path) -> bool:
    names = ["T61", "T65"]
    have = [n for n in names if usable(runs, n)]
    if not have:
        return False
    t_common = common_t([usable(runs, n) for n in have])
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    for n in names:
        _plot_members(axes[0], runs, n, lambda m: m.height(), "-", " H")
        _plot_members(axes[0], runs, n, lambda m: -m.depth(), "--", " −D")
    axes[0].axhline(0, color="k", lw=0.5)
    axes[0].set_xlabel("time t, s")
    axes[0].set_ylabel("z_max − z_f and z_min − z_f, m")
    axes[0].set_title("highest and lowest centre, from the floating level")
    axes[0].grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    edges = np.logspace(-2, 4, 25)
    width = 0.4
    for j, n in enumerate(have):
        m = usable(runs, n)[0]
        tf, sizes = m.fragment_sizes_at(t_common)
        pieces = slab_volume(m, sizes[1:])  # broken off: all but the parent sheet
        vol, _ = np.histogram(pieces, bins=edges, weights=pieces)
        centres = np.arange(len(vol)) + (j - 0.5) * width
        axes[1].bar(centres, vol, width=width, color=COLOURS[n], label=f"{n} (d = {m.d:g} m), t = {tf:.1f} s")
    ticks = np.arange(0, len(edges), 4)
    axes[1].set_xticks(ticks - 0.5)  # bin boundaries
    axes[1].set_xticklabels([f"{edges[k]:.2g}" for k in ticks])
    axes[1].set_xlabel("piece volume, m³ (log bins)")
    axes[1].set_ylabel("broken-off ice in pieces of that size, m³")
    axes[1].set_title("broken-off pieces by size (single particles at the left)")
    axes[1].legend(fontsize=8)
    axes[1].grid(alpha=0.3, axis="y")
    _finish(fig, path)
    return True


def fig_snapshots(runs: dict[str, list[Member]], names: Sequence[str], title: str, path: Path) -> bool:
    """Top and side views near the cone at the comparison's T (like the reference's Figures 8-13):
    the parent sheet grey, broken-off pieces coloured by piece, single particles black."""
    have = [n for n in names if usable(runs, n)]
    if not have:
        return False
    t = common_t([usable(runs, n) for n in have])
    fig, axes = plt.subplots(len(have), 2, figsize=(13, 3.6 * len(have)), squeeze=False)
    cmap = plt.get_cmap("tab20")
    palette = [cmap(i) for i in range(20) if i not in (14, 15)]  # no greys: grey is the parent sheet
    for row, n in zip(axes, have):
        m = usable(runs, n)[0]
        k = max(int(np.searchsorted(m.f["time"], t + 1e-9, side="right")) - 1, 0)
        with Results(m.folder / "results.h5") as h:
            frame = h.frame(k)
            pos, lab, tf = frame.position_m, frame.fragment, frame.time_s
            cx = h.cone().axis_x_at(tf)
        counts = np.bincount(lab)
        parent = int(np.argmax(counts))
        colour = np.array([palette[int(x) % len(palette)] for x in lab])
        colour[lab == parent] = (0.75, 0.75, 0.75, 1.0)
        colour[counts[lab] == 1] = (0.0, 0.0, 0.0, 1.0)
        near = (pos[:, 0] > cx - 25) & (pos[:, 0] < cx + 30)
        r_wl = 0.5 * float(m.spec.get("cone", {}).get("waterline_diameter_m", 14.0))
        s_pt = max(2.0, 8.0 * m.d)
        ax = row[0]
        ax.scatter(pos[near, 0], pos[near, 1], s=s_pt, c=colour[near], linewidths=0)
        ax.add_patch(plt.Circle((cx, 0.0), r_wl, fill=False, color="tab:orange", lw=1.5))
        ax.set_aspect("equal")
        ax.set_xlabel("x, m (cone travels +x)")
        ax.set_ylabel("y, m")
        ax.set_title(f"{n} top view, t = {tf:.1f} s (grey: parent sheet; black: single particles)")
        ax = row[1]
        band = near & (np.abs(pos[:, 1]) < r_wl + 5)
        ax.scatter(pos[band, 0], pos[band, 2], s=s_pt, c=colour[band], linewidths=0)
        ax.axhline(0, color="tab:blue", lw=0.6)
        ax.axvline(cx, color="tab:orange", lw=0.8, ls=":")
        ax.set_xlabel("x, m")
        ax.set_ylabel("z above waterline, m")
        ax.set_title(f"{n} side view, |y| < {r_wl + 5:.0f} m (dotted: cone axis)")
        ax.grid(alpha=0.3)
    fig.suptitle(title)
    _finish(fig, path)
    return True


def make_figures(runs: dict[str, list[Member]], out: Path) -> dict[str, str]:
    d = out / IMAGES
    d.mkdir(parents=True, exist_ok=True)
    made: dict[str, str] = {}
    jobs: list[tuple[str, Callable[[Path], bool]]] = [
        (
            "fig3_T52_T61.png",
            lambda p: fig_zmax_zmin(runs, ["T52", "T61"], "Fig. 3: z_max, z_min, T52 and T61", p),
        ),
        (
            "fig4_T56_T65.png",
            lambda p: fig_zmax_zmin(runs, ["T56", "T65"], "Fig. 4: z_max, z_min, T56 and T65", p),
        ),
        (
            "fig5_sum_abs_dz.png",
            lambda p: fig_sum(runs, ["T52", "T61", "T56", "T65"], "Fig. 5: Σ|Δz|, T52, T61, T56 and T65", p),
        ),
        (
            "fig6_T54_T63.png",
            lambda p: fig_zmax_zmin(runs, ["T54", "T63"], "Fig. 6: z_max, z_min, T54 and T63", p),
        ),
        (
            "fig7_sum_abs_dz_T54_T63.png",
            lambda p: fig_sum(runs, ["T54", "T63"], "Fig. 7: Σ|Δz|, T54 and T63", p),
        ),
        ("slope.png", lambda p: fig_slope(runs, p)),
        ("sigma_max.png", lambda p: fig_sigma(runs, p)),
        ("thickness_T61_T65.png", lambda p: fig_thickness(runs, p)),
        (
            "snap_sigma_T61_T40_T47.png",
            lambda p: fig_snapshots(runs, ["T61", "T40", "T47"], "Figs. 8-10: T61, T40, T47", p),
        ),
        ("snap_T61_T65.png", lambda p: fig_snapshots(runs, ["T61", "T65"], "Figs. 8 and 13: T61, T65", p)),
        ("snap_T54_T63.png", lambda p: fig_snapshots(runs, ["T54", "T63"], "Fig. 11: T54, T63", p)),
    ]
    for name, job in jobs:
        path = d / name
        if job(path):
            made[name] = str(IMAGES / name)
        elif path.exists():
            path.unlink()  # a figure of runs no longer there
    return made
