"""Command-line interface: ``flexflight`` / ``python -m flexflight``.

Every analysis prints a human-readable summary, or with ``--json`` exactly one
JSON object on stdout. Exit status: 0 ok, 2 bad input, 3 not converged (then
nothing is printed as a result; the reason goes to stderr), 4 a structural failure
during a run (the history written so far is kept as a partial), 1 a failed validation,
a sweep with unfinished cases or a failure of the system (a full disk), 130 / 143
interrupted by SIGINT / SIGTERM. Every error is one line on stderr, never a traceback.

Every numeric option is checked before any work (:data:`NUMERIC_OPTIONS`); long commands
say what they are doing on stderr (:mod:`flexflight.progress`) unless ``--json`` or
``--quiet``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from contextlib import nullcontext
from pathlib import Path

from flexflight.errors import FlexflightError, InputError, Interrupted
from flexflight.progress import Progress

#: bounds of every numeric option (dest -> (kind, minimum, strict minimum, maximum, meaning)); None: no bound.
#: Checked on whatever command has the option: every value finite, in its range, integers where counts.
NUMERIC_OPTIONS = {
    "tol": ("number", None, 0.0, 0.1, "a relative residual tolerance"),
    "max_iterations": ("integer", 1, None, 100000, "an iteration count"),
    "count": ("integer", 1, None, 10000, "a number of modes"),
    "modes": ("integer", 1, None, 200, "a number of modes"),
    "load_scale": ("number", -1e6, None, 1e6, "a load multiplier"),
    "density": ("number", None, 0.0, 1e3, "an air density in kg/m^3"),
    "root_angle_deg": ("number", -89.0, None, 89.0, "an angle of attack in degrees"),
    "speed": ("number", 0.0, None, 1e4, "a speed in m/s"),
    "t_end": ("number", None, 0.0, 1e6, "a time in s"),
    "dt": ("number", None, 0.0, 1e3, "a time step in s"),
    "display_rate": ("number", None, 0.0, 1e4, "a rate in Hz"),
    "mavlink_sysid": ("integer", 1, None, 255, "a MAVLink system id"),
    "workers": ("integer", 1, None, 1024, "a number of worker processes"),
    "repeat": ("integer", 1, None, 1000, "a number of repetitions"),
    "stiffness_scale": ("number", None, 0.0, 1e8, "a stiffness multiplier"),
    "web_port": ("integer", 1024, None, 65535, "a TCP port"),
    "grpc_port": ("integer", 1024, None, 65535, "a TCP port"),
}
#: what names a model file on the command line (docs/cli.md, "Names and shipped files")
MODEL_HELP = ("a model file, or the name of a shipped one: a validation case (bend45_dead) or AIRCRAFT/PART "
              "(patil_hale/wing)")
#: most steps of a gust response (``--t-end`` / ``--dt``)
MAX_GUST_STEPS = 1_000_000
#: most speeds of a flutter sweep (``--speeds``)
MAX_FLUTTER_SPEEDS = 10_000


def _option(dest: str) -> str:
    return "--" + dest.replace("_", "-")


def check_numeric_options(args) -> None:
    """Every numeric option of ``args`` within :data:`NUMERIC_OPTIONS`; one InputError otherwise."""
    for dest, (kind, lo, above, hi, what) in NUMERIC_OPTIONS.items():
        v = getattr(args, dest, None)
        if v is None or isinstance(v, bool):
            continue
        bounds = []
        if lo is not None:
            bounds.append(f">= {lo:g}")
        if above is not None:
            bounds.append(f"> {above:g}")
        if hi is not None:
            bounds.append(f"<= {hi:g}")
        expected = f"{what}: {'an integer' if kind == 'integer' else 'a finite number'} {' and '.join(bounds)}"
        ok = isinstance(v, (int, float)) and math.isfinite(v)
        ok = ok and (lo is None or v >= lo) and (above is None or v > above) and (hi is None or v <= hi)
        if not ok:
            raise InputError("command line", _option(dest), expected, v)


def _load(path: str, formulation: str | None):
    from flexflight.model import FORMULATION_CODES
    from flexflight.model_io import load_model
    from flexflight.paths import find_file

    model = load_model(find_file(path, "model")[0])
    if formulation is not None:
        if formulation not in FORMULATION_CODES:
            raise InputError("command line", "--formulation", f"one of {', '.join(FORMULATION_CODES)}", formulation)
        model = model.with_formulation(formulation)
    return model


def _elements(model) -> int:
    return sum(m.elements for m in model.members)


def _cmd_static(args) -> int:
    from flexflight.analysis.static import solve_static

    model = _load(args.file, args.formulation)
    if args.solver is not None:
        import dataclasses

        from flexflight.model import STATIC_SOLVERS

        if args.solver not in STATIC_SOLVERS:
            raise InputError("command line", "--solver", f"one of {', '.join(STATIC_SOLVERS)}", args.solver)
        model = dataclasses.replace(model, static=dataclasses.replace(model.static, solver=args.solver))
    with args.progress.while_slow(f"solving the static equilibrium of {args.file} ({_elements(model)} elements)"):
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
    with args.progress.while_slow(f"computing {args.count} modes of {args.file} ({_elements(model)} elements)"):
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

    progress = args.progress

    def on_case(k, n, name):
        progress.say(f"validate [{k + 1}/{n}] {name}")

    checks = run_all(on_case=on_case)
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


def _cmd_sweep(args) -> int:
    from flexflight.sweep import inspect_folder, load_sweep, run_sweep

    if args.workers is not None and args.scheduler is not None:
        raise InputError("command line", "--workers", "no --workers with --scheduler (the cluster has its own)",
                         args.workers)
    from flexflight.paths import find_file

    sweep = load_sweep(find_file(args.sweep, "sweep")[0])
    inspect_folder(args.out, sweep)  # a folder that would be refused is refused before anything else
    log = args.progress.stream
    if log is not None:
        print(f"{sweep.title or sweep.source}: {len(sweep.cases)} cases -> {args.out}", file=log, flush=True)
    res = run_sweep(sweep, args.out, scheduler=args.scheduler, workers=args.workers, log=log)
    if args.json:
        print(json.dumps(res))
    else:
        counts = ", ".join(f"{n} {k}" for k, n in sorted(res["statuses"].items())) or "none"
        print(f"{res['cases']} cases: {res['skipped']} already in {res['results']}, {res['run']} run ({counts})"
              f" in {res['wall_s']:.1f} s" + (f" on {res['workers']} workers" if res["workers"] else ""))
        if res["envelope"]:
            print(f"envelope: {res['envelope']}")
        for u in res["unfinished"]:
            print(f"not run: {u['id']} {u['parameters']}: {u['error']}", file=sys.stderr)
    if res["unfinished"]:
        print(f"flexflight: error: {len(res['unfinished'])} case(s) could not be run (not recorded: run the sweep "
              "again to retry them)", file=sys.stderr)
        return 1
    return 0


def _cmd_bench(args) -> int:
    from flexflight.bench import format_table, run_suite

    res = run_suite(quick=args.quick, repeat=args.repeat, log=args.progress.stream)
    print(json.dumps(res) if args.json else format_table(res))
    return 0


def _aero_kw(args, model) -> dict:
    """Keyword arguments of AeroelasticSystem from the common aeroelastic options."""
    import math

    from flexflight.model import AERO_MODELS, UNSTEADY_MODELS

    if model.aero is None:
        raise InputError(model.source, "aero", "an [aero] table with at least one lifting surface")
    kw = {}
    if args.unsteady is not None:
        if args.unsteady not in UNSTEADY_MODELS:
            raise InputError("command line", "--unsteady", f"one of {', '.join(UNSTEADY_MODELS)}", args.unsteady)
        kw["unsteady"] = args.unsteady
    if args.density is not None:
        kw["density"] = args.density
    if args.root_angle_deg is not None:
        kw["root_angle"] = math.radians(args.root_angle_deg)
    if args.aero is not None:
        if args.aero not in AERO_MODELS:
            raise InputError("command line", "--aero", f"one of {', '.join(AERO_MODELS)}", args.aero)
        kw["aero_model"] = args.aero
    return kw


def _speed(args, model) -> float:
    if getattr(args, "speed", None) is not None:
        return float(args.speed)  # checked with the other numeric options
    u = model.aero.speed
    if not (isinstance(u, (int, float)) and math.isfinite(u) and u >= 0):
        raise InputError(model.source, "aero.speed", "a speed >= 0 in m/s (or --speed on the command line)", u)
    return float(u)


def _cmd_flutter(args) -> int:
    import numpy as np

    from flexflight.analysis.aeroelastic import ModeCountError, flutter_sweep
    from flexflight.outputs import OutputFile, check_output

    if args.plot:
        check_output(args.plot, key="--plot", force=args.force)
    model = _load(args.file, None)
    kw = _aero_kw(args, model)
    if kw.get("aero_model", model.aero.model) != "strip":
        raise InputError("command line" if "aero_model" in kw else model.source,
                         "--aero" if "aero_model" in kw else "aero.model",
                         "'strip' for flutter (the vortex lattice's correction is steady and not linearised: frozen, "
                         "it would leave the perturbations' induced wash out)", kw.get("aero_model", model.aero.model))
    speeds = None
    if args.speeds is not None:
        a, b, n = args.speeds
        if not (all(map(math.isfinite, (a, b, n))) and 0 <= a < b and 2 <= n <= MAX_FLUTTER_SPEEDS
                and float(n).is_integer()):
            raise InputError("command line", "--speeds", "FIRST LAST COUNT in m/s, finite, with 0 <= FIRST < LAST "
                             f"and COUNT an integer 2..{MAX_FLUTTER_SPEEDS}", args.speeds)
        speeds = np.linspace(a, b, int(n))
    elif model.aero.flutter_speeds is None:
        raise InputError(model.source, "aero.flutter_speeds", "[first, last, count] (or --speeds on the command line)")
    if args.plot:
        try:
            import matplotlib

            matplotlib.use("Agg")
            import matplotlib.pyplot as plt
        except ImportError:
            raise InputError("command line", "--plot", "matplotlib installed (pip install matplotlib)") from None
    progress = args.progress

    def on_speed(k, n, u):
        progress.say(f"flutter [{k + 1}/{n}] {u:g} m/s")

    try:
        res = flutter_sweep(model, speeds, n_modes=args.modes, load_scale=args.load_scale, on_speed=on_speed, **kw)
    except ModeCountError as exc:
        raise InputError("command line", "--modes", f"at most the {exc.available} oscillatory modes the wing has "
                         f"at {exc.speed:g} m/s", args.modes) from None
    out = res.as_dict()
    if args.plot:
        fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
        for j in range(res.frequencies.shape[1]):
            ax[0].plot(res.speeds, res.frequencies[:, j], label=f"mode {j + 1}")
            ax[1].plot(res.speeds, res.damping_ratios[:, j])
        for a in ax:
            if res.flutter_speed is not None:
                a.axvline(res.flutter_speed, color="k", lw=0.8, ls="--")
            if res.divergence_speed is not None:
                a.axvline(res.divergence_speed, color="r", lw=0.8, ls=":")
            a.set_xlabel("speed (m/s)")
        ax[0].set_ylabel("frequency (rad/s)")
        ax[1].set_ylabel("damping ratio -Re/|lambda|")
        ax[1].axhline(0, color="k", lw=0.5)
        ax[0].legend(fontsize=8)
        fig.suptitle(f"{model.source}: V-f and V-g (dashed: flutter, dotted: divergence)")
        fig.tight_layout()
        with OutputFile(args.plot, key="--plot", force=args.force, text=False) as png:
            fig.savefig(png.fh, dpi=110, format="png")
        plt.close(fig)
        out["plot"] = args.plot
    if args.json:
        print(json.dumps(out))
    else:
        fs = "none in the range" if res.flutter_speed is None else \
            f"{res.flutter_speed:.4f} m/s at {res.flutter_frequency:.4f} rad/s (mode {res.flutter_mode + 1})"
        ds = "none in the range" if res.divergence_speed is None else f"{res.divergence_speed:.4f} m/s"
        print(f"flutter:    {fs}")
        print(f"divergence: {ds}")
        print(f"{'speed':>8s}  " + "  ".join(f"{'mode ' + str(j + 1) + ' w, Re':>20s}" for j in range(args.modes)))
        for i, u in enumerate(res.speeds):
            cells = "  ".join(f"{res.frequencies[i, j]:9.4f} {res.dampings[i, j]:10.4f}" for j in range(args.modes))
            print(f"{u:8.3f}  {cells}")
        print(f"({res.wall_s:.2f} s)")
    return 0


def _cmd_aerostatic(args) -> int:
    from flexflight.aero.system import AeroelasticSystem
    from flexflight.analysis.aeroelastic import equilibrium

    model = _load(args.file, None)
    kw = _aero_kw(args, model)
    t0 = time.perf_counter()
    with args.progress.while_slow(f"solving the aeroelastic equilibrium of {args.file}"):
        system = AeroelasticSystem(model, speed=_speed(args, model), gust=None, **kw)
        eq = equilibrium(system)
    strips = system.strip_outputs(eq.y)
    root = system.root_load(eq.y)
    out = {
        "converged": True,
        "speed_m_s": system.speed,
        "density_kg_m3": system.density,
        "aero_model": system.aero_model,
        "iterations": eq.iterations,
        "load_steps": eq.load_steps,
        "lattice_passes": eq.lattice_passes,
        "points": {k: [float(x) for x in v] for k, v in system.point_positions(eq.y).items()},
        "root_force_n": [float(x) for x in root[:3]],
        "root_moment_nm": [float(x) for x in root[3:]],
        "strips": {"position_m": strips["positions"].tolist(), "alpha_rad": strips["alpha"].tolist(),
                   "cl": strips["cl"].tolist(), "lift_n_per_m": strips["lift_per_length"].tolist()},
        "wall_s": time.perf_counter() - t0,
    }
    if args.json:
        print(json.dumps(out))
    else:
        print(f"static aeroelastic equilibrium at {system.speed:g} m/s, rho = {system.density:g} kg/m^3: "
              f"{eq.iterations} Newton iterations, {eq.load_steps} step(s)"
              + (f", {eq.lattice_passes} vortex-lattice passes" if eq.lattice_passes else ""))
        for name, p in out["points"].items():
            print(f"  {name:>12s}  {p[0]:12.6f} {p[1]:12.6f} {p[2]:12.6f}  m")
        print(f"  root force  {root[0]:12.4f} {root[1]:12.4f} {root[2]:12.4f}  N")
        print(f"  root moment {root[3]:12.4f} {root[4]:12.4f} {root[5]:12.4f}  N m")
    return 0


def _cmd_gust(args) -> int:
    import csv

    import numpy as np

    from flexflight.aero.system import AeroelasticSystem
    from flexflight.analysis.aeroelastic import gust_response

    model = _load(args.file, None)
    kw = _aero_kw(args, model)
    if model.aero.gust is None:
        raise InputError(model.source, "aero.gust", "a gust table [aero.gust] for a gust run")
    if args.dt > args.t_end or args.t_end / args.dt > MAX_GUST_STEPS:
        raise InputError("command line", "--dt", f"a time step <= --t-end and at least --t-end / {MAX_GUST_STEPS:,}",
                         args.dt)

    from flexflight.analysis.aeroelastic import tip_point
    from flexflight.outputs import OutputFile

    output = OutputFile(args.out, force=args.force) if args.out else nullcontext()
    system = AeroelasticSystem(model, speed=_speed(args, model), **kw)
    tip = tip_point(model)
    progress = args.progress
    n_steps = max(1, int(round(args.t_end / args.dt)))
    progress.start(f"gust response at {system.speed:g} m/s: {n_steps} steps of {args.dt:g} s")
    count = [0]
    with output as hist:
        writer = None
        if hist is not None:
            writer = csv.writer(hist.fh)
            writer.writerow(["t_s", "tip_dx_m", "tip_dy_m", "tip_dz_m", "root_fx_n", "root_fy_n", "root_fz_n",
                             "root_mx_nm", "root_my_nm", "root_mz_nm"])

        def write(t, y):  # results go to disk as they are computed
            if writer is not None:
                d = system.point_positions(y)[tip] - model.points[tip]
                writer.writerow([f"{t:.9g}"] + [f"{v:.9g}" for v in d] + [f"{v:.9g}" for v in system.root_load(y, t)])
                hist.fh.flush()
            progress.fraction(count[0], n_steps, f"t = {t:.3f} s")
            count[0] += 1

        res = gust_response(system, t_end=args.t_end, dt=args.dt, on_step=write)
    dz = res.tip_displacement[:, 2]
    mom = np.linalg.norm(res.root_load[:, 3:], axis=1)
    out = {
        "speed_m_s": system.speed,
        "steps": int(len(res.t) - 1),
        "sim_time_s": float(res.t[-1]),
        "wall_s": res.wall_s,
        "tip_displacement_initial_m": res.tip_displacement[0].tolist(),
        "max_tip_displacement_z_m": float(dz.max()),
        "min_tip_displacement_z_m": float(dz.min()),
        "max_root_moment_nm": float(mom.max()),
        "root_moment_initial_nm": float(mom[0]),
        "mean_iterations": float(np.mean(res.iterations[1:])) if len(res.t) > 1 else 0.0,
        "gust": model.aero.gust.describe() if hasattr(model.aero.gust, "describe") else None,
        "output": args.out,
    }
    if args.json:
        print(json.dumps(out))
    else:
        print(f"gust response at {system.speed:g} m/s: {out['steps']} steps of {args.dt:g} s in {res.wall_s:.2f} s")
        print(f"  tip z: {dz[0]:.4f} m at rest, {dz.min():.4f} .. {dz.max():.4f} m")
        print(f"  root moment: {mom[0]:.2f} N m at rest, max {mom.max():.2f} N m")
    return 0


def _cmd_run_script(args) -> int:
    """``flexflight run --jsbsim-script SCRIPT --overlay OVERLAY``: a JSBSim script with the overlay's flexible wings."""
    from flexflight.flight.native import run_jsbsim_script
    from flexflight.outputs import check_output

    if args.scenario is not None:
        raise InputError("flexflight run", "scenario", "either a scenario or --jsbsim-script, not both", args.scenario)
    if args.overlay is None:
        raise InputError("flexflight run", "--overlay", "an overlay file naming the JSBSim aircraft's flexible wings "
                         "with --jsbsim-script (docs/model-format.md, \"Overlay files\")")
    out = None if args.out is None else check_output(args.out, key="--out", force=args.force)
    summary = run_jsbsim_script(args.jsbsim_script, args.overlay, out=out, force=args.force, flexible=not args.rigid,
                                stiffness_scale=args.stiffness_scale, progress=args.progress)
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"{summary['script']} with {summary['overlay']} ({'rigid' if args.rigid else 'flexible'} wings)")
        print(f"  {summary['sim_time_s']:.2f} s simulated in {summary['wall_s']:.2f} s "
              f"({summary['jsbsim_steps']} JSBSim steps, {len(summary['trims'])} trims with the wings at equilibrium)")
        print(f"  max tip deflection {summary['tip']:.4f} m, max root bending moment {summary['root_moment']:.1f} N m, "
              f"load factor {summary['load_factor_min']:.3f} .. {summary['load_factor_max']:.3f}")
        if summary["output"]:
            print(f"  history: {summary['output']}")
    return 0


