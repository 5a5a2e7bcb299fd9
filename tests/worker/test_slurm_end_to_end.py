"""The Slurm executor end to end: the API, Redis, a real Celery worker with ``RUBBLE_EXECUTOR=slurm`` and
a real one-node Slurm cluster; each case runs as a batch job. Cancel, a job cancelled from outside, a
failed node and a killed worker behave as the local executor's do (docs/deploy.md)."""

from __future__ import annotations

import subprocess
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from engine.examples import tiny_case as tiny
from jobs import slurm
from jobs.local import wait_for
from jobs.procs import processes_in

pytestmark = pytest.mark.timeout(300)

ENDED = ("succeeded", "failed", "cancelled")


def wait_until(http: Any, cid: str, cond: Any, timeout_s: float, what: str) -> dict[str, Any]:
    def check() -> dict[str, Any] | None:
        r = http.get(f"/cases/{cid}")
        r.raise_for_status()
        c: dict[str, Any] = r.json()
        return c if cond(c) else None

    found: dict[str, Any] = wait_for(check, timeout_s, what, 0.2)
    return found


@pytest.fixture(scope="module")
def slurm_stack(
    tmp_path_factory: pytest.TempPathFactory, redis_url: str, slurm_cluster: Any, stack_factory: Any
) -> Iterator[Any]:
    data = tmp_path_factory.mktemp("slurm-stack")
    # min_run_wall_s = 1 s: the tiny cases get time limits of seconds (test_slurm_a_job_may_wait...)
    yield from stack_factory(
        data, redis_url, None, ["s1"], executor="slurm", slurm_poll_s=0.2, min_run_wall_s=1.0
    )


def submit(stack: Any, spec: dict[str, Any]) -> tuple[str, Path]:
    r = stack.http.post("/cases", json={"spec": spec})
    assert r.status_code == 202, r.text
    cid = r.json()["id"]
    return cid, stack.settings.cases_dir / cid


def checkpointed(stack: Any, cid: str, folder: Path) -> dict[str, Any]:
    """The case once it runs and has written its first checkpoint."""
    return wait_until(
        stack.http,
        cid,
        lambda c: c["status"] == "running" and (folder / "checkpoint.restart").is_file(),
        120,
        "a checkpoint",
    )


def running_job(stack: Any, cid: str, folder: Path, fraction: float = 0.05) -> tuple[dict[str, Any], str]:
    c = wait_until(
        stack.http,
        cid,
        lambda c: c["status"] == "running" and c["progress"]["fraction"] > fraction,
        120,
        "progress from the job",
    )
    job_id = slurm.recorded_job(folder)
    assert job_id is not None
    info = slurm.job_info(job_id)
    assert info is not None and info.state == "RUNNING"
    return c, job_id


def test_slurm_case_over_the_api_runs_as_a_job_and_succeeds(slurm_stack: Any) -> None:
    cid, folder = submit(slurm_stack, tiny(2.0))
    done = wait_until(slurm_stack.http, cid, lambda c: c["status"] in ENDED, 180, "the case")
    assert done["status"] == "succeeded", done
    assert done["final_metrics"]["time_s"] == pytest.approx(2.0, abs=0.02)
    job_id = slurm.recorded_job(folder)
    assert job_id is not None
    info = slurm.job_info(job_id)
    assert info is not None and info.state == "COMPLETED"
    assert (folder / f"slurm-{job_id}.out").is_file() and (folder / "results.h5").is_file()


def test_slurm_cancel_while_running_leaves_no_process(slurm_stack: Any) -> None:
    cid, folder = submit(slurm_stack, tiny(30.0))
    _, job_id = running_job(slurm_stack, cid, folder)
    assert slurm_stack.http.post(f"/cases/{cid}/cancel").status_code == 202
    done = wait_until(slurm_stack.http, cid, lambda c: c["status"] in ENDED, 60, "the cancel")
    assert done["status"] == "cancelled", done
    info = slurm.job_info(job_id)
    assert info is not None and info.state == "CANCELLED"
    wait_for(lambda: not processes_in(folder), 30, "no process left in the case folder")


