"""Off-screen renders of a finished run: preview PNGs, a bond view, a time-lapse GIF, a contact sheet and
VTK files for ParaView (docs/render.md).

Everything is read from the run folder's ``results.h5`` (heights relative to the waterline) and
``cone.stl`` (deck frame, the cone at t = 0). ``render_case(folder)`` writes every item and never
raises: each item that fails is logged and reported in the returned dict.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import time
import traceback
import zipfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np

os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")  # off-screen, no X server

import pyvista as pv  # noqa: E402  (after the render window is chosen)

log = logging.getLogger("rubble.render")

VIEWS = ("oblique", "side")
COLOURINGS = ("height", "fragment", "bonds")
CONE_COLOUR = (0.93, 0.60, 0.20)  # orange
WATER_COLOUR = (0.45, 0.70, 0.95)
BROKEN_COLOUR = (1.0, 0.0, 0.0)  # pure red, drawn unlit (nothing else in the bond view is red)
BACKGROUND = "white"
PREVIEW_SIZE = (1024, 768)
GIF_SIZE = (640, 480)
TILE_SIZE = (480, 360)
GIF_MAX_FRAMES = 60
OBLIQUE_AZIMUTH_DEG = -55.0  # camera direction from the focal point, from +x towards +y
OBLIQUE_ELEVATION_DEG = 30.0


# --- the run ------------------------------------------------------------------------------------------


@dataclass
class Run:
    """What the renders need from a run folder, in the spec's frame (z = 0 at the waterline)."""

    folder: Path
    name: str
    time_s: np.ndarray  # (F,)
    step: np.ndarray  # (F,)
    position: np.ndarray  # (F, N, 3)
    velocity: np.ndarray  # (F, N, 3)
    bond_count: np.ndarray  # (F, N)
    fragment: np.ndarray  # (F, N)
    bond_ratio: np.ndarray | None  # (F, B), NaN once broken
    pairs: np.ndarray  # (B, 2)
    broken_step: np.ndarray  # (B,), -1 while intact
    radius: np.ndarray  # (N,)
    cone_time: np.ndarray  # (K,)
    cone_x: np.ndarray  # (K, 3) axis at the waterline
    cone0: pv.PolyData  # the cone at t = 0, spec frame
    length_m: float
    width_m: float

    @property
    def frames(self) -> int:
        return len(self.time_s)

    def cone_axis(self, t: float) -> np.ndarray:
        """The cone's axis at the waterline at time t (linear inside the record, extrapolated before)."""
        ct, cx = self.cone_time, self.cone_x
        if len(ct) == 0:
            return np.zeros(3)
        if len(ct) == 1 or t >= ct[0]:
            return np.array([np.interp(t, ct, cx[:, k]) for k in range(3)])
        v = (cx[1] - cx[0]) / (ct[1] - ct[0])
        return np.asarray(cx[0] + v * (t - ct[0]))

    def cone_at(self, i: int) -> pv.PolyData:
        shift = self.cone_axis(float(self.time_s[i])) - self.cone_axis(0.0)
        return self.cone0.translate(shift, inplace=False)

    def broken_by(self, i: int) -> np.ndarray:
        """Mask of the bonds broken at or before frame i."""
        return (self.broken_step >= 0) & (self.broken_step <= self.step[i])

    def bounds(self) -> tuple[float, float, float, float, float, float]:
        """A fixed box holding the sheet and the cone over the whole run (the cameras are fit to it)."""
        p0 = self.position[0]
        c0, c1 = self.cone0.bounds, self.cone_at(self.frames - 1).bounds
        r = float(self.radius.max()) if len(self.radius) else 0.5
        x0 = min(float(p0[:, 0].min()) - r, c0[0])
        x1 = max(float(p0[:, 0].max()) + r, c1[1])
        y0 = min(float(p0[:, 1].min()) - r, c0[2])
        y1 = max(float(p0[:, 1].max()) + r, c0[3])
        z0 = min(float(self.position[:, :, 2].min()) - r, c0[4])
        z1 = max(float(self.position[:, :, 2].max()) + r, c0[5])
        return (x0, x1, y0, y1, z0, z1)

    def side_bounds(self) -> tuple[float, float, float, float, float, float]:
        """bounds() cut in x to the cone's reach: its last position plus max(10 m, 2 base widths) ahead."""
        b = self.bounds()
        c = self.cone0.bounds
        ahead = self.cone_at(self.frames - 1).bounds[1] + max(10.0, 2.0 * (c[1] - c[0]))
        return (b[0], min(b[1], ahead), *b[2:])


