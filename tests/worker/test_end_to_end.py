"""End to end over HTTP: the API, Redis and real prefork Celery workers running the tiny case in LIGGGHTS."""

from __future__ import annotations

import io
import json
import time
from pathlib import Path
from typing import Any

import h5py
import httpx
import pytest

from engine.examples import tiny_case as tiny
from jobs.local import wait_for
from jobs.procs import processes_in

pytestmark = pytest.mark.timeout(240)


def case(http: httpx.Client, case_id: str) -> dict[str, Any]:
    r = http.get(f"/cases/{case_id}")
    r.raise_for_status()
    out: dict[str, Any] = r.json()
    return out


def wait_until(http: httpx.Client, case_id: str, cond: Any, timeout_s: float, what: str) -> dict[str, Any]:
    def check() -> dict[str, Any] | None:
        c = case(http, case_id)
        return c if cond(c) else None

    out: dict[str, Any] = wait_for(check, timeout_s, what, 0.2)
    return out


def follow(http: httpx.Client, case_id: str) -> list[tuple[str, dict[str, Any]]]:
    """Every server-sent event of a case until its `end` event."""
    events = []
    with http.stream("GET", f"/cases/{case_id}/events", params={"interval": 0.2}, timeout=120) as r:
        assert r.status_code == 200 and r.headers["content-type"].startswith("text/event-stream")
        name, data = "message", []
        for line in r.iter_lines():
            if line.startswith("event:"):
                name = line[6:].strip()
            elif line.startswith("data:"):
                data.append(line[5:].strip())
            elif line == "" and data:
                events.append((name, json.loads("\n".join(data))))
                name, data = "message", []
                if events[-1][0] == "end":
                    break
    return events


def test_tiny_case_runs_and_serves_metrics_and_hdf5(stack: Any) -> None:
    http = stack.http
    r = http.post("/cases", json={"spec": tiny(1.0)})
    assert r.status_code == 202, r.text
    cid = r.json()["id"]
    events = follow(http, cid)
    assert events[-1][0] == "end"
    final = case(http, cid)
    assert final["status"] == "succeeded", final
    statuses = [e[1]["status"] for e in events]
    assert "running" in statuses or "queued" in statuses
    assert final["attempts"] == 1 and final["worker"] and final["progress"]["fraction"] == 1.0
    assert final["started_at"] <= final["finished_at"]
    assert final["final_metrics"]["time_s"] == pytest.approx(1.0, abs=0.02)

    m = http.get(f"/cases/{cid}/metrics").json()
    assert set(m["series"]) >= {
        "time",
        "z_max",
        "z_min",
        "sum_abs_dz",
        "broken_bonds",
        "force_x",
        "force_y",
        "force_z",
    }
    assert len(m["series"]["time"]) >= 99 and m["units"]["z_max"] == "m"
    csv = http.get(f"/cases/{cid}/metrics", params={"format": "csv"})
    assert csv.headers["content-type"].startswith("text/csv")
    lines = csv.text.splitlines()
    assert lines[0].startswith("time (s),") and len(lines) == len(m["series"]["time"]) + 1

    an = http.get(f"/cases/{cid}/analysis").json()
    assert an["loads"]["first_contact_s"] > 0 and an["loads"]["horizontal"]["peak_n"] != 0
    assert len(an["pile"]["sector_deg"]) == len(an["pile"]["height_profile_last"]) == 24
    assert len(an["slabs"]["count"]) == len(an["pile"]["time_s"]) and isinstance(an["events"], list)

    items = http.get(f"/cases/{cid}/artifacts").json()["items"]
    names = {a["name"] for a in items}
    said = {a["name"]: a["description"] for a in items}  # each file says what it is
    assert "HDF5" in said["results.h5"] and "deck" in said["in.case"] and "log" in said["log.in.case"]
    assert {"results.h5", "in.case", "log.in.case", "cone.stl", "spec.json"} <= names
    h5 = http.get(f"/cases/{cid}/artifacts/results.h5")
    assert h5.status_code == 200 and h5.headers["content-type"] == "application/x-hdf5"
    with h5py.File(io.BytesIO(h5.content), "r") as f:
        assert f.attrs["particles"] == 149 and len(f["metrics/time"]) == len(m["series"]["time"])
    head = http.get(f"/cases/{cid}/artifacts/results.h5", headers={"Range": "bytes=0-7"})
    assert head.status_code == 206 and head.content == b"\x89HDF\r\n\x1a\n"
    assert (
        http.get(
            f"/cases/{cid}/artifacts/results.h5", headers={"If-None-Match": h5.headers["etag"]}
        ).status_code
        == 304
    )
    assert "LIGGGHTS" in http.get(f"/cases/{cid}/artifacts/log").text

    dup = http.post("/cases", json={"spec": {**tiny(1.0), "name": "same-physics"}})
    assert dup.status_code == 200 and dup.json()["cached"] and dup.json()["id"] == cid


def test_cancel_mid_run_ends_the_solver(stack: Any) -> None:
    http = stack.http
    cid = http.post("/cases", json={"spec": tiny(20.0)}).json()["id"]
    wait_until(
        http, cid, lambda c: c["status"] == "running" and c["progress"]["fraction"] > 0.02, 60, "progress"
    )
    folder = stack.settings.cases_dir / cid
    assert processes_in(folder), "the solver should be running in the case folder"
    t0 = time.monotonic()
    r = http.post(f"/cases/{cid}/cancel")
    assert r.status_code == 202
    done = wait_until(http, cid, lambda c: c["status"] != "running", 20, "the cancel")
    assert done["status"] == "cancelled", done
    assert time.monotonic() - t0 < 15
    wait_for(lambda: not processes_in(folder), 10, "no solver process left")
    assert (folder / "log.in.case").is_file()


