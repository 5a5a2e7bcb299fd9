"""The Slurm executor: a case's solver runs as a Slurm batch job (``RUBBLE_EXECUTOR=slurm``).

The worker runs the engine as it does locally (progress, heartbeat, cancel, guards, checkpoints, the
results file); only the launcher differs. Instead of ``mpirun -np R``, the engine starts
``python -m jobs.slurm run --ntasks R ... -- DRIVER ARGS`` (:func:`launcher`), which is :func:`main`:

1. An earlier attempt's job still active in the case folder (its worker was lost) is cancelled.
2. ``slurm-job.sh`` is written into the case folder and submitted with ``sbatch``: the folder as working
   directory, R tasks, partition, account, nodes and a time limit from the settings and the case's
   budget, ``--no-requeue`` (a node failure ends the job; the worker resumes the case from its checkpoint
   under a new attempt token, rather than Slurm starting the deck over). The job runs ``mpirun`` (OpenMPI
   takes its tasks from the allocation). The job is recorded in ``slurm_job.json``.
3. The job is followed with ``scontrol show job`` every ``--poll-s``; its output file
   ``slurm-JOBID.out`` is copied to stdout as it grows, so the engine reads the progress lines there.
4. SIGTERM (a cancel, the worker's shutdown, the reaper) cancels the job with ``scancel`` and waits until
   it has ended.
5. The exit code is the job's. A job that the scheduler ended prints one ``RUBBLE_LAUNCHER_ERROR:`` line
   (engine.native's launcher contract): for a node failure, preemption or a failed boot it exits with
   ``LAUNCHER_LOST_RUN`` (the worker resumes the case); cancelled outside rubble, past its time limit or
   out of memory, with 1 (the case fails with that line).

Why by hand rather than PSI/J (psij-python, considered): what rubble needs is the exact Slurm job state
(NODE_FAIL vs TIMEOUT vs a cancel from outside decides between resuming and failing, and the reason is
what the user reads), the job's output streamed from the case folder while it runs (the progress lines),
and a cancel that returns only when the job is gone. PSI/J's Slurm executor folds the ended states into
FAILED or CANCELED with a message, writes the output into its own script folder, and polls on a
background thread of its own; wrapping those back into what rubble's lifecycle already does would
take about as much code as the three commands ``sbatch``, ``scontrol`` and ``scancel`` below, and four
more dependencies.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import shlex
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import IO

from engine.native import LAUNCHER_LOST_RUN
from jobs.settings import Settings

RECORD = "slurm_job.json"
SCRIPT = "slurm-job.sh"
ACTIVE_STATES = {"PENDING", "CONFIGURING", "RUNNING", "COMPLETING", "SUSPENDED", "REQUEUED", "RESIZING"}
RESUMABLE_STATES = {"NODE_FAIL", "PREEMPTED", "BOOT_FAIL"}
"""Ended states that are not the case's doing: the case resumes from its checkpoint."""

_PAIR = re.compile(r"(\w+)=(\S*)")


class SlurmError(RuntimeError):
    """A Slurm command failed; the message is one line."""


@dataclass(frozen=True)
class JobInfo:
    """What ``scontrol show job`` says of a job."""

    job_id: str
    state: str
    reason: str
    exit_code: int
    signal: int
    nodes: str
    time_limit: str
    run_time: str

    @property
    def active(self) -> bool:
        return self.state in ACTIVE_STATES


def _run(cmd: list[str], timeout_s: float = 30.0) -> subprocess.CompletedProcess[str]:
    try:
        return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s)
    except FileNotFoundError:
        raise SlurmError(f"{cmd[0]} not found: install Slurm's client commands (slurm-client)") from None
    except subprocess.TimeoutExpired:
        raise SlurmError(f"{shlex.join(cmd)} did not answer within {timeout_s:g} s") from None


def job_info(job_id: str) -> JobInfo | None:
    """The job's state, or None when Slurm no longer knows it (ended longer ago than MinJobAge)."""
    out = _run(["scontrol", "show", "job", "-o", job_id])
    if out.returncode != 0:
        if "Invalid job id" in out.stderr:
            return None
        raise SlurmError(f"scontrol show job {job_id}: {out.stderr.strip() or out.stdout.strip()}")
    fields = dict(_PAIR.findall(out.stdout))
    code, _, sig = fields.get("ExitCode", "0:0").partition(":")
    return JobInfo(
        job_id=job_id,
        state=fields.get("JobState", "UNKNOWN"),
        reason=fields.get("Reason", ""),
        exit_code=int(code or 0),
        signal=int(sig or 0),
        nodes=fields.get("NodeList", ""),
        time_limit=fields.get("TimeLimit", ""),
        run_time=fields.get("RunTime", ""),
    )


