"""The Slurm executor's launcher (jobs/slurm.py) on a real one-node cluster: a command and a tiny case
run as batch jobs; what SIGTERM, a cancel from outside and a failed node do to them."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path
from typing import Any

import pytest

from engine.examples import tiny_case
from engine.native import LAUNCHER_LOST_RUN
from engine.spec import parse_spec
from jobs import slurm
from jobs.local import wait_for
from jobs.procs import processes_in
from jobs.settings import load_settings

pytestmark = pytest.mark.timeout(240)


def start(folder: Path, *command: str, ntasks: int = 1) -> subprocess.Popen[str]:
    """The launcher as the worker builds it and the engine starts it: in the case folder, in a session
    of its own."""
    settings = load_settings(data_dir=folder / "data", executor="slurm", slurm_poll_s=0.2)
    cmd = [part.replace("{ranks}", str(ntasks)) for part in slurm.launcher(settings, "test", None)]
    return subprocess.Popen(
        [*cmd, *command], cwd=folder, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        start_new_session=True,
    )  # fmt: skip


def running_job(folder: Path) -> str:
    def job() -> str | None:
        job_id = slurm.recorded_job(folder)
        info = slurm.job_info(job_id) if job_id else None
        return job_id if info is not None and info.state == "RUNNING" and processes_in(folder) else None

    found: str = wait_for(job, 60, "the job to run", 0.2)
    return found


def test_slurm_runs_a_command_as_a_job_and_streams_its_output(slurm_cluster: Any, tmp_path: Path) -> None:
    proc = start(tmp_path, "sh", "-c", "echo RUBBLE_PROGRESS from-the-job; echo second line", ntasks=2)
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode == 0, out
    assert out.count("RUBBLE_PROGRESS from-the-job") == 2, out  # one per task: mpirun took both
    job_id = json.loads((tmp_path / "slurm_job.json").read_text())["job_id"]
    assert f"RUBBLE_SLURM submitted job {job_id}" in out
    info = slurm.job_info(job_id)
    assert info is not None and info.state == "COMPLETED" and info.exit_code == 0
    script = (tmp_path / "slurm-job.sh").read_text()
    assert "#SBATCH --ntasks=2" in script and "#SBATCH --no-requeue" in script


def test_slurm_job_exit_code_is_the_commands(slurm_cluster: Any, tmp_path: Path) -> None:
    proc = start(tmp_path, "sh", "-c", "exit 3")
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode == 3, out
    assert "RUBBLE_LAUNCHER_ERROR" not in out  # the solver's own failure: its log says why


def test_slurm_sigterm_cancels_the_job_and_leaves_no_process(slurm_cluster: Any, tmp_path: Path) -> None:
    proc = start(tmp_path, "sleep", "120")
    job_id = running_job(tmp_path)
    proc.terminate()
    proc.communicate(timeout=60)
    assert proc.returncode == 143
    info = slurm.job_info(job_id)
    assert info is not None and info.state == "CANCELLED"
    wait_for(lambda: not processes_in(tmp_path), 20, "no process left in the folder")


def test_slurm_job_cancelled_from_outside_fails_with_the_reason(slurm_cluster: Any, tmp_path: Path) -> None:
    proc = start(tmp_path, "sleep", "120")
    job_id = running_job(tmp_path)
    subprocess.run(["scancel", job_id], check=True)
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 1, out
    assert f"RUBBLE_LAUNCHER_ERROR: Slurm job {job_id} was cancelled outside rubble" in out


def test_slurm_failed_node_ends_the_job_as_resumable(slurm_cluster: Any, tmp_path: Path) -> None:
    proc = start(tmp_path, "sleep", "120")
    job_id = running_job(tmp_path)
    node = slurm_cluster.node
    try:
        slurm_cluster.scontrol("update", f"nodename={node}", "state=down", "reason=rubble-test")
        out, _ = proc.communicate(timeout=60)
    finally:
        slurm_cluster.scontrol("update", f"nodename={node}", "state=resume")
        wait_for(lambda: slurm_cluster.node_state().startswith("IDLE"), 60, "the node back", 0.5)
    assert proc.returncode == LAUNCHER_LOST_RUN, out
    assert f"RUBBLE_LAUNCHER_ERROR: Slurm job {job_id} ended: its node failed (NODE_FAIL" in out


def test_slurm_a_new_attempt_cancels_the_job_its_lost_worker_left(slurm_cluster: Any, tmp_path: Path) -> None:
    first = start(tmp_path, "sleep", "120")
    job_id = running_job(tmp_path)
    first.kill()  # the wrapper dies with its worker; the job goes on
    first.wait()
    info = slurm.job_info(job_id)
    assert info is not None and info.state == "RUNNING"
    second = start(tmp_path, "true")
    out, _ = second.communicate(timeout=120)
    assert f"cancelled job {job_id} of an earlier attempt" in out and second.returncode == 0, out
    info = slurm.job_info(job_id)
    assert info is not None and info.state == "CANCELLED"


def test_slurm_engine_runs_the_tiny_case_as_a_job(slurm_cluster: Any, tmp_path: Path) -> None:
    from engine.run import run_case

    settings = load_settings(data_dir=tmp_path / "data", executor="slurm", slurm_poll_s=0.2)
    seen: list[float] = []
    folder = tmp_path / "case"
    summary = run_case(
        parse_spec(tiny_case(2.0)),
        folder,
        on_progress=lambda p: seen.append(p.fraction),
        launcher=slurm.launcher(settings, "tiny", 600.0),
    )
    assert summary.results and Path(summary.results).is_file()
    assert summary.final_metrics["time_s"] == pytest.approx(2.0, abs=0.02)
    assert seen and seen[-1] > 0.5  # the progress lines came through the job's output file
    assert "#SBATCH --time=10" in (folder / "slurm-job.sh").read_text()
    job_id = slurm.recorded_job(folder)
    assert job_id is not None
    info = slurm.job_info(job_id)
    assert info is not None and info.state == "COMPLETED"


def test_slurm_ended_states_read_as_one_line() -> None:
    base = {"job_id": "7", "reason": "None", "exit_code": 0, "signal": 0, "nodes": "n1"}
    timeout = slurm.JobInfo(state="TIMEOUT", time_limit="00:10:00", run_time="00:10:02", **base)  # type: ignore[arg-type]
    code, line = slurm.ended_message(timeout, "7")
    assert code == 1 and line is not None and "time limit of 00:10:00" in line
    preempted = slurm.JobInfo(state="PREEMPTED", time_limit="", run_time="", **base)  # type: ignore[arg-type]
    assert slurm.ended_message(preempted, "7")[0] == LAUNCHER_LOST_RUN
    done = slurm.JobInfo(state="COMPLETED", time_limit="", run_time="", **base)  # type: ignore[arg-type]
    assert slurm.ended_message(done, "7") == (0, None)
    assert slurm.ended_message(None, "7")[0] == 1
