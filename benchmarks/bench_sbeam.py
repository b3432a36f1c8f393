"""Strain-based beams: Newton with the consistent tangent vs the fixed point on the constant K_s, beside d and i.

Run: python benchmarks/bench_sbeam.py [--repeat N]

Statics of the shipped 45-degree bend (dead, follower), the tip-moment arc and Pai's
horizontal strip with 8, 20 and 80 elements: iterations, load steps and median wall time
of each s-beam iteration (``SBeam(solver="fixed_point")`` and ``"newton"``), d- and i-beams
side by side in the same run, and the s/i time ratio (the paper: s-beams about an order
of magnitude slower than i-beams, in a different implementation).

Dynamics: time per step of Pai's strip on a 32 Hz moving base (gravity), 10/20/40
elements: s-beams (generalised alpha on Eq. 20, rho_inf = 1) beside i-beams (implicit
mid-point), same dt = 0.01/f, median of N runs of 50 steps.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from flexflight.analysis.dynamics import simulate
from flexflight.analysis.static import solve_static
from flexflight.beams.dbeam import DBeam
from flexflight.beams.ibeam import IBeam
from flexflight.beams.sbeam import SBeam
from flexflight.bench import pai_moving_base
from flexflight.paths import load_validation

VARIANTS = {"d": DBeam(), "i": IBeam(), "s-fixed": SBeam(solver="fixed_point"), "s-newton": SBeam(solver="newton")}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    print(f"{'case':18s} {'el':>3s} " + " ".join(f"{v:>22s}" for v in VARIANTS) + f" {'s/i':>6s}")
    print(f"{'':22s} " + " ".join(f"{'its steps    ms':>22s}" for _ in VARIANTS))
    for case in ("bend45_dead", "bend45_follower", "tip_moment_circle", "pai_horizontal"):
        for ne in (8, 20, 80):
            cells, times = [], {}
            for name, form in VARIANTS.items():
                model = load_validation(case, elements=ne, nodes_per_element=2)
                wall = []
                for _ in range(args.repeat):
                    t0 = time.perf_counter()
                    res = solve_static(model, system=form.discretize(model), max_iterations=400)
                    wall.append(time.perf_counter() - t0)
                times[name] = statistics.median(wall)
                cells.append(f"{res.iterations:5d} {res.load_steps:5d} {1e3 * times[name]:9.1f}")
            best_s = min(times["s-fixed"], times["s-newton"])
            print(f"{case:18s} {ne:3d} " + " ".join(f"{c:>22s}" for c in cells) + f" {best_s / times['i']:6.2f}")
    bench_dynamics(max(1, args.repeat // 2))


def bench_dynamics(repeat: int, steps: int = 50):
    f = 32.0
    print("\nDynamic step, Pai's strip on a 32 Hz moving base (median of %d runs of %d steps)" % (repeat, steps))
    print(f"{'el':>4s} {'i ms/step':>10s} {'i its':>6s} {'s ms/step':>10s} {'s its':>6s} {'s/i':>6s}")
    for ne in (10, 20, 40):
        row = {}
        for form in "is":
            model = pai_moving_base(ne)[0].with_formulation(form)
            eq = solve_static(model)
            times, its = [], []
            for _ in range(repeat):
                hist = simulate(model, t_end=steps * 0.01 / f, dt=0.01 / f, q0=eq.state, system=eq.system,
                                rho_inf=1.0, tol=1e-10)
                times.append(hist.wall_s / steps)
                its.append(hist.iterations[1:].mean())
            row[form] = (1e3 * statistics.median(times), float(np.mean(its)))
        print(f"{ne:4d} {row['i'][0]:10.2f} {row['i'][1]:6.2f} {row['s'][0]:10.2f} {row['s'][1]:6.2f} "
              f"{row['s'][0] / row['i'][0]:6.1f}")


if __name__ == "__main__":
    main()