def _cmd_export_jsbsim(args) -> int:
    from flexflight.flight.aircraft import load_aircraft
    from flexflight.flight.export import export_jsbsim
    from flexflight.paths import aircraft_dir

    path = args.aircraft
    from pathlib import Path

    p = Path(path)
    if p.is_dir():
        p = p / "aircraft.toml"
    elif not p.exists() and (aircraft_dir() / path / "aircraft.toml").is_file():
        p = aircraft_dir() / path / "aircraft.toml"
    if not p.is_file():
        raise InputError(str(path), "aircraft", "an aircraft folder with an aircraft.toml, or the file itself")
    root = export_jsbsim(load_aircraft(p), args.out, force=args.force)
    if args.json:
        print(json.dumps({"root": str(root)}))
    else:
        print(f"JSBSim root written: {root} (aircraft/{load_aircraft(p).name}/, engine/, systems/)")
    return 0


def _cmd_stability(args) -> int:
    from flexflight.flight.stability import stability_report

    speeds = None
    if args.speed is not None and args.speeds is not None:
        raise InputError("<command line>", "--speed/--speeds", "one of --speed V and --speeds A:B:N")
    if args.speed is not None:
        speeds = [args.speed]
    elif args.speeds is not None:
        try:
            a, b, n = args.speeds.split(":")
            speeds = [float(a) + (float(b) - float(a)) * k / max(int(n) - 1, 1) for k in range(int(n))]
        except ValueError:
            raise InputError("<command line>", "--speeds", "FIRST:LAST:COUNT, e.g. 20:35:4", args.speeds) from None
    res = stability_report(args.target, speeds=speeds, altitude=args.altitude, rigid=args.rigid, npz=args.npz)
    if args.json:
        print(json.dumps(res))
    else:
        for e in res.get("speeds", [res]):
            t = e["trim"]
            print(f"{e['speed_m_s']:g} m/s, {t['altitude_m']:g} m: alpha {t['alpha_deg']:.4f} deg, elevator "
                  f"{t['elevator_deg']:.4f} deg, throttle {t['throttle']:.4f} ({'rigid' if res['rigid'] else 'flexible'})")
            for m in e["modes"]:
                re_, im = m["eigenvalue"]
                print(f"  {m['name']:<20} {re_:+.5f} {im:+.5f}j 1/s  {m['frequency_hz']:.4f} Hz  zeta "
                      f"{m['damping_ratio']:+.4f}")
        for ins in res.get("instabilities", []):
            print(f"unstable: {ins['mode']} from {ins['speed_m_s']:g} m/s")
    return 0


