"""Cost of the aerodynamic models side by side: strip theory, the vortex-lattice correction (--aero vlm),
Leishman-Beddoes dynamic stall ([aero] stall) and a tabulated section polar ([aero.surfaces.*] polar).

Run: python benchmarks/bench_aero_models.py [--repeat N] [--json]

On the Patil-Hodges-Cesnik wing (``aircraft/patil_hale/wing.toml``, 16 i-beam elements, 17 strips; the lattice
mirrored, 4 chordwise panels: 68 panels, 136 with the image) at 25 m/s and 2 degrees root angle:

1. the static aeroelastic equilibrium (``flexflight aerostatic``) with each model: median wall time, Newton
   iterations, lattice passes;
2. one lattice update (``AeroelasticSystem.induced_velocity``: the lattice on the deformed shape, its influence
   matrix, the solve), against one residual of the monolithic system;
3. the gust response (``flexflight gust``: 1 s of the file's 1-cos gust at 5 ms, Jones/Wagner), each model: time
   per step and the real-time factor (simulated over wall time).

The rows: ``strip``, ``vlm``, ``strip_dynamic_stall`` (the strips with Leishman-Beddoes, NACA 0012 constants:
four more states per strip) and ``strip_polar`` (the strips looking up aircraft/polars/naca0012_re1e6.toml).

The main job (``flexflight run``) flies strips only: its real-time factor is bench_flight.py's.
Medians of N (default 5) after one warm-up run (numba's compilation).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import dataclasses

import numpy as np

from flexflight.aero.system import AeroelasticSystem
from flexflight.analysis.aeroelastic import equilibrium, gust_response
from flexflight.model_io import load_model
from flexflight.paths import aircraft_dir
from flexflight.polar_io import read_polar

WING = aircraft_dir() / "patil_hale" / "wing.toml"
SPEED, ANGLE = 25.0, np.radians(2.0)


def median_time(fun, repeat):
    fun()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fun()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    base = load_model(WING)
    stall = dataclasses.replace(base, aero=dataclasses.replace(base.aero, stall="leishman_beddoes"))
    polar = read_polar(aircraft_dir() / "polars" / "naca0012_re1e6.toml")
    tabled = dataclasses.replace(base, aero=dataclasses.replace(base.aero, surfaces=tuple(
        dataclasses.replace(s, polar=polar) for s in base.aero.surfaces)))
    rows = {}
    for name, model, aero in (("strip", base, "strip"), ("vlm", base, "vlm"),
                              ("strip_dynamic_stall", stall, "strip"), ("strip_polar", tabled, "strip")):
        def static():
            s = AeroelasticSystem(model, speed=SPEED, root_angle=ANGLE, gust=None, aero_model=aero)
            return s, equilibrium(s)

        t_static, (system, eq) = median_time(static, args.repeat)
        t_res, _ = median_time(lambda: [system.rhs(eq.y, 0.0, jacobian=False) for _ in range(100)], args.repeat)
        row = {"static_s": t_static, "newton_iterations": eq.iterations, "lattice_passes": eq.lattice_passes,
               "residual_ms": 10 * t_res}
        if aero == "vlm":
            t_lat, _ = median_time(lambda: [system.induced_velocity(eq.y) for _ in range(10)], args.repeat)
            row["lattice_update_ms"] = 100 * t_lat

        def gust():
            s = AeroelasticSystem(model, speed=SPEED, root_angle=ANGLE, aero_model=aero)
            return gust_response(s, t_end=1.0, dt=0.005)

        t_gust, res = median_time(gust, max(1, args.repeat // 2))
        steps = len(res.t) - 1
        row.update({"gust_step_ms": 1e3 * t_gust / steps, "gust_real_time_factor": 1.0 / t_gust,
                    "gust_peak_root_moment_nm": float(np.abs(res.root_load[:, 3]).max())})
        rows[name] = row
    for name in ("vlm", "strip_dynamic_stall", "strip_polar"):
        rows[f"ratio_{name}_over_strip"] = {k: rows[name][k] / rows["strip"][k] for k in ("static_s", "gust_step_ms")}
    if args.json:
        print(json.dumps(rows))
        return
    for k, v in rows.items():
        print(k, {a: (round(b, 4) if isinstance(b, float) else b) for a, b in v.items()})


if __name__ == "__main__":
    main()