def cancel(job_id: str) -> None:
    out = _run(["scancel", job_id])
    if out.returncode != 0 and "Invalid job id" not in out.stderr:
        raise SlurmError(f"scancel {job_id}: {out.stderr.strip()}")


def recorded_job(folder: Path) -> str | None:
    """The id of the job last submitted for the case in ``folder``, if any."""
    try:
        return str(json.loads((folder / RECORD).read_text())["job_id"])
    except (OSError, ValueError, KeyError):
        return None


def cancel_recorded(folder: Path, wait_s: float = 30.0) -> str | None:
    """Cancel the case's recorded job if it is still active and wait (up to ``wait_s``) until it has
    ended; returns its id when there was one to cancel."""
    job_id = recorded_job(folder)
    if job_id is None:
        return None
    try:
        info = job_info(job_id)
        if info is None or not info.active:
            return None
        cancel(job_id)
        wait_ended(job_id, wait_s)
    except SlurmError:
        return None  # Slurm is gone too: nothing this host can end
    return job_id


def wait_ended(job_id: str, timeout_s: float, every_s: float = 0.5) -> JobInfo | None:
    end = time.monotonic() + timeout_s
    while True:
        info = job_info(job_id)
        if info is None or not info.active or time.monotonic() > end:
            return info
        time.sleep(every_s)


def launcher(settings: Settings, case_id: str, time_limit_s: float | None) -> list[str]:
    """The command prefix the engine runs the driver under (``{ranks}``: the case's rank count)."""
    cmd = [
        sys.executable,
        "-m",
        "jobs.slurm",
        "run",
        "--ntasks",
        "{ranks}",
        "--job-name",
        f"rubble-{case_id}",
    ]
    cmd += ["--poll-s", f"{settings.slurm_poll_s:g}"]
    if time_limit_s:
        cmd += ["--time-min", str(max(1, math.ceil(time_limit_s / 60.0)))]
    if settings.slurm_partition:
        cmd += ["--partition", settings.slurm_partition]
    if settings.slurm_account:
        cmd += ["--account", settings.slurm_account]
    if settings.slurm_nodes:
        cmd += ["--nodes", str(settings.slurm_nodes)]
    for extra in shlex.split(settings.slurm_sbatch_args):
        cmd += [f"--sbatch-arg={extra}"]
    return [*cmd, "--"]


def batch_script(args: argparse.Namespace, command: list[str]) -> str:
    """The job script: #SBATCH lines from ``args``, then the solver under mpirun."""
    lines = ["#!/bin/bash", f"#SBATCH --job-name={args.job_name}", f"#SBATCH --ntasks={args.ntasks}"]
    lines += ["#SBATCH --output=slurm-%j.out", "#SBATCH --no-requeue", "#SBATCH --export=ALL"]
    if args.time_min:
        lines.append(f"#SBATCH --time={args.time_min}")
    for flag in ("partition", "account", "nodes"):
        value = getattr(args, flag)
        if value:
            lines.append(f"#SBATCH --{flag}={value}")
    lines += [f"#SBATCH {extra}" for extra in args.sbatch_arg if "\n" not in extra]
    # mpirun takes the allocation's tasks and hosts from Slurm's environment
    lines += ["", f'exec mpirun -np "$SLURM_NTASKS" {shlex.join(command)}', ""]
    return "\n".join(lines)


def submit(folder: Path, script: str) -> str:
    (folder / SCRIPT).write_text(script)
    out = _run(["sbatch", "--parsable", f"--chdir={folder}", str(folder / SCRIPT)])
    if out.returncode != 0:
        raise SlurmError(f"sbatch refused the job: {out.stderr.strip() or out.stdout.strip()}")
    job_id = out.stdout.strip().split(";")[0]
    record = {"job_id": job_id, "submitted_at": datetime.now(UTC).isoformat(timespec="seconds")}
    (folder / RECORD).write_text(json.dumps(record) + "\n")
    return job_id


class _Out:
    """The wrapper's stdout; ``closed`` once the reader (the engine, the worker) has gone away."""

    closed = False

    @classmethod
    def say(cls, line: str) -> None:
        if cls.closed:
            return
        try:
            print(line, flush=True)
        except (BrokenPipeError, OSError):
            cls.closed = True


