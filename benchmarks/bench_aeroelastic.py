"""Cost of the aeroelastic wing: time per monolithic step and per flutter sweep.

Run: python benchmarks/bench_aeroelastic.py [--repeat N] [--json]

1. Time per implicit mid-point step of the Patil-Hodges-Cesnik wing
   (``aircraft/patil_hale/wing.toml``, 16 i-beam elements) at 25 m/s and 2 degrees root
   incidence, from its static equilibrium through the file's 1-cos gust, for each unsteady model (quasi-steady, Jones/Wagner + Küssner,
   Peters 6 + Küssner): structure and aerodynamic states in one Newton iteration per step.
   Median over N runs of 200 steps of 5 ms (a full second of the gust), Newton iterations
   per step, and the beam alone (no aerodynamics, released from the same deformed state) for
   the ratio.
   Also 8, 16, 32 and 64 elements with Jones/Wagner for the growth exponent.
2. Flutter sweep: 39 speeds from 2 to 40 m/s with static equilibria, dense eigenvalues and
   mode tracking, plus the bisection of flutter and divergence speeds to 1e-4, for Jones and
   Peters; median of N.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

from flexflight.analysis.aeroelastic import flutter_sweep
from flexflight.bench import patil_wing as _wing  # the wing at any mesh
from flexflight.bench import aeroelastic_steps as bench_steps


def bench_flutter(repeat: int):
    rows = []
    m = _wing(16)
    for uns in ("wagner", "peters"):
        times, res = [], None
        for _ in range(repeat):
            t0 = time.perf_counter()
            res = flutter_sweep(m, unsteady=uns)
            times.append(time.perf_counter() - t0)
        rows.append({"unsteady": uns, "speeds": len(res.speeds), "median_s": statistics.median(times),
                     "per_speed_ms": 1e3 * statistics.median(times) / len(res.speeds),
                     "flutter_speed": res.flutter_speed, "flutter_frequency": res.flutter_frequency,
                     "divergence_speed": res.divergence_speed})
    return rows


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    t0, c0 = time.perf_counter(), time.process_time()
    steps, exponent = bench_steps(args.repeat)
    flutter = bench_flutter(args.repeat)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    if wall > 1.3 * cpu:
        print(f"warning: wall time {wall:.1f} s exceeds CPU time {cpu:.1f} s: the machine is busy")
    if args.json:
        print(json.dumps({"steps": steps, "step_exponent": exponent, "flutter": flutter}))
        return
    print("time per aeroelastic step (25 m/s, 1-cos gust, h = 5 ms, median of", args.repeat, "x 200 steps)")
    print(f"{'elements':>8s} {'unsteady':>18s} {'states':>7s} {'ms/step':>9s} {'its/step':>9s}")
    for r in steps:
        print(f"{r['elements']:8d} {r['unsteady']:>18s} {r['states']:7d} {r['median_step_ms']:9.2f} "
              f"{r['iterations_per_step']:9.2f}")
    print(f"growth exponent of step time vs elements (Jones/Wagner): {exponent:.2f}")
    print("\nflutter sweep (39 speeds + bisection of flutter and divergence)")
    for r in flutter:
        print(f"{r['unsteady']:>8s}: {r['median_s']:.2f} s ({r['per_speed_ms']:.0f} ms per sweep speed); "
              f"flutter {r['flutter_speed']:.3f} m/s at {r['flutter_frequency']:.3f} rad/s, "
              f"divergence {r['divergence_speed']:.3f} m/s")


if __name__ == "__main__":
    main()
