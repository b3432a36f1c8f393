"""Wall time of linearising the default aircraft at one speed (``flexflight stability``), flexible and rigid.

Run: python benchmarks/bench_stability.py [--repeat N] [--json]

The Patil HALE at 25 m/s and 20 km, as ``flexflight stability scenarios/hale_gust.toml [--rigid]`` does it (trim
and linearisation), warm (the compiled kernels loaded by a first, untimed call): the median over N calls. The
issue's target: under 5 s on one core.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

from flexflight.flight.stability import stability_report
from flexflight.paths import scenarios_dir


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    sc = scenarios_dir() / "hale_gust.toml"
    out = {}
    for rigid in (False, True):
        stability_report(sc, rigid=rigid)
        times = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            stability_report(sc, rigid=rigid)
            times.append(time.perf_counter() - t0)
        out["rigid" if rigid else "flexible"] = statistics.median(times)
    print(json.dumps(out) if args.json else "\n".join(f"{k}: {v:.2f} s (target < 5 s)" for k, v in out.items()))


if __name__ == "__main__":
    main()