def load(folder: Path | str) -> Run:
    from engine.results import Results

    folder = Path(folder)
    with Results(folder / "results.h5") as r:
        spec, water = r.spec, r.info.water_level_z_m
        fr, bonds, cone_track = r.frames(), r.bonds(), r.cone()
        run: dict[str, Any] = dict(
            time_s=fr.time_s,
            step=fr.step,
            position=fr.position_m,
            velocity=np.asarray(fr.velocity_m_s, dtype=float),
            bond_count=fr.bond_count,
            fragment=fr.fragment,
            bond_ratio=None if fr.bond_ratio is None else np.asarray(fr.bond_ratio, dtype=float),
            pairs=bonds.pairs,
            broken_step=bonds.broken_step,
            radius=r.particles().radius_m,
            cone_time=cone_track.time_s,
            cone_x=cone_track.position_m,
        )
    cone = pv.read(str(folder / "cone.stl"))
    if not isinstance(cone, pv.PolyData):
        raise ValueError(f"{folder / 'cone.stl'} is not a surface mesh")
    cone = cone.translate((0.0, 0.0, -water), inplace=False)
    name = spec.get("name") or spec.get("preset")
    with contextlib.suppress(OSError, ValueError):
        name = name or json.loads((folder / "summary.json").read_text()).get("name")
    return Run(
        folder=folder,
        name=str(name or folder.name),
        cone0=cone,
        length_m=float(spec["sheet"]["length_m"]),
        width_m=float(spec["sheet"]["width_m"]),
        **run,
    )


# --- meshes -------------------------------------------------------------------------------------------


def particles(run: Run, i: int) -> pv.PolyData:
    """Frame i's particle centres with point data radius, velocity, bond_count, fragment, height."""
    pts = pv.PolyData(np.ascontiguousarray(run.position[i], dtype=float))
    pts.point_data["radius"] = run.radius.astype(float)
    pts.point_data["diameter"] = 2.0 * run.radius.astype(float)
    pts.point_data["velocity"] = run.velocity[i].astype(float)
    pts.point_data["bond_count"] = run.bond_count[i].astype(np.int32)
    pts.point_data["fragment"] = run.fragment[i].astype(np.int32)
    pts.point_data["height"] = run.position[i][:, 2].astype(float)
    return pts


def sphere_resolution(n: int) -> int:
    """Facets around a glyph sphere: fewer for big sheets (18k particles at 12 facets take ~3 s a frame)."""
    return 12 if n <= 3000 else 8 if n <= 12000 else 6


