"""Real-time factor of the Helios flying wing's gust scenarios, next to the main job's.

Run: python benchmarks/bench_helios.py [--repeat N] [--json]

``scenarios/helios_gust.toml`` (no payload) and ``scenarios/helios_payload.toml`` (500 lb), flown as ``flexflight run``
flies them (flexible trim from the rigid one, one wing computed and mirrored, 12 elements per semi-wing with its
pod, the wings and the body stepped together every 50 ms, JSBSim at 120 Hz), and ``scenarios/hale_gust.toml`` side by
side: median over N runs of the simulated seconds per wall second of ``FlightSimulation.run`` (trim excluded), and
their ratio to the main job's. The issue's target: the Helios gust encounter at least 10x real time.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

from flexflight.flight.aircraft import load_aircraft
from flexflight.flight.run import is_symmetric
from flexflight.flight.scenario import load_scenario
from flexflight.flight.simulation import FlightSimulation
from flexflight.paths import scenarios_dir

SCENARIOS = ("helios_gust", "helios_payload", "hale_gust")


def trimmed(sc):
    """The scenario's aircraft trimmed flexibly from its rigid trim, as flexflight run does."""
    a = load_aircraft(sc.aircraft_path)
    rigid = FlightSimulation(a, altitude=sc.altitude, flexible=False).trim(sc.speed)
    sim = FlightSimulation(a, altitude=sc.altitude, gust=sc.gust, flexible=True, substeps=sc.substeps,
                           jsbsim_dt=sc.jsbsim_dt, symmetric=is_symmetric(sc, a))
    sim.trim(sc.speed, x0=[rigid.alpha, rigid.elevator, rigid.throttle])
    return sim


def bench(repeat):
    rows = {}
    for name in SCENARIOS:
        sc = load_scenario(scenarios_dir() / f"{name}.toml")
        rtf = []
        for _ in range(repeat):
            sim = trimmed(sc)
            t0 = time.perf_counter()
            res = sim.run(sc.duration)
            rtf.append(res["sim_time_s"] / (time.perf_counter() - t0))
        rows[name] = {"real_time_factor": statistics.median(rtf), "runs": rtf, "duration_s": sc.duration}
    for name in SCENARIOS:
        rows[name]["ratio_to_hale_gust"] = rows[name]["real_time_factor"] / rows["hale_gust"]["real_time_factor"]
    return rows


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    rows = bench(args.repeat)
    if args.json:
        print(json.dumps({"cases": rows}))
        return
    for name, r in rows.items():
        print(f"{name:>16s}: {r['real_time_factor']:7.1f}x real time (median of {len(r['runs'])}), "
              f"{r['ratio_to_hale_gust']:.2f} x the main job's")


if __name__ == "__main__":
    main()
