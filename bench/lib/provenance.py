"""Where and from what a benchmark ran: the CPU, the load, the commit. One copy for every bench script."""

from __future__ import annotations

import os
import platform
import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def cpu_model() -> str:
    """The CPU's model name from /proc/cpuinfo (``platform.processor()`` where there is none)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def cpu_id() -> str:
    """Family and model numbers and the widest vector extension, e.g. ``"family 23 model 1, AVX2"``.

    Model names alone do not tell hosts apart ("AMD EPYC" is Zen 1 on one machine, Zen 5 on another).
    """
    fields: dict[str, str] = {}
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            key = key.strip()
            if key in ("cpu family", "model", "flags") and key not in fields:
                fields[key] = value.strip()
            if key == "flags":
                break
    except OSError:
        return "unknown"
    flags = set(fields.get("flags", "").split())
    isa = "AVX-512" if "avx512f" in flags else "AVX2" if "avx2" in flags else "no AVX2"
    return f"family {fields.get('cpu family', '?')} model {fields.get('model', '?')}, {isa}"


def bond_batch_build(driver: Path | str | None = None) -> str:
    """The build of the bond batch the rubble driver runs on this CPU (``avx512``, ``avx2``, ``baseline``)."""
    if driver is None:
        from engine import native

        driver = native.driver_path()
    try:
        out = subprocess.run([str(driver), "--version"], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired):
        return "unknown"
    for line in out.stdout.splitlines():
        if line.startswith("bond batch:"):
            return line.split(":", 1)[1].strip()
    return "unknown"


def machine() -> str:
    """The CPU and its core count, e.g. ``"AMD EPYC (family 23 model 1, AVX2), 2 cores"``."""
    return f"{cpu_model()} ({cpu_id()}), {os.cpu_count()} cores"


def load_average() -> str:
    """The 1, 5 and 15 minute load averages, e.g. ``"1.18 1.71 1.62"``."""
    a, b, c = os.getloadavg()
    return f"{a:.2f} {b:.2f} {c:.2f}"


def git_commit(*paths: str) -> str:
    """Short commit of the repository, ``-dirty`` when tracked files (under ``paths``, if given) changed."""
    try:
        git = ["git", "-C", str(REPO)]
        head = subprocess.run(
            [*git, "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True
        )
        head_s = head.stdout.strip()
        dirty = subprocess.run(
            [*git, "status", "--porcelain", "--untracked-files=no", *paths],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
        return head_s + ("-dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def report_head(title: str, command: str, commit: str, started: str) -> list[str]:
    """A report's first lines: its title, the command that made it, the commit, the machine and when."""
    return [f"# {title}", "", f"Command: `{command}`  ", f"Commit {commit}; {machine()}; run {started}.", ""]
