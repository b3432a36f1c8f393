"""s-beams against i-beams on Pai's strip on a 32 Hz moving base (the paper's Fig. 5 vs Fig. 4).

Run: python docs/figures/make_pai_sbeam_figure.py [--periods N]
Both start from rest about the gravity equilibrium of the shipped pai_upright.toml (40
elements) with the prescribed out-of-plane base motion (V_base = 0.3414 m/s, 32 Hz) and
dt = 0.01 / f_base: i-beams by the implicit mid-point rule, s-beams (dynamic equations at
the nodes, the Fig. 5 variant) by generalised alpha with rho_inf = 1.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from flexflight.analysis.dynamics import simulate  # noqa: E402
from flexflight.analysis.static import solve_static  # noqa: E402
from flexflight.model import HarmonicMotion, Support  # noqa: E402
from flexflight.paths import load_validation  # noqa: E402

V_BASE, F_BASE = 0.3414, 32.0
HERE = Path(__file__).parent


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--periods", type=int, default=5)
    args = ap.parse_args()
    motion = HarmonicMotion(frequency_hz=F_BASE, translation_amplitude=[0.0, V_BASE / (2 * np.pi * F_BASE), 0.0],
                            phase=np.pi / 2)
    base = dataclasses.replace(load_validation("pai_upright"),
                               supports=(Support(name="base", point="root", kind="prescribed", motion=motion),))
    out, numbers = {}, {}
    for form in "is":
        model = base.with_formulation(form)
        eq = solve_static(model)
        hist = simulate(model, t_end=args.periods / F_BASE, dt=0.01 / F_BASE, q0=eq.state, system=eq.system,
                        rho_inf=1.0, tol=1e-10)
        tip = hist.point_history("tip")[:, 1]
        out[form] = (hist.t, tip)
        numbers[f"{form}_wall_s"] = hist.wall_s
        numbers[f"{form}_iterations_per_step"] = float(hist.iterations[1:].mean())
    t = out["i"][0]
    diff = np.abs(out["s"][1] - out["i"][1]).max() / np.abs(out["i"][1]).max()
    numbers["max_tip_difference_relative"] = float(diff)
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for form, color, label in (("i", "tab:red", "i-beams (mid-point)"), ("s", "k", "s-beams (gen.-alpha)")):
        axes[0].plot(t, 1e3 * out[form][1], color=color, lw=0.8 if form == "i" else 0.6,
                     ls="-" if form == "i" else "--", label=label)
    axes[0].set_ylabel("tip out-of-plane position [mm]")
    axes[0].legend(fontsize=8)
    axes[1].plot(t, 1e3 * (out["s"][1] - out["i"][1]), color="tab:gray", lw=0.7)
    axes[1].set_ylabel("s minus i [mm]")
    axes[1].set_xlabel("t [s]")
    axes[0].set_title(f"Pai's strip, 40 elements, 32 Hz moving base: s- vs i-beams (max difference "
                      f"{100 * diff:.2f} % of the tip amplitude)", fontsize=10)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(HERE / "pai_sbeam_vs_ibeam.png", dpi=120)
    print(json.dumps(numbers, indent=1))


if __name__ == "__main__":
    main()
