"""Figures for Pai's titanium strip on a harmonically moving base (paper Figs. 3-4).

Run: python docs/figures/make_pai_figures.py [--periods N]
Loads the shipped scenarios/validation/pai_upright.toml, replaces its clamped base by a
prescribed harmonic translation out of plane (base velocity V_base sin(2 pi f t),
V_base = 0.3414 m/s) and integrates from rest about the gravity-loaded equilibrium with
the implicit mid-point rule, dt = 0.01 / f_base, nonlinear and linearised (Eq. 30).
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

from flexflight.analysis.dynamics import LinearizedFirstOrder, simulate  # noqa: E402
from flexflight.analysis.static import solve_static  # noqa: E402
from flexflight.model import HarmonicMotion, Support  # noqa: E402
from flexflight.model_io import load_model  # noqa: E402
from flexflight.paths import validation_file  # noqa: E402

V_BASE = 0.3414  # m/s (paper Sec. IV.B)
HERE = Path(__file__).parent


def run(f_base: float, periods: int, elements: int = 40):
    model = load_model(validation_file("pai_upright.toml"))
    model = dataclasses.replace(model, members=(dataclasses.replace(model.members[0], elements=elements),))
    amp = V_BASE / (2 * np.pi * f_base)
    # displacement A sin(wt + pi/2): the base starts at rest at +A, velocity -V_base sin(wt)
    motion = HarmonicMotion(frequency_hz=f_base, translation_amplitude=[0.0, amp, 0.0], phase=np.pi / 2)
    model = dataclasses.replace(model, supports=(Support(name="base", point="root", kind="prescribed",
                                                         motion=motion),))
    eq = solve_static(model)
    system = eq.system
    dt = 0.01 / f_base
    from flexflight.analysis.modes import modes

    mres = modes(model, count=12, system=system)
    trans = mres.system.modal_translations(mres.equilibrium, mres.shapes).real  # (nodes, 3, modes)
    frac = (trans[:, 1] ** 2).sum(0) / np.maximum((trans**2).sum(axis=(0, 1)), 1e-300)
    total = (trans**2).sum(axis=(0, 1))
    sel = np.nonzero((frac > 0.99) & (total > 1e-8 * total.max()))[0]
    masses = system.node_mass[system.free_nodes, 0, 0]
    ys = trans[system.free_nodes, 1][:, sel]
    ys = ys / np.sqrt((masses[:, None] * ys**2).sum(0))  # mass-normalised on the translations
    out = {"modal": (ys, mres.frequencies_hz[sel], masses)}
    for label, sys_ in (("nonlinear", system), ("linear", LinearizedFirstOrder(system, eq.state))):
        hist = simulate(model, t_end=periods / f_base, dt=dt, q0=eq.state, system=sys_, tol=1e-10)
        vy, z = [], None
        for x in hist.q:
            frames, pos = system.kinematics(x)
            nf = len(system.free_nodes)
            vloc = x[: system.n_v].reshape(nf, 6)[:, :3]
            vg = np.einsum("nij,nj->ni", frames[system.free_nodes], vloc)
            vy.append(vg[:, 1])
            z = pos[system.free_nodes, 2]
        base_v = np.array([motion.evaluate(t)[1][1] for t in hist.t])
        root_elem = system.parent_elem[system.free_nodes[np.argmin(np.linalg.norm(
            system.x0[system.free_nodes] - system.x0[system.root], axis=1))]]
        axial = hist.q[:, system.n_v + 6 * root_elem]
        out[label] = dict(t=hist.t, vy=np.array(vy), z=z, wall=hist.wall_s, iterations=hist.iterations.mean(),
                          base_v=base_v, axial=axial)
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--periods", type=int, default=30)
    args = ap.parse_args()
    length = 0.479
    numbers = {}
    fig, axes = plt.subplots(1, 2, figsize=(11, 5), sharey=False)
    results = {}
    for ax, f_base in zip(axes, (9.0, 32.0)):
        res = run(f_base, args.periods if f_base < 20 else 2 * args.periods)
        results[f_base] = res
        for label, color in (("linear", "tab:blue"), ("nonlinear", "tab:red")):
            r = res[label]
            last = r["vy"][-101:]
            order = np.argsort(r["z"])
            for row in last[::4]:
                ax.plot(row[order] / V_BASE, r["z"][order] / length, color=color, lw=0.5, alpha=0.6)
            ax.plot([], [], color=color, label=f"{label} i-beam, 40 el.")
            numbers[f"{f_base:g}Hz_{label}_max_v_over_Vbase"] = float(np.abs(last).max() / V_BASE)
            numbers[f"{f_base:g}Hz_{label}_iterations_per_step"] = float(r["iterations"])
            numbers[f"{f_base:g}Hz_{label}_wall_s"] = float(r["wall"])
        n_per = args.periods if f_base < 20 else 2 * args.periods
        ax.set_title(f"f_base = {f_base:g} Hz: last period of {n_per}, every 4th of 100 steps", fontsize=10)
        ax.set_xlabel("out-of-plane velocity / V_base")
        ax.set_ylabel("height s / L")
        ax.legend(loc="lower left", fontsize=8)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(HERE / "pai_base_excitation_profiles.png", dpi=120)

    # 2:1 internal resonance at 32 Hz: modal velocities of the out-of-plane modes 3 and 4
    res = results[32.0]
    shapes, freqs, masses = res["modal"]
    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    for ax, k in zip(axes[:2], (2, 3)):
        for label, color in (("linear", "tab:blue"), ("nonlinear", "tab:red")):
            r = res[label]
            base = r["base_v"][:, None]
            vrel = r["vy"] - base  # velocity relative to the moving base
            eta_dot = (vrel * masses[None, :]) @ shapes[:, k]
            ax.plot(r["t"], eta_dot, color=color, lw=0.6, label=label)
            numbers[f"32Hz_{label}_mode{k + 1}_max_modal_velocity"] = float(np.abs(eta_dot).max())
        ax.set_ylabel(f"mode {k + 1} ({freqs[k]:.2f} Hz)\nmodal velocity")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper left")
    for label, color in (("linear", "tab:blue"), ("nonlinear", "tab:red")):
        r = res[label]
        axes[2].plot(r["t"], r["axial"] - r["axial"][0], color=color, lw=0.6, label=label)
        numbers[f"32Hz_{label}_root_axial_force_swing_N"] = float(np.ptp(r["axial"]))
    axes[2].set_ylabel("root axial force\nminus static [N]")
    axes[2].grid(alpha=0.3)
    axes[2].legend(fontsize=8, loc="upper left")
    axes[-1].set_xlabel("t [s]")
    axes[0].set_title("32 Hz base excitation, 40 i-beams: out-of-plane modes 3 and 4 (f4 = 1.97 f3), "
                      "and the axial force the nonlinear model couples in", fontsize=10)
    fig.tight_layout()
    fig.savefig(HERE / "pai_internal_resonance.png", dpi=120)
    print(json.dumps(numbers, indent=1))


if __name__ == "__main__":
    main()