def test_worker_killed_mid_run_is_resumed_from_its_checkpoint(stack: Any) -> None:
    http = stack.http
    # 20 s simulated (about 15 s of wall here): the run must still be going once its first checkpoint
    # (1 s of wall) is written and a third is done; at 5 s a quiet, fast host could finish the run
    # between two polls of that state
    spec = tiny(20.0, checkpoint_wall_s=1.0)
    cid = http.post("/cases", json={"spec": spec}).json()["id"]
    folder = stack.settings.cases_dir / cid
    running = wait_until(
        http,
        cid,
        lambda c: (
            c["status"] == "running"
            and c["progress"]["fraction"] > 0.3
            and (folder / "checkpoint.restart").is_file()
        ),
        90,
        "a checkpoint",
    )
    victim = next(w for w in stack.workers if w.name == running["worker"])
    victim.kill()  # SIGKILL to the worker's main process and its pool child; the solver is in another session
    stack.workers.remove(victim)
    stack.start_worker(f"{victim.name.split('@')[0]}b")  # keep two workers for the other tests
    done = wait_until(
        http, cid, lambda c: c["status"] in ("succeeded", "failed", "cancelled"), 120, "the resumed run"
    )
    assert done["status"] == "succeeded", done
    assert done["attempts"] == 2 and done["worker"] != running["worker"]
    assert f"worker {running['worker']} lost" in done["note"] and "resum" in done["note"]
    assert (folder / "in.resume.1").is_file()
    assert done["final_metrics"]["time_s"] == pytest.approx(20.0, abs=0.02)
    assert not processes_in(folder)


def test_sweep_of_four_tiny_cases_completes(stack: Any) -> None:
    http = stack.http
    body = {
        "name": "four",
        "base": {"spec": tiny(0.5)},
        "grid": {"bonds.sigma_max_pa": [7e4, 8e4], "bonds.enabled": [True, False]},
    }
    r = http.post("/sweeps", json=body)
    assert r.status_code == 202, r.text
    sid = r.json()["id"]
    sw = wait_for(lambda: (s := http.get(f"/sweeps/{sid}").json())["done"] and s, 150, "the sweep", 0.5)
    assert sw["counts"]["succeeded"] == 4, sw
    assert sw["fraction"] == 1.0 and sw["eta_s"] is None
    for p in sw["points"]:
        c = case(http, p["case_id"])
        assert c["spec"]["bonds"]["enabled"] == p["point"]["bonds.enabled"]
        assert (c["final_metrics"]["broken_bonds"] == 0) or p["point"]["bonds.enabled"]


def test_health_sees_the_workers(stack: Any) -> None:
    h = stack.http.get("/health").json()
    assert h["status"] == "ok" and h["database"] == "ok" and h["broker"] == "ok"
    assert {w.name for w in stack.workers} <= set(h["workers"])


def test_a_case_whose_cone_reaches_the_far_wall_succeeds_with_a_note(stack: Any) -> None:
    # issue 22: a 4 m sheet and 20 s asked for; the cone reaches the far end at 4.57 s and the run ends
    # there, as a success whose note says so (not a "numerical instability")
    spec = tiny(20.0)
    spec["sheet"]["length_m"] = 4
    r = stack.http.post("/cases:validate", json={"spec": spec})
    assert r.status_code == 200, r.text
    warning = [i for i in r.json()["warnings"] if i["field"] == "numerics.duration_s"]
    assert warning and "the run will end there" in warning[0]["message"]
    cid = stack.http.post("/cases", json={"spec": spec}).json()["id"]
    done = wait_until(stack.http, cid, lambda c: c["status"] in ("succeeded", "failed"), 150, "the case")
    assert done["status"] == "succeeded", done
    assert "the cone reached the far end of the sheet at t = 4.566 s" in done["note"], done["note"]
    assert done["attempts"] == 1
    assert done["final_metrics"]["time_s"] == pytest.approx(4.5663, abs=1e-3)
    assert done["progress"]["sim_time_s"] == pytest.approx(4.5663, abs=1e-3)


def test_a_case_queued_behind_a_render_is_not_taken_for_lost(tmp_path: Path, redis_url: str) -> None:
    """One worker: case A succeeds and queues its render; B, submitted then, waits behind the render.
    B's message must stay in the queue while the render runs, not be taken early by the busy worker and
    then look lost to the reaper (stale_after_s is 4 s here; a render that takes longer showed it); and
    once taken, the seconds a fresh pool process takes to claim it must not make it look lost either
    (the reaper asks the live workers first: tests/faults)."""
    from tests.worker.conftest import make_stack

    stacks = make_stack(tmp_path / "data", redis_url, None, ["solo"])
    st = next(stacks)
    try:
        a = st.http.post("/cases", json={"spec": tiny(0.3)}).json()["id"]
        wait_until(st.http, a, lambda c: c["status"] == "succeeded", 120, "case A")
        b = st.http.post("/cases", json={"spec": tiny(0.31)}).json()["id"]
        done = wait_until(st.http, b, lambda c: c["status"] == "succeeded", 180, "case B, after A's render")
        wait_for((st.settings.cases_dir / a / "render.json").is_file, 60, "A's render")
        assert "lost its task message" not in (done["note"] or ""), done["note"]
        assert done["attempts"] == 1
    finally:
        stacks.close()
