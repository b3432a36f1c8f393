"""Figures and table of the vortex-lattice page (docs/validation/patil_hale_vlm.md).

Run from the project root: ``python docs/figures/make_vlm_figures.py``. Writes patil_hale_vlm.png next to this
script and prints the page's table, from the shipped wing file only: the Patil HALE semi-wing at 25 m/s, no
gravity, root angles 1, 2 and 4 deg, strip theory against the lattice-corrected strips (``--aero vlm``).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from flexflight.aero.system import AeroelasticSystem  # noqa: E402
from flexflight.analysis.aeroelastic import equilibrium  # noqa: E402
from flexflight.model_io import load_model  # noqa: E402
from flexflight.paths import aircraft_dir  # noqa: E402

HERE = Path(__file__).resolve().parent
WING = aircraft_dir() / "patil_hale" / "wing.toml"


def case(model, angle_deg, aero_model):
    system = AeroelasticSystem(model, speed=25.0, root_angle=np.radians(angle_deg), gust=None, aero_model=aero_model)
    eq = equilibrium(system)
    out = system.strip_outputs(eq.y)
    order = np.argsort(out["positions"][:, 1])
    tip = system.point_positions(eq.y)["tip"]
    root = system.root_load(eq.y)
    return {"tip_z": tip[2], "root_mx": root[3], "lift": root[2], "y": out["positions"][order, 1],
            "z": out["positions"][order, 2], "lpl": out["lift_per_length"][order], "alpha": out["alpha"][order],
            "passes": eq.lattice_passes}


def main():
    model = load_model(WING)
    rows, curves = [], {}
    print("| root angle | tip deflection, strip | VLM | difference | root bending moment, strip | VLM | difference "
          "| lift, strip | VLM | lattice passes |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for a in (1.0, 2.0, 4.0):
        s, v = case(model, a, "strip"), case(model, a, "vlm")
        curves[a] = (s, v)
        print(f"| {a:g}° | {s['tip_z']:.4f} m | {v['tip_z']:.4f} m | {100 * (v['tip_z'] / s['tip_z'] - 1):+.1f} % "
              f"| {s['root_mx']:.2f} N m | {v['root_mx']:.2f} N m | {100 * (v['root_mx'] / s['root_mx'] - 1):+.1f} % "
              f"| {s['lift']:.2f} N | {v['lift']:.2f} N | {v['passes']} |")
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    for a, (s, v) in curves.items():
        line, = ax[0].plot(s["y"], s["lpl"], "--")
        ax[0].plot(v["y"], v["lpl"], "-", color=line.get_color(), label=f"{a:g}°")
        ax[1].plot(s["y"], s["z"], "--", color=line.get_color())
        ax[1].plot(v["y"], v["z"], "-", color=line.get_color(), label=f"{a:g}°")
    ax[0].set_xlabel("deformed y [m]")
    ax[0].set_ylabel("lift per span [N/m]")
    ax[0].set_title("span loading: strips (dashed), lattice-corrected (solid)")
    ax[1].set_xlabel("deformed y [m]")
    ax[1].set_ylabel("deflection z [m]")
    ax[1].set_title("deformed wing at 25 m/s")
    for x in ax:
        x.grid(alpha=0.3)
        x.legend(title="root angle")
    fig.tight_layout()
    fig.savefig(HERE / "patil_hale_vlm.png", dpi=110)


if __name__ == "__main__":
    main()
