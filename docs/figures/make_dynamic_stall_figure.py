"""Figure and numbers of the dynamic-stall page (docs/validation/dynamic_stall.md).

Run from the project root: ``python docs/figures/make_dynamic_stall_figure.py``. Writes dynamic_stall.png next to
this script and prints the page's table: McAlister et al.'s frame 10022 (NACA 0012, alpha = 12 + 9.9 sin wt deg,
k = 0.098; the digitised loops of data/mcalister1982_frame10022.csv) against one strip with Leishman-Beddoes
dynamic stall and with the quasi-static blend (flexflight.validation.naca0012_frame_10022), and the static curve
of the same fit (the section held at each angle).
"""

from __future__ import annotations

import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from flexflight.aero.section import RigidSection  # noqa: E402
from flexflight.validation import NACA0012_M03, naca0012_frame_10022  # noqa: E402

HERE = Path(__file__).resolve().parent


def measured():
    rows = [r for r in csv.reader(line for line in (HERE / "data" / "mcalister1982_frame10022.csv").open()
                                  if not line.startswith("#"))][1:]
    out = {}
    for q, a, v in rows:
        out.setdefault(q, []).append((float(a), float(v)))
    return {q: np.array(v).T for q, v in out.items()}


def loop_area(a_deg, c):
    """The loop's area, -closed integral of c d(alpha) [rad]: positive for a clockwise loop."""
    a = np.radians(np.r_[a_deg, a_deg[:1]])
    c = np.r_[c, c[:1]]
    return float(-np.sum(0.5 * (c[1:] + c[:-1]) * np.diff(a)))


def main():
    ref = measured()
    lb = naca0012_frame_10022()
    qs = naca0012_frame_10022(stall="quasi_static")
    cla = NACA0012_M03["cl_alpha"]
    sec = RigidSection(chord=1.0, elastic_axis=0.25, aerodynamic_centre=0.25, speed=1.0, density=1.0,
                       stall="leishman_beddoes", cl_alpha=cla, cl0=-cla * np.radians(NACA0012_M03["alpha0_deg"]),
                       cd0=NACA0012_M03["cd0"], cm0=NACA0012_M03["cm0"])
    a_s = np.linspace(1.0, 23.0, 89)
    static = np.array([sec.steady(np.radians(a)) for a in a_s])

    fig, ax = plt.subplots(1, 2, figsize=(11, 4.4))
    for k, (q, col, label) in enumerate((("cl", 1, "$c_l$"), ("cm", 3, "$c_{m,c/4}$"))):
        ax[k].plot(*ref[q], "o", ms=3.5, color="k", label="McAlister et al. 1982, frame 10022")
        ax[k].plot(lb[0], lb[col], color="C0", label="Leishman-Beddoes (strip)")
        ax[k].plot(qs[0], qs[col], color="C1", ls="--", label="quasi-static blend (strip)")
        ax[k].plot(a_s, static[:, 0 if q == "cl" else 2], color="0.5", ls=":", label="static curve of the fit")
        ax[k].set_xlabel(r"$\alpha$ [deg]")
        ax[k].set_ylabel(label)
        ax[k].grid(alpha=0.3)
    ax[0].legend(fontsize=8, loc="upper left")
    fig.suptitle(r"NACA 0012, $\alpha = 12° + 9.9° \sin\omega t$, $k = 0.098$")
    fig.tight_layout()
    fig.savefig(HERE / "dynamic_stall.png", dpi=110)

    print("| | cl max | at alpha | cm min | at alpha | cl loop area | cm loop area |")
    print("|---|---|---|---|---|---|---|")
    for name, (a, cl, cm) in (("measured", (ref["cl"][0], ref["cl"][1], None)),
                              ("Leishman-Beddoes", (lb[0], lb[1], lb[3])),
                              ("quasi-static blend", (qs[0], qs[1], qs[3]))):
        if cm is None:
            am, cmv = ref["cm"]
            i, j = np.argmax(cl), np.argmin(cmv)
            print(f"| {name} | {cl[i]:.3f} | {a[i]:.1f}° | {cmv[j]:.3f} | {am[j]:.1f}° | {loop_area(a, cl):.3f} | "
                  f"{loop_area(am, cmv):.4f} |")
        else:
            i, j = np.argmax(cl), np.argmin(cm)
            print(f"| {name} | {cl[i]:.3f} | {a[i]:.1f}° | {cm[j]:.3f} | {a[j]:.1f}° | {loop_area(a, cl):.3f} | "
                  f"{loop_area(a, cm):.4f} |")


if __name__ == "__main__":
    main()
