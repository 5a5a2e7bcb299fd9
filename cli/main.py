"""The ``rubble`` command line.

Subcommands are thin: each hands its arguments to the engine module that does the work.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

from engine import __version__

if TYPE_CHECKING:
    from engine.spec import CaseSpec, Issue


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
    from engine import field_cases, presets
    from engine.spec import derive

    argparse.ArgumentParser(
        prog="rubble presets",
        description="The reference's cases (Table 2) and the field cases (CB-..., engine.field_cases).",
    ).parse_args(argv)
    cols = [("case", 5, "<"), ("L x W (m)", 10, ">"), ("h (m)", 6, ">"), ("w", 2, ">"), ("d (m)", 7, ">")]
    cols += [("bonds", 8, ">"), ("cone", 6, ">"), ("t (s)", 6, ">")]
    head = " ".join(f"{n:{a}{w}}" for n, w, a in cols) + "  note"
    print("Reference cases (Table 2; dt = 1e-5 s, step break test)")
    print(head)
    print("-" * len(head))
    for name in presets.reference_names():
        s = presets.preset(name)
        der = derive(s)
        bonds = f"{s.bonds.sigma_max_pa:.0e}" if s.bonds.enabled else "none"
        cone = f"{s.cone.slope_deg:g}" + (f"/{s.cone.upper_slope_deg:g}" if s.cone.upper_slope_deg else "")
        size = f"{s.sheet.length_m:g}x{s.sheet.width_m:g}"
        print(
            f"{name:5} {size:>10} {s.sheet.thickness_m:>6g} {s.sheet.layers:>2} {der.diameter_m:>7.4g} "
            f"{bonds:>8} {cone:>6} {s.numerics.duration_s:>6g}  {presets.note(name)}"
        )
    print()
    print(
        "Field cases (one layer, auto dt; sigma_max calibrated: "
        f"sigma_f = {field_cases.SIGMA_F_PER_SIGMA_MAX} sigma_max; cone 52 = Confederation Bridge 52/78 deg; "
        "-S30: a 30 deg cone, -L60 and -L100: a 60 and a 100 m sheet)"
    )
    head = f"{'case':18} {'L x W (m)':>10} {'h (m)':>6} {'sigma_f':>10} {'sigma_max':>12} {'v (m/s)':>8}"
    head += f" {'cone':>5} {'t (s)':>6}"
    print(head)
    print("-" * len(head))
    for name in presets.field_names():
        c = field_cases.FIELD_CASES[name]
        size = f"{c.sheet_length_m:g}x{field_cases.SHEET_WIDTH_M:g}"
        print(
            f"{name:18} {size:>10} {c.thickness_m:>6g} {c.flexural_strength_pa / 1e6:>6g} MPa "
            f"{c.sigma_max_pa / 1e3:>8.1f} kPa {c.cone_speed_m_s:>8g} {c.slope_deg:>5g} {c.duration_s:>6g}"
        )
    return 0


def _load(source: str, overrides: Sequence[str]) -> CaseSpec:
    from pathlib import Path

    from engine import presets
    from engine.spec import Issue, SpecError, apply_overrides, load_spec

    path = Path(source)
    if path.suffix in (".yaml", ".yml", ".json") or path.is_file():
        spec = load_spec(path)
    else:
        try:
            spec = presets.preset(source)
        except KeyError as exc:
            raise SpecError([Issue("case", f"{exc.args[0]} (or a YAML/JSON spec file)", "error")]) from None
    return apply_overrides(spec, list(overrides)) if overrides else spec


def _checked(prog: str, source: str, overrides: Sequence[str]) -> tuple[CaseSpec | None, list[str]]:
    """The spec with its warnings, or None after printing its errors on one line (bad input: exit 2)."""
    from engine.spec import SpecError
    from engine.validation import validate

    try:
        spec = _load(source, overrides)
        issues = validate(spec)
    except SpecError as exc:
        _bad_input(prog, exc.issues)
        return None, []
    errors = [i for i in issues if i.severity == "error"]
    if errors:
        _bad_input(prog, errors)
        return None, []
    from engine.cost import cost_issues, estimate

    issues += cost_issues(spec, estimate(spec))
    return spec, [str(i) for i in issues]


def _bad_input(prog: str, issues: Sequence[Issue]) -> None:
    print(f"{prog}: " + "; ".join(f"{i.field}: {i.message}" for i in issues), file=sys.stderr)


def _show(argv: Sequence[str]) -> int:
    import json
    from dataclasses import asdict

    import yaml

    from engine.cost import estimate
    from engine.spec import derive

    parser = argparse.ArgumentParser(
        prog="rubble show", description="The resolved spec with derived values and the estimated cost."
    )
    parser.add_argument("case", help="a preset (e.g. T61) or a YAML/JSON spec file")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="PATH=VALUE")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    spec, warnings = _checked("rubble show", args.case, args.overrides)
    if spec is None:
        return 2
    out = {
        "spec": spec.model_dump(mode="json"),
        "derived": derive(spec).as_dict(),
        "estimate": asdict(estimate(spec)),
        "issues": warnings,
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
    from engine.spec import SpecError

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
    spec, warnings = _checked("rubble run", args.case, overrides)
    if spec is None:
        return 2
    for warning in warnings:
        print(f"rubble run: {warning}", file=sys.stderr)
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
    except SpecError as exc:
        print(file=sys.stderr)
        _bad_input("rubble run", exc.issues)
        return 2
    except (RunError, native.NativeError) as exc:
        print(f"\nrubble run: failed: {exc}", file=sys.stderr)
        return 1
    if not args.quiet:
        print(file=sys.stderr)
    print(f"case       {summary.name}")
    print(f"particles  {summary.particles}   bonds {summary.bonds}   ranks {summary.ranks}")
    print(f"steps      {summary.steps} x {summary.dt_s:g} s = {summary.duration_s:g} s simulated")
    print(f"wall time  {summary.wall_s:.1f} s" + ("  (resumed)" if summary.resumed else ""))
    if summary.note:
        print(f"note       {summary.note}")
    for k, v in summary.final_metrics.items():
        print(f"  {k:18s} {v:.6g}")
    print(f"results    {summary.results}")
    return 0


# --- the service (thin: each verb calls cli.client, service.serve or worker.main) ---------------


def _serve(argv: Sequence[str]) -> int:
    parser = argparse.ArgumentParser(
        prog="rubble serve", description="Run the HTTP API (settings: RUBBLE_*)."
    )
    parser.add_argument("--host")
    parser.add_argument("--port", type=int)
    parser.add_argument("--redis", action="store_true", help="start redis-server if the broker is not up")
    parser.add_argument("--worker", action="store_true", help="also start one worker process")
    args = parser.parse_args(argv)
    from service.serve import serve

    return serve(args.host, args.port, start_redis=args.redis, start_worker=args.worker)


def _worker(argv: Sequence[str]) -> int:
    from worker.main import main as worker_main

    return worker_main(argv)


def _client_parser(prog: str, text: str) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=prog, description=text)
    parser.add_argument("--url", help="the API (default $RUBBLE_URL or http://127.0.0.1:8000)")
    return parser


def _case_body(case: str, overrides: Sequence[str]) -> dict[str, object]:
    """A request body: a spec file's content, or a preset name; overrides as PATH=VALUE strings."""
    import json
    from pathlib import Path

    from engine.spec import load_spec, read_yaml

    path = Path(case)
    body: dict[str, object] = {"overrides": list(overrides)}
    if path.is_file() or path.suffix in (".yaml", ".yml", ".json"):
        # read and checked here (a file that is no spec is refused before anything is sent); sent as
        # written, the service fills in the defaults
        load_spec(path)
        body["spec"] = json.loads(path.read_text()) if path.suffix == ".json" else read_yaml(path.read_text())
    else:
        body["preset"] = case
    return body


