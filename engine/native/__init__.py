"""The native driver ``rubble-liggghts``: build, locate and launch it.

The driver (C++, ``engine/native/src``) runs a LIGGGHTS deck on the stock Debian ``libliggghts`` and adds
Potyondy & Cundall parallel bonds through ``fix external``; see ``src/main.cpp`` for its deck directives.
:func:`launch` starts it under ``mpirun`` in a session of its own, so that a cancel or a timeout ends
mpirun and every rank, and reports the progress lines the driver prints.

Another launcher (``launch(..., launcher=[...])``, e.g. the Slurm executor's ``python -m jobs.slurm
run ...``) is a command prefix; the driver's command line follows it. It must print the driver's output
on its stdout as it comes (the progress lines are read from there), end the driver and everything it
started when it gets SIGTERM, and exit with the driver's exit code. When it lost the run for a reason
of its own (a node failed, the job was preempted), it prints one line ``RUBBLE_LAUNCHER_ERROR: <why>``
and exits with :data:`LAUNCHER_LOST_RUN`: the run may be resumed from its checkpoint. Any other
failure of its own (the job was cancelled from outside, its time limit) it reports with the same line
and exit code 1. The engine knows nothing of the scheduler behind it.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import signal
import subprocess
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from queue import Empty, Queue

SOURCE_DIR = Path(__file__).resolve().parent
REPO_ROOT = SOURCE_DIR.parent.parent
DEFAULT_BUILD_DIR = REPO_ROOT / "build" / "native"
DRIVER_NAME = "rubble-liggghts"

MPI_ENV = {
    # OpenMPI refuses root without these; the machines that run rubble's tests are root-only.
    "OMPI_ALLOW_RUN_AS_ROOT": "1",
    "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1",
    "OMPI_MCA_rmaps_base_oversubscribe": "1",
    # No core binding: OpenMPI binds rank 0 of every mpirun to core 0, so two runs side by side (two
    # workers, a sweep, the tests) shared one core while the other idled. The OS spreads them.
    "OMPI_MCA_hwloc_base_binding_policy": "none",
}

LAUNCHER_LOST_RUN = 75
"""A launcher's exit code for a run lost for a reason of its own (EX_TEMPFAIL): resumable."""

_LAUNCHER_ERROR = re.compile(r"^RUBBLE_LAUNCHER_ERROR: (.*)$", re.MULTILINE)
_PROGRESS = re.compile(r"RUBBLE_PROGRESS step=(\d+) start=(\d+) target=(\d+) time=(\S+) wall=(\S+)")
_ERROR = re.compile(r"^ERROR(?: on proc \d+)?: (.*)$", re.MULTILINE)


class NativeError(RuntimeError):
    """The driver is missing, or a run of it failed; the message is one line that says why."""


def driver_path() -> Path:
    """Path of the driver: $RUBBLE_NATIVE if set, else build/native/rubble-liggghts (built by make setup)."""
    env = os.environ.get("RUBBLE_NATIVE")
    path = Path(env) if env else DEFAULT_BUILD_DIR / DRIVER_NAME
    if not path.is_file():
        raise NativeError(f"native driver not found at {path}: run `make setup` (or rubble build-native)")
    return path


def build(build_dir: Path = DEFAULT_BUILD_DIR, jobs: int = 2) -> Path:
    """Configure and build the driver with CMake; returns its path."""
    build_dir.mkdir(parents=True, exist_ok=True)
    subprocess.run(
        ["cmake", "-S", str(SOURCE_DIR), "-B", str(build_dir), "-DCMAKE_BUILD_TYPE=Release"],
        check=True,
        stdout=subprocess.DEVNULL,
    )
    subprocess.run(
        ["cmake", "--build", str(build_dir), "-j", str(jobs)], check=True, stdout=subprocess.DEVNULL
    )
    return build_dir / DRIVER_NAME


@dataclass
class Progress:
    """One progress report of a running deck: steps, simulated time (s) and wall time (s)."""

    step: int
    start_step: int
    target_step: int
    time_s: float
    wall_s: float

    @property
    def fraction(self) -> float:
        span = self.target_step - self.start_step
        return 1.0 if span <= 0 else (self.step - self.start_step) / span

    @property
    def eta_s(self) -> float | None:
        f = self.fraction
        return None if f <= 0 else self.wall_s * (1.0 - f) / f


@dataclass
class RunResult:
    """What a finished launch left: return code, wall time (s), stdout and the LIGGGHTS log."""

    returncode: int
    wall_s: float
    stdout: str
    log_path: Path
    stopped: bool = False
    progress: list[Progress] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.returncode == 0

    @property
    def resumable(self) -> bool:
        """The launcher lost the run for a reason of its own (a node failed, the job was preempted)."""
        return self.returncode == LAUNCHER_LOST_RUN


def error_reason(text: str) -> str | None:
    """The first LIGGGHTS/driver ERROR line in a log or output, without its source location."""
    m = _ERROR.search(text)
    if not m:
        return None
    return re.sub(r"\s*\(\S+:\d+\)\s*$", "", m.group(1)).strip()


def terminate_session(proc: subprocess.Popen[str], grace_s: float = 5.0) -> None:
    """End a launched solver's whole process session: SIGTERM, then SIGKILL after ``grace_s``."""
    if proc.poll() is not None:
        return
    try:
        os.killpg(proc.pid, signal.SIGTERM)
    except ProcessLookupError:
        return
    try:
        proc.wait(timeout=grace_s)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()


