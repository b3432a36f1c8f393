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
import json

from flexflight.bench import ibeam_moving_base_steps, static_formulations


def bench_static(repeat: int):
    """d and i side by side (flexflight.bench.static_formulations), one row per case and mesh."""
    rows = []
    flat = static_formulations(cases=("bend45_dead", "bend45_follower"), meshes=(8, 20, 80, 320),
                               formulations=("d", "i"), repeat=repeat)
    for k in range(0, len(flat), 2):
        d, i = flat[k], flat[k + 1]
        row = {"case": d["case"], "elements": d["elements"]}
        for r in (d, i):
            f = r["formulation"]
            row[f"{f}_iterations"], row[f"{f}_load_steps"], row[f"{f}_median_s"] = (r["iterations"], r["load_steps"],
                                                                                   r["median_s"])
        row["i_over_d_time"] = row["i_median_s"] / row["d_median_s"]
        rows.append(row)
    return rows


def bench_dynamics(repeat: int, steps: int = 100):
    return ibeam_moving_base_steps(repeat, steps)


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
