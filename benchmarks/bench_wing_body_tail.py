"""The paper's wing-body-tail at 3000 N/m: four structural models side by side (issue 5).

Run: python benchmarks/bench_wing_body_tail.py [--repeat N] [--json]

Models (scenarios/validation/wing_body_tail.toml, 1 m elements): all d-beams; d-beam
fuselage/tail + i-beam wings; Craig-Bampton fuselage/tail (10 fixed-interface modes +
static correction) + i-beam wings; Craig-Bampton + s-beam wings. For each: Newton
iterations, load steps, the median wall time of N repeats of the static solve at full
load (discretisation and, for Craig-Bampton, the reduction included: a user's cost), the
median of the solve alone on a prebuilt system, and both as ratios to all-d-beams (the
paper: all-d took 4.96x the time of i-beam wings). Also the time per coupled dynamic step
(modal + i and d + i, h = 5 ms) next to the all-d generalised-alpha step.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

from flexflight.analysis.dynamics import simulate
from flexflight.analysis.static import solve_static
from flexflight.formulations import discretize
from flexflight.validation import wing_body_tail_variant

MODELS = {"all-d": ("d", "d"), "d+i": ("d", "i"), "modal+i": ("modal", "i"), "modal+s": ("modal", "s")}


def bench_static(repeat: int):
    rows = []
    for name, (host, wings) in MODELS.items():
        model = wing_body_tail_variant(host, wings)
        total, solve = [], []
        res = None
        for _ in range(repeat):
            t0 = time.perf_counter()
            system = discretize(model)
            t1 = time.perf_counter()
            res = solve_static(model, system=system)
            t2 = time.perf_counter()
            total.append(t2 - t0)
            solve.append(t2 - t1)
        rows.append({"model": name, "iterations": res.iterations, "load_steps": res.load_steps,
                     "median_total_s": statistics.median(total), "median_solve_s": statistics.median(solve)})
    ref = rows[0]
    for r in rows:
        r["all_d_over_this_total"] = ref["median_total_s"] / r["median_total_s"]
        r["all_d_over_this_solve"] = ref["median_solve_s"] / r["median_solve_s"]
    return rows


def bench_dynamics(repeat: int, steps: int = 20, h: float = 0.005):
    rows = []
    for name in ("all-d", "d+i", "modal+i"):
        host, wings = MODELS[name]
        model = wing_body_tail_variant(host, wings).scaled_loads(0.3)
        system = discretize(model)
        z = solve_static(model, system=system).state
        q0 = system.dynamic_state(z) if hasattr(system, "dynamic_state") else z
        times = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            simulate(model, t_end=steps * h, dt=h, rho_inf=1.0, q0=q0, system=system, load_factor=lambda t: 0.0)
            times.append((time.perf_counter() - t0) / steps)
        rows.append({"model": name, "median_step_s": statistics.median(times)})
    for r in rows:
        r["all_d_over_this"] = rows[0]["median_step_s"] / r["median_step_s"]
    return rows


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    out = {"static": bench_static(args.repeat), "dynamics": bench_dynamics(max(1, args.repeat // 2))}
    if args.json:
        print(json.dumps(out, indent=1))
        return
    print("statics at 3000 N/m (ratios: all-d time / this model's time)")
    print(f"{'model':10s} {'its':>4s} {'steps':>5s} {'total s':>9s} {'solve s':>9s} {'ratio tot':>9s} {'ratio sol':>9s}")
    for r in out["static"]:
        print(f"{r['model']:10s} {r['iterations']:4d} {r['load_steps']:5d} {r['median_total_s']:9.4f} "
              f"{r['median_solve_s']:9.4f} {r['all_d_over_this_total']:9.2f} {r['all_d_over_this_solve']:9.2f}")
    print("dynamic step (h = 5 ms, released from 30 % load)")
    for r in out["dynamics"]:
        print(f"{r['model']:10s} {r['median_step_s'] * 1e3:9.2f} ms   all-d / this {r['all_d_over_this']:6.2f}")


if __name__ == "__main__":
    main()
