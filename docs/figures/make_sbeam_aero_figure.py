"""The strain-based aeroelastic wing against the intrinsic one (docs/validation/sbeam_vs_ibeam_aeroelastic.md).

Run from the project root: ``python docs/figures/make_sbeam_aero_figure.py`` (about a minute).
Left: the s-beam minus i-beam differences on refined meshes, static trim of the Patil HALE flight
wing (25 m/s, rho = 0.0889 kg/m^3, 8.9 deg at the root, its weight; 8, 16, 32 elements) and the 1-cos
gust through the clamped wing.toml wing (2 deg; 4, 8, 16 elements at dt 0.04, 0.02, 0.01 s), with a
slope-2 line. Right: the two wings' gust tip histories on 16 elements. Prints the numbers.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from flexflight.aero.sbeam_system import SBeamAeroelasticSystem  # noqa: E402
from flexflight.aero.system import AeroelasticSystem  # noqa: E402
from flexflight.analysis.aeroelastic import equilibrium, gust_response  # noqa: E402
from flexflight.flight.aircraft import load_aircraft  # noqa: E402
from flexflight.model_io import load_model  # noqa: E402
from flexflight.paths import aircraft_file  # noqa: E402

HERE = Path(__file__).parent
SPEED, ROOT_ANGLE = 25.0, np.radians(8.9)


def meshed(model, elements):
    return dataclasses.replace(model, members=tuple(dataclasses.replace(m, elements=elements) for m in model.members))


def pair(model, **kw):
    return (AeroelasticSystem(model.with_formulation("i"), **kw),
            SBeamAeroelasticSystem(model.with_formulation("s"), **kw))


def main():
    wm = load_aircraft(aircraft_file("patil_hale", "aircraft.toml")).wing_model
    static = []
    for ne in (8, 16, 32):
        model = dataclasses.replace(meshed(wm, ne), gravity=np.array([0.0, 0.0, -9.81]))
        si, ss = pair(model, speed=SPEED, root_angle=ROOT_ANGLE, gust=None)
        ei, es = equilibrium(si), equilibrium(ss)
        ti, ts = si.point_positions(ei.y)["tip"][2], ss.point_positions(es.y)["tip"][2]
        mi, ms = si.root_load(ei.y)[3], ss.root_load(es.y)[3]
        static.append({"elements": ne, "tip_i": float(ti), "tip_s": float(ts), "root_moment_i": float(mi),
                       "root_moment_s": float(ms)})
    wing = load_model(aircraft_file("patil_hale", "wing.toml"))
    gust, hist = [], None
    for ne, dt in ((4, 0.04), (8, 0.02), (16, 0.01)):
        gi, gs = (gust_response(s, t_end=1.2, dt=dt) for s in pair(meshed(wing, ne), root_angle=np.radians(2.0)))
        gust.append({"elements": ne, "dt": dt,
                     "tip": float(np.abs(gs.tip_displacement[:, 2] - gi.tip_displacement[:, 2]).max()),
                     "root_moment": float(np.abs(gs.root_load[:, 3] - gi.root_load[:, 3]).max()),
                     "tip_rise_i": float(gi.tip_displacement[:, 2].max() - gi.tip_displacement[0, 2])})
        hist = (gi.t, gi.tip_displacement[:, 2], gs.tip_displacement[:, 2])
    for row in static:
        print(f"static {row['elements']:3d} el: tip {row['tip_i']:.4f} (i) {row['tip_s']:.4f} (s) "
              f"diff {1e3 * (row['tip_s'] - row['tip_i']):.2f} mm; root moment diff "
              f"{row['root_moment_s'] - row['root_moment_i']:.2f} N m (i {row['root_moment_i']:.1f})")
    for row in gust:
        print(f"gust {row['elements']:3d} el, dt {row['dt']:.2f}: tip history diff {1e3 * row['tip']:.2f} mm, "
              f"root moment {row['root_moment']:.2f} N m (tip rise {row['tip_rise_i']:.3f} m)")
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4))
    ne_s = np.array([r["elements"] for r in static], float)
    d_s = np.abs([r["tip_s"] - r["tip_i"] for r in static])
    ne_g = np.array([r["elements"] for r in gust], float)
    d_g = np.array([r["tip"] for r in gust])
    ax.loglog(ne_s, 1e3 * d_s, "o-", label="static trim, flight wing: tip")
    ax.loglog(ne_g, 1e3 * d_g, "s-", label="1-cos gust, clamped wing: tip history (dt halved too)")
    ref = 1e3 * d_s[0] * (ne_s[0] / ne_s) ** 2
    ax.loglog(ne_s, ref, "k:", label="slope 2")
    ax.set_xlabel("elements per semi-wing")
    ax.set_ylabel("|s-beam − i-beam| (mm)")
    ax.legend(fontsize=8, loc="upper right")
    ax.grid(True, which="both", alpha=0.3)
    t, zi, zs = hist
    bx.plot(t, zi, label="i-beam, 16 el")
    bx.plot(t, zs, "--", label="s-beam, 16 el")
    bx.set_xlabel("t (s)")
    bx.set_ylabel("tip deflection (m)")
    bx.legend()
    bx.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(HERE / "sbeam_vs_ibeam_aeroelastic.png", dpi=120)
    (HERE / "data").mkdir(exist_ok=True)
    (HERE / "data" / "sbeam_vs_ibeam_aeroelastic.json").write_text(json.dumps({"static": static, "gust": gust},
                                                                               indent=1))


if __name__ == "__main__":
    main()
