"""Run a case: spec -> scene -> deck -> the native driver under mpirun -> results and metrics.

:func:`run_case` does it all in one folder and can resume a run that stopped (killed, cancelled, out
of time) from its last checkpoint. Progress (simulated time, fraction, ETA) goes to a callback; a
cancel callback ends the solver's whole process session. The LIGGGHTS log, the deck and every input
file stay in the folder.

Layout of a run folder::

    spec.json            the case (canonical JSON)      in.case / in.resume.K   the decks
    particles.data       the sheet                      cone.stl                the cone (deck frame)
    log.case ...         LIGGGHTS logs                  metrics.K.txt           fine metric series
    bonds.txt            bond statistics                breaks.txt              break events
    bonds_initial.txt    every bond as formed           frames/                 particle (and bond) frames
    checkpoint.restart   the last checkpoint            results.h5              everything, in HDF5
    summary.json         the run's summary
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from engine import deck as dk
from engine import guards, native
from engine.scene.build import Scene, build_scene, estimated_bonds, write_scene
from engine.spec import CaseSpec, SpecError, canonical_json, ranks_for, spec_hash
from engine.validation import validate

MAX_CHUNK_STEPS = 20_000


class RunError(RuntimeError):
    """A run that failed; the message is one line that says why. ``resumable``: the launcher lost the
    run for a reason of its own (engine.native's docstring), so that a new attempt may resume it."""

    def __init__(self, reason: str, resumable: bool = False) -> None:
        super().__init__(reason)
        self.resumable = resumable


@dataclass
class RunProgress:
    """Where a run stands: steps, simulated time (s), fraction done, wall time and ETA (s)."""

    step: int
    total_steps: int
    time_s: float
    duration_s: float
    fraction: float
    wall_s: float
    eta_s: float | None


@dataclass
class RunSummary:
    """A finished (or stopped) run. ``duration_s`` is the simulated time it went to, s: the spec's, or
    less where the cone reached the far end of the sheet (``note`` says so)."""

    name: str
    folder: str
    particles: int
    bonds: int
    steps: int
    dt_s: float
    duration_s: float
    ranks: int
    wall_s: float
    resumed: bool
    stopped: bool
    results: str | None
    final_metrics: dict[str, float] = field(default_factory=dict)
    note: str | None = None
    """Why the run ended before the spec's duration (the cone reached the far end of the sheet)."""

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def _largest_divisor_at_most(n: int, limit: int) -> int:
    best = 1
    for k in range(1, int(math.isqrt(n)) + 1):
        if n % k == 0:
            for cand in (k, n // k):
                if cand <= limit and cand > best:
                    best = cand
    return best


def frame_cadence(frame_every: int) -> tuple[int, int]:
    """The frame interval and the progress chunk, in steps: the chunk divides the frame interval and is
    at most MAX_CHUNK_STEPS.

    A chunk ends with progress, bond statistics and break events, so a small one costs every step: a
    frame interval with no divisor of a useful size (a prime number of steps above MAX_CHUNK_STEPS, as
    10 s at T63's auto step is) would be run one step at a time. Such an interval is rounded to a whole
    number of full chunks instead (by less than half a chunk: under 1 % of the interval)."""
    if frame_every <= MAX_CHUNK_STEPS:
        return frame_every, frame_every
    chunk = _largest_divisor_at_most(frame_every, MAX_CHUNK_STEPS)
    if chunk >= MAX_CHUNK_STEPS // 8:
        return frame_every, chunk
    return max(1, round(frame_every / MAX_CHUNK_STEPS)) * MAX_CHUNK_STEPS, MAX_CHUNK_STEPS


def plan_for(scene: Scene, resume: bool = False, segment: int = 0) -> dk.RunPlan:
    """Output cadence in steps: frames, metrics, and progress chunks that divide the frame interval."""
    spec, der = scene.spec, scene.derived
    frame_every, chunk_every = frame_cadence(max(1, round(spec.numerics.output_interval_s / der.dt_s)))
    metrics_every = max(1, round(spec.numerics.force_interval_s / der.dt_s))
    return dk.RunPlan(
        total_steps=der.steps,
        frame_every=frame_every,
        metrics_every=metrics_every,
        chunk_every=chunk_every,
        checkpoint_wall_s=spec.numerics.checkpoint_wall_s,
        resume=resume,
        segment=segment,
        bond_frames=spec.outputs.bond_frames,
        guard=guards.limits_for(spec, scene.n_particles, der),
        ranks=ranks_for(spec, scene.n_particles),
        far_field_every=(
            _largest_divisor_at_most(
                frame_every, max(1, round(spec.numerics.far_field.check_interval_s / der.dt_s))
            )
            if spec.numerics.far_field.enabled
            else 0
        ),
    )


def _truncate_table(path: Path, after_step: int) -> None:
    """Drop the rows of a driver table written after ``after_step`` (a run resumed from there)."""
    if not path.is_file():
        return
    lines = path.read_text().splitlines()
    keep = [ln for ln in lines if not ln[:1].isdigit() or int(ln.split()[0]) <= after_step]
    path.write_text("\n".join(keep) + "\n")


def _drop_frames_after(folder: Path, after_step: int) -> None:
    for f in (folder / "frames").glob("*.txt"):
        step = int(f.stem.split(".")[-1])
        if step > after_step:
            f.unlink()


def prepare(spec: CaseSpec, folder: Path) -> tuple[Scene, dk.RunPlan, Path]:
    """Validate ``spec``, write the scene and the deck of a fresh run into ``folder``."""
    errors = [i for i in validate(spec) if i.severity == "error"]
    if errors:
        raise SpecError(errors)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "frames").mkdir(exist_ok=True)
    (folder / "spec.json").write_text(canonical_json(spec))
    (folder / "spec_hash.txt").write_text(spec_hash(spec) + "\n")
    scene = build_scene(spec)
    files = write_scene(scene, folder)
    plan = plan_for(scene)
    deck_path = dk.case_deck(scene, files, plan).write(folder / "in.case")
    return scene, plan, deck_path


def _prepare_resume(spec: CaseSpec, folder: Path) -> tuple[Scene, dk.RunPlan, Path, int]:
    ckpt = folder / "checkpoint.restart"
    step = native.restart_step(ckpt)
    _truncate_table(folder / "bonds.txt", step)
    _truncate_table(folder / "breaks.txt", step)
    _drop_frames_after(folder, step)
    segment = len(list(folder.glob("metrics.*.txt")))
    scene = build_scene(spec)
    files = write_scene(scene, folder)  # the data file is not read on resume; the STL is
    plan = plan_for(scene, resume=True, segment=segment)
    deck_path = dk.case_deck(scene, files, plan).write(folder / f"in.resume.{segment}")
    return scene, plan, deck_path, step


def _collect_partial(folder: Path, scene: Scene, reason: str) -> None:
    """After a failure: keep what was written as results.h5 (up to the failure) and the reason."""
    (folder / "failure.txt").write_text(reason + "\n")
    from engine import results

    try:
        results.collect(folder, scene)
    except Exception as exc:  # noqa: BLE001 - partial outputs may be unreadable; the reason matters more
        (folder / "failure.txt").write_text(f"{reason}\n(partial results not collected: {exc})\n")


def can_resume(folder: Path) -> bool:
    return (folder / "checkpoint.restart").is_file() and (folder / "spec.json").is_file()


def run_case(
    spec: CaseSpec,
    folder: Path,
    on_progress: Callable[[RunProgress], None] | None = None,
    should_cancel: Callable[[], bool] | None = None,
    resume: bool = False,
    timeout_s: float | None = None,
    collect: bool = True,
    launcher: Sequence[str] | None = None,
) -> RunSummary:
    """Run ``spec`` in ``folder`` and collect its results (HDF5 and metrics).

    With ``resume`` and a checkpoint in ``folder``, the run continues from it. ``launcher``: the
    command the solver runs under (default ``mpirun -np {ranks}``; :func:`engine.native.launch`).
    Raises :class:`RunError` with a one-line reason when the solver fails; what it wrote stays in the
    folder.
    """
    t0 = time.monotonic()
    resumed = resume and can_resume(folder)
    if resumed:
        scene, plan, deck_path, _ = _prepare_resume(spec, folder)
    else:
        scene, plan, deck_path = prepare(spec, folder)
    der = scene.derived
    duration_s = scene.end.duration_s

    monitor = (
        guards.BreakMonitor(
            folder / "breaks.txt",
            [folder / f"metrics.{k}.txt" for k in range(plan.segment + 1)],
            spec.bonds.sigma_max_pa,
            der.tau_max_pa,
            spec.numerics.force_interval_s,
            der.dt_s,
        )
        if spec.bonds.enabled
        else None
    )

    def progress(p: native.Progress) -> None:
        if monitor is not None:
            monitor.check()  # after every chunk: the break log is complete up to this step
        if on_progress is None:
            return
        frac = p.step / plan.total_steps if plan.total_steps else 1.0
        done_here = p.step - p.start_step
        rate = done_here / p.wall_s if p.wall_s > 0 and done_here > 0 else None
        eta = (plan.total_steps - p.step) / rate if rate else None
        on_progress(RunProgress(p.step, plan.total_steps, p.time_s, duration_s, frac, p.wall_s, eta))

    def cancel() -> bool:
        if monitor is not None and monitor.reason:
            return True
        return bool(should_cancel and should_cancel())

    result = native.launch(
        deck_path,
        ranks=plan.ranks,
        cwd=folder,
        log_name=f"log.{deck_path.name}",
        on_progress=progress,
        should_cancel=cancel,
        timeout_s=timeout_s,
        launcher=launcher,
    )
    found = monitor.reason if monitor is not None else None
    if found or not result.ok:
        reason = guards.explain(found or native.failure_reason(result), der, scene)
        _collect_partial(folder, scene, reason)
        raise RunError(reason, resumable=not found and result.resumable)
    results_path = None
    final: dict[str, float] = {}
    if collect and not result.stopped:
        from engine import results

        results_path = results.collect(folder, scene)
        final = results.final_metrics(results_path)
    summary = RunSummary(
        name=spec.name,
        folder=str(folder),
        particles=scene.n_particles,
        bonds=estimated_bonds(scene),
        steps=der.steps,
        dt_s=der.dt_s,
        duration_s=duration_s,
        ranks=plan.ranks,
        wall_s=time.monotonic() - t0,
        resumed=resumed,
        stopped=result.stopped,
        results=str(results_path) if results_path else None,
        final_metrics=final,
        note=scene.end.note(),
    )
    (folder / "summary.json").write_text(json.dumps(summary.as_dict(), indent=2))
    return summary
