"""The jsbsim package's c172x holding altitude with its own autopilot (c172ap.xml) through a vertical 1-cos gust,
rigid (plain JSBSim: ``--rigid``) and with the flexible wings of aircraft/overlays/c172x_flex.toml.

Run: python docs/figures/make_native_figure.py   (writes docs/figures/c172x_gust_altitude_hold.png)

Top: altitude against the autopilot's set point (4,000 ft); middle: load factor and JSBSim's vertical gust; bottom:
the right wing's tip deflection and the elevator the autopilot commands.
"""

from __future__ import annotations

import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from flexflight.flight.native import run_jsbsim_script
from flexflight.scratch import scratch_dir

HERE = Path(__file__).parent
ROOT = HERE.parents[1]
SCRIPT = ROOT / "scenarios" / "jsbsim" / "c172x_gust_altitude_hold.xml"
OVERLAY = ROOT / "aircraft" / "overlays" / "c172x_flex.toml"
SET_POINT_M = 4000 * 0.3048


def history(flexible: bool) -> dict:
    with scratch_dir("figure") as d:
        out = d / "h.csv"
        run_jsbsim_script(SCRIPT, OVERLAY, out=out, flexible=flexible)
        rows = list(csv.DictReader(open(out)))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def main():
    rigid, flex = history(False), history(True)
    fig, (a1, a2, a3) = plt.subplots(3, 1, figsize=(8, 8.5), sharex=True)
    for h, label, style in ((rigid, "rigid (plain JSBSim)", "k-"), (flex, "flexible wings", "C0--")):
        a1.plot(h["t"], h["altitude"] - SET_POINT_M, style, label=label)
        a2.plot(h["t"], h["load_factor"], style, label=label)
        a3.plot(h["t"], np.degrees(h["elevator"]), style)
    a1.set_ylabel("altitude − set point [m]")
    a1.legend()
    a1.axvspan(10, 12, color="0.9")
    a2.axvspan(10, 12, color="0.9")
    a2.set_ylabel("load factor")
    a3.set_ylabel("elevator [deg]")
    a3b = a3.twinx()
    a3b.plot(flex["t"], 100 * flex["tip"], "C3-", lw=1)
    a3b.set_ylabel("tip deflection [cm]", color="C3")
    a3.set_xlabel("t [s]")
    a1.set_title("c172x, c172ap altitude hold, 25 ft/s vertical 1-cos gust at 10-12 s")
    fig.tight_layout()
    fig.savefig(HERE / "c172x_gust_altitude_hold.png", dpi=110)


if __name__ == "__main__":
    main()