def spheres(pts: pv.PolyData, resolution: int | None = None) -> pv.PolyData:
    resolution = resolution or sphere_resolution(pts.n_points)
    ball = pv.Sphere(radius=0.5, theta_resolution=resolution, phi_resolution=max(6, resolution * 2 // 3))
    return pts.glyph(scale="diameter", geom=ball, orient=False)


def bonds(run: Run, i: int) -> tuple[pv.PolyData, pv.PolyData]:
    """(intact bonds as lines with cell data ``ratio`` (NaN: not recorded), broken bonds as points at their
    pair's present midpoint)."""
    p = np.ascontiguousarray(run.position[i], dtype=float)
    broken = run.broken_by(i)  # (bond_ratio is NaN in frame 0, before the bonds' first force pass)
    intact = np.flatnonzero(~broken)
    lines = pv.PolyData()
    if len(intact):
        pr = run.pairs[intact]
        cells = np.column_stack([np.full(len(pr), 2), pr]).ravel()
        lines = pv.PolyData(p, lines=cells)
        ratio = run.bond_ratio[i][intact] if run.bond_ratio is not None else np.full(len(intact), np.nan)
        lines.cell_data["ratio"] = ratio.astype(float)
    gone = run.pairs[broken]
    mid = pv.PolyData(0.5 * (p[gone[:, 0]] + p[gone[:, 1]])) if len(gone) else pv.PolyData()
    return lines, mid


# --- scenes -------------------------------------------------------------------------------------------


def _nice(x: float) -> float:
    """The largest 1, 2 or 5 × 10^k not above x."""
    if x <= 0:
        return 1.0
    e = 10 ** math.floor(math.log10(x))
    return float(max(m * e for m in (1, 2, 5) if m * e <= x))


def _camera(pl: Any, run: Run, view: str) -> None:
    b = run.bounds()
    centre = np.array([(b[0] + b[1]) / 2, (b[2] + b[3]) / 2, (b[4] + b[5]) / 2])
    if view == "oblique":
        az, el = math.radians(OBLIQUE_AZIMUTH_DEG), math.radians(OBLIQUE_ELEVATION_DEG)
        d = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
        pl.camera.focal_point = tuple(centre)
        pl.camera.position = tuple(centre + 100.0 * d)
        pl.camera.up = (0.0, 0.0, 1.0)
        pl.reset_camera(bounds=b)
        pl.camera.zoom(1.25)
    elif view == "side":
        b = run.side_bounds()
        centre = np.array([(b[0] + b[1]) / 2, (b[2] + b[3]) / 2, (b[4] + b[5]) / 2])
        pl.enable_parallel_projection()
        pl.camera.focal_point = tuple(centre)
        pl.camera.position = tuple(centre - np.array([0.0, 100.0, 0.0]))
        pl.camera.up = (0.0, 0.0, 1.0)
        pl.reset_camera(bounds=b)
        w, h = pl.window_size
        half_x, half_z = (b[1] - b[0]) / 2, (b[5] - b[4]) / 2
        pl.camera.parallel_scale = 1.08 * max(half_z, half_x * h / w)
    else:
        raise ValueError(f"unknown view {view!r}; one of {VIEWS}")


def _decorations(pl: Any, run: Run, i: int, view: str, size: tuple[int, int]) -> None:
    b = run.side_bounds() if view == "side" else run.bounds()
    margin = 0.1 * max(b[1] - b[0], b[3] - b[2])
    water = pv.Plane(
        center=((b[0] + b[1]) / 2, (b[2] + b[3]) / 2, 0.0),
        direction=(0, 0, 1),
        i_size=b[1] - b[0] + 2 * margin,
        j_size=b[3] - b[2] + 2 * margin,
    )
    pl.add_mesh(water, color=WATER_COLOUR, opacity=0.25, name="waterline")
    if view == "side":  # the plane is edge-on: draw the waterline as a line
        edge = pv.Line((b[0] - margin, b[2] - margin, 0.0), (b[1] + margin, b[2] - margin, 0.0))
        pl.add_mesh(edge, color=WATER_COLOUR, line_width=3, lighting=False, name="waterline_edge")
    # scale bar: a ruler along x at the sheet's near side (y min), on the waterline
    span = _nice(0.3 * (b[1] - b[0]))
    y = b[2] - 0.5 * margin if view == "oblique" else 0.0
    z = 0.0 if view == "oblique" else b[4] - 0.05 * (b[5] - b[4])
    x0 = b[0] + 0.05 * (b[1] - b[0])
    bar = pv.Line((x0, y, z), (x0 + span, y, z))
    pl.add_mesh(bar, color="black", line_width=4, lighting=False, name="scale_bar")
    fs = max(11, size[1] // 64)  # readable in the contact sheet's small tiles too
    pl.add_point_labels(
        np.array([[x0 + span / 2, y, z]]),
        [f"{span:g} m"],
        font_size=fs,
        point_size=1,
        shape=None,
        show_points=False,
        always_visible=True,
        text_color="black",
        name="scale_label",
    )
    pl.add_text(
        f"{run.name}   t = {float(run.time_s[i]):.2f} s   ({view})",
        position="upper_left",
        font_size=fs,
        color="black",
        name="time_label",
    )


def _colouring(run: Run, colour: str) -> dict[str, Any]:
    if colour == "height":
        z = run.position[:, :, 2]
        lo, hi = float(z.min()), float(z.max())
        if hi - lo < 1e-6:
            lo, hi = lo - 0.5, hi + 0.5
        return dict(scalars="height", cmap="coolwarm", clim=(lo, hi), title="height above waterline (m)")
    if colour == "fragment":
        return dict(
            scalars="fragment", cmap="tab20", clim=(-0.5, 19.5), title="fragment (label mod 20)", n_colors=20
        )
    if colour == "bonds":  # scaled to the sheet: at most 6 bonds a particle in one layer, 12 in several
        most = max(1, int(run.bond_count[0].max())) if run.bond_count.size else 1
        return dict(
            scalars="bond_count",
            cmap="plasma",
            clim=(0, most),
            title=f"intact bonds (of {most})",
            fmt="%.0f",  # counts: whole numbers, one label each
            n_labels=most + 1 if most <= 12 else 5,
        )
    raise ValueError(f"unknown colouring {colour!r}; one of {COLOURINGS}")


def plotter(size: tuple[int, int]) -> Any:
    """An off-screen plotter (typed Any: pyvista's decorated methods confuse mypy)."""
    pl: Any = pv.Plotter(off_screen=True, window_size=list(size))
    pl.set_background(BACKGROUND)
    return pl


def _snap(pl: Any) -> np.ndarray:
    try:
        return np.asarray(pl.screenshot(return_img=True))
    finally:
        pl.close()


def frame_image(
    run: Run,
    i: int,
    view: str = "oblique",
    colour: str = "height",
    size: tuple[int, int] = PREVIEW_SIZE,
    show_cone: bool = True,
    scalar_bar: bool = True,
) -> np.ndarray:
    """An RGB image (H, W, 3) of frame i: spheres coloured by ``colour``, the cone, the waterline."""
    i = range(run.frames)[i]
    c = _colouring(run, colour)
    pts = particles(run, i)
    if colour == "fragment":
        pts.point_data["fragment"] = pts.point_data["fragment"] % 20
    pl = plotter(size)
    bar: Any = (
        dict(
            title=c["title"],
            color="black",
            position_x=0.3,
            position_y=0.02,
            width=0.4,
            height=0.08,
            fmt=c.get("fmt", "%.2f"),
            n_labels=c.get("n_labels", 5),
        )
        if scalar_bar
        else None
    )
    pl.add_mesh(
        spheres(pts),
        scalars=c["scalars"],
        cmap=c["cmap"],
        clim=c["clim"],
        n_colors=c.get("n_colors", 256),
        show_scalar_bar=scalar_bar,
        scalar_bar_args=bar,
        smooth_shading=True,
    )
    if show_cone:
        pl.add_mesh(run.cone_at(i), color=CONE_COLOUR, name="cone")
    _decorations(pl, run, i, view, size)
    _camera(pl, run, view)
    return _snap(pl)


def bond_image(run: Run, i: int, view: str = "oblique", size: tuple[int, int] = PREVIEW_SIZE) -> np.ndarray:
    """Bonds as lines coloured by σ/σ_max (viridis, 0..1), broken bonds as red dots, the cone."""
    i = range(run.frames)[i]
    lines, broken = bonds(run, i)
    pl = plotter(size)
    pl.add_mesh(
        spheres(particles(run, i), min(8, sphere_resolution(run.position.shape[1]))),
        color="lightgrey",
        opacity=0.15,
    )
    if lines.n_cells:
        pl.add_mesh(
            lines,
            scalars="ratio",
            cmap="viridis",
            clim=(0.0, 1.0),
            nan_color="darkgrey",
            line_width=3,
            lighting=False,
            scalar_bar_args=dict(
                title="bond stress ratio",
                fmt="%.2f",
                color="black",
                position_x=0.55,
                position_y=0.02,
                width=0.4,
                height=0.08,
            ),
        )
    if broken.n_points:
        pl.add_mesh(
            broken,
            color=BROKEN_COLOUR,
            point_size=max(6, size[1] // 80),
            render_points_as_spheres=False,
            lighting=False,
            name="broken",
        )
    pl.add_mesh(run.cone_at(i), color=CONE_COLOUR, opacity=0.6, name="cone")
    _decorations(pl, run, i, view, size)
    pl.add_text(
        f"{int(run.broken_by(i).sum())} of {len(run.pairs)} bonds broken (red)",
        position="lower_left",
        font_size=max(7, size[1] // 64),
        color="black",
        name="broken_label",
    )
    _camera(pl, run, view)
    return _snap(pl)


def _write_png(path: Path, img: np.ndarray) -> Path:
    import imageio.v3 as iio

    path.parent.mkdir(parents=True, exist_ok=True)
    iio.imwrite(path, img)
    return path


def timelapse_indices(frames: int, max_frames: int = GIF_MAX_FRAMES) -> list[int]:
    """Every frame, or ``max_frames`` evenly spaced ones (first and last included) when there are more."""
    return list(range(frames)) if frames <= max_frames else contact_indices(frames, max_frames)


def write_timelapse(
    run: Run,
    path: Path,
    size: tuple[int, int] = GIF_SIZE,
    frame_ms: int = 300,
    colour: str = "height",
    max_frames: int = GIF_MAX_FRAMES,
) -> Path:
    """An animated GIF (oblique view, looping) of every frame, at most ``max_frames`` of them."""
    import imageio.v3 as iio

    idx = timelapse_indices(run.frames, max_frames)
    imgs = np.stack([frame_image(run, i, "oblique", colour, size) for i in idx])
    path.parent.mkdir(parents=True, exist_ok=True)
    iio.imwrite(path, imgs, extension=".gif", duration=frame_ms, loop=0)
    return path


def contact_indices(frames: int, n: int = 6) -> list[int]:
    return sorted({int(round(k)) for k in np.linspace(0, frames - 1, min(n, frames))})


def write_contact_sheet(
    run: Run, path: Path, n: int = 6, columns: int = 3, size: tuple[int, int] = TILE_SIZE
) -> Path:
    """A grid PNG of ``n`` evenly spaced frames (oblique view, coloured by height)."""
    idx = contact_indices(run.frames, n)
    tiles = [frame_image(run, i, "oblique", "height", size, scalar_bar=False) for i in idx]
    rows = math.ceil(len(tiles) / columns)
    h, w = tiles[0].shape[:2]
    sheet = np.full((rows * h, columns * w, 3), 255, np.uint8)
    for k, t in enumerate(tiles):
        r, c = divmod(k, columns)
        sheet[r * h : (r + 1) * h, c * w : (c + 1) * w] = t[:, :, :3]
    return _write_png(path, sheet)


# --- VTK for ParaView ----------------------------------------------------------------------------------


def _pvd(path: Path, entries: Sequence[tuple[float, str]]) -> Path:
    rows = "\n".join(
        f'    <DataSet timestep="{t!r}" group="" part="0" file={quoteattr(name)}/>' for t, name in entries
    )
    path.write_text(
        '<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">\n'
        f"  <Collection>\n{rows}\n  </Collection>\n</VTKFile>\n"
    )
    return path


def write_vtk(run: Run, out: Path) -> list[Path]:
    """particles_NNNN.vtp, cone_NNNN.vtp and bonds_NNNN.vtp per frame, with particles/cone/bonds.pvd."""
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    series: dict[str, list[tuple[float, str]]] = {"particles": [], "cone": [], "bonds": []}
    for i in range(run.frames):
        t = float(run.time_s[i])
        pts = particles(run, i)
        pts.point_data.remove("diameter")
        lines, _ = bonds(run, i)
        for kind, mesh in (("particles", pts), ("cone", run.cone_at(i)), ("bonds", lines)):
            name = f"{kind}_{i:04d}.vtp"
            mesh.save(str(out / name))
            written.append(out / name)
            series[kind].append((t, name))
    for kind, entries in series.items():
        written.append(_pvd(out / f"{kind}.pvd", entries))
    return written


def zip_vtk(folder: Path | str, dest: Path | str | None = None) -> Path:
    """Zip folder/vtk (writing it first if it is missing) into ``dest`` (default folder/vtk.zip)."""
    folder = Path(folder)
    vtk_dir = folder / "vtk"
    if not (vtk_dir.is_dir() and any(vtk_dir.glob("*.pvd"))):
        write_vtk(load(folder), vtk_dir)
    dest = Path(dest) if dest is not None else folder / "vtk.zip"
    tmp = dest.with_name(dest.name + ".part")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        for p in sorted(vtk_dir.iterdir()):
            if p.is_file():
                z.write(p, f"vtk/{p.name}")
    tmp.replace(dest)
    return dest


# --- the whole case -------------------------------------------------------------------------------------


def preview_frames(frames: int) -> list[int]:
    """First, middle and last frame."""
    return sorted({0, frames // 2, frames - 1}) if frames else []


def render_case(
    folder: Path | str,
    frames: Sequence[int] | None = None,
    size: tuple[int, int] = PREVIEW_SIZE,
    gif_size: tuple[int, int] = GIF_SIZE,
    tile_size: tuple[int, int] = TILE_SIZE,
    vtk: bool = True,
    zip_files: bool = False,
) -> dict[str, Any]:
    """Write folder/previews/*.png, timelapse.gif, contact_sheet.png and folder/vtk/*; never raises.

    Returns ``{"written": [relative paths], "failed": {item: one-line error}, "wall_s": seconds}``.
    """
    folder = Path(folder)
    t0 = time.monotonic()
    written: list[str] = []
    failed: dict[str, str] = {}

    def fail(item: str, exc: Exception) -> None:
        log.error("render %s of %s failed:\n%s", item, folder, traceback.format_exc())
        text = str(exc).strip().splitlines()
        failed[item] = f"{type(exc).__name__}: {text[0] if text else ''}"[:500]

    def attempt(item: str, fn: Callable[[], Path | list[Path]]) -> None:
        try:
            out = fn()
            for p in out if isinstance(out, list) else [out]:
                written.append(str(p.relative_to(folder)))
        except Exception as exc:
            fail(item, exc)

    try:
        run = load(folder)
    except Exception as exc:
        fail("load", exc)
        return {"written": written, "failed": failed, "wall_s": time.monotonic() - t0}
    prev = folder / "previews"

    def png(name: str, make: Callable[[], np.ndarray]) -> Callable[[], Path]:
        return lambda: _write_png(prev / name, make())

    chosen = list(frames) if frames is not None else preview_frames(run.frames)
    for i in chosen:
        for view in VIEWS:
            for colour in COLOURINGS if view == "oblique" else ("height",):
                name = f"{view}_{colour}_{i:04d}.png"
                attempt(f"previews/{name}", png(name, partial(frame_image, run, i, view, colour, size)))
        name = f"bonds_{i:04d}.png"
        attempt(f"previews/{name}", png(name, partial(bond_image, run, i, "oblique", size)))
    attempt("previews/timelapse.gif", lambda: write_timelapse(run, prev / "timelapse.gif", gif_size))
    sheet = prev / "contact_sheet.png"
    attempt("previews/contact_sheet.png", lambda: write_contact_sheet(run, sheet, size=tile_size))
    if vtk:
        attempt("vtk", lambda: write_vtk(run, folder / "vtk"))
    if zip_files:
        attempt("vtk.zip", lambda: zip_vtk(folder))
    report = {"written": written, "failed": failed, "wall_s": time.monotonic() - t0}
    log.info("render of %s: %d files, %d failed, %.1f s", folder, len(written), len(failed), report["wall_s"])
    return report
