"""bench_reproduction's report page: the runs table, the cost estimates, the checks and figures, in
Markdown."""

from __future__ import annotations

import json
import math
import os
import platform
import shlex
from pathlib import Path
from typing import Any

from bench.lib.provenance import cpu_model
from bench.reproduction.runs import (
    REFERENCE_WALL,
    Check,
    Ctx,
    Member,
    fmt,
    usable,
)
from engine.presets import REFERENCE_DT_S, TABLE_2, preset
from engine.spec import apply_overrides, derive

# --- report ----------------------------------------------------------------------------------------


def command_for(m: Member) -> str:
    """The ``rubble run`` command that gives this folder's spec: the preset plus what differs from it."""
    try:
        base = preset(m.preset).model_dump()
    except KeyError:
        return "(not a preset)"
    overrides: list[str] = []
    duration = ranks = None

    def walk(a: Any, b: Any, path: str) -> None:
        nonlocal duration, ranks
        if isinstance(a, dict) and isinstance(b, dict):
            # A key the run's spec lacks is one added to the spec since: the run had its default.
            for k in sorted(b):
                walk(a.get(k), b[k], f"{path}.{k}" if path else k)
            return
        if a == b or path in ("name", "spec_version", "preset"):
            return
        if path == "numerics.duration_s":
            duration = b
        elif path == "numerics.ranks":
            ranks = b
        else:
            overrides.append(
                f"{path}={'null' if b is None else (b if isinstance(b, str) else json.dumps(b))}"
            )

    walk(base, m.spec, "")
    cmd = [".venv/bin/rubble", "run", m.preset] + [x for o in overrides for x in ("--set", o)]
    if duration is not None:
        cmd += ["--duration", f"{float(duration):g}"]
    if ranks is not None:
        cmd += ["--np", str(ranks)]
    cmd += ["--out", f"RUNS/{m.folder.name}"]  # RUNS: the folder the report was made from
    return shlex.join(cmd)


def particles(name: str) -> int:
    """Particles of a preset's sheet (engine.scene.build.sheet_particle_count)."""
    from engine.scene.build import sheet_particle_count

    return sheet_particle_count(preset(name))


def estimate_cost(runs: dict[str, list[Member]], name: str) -> str:
    """Rough wall time of a not-run preset at auto dt, scaled by particles × steps from a finished run."""
    try:
        from engine.scene.build import sheet_particle_count

        spec = apply_overrides(preset(name), ["numerics.dt_s=auto"])
        der = derive(spec)
        n = sheet_particle_count(spec)
    except Exception as exc:  # noqa: BLE001 - an estimate only
        return f"(no estimate: {exc})"
    bonded = spec.bonds.enabled
    best = None
    for other, ms in runs.items():
        for m in ms:
            s = m.summary
            if not (m.status == "ok" and s.get("wall_s") and s.get("steps") and s.get("particles")):
                continue
            same = preset(other).bonds.enabled == bonded
            key = (same, s["steps"] * s["particles"])
            if best is None or key > best[0]:
                best = (key, m, s)
    est = f"{n} particles, {der.steps} steps at auto dt = {der.dt_s:.3g} s"
    if best is None:
        return est + "; no finished run to scale a wall time from"
    (same, _), m, s = best
    wall = s["wall_s"] * (n * der.steps) / (s["particles"] * s["steps"])
    caveats = []
    if not same:
        caveats.append(
            "the source run is bonded, and bonds cost more per step (docs/benchmarks/bond_cost.md): high"
            if not bonded
            else "the source run is unbonded; bonds cost more per step (docs/benchmarks/bond_cost.md): low"
        )
    if spec.sheet.layers > 1:
        caveats.append("a 3-layer sheet has more bonds and contacts per particle: low")
    if m.t_end < 0.5 * TABLE_2[m.preset].duration_s:
        caveats.append("the source run is short, with fewer contacts per step than a full run: low")
    return (
        f"{est}: about {wall / 3600:.1f} h on {s['ranks']} rank(s), scaled by particles × steps from "
        f"{m.preset} ({m.folder.name}: {s['wall_s']:.0f} s for {s['particles']} particles × "
        f"{s['steps']} steps, {m.t_end:.0f} s simulated)" + (f"; but {'; '.join(caveats)}" if caveats else "")
    )


def shared_mark(m: Member) -> str:
    """A dagger when a 1-rank run's wall time is over 1.5x its CPU time: it waited for a core."""
    wall, cpu = m.summary.get("wall_s"), m.user_cpu_s
    shared = m.summary.get("ranks") == 1 and wall and cpu and math.isfinite(cpu) and wall > 1.5 * cpu
    return " †" if shared else ""


