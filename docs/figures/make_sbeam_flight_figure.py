"""s-beam wings in flight against i-beam wings: the default gust (docs/flight.md, "s-beam wings").

Run from the project root: ``python docs/figures/make_sbeam_flight_figure.py`` (about a minute).
The Patil HALE through scenarios/hale_gust.toml's 1-cos gust (5 s, 50 ms structural steps, one wing
computed), trimmed flexibly: with i-beam and s-beam wings stepped with the body, and with s-beam wings
and the mean-axes exchange. Left: load factor and tip deflection. Right: the s-beam minus i-beam
differences (tip less its trim difference) on 8 and 16 elements, coupled and mean axes. Prints the
largest differences.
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

HERE = Path(__file__).parent
TRIM_GUESS = [0.155, -0.109, 0.09]


def flown(name, elements, coupled, duration=5.0):
    """(time, load factor, tip) of the default gust flown by aircraft ``name`` on ``elements`` per wing."""
    sc = load_scenario(scenarios_dir() / "hale_gust.toml")
    aircraft = load_aircraft(aircraft_file(name, "aircraft.toml"))
    wm = aircraft.wing_model
    aircraft = dataclasses.replace(aircraft, wing_model=dataclasses.replace(
        wm, members=tuple(dataclasses.replace(m, elements=elements) for m in wm.members)))
    sim = FlightSimulation(aircraft, altitude=sc.altitude, gust=sc.gust, substeps=sc.substeps, jsbsim_dt=sc.jsbsim_dt,
                           inertial_coupling=coupled, symmetric=True)
    sim.trim(sc.speed, x0=TRIM_GUESS)
    recs = []
    sim.run(duration, on_output=recs.append)
    return (np.array([r["t"] for r in recs]), np.array([r["load_factor"] for r in recs]),
            np.array([r["tip"] for r in recs]))


def main():
    runs = {(name, ne, coupled): flown(name, ne, coupled)
            for ne in (8, 16) for coupled in (True, False) for name in ("patil_hale", "patil_hale_sbeam")}
    fig, axes = plt.subplots(2, 2, figsize=(11, 6.5), sharex=True)
    t, n_i, tip_i = runs["patil_hale", 16, True]
    _, n_s, tip_s = runs["patil_hale_sbeam", 16, True]
    _, n_m, tip_m = runs["patil_hale_sbeam", 16, False]
    for ax, k, label in ((axes[0, 0], 1, "load factor"), (axes[1, 0], 2, "tip deflection [m]")):
        ax.plot(t, runs["patil_hale", 16, True][k], "k-", lw=2.2, label="i-beam, with the body")
        ax.plot(t, runs["patil_hale_sbeam", 16, True][k], "C1--", lw=1.4, label="s-beam, with the body")
        ax.plot(t, runs["patil_hale_sbeam", 16, False][k], "C0:", lw=1.4, label="s-beam, mean axes")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    axes[0, 0].set_title("16 elements per wing, 50 ms steps")
    for ne, style in ((8, "-"), (16, "--")):
        for coupled, colour in ((True, "C1"), (False, "C0")):
            _, n_a, tip_a = runs["patil_hale", ne, coupled]
            _, n_b, tip_b = runs["patil_hale_sbeam", ne, coupled]
            d_tip = (tip_b - tip_a) - (tip_b[0] - tip_a[0])
            what = f"{ne} el., {'with the body' if coupled else 'mean axes'}"
            axes[0, 1].plot(t, n_b - n_a, colour + style, lw=1.2, label=what)
            axes[1, 1].plot(t, 1e3 * d_tip, colour + style, lw=1.2, label=what)
            print(f"{what}: load factor {np.abs(n_b - n_a).max():.3e}, tip {1e3 * np.abs(d_tip).max():.2f} mm")
    axes[0, 1].set_ylabel("load factor, s-beam minus i-beam")
    axes[1, 1].set_ylabel("tip, s-beam minus i-beam [mm]\n(less the trim difference)")
    axes[0, 1].legend(fontsize=8)
    axes[0, 1].set_title("differences")
    for ax in axes[1]:
        ax.set_xlabel("time [s]")
    for ax in axes[:, 1]:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    out = HERE / "hale_gust_sbeam_vs_ibeam.png"
    fig.savefig(out, dpi=110)
    print(out)


if __name__ == "__main__":
    main()
