"""The browser viewer against the real stack: a tiny case submitted from the form runs to 100 %, its
plots and 3D view draw, previews appear, the compare page overlays two cases, the sweep page shows its
grid. Screenshots go to RUBBLE_VIEWER_SHOTS (or a pytest temporary folder)."""

from __future__ import annotations

import json
import struct
import zlib
from pathlib import Path
from typing import Any

from engine.examples import tiny_case as tiny
from engine.field_cases import FIELD_CASES
from engine.results import FINAL_METRIC_LABELS
from jobs import local

from .conftest import WebStack

TIMEOUT_MS = 60_000


def png(width: int, height: int, rgb: tuple[int, int, int]) -> bytes:
    """A plain RGB PNG of one colour (a stand-in for the renderer's previews)."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    row = b"\x00" + bytes(rgb) * width
    raw = zlib.compress(row * height)
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", raw) + chunk(b"IEND", b"")


def shot(page: Any, stack: WebStack, name: str) -> Path:
    path = stack.shots / f"{name}.png"
    page.screenshot(path=str(path), full_page=True)
    return path


def wait_succeeded(stack: WebStack, case_id: str, timeout_s: float = 60) -> dict[str, Any]:
    def done() -> dict[str, Any] | None:
        c: dict[str, Any] = stack.http.get(f"/cases/{case_id}").json()
        assert c["status"] not in ("failed", "cancelled"), c
        return c if c["status"] == "succeeded" else None

    result: dict[str, Any] = local.wait_for(done, timeout_s, f"case {case_id}", every_s=0.3)
    return result


def test_viewer_end_to_end(web_stack: WebStack, page: Any) -> None:
    stack = web_stack
    ui = stack.url + "/ui/"
    # a second case for the compare page, queued behind nothing: it runs while the form is filled
    other = stack.http.post("/cases", json={"spec": tiny(0.6), "name": "web-other"}).json()

    # --- submit from the form: load a spec, see a field error, fix it, see the estimate, queue it
    page.goto(ui + "#/submit")
    page.wait_for_selector("#estimate")  # the default preset's validation report
    # the presets in two groups: the reference's cases, then the field cases
    groups = page.eval_on_selector_all(
        "select[name=preset] optgroup", "els => els.map(e => [e.dataset.kind, e.children.length])"
    )
    assert groups == [["reference", 16], ["field", len(FIELD_CASES)]]
    assert "0.5 m/s" in (page.text_content("select[name=preset] option[value='CB100-F05-V05']") or "")
    # the basic fields first, with units; the rest under "advanced", fixed choices as dropdowns
    basic = page.eval_on_selector_all("#basic .field", "els => els.map(e => e.dataset.field)")
    assert basic[:3] == ["sheet.length_m", "sheet.width_m", "sheet.thickness_m"] and "numerics.dt_s" in basic
    assert "(m)" in (page.text_content("#basic .field[data-field='sheet.length_m'] label") or "")
    criterion = page.locator("#advanced select[data-path='bonds.criterion'] option").all_text_contents()
    assert criterion == ["abs", "tension"]
    assert page.locator("#advanced select[data-path='numerics.break_test']").count() == 1
    help_text = page.text_content("#basic .field[data-field='bonds.sigma_max_pa'] .help") or ""
    assert "strength" in help_text.lower()  # the field's description from the spec's JSON Schema
    # a misspelt field in a pasted spec: "did you mean"
    typo = tiny(1.2)
    typo["sheet"]["lenght_m"] = typo["sheet"].pop("length_m")
    page.fill("textarea[name=spec-json]", json.dumps(typo))
    page.click("#load-spec")
    page.wait_for_selector("#advanced[open] .field.err[data-field='sheet.lenght_m']")
    hint = page.text_content(".field.err[data-field='sheet.lenght_m'] .msg") or ""
    assert "did you mean length_m?" in hint
    page.fill("textarea[name=spec-json]", json.dumps(tiny(1.2)))
    page.click("#load-spec")
    page.fill("input[name=name]", "web-form")
    page.wait_for_function("() => !document.querySelector('#submit').disabled")
    page.fill("input[data-path='sheet.length_m']", "-3")
    page.wait_for_selector(".field.err[data-field='sheet.length_m'] .msg:not(:empty)")
    assert page.is_disabled("#submit")
    # the estimate stays in view while a field is invalid, marked as the last valid one
    page.wait_for_selector("#estimate #estimate-stale")
    shot(page, stack, "submit-invalid")
    page.fill("input[data-path='sheet.length_m']", "14")
    page.wait_for_function(
        "() => !document.querySelector('#submit').disabled && !document.querySelector('.field.err')"
    )
    est = page.text_content("#estimate")
    assert est is not None and "149" in est  # the tiny case's particles
    # the time step and its bounds: the tiny case's dt 1e-4 s against bonds and contacts' 2.59e-4 s
    steps = page.text_content("#timestep")
    assert steps is not None and "bonds_and_contacts (governs)" in steps and "2.59e-4" in steps
    assert "bond_breaks (sets auto)" in steps and "2.55e-5" in steps  # the accuracy limit auto keeps to
    shot(page, stack, "submit")
    page.click("#submit")
    page.wait_for_url("**#/case/*")
    # a two-point sweep queued behind it, for the sweep page at the end
    sw = stack.http.post(
        "/sweeps",
        json={"name": "web-sweep", "base": {"spec": tiny(0.3)}, "grid": {"cone.slope_deg": [45, 52]}},
    ).json()
    case_id = page.url.rsplit("/", 1)[1]
    c = stack.http.get(f"/cases/{case_id}").json()
    assert c["name"] == "web-form" and c["spec"]["numerics"]["duration_s"] == 1.2

    # --- the case page follows it live to 100 %, then draws the plots and the 3D frame
    page.wait_for_selector("#case-head [data-status=running], #case-head [data-status=succeeded]")
    at_100 = "() => document.querySelector('#pct')?.textContent === '100 %'"
    page.wait_for_function(at_100, timeout=TIMEOUT_MS)
    page.wait_for_selector("#case-head [data-status=succeeded]", timeout=TIMEOUT_MS)
    page.wait_for_selector("#plots .plot canvas", timeout=TIMEOUT_MS)
    metrics = page.eval_on_selector_all(
        "#plots .plot", "els => els.map(e => [e.dataset.metric, +e.dataset.points])"
    )
    assert {m for m, _ in metrics} >= {"z_max", "z_min", "sum_abs_dz", "broken_bonds", "force_x"}
    assert all(n > 50 for _, n in metrics), metrics  # force_interval 0.01 s over 1.2 s
    # loads, pile profile and events of the finished case
    page.wait_for_selector("#analysis .plot[data-plot=pile-profile] canvas", timeout=TIMEOUT_MS)
    loads = page.text_content("#loads-table")
    assert loads is not None and "horizontal load, N (simulated)" in loads and "vertical load, N" in loads
    assert "ride-up height, m" in loads and "rubble volume" in loads and "peak of the 1 s mean" in loads
    assert page.eval_on_selector("#analysis .plot[data-plot=pile-profile]", "e => +e.dataset.points") == 24
    # ride-up (m) and porosity (-) on plots of their own
    assert page.locator("#analysis .plot[data-plot=ride-up]").count() == 1
    assert page.locator("#analysis .plot[data-plot=porosity]").count() == 1
    # a plot with nothing to draw says why instead of showing empty axes (the tiny case has no pile)
    porosity = page.locator("#analysis .plot[data-plot=porosity]")
    assert porosity.locator("canvas").count() == 0 and "no pile yet" in porosity.inner_text()
    assert "Formation events" in (page.text_content("#events") or "")
    final = page.text_content("#final-metrics") or ""
    assert "z_max (m):" in final and "peak F_x (N):" in final and "_m " not in final  # labelled, with units
    page.wait_for_selector("canvas#view3d[data-frame]", timeout=TIMEOUT_MS)
    drawn = page.evaluate("() => window.rubbleView.nonBackgroundFraction()")
    assert drawn > 0.02, drawn
    # the 3D view opens on the last frame, with a colour legend (units) and the ruler's length
    n_frames = stack.http.get(f"/cases/{case_id}/frames").json()["count"]
    assert page.get_attribute("canvas#view3d", "data-frame") == str(n_frames - 1)
    legend = page.text_content("#legend3d") or ""
    assert "above the waterline" in legend and " m" in legend and "white ruler:" in legend
    page.select_option("#colour-mode", "bonds")
    page.wait_for_function("() => document.querySelector('#legend3d').textContent.includes('intact bonds')")
    assert "of 6 in the intact sheet" in (page.text_content("#legend3d") or "")  # one layer: 6, not 12
    shot(page, stack, "case-3d")
    page.select_option("#colour-mode", "fragment")
    page.fill("#frame-slider", "0")
    page.wait_for_function("() => document.querySelector('canvas#view3d').dataset.frame === '0'")
    assert page.evaluate("() => window.rubbleView.nonBackgroundFraction()") > 0.02
    assert page.title() == "rubble · web-form"
    # the downloads say what each file is
    files = page.text_content("#download-list") or ""
    assert "results.h5" in files and "everything the run produced" in files and "the LIGGGHTS deck" in files
    page.wait_for_selector("#no-previews")
    log = page.text_content("#log")
    assert log is not None and "Loop time" in log
    assert page.locator("#downloads a", has_text="results.h5").count() == 1
    shot(page, stack, "case")

    # previews the renderer writes later (previews/VIEW_COLOUR_K.png, contact_sheet.png) appear, with a
    # series picker and a frame slider
    prev = stack.settings.cases_dir / case_id / "previews"
    prev.mkdir()
    for k, colour in enumerate([(200, 40, 40), (40, 160, 60), (40, 60, 200)]):
        (prev / f"oblique_height_{k:04d}.png").write_bytes(png(64, 48, colour))
    for k in range(2):
        (prev / f"top_fragment_{k:04d}.png").write_bytes(png(64, 48, (90, 90, 90)))
    (prev / "contact_sheet.png").write_bytes(png(128, 48, (250, 200, 0)))
    (prev / "notes.txt").write_text("not an image")
    listed = stack.http.get(f"/cases/{case_id}/previews").json()["items"]
    assert sorted(a["name"] for a in listed)[0] == "contact_sheet.png" and len(listed) == 6
    assert stack.http.get(listed[0]["href"].removeprefix("/api/v1")).content.startswith(b"\x89PNG")
    assert stack.http.get(f"/cases/{case_id}/previews/notes.txt").status_code == 404
    assert stack.http.get(f"/cases/{case_id}/previews/..%2Fresults.h5").status_code == 404
    page.reload()
    page.wait_for_selector("#preview-slider")
    assert page.get_attribute("#preview-slider", "max") == "2"
    # opened on the last frame
    src = page.get_attribute("#preview-img", "src")
    assert src is not None and src.endswith("/previews/oblique_height_0002.png")
    page.fill("#preview-slider", "0")
    src = page.get_attribute("#preview-img", "src")
    assert src is not None and src.endswith("/previews/oblique_height_0000.png")
    page.wait_for_function("() => document.querySelector('#preview-img').naturalWidth === 64")
    page.select_option("#preview-series", "top_fragment")
    assert page.get_attribute("#preview-slider", "max") == "1"
    page.wait_for_selector("img.still[alt='contact_sheet.png']")
    page.locator("#previews").screenshot(path=str(stack.shots / "previews.png"))

    # --- the cases list: both cases, 100 %, metrics, the status filter
    wait_succeeded(stack, other["id"])
    page.goto(ui + "#/cases?status=succeeded")
    page.wait_for_selector(f"tr[data-id='{case_id}'][data-status=succeeded]")
    page.wait_for_selector(f"tr[data-id='{other['id']}']")
    assert page.get_attribute(f"tr[data-id='{case_id}'] .bar", "data-pct") == "100"
    # the metric columns are headed by the engine's labels (GET /final-metrics)
    heads = page.locator("table#cases thead th").all_text_contents()
    assert heads[6:11] == [
        FINAL_METRIC_LABELS[k]
        for k in ("z_max_m", "z_min_m", "sum_abs_dz_m", "broken_bonds", "peak_force_x_n")
    ]
    shot(page, stack, "cases")

    # --- compare: pick both from the list, overlay
    page.check(f"tr[data-id='{case_id}'] input.pick")
    page.check(f"tr[data-id='{other['id']}'] input.pick")
    page.click("#compare-selected")
    page.wait_for_selector("#legend a >> nth=1")
    page.wait_for_selector("#plots .plot canvas")
    series = page.eval_on_selector_all(
        "#plots .plot[data-metric=z_max] .u-legend .u-series", "els => els.length"
    )
    assert series == 2  # the two cases, no empty "t (s): --" row
    # and how their specs differ, side by side: here only the simulated time
    row = page.locator("#spec-diff-table tr[data-path='numerics.duration_s'] td").all_text_contents()
    assert row == ["numerics.duration_s", "1.2", "0.6"], row
    assert page.locator("#spec-diff-table tbody tr").count() == 1
    shot(page, stack, "compare")

    # --- sweeps: the list (no id to paste), then the grid with each point's status and metric
    listed = stack.http.get("/sweeps").json()
    assert listed["total"] == 1 and listed["items"][0]["id"] == sw["id"] and listed["items"][0]["total"] == 2
    page.goto(ui + "#/sweep")
    page.wait_for_selector(f"#sweeps tr[data-sweep='{sw['id']}'] a")
    shot(page, stack, "sweep-list")
    page.click(f"#sweeps tr[data-sweep='{sw['id']}'] a")
    page.wait_for_selector(".sweepgrid td.cell")
    assert page.url.endswith(f"#/sweep/{sw['id']}")
    for p in sw["points"]:
        wait_succeeded(stack, p["case_id"])
    page.wait_for_function(
        "() => document.querySelectorAll('.sweepgrid td.cell[data-status=succeeded] b').length === 2",
        timeout=TIMEOUT_MS,
    )
    # the metric against the swept parameter: both points plotted, the value with its unit in each cell
    page.wait_for_function(
        "() => document.querySelector('#sweep-plot .plot[data-plot=sweep]')?.dataset.points === '2'",
        timeout=TIMEOUT_MS,
    )
    assert page.locator("#sweep-against option").all_text_contents() == ["cone.slope_deg"]
    assert page.locator(".sweepgrid td.cell[data-status=succeeded] .value").first.inner_text().endswith(" m")
    shot(page, stack, "sweep")
    assert not page.errors, page.errors


def test_frames_endpoint(web_stack: WebStack) -> None:
    stack = web_stack
    done = stack.http.get("/cases", params={"status": "succeeded"}).json()["items"]
    done = [c for c in done if c["final_metrics"]["time_s"] >= 0.5]  # two frames or more
    c = done[0] if done else stack.http.post("/cases", json={"spec": tiny(0.5), "name": "web-frames"}).json()
    wait_succeeded(stack, c["id"])
    frames = stack.http.get(f"/cases/{c['id']}/frames").json()
    assert frames["count"] == len(frames["time_s"]) >= 2 and frames["particles"] == 149
    last = stack.http.get(f"/cases/{c['id']}/frames/-1").json()
    assert last["index"] == frames["count"] - 1 and last["time_s"] == frames["time_s"][-1]
    assert len(last["position_m"]) == 3 * 149 and len(last["radius_m"]) == 149
    assert len(last["bond_count"]) == len(last["fragment"]) == 149 and max(last["bond_count"]) <= 12
    assert last["cone"]["waterline_diameter_m"] == 4 and len(last["cone"]["position_m"]) == 3
    r = stack.http.get(f"/cases/{c['id']}/frames/99")
    assert r.status_code == 404 and r.headers["content-type"].startswith("application/problem+json")
    assert stack.http.get("/cases/nope/frames").status_code == 404
    # the viewer and its libraries are served, / redirects to it
    with _client(stack.url) as h:
        assert h.get("/").headers["location"] == "/ui/"
        assert "importmap" in h.get("/ui/").text
        assert h.get("/ui/node_modules/three/build/three.module.js").status_code == 200
        assert h.get("/ui/node_modules/uplot/dist/uPlot.esm.js").status_code == 200


def _client(url: str) -> Any:
    import httpx

    return httpx.Client(base_url=url, follow_redirects=False, timeout=10)


def test_missing_libraries_are_explained(web_stack: WebStack, page: Any) -> None:
    page.route("**/node_modules/**", lambda route: route.abort())
    page.goto(web_stack.url + "/ui/#/cases")
    page.wait_for_selector("#app .error", timeout=10_000)
    text = page.text_content("#app .error")
    assert text is not None and "npm ci" in text
