"""Performance benchmark of the d-beam static solver, its kernels and the dynamic step.

Run from the project root::

    python benchmarks/bench_static.py [--repeat N] [--json] [--steps S] [--profile CASE]

Measures, on the shipped validation files (loaded with ``flexflight.paths.load_validation``,
never copied; only the element count and element order are changed):

* ``static``: the 45-degree bend (``bend45_dead.toml``, 300 N dead tip load, and
  ``bend45_follower.toml``, 3000 N follower tip load) with 8, 20, 80 and 320 two-
  and three-noded elements: Newton iterations, load steps, the median wall time of
  ``solve_static`` (discretisation included) over N repeats and the time per Newton
  iteration (median wall / iterations).
* ``kernel``: the per-call cost of ``DBeamSystem.internal`` (with tangent),
  ``external``, ``mass_matrix`` and ``inertial`` at 20, 80 and 320 elements, at the
  converged dead-load state of the bend; for comparison also ``static_residual`` (what
  one static Newton iteration evaluates: both kernels, assembly and the free-dof
  slicing) and the sparse solve of the free-dof Jacobian.
* ``dynamic``: the time per generalised-alpha step of ``simulate`` on the cantilever
  (``cantilever_modes.toml``) with 10, 40 and 160 two-noded elements, released from
  rest from a small static tip deflection (about 1 % of the length); dt is a fortieth of
  the first bending period. One run of ``--steps`` steps per mesh per 5 repeats (at
  least one):
  the median is over its steps.

``exponents`` are least-squares log-log slopes of cost against element count over
20..320 elements (10..160 for the dynamic step); 1 means cost proportional to the
mesh size (``linear_fits`` adds cost = a + b n). ``--json`` prints one JSON object
``{"machine", "cases", "exponents", "linear_fits"}``.
``--profile CASE`` (e.g. ``follower-2-80``, ``dead-3-320``, ``dynamic-160``) runs one
case under cProfile instead and prints the top functions.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import statistics
import subprocess
import sys
import time

import numpy as np
import scipy
import scipy.sparse.linalg as spla

from flexflight.analysis.dynamics import simulate
from flexflight.analysis.modes import modes
from flexflight.analysis.static import solve_static
from flexflight.errors import NotConvergedError
from flexflight.formulations import discretize
from flexflight.model import Load
from flexflight.paths import load_validation

STATIC_FILES = {"dead": "bend45_dead", "follower": "bend45_follower"}
STATIC_ELEMENTS = (8, 20, 80, 320)
NODES = (2, 3)
KERNEL_ELEMENTS = (20, 80, 320)
FIT_ELEMENTS = (20, 80, 320)  # range of the static and kernel growth exponents
DYNAMIC_ELEMENTS = (10, 40, 160)
DYNAMIC_STEPS = 24
STEPS_PER_PERIOD = 40  # dt = first period / 40
RELEASE_DEFLECTION = 0.01  # static tip deflection released, as a fraction of the length
STATIC_RELEASE_TOL = 1e-6  # relative residual of the released static deflection
KERNEL_BATCH_S = 0.02  # each timed kernel batch lasts at least this long


#: the shipped ``scenarios/validation/<name>.toml`` with every member's fields changed as given
shipped = load_validation


def slope(ns, costs) -> float:
    """Least-squares slope of log(cost) against log(n)."""
    return float(np.polyfit(np.log(np.asarray(ns, float)), np.log(np.asarray(costs, float)), 1)[0])


def machine() -> dict:
    cpu = ""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
        commit = subprocess.run(["git", "-C", root, "rev-parse", "--short", "HEAD"], capture_output=True,
                                text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", root, "diff", "--shortstat", "HEAD", "--", "src"], capture_output=True,
                               text=True, timeout=10).stdout.strip()
        git = f"{commit}{f' + uncommitted src changes ({dirty})' if dirty else ''}"
    except (OSError, subprocess.SubprocessError):
        git = ""
    threads = {k: os.environ[k] for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
               if k in os.environ}
    return {"nproc": os.cpu_count(), "cpu": cpu or platform.processor(), "python": platform.python_version(),
            "numpy": np.__version__, "scipy": scipy.__version__, "git": git,
            "blas_threads_env": threads or "unset (OpenBLAS default: one thread per core)",
            "loadavg_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else None}


# ----------------------------------------------------------------------------- static


def bench_static(repeat: int, states: dict) -> list[dict]:
    cases = []
    for load, fname in STATIC_FILES.items():
        for nodes in NODES:
            for ne in STATIC_ELEMENTS:
                model = shipped(fname, elements=ne, nodes_per_element=nodes)
                walls, cpus, its, steps = [], [], set(), set()
                for _ in range(repeat):
                    c0, t0 = time.process_time(), time.perf_counter()
                    res = solve_static(model)  # discretisation included
                    walls.append(time.perf_counter() - t0)
                    cpus.append(time.process_time() - c0)
                    its.add(res.iterations)
                    steps.add(res.load_steps)
                if len(its) != 1 or len(steps) != 1:
                    raise RuntimeError(f"{fname} {nodes}-noded {ne}: iterations {its} / load steps {steps} "
                                       "differ between repeats")
                wall = statistics.median(walls)
                it = its.pop()
                if load == "dead":
                    states[(nodes, ne)] = res.state
                failed = len(res.residual_history) - res.load_steps
                # Newton iterations spent in attempts that were discarded (load step halved): an
                # attempt converged iff it ended at rel <= sqrt(tol) (every convergence test implies it)
                bad = [len(h) - 1 for h in res.residual_history if not h[-1] <= 1e-5]
                failed_its = sum(bad) if len(bad) == failed else None
                cases.append({
                    "kind": "static", "load": load, "nodes": nodes, "elements": ne, "dofs": res.system.n_dof,
                    "converged": bool(res.converged), "iterations": it, "load_steps": steps.pop(),
                    "failed_attempts": failed, "failed_attempt_iterations": failed_its,
                    "wall_s": wall, "wall_min_s": min(walls),
                    "cpu_s": statistics.median(cpus),
                    "per_iteration_s": wall / it, "repeat": repeat,
                    "tip": [float(x) for x in res.points["tip"]],
                })
                print(f"  static {load:8s} {nodes}-node {ne:4d} el: {it:3d} it, {wall * 1e3:8.1f} ms",
                      file=sys.stderr, flush=True)
    return cases


# ----------------------------------------------------------------------------- kernels


def _time_call(fn, repeat: int):
    """Per-call (median wall, median CPU, min wall) time over ``repeat`` batches of >= KERNEL_BATCH_S."""
    t0 = time.perf_counter()
    fn()  # warm-up and calibration
    one = time.perf_counter() - t0
    number = max(1, int(KERNEL_BATCH_S / max(one, 1e-9)))
    walls, cpus = [], []
    for _ in range(repeat):
        c0, t0 = time.process_time(), time.perf_counter()
        for _ in range(number):
            fn()
        walls.append((time.perf_counter() - t0) / number)
        cpus.append((time.process_time() - c0) / number)
    return statistics.median(walls), statistics.median(cpus), min(walls)


def bench_kernels(repeat: int, states: dict) -> list[dict]:
    cases = []
    rng = np.random.default_rng(12345)
    for nodes in NODES:
        for ne in KERNEL_ELEMENTS:
            model = shipped("bend45_dead", elements=ne, nodes_per_element=nodes)
            system = discretize(model)
            q = states.get((nodes, ne))
            if q is None:
                q = solve_static(model, system=system).state
            v = 0.1 * rng.standard_normal(system.n_dof)
            a = 0.1 * rng.standard_normal(system.n_dof)
            free = system.free_dofs
            _, ki = system.internal(q)
            fe, ke = system.external(q)
            jac = (ki - ke).tocsc()[free][:, free]
            kernels = {
                "internal": lambda: system.internal(q),
                "external": lambda: system.external(q),
                "mass_matrix": lambda: system.mass_matrix(q),
                "inertial": lambda: system.inertial(q, v, a),
                "static_residual": lambda: system.static_residual(q, 1.0),
                "spsolve": lambda: spla.spsolve(jac, fe[free]),
            }
            for name, fn in kernels.items():
                t, cpu, best = _time_call(fn, repeat)
                cases.append({"kind": "kernel", "kernel": name, "nodes": nodes, "elements": ne,
                              "dofs": system.n_dof, "per_call_s": t, "per_call_min_s": best,
                              "per_call_cpu_s": cpu, "repeat": repeat})
            print(f"  kernels {nodes}-node {ne:4d} el", file=sys.stderr, flush=True)
    return cases


# ----------------------------------------------------------------------------- dynamics


def _dynamic_dt() -> float:
    """Time step: the first bending period of the 10-element cantilever / STEPS_PER_PERIOD (same for all meshes)."""
    model = shipped("cantilever_modes", elements=DYNAMIC_ELEMENTS[0], nodes_per_element=2)
    return 1.0 / modes(model, count=1).frequencies_hz[0] / STEPS_PER_PERIOD


def _dynamic_setup(ne: int):
    """The cantilever with ``ne`` two-noded elements and its released state q0.

    q0 is the static deflection under a tip force along z giving a tip deflection of
    about RELEASE_DEFLECTION of the length (force from the linear cantilever formula
    with the model's EI2). It is solved to a relative residual of STATIC_RELEASE_TOL:
    with the shipped EA = GA = 1e9 N the residual of the default 1e-10 is below the
    round-off floor of the equations at 160 elements (solve_static does not converge).
    """
    model = shipped("cantilever_modes", elements=ne, nodes_per_element=2)
    system = discretize(model)
    root, tip = (system.mesh.point_nodes[k] for k in ("root", "tip"))
    length = float(np.linalg.norm(system.x0[tip] - system.x0[root]))
    ei2 = float(system.stiffness[0, 4, 4])
    force = RELEASE_DEFLECTION * length * 3 * ei2 / length**3
    loaded = dataclasses.replace(model, loads=(Load(name="release", kind="point_force", target="tip",
                                                    value=[0.0, 0.0, force]),))
    q0 = solve_static(loaded, tol=STATIC_RELEASE_TOL).state
    return model, system, q0, force


def _timed_simulation(model, system, q0, dt, steps):
    """Run ``simulate``; return (step wall times, Newton iterations per step, error or None).

    Step boundaries are the calls of ``system.prescribed(t)``, which ``simulate`` makes
    once at the start of every step (an instance attribute only; nothing in flexflight
    is changed). On a step that does not converge, the completed steps are returned.
    """
    stamps, cpu_stamps = [], []
    original = type(system).prescribed

    def prescribed(t):
        stamps.append(time.perf_counter())
        cpu_stamps.append(time.process_time())
        return original(system, t)

    system.prescribed = prescribed
    error = None
    try:
        hist = simulate(model, t_end=steps * dt, dt=dt, q0=q0, system=system)
        iterations = hist.iterations[1:]
        end, cpu_end = time.perf_counter(), time.process_time()
    except NotConvergedError as exc:
        error, iterations = str(exc), np.zeros(0, dtype=int)
        stamps, cpu_stamps = stamps[:-1], cpu_stamps[:-1]  # drop the failed step
        end, cpu_end = (stamps[-1], cpu_stamps[-1]) if stamps else (time.perf_counter(), time.process_time())
    finally:
        del system.prescribed
    # stamps[0] is the initial acceleration (t = 0); step k runs from stamps[k] to stamps[k + 1]
    step_times = np.diff(np.array(stamps[1:] + [end]))
    step_cpu = np.diff(np.array(cpu_stamps[1:] + [cpu_end]))
    return step_times, step_cpu, iterations, error


def bench_dynamics(repeat: int, steps: int) -> list[dict]:
    cases = []
    dt = _dynamic_dt()
    for ne in DYNAMIC_ELEMENTS:
        model, system, q0, force = _dynamic_setup(ne)
        all_steps, all_cpu, iters, error = [], [], np.zeros(0), None
        for _ in range(repeat):
            st, sc, iters, error = _timed_simulation(model, system, q0, dt, steps)
            all_steps.extend(st)
            all_cpu.extend(sc)
            if error:
                break
        med = statistics.median(all_steps) if all_steps else float("nan")
        mean_it = float(np.mean(iters)) if len(iters) else float("nan")
        case = {"kind": "dynamic", "nodes": 2, "elements": ne, "dofs": system.n_dof, "steps": steps,
                "dt_s": dt, "release_force_N": force, "converged": error is None,
                "step_s": med, "step_cpu_s": statistics.median(all_cpu) if all_cpu else float("nan"),
                "step_min_s": float(min(all_steps)) if all_steps else float("nan"),
                "newton_iterations_per_step": mean_it, "max_newton_iterations": int(max(iters, default=0)),
                "per_evaluation_s": med / (mean_it + 1), "repeat": repeat}
        if error:
            case["error"] = error
        cases.append(case)
        print(f"  dynamic {ne:4d} el: {med * 1e3:8.1f} ms/step", file=sys.stderr, flush=True)
    return cases


# ----------------------------------------------------------------------------- report


def _series(cases: list[dict]) -> dict:
    """{key: {elements: cost in s}} for every cost series whose growth is fitted."""
    out = {}
    for load in STATIC_FILES:
        for nodes in NODES:
            sel = [c for c in cases if c["kind"] == "static" and c["load"] == load and c["nodes"] == nodes
                   and c["elements"] in FIT_ELEMENTS]
            out[f"static/{load}/{nodes}-node/wall"] = {c["elements"]: c["wall_s"] for c in sel}
            out[f"static/{load}/{nodes}-node/per_iteration"] = {c["elements"]: c["per_iteration_s"] for c in sel}
    for k in dict.fromkeys(c["kernel"] for c in cases if c["kind"] == "kernel"):
        for nodes in NODES:
            out[f"kernel/{k}/{nodes}-node"] = {c["elements"]: c["per_call_s"] for c in cases
                                               if c["kind"] == "kernel" and c["kernel"] == k and c["nodes"] == nodes}
    dyn = [c for c in cases if c["kind"] == "dynamic"]
    out["dynamic/step/2-node"] = {c["elements"]: c["step_s"] for c in dyn}
    out["dynamic/per_evaluation/2-node"] = {c["elements"]: c["per_evaluation_s"] for c in dyn}
    return out


def exponents(cases: list[dict]) -> dict:
    """Log-log slope of cost against elements over the fitted range, per series."""
    return {k: slope(sorted(v), [v[n] for n in sorted(v)]) for k, v in _series(cases).items()}


def linear_fits(cases: list[dict]) -> dict:
    """cost = overhead + per_element * elements (least squares), and the slope over the two largest meshes."""
    out = {}
    for k, v in _series(cases).items():
        ns = sorted(v)
        b, a = np.polyfit(np.asarray(ns, float), np.asarray([v[n] for n in ns]), 1)
        out[k] = {"overhead_s": float(a), "per_element_s": float(b),
                  "slope_last_two": slope(ns[-2:], [v[n] for n in ns[-2:]])}
    return out


def _failed(c):
    its = c["failed_attempt_iterations"]
    return f"{c['failed_attempts']} ({'?' if its is None else its})"


def _ms(x):
    return f"{x * 1e3:9.2f}"


def contention(cases: list[dict]) -> float:
    """Largest wall / CPU time ratio over all measurements (about 1 on an otherwise idle machine)."""
    pairs = [(c.get("wall_s"), c.get("cpu_s")) for c in cases if c["kind"] == "static"]
    pairs += [(c["per_call_s"], c["per_call_cpu_s"]) for c in cases if c["kind"] == "kernel"]
    pairs += [(c["step_s"], c["step_cpu_s"]) for c in cases if c["kind"] == "dynamic"]
    return max((w / c for w, c in pairs if c and c > 0), default=float("nan"))


def print_table(mach: dict, cases: list[dict], exps: dict, fits: dict, repeat: int, steps: int):
    print(f"machine: {mach['nproc']} cores, {mach['cpu']}; python {mach['python']}, numpy {mach['numpy']}, "
          f"scipy {mach['scipy']}\nflexflight {mach['git']}; BLAS threads {mach['blas_threads_env']}; "
          f"load average {mach['loadavg_1min_start']:.2f} at the start, {mach['loadavg_1min']:.2f} at the end")
    print(f"\nStatic, 45-degree bend (solve_static incl. discretisation; median of {repeat})")
    print(f"{'load':9s} {'nodes':>5s} {'elem':>5s} {'dofs':>5s} {'iter':>5s} {'steps':>5s} {'failed (it)':>11s} "
          f"{'wall ms':>9s} {'ms/iter':>9s} {'cpu ms':>9s}")
    for c in cases:
        if c["kind"] == "static":
            print(f"{c['load']:9s} {c['nodes']:5d} {c['elements']:5d} {c['dofs']:5d} {c['iterations']:5d} "
                  f"{c['load_steps']:5d} {_failed(c):>11s} {_ms(c['wall_s'])} {_ms(c['per_iteration_s'])} "
                  f"{_ms(c['cpu_s'])}")
    print(f"\nKernels, per call in ms (bend at its dead-load equilibrium; median of {repeat} batches)")
    names = list(dict.fromkeys(c["kernel"] for c in cases if c["kind"] == "kernel"))
    print(f"{'nodes':>5s} {'elem':>5s} " + " ".join(f"{n:>15s}" for n in names) + "  wall/cpu")
    for nodes in NODES:
        for ne in KERNEL_ELEMENTS:
            sel = [c for c in cases if c["kind"] == "kernel" and c["nodes"] == nodes and c["elements"] == ne]
            row = {c["kernel"]: c["per_call_s"] for c in sel}
            ratio = max(c["per_call_s"] / c["per_call_cpu_s"] for c in sel)
            print(f"{nodes:5d} {ne:5d} " + " ".join(f"{row[n] * 1e3:15.3f}" for n in names) + f"  {ratio:8.2f}")
    dyn = [c for c in cases if c["kind"] == "dynamic"]
    print(f"\nDynamic step, cantilever, 2-noded, generalised alpha "
          f"(median over {steps} steps x {dyn[0]['repeat']} run)")
    print(f"{'elem':>5s} {'dofs':>5s} {'dt s':>9s} {'it/step':>8s} {'ms/step':>9s} {'ms/eval':>9s} {'cpu ms':>9s}")
    for c in cases:
        if c["kind"] == "dynamic":
            print(f"{c['elements']:5d} {c['dofs']:5d} {c['dt_s']:9.5f} {c['newton_iterations_per_step']:8.2f} "
                  f"{_ms(c['step_s'])} {_ms(c['per_evaluation_s'])} {_ms(c['step_cpu_s'])}"
                  + ("" if c["converged"] else "  " + c["error"]))
    print("\nGrowth of cost with elements (20..320; dynamic 10..160): log-log slope; fit cost = a + b n;"
          " slope over the two largest meshes")
    print(f"  {'series':40s} {'slope':>6s} {'a ms':>9s} {'b us/el':>9s} {'tail':>6s}")
    for k, v in exps.items():
        f = fits[k]
        print(f"  {k:40s} {v:6.2f} {f['overhead_s'] * 1e3:9.3f} {f['per_element_s'] * 1e6:9.2f} "
              f"{f['slope_last_two']:6.2f}")


# ----------------------------------------------------------------------------- profile


def profile(case: str, top: int = 15):
    import cProfile
    import pstats

    parts = case.split("-")
    pr = cProfile.Profile()
    if parts[0] in STATIC_FILES:
        load, nodes, ne = parts[0], int(parts[1]), int(parts[2])
        model = shipped(STATIC_FILES[load], elements=ne, nodes_per_element=nodes)
        solve_static(model)  # warm-up
        pr.enable()
        res = solve_static(model)
        pr.disable()
        print(f"{case}: {res.iterations} iterations, {res.load_steps} load steps, {res.wall_s * 1e3:.1f} ms")
    elif parts[0] == "dynamic":
        ne = int(parts[1])
        dt = _dynamic_dt()
        model, system, q0, _ = _dynamic_setup(ne)
        pr.enable()
        hist = simulate(model, t_end=DYNAMIC_STEPS * dt, dt=dt, q0=q0, system=system)
        pr.disable()
        print(f"{case}: {DYNAMIC_STEPS} steps, {int(hist.iterations.sum())} Newton iterations, "
              f"{hist.wall_s * 1e3:.1f} ms")
    else:
        raise SystemExit(f"unknown case {case!r}: use e.g. dead-2-20, follower-3-320, dynamic-160")
    stats = pstats.Stats(pr)
    stats.sort_stats("tottime").print_stats(top)
    print("Cumulative, flexflight and the sparse solve/assembly only:")
    stats.sort_stats("cumulative").print_stats(r"flexflight|spsolve|_compressed.py:\d+\(__init__\)|_index.py", top)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=5, help="timed repeats per case (default 5)")
    ap.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    ap.add_argument("--steps", type=int, default=DYNAMIC_STEPS,
                    help=f"time steps per dynamic run (default {DYNAMIC_STEPS})")
    ap.add_argument("--profile", metavar="CASE", help="profile one case (dead-2-80, follower-3-320, dynamic-160)")
    args = ap.parse_args(argv)
    if args.repeat < 1:
        ap.error("--repeat must be >= 1")
    if args.profile:
        profile(args.profile)
        return
    t0 = time.perf_counter()
    load_start = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    solve_static(shipped("bend45_dead"))  # warm-up: imports, first sparse factorisation
    states: dict = {}
    cases = bench_static(args.repeat, states)
    cases += bench_kernels(args.repeat, states)
    dyn_repeat = max(1, args.repeat // 5)  # the step median already pools `steps` samples per run
    cases += bench_dynamics(dyn_repeat, args.steps)
    exps = exponents(cases)
    fits = linear_fits(cases)
    mach = machine()
    mach["loadavg_1min_start"] = load_start
    mach["total_s"] = time.perf_counter() - t0
    mach["max_wall_over_cpu"] = contention(cases)
    if args.json:
        json.dump({"machine": mach, "cases": cases, "exponents": exps, "linear_fits": fits}, sys.stdout, indent=1)
        print()
    else:
        print_table(mach, cases, exps, fits, args.repeat, args.steps)
        print(f"\ntotal {mach['total_s']:.0f} s; largest wall/CPU ratio {mach['max_wall_over_cpu']:.2f}")
        if mach["max_wall_over_cpu"] > 1.15:
            print("warning: wall time exceeded CPU time by more than 15 %: other processes competed for the "
                  "cores and the wall times above are inflated; re-run on an idle machine")


if __name__ == "__main__":
    main()