def runs_table(runs: dict[str, list[Member]]) -> list[str]:
    lines = [
        "| preset | folder | status | particles | dt, s | simulated / asked / reference, s | ranks "
        "| wall, s | wall per simulated s | user CPU, s |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, ms in runs.items():
        for m in ms or [Member(name, Path("-"), "missing", "no folder mapped")]:
            s = m.summary
            ref = TABLE_2[name].duration_s
            if m.usable:
                wall = s.get("wall_s")
                lines.append(
                    f"| {name} | `{m.folder.name}` | {m.status}{' (' + m.note + ')' if m.note else ''} "
                    f"| {m.n} | "
                    f"{m.dt_s:.3g} | {m.t_end:.1f} / {s.get('duration_s', float('nan')):g} / {ref:g} | "
                    f"{s.get('ranks', '?')} | {fmt(wall, 4) if wall else 'n/a'}{shared_mark(m)} | "
                    f"{fmt(wall / m.t_end, 3) if wall and m.t_end else 'n/a'} | {fmt(m.user_cpu_s, 4)} |"
                )
            else:
                lines.append(
                    f"| {name} | `{m.folder.name}` | {m.status}: {m.note} | | | – / – / {ref:g} | | | | |"
                )
    return lines


def _portable(argv: list[str]) -> list[str]:
    """The report's own command line with the runs folder written ``RUNS`` (no machine's path)."""
    out: list[str] = []
    for i, a in enumerate(argv):
        if a.startswith("--runs="):
            a = "--runs=RUNS"
        elif i > 0 and argv[i - 1] == "--runs":
            a = "RUNS"
        out.append(a)
    return out


def write_report(
    runs: dict[str, list[Member]],
    checks: list[Check],
    figs: dict[str, str],
    ctx: Ctx,
    out: Path,
    argv: list[str],
) -> Path:
    L: list[str] = []
    L += [
        "# Reproduction of the reference's comparisons",
        "",
        "Generated by `bench/bench_reproduction.py` from the run folders; every number below comes from the "
        "runs' `results.h5`, `summary.json` and `spec.json`. Regenerate with (RUNS: the folder that holds "
        "the run folders, made by the commands at the end):",
        "",
        "```bash",
        shlex.join([".venv/bin/python", "bench/bench_reproduction.py", *_portable(argv)]),
        "```",
        "",
        "## Summary",
        "",
        "| comparison | verdict | our figure |",
        "|---|---|---|",
    ]
    for c in checks:
        esc = "\\|"
        L.append(
            f"| [{c.title.replace('|', esc)}](#{c.key}) | **{c.verdict}** | {c.figure.replace('|', esc)} |"
        )
    L += [
        "",
        "## Definitions",
        "",
        "As the reference (and `engine.metrics`): particle centres; heights relative to the waterline.",
        "",
        "- floating level z_f = z_max(0), the highest centre at t = 0 (the reference's z_mx^0, the origin of "
        "its Σ|Δz| = Σ_p |z_p − z_mx^0|);",
        '- height H = z_max − z_f; depth D = z_f − z_min; "n times higher" is a ratio of H, "n times '
        'deeper" a ratio of D (the reference does not say from which datum; the steady-state height '
        "ratios are also given from the waterline, for information);",
        "- T: the shortest simulated time among the runs compared (the last `/metrics/time`);",
        f"- steady state: t from {ctx.steady_from:g} T to T (the reference does not define it); early: from "
        f"first contact (the first non-zero cone force) for {ctx.early_s:g} s;",
        "- several runs of one preset (an ensemble) enter as the mean of their values; a ratio is the ratio "
        "of the means. For single runs the ratio is also given on the two halves of the steady-state window;",
        "- verdicts: **holds** (inside the reference's range), **partly** (the right direction, outside the "
        "range, or some of several parts), **does not hold**, **not run**, **no verdict** (the reference "
        "gives no figure).",
        "",
        "## Comparisons",
        "",
    ]
    fig_for = {
        "extreme_T61": ["fig3_T52_T61.png", "fig5_sum_abs_dz.png"],
        "extreme_T65": ["fig4_T56_T65.png"],
        "w3_zmax": ["fig6_T54_T63.png"],
        "w3_sum": ["fig7_sum_abs_dz_T54_T63.png"],
        "w3_zmin": ["snap_T54_T63.png"],
        "thickness": ["thickness_T61_T65.png", "snap_T61_T65.png"],
        "sigma": ["sigma_max.png", "snap_sigma_T61_T40_T47.png"],
        "slope_T52": ["slope.png"],
    }
    for c in checks:
        L += [
            f'<a id="{c.key}"></a>',
            f"### {c.title}",
            "",
            f"> {c.quote}",
            "",
            f"- computed: {c.computed}",
            f"- our figure: {c.figure}",
            f"- verdict: **{c.verdict}**" + (f" ({c.why})" if c.why else ""),
            "",
        ]
        for f in fig_for.get(c.key, []):
            if f in figs:
                L += [f"![{f}]({figs[f]})", ""]
    table = runs_table(runs)
    L += [
        "## Runs",
        "",
        *table,
        "",
        *(
            [
                "† wall time over 1.5x the user CPU time on one rank: the run waited for a core (other work "
                "shared the machine); its CPU time is the better measure of its cost.",
                "",
            ]
            if any("†" in row for row in table)
            else []
        ),
    ]
    L += [
        f"Machine: the summaries do not record the host; this report was generated on "
        f"{platform.node()}: {cpu_model()}, {os.cpu_count()} cores. "
        "The wall times are those in each `summary.json` (a resumed run's covers its last segment only); "
        "user CPU from `/usr/bin/time` in the run's log `RUNS/NAME.log` where there is one.",
        "",
        "Commands (from each folder's spec.json: the preset plus what differs from it):",
        "",
        "```bash",
    ]
    for ms in runs.values():
        for m in ms:
            if m.spec:
                L.append(command_for(m))
    L += ["```", ""]
    short = [
        (name, m)
        for name, ms in runs.items()
        for m in ms
        if m.usable and m.t_end < 0.999 * TABLE_2[name].duration_s and m.summary.get("wall_s")
    ]
    if short:
        L += [
            "Shortened runs, and what their full length would cost at their own rate (wall time per "
            "simulated second, which grows as the pile does, so these err low). They were cut to fit the "
            "session's machine time: 2 cores for about 3 hours, shared by every run and benchmark:",
            "",
        ]
        for name, m in short:
            ref_s = TABLE_2[name].duration_s
            rate = m.summary["wall_s"] / m.t_end
            L.append(
                f"- {name} (`{m.folder.name}`): {m.t_end:.0f} s of the reference's {ref_s:g} s; "
                f"{rate:.3g} s of wall per simulated s on {m.summary.get('ranks', '?')} rank(s), so about "
                f"{rate * ref_s / 3600:.1f} h for {ref_s:g} s."
            )
        L.append("")
    not_run = [n for n in runs if not usable(runs, n)]
    if not_run:
        L += ["Not run, and what a run would cost:", ""]
        for n in not_run:
            started = any(m.status == "no results" for m in runs.get(n, []))
            L.append(f"- {n}{' (started, not finished)' if started else ''}: {estimate_cost(runs, n)}.")
        L += [
            "",
            "For scale, the reference: " + "; ".join(REFERENCE_WALL.values()) + ".",
            "",
        ]
    dts = sorted({m.dt_s for ms in runs.values() for m in ms if m.usable})
    L += [
        "## What differs from the reference's protocol",
        "",
        f"- Time step: `numerics.dt_s=auto` ({', '.join(f'{x:.3g}' for x in dts) or 'n/a'} s here) "
        f"instead of the reference's {REFERENCE_DT_S:g} s: half the scene's smallest critical step and, "
        "for bonded sheets, at most 32 steps per period of their fastest mode (`docs/timestep.md`). With "
        "the midstep break test (`numerics.break_test=midstep`) it showed no difference from the "
        "reference protocol beyond the ensembles' noise: every 95 % interval of 9 statistics contains 0 "
        "over 32 runs each on a 30 m sheet (`docs/benchmarks/equivalence.md`), 8 of 9 over 8 runs each "
        "on T61's full sheet to 12 s (`docs/benchmarks/equivalence_t61.md`).",
        "- Durations: runs shorter than Table 2's are marked above; their 'steady state' is the second "
        "half of what was simulated, which may still be the build-up.",
        "- Single runs: fracture after first contact is chaotic (how far perturbed repeats scatter, per "
        "statistic: `docs/benchmarks/equivalence.md`), so a single run's ratio is one sample. The "
        "reference also shows single runs. Pass several folders per preset "
        "(`--run T61=a,b,c`, e.g. copies with `--set sheet.jitter_m=1e-5 --set sheet.seed=K`) to "
        "report ensemble means.",
        "- Geometry where the reference is open (the 52° cone's 78° knee at 4 m, the 30° cone's flat top at "
        "4.04 m, k_n = E/d where Table 2 prints 2.63e4 and 2e4): `engine/presets.py`, `docs/cases.md`.",
        f"- Particle counts: our HCP sheets hold {particles('T61'):,} particles for T61 (the reference: "
        f"5,729) and {particles('T63'):,} for the 3-layer sheets (T63: 48,048).",
        "",
    ]
    path = out / "reproduction.md"
    path.write_text("\n".join(L))
    return path
