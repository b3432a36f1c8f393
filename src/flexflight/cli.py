"""Command-line interface: ``flexflight`` / ``python -m flexflight``.

Every analysis prints a human-readable summary, or with ``--json`` exactly one
JSON object on stdout. Exit status: 0 ok, 2 bad input, 3 not converged (then
nothing is printed as a result; the reason goes to stderr), 1 a failed
validation.
"""

from __future__ import annotations

import argparse
import json
import sys
import time


from flexflight.errors import FlexflightError, InputError


def _load(path: str, formulation: str | None):
    from flexflight.model import FORMULATION_CODES
    from flexflight.model_io import load_model

    model = load_model(path)
    if formulation is not None:
        if formulation not in FORMULATION_CODES:
            raise InputError("command line", "--formulation", f"one of {', '.join(FORMULATION_CODES)}", formulation)
        model = model.with_formulation(formulation)
    return model


def _cmd_static(args) -> int:
    from flexflight.analysis.static import solve_static

    model = _load(args.file, args.formulation)
    res = solve_static(model, tol=args.tol, max_iterations=args.max_iterations)
    out = {
        "converged": res.converged,
        "iterations": res.iterations,
        "load_steps": res.load_steps,
        "wall_s": res.wall_s,
        "points": {k: [float(x) for x in v] for k, v in res.points.items()},
    }
    if args.json:
        print(json.dumps(out))
    else:
        print(f"converged in {res.iterations} Newton iterations, {res.load_steps} load step(s), {res.wall_s:.3f} s")
        for name, p in out["points"].items():
            print(f"  {name:>12s}  {p[0]:12.6f} {p[1]:12.6f} {p[2]:12.6f}  m")
    return 0


def _cmd_modes(args) -> int:
    from flexflight.analysis.modes import modes

    model = _load(args.file, args.formulation)
    t0 = time.perf_counter()
    res = modes(model, count=args.count)
    out = {
        "frequencies_hz": [float(f) for f in res.frequencies_hz],
        "preloaded": res.preloaded,
        "wall_s": time.perf_counter() - t0,
    }
    if args.json:
        print(json.dumps(out))
    else:
        about = "the loaded equilibrium" if res.preloaded else "the undeformed state"
        print(f"natural frequencies about {about}:")
        for i, f in enumerate(out["frequencies_hz"], 1):
            print(f"  {i:3d}  {f:14.6f} Hz")
    return 0


def _cmd_validate(args) -> int:
    from flexflight.validation import run_all

    checks = run_all()
    rows = [c.as_dict() for c in checks]
    for r in rows:
        for k in ("value", "reference", "tolerance"):
            r[k] = float(r[k])
    ok = all(r["passed"] for r in rows)
    if args.json:
        print(json.dumps({"cases": rows, "passed": ok}))
    else:
        head = f"{'case':24s} {'quantity':10s} {'value':>13s} {'reference':>13s} {'tolerance':>11s} {'':4s} source"
        print(head)
        print("-" * len(head))
        for r in rows:
            mark = "pass" if r["passed"] else "FAIL"
            print(f"{r['case']:24s} {r['quantity']:10s} {r['value']:13.6g} {r['reference']:13.6g} "
                  f"{r['tolerance']:11.3g} {mark:4s} {r['source']}")
        print(f"{sum(r['passed'] for r in rows)} passed, {sum(not r['passed'] for r in rows)} failed")
    return 0 if ok else 1


def build_parser() -> argparse.ArgumentParser:
    from flexflight import __version__

    p = argparse.ArgumentParser(
        prog="flexflight",
        description="Geometrically-nonlinear beams (d-, s- and i-beams) for flexible-aircraft analysis. "
                    "Exit status: 0 ok, 1 a validation check failed, 2 bad input, 3 not converged.")
    p.add_argument("--version", action="version", version=f"flexflight {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("static", help="static equilibrium of a model file")
    s.add_argument("file")
    s.add_argument("--formulation", help="override every member's formulation: d (displacement-based), s (strain-based) or i (intrinsic)")
    s.add_argument("--tol", type=float, default=1e-10, help="relative residual tolerance (default 1e-10)")
    s.add_argument("--max-iterations", type=int, default=None,
                   help="iterations per load step (default: 40 for Newton, 400 for the s-beam fixed point)")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.set_defaults(func=_cmd_static)

    m = sub.add_parser("modes", help="natural frequencies about the (loaded) equilibrium")
    m.add_argument("file")
    m.add_argument("--formulation", help="override every member's formulation: d (displacement-based), s (strain-based) or i (intrinsic)")
    m.add_argument("--count", type=int, default=10, help="number of modes (default 10)")
    m.add_argument("--json", action="store_true")
    m.set_defaults(func=_cmd_modes)

    v = sub.add_parser("validate", help="run the validation suite against published and analytic references")
    v.add_argument("--json", action="store_true")
    v.set_defaults(func=_cmd_validate)
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    for opt in ("count", "max_iterations"):
        if (getattr(args, opt, 1) or 1) < 1:
            print(f"flexflight: error: command line: --{opt.replace('_', '-')}: expected an integer >= 1",
                  file=sys.stderr)
            return 2
    try:
        return args.func(args)
    except FlexflightError as exc:
        print(f"flexflight: error: {exc}", file=sys.stderr)
        return exc.exit_status
    except FileNotFoundError as exc:
        print(f"flexflight: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
