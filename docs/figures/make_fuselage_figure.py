"""Figure of docs/flight.md: the T-tail HALE's gust encounter with a flexible and a rigid fuselage.

Run from the project root: ``python docs/figures/make_fuselage_figure.py`` (about 20 s).
Writes ttail_fuselage_gust.png and prints the peaks. Both runs are the scenario's default: the wings, the body
and (flexible) the fuselage's modes stepped together.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from flexflight.flight.aircraft import load_aircraft  # noqa: E402
from flexflight.flight.scenario import load_scenario  # noqa: E402
from flexflight.flight.simulation import FlightSimulation  # noqa: E402
from flexflight.paths import aircraft_file, scenarios_dir  # noqa: E402

HERE = Path(__file__).resolve().parent


def main():
    sc = load_scenario(scenarios_dir() / "ttail_hale_gust.toml")
    ac = load_aircraft(aircraft_file("ttail_hale", "aircraft.toml"))
    runs = {}
    for label, a in (("flexible fuselage and tail", ac), ("rigid fuselage and tail", dataclasses.replace(ac, fuselage=None))):
        sim = FlightSimulation(a, altitude=sc.altitude, gust=sc.gust)
        trim = sim.trim(sc.speed)
        recs = []
        sim.run(sc.duration, on_output=recs.append, control_input=sc.control_input)
        runs[label] = trim, recs
        nz = np.array([r["load_factor"] for r in recs])
        print(f"{label}: trim elevator {np.degrees(trim.elevator):.3f} deg, load factor {nz.min():.4f}..{nz.max():.4f}")
    fig, ax = plt.subplots(3, 1, figsize=(7.5, 7.5), sharex=True)
    for label, (_, recs) in runs.items():
        t = np.array([r["t"] for r in recs])
        ax[0].plot(t, [r["load_factor"] for r in recs], label=label)
        ax[1].plot(t, np.degrees([r["q"] for r in recs]), label=label)
        if "fus_htail_right_dz" in recs[0]:
            ax[2].plot(t, [1e3 * r["fus_tail_dz"] for r in recs], "C2", label="fuselage end (tail)")
            ax[2].plot(t, [1e3 * r["fus_htail_right_dz"] for r in recs], "C3--", label="tailplane tip")
    ax[0].set_ylabel("load factor")
    ax[1].set_ylabel("pitch rate (deg/s)")
    ax[2].set_ylabel("flexible: vertical\ndeflection (mm)")
    ax[2].set_xlabel("time (s)")
    ax[0].set_title("T-tail HALE, 1 m/s 1-cos gust (H = 5 m) at 10 m/s, then a 2° elevator doublet")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(HERE / "ttail_fuselage_gust.png", dpi=120)


if __name__ == "__main__":
    main()