def _show_progress(c: dict[str, object]) -> None:
    p = c["progress"]
    assert isinstance(p, dict)
    eta = f"ETA {p['eta_s']:6.0f} s" if p.get("eta_s") is not None else "ETA      ? s"
    line = f"{_bar(float(p['fraction']))} {100 * float(p['fraction']):5.1f} %  {c['status']:9s} {eta}"
    print(f"\r{line}", end="", file=sys.stderr, flush=True)


def _client_call(fn: Callable[[], int]) -> int:
    from cli.client import ApiError
    from engine.spec import SpecError

    try:
        return fn()
    except SpecError as exc:  # a spec file or a grid value that does not read
        _bad_input("rubble", exc.issues)
        return 2
    except ApiError as exc:
        print(f"rubble: {exc}", file=sys.stderr)
        return 2 if exc.status in (400, 404, 409, 413, 416, 422) else 1
    except OSError as exc:  # httpx.ConnectError is an OSError too
        print(f"rubble: cannot reach the API: {exc}", file=sys.stderr)
        return 1
    except Exception as exc:
        if type(exc).__module__.startswith("httpx"):
            print(f"rubble: cannot reach the API: {exc}", file=sys.stderr)
            return 1
        raise


def _submit(argv: Sequence[str]) -> int:
    from cli.client import RubbleClient
    from jobs.status import Status

    parser = _client_parser("rubble submit", "Submit a case to the service.")
    parser.add_argument("case", help="a preset (e.g. T61) or a YAML/JSON spec file")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="PATH=VALUE")
    parser.add_argument("--name")
    parser.add_argument("--force", action="store_true", help="run even if an identical case exists")
    parser.add_argument("--wait", action="store_true", help="follow it to the end")
    args = parser.parse_args(argv)

    def go() -> int:
        with RubbleClient(args.url) as c:
            body = _case_body(args.case, args.overrides)
            case = c.submit(name=args.name, force=args.force, **body)
            print(
                f"{case['id']}  {case['status']}" + ("  (existing identical case)" if case["cached"] else "")
            )
            if not args.wait:
                return 0
            final = c.wait(case["id"], on_update=_show_progress)
            print(file=sys.stderr)
            print(f"{final['id']}  {final['status']}" + (f": {final['error']}" if final.get("error") else ""))
            return 0 if final["status"] == Status.SUCCEEDED else 1

    return _client_call(go)


