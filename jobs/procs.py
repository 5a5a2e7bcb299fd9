"""Find and end solver processes left behind in a case folder (a lost worker's mpirun and ranks).

The engine runs mpirun in a session of its own, so a worker that dies (SIGKILL, OOM, a lost node) can
leave it running. Every process of a run has the case folder as its working directory; that is how
they are found. This only sees processes of this machine: with workers on other hosts, a lost worker's
solver is ended by its own host going away, or by the solver noticing its closed output pipe.
"""

from __future__ import annotations

import contextlib
import os
import signal
from pathlib import Path

import psutil


def processes_in(folder: Path) -> list[psutil.Process]:
    """Processes whose working directory is ``folder`` or below it (never this process)."""
    root = str(folder.resolve())
    me = os.getpid()
    out = []
    for p in psutil.process_iter(["pid", "cwd"]):
        cwd = p.info.get("cwd")
        if p.pid == me or not cwd:
            continue
        if cwd == root or cwd.startswith(root + os.sep):
            out.append(p)
    return out


def kill_processes_in(folder: Path, grace_s: float = 3.0) -> int:
    """End every process running in ``folder`` (their process groups first); returns how many there were."""
    procs = processes_in(folder)
    if not procs:
        return 0
    found = len(procs)
    own_group = os.getpgrp()
    groups = set()
    for p in procs:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            groups.add(os.getpgid(p.pid))
    groups.discard(own_group)
    for sig in (signal.SIGTERM, signal.SIGKILL):
        for g in groups:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(g, sig)
        for p in procs:
            with contextlib.suppress(psutil.Error):
                p.send_signal(sig)
        _, alive = psutil.wait_procs(procs, timeout=grace_s)
        if not alive:
            break
        procs = alive
    return found