def test_slurm_job_cancelled_from_outside_fails_the_case_with_the_reason(slurm_stack: Any) -> None:
    cid, folder = submit(slurm_stack, tiny(30.0))
    _, job_id = running_job(slurm_stack, cid, folder)
    subprocess.run(["scancel", job_id], check=True)
    done = wait_until(slurm_stack.http, cid, lambda c: c["status"] in ENDED, 60, "the case to end")
    assert done["status"] == "failed", done
    assert f"Slurm job {job_id} was cancelled outside rubble" in done["error"]
    assert "\n" not in done["error"]


def test_slurm_failed_node_resumes_the_case_from_its_checkpoint(slurm_stack: Any, slurm_cluster: Any) -> None:
    cid, folder = submit(slurm_stack, tiny(20.0, checkpoint_wall_s=1.0))
    checkpointed(slurm_stack, cid, folder)
    first = slurm.recorded_job(folder)
    node = slurm_cluster.node
    slurm_cluster.scontrol("update", f"nodename={node}", "state=down", "reason=rubble-test")
    try:
        wait_until(slurm_stack.http, cid, lambda c: c["attempts"] == 2, 60, "a second attempt")
    finally:
        slurm_cluster.scontrol("update", f"nodename={node}", "state=resume")
    done = wait_until(slurm_stack.http, cid, lambda c: c["status"] in ENDED, 180, "the resumed case")
    assert done["status"] == "succeeded", done
    assert f"Slurm job {first} ended: its node failed" in done["note"] and "resum" in done["note"]
    assert slurm.recorded_job(folder) != first and (folder / "in.resume.1").is_file()
    assert done["final_metrics"]["time_s"] == pytest.approx(20.0, abs=0.02)


def test_slurm_worker_killed_while_its_job_runs_does_not_lose_the_case(slurm_stack: Any) -> None:
    # 21 s, not the 20 s of the test before: the same physics would be answered from the cache
    cid, folder = submit(slurm_stack, tiny(21.0, checkpoint_wall_s=1.0))
    running = checkpointed(slurm_stack, cid, folder)
    first = slurm.recorded_job(folder)
    victim = next(w for w in slurm_stack.workers if w.name == running["worker"])
    victim.kill()  # the worker's main process and pool child; the launcher and the job are elsewhere
    slurm_stack.workers.remove(victim)
    slurm_stack.start_worker("s2")
    done = wait_until(slurm_stack.http, cid, lambda c: c["status"] in ENDED, 180, "the resumed case")
    assert done["status"] == "succeeded", done
    assert done["attempts"] == 2 and f"worker {running['worker']} lost" in done["note"]
    assert first is not None and slurm.recorded_job(folder) != first
    info = slurm.job_info(first)
    assert info is not None and info.state == "CANCELLED"  # no second copy of the run went on
    assert done["final_metrics"]["time_s"] == pytest.approx(21.0, abs=0.02)
    assert not processes_in(folder)


def test_slurm_a_job_may_wait_in_the_queue_longer_than_the_cases_time_limit(
    slurm_stack: Any, slurm_cluster: Any
) -> None:
    # Celery's limit (the case's limit + 60 s, from when the task starts) would end the task of a job
    # still waiting in Slurm's queue; Slurm's own --time starts with the job
    partition = slurm_cluster.partition
    slurm_cluster.scontrol("update", f"partitionname={partition}", "state=down")
    try:
        cid, folder = submit(slurm_stack, tiny(3.0))
        limit = slurm_stack.http.get(f"/cases/{cid}").json()["estimate"]["time_limit_s"]
        assert limit < 30  # min_run_wall_s = 1: the limit is the tiny case's estimate x the budget
        wait_for(lambda: slurm.recorded_job(folder), 300, "the job submitted")  # a bound, not a speed
        job_id = slurm.recorded_job(folder)
        assert job_id is not None
        time.sleep(limit + 75)  # past Celery's soft and hard limits for this case
        c = slurm_stack.http.get(f"/cases/{cid}").json()
        info = slurm.job_info(job_id)
        assert c["status"] == "running" and info is not None and info.state == "PENDING", (c, info)
    finally:
        slurm_cluster.scontrol("update", f"partitionname={partition}", "state=up")
    done = wait_until(slurm_stack.http, cid, lambda c: c["status"] in ENDED, 120, "the case")
    assert done["status"] == "succeeded", done
