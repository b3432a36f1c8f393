"""Figures of docs/flight.md: trim over speed (flexible vs rigid) and the gust encounter, flexible vs rigid.

Run from the project root: ``python docs/figures/make_flight_figures.py`` (about 2 minutes).
Writes hale_trim.png, hale_gust_flexible_vs_rigid.png and prints the trim table.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from flexflight.errors import NotConvergedError  # noqa: E402
from flexflight.flight.aircraft import load_aircraft  # noqa: E402
from flexflight.flight.run import is_symmetric  # noqa: E402
from flexflight.flight.scenario import load_scenario  # noqa: E402
from flexflight.flight.simulation import FlightSimulation  # noqa: E402
from flexflight.paths import aircraft_file, scenarios_dir  # noqa: E402

HERE = Path(__file__).resolve().parent


def trim_table():
    a = load_aircraft(aircraft_file("patil_hale", "aircraft.toml"))
    rows = []
    guess = None
    for v in (22.0, 25.0, 28.0, 31.0, 34.0, 37.0, 40.0):
        rig = FlightSimulation(a, altitude=20000.0, flexible=False).trim(v)
        try:
            fl = FlightSimulation(a, altitude=20000.0, flexible=True).trim(
                v, x0=guess or [rig.alpha, rig.elevator, rig.throttle])
            guess = [fl.alpha, fl.elevator, fl.throttle]
            rows.append((v, rig.alpha, fl.alpha, rig.elevator, fl.elevator, fl.throttle, fl.tip_displacement))
        except NotConvergedError as exc:
            print(f"{v} m/s: no flexible trim ({exc})")
            rows.append((v, rig.alpha, np.nan, rig.elevator, np.nan, np.nan, np.nan))
    print("| speed (m/s) | rigid alpha (deg) | flexible alpha (deg) | rigid elevator (deg) | flexible elevator (deg) "
          "| flexible throttle | tip displacement (m) |")
    print("|---|---|---|---|---|---|---|")
    for v, ar, af, er, ef, th, tip in rows:
        print(f"| {v:.0f} | {np.degrees(ar):.3f} | {np.degrees(af):.3f} | {np.degrees(er):.3f} | {np.degrees(ef):.3f} "
              f"| {th:.3f} | {tip:.3f} |")
    r = np.array(rows, float)
    from flexflight.validation import PATIL_TRIM_ELASTIC, PATIL_TRIM_RIGID, PATIL_TRIM_SHAPE_25

    fig, ax = plt.subplots(1, 3, figsize=(15, 4))
    ax[0].plot(r[:, 0], np.degrees(r[:, 1]), "C0o-", label="rigid, flexflight")
    ax[0].plot(r[:, 0], np.degrees(r[:, 2]), "C1s-", label="flexible, flexflight")
    ax[0].plot(*PATIL_TRIM_RIGID, "C0x", ms=8, label="rigid, Patil et al. 2001")
    ax[0].plot(*PATIL_TRIM_ELASTIC, "C1+", ms=9, label="elastic, Patil et al. 2001")
    sim = FlightSimulation(a, altitude=20000.0, flexible=True)
    sim.trim(25.0, x0=[0.15, -0.1, 0.1])
    pos = sim.wings[0].system.node_positions(sim.wings[0].y)
    ax[2].plot(pos[:, 1], pos[:, 2], "C1s-", label="flexflight (16 elements)")
    ax[2].plot(*PATIL_TRIM_SHAPE_25, "k+", ms=9, label="Patil et al. 2001")
    ax[2].set_xlabel("y (m)")
    ax[2].set_ylabel("z (m)")
    ax[2].set_aspect("equal")
    ax[2].set_title("trimmed right wing at 25 m/s")
    ax[2].legend(fontsize=8)
    ax[0].set_xlabel("speed (m/s)")
    ax[0].set_ylabel("trim angle of attack (deg)")
    ax[0].legend(fontsize=8)
    ax[1].plot(r[:, 0], r[:, 6], "C1s-")
    ax[1].set_xlabel("speed (m/s)")
    ax[1].set_ylabel("wing tip displacement at trim (m)")
    fig.suptitle("Patil HALE at 20 km: level-flight trim")
    fig.tight_layout()
    fig.savefig(HERE / "hale_trim.png", dpi=110)


def gust():
    sc = load_scenario(scenarios_dir() / "hale_gust.toml")
    a = load_aircraft(sc.aircraft_path)
    runs = {}
    # flexible (the wings' relative-motion inertia coupled, as flexflight run flies it); the same without it
    # (mean axes); stiff (x 1e4) through the same unsteady strips (flexibility alone); rigid (JSBSim + the
    # quasi-steady gust increment: also no lift lag)
    for key, flex, scale, coupled in (("flexible", True, 1.0, True), ("flexible, mean axes", True, 1.0, False),
                                      ("stiff wings (x1e4), same aerodynamics", True, 1e4, True),
                                      ("rigid (JSBSim, quasi-steady gust)", False, 1.0, None)):
        # as flexflight run flies it: the symmetric gust computes one wing and mirrors it
        sim = FlightSimulation(a, altitude=sc.altitude, gust=sc.gust, flexible=flex, substeps=sc.substeps,
                               jsbsim_dt=sc.jsbsim_dt, stiffness_scale=scale, symmetric=is_symmetric(sc, a),
                               inertial_coupling=coupled)
        sim.trim(sc.speed)
        rec = []
        sim.run(sc.duration, on_output=rec.append)
        runs[key] = rec
    fig, ax = plt.subplots(2, 2, figsize=(11, 7))
    for lab, rec in runs.items():
        t = np.array([r["t"] for r in rec])
        flex = lab == "flexible"
        if lab == "flexible, mean axes":
            ax[1, 1].plot(t, [r["tip"] for r in rec], "C0--", label="tip, mean axes")
        ax[0, 0].plot(t, np.degrees([r["alpha"] for r in rec]), label=lab)
        ax[0, 1].plot(t, [r["load_factor"] for r in rec], label=lab)
        ax[1, 0].plot(t, [r["altitude"] - sc.altitude for r in rec], label=lab)
        if flex:
            ax[1, 1].plot(t, [r["tip"] for r in rec], label="tip displacement (m)")
            ax2 = ax[1, 1].twinx()
            ax2.plot(t, [r["root_moment"] for r in rec], "C1", label="root bending moment (N m)")
            ax2.set_ylabel("root bending moment (N m)", color="C1")
    ax[0, 0].set_ylabel("alpha (deg)")
    ax[0, 1].set_ylabel("load factor Nz")
    ax[1, 0].set_ylabel("altitude change (m)")
    ax[1, 1].set_ylabel("right tip displacement (m)")
    for a_ in ax.ravel():
        a_.set_xlabel("t (s)")
    ax[0, 0].legend(fontsize=8)
    fig.suptitle("hale_gust.toml: 1-cos up-gust 1.5 m/s, H = 10 m, 25 m/s at 20 km")
    fig.tight_layout()
    fig.savefig(HERE / "hale_gust_flexible_vs_rigid.png", dpi=110)
    for lab, rec in runs.items():
        nz = [r["load_factor"] for r in rec]
        print(f"{lab}: load factor {nz[0]:.4f} at trim, {min(nz):.4f} .. {max(nz):.4f}, "
              f"max tip {max(r['tip'] for r in rec):.3f} m (trim {rec[0]['tip']:.3f}), "
              f"max root moment {max(r['root_moment'] for r in rec):.1f} (trim {rec[0]['root_moment']:.1f})")


if __name__ == "__main__":
    trim_table()
    gust()
