"""The ``rubble`` command line.

Subcommands are thin: each hands its arguments to the engine module that does the work.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

from engine import __version__

if TYPE_CHECKING:
    from engine.spec import CaseSpec


def _verify(argv: Sequence[str]) -> int:
    from engine import verify

    return verify.main(argv)


def _build_native(argv: Sequence[str]) -> int:
    from engine import native

    parser = argparse.ArgumentParser(
        prog="rubble build-native", description="Build the native driver with CMake."
    )
    parser.parse_args(argv)
    print(native.build())
    return 0


def _presets(argv: Sequence[str]) -> int:
    from engine import presets
    from engine.spec import derive

    argparse.ArgumentParser(prog="rubble presets", description="The reference's cases (Table 2).").parse_args(
        argv
    )
    cols = [("case", 5, "<"), ("L x W (m)", 10, ">"), ("h (m)", 6, ">"), ("w", 2, ">"), ("d (m)", 7, ">")]
    cols += [("bonds", 8, ">"), ("cone", 6, ">"), ("t (s)", 6, ">")]
    head = " ".join(f"{n:{a}{w}}" for n, w, a in cols) + "  note"
    print(head)
    print("-" * len(head))
    for name in presets.preset_names():
        s = presets.preset(name)
        der = derive(s)
        bonds = f"{s.bonds.sigma_max_pa:.0e}" if s.bonds.enabled else "none"
        cone = f"{s.cone.slope_deg:g}" + (f"/{s.cone.upper_slope_deg:g}" if s.cone.upper_slope_deg else "")
        size = f"{s.sheet.length_m:g}x{s.sheet.width_m:g}"
        print(
            f"{name:5} {size:>10} {s.sheet.thickness_m:>6g} {s.sheet.layers:>2} {der.diameter_m:>7.4g} "
            f"{bonds:>8} {cone:>6} {s.numerics.duration_s:>6g}  {presets.describe(name)}"
        )
    return 0


def _load(source: str, overrides: Sequence[str]) -> CaseSpec:
    from pathlib import Path

    from engine import presets
    from engine.spec import apply_overrides, load_spec

    path = Path(source)
    spec = (
        load_spec(path)
        if path.suffix in (".yaml", ".yml", ".json") or path.is_file()
        else presets.preset(source)
    )
    return apply_overrides(spec, list(overrides)) if overrides else spec


def _show(argv: Sequence[str]) -> int:
    import json

    import yaml

    from engine.spec import SpecError, derive, validate

    parser = argparse.ArgumentParser(prog="rubble show", description="The resolved spec with derived values.")
    parser.add_argument("case", help="a preset (e.g. T61) or a YAML/JSON spec file")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="PATH=VALUE")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    try:
        spec = _load(args.case, args.overrides)
    except (SpecError, KeyError) as exc:
        print(f"rubble show: {exc}", file=sys.stderr)
        return 2
    out = {
        "spec": spec.model_dump(mode="json"),
        "derived": derive(spec).as_dict(),
        "issues": [str(i) for i in validate(spec)],
    }
    print(json.dumps(out, indent=2) if args.json else yaml.safe_dump(out, sort_keys=False))
    return 0


def _bar(fraction: float, width: int = 30) -> str:
    n = int(round(max(0.0, min(1.0, fraction)) * width))
    return "[" + "#" * n + "." * (width - n) + "]"


def _run(argv: Sequence[str]) -> int:
    from pathlib import Path

    from engine import native
    from engine.run import RunError, RunProgress, run_case
    from engine.spec import SpecError, validate

    parser = argparse.ArgumentParser(prog="rubble run", description="Run a case and print its metrics.")
    parser.add_argument("case", help="a preset (e.g. T61) or a YAML/JSON spec file")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="PATH=VALUE")
    parser.add_argument("--duration", type=float, help="simulated time, s (numerics.duration_s)")
    parser.add_argument("--np", type=int, dest="ranks", help="MPI ranks (numerics.ranks)")
    parser.add_argument("--out", type=Path, help="run folder (default runs/NAME)")
    parser.add_argument("--resume", action="store_true", help="continue from the folder's checkpoint")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    overrides = list(args.overrides)
    if args.duration is not None:
        overrides.append(f"numerics.duration_s={args.duration}")
    if args.ranks is not None:
        overrides.append(f"numerics.ranks={args.ranks}")
    try:
        spec = _load(args.case, overrides)
    except (SpecError, KeyError) as exc:
        print(f"rubble run: {exc}", file=sys.stderr)
        return 2
    for issue in validate(spec):
        print(f"rubble run: {issue}", file=sys.stderr)
    folder = args.out or Path("runs") / spec.name.replace(" ", "_")

    def show(p: RunProgress) -> None:
        if args.quiet:
            return
        eta = f"ETA {p.eta_s:6.0f} s" if p.eta_s is not None else "ETA     ? s"
        print(
            f"\r{_bar(p.fraction)} {100 * p.fraction:5.1f} %  t = {p.time_s:8.3f} / {p.duration_s:g} s {eta}",
            end="",
            file=sys.stderr,
            flush=True,
        )

    try:
        summary = run_case(spec, folder, on_progress=show, resume=args.resume)
    except (SpecError, RunError, native.NativeError) as exc:
        print(f"\nrubble run: failed: {exc}", file=sys.stderr)
        return 1
    if not args.quiet:
        print(file=sys.stderr)
    print(f"case       {summary.name}")
    print(f"particles  {summary.particles}   bonds {summary.bonds}   ranks {summary.ranks}")
    print(f"steps      {summary.steps} x {summary.dt_s:g} s = {summary.duration_s:g} s simulated")
    print(f"wall time  {summary.wall_s:.1f} s" + ("  (resumed)" if summary.resumed else ""))
    for k, v in summary.final_metrics.items():
        print(f"  {k:18s} {v:.6g}")
    print(f"results    {summary.results}")
    return 0


COMMANDS: dict[str, tuple[Callable[[Sequence[str]], int], str]] = {
    "presets": (_presets, "list the reference's cases"),
    "show": (_show, "print a case's resolved spec and derived values"),
    "run": (_run, "run a case from a preset or a spec file"),
    "verify": (_verify, "run the verification cases of the bond and contact models"),
    "build-native": (_build_native, "build the native LIGGGHTS driver"),
}


def main(argv: list[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help"):
        print(f"usage: rubble COMMAND [ARGS]   (rubble {__version__})\n\ncommands:")
        for name, (_, text) in COMMANDS.items():
            print(f"  {name:14s} {text}")
        return 0 if args else 2
    if args[0] == "--version":
        print(f"rubble {__version__}")
        return 0
    command = COMMANDS.get(args[0])
    if command is None:
        print(f"rubble: unknown command {args[0]!r}; try rubble --help", file=sys.stderr)
        return 2
    return command[0](args[1:])


if __name__ == "__main__":
    sys.exit(main())
