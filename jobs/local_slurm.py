"""A one-node Slurm cluster of its own, as real processes: ``munged``, ``slurmctld`` and ``slurmd`` with a
configuration, ports, state, spool and log folders in a temporary folder, for the tests of the Slurm
executor (tests/jobs/test_slurm.py, tests/worker/test_slurm_end_to_end.py) and for trying the executor
on one machine. Debian's ``slurm-wlm`` and ``munge`` (``make setup`` installs them where it can) run as
root without systemd.

The node is this host (``hostname -s``) with all its CPUs; process tracking by ``/proc``
(``proctrack/linuxproc``) and no task plugin, so nothing needs cgroups; accounting is off (jobs are read
with ``scontrol show job``, which keeps an ended job for ``MinJobAge`` seconds). Clients find the cluster
through ``SLURM_CONF``: :func:`slurm_cluster` yields the environment to give them.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import socket
import subprocess
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from jobs.local import free_port, wait_for

DAEMONS = ("munged", "slurmctld", "slurmd")
CLIENTS = ("sbatch", "scontrol", "scancel", "squeue", "sinfo")


def missing_reason() -> str | None:
    """None when a local cluster can be started here, else why not (for pytest.skip)."""
    missing = [name for name in (*DAEMONS, *CLIENTS) if shutil.which(name) is None]
    if missing:
        return f"Slurm not installed ({', '.join(missing)} not found; apt install slurm-wlm munge)"
    if os.geteuid() != 0:
        return "a local Slurm cluster needs root (slurmd runs jobs as their user)"
    return None


@dataclass
class Cluster:
    """A running local cluster: its configuration and the environment its clients need."""

    conf: Path
    node: str
    partition: str
    folder: Path

    @property
    def env(self) -> dict[str, str]:
        return {"SLURM_CONF": str(self.conf)}

    def scontrol(self, *args: str) -> str:
        out = subprocess.run(
            ["scontrol", *args], env={**os.environ, **self.env}, capture_output=True, text=True, timeout=30
        )
        return out.stdout + out.stderr

    def node_state(self) -> str:
        text = self.scontrol("show", "node", self.node, "-o")
        for item in text.split():
            if item.startswith("State="):
                return item[len("State=") :]
        return text.strip()


def _config(folder: Path, node: str, cpus: int, partition: str, munge_socket: Path) -> str:
    ctld_port, slurmd_port = free_port(), free_port()
    return "\n".join(
        [
            "ClusterName=rubble-local",
            f"SlurmctldHost={node}",
            f"SlurmctldPort={ctld_port}",
            f"SlurmdPort={slurmd_port}",
            "SlurmUser=root",
            "SlurmdUser=root",
            "AuthType=auth/munge",
            f"AuthInfo=socket={munge_socket}",
            "CredType=cred/munge",
            f"StateSaveLocation={folder / 'state'}",
            f"SlurmdSpoolDir={folder / 'spool'}",
            f"SlurmctldPidFile={folder / 'slurmctld.pid'}",
            f"SlurmdPidFile={folder / 'slurmd.pid'}",
            f"SlurmctldLogFile={folder / 'slurmctld.log'}",
            f"SlurmdLogFile={folder / 'slurmd.log'}",
            "ProctrackType=proctrack/linuxproc",
            "TaskPlugin=task/none",
            "SelectType=select/cons_tres",
            "SelectTypeParameters=CR_Core",
            "SchedulerType=sched/backfill",
            "MpiDefault=none",
            "JobAcctGatherType=jobacct_gather/none",
            "AccountingStorageType=accounting_storage/none",
            "ReturnToService=2",
            # short waits: a cancelled job's processes get SIGKILL 5 s after SIGTERM
            "KillWait=5",
            "MinJobAge=600",
            "SlurmctldTimeout=30",
            "SlurmdTimeout=30",
            "InactiveLimit=0",
            f"NodeName={node} CPUs={cpus} State=UNKNOWN",
            f"PartitionName={partition} Nodes={node} Default=YES MaxTime=INFINITE State=UP OverSubscribe=NO",
            "",
        ]
    )


@contextlib.contextmanager
def slurm_cluster(partition: str = "debug", ready_s: float = 60.0) -> Iterator[Cluster]:
    """Start munged, slurmctld and slurmd; yield once the node is idle; stop them afterwards.

    Raises RuntimeError with the daemons' last log lines when the node does not come up."""
    reason = missing_reason()
    if reason:
        raise RuntimeError(reason)
    node = socket.gethostname().split(".")[0]
    cpus = os.cpu_count() or 1
    with tempfile.TemporaryDirectory(prefix="rubble-slurm-") as tmp:
        folder = Path(tmp)
        for sub in ("state", "spool", "munge"):
            (folder / sub).mkdir()
        munge_socket = folder / "munge" / "munge.socket"
        conf = folder / "slurm.conf"
        conf.write_text(_config(folder, node, cpus, partition, munge_socket))
        env = {**os.environ, "SLURM_CONF": str(conf)}
        procs: dict[str, subprocess.Popen[bytes]] = {}
        logs = {name: (folder / f"{name}.out").open("ab") for name in DAEMONS}

        def start(name: str, args: list[str]) -> None:
            procs[name] = subprocess.Popen(
                [name, *args], stdout=logs[name], stderr=subprocess.STDOUT, env=env, start_new_session=True
            )

        try:
            munge = folder / "munge"
            pid, seed = munge / "munged.pid", munge / "seed"
            start("munged", ["--force", "--foreground", f"--socket={munge_socket}", f"--pid-file={pid}",
                             f"--seed-file={seed}"])  # fmt: skip
            munged = procs["munged"]
            wait_for(lambda: munge_socket.exists() or munged.poll() is not None, 15, "munged's socket")
            # -i: ignore the state of an earlier cluster; -D: in the foreground, so that stopping ends it
            start("slurmctld", ["-D", "-i", "-f", str(conf)])
            start("slurmd", ["-D", "-f", str(conf)])
            cluster = Cluster(conf, node, partition, folder)

            def idle() -> bool:
                dead = [name for name, p in procs.items() if p.poll() is not None]
                if dead:
                    raise RuntimeError(f"a Slurm daemon exited: {dead[0]}\n{_tails(folder)}")
                return cluster.node_state().startswith("IDLE")

            try:
                wait_for(idle, ready_s, f"the Slurm node {node} to be idle", every_s=0.5)
            except TimeoutError as exc:
                raise RuntimeError(f"{exc}; node state {cluster.node_state()!r}\n{_tails(folder)}") from None
            yield cluster
        finally:
            for p in reversed(procs.values()):
                if p.poll() is None:
                    p.terminate()
            deadline = time.monotonic() + 15
            for p in procs.values():
                try:
                    p.wait(max(0.1, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
            for f in logs.values():
                f.close()


def _tails(folder: Path, lines: int = 8) -> str:
    out = []
    for name in ("slurmctld.log", "slurmd.log", "munged.out", "slurmctld.out", "slurmd.out"):
        path = folder / name
        if path.is_file():
            tail = path.read_text(errors="replace").splitlines()[-lines:]
            out.append(f"--- {name}\n" + "\n".join(tail))
    return "\n".join(out)