def _status(argv: Sequence[str]) -> int:
    import json

    from cli.client import RubbleClient

    parser = _client_parser("rubble status", "A case's state, or the newest cases.")
    parser.add_argument("case_id", nargs="?")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--limit", type=int, default=20)
    args = parser.parse_args(argv)

    def go() -> int:
        with RubbleClient(args.url) as c:
            if args.case_id:
                case = c.case(args.case_id)
                if args.json:
                    print(json.dumps(case, indent=2))
                    return 0
                p = case["progress"]
                print(f"{case['id']}  {case['name']}  {case['status']}  {100 * p['fraction']:.1f} %")
                print(f"  attempts {case['attempts']}  worker {case['worker']}  created {case['created_at']}")
                for key in ("error", "note"):
                    if case.get(key):
                        print(f"  {key}: {case[key]}")
                for k, v in (case.get("final_metrics") or {}).items():
                    print(f"  {k:18s} {v:.6g}")
                return 0
            page = c.cases(limit=args.limit)
            for case in page["items"]:
                frac = 100 * case["progress"]["fraction"]
                print(f"{case['id']}  {case['status']:9s} {frac:5.1f} %  {case['name']}")
            print(f"({len(page['items'])} of {page['total']})")
            return 0

    return _client_call(go)


def _wait(argv: Sequence[str]) -> int:
    from cli.client import RubbleClient
    from jobs.status import Status

    parser = _client_parser("rubble wait", "Follow a case to its end with a progress bar.")
    parser.add_argument("case_id")
    parser.add_argument("--timeout", type=float)
    args = parser.parse_args(argv)

    def go() -> int:
        with RubbleClient(args.url) as c:
            final = c.wait(args.case_id, on_update=_show_progress, timeout_s=args.timeout)
            print(file=sys.stderr)
            print(f"{final['id']}  {final['status']}" + (f": {final['error']}" if final.get("error") else ""))
            return 0 if final["status"] == Status.SUCCEEDED else 1

    return _client_call(go)


