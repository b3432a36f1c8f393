"""Intrinsic beams beside displacement-based beams, and the cost of an i-beam dynamic step.

Run: python benchmarks/bench_ibeam.py [--repeat N] [--json]

1. Statics of the shipped 45-degree bend (dead 300 N, follower 3000 N) with 8, 20, 80 and
   320 two-noded elements, d- and i-beams side by side in one run: Newton iterations,
   load steps, median wall time of N repeats (discretisation included) and the i/d
   time ratio (the paper: intrinsic cheaper per iteration and in total).
2. Time per implicit mid-point step of Pai's upright strip under gravity on a moving
   base (the shipped pai_upright.toml with a prescribed 32 Hz base motion) with 10 to
   320 elements: median over N runs of a fixed number of steps, and the fitted growth
   exponent of step time vs element count (1 = linear).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import time

import numpy as np

from flexflight.analysis.dynamics import simulate
from flexflight.analysis.static import solve_static
from flexflight.model import HarmonicMotion, Support
from flexflight.paths import load_validation


def bench_static(repeat: int):
    rows = []
    for case in ("bend45_dead", "bend45_follower"):
        for ne in (8, 20, 80, 320):
            row = {"case": case, "elements": ne}
            for form in ("d", "i"):
                model = load_validation(case, elements=ne).with_formulation(form)
                times, res = [], None
                for _ in range(repeat):
                    t0 = time.perf_counter()
                    res = solve_static(model)
                    times.append(time.perf_counter() - t0)
                row[f"{form}_iterations"] = res.iterations
                row[f"{form}_load_steps"] = res.load_steps
                row[f"{form}_median_s"] = statistics.median(times)
            row["i_over_d_time"] = row["i_median_s"] / row["d_median_s"]
            rows.append(row)
    return rows


def _pai_moving_base(elements: int):
    model = load_validation("pai_upright", elements=elements)
    f = 32.0
    motion = HarmonicMotion(frequency_hz=f, translation_amplitude=[0.0, 0.3414 / (2 * np.pi * f), 0.0],
                            phase=np.pi / 2)
    return dataclasses.replace(model, supports=(Support(name="base", point="root", kind="prescribed",
                                                        motion=motion),)), f


def bench_dynamics(repeat: int, steps: int = 100):
    rows = []
    for ne in (10, 20, 40, 80, 160, 320):
        model, f = _pai_moving_base(ne)
        eq = solve_static(model)
        dt = 0.01 / f
        times, its = [], []
        for _ in range(repeat):
            hist = simulate(model, t_end=steps * dt, dt=dt, q0=eq.state, system=eq.system, tol=1e-10)
            times.append(hist.wall_s / steps)
            its.append(hist.iterations[1:].mean())
        rows.append({"elements": ne, "median_step_ms": 1e3 * statistics.median(times),
                     "iterations_per_step": float(np.mean(its)), "states": eq.system.n_state})
    ne = np.array([r["elements"] for r in rows], float)
    t = np.array([r["median_step_ms"] for r in rows])
    sel = ne >= 40
    exponent = float(np.polyfit(np.log(ne[sel]), np.log(t[sel]), 1)[0])
    return rows, exponent


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    static_rows = bench_static(args.repeat)
    dyn_rows, exponent = bench_dynamics(max(3, args.repeat // 2))
    if args.json:
        print(json.dumps({"cases": static_rows, "dynamics": dyn_rows,
                          "exponents": {"ibeam_step_time_vs_elements_40_320": exponent}}, indent=1))
        return
    print("Statics, 45-degree bend (median of %d runs)" % args.repeat)
    print(f"{'case':16s} {'el':>4s} | {'d its':>5s} {'steps':>5s} {'d [ms]':>9s} | {'i its':>5s} {'steps':>5s} "
          f"{'i [ms]':>9s} | {'i/d':>6s}")
    for r in static_rows:
        print(f"{r['case']:16s} {r['elements']:4d} | {r['d_iterations']:5d} {r['d_load_steps']:5d} "
              f"{1e3 * r['d_median_s']:9.1f} | {r['i_iterations']:5d} {r['i_load_steps']:5d} "
              f"{1e3 * r['i_median_s']:9.1f} | {r['i_over_d_time']:6.3f}")
    print("\nImplicit mid-point step, Pai's strip on a 32 Hz moving base, gravity (dt = 0.01/f)")
    print(f"{'elements':>8s} {'states':>7s} {'ms/step':>9s} {'iterations':>10s}")
    for r in dyn_rows:
        print(f"{r['elements']:8d} {r['states']:7d} {r['median_step_ms']:9.2f} {r['iterations_per_step']:10.2f}")
    print(f"growth exponent of step time, 40..320 elements: {exponent:.2f}")


if __name__ == "__main__":
    main()
