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

from flexflight.bench import WING_BODY_TAIL_MODELS as MODELS  # noqa: F401  (the four models)
from flexflight.bench import wing_body_tail_dynamics as bench_dynamics
from flexflight.bench import wing_body_tail_static as bench_static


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