def _fetch(argv: Sequence[str]) -> int:
    from pathlib import Path

    from cli.client import ApiError, RubbleClient

    parser = _client_parser(
        "rubble fetch", "Download a case's files (default results.h5) or its metrics CSV."
    )
    parser.add_argument("case_id")
    parser.add_argument("names", nargs="*", help="artifact names (results.h5, in.case, log, cone.stl, ...)")
    parser.add_argument(
        "--all", action="store_true", help="every file of the run folder, vtk.zip (ParaView) and the previews"
    )
    parser.add_argument("--csv", action="store_true", help="the metrics as CSV")
    parser.add_argument("--out", type=Path, default=Path("."), help="folder to write to")
    args = parser.parse_args(argv)

    def go() -> int:
        with RubbleClient(args.url) as c:
            out = args.out / args.case_id
            if args.csv:
                out.mkdir(parents=True, exist_ok=True)
                (out / "metrics.csv").write_text(c.metrics_csv(args.case_id))
                print(out / "metrics.csv")
            names = [a["name"] for a in c.artifacts(args.case_id)] if args.all else list(args.names)
            if not names and not args.csv:
                names = ["results.h5"]
            for name in names:
                print(c.download(args.case_id, name, out / name))
            if args.all:
                try:  # zipped by the service from the case's vtk/ folder; a case not rendered has none
                    print(c.download(args.case_id, "vtk.zip", out / "vtk.zip"))
                except ApiError as exc:
                    print(f"rubble fetch: no vtk.zip ({exc})", file=sys.stderr)
                for p in c.previews(args.case_id):
                    print(c.download(args.case_id, p["name"], out / "previews" / p["name"], kind="previews"))
            return 0

    return _client_call(go)


def _sweep(argv: Sequence[str]) -> int:
    from cli.client import RubbleClient
    from engine.spec import read_yaml
    from jobs.status import Status

    parser = _client_parser("rubble sweep", "Submit a parameter grid, or the reference's test matrix.")
    parser.add_argument("case", nargs="?", default="T61", help="the base case: a preset or a spec file")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="PATH=VALUE")
    parser.add_argument("--grid", action="append", default=[], metavar="PATH=V1,V2,...")
    parser.add_argument("--matrix", choices=["reference", "reference+sensitivity"])
    parser.add_argument("--name", default="sweep")
    parser.add_argument("--force", action="store_true")
    parser.add_argument("--wait", action="store_true")
    args = parser.parse_args(argv)

    def go() -> int:
        import time

        grid = {}
        for item in args.grid:
            path, _, values = item.partition("=")
            grid[path.strip()] = [read_yaml(v) for v in values.split(",") if v.strip()]

        with RubbleClient(args.url) as c:
            sw = c.sweep(_case_body(args.case, args.overrides), grid, args.matrix, args.name, args.force)
            print(f"sweep {sw['id']}: {sw['total']} cases")
            if not args.wait:
                return 0
            while not sw["done"]:
                time.sleep(2)
                sw = c.sweep_status(sw["id"])
                counts = " ".join(f"{k} {v}" for k, v in sw["counts"].items() if v)
                print(
                    f"\r{_bar(sw['fraction'])} {100 * sw['fraction']:5.1f} %  {counts}",
                    end="",
                    file=sys.stderr,
                )
            print(file=sys.stderr)
            finals = {
                p["case_id"]: c.case(p["case_id"]).get("final_metrics") or {}
                for p in sw["points"]
                if p["status"] == Status.SUCCEEDED
            }
            print(_sweep_table(sw["points"], finals))
            return 0 if sw["counts"][Status.SUCCEEDED] == sw["total"] else 1

    return _client_call(go)


SWEEP_COLUMNS = ("z_max_m", "z_min_m", "sum_abs_dz_m", "broken_bonds", "peak_force_x_n", "fragments")


