"""Stock-LIGGGHTS decks of the bench scenes: a floating HCP ice sheet pushed by the moving faceted cone.

Built on the engine's own pipeline, so the bench measures the scene a case runs:

* a scene is an :class:`engine.spec.CaseSpec` (:func:`scene_spec`: the spec's defaults are the study's
  Table 1; the sheet's thickness is the one that gives the asked diameter for its layers);
* it is placed by :func:`engine.scene.build.build_scene` (the sheet at its floating height, the cone
  ``gap_to_cone_m`` short of the nearest sphere, side walls and far-end wall half a diameter beyond the
  sheet, the box) and written by :func:`engine.scene.build.write_scene`;
* the deck is written with :mod:`engine.deck`'s sections (header, particles, neighbour lists, the
  Hertz-Mindlin contacts, time step, gravity, the cone and the walls).

What differs from a case's deck (:func:`engine.deck.case_deck`), so that stock LIGGGHTS runs the very
deck the rubble driver runs (bench_bond_cost times one against the other): no driver commands
(``rubble_drag``, guards, outputs, ``rubble_run``), so Stokes drag on whole particles by ``fix
viscous``; the cone as plain ``mesh/surface`` (no force on record); ``processors 1 * 1`` whatever the
rank count (the case decks' split across the travel); and a warm-up run and a timed run.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

from engine import deck as dk
from engine.scene.build import Scene, build_scene, estimated_bonds, write_scene
from engine.scene.build import SceneFiles as EngineSceneFiles
from engine.spec import CaseSpec, parse_spec

BENCH_DT_S = 1e-5
"""The bench decks' time step, s (the reference protocol's)."""
BENCH_GAP_M = 1e-3
"""The cone's start, m short of touching the nearest sphere."""


def scene_spec(name: str, length_m: float, width_m: float, layers: int, diameter_m: float) -> CaseSpec:
    """The bench scene as a case spec: Table 1 physics (the spec's defaults), one rank, dt 1e-5 s, the
    sheet ``layers`` deep of spheres of ``diameter_m`` (its thickness: engine.physics.particle_diameter
    inverted). ``name`` keeps only the characters a spec's name may hold."""
    thickness = diameter_m * (1.0 + (layers - 1) * math.sqrt(2.0 / 3.0))
    return parse_spec(
        {
            "name": re.sub(r"[^A-Za-z0-9_.\- ]", "", name),
            "sheet": {
                "length_m": length_m,
                "width_m": width_m,
                "thickness_m": thickness,
                "layers": layers,
                "gap_to_cone_m": BENCH_GAP_M,
            },
            "numerics": {"dt_s": BENCH_DT_S, "ranks": 1},
            "outputs": {"bond_frames": False},
        }
    )


@dataclass(frozen=True)
class SceneFiles:
    """A placed bench scene and what :func:`build_files` wrote for it (paths absolute)."""

    name: str
    scene: Scene
    data: Path
    stl: Path
    n_touching_pairs: int
    """Pairs closer than 1.1 d: the bonds ``rubble_bonds ... cutoff 1.1`` forms at step 0."""

    @property
    def n_particles(self) -> int:
        return self.scene.n_particles

    def scene_files(self) -> EngineSceneFiles:
        """The files as engine.deck names them (for a case deck of the same scene)."""
        return EngineSceneFiles(self.data, self.stl)


def build_files(spec: CaseSpec, workdir: Path, run_steps: int = 0, name: str | None = None) -> SceneFiles:
    """Place ``spec``'s scene for a deck of ``run_steps`` steps (the box holds the cone's travel) and
    write its particles (``particles.data``) and cone (``cone.stl``) into ``workdir``; ``name`` (default
    the spec's) titles the deck."""
    steps = max(run_steps, 1)
    spec = spec.model_copy(
        update={"numerics": spec.numerics.model_copy(update={"duration_s": steps * BENCH_DT_S})}
    )
    scene = build_scene(spec)
    files = write_scene(scene, workdir)
    return SceneFiles(
        name or spec.name, scene, files.data.resolve(), files.stl.resolve(), estimated_bonds(scene)
    )


def deck_text(
    files: SceneFiles,
    warmup_steps: int,
    steps: int,
    bonds_line: str | None = None,
    thermo_every: int = 0,
) -> str:
    """LIGGGHTS input: the scene, ``run warmup_steps``, then ``run steps`` (both timed by LIGGGHTS).

    ``bonds_line`` (e.g. ``rubble_bonds ...``) is inserted after the setup, before the first run. The
    files are named by absolute path: the deck runs in a folder of its own.
    """
    scene = files.scene
    spec, der = scene.spec, scene.derived
    d = dk.Deck(f"rubble bench deck: {files.name}, {files.n_particles} particles")
    dk.header(d)
    d.add("Ranks split the box across the travel (y) only, as a case's deck.", "processors 1 * 1")
    dk.read_data(d, str(files.data))
    dk.neighbor(d, spec.numerics.neighbor_skin_d * der.diameter_m)
    dk.case_contacts(d, spec, der)
    dk.timestep(d, der.dt_s)
    dk.gravity(d)
    drag = 3.0 * math.pi * spec.water.viscosity_pa_s * der.diameter_m  # Stokes drag coefficient, N s/m
    d.add(
        f"Water: buoyancy (waterline at z = {scene.water_level_z_m:g} m) and Stokes drag 3 pi mu d v on\n"
        "whole particles (fix viscous: stock LIGGGHTS has no rubble_drag).",
        f"fix buoyancy all buoyancy level {dk.num(scene.water_level_z_m)} dim z "
        f"density {dk.num(spec.water.density_kg_m3)}",
        f"fix drag all viscous {dk.num(drag)}",
    )
    dk.structure(d, scene, str(files.stl), stress=False)
    d.add(
        "Integrate; thermo (kinetic energy) only where asked.",
        "fix integrate all nve/sphere",
        f"thermo {int(thermo_every)}",
        "thermo_style custom step atoms ke",
        "thermo_modify lost warn norm no",
    )
    if bonds_line:
        d.add("Parallel bonds (the rubble driver only).", bonds_line)
    d.add("Warm-up, then the timed run.", f"run {int(warmup_steps)}", f"run {int(steps)}")
    return d.text()