def _cmd_run(args) -> int:
    from flexflight.flight.run import run_scenario
    from flexflight.flight.scenario import load_scenario
    from flexflight.telemetry import build_observers
    from flexflight.warmup import ahead

    from flexflight.outputs import check_output

    if args.jsbsim_script is not None:
        return _cmd_run_script(args)
    if args.scenario is None:
        raise InputError("flexflight run", "scenario", "a scenario file, or --jsbsim-script SCRIPT --overlay OVERLAY")
    if args.overlay is not None or args.stiffness_scale is not None:
        raise InputError("flexflight run", "--overlay" if args.overlay is not None else "--stiffness-scale",
                         "no --overlay or --stiffness-scale with a scenario (they go with --jsbsim-script)")
    from flexflight.paths import find_file

    path, named = find_file(args.scenario, "scenario")
    # a scenario named (hale_gust) writes its run.output here; one given as a path, beside itself
    sc = load_scenario(path, output_dir=Path.cwd() if named else None)
    out = None
    if args.out is not None:
        out = check_output(args.out, key="--out", force=args.force)
    elif sc.output is not None:
        out = check_output(sc.output, source=sc.source, key="run.output", force=args.force)
    if args.rrd is not None:
        check_output(args.rrd, key="--rrd", force=args.force)
    if args.plot is not None:
        if out is None:
            raise InputError("command line", "--plot", "a history to draw: --out FILE (the scenario has no "
                             "run.output)", args.plot)
        check_output(args.plot, key="--plot", force=args.force)
    flexible = None if not args.rigid else False
    observers = build_observers(rrd=args.rrd, spawn=args.spawn, rerun_url=args.rerun_url,
                                display_rate=args.display_rate, mavlink=args.mavlink, mavlink_sysid=args.mavlink_sysid,
                                mavlink_rates=args.mavlink_rate, mavlink_origin=args.mavlink_origin, pilot=args.pilot,
                                realtime=args.realtime, mavlink_key_file=args.mavlink_key_file,
                                mavlink_remote=args.mavlink_remote, force=args.force, progress=args.progress,
                                flightgear=args.flightgear)
    try:
        # a first run compiles the coupled step's kernels in a second process while it trims (flexflight.warmup)
        with ahead(path) if (sc.flexible and not args.rigid) else nullcontext():
            summary = run_scenario(sc, out=out, force=args.force, flexible=flexible, progress=args.progress,
                                   observers=observers)
        if args.plot is not None:
            from flexflight.plot import plot_histories

            summary["plot"] = str(plot_histories([out], args.plot, title=sc.title or None, force=args.force))
        _print_run(args, sc, summary)
    finally:
        for o in observers:  # a MAVLink link's heartbeat lasts until here (the ground station keeps its link)
            shutdown = getattr(o, "shutdown", None)
            if shutdown is not None:
                shutdown()
    return 0