def _sweep_table(points: list[dict[str, Any]], finals: dict[str, dict[str, float]]) -> str:
    """The points of a finished sweep, one row each: the swept values, status, case id and final metrics."""
    from engine.results import FINAL_METRIC_LABELS

    keys = list(dict.fromkeys(k for p in points for k in p["point"]))
    head = ["#", *keys, "status", "case", *(FINAL_METRIC_LABELS[m] for m in SWEEP_COLUMNS)]
    rows = []
    for p in points:
        final = finals.get(p["case_id"], {})
        values = [f"{final[m]:.4g}" if m in final else "-" for m in SWEEP_COLUMNS]
        point = [str(p["point"].get(k, "")) for k in keys]
        rows.append([str(p["index"]), *point, p["status"], p["case_id"][:8], *values])
    widths = [max(len(r[i]) for r in [head, *rows]) for i in range(len(head))]
    return "\n".join("  ".join(cell.rjust(w) for cell, w in zip(r, widths)) for r in [head, *rows])


def _calibrate(argv: Sequence[str]) -> int:
    import json

    from engine import calibration

    parser = argparse.ArgumentParser(
        prog="rubble calibrate",
        description="Three-point bending of a bonded strip: flexural strength and effective modulus for "
        "given bond parameters, and the sigma_max for a target flexural strength.",
    )
    parser.add_argument("--layers", type=int, default=1)
    parser.add_argument("--thickness", type=float, default=1.0, help="sheet thickness h, m")
    parser.add_argument("--sigma-max", type=float, default=9e4, help="bond strength sigma_max, Pa")
    parser.add_argument("--youngs-modulus", type=float, default=1e9, help="E, Pa (kn = E/d)")
    parser.add_argument("--span", type=float, default=12.0, help="span between the supports, m")
    parser.add_argument("--target", type=float, help="target flexural strength, Pa: prints sigma_max for it")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    test = calibration.BendTest(
        layers=args.layers,
        thickness_m=args.thickness,
        span_m=args.span,
        youngs_modulus_pa=args.youngs_modulus,
        sigma_max_pa=args.sigma_max,
    )
    try:
        res = calibration.bend(test)
    except calibration.CalibrationError as exc:
        print(f"rubble calibrate: {exc}", file=sys.stderr)
        return 1
    out = res.as_dict()
    if args.target:
        out["sigma_max_for_target_pa"] = calibration.sigma_max_for(args.target, res)
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(
        f"strip: {res.particles} particles, {args.layers} layer(s), span {args.span:g} m, "
        f"{res.width_m:.3g} m of rows across"
    )
    print(
        f"flexural strength  {res.flexural_strength_pa:.4g} Pa  "
        f"({res.flexural_strength_pa / args.sigma_max:.3f} x sigma_max)"
    )
    print(f"effective modulus  {res.effective_modulus_pa:.4g} Pa")
    print(f"peak load          {res.peak_force_n:.4g} N at {1e3 * res.deflection_at_peak_m:.3g} mm")
    if args.target:
        print(
            f"sigma_max for a flexural strength of {args.target:.4g} Pa: "
            f"{out['sigma_max_for_target_pa']:.4g} Pa"
        )
    return 0


COMMANDS: dict[str, tuple[Callable[[Sequence[str]], int], str]] = {
    "presets": (_presets, "list the reference's cases and the field cases"),
    "show": (_show, "print a case's resolved spec and derived values"),
    "run": (_run, "run a case from a preset or a spec file"),
    "verify": (_verify, "run the verification cases of the bond and contact models"),
    "calibrate": (_calibrate, "three-point bending: flexural strength for given bond parameters"),
    "build-native": (_build_native, "build the native LIGGGHTS driver"),
    "serve": (_serve, "run the HTTP API (--redis, --worker start those too)"),
    "worker": (_worker, "run a worker that takes cases from the queue"),
    "submit": (_submit, "submit a case to the service"),
    "status": (_status, "a case's state, or the newest cases"),
    "wait": (_wait, "follow a case to its end with a progress bar"),
    "fetch": (_fetch, "download a case's results.h5, files or metrics CSV"),
    "sweep": (_sweep, "submit a parameter grid or the reference's test matrix"),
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
    try:
        code = command[0](args[1:])
        sys.stdout.flush()
        return code
    except BrokenPipeError:
        # the reader went away (rubble presets | head): the output was not wanted any more. Point
        # stdout at nothing so the interpreter's own flush at exit does not fail again.
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
