"""Strain-based beams: fixed point on the constant K_s vs Newton with the load Jacobian, beside d and i.

Run: python benchmarks/bench_sbeam.py [--repeat N]

Statics of the shipped 45-degree bend (dead, follower), the tip-moment arc and Pai's
horizontal strip with 8, 20 and 80 elements: iterations, load steps and median wall time
of each s-beam iteration (``SBeam(jacobian="constant")`` and ``"full"``), d- and i-beams
side by side in the same run, and the s/i time ratio (the paper: s-beams about an order
of magnitude slower than i-beams, in a different implementation).
"""

from __future__ import annotations

import argparse
import statistics
import time

from flexflight.analysis.static import solve_static
from flexflight.beams.dbeam import DBeam
from flexflight.beams.ibeam import IBeam
from flexflight.beams.sbeam import SBeam
from flexflight.paths import load_validation

VARIANTS = {"d": DBeam(), "i": IBeam(), "s-constant": SBeam(jacobian="constant"), "s-full": SBeam(jacobian="full")}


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
            best_s = min(times["s-constant"], times["s-full"])
            print(f"{case:18s} {ne:3d} " + " ".join(f"{c:>22s}" for c in cells) + f" {best_s / times['i']:6.2f}")


if __name__ == "__main__":
    main()