def _cmd_warmup(args) -> int:
    import dataclasses

    from flexflight.flight.run import run_scenario
    from flexflight.flight.scenario import load_scenario
    from flexflight.paths import scenarios_dir
    from flexflight.warmup import ahead

    from flexflight.paths import find_file

    names = args.scenarios or [str(scenarios_dir() / "hale_gust.toml")]
    for name in names:
        path, _ = find_file(name, "scenario")
        sc = load_scenario(path)
        args.progress.say(f"compiling the kernels of {sc.source} (trim and one structural step)")
        one = dataclasses.replace(sc, duration=sc.substeps * sc.jsbsim_dt)
        with ahead(path) if sc.flexible else nullcontext():
            run_scenario(one, progress=args.progress)
    print(f"kernels compiled and cached for {len(names)} scenario{'s' if len(names) != 1 else ''}")
    return 0


def _print_run(args, sc, summary) -> None:
    out = summary["output"]
    if args.json:
        print(json.dumps(summary))
    else:
        t = summary["trim"]
        print(f"{sc.title or sc.source}")
        print(f"  trim ({'flexible' if t['flexible'] else 'rigid'}): alpha {t['alpha_deg']:.3f} deg, "
              f"elevator {t['elevator_deg']:.3f} deg, throttle {t['throttle']:.3f}, tip {t['tip_displacement_m']:.3f} m")
        print(f"  {summary['sim_time_s']:.2f} s simulated in {summary['run_wall_s']:.2f} s "
              f"({summary['real_time_factor']:.2f}x real time)")
        print(f"  max tip deflection {summary['max_tip_deflection_m']:.3f} m, max root bending moment "
              f"{summary['max_root_bending_moment_nm']:.1f} N m, load factor {summary['min_load_factor']:.3f} .. "
              f"{summary['max_load_factor']:.3f}")
        if out:
            print(f"  history: {out}")
        if args.rrd:
            print(f"  recording: {args.rrd} (flexflight replay {args.rrd})")
        if summary.get("plot"):
            print(f"  figure: {summary['plot']}")