class _Tail:
    """Copies a growing file to stdout, whole lines at a time."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.file: IO[str] | None = None
        self.rest = ""

    def pump(self, final: bool = False) -> None:
        if self.file is None:
            if not self.path.is_file():
                return
            self.file = self.path.open(errors="replace")
        lines = (self.rest + self.file.read()).split("\n")
        self.rest = lines.pop()  # a line not yet ended (empty after a newline)
        if final and self.rest:
            lines.append(self.rest)
        for line in lines:
            _Out.say(line)


def ended_message(info: JobInfo | None, job_id: str) -> tuple[int, str | None]:
    """The wrapper's exit code for an ended job, and its RUBBLE_LAUNCHER_ERROR line (None: the job's
    own exit code tells)."""
    if info is None:
        return 1, f"Slurm job {job_id} ended and Slurm no longer knows how (MinJobAge passed)"
    where = f" on {info.nodes}" if info.nodes and info.nodes != "(null)" else ""
    if info.state in RESUMABLE_STATES:
        why = {
            "NODE_FAIL": "its node failed",
            "PREEMPTED": "it was preempted",
            "BOOT_FAIL": "its node did not boot",
        }
        return LAUNCHER_LOST_RUN, f"Slurm job {job_id} ended: {why[info.state]} ({info.state}{where})"
    if info.state == "CANCELLED":
        return 1, (
            f"Slurm job {job_id} was cancelled outside rubble (scancel or an administrator) after "
            f"{info.run_time} running{where}"
        )
    if info.state in ("TIMEOUT", "DEADLINE"):
        return 1, (
            f"Slurm job {job_id} reached its time limit of {info.time_limit} and was ended ({info.state}); "
            "the limit is RUBBLE_BUDGET_FACTOR x the case's estimate"
        )
    if info.state == "OUT_OF_MEMORY":
        return 1, f"Slurm job {job_id} ran out of memory{where} (OUT_OF_MEMORY): ask for more nodes or memory"
    if info.state == "COMPLETED":
        return 0, None
    # FAILED: the solver's own exit code; its log says why
    return (info.exit_code or 1), None


def run(args: argparse.Namespace, command: list[str]) -> int:
    folder = Path.cwd()
    stop = {"asked": False}

    def on_signal(signum: int, _frame: object) -> None:
        stop["asked"] = True

    for sig in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
        signal.signal(sig, on_signal)
    try:
        earlier = cancel_recorded(folder)
        if earlier:
            _Out.say(f"RUBBLE_SLURM cancelled job {earlier} of an earlier attempt, still active")
        job_id = submit(folder, batch_script(args, command))
    except SlurmError as exc:
        _Out.say(f"RUBBLE_LAUNCHER_ERROR: {exc}")
        return 1
    _Out.say(f"RUBBLE_SLURM submitted job {job_id}")
    tail = _Tail(folder / f"slurm-{job_id}.out")
    seen = ""
    info: JobInfo | None = None
    cancelled_by_us = False
    while True:
        # asked to stop, or nobody reads the output any more (the worker died): the job ends with us
        if (stop["asked"] or _Out.closed) and not cancelled_by_us:
            cancelled_by_us = True
            try:
                cancel(job_id)
            except SlurmError as exc:
                _Out.say(f"RUBBLE_SLURM {exc}")
        try:
            info = job_info(job_id)
        except SlurmError as exc:  # slurmctld busy or restarting: ask again
            _Out.say(f"RUBBLE_SLURM {exc}")
            time.sleep(args.poll_s)
            continue
        tail.pump()
        state = f"{info.state} {info.reason}" if info else "gone"
        if state != seen:
            _Out.say(f"RUBBLE_SLURM job {job_id} {state}")
            seen = state
        if info is None or not info.active:
            break
        time.sleep(args.poll_s)
    tail.pump(final=True)
    if cancelled_by_us:
        return 128 + signal.SIGTERM
    code, message = ended_message(info, job_id)
    if message:
        _Out.say(f"RUBBLE_LAUNCHER_ERROR: {message}")
    return code


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if "--" not in argv:
        print("usage: python -m jobs.slurm run [OPTIONS] -- COMMAND ...", file=sys.stderr)
        return 2
    split = argv.index("--")
    ap = argparse.ArgumentParser(prog="python -m jobs.slurm", description="Run a command as a Slurm job.")
    ap.add_argument("action", choices=["run"])
    ap.add_argument("--ntasks", type=int, required=True)
    ap.add_argument("--job-name", default="rubble")
    ap.add_argument("--time-min", type=int, default=0, help="time limit, minutes (0: the partition's)")
    ap.add_argument("--partition", default="")
    ap.add_argument("--account", default="")
    ap.add_argument("--nodes", default="")
    ap.add_argument("--sbatch-arg", action="append", default=[], help="another #SBATCH option")
    ap.add_argument("--poll-s", type=float, default=1.0)
    args = ap.parse_args(argv[:split])
    command = argv[split + 1 :]
    if not command:
        ap.error("give the command after --")
    return run(args, command)


if __name__ == "__main__":
    raise SystemExit(main())
