"""Off-screen renders of the tiny bonded run (engine/render.py): previews, bond view, GIF, VTK, failures."""

from __future__ import annotations

import shutil
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from engine import render
from engine.run import RunSummary

SIZE = (320, 240)
SMALL = (160, 120)


@pytest.fixture(scope="module")
def case(bonded_run: tuple[RunSummary, Path], tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A copy of the tiny bonded run's results (the shared run folder is left as it is)."""
    _, src = bonded_run
    folder = tmp_path_factory.mktemp("render")
    for name in ("results.h5", "cone.stl", "summary.json"):
        shutil.copy2(src / name, folder / name)
    return folder


@pytest.fixture(scope="module")
def report(case: Path) -> dict[str, Any]:
    return render.render_case(case, size=SIZE, gif_size=SMALL, tile_size=SMALL, zip_files=True)


@pytest.fixture(scope="module")
def run(case: Path) -> render.Run:
    return render.load(case)


def non_white(img: np.ndarray) -> np.ndarray:
    return np.any(img[:, :, :3] < 235, axis=2)


def red(img: np.ndarray) -> np.ndarray:
    r, g, b = (img[:, :, k].astype(int) for k in range(3))
    return (r > 150) & (g < 90) & (b < 90)


def test_render_case_writes_every_item(case: Path, report: dict[str, Any], run: render.Run) -> None:
    assert report["failed"] == {}
    written = set(report["written"])
    for i in render.preview_frames(run.frames):
        for name in (
            f"oblique_height_{i:04d}",
            f"oblique_fragment_{i:04d}",
            f"oblique_bonds_{i:04d}",
            f"side_height_{i:04d}",
            f"bonds_{i:04d}",
        ):
            assert f"previews/{name}.png" in written
    for name in ("previews/timelapse.gif", "previews/contact_sheet.png", "vtk/particles.pvd", "vtk.zip"):
        assert name in written
    assert all((case / p).is_file() for p in written)


def test_previews_are_not_blank(case: Path, report: dict[str, Any]) -> None:
    import imageio.v3 as iio

    for p in sorted((case / "previews").glob("*.png")):
        img = iio.imread(p)
        assert img.shape[0] >= SMALL[1] and img.std() > 10, p.name
        assert 0.05 < non_white(img).mean() < 0.95, p.name


def test_the_cone_is_drawn_where_it_is(run: render.Run) -> None:
    """Oblique and side: the cone's orange pixels appear only with the cone, left of the sheet."""
    for view in ("oblique", "side"):
        with_cone = render.frame_image(run, -1, view, "height", SIZE)
        without = render.frame_image(run, -1, view, "height", SIZE, show_cone=False)
        changed = np.any(np.abs(with_cone.astype(int) - without.astype(int)) > 30, axis=2)
        assert changed.mean() > 0.02, view
        r, g, b = (with_cone[:, :, k].astype(int) for k in range(3))
        orange = changed & (r - b > 60) & (g - b > 20) & (r > g)
        assert orange.sum() > 0.5 * changed.sum(), view
        # the cone comes from x < 0: with the sheet over 0 < x < 14 it is in the left half of both views
        cols = np.nonzero(orange)[1]
        assert np.median(cols) < 0.5 * SIZE[0], view


def test_cone_follows_its_recorded_position(run: render.Run) -> None:
    x0 = run.cone0.bounds[0]
    for i in (0, run.frames - 1):
        shift = run.cone_at(i).bounds[0] - x0
        expected = 0.5 * run.time_s[i]  # the cone's speed, 0.5 m/s
        assert shift == pytest.approx(expected, abs=1e-6)
    assert run.cone0.bounds[4] == pytest.approx(-2.0, abs=1e-6)  # depth_below_m, in the waterline frame


def test_bond_view_shows_broken_bonds(run: render.Run) -> None:
    last = run.frames - 1
    assert run.broken_by(last).sum() > 0, "the tiny run broke no bonds"
    assert run.broken_by(0).sum() == 0
    lines, broken = render.bonds(run, last)
    assert broken.n_points == run.broken_by(last).sum()
    assert lines.n_cells == len(run.pairs) - broken.n_points
    assert red(render.bond_image(run, last, size=SIZE)).sum() > 20
    assert red(render.bond_image(run, 0, size=SIZE)).sum() == 0


def test_timelapse_and_contact_sheet(case: Path, report: dict[str, Any], run: render.Run) -> None:
    import imageio.v3 as iio

    gif = iio.imread(case / "previews" / "timelapse.gif", index=None)
    assert gif.shape[0] == run.frames == len(render.timelapse_indices(run.frames))
    long = render.timelapse_indices(201)
    assert len(long) == render.GIF_MAX_FRAMES and long[0] == 0 and long[-1] == 200
    assert gif.shape[1:3] == (SMALL[1], SMALL[0])
    sheet = iio.imread(case / "previews" / "contact_sheet.png")
    n = len(render.contact_indices(run.frames))
    assert sheet.shape[:2] == (SMALL[1] * -(-n // 3), SMALL[0] * 3)


def test_vtk_series(case: Path, report: dict[str, Any], run: render.Run) -> None:
    import pyvista as pv

    n = run.position.shape[1]
    for kind in ("particles", "cone", "bonds"):
        entries = ET.parse(case / "vtk" / f"{kind}.pvd").getroot().findall("./Collection/DataSet")
        assert [float(e.get("timestep", "nan")) for e in entries] == pytest.approx(list(run.time_s))
        for i, e in enumerate(entries):
            mesh = pv.read(case / "vtk" / str(e.get("file")))
            if kind == "particles":
                assert mesh.n_points == n
                for name in ("radius", "velocity", "bond_count", "fragment", "height"):
                    assert name in mesh.point_data, name
                assert mesh.point_data["velocity"].shape == (n, 3)
                np.testing.assert_allclose(mesh.point_data["height"], run.position[i][:, 2])
                np.testing.assert_array_equal(mesh.point_data["bond_count"], run.bond_count[i])
            elif kind == "cone":
                assert mesh.n_points == run.cone0.n_points
            else:
                assert mesh.n_cells == len(run.pairs) - run.broken_by(i).sum()
    with zipfile.ZipFile(case / "vtk.zip") as z:
        names = set(z.namelist())
    assert names == {f"vtk/{p.name}" for p in (case / "vtk").iterdir()}
    assert {"vtk/particles.pvd", "vtk/particles_0000.vtp", f"vtk/cone_{run.frames - 1:04d}.vtp"} <= names


def test_failures_are_reported_not_raised(
    tmp_path: Path, case: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = render.render_case(tmp_path / "missing")
    assert out["written"] == [] and set(out["failed"]) == {"load"}
    assert "results.h5" in out["failed"]["load"]

    partial = tmp_path / "partial"
    partial.mkdir()
    for name in ("results.h5", "cone.stl"):
        shutil.copy2(case / name, partial / name)

    def broken(*_: Any, **__: Any) -> Any:
        raise RuntimeError("no GIF today")

    monkeypatch.setattr(render, "write_timelapse", broken)
    out = render.render_case(partial, frames=[0], size=SMALL, tile_size=SMALL, vtk=False)
    assert out["failed"] == {"previews/timelapse.gif": "RuntimeError: no GIF today"}
    assert "previews/oblique_height_0000.png" in out["written"]
    assert "previews/contact_sheet.png" in out["written"]


# --- the worker's render task (worker/render.py) ------------------------------------------------------


def test_render_task_is_registered_on_the_worker_app() -> None:
    from worker.app import app
    from worker.render import RENDER_TASK_NAME

    app.loader.import_default_modules()
    assert RENDER_TASK_NAME in app.tasks and "rubble.run_case" in app.tasks


def test_render_task_writes_its_report(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import json

    from jobs.settings import load_settings
    from worker import render as task

    settings = load_settings(data_dir=tmp_path / "data")
    seen: list[Path] = []

    def fake(folder: Path) -> dict[str, Any]:
        seen.append(folder)
        return {"written": ["previews/x.png"], "failed": {"vtk": "OSError: full"}, "wall_s": 0.1}

    monkeypatch.setattr(render, "render_case", fake)
    (settings.cases_dir / "c1").mkdir(parents=True)
    out = task.render_folder_of(settings, "c1")
    assert seen == [settings.cases_dir / "c1"] and out["failed"] == {"vtk": "OSError: full"}
    assert json.loads((settings.cases_dir / "c1" / "render.json").read_text()) == out


def test_enqueue_render_sends_on_the_run_queue(tmp_path: Path) -> None:
    import json

    import redis

    from jobs import local
    from jobs.settings import load_settings
    from worker.render import RENDER_TASK_NAME, enqueue_render

    with local.redis_server() as url:
        settings = load_settings(data_dir=tmp_path / "data", redis_url=url, queue="rubble-render-test")
        task_id = enqueue_render(settings, "c1")
        assert task_id
        r = redis.Redis.from_url(url)
        messages = r.lrange("rubble-render-test", 0, -1)
        assert len(messages) == 1
        msg = json.loads(messages[0])
        assert msg["headers"]["task"] == RENDER_TASK_NAME and msg["headers"]["id"] == task_id
    # no broker: logged and None, never raised
    settings = load_settings(data_dir=tmp_path / "data", redis_url=f"redis://127.0.0.1:{local.free_port()}/0")
    assert enqueue_render(settings, "c1") is None


def test_side_view_is_cut_to_the_cone_reach_on_long_sheets(run: render.Run) -> None:
    import dataclasses

    long = dataclasses.replace(run, position=run.position * np.array([5.0, 1.0, 1.0]))
    c = run.cone0.bounds
    reach = run.cone_at(run.frames - 1).bounds[1] + max(10.0, 2 * (c[1] - c[0]))
    assert long.bounds()[1] > 60 and long.side_bounds()[1] == pytest.approx(reach)
    assert run.side_bounds() == run.bounds()  # the tiny sheet is within reach
    assert non_white(render.frame_image(long, -1, "side", "height", SMALL)).mean() > 0.05