def _cmd_plot(args) -> int:
    from flexflight.plot import plot_histories

    path = plot_histories(args.histories, args.out, labels=args.label, title=args.title, force=args.force)
    if args.json:
        print(json.dumps({"figure": str(path), "histories": args.histories}))
    else:
        print(f"figure: {path}")
    return 0


def _cmd_examples(args) -> int:
    import shutil

    from flexflight.outputs import check_output
    from flexflight.paths import example, examples

    if args.name is None:
        if args.to is not None:
            raise InputError("command line", "--to", "NAME too (the example to copy)", args.to)
        every = examples()
        if args.json:
            print(json.dumps({"examples": [e.as_dict() for e in every]}))
        else:
            for kind in ("scenario", "sweep", "aircraft", "validation"):
                rows = [e for e in every if e.kind == kind]
                print(f"{kind} ({len(rows)}):")
                for e in rows:
                    print(f"  {e.name:22s} {e.title}")
            print("run one by name (flexflight run hale_gust); copy one here to edit it: flexflight examples NAME")
        return 0
    e = example(args.name)
    folder = Path(args.to or ".")
    if not folder.is_dir():
        raise InputError("command line", "--to", "an existing folder", str(folder))
    dest = folder / e.path.name
    if e.kind == "aircraft":  # the whole folder: aircraft.toml and the files it names
        if dest.exists() and not args.force:
            raise InputError("command line", "NAME", f"a folder that does not exist yet ({dest} does: --force "
                             "replaces it)", e.name)
        if dest.exists():
            shutil.rmtree(dest) if dest.is_dir() and not dest.is_symlink() else dest.unlink()
        shutil.copytree(e.path, dest, ignore=shutil.ignore_patterns("__pycache__"))
    else:
        dest = check_output(dest, key="NAME", force=args.force)
        shutil.copyfile(e.path, dest)
    out = {"kind": e.kind, "name": e.name, "copied": str(dest)}
    if args.json:
        print(json.dumps(out))
    else:
        print(f"copied the {e.kind} {e.name} to {dest}")
    return 0