def launch(
    deck: Path,
    ranks: int = 1,
    cwd: Path | None = None,
    log_name: str = "log.lammps",
    on_progress: Callable[[Progress], None] | None = None,
    should_cancel: Callable[[], bool] | None = None,
    timeout_s: float | None = None,
    driver: Path | None = None,
    launcher: Sequence[str] | None = None,
) -> RunResult:
    """Run ``deck`` with the driver on ``ranks`` MPI ranks in ``cwd`` (default: the deck's folder).

    Blocks until the run ends. ``on_progress`` gets every progress report; ``should_cancel`` is polled
    about twice a second and, when it returns True, the run's session is ended (the result then has
    returncode -15 or -9). A run longer than ``timeout_s`` is ended the same way and raises.

    ``launcher`` is the command the driver runs under, ``{ranks}`` standing for the rank count: by
    default ``mpirun -np {ranks}`` (what another launcher must do: the module's docstring).
    """
    exe = driver or driver_path()
    workdir = cwd or deck.parent
    # The screen stays on (our stdout): LIGGGHTS 3.8 crashes with `-screen none` when it reads a mesh
    # (InputMeshTri writes to a NULL screen).
    cmd = [str(exe), "-in", str(deck.resolve()), "-echo", "none", "-log", log_name]
    if launcher is not None:
        cmd = [part.replace("{ranks}", str(ranks)) for part in launcher] + cmd
    else:
        mpirun = shutil.which("mpirun")
        if ranks > 1 or mpirun:
            if not mpirun:
                raise NativeError("mpirun not found: install openmpi-bin (make setup)")
            cmd = [mpirun, "-np", str(ranks), *cmd]
    env = {**os.environ, **MPI_ENV}
    t0 = time.monotonic()
    proc = subprocess.Popen(
        cmd,
        cwd=workdir,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        errors="replace",  # a crashing solver may print bytes that are not UTF-8
        start_new_session=True,
    )
    lines: list[str] = []
    progress: list[Progress] = []
    # A reader thread drains the pipe so that cancel and timeout are polled even when the solver is
    # silent; progress callbacks run here, in the caller's thread.
    queue: Queue[str | None] = Queue()

    def pump() -> None:
        assert proc.stdout is not None
        try:
            for line in proc.stdout:
                queue.put(line.rstrip("\n"))
        finally:
            queue.put(None)  # always: a dead reader must not leave the loop below waiting

    reader = threading.Thread(target=pump, daemon=True)
    reader.start()
    timed_out = False
    eof = False
    exited_at: float | None = None
    while not eof:
        try:
            line = queue.get(timeout=0.25)
        except Empty:
            line = ""
        if line is None:
            eof = True
        elif line:
            lines.append(line)
            m = _PROGRESS.search(line)
            if m:
                p = Progress(int(m[1]), int(m[2]), int(m[3]), float(m[4]), float(m[5]))
                progress.append(p)
                if on_progress:
                    on_progress(p)
        if proc.poll() is None:
            if should_cancel and should_cancel():
                terminate_session(proc)
            elif timeout_s is not None and time.monotonic() - t0 > timeout_s:
                timed_out = True
                terminate_session(proc)
        else:
            # mpirun is gone; a straggler of its session that still holds the pipe must not keep us here
            exited_at = exited_at or time.monotonic()
            if time.monotonic() - exited_at > 10.0:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, signal.SIGKILL)
                break
    proc.wait()
    reader.join(timeout=5)
    stdout = "\n".join(lines)
    result = RunResult(
        returncode=proc.returncode,
        wall_s=time.monotonic() - t0,
        stdout=stdout,
        log_path=workdir / log_name,
        stopped="RUBBLE_DONE" in stdout and "stopped=1" in stdout,
        progress=progress,
    )
    if timed_out:
        raise NativeError(f"run of {deck.name} exceeded its time limit of {timeout_s:.0f} s and was ended")
    return result


def failure_reason(result: RunResult) -> str:
    """One line saying why a run failed: the launcher's own reason, else from the log or the output."""
    lost = _LAUNCHER_ERROR.findall(result.stdout)
    if lost:
        return str(lost[-1]).strip()
    text = ""
    if result.log_path.is_file():
        text = result.log_path.read_text(errors="replace")
    reason = error_reason(text) or error_reason(result.stdout)
    if reason:
        return f"LIGGGHTS: {reason}"
    tail = [ln for ln in result.stdout.splitlines() if ln.strip()][-1:]
    return f"solver exited with code {result.returncode}" + (f": {tail[0]}" if tail else "")


def restart_step(restart_file: Path, driver: Path | None = None) -> int:
    """The time step a LIGGGHTS restart file was written at (read by LIGGGHTS itself)."""
    import tempfile

    exe = driver or driver_path()
    with tempfile.TemporaryDirectory(prefix="rubble-restart-") as tmp:
        deck = Path(tmp) / "in.step"
        deck.write_text(
            "atom_modify map array\n"
            f"read_restart {restart_file.resolve()}\n"
            "variable s equal step\n"
            'print "RUBBLE_RESTART_STEP ${s}"\n'
        )
        out = subprocess.run(
            [str(exe), "-in", str(deck), "-echo", "none", "-log", "none"],
            cwd=tmp,
            env={**os.environ, **MPI_ENV},
            capture_output=True,
            text=True,
            timeout=120,
            check=False,
        )
    m = re.search(r"^RUBBLE_RESTART_STEP (\d+)", out.stdout, re.MULTILINE)
    if not m:
        reason = error_reason(out.stdout) or f"exit code {out.returncode}"
        raise NativeError(f"cannot read the step of {restart_file}: {reason}")
    return int(m.group(1))