def _cmd_replay(args) -> int:
    from flexflight.telemetry.rerun_log import replay

    if not args.web and (args.web_port is not None or args.grpc_port is not None):
        raise InputError("command line", "--web-port/--grpc-port", "--web too", args.web_port or args.grpc_port)
    kw = {k: v for k, v in (("web_port", args.web_port), ("grpc_port", args.grpc_port)) if v is not None}
    return replay(args.file, web=args.web, **kw)


class _Parser(argparse.ArgumentParser):
    """argparse with the package's one-line errors (``flexflight: error: command line: ...``, exit status 2)."""

    def error(self, message):
        self.exit(2, f"flexflight: error: command line: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    from flexflight import __version__

    p = _Parser(
        prog="flexflight",
        description="Geometrically-nonlinear beams (d-, s- and i-beams) for flexible-aircraft analysis. "
                    "Exit status: 0 ok, 1 a validation check failed (or a sweep left cases unfinished), 2 bad input, "
                    "3 not converged, 4 a structural failure during a run, 130/143 interrupted (SIGINT/SIGTERM).")
    p.add_argument("--version", action="version", version=f"flexflight {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--quiet", "-q", action="store_true", help="no progress on stderr (errors still go there)")

    def command(name, **kw):
        return sub.add_parser(name, parents=[common], **kw)

    def force_opt(q):
        q.add_argument("--force", action="store_true", help="replace existing output files (default: refuse)")

    s = command("static", help="static equilibrium of a model file")
    s.add_argument("file", help=MODEL_HELP)
    s.add_argument("--formulation", help="override every member's formulation: d (displacement-based), s (strain-based) or i (intrinsic)")
    s.add_argument("--tol", type=float, default=1e-10, help="relative residual tolerance, in (0, 0.1] (default 1e-10)")
    s.add_argument("--max-iterations", type=int, default=None,
                   help="iterations per load step (default: 40 for Newton, 400 for the s-beam fixed point)")
    s.add_argument("--solver", help="the s-beams' static iteration: newton (default) or fixed_point "
                   "(default: the file's static.solver)")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.set_defaults(func=_cmd_static)

    m = command("modes", help="natural frequencies about the (loaded) equilibrium")
    m.add_argument("file", help=MODEL_HELP)
    m.add_argument("--formulation", help="override every member's formulation: d (displacement-based), s (strain-based) or i (intrinsic)")
    m.add_argument("--count", type=int, default=10, help="number of modes (default 10)")
    m.add_argument("--json", action="store_true")
    m.set_defaults(func=_cmd_modes)

    def aero_opts(q):
        q.add_argument("--unsteady", help="circulatory lift model: quasi_steady, wagner or peters (default: the file's)")
        q.add_argument("--aero", help="aerodynamic model: strip, or vlm (strips corrected by a vortex lattice on the "
                       "deformed wing; default: the file's aero.model)")
        q.add_argument("--density", type=float, help="air density in kg/m^3 (default: the file's aero.density)")
        q.add_argument("--root-angle-deg", type=float, help="free-stream angle of attack at the root in degrees")
        q.add_argument("--json", action="store_true", help="print one JSON object")

    f = command("flutter", help="flutter and divergence speed sweep of a clamped wing model")
    f.add_argument("file", help=MODEL_HELP)
    f.add_argument("--speeds", type=float, nargs=3, metavar=("FIRST", "LAST", "COUNT"),
                   help="speed sweep in m/s (default: the file's aero.flutter_speeds)")
    f.add_argument("--modes", type=int, default=6, help="modes tracked (default 6)")
    f.add_argument("--plot", metavar="PNG", help="write the V-f / V-g plot (matplotlib)")
    f.add_argument("--load-scale", type=float, default=1.0,
                   help="multiplier of the model's loads, e.g. a tip force that deforms the wing (default 1)")
    force_opt(f)
    aero_opts(f)
    f.set_defaults(func=_cmd_flutter)

    a = command("aerostatic", help="static aeroelastic equilibrium of a wing model")
    a.add_argument("file", help=MODEL_HELP)
    a.add_argument("--speed", type=float, help="free-stream speed in m/s (default: the file's aero.speed)")
    aero_opts(a)
    a.set_defaults(func=_cmd_aerostatic)

    g = command("gust", help="time response of a wing model to the file's [aero.gust]")
    g.add_argument("file", help=MODEL_HELP)
    g.add_argument("--speed", type=float, help="free-stream speed in m/s (default: the file's aero.speed)")
    g.add_argument("--t-end", type=float, default=2.0, help="duration in s (default 2)")
    g.add_argument("--dt", type=float, default=0.005, help="time step in s (default 0.005)")
    g.add_argument("--out", help="CSV file written step by step (tip displacement, root loads)")
    force_opt(g)
    aero_opts(g)
    g.set_defaults(func=_cmd_gust)

    r = command("run", help="trim the aircraft and fly a scenario (JSBSim + flexible wings), or run a JSBSim script "
                "with a JSBSim aircraft's flexible wings (--jsbsim-script, --overlay)")
    r.add_argument("scenario", nargs="?", help="a scenario file, or the name of a shipped one (hale_gust; flexflight "
                   "examples lists them)")
    r.add_argument("--jsbsim-script", metavar="SCRIPT", help="a JSBSim script (<runscript>) to run instead of a "
                   "scenario, with the flexible wings of --overlay")
    r.add_argument("--overlay", metavar="FILE", help="overlay file: a JSBSim aircraft's flexible wings "
                   "(docs/model-format.md)")
    r.add_argument("--stiffness-scale", type=float, metavar="X", help="multiply the overlay wings' stiffness "
                   "(with --jsbsim-script; 1e3: the stiff limit)")
    r.add_argument("--out", help="CSV time history, written as the run goes (default: the scenario's run.output)")
    force_opt(r)
    r.add_argument("--rigid", action="store_true", help="rigid wings: JSBSim alone (plus the gust increment)")
    r.add_argument("--json", action="store_true", help="print one JSON summary")
    r.add_argument("--plot", metavar="FILE", help="at the end, draw the history into FILE (.png), as flexflight "
                   "plot does")
    t = r.add_argument_group("telemetry (docs/telemetry.md)")
    t.add_argument("--rrd", metavar="FILE", help="record the run with Rerun to FILE (.rrd)")
    t.add_argument("--spawn", action="store_true", help="show the run live in a Rerun viewer (bound to 127.0.0.1)")
    t.add_argument("--rerun-url", metavar="URL", help="stream to a Rerun viewer or server, e.g. "
                   "rerun+http://127.0.0.1:9876/proxy")
    t.add_argument("--display-rate", type=float, metavar="HZ", help="Rerun geometry frames per simulated second "
                   "(default 10; the time series get every step)")
    t.add_argument("--mavlink", metavar="URL", help="stream MAVLink 2 to a ground station: udpout:HOST:PORT "
                   "(e.g. udpout:127.0.0.1:14550) or listen with udpin:HOST:PORT")
    t.add_argument("--mavlink-sysid", type=int, metavar="N", help="MAVLink system id (default 1)")
    t.add_argument("--mavlink-rate", action="append", metavar="NAME=HZ",
                   help="rate of one MAVLink stream (repeatable; 0 switches it off), e.g. attitude=20")
    t.add_argument("--mavlink-origin", metavar="LAT,LON", help="geodetic position of the start point in degrees "
                   "(default -35.363262,149.165237, ArduPilot SITL's home)")
    t.add_argument("--mavlink-key-file", metavar="FILE", help="MAVLink 2 signing key (64 hex digits, or a passphrase "
                   "hashed with SHA-256 as MAVProxy's 'signing setup' does); also $FLEXFLIGHT_MAVLINK_KEY. Then every "
                   "message is signed and only signed messages are accepted")
    t.add_argument("--mavlink-remote", action="store_true", help="allow a MAVLink address that is not loopback "
                   "(listening on, or sending from, a network interface: reachable from other machines)")
    t.add_argument("--pilot", action="store_true", help="MANUAL_CONTROL / RC_CHANNELS_OVERRIDE from the ground "
                   "station drive elevator, aileron and rudder (needs udpout:HOST:PORT or a signing key)")
    t.add_argument("--realtime", action="store_true", help="pace the run to the wall clock")
    t.add_argument("--flightgear", metavar="udp:HOST:PORT", help="stream the flight to FlightGear with JSBSim's "
                   "FlightGear output (native-fdm), e.g. udp:127.0.0.1:5500; watch with fgfs --fdm=null "
                   "--native-fdm=socket,in,20,,5500,udp (and --realtime here)")
    r.set_defaults(func=_cmd_run)

    st = command("stability", help="modes of the trimmed free-flying aircraft (flexible, or --rigid): its linearisation")
    st.add_argument("target", metavar="SCENARIO_OR_AIRCRAFT")
    st.add_argument("--speed", type=float, help="speed in m/s (default: the scenario's, or 25)")
    st.add_argument("--speeds", metavar="A:B:N", help="a speed sweep: N speeds from A to B m/s")
    st.add_argument("--altitude", type=float, help="altitude in m (default: the scenario's, or 20000)")
    st.add_argument("--rigid", action="store_true", help="the rigid aircraft (JSBSim's model alone)")
    st.add_argument("--npz", metavar="FILE", help="write A, B and the state and input names (numpy .npz)")
    st.add_argument("--json", action="store_true", help="print one JSON object")
    st.set_defaults(func=_cmd_stability)

    e = command("export-jsbsim", help="write a flexflight aircraft as an ordinary JSBSim root that plain JSBSim "
                "flies rigidly")
    e.add_argument("aircraft", help="aircraft folder (or its aircraft.toml)")
    e.add_argument("out", help="the JSBSim root folder to write (aircraft/<name>/, engine/, systems/)")
    force_opt(e)
    e.add_argument("--json", action="store_true")
    e.set_defaults(func=_cmd_export_jsbsim)

    pl = command("plot", help="draw run histories (tip deflection, root moment, load factor, alpha, altitude, the "
                 "lift at the peak load), several overlaid")
    pl.add_argument("histories", nargs="+", metavar="HISTORY", help="history CSV files (flexflight run --out)")
    pl.add_argument("--out", required=True, help="the figure (.png)")
    pl.add_argument("--label", action="append", help="a legend label per history, in their order (default: the "
                    "file names)")
    pl.add_argument("--title", help="the figure's title")
    force_opt(pl)
    pl.add_argument("--json", action="store_true", help="print one JSON object")
    pl.set_defaults(func=_cmd_plot)

    rp = sub.add_parser("replay", help="open a Rerun recording (flexflight run --rrd FILE) in the viewer, or serve "
                        "it to a browser (--web)")
    rp.add_argument("file", help="a Rerun recording (.rrd)")
    rp.add_argument("--web", action="store_true", help="serve Rerun's web viewer on 127.0.0.1 and print its address "
                    "(no display needed; Ctrl-C stops it)")
    rp.add_argument("--web-port", type=int, metavar="PORT", help="the web viewer's HTTP port (default 9090)")
    rp.add_argument("--grpc-port", type=int, metavar="PORT", help="the port the web viewer reads the recording from "
                    "(default 9877)")
    rp.set_defaults(func=_cmd_replay)

    ex = command("examples", help="list the shipped scenarios, sweeps, aircraft and validation cases, or copy one "
                 "into the current folder to edit it")
    ex.add_argument("name", nargs="?", metavar="NAME", help="the example to copy (default: list them)")
    ex.add_argument("--to", metavar="FOLDER", help="copy into FOLDER (default: the current folder)")
    force_opt(ex)
    ex.add_argument("--json", action="store_true", help="print one JSON object")
    ex.set_defaults(func=_cmd_examples)

    v = command("validate", help="run the validation suite against published and analytic references")
    v.add_argument("--json", action="store_true")
    v.set_defaults(func=_cmd_validate)

    w = command("sweep", help="run a sweep of scenarios (gust gradients, speeds, ...) on Dask")
    w.add_argument("sweep", help="a sweep file (docs/sweep-format.md), or the name of a shipped one "
                   "(cs25_gust_sweep)")
    w.add_argument("--out", required=True, help="results folder: results.csv, cases/<id>.csv, envelope.png "
                   "(re-running skips the cases already in it)")
    w.add_argument("--scheduler", help="address of an existing Dask scheduler (default: a LocalCluster on 127.0.0.1)")
    w.add_argument("--workers", type=int, help="worker processes of the LocalCluster (default: one per core)")
    w.add_argument("--json", action="store_true", help="print one JSON summary")
    w.set_defaults(func=_cmd_sweep)

    w = command("warmup", help="compile and cache the numerical kernels a run needs, ahead of the first run")
    w.add_argument("scenarios", nargs="*", metavar="SCENARIO", help="scenarios to compile for (default: the shipped "
                   "main job, scenarios/hale_gust.toml)")
    w.set_defaults(func=_cmd_warmup)

    b = command("bench", help="run the benchmark suite (docs/performance.md): one table")
    b.add_argument("--quick", action="store_true", help="1 repetition, small meshes, short runs (well under a minute)")
    b.add_argument("--repeat", type=int, help="repetitions of each timing (default 5; 1 with --quick)")
    b.add_argument("--json", action="store_true", help='print one JSON object {"cases": [...], "ratios": {...}, ...}')
    b.set_defaults(func=_cmd_bench)
    return p


def _error_line(exc) -> str:
    return str(exc) + _kept(exc)


def main(argv=None) -> int:
    from flexflight.interrupts import handling_signals
    from flexflight.progress import stop_watching, watch_compilation
    from flexflight.scratch import remove_stale

    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, or a malformed command line (one line, exit status 2)
        return exc.code if isinstance(exc.code, int) else 2
    quiet = getattr(args, "json", False) or getattr(args, "quiet", False)
    args.progress = Progress(None if quiet else sys.stderr)
    try:
        with handling_signals():
            remove_stale()  # temporary folders of flexflight processes that were killed
            check_numeric_options(args)
            watch_compilation(args.progress)
            return args.func(args)
    except Interrupted as exc:
        print(f"flexflight: {_error_line(exc)}", file=sys.stderr)
        return exc.exit_status
    except FlexflightError as exc:
        print(f"flexflight: error: {_error_line(exc)}", file=sys.stderr)
        return exc.exit_status
    except FileNotFoundError as exc:
        print(f"flexflight: error: {exc}", file=sys.stderr)
        return 2
    except (OSError, MemoryError) as exc:  # the system's failures (a full disk, no memory): one line, not a traceback
        what = exc.strerror if isinstance(exc, OSError) and exc.strerror else (str(exc) or type(exc).__name__)
        where = f": {exc.filename}" if getattr(exc, "filename", None) else ""
        print(f"flexflight: error: {what}{where}{_kept(exc)}", file=sys.stderr)
        return 1
    finally:
        stop_watching()


def _kept(exc) -> str:
    kept = getattr(exc, "partial_outputs", ())
    return f" (what was written is kept in {', '.join(map(str, kept))})" if kept else ""


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
