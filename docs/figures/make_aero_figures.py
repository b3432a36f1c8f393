"""Figures of the aerodynamics and aeroelasticity pages (docs/aeroelasticity.md, docs/validation/).

Run from the project root: ``python docs/figures/make_aero_figures.py``. Writes
aerofoil_unsteady.png, patil_hale_flutter.png, patil_hale_nonlinear.png and
patil_hale_gust.png next to this script, from the shipped files only.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from flexflight.aero.section import RigidSection  # noqa: E402
from flexflight.aero.system import AeroelasticSystem  # noqa: E402
from flexflight.aero.unsteady import KUSSNER, WAGNER, peters_transfer, theodorsen, wagner_exact  # noqa: E402
from flexflight.analysis.aeroelastic import flutter_sweep, gust_response  # noqa: E402
from flexflight.model import Load  # noqa: E402
from flexflight.model_io import load_model  # noqa: E402
from flexflight.paths import aircraft_file  # noqa: E402

HERE = Path(__file__).resolve().parent


def aerofoil():
    fig, ax = plt.subplots(1, 3, figsize=(14, 4))
    sec = RigidSection(speed=10.0, density=1.2)
    s = np.arange(0, 40.0001, 0.05)
    t = s * sec.b / sec.speed
    lw = sec.step_response(t, alpha=1e-4) / (0.5 * 1.2 * 100 * 2 * np.pi * 1e-4)
    lg = sec.step_response(t, gust=1e-3) / (0.5 * 1.2 * 10 * 2 * np.pi * 1e-3)
    se = np.array([0.25, 0.5, 1, 2, 3, 5, 7, 10, 15, 20, 30, 40])
    ax[0].plot(s, lw, label="strip model (Jones states, mid-point)")
    ax[0].plot(se, wagner_exact(se), "ko", mfc="none", label="exact Wagner (from C(k))")
    ax[0].plot(s, lg, label="strip model, sharp-edged gust")
    ax[0].plot(s[::40], KUSSNER(s[::40]), "s", mfc="none", label="Küssner two-term ψ(s)")
    ax[0].set_xlabel("s = U t / b")
    ax[0].set_ylabel("lift / steady lift")
    ax[0].set_title("indicial responses")
    ax[0].legend(fontsize=8)
    k = np.logspace(-2, np.log10(2), 200)
    c = theodorsen(k)
    for lab, cc, st in (("exact (Hankel)", c, "k-"), ("Jones (Wagner states)", WAGNER.transfer(k), "C0--"),
                        ("Peters, 6 states", peters_transfer(k, 6), "C1:")):
        ax[1].plot(k, cc.real, st, label=f"F, {lab}")
        ax[1].plot(k, -cc.imag, st, alpha=0.6)
    ax[1].set_xscale("log")
    ax[1].set_xlabel("reduced frequency k = ω b / U")
    ax[1].set_title("Theodorsen C(k) = F + iG (upper F, lower −G)")
    ax[1].legend(fontsize=8)
    for lab, cc in (("Jones", WAGNER.transfer(k)), ("Peters 6", peters_transfer(k, 6)),
                    ("Peters 8", peters_transfer(k, 8))):
        ax[2].plot(k, np.abs(cc - c), label=lab)
    ax[2].set_xscale("log")
    ax[2].set_xlabel("k")
    ax[2].set_ylabel("|C_model − C|")
    ax[2].set_title("state-space approximations of C(k)")
    ax[2].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(HERE / "aerofoil_unsteady.png", dpi=110)


def flutter():
    model = load_model(aircraft_file("patil_hale", "wing.toml"))
    fig, ax = plt.subplots(1, 2, figsize=(12, 4.5))
    for uns, style in (("peters", "-"), ("wagner", "--")):
        res = flutter_sweep(model, np.linspace(1.0, 40.0, 79), unsteady=uns)
        for j in range(res.frequencies.shape[1]):
            ax[0].plot(res.speeds, res.frequencies[:, j], style, color=f"C{j}", lw=1.2)
            ax[1].plot(res.speeds, res.dampings[:, j], style, color=f"C{j}", lw=1.2,
                       label=f"mode {j + 1}" if uns == "peters" else None)
        print(f"{uns}: flutter {res.flutter_speed:.3f} m/s at {res.flutter_frequency:.3f} rad/s, "
              f"divergence {res.divergence_speed:.3f} m/s")
        ax[1].axvline(res.flutter_speed, color="k", ls=style, lw=0.8)
    ax[1].axhline(0, color="k", lw=0.5)
    ax[1].plot([32.21], [0], "r*", ms=12, label="Patil et al. 2001 flutter")
    ax[1].plot([37.29], [0], "rv", ms=9, label="Patil et al. 2001 divergence")
    ax[0].plot([32.21], [22.61], "r*", ms=12)
    ax[0].set_xlabel("speed (m/s)")
    ax[0].set_ylabel("frequency Im λ (rad/s)")
    ax[1].set_xlabel("speed (m/s)")
    ax[1].set_ylabel("Re λ (1/s)")
    ax[1].set_ylim(-15, 5)
    ax[0].set_title("V-f (solid: Peters 6 states, dashed: Jones)")
    ax[1].set_title("V-g: real parts of the tracked modes")
    ax[1].legend(fontsize=8, loc="lower left")
    fig.tight_layout()
    fig.savefig(HERE / "patil_hale_flutter.png", dpi=110)


def nonlinear():
    """Flutter about the deformed wing, bent by a dead tip force (no gravity): over the force, against the
    published curves over tip displacement and over tip force; also with a follower force. Prints the table of
    docs/validation/patil_hale.md."""
    model = load_model(aircraft_file("patil_hale", "wing.toml"))
    from flexflight.analysis.static import solve_static

    def read(name):
        rows = [line.split(",") for line in (HERE / "data" / name).read_text().splitlines() if not line.startswith("#")]
        return rows

    ref_disp = [(float(r[1]), float(r[2])) for r in read("patil2001_flutter_vs_tip.csv") if r[0] == "speed_m_s"]
    ref_freq = [(float(r[1]), float(r[2])) for r in read("patil2001_flutter_vs_tip.csv") if r[0] == "frequency_rad_s"]
    ref_load = [(float(r[0]), float(r[1])) for r in read("patil2001_flutter_vs_tip_load.csv")]
    forces = np.array([0.22, 4.0, 7.95, 12.0, 16.38, 20.0, 23.87, 26.0, 28.37, 30.0, 31.21, 33.0, 34.32, 36.0, 37.32,
                       39.8, 42.0, 44.0, 48.0, 52.0])
    out = {}
    for follower in (False, True):
        tip_model = dataclasses.replace(model, loads=(Load(name="tip", kind="point_force", target="tip",
                                                           value=np.array([0.0, 0.0, 1.0]), follower=follower),))
        rows = []
        for f in forces:
            d = float(solve_static(tip_model.scaled_loads(f)).points["tip"][2])
            r = flutter_sweep(tip_model, np.linspace(12.0, 36.0, 25), load_scale=f, unsteady="peters", n_modes=6)
            rows.append((f, d, r.flutter_speed, r.flutter_frequency))
        out[follower] = np.array(rows, float)
    print("\n| tip force [N] | tip displacement [m] | flutter speed [m/s] | frequency [rad/s] | Patil (force curve) "
          "| difference | follower force: speed |\n|---|---|---|---|---|---|---|")
    fl, fs = np.array(ref_load).T
    for (f, d, u, w), (_, _, uf, _) in zip(out[False], out[True]):
        ref = f"{np.interp(f, fl, fs):.2f}" if f <= fl[-1] else "-"
        diff = f"{u - np.interp(f, fl, fs):+.2f}" if f <= fl[-1] else "-"
        print(f"| {f:.2f} | {d:.3f} | {u:.2f} | {w:.2f} | {ref} | {diff} | {uf:.2f} |")
    fig, ax = plt.subplots(1, 3, figsize=(16, 4.6))
    dead, fol = out[False], out[True]
    ax[0].plot(fl, fs, "ko", mfc="none", label="Patil et al. 2001 (digitised)")
    ax[0].plot(dead[:, 0], dead[:, 2], "C0.-", label="flexflight, dead tip force")
    ax[0].plot(fol[:, 0], fol[:, 2], "C3.--", label="flexflight, follower tip force")
    ax[0].set_xlabel("tip force (N)")
    ax[0].set_ylabel("flutter speed (m/s)")
    ax[0].set_title("against the tip force")
    ax[1].plot(*np.array(ref_disp).T, "ko", mfc="none", label="Patil et al. 2001 (digitised)")
    ax[1].plot(dead[:, 1], dead[:, 2], "C0.-", label="flexflight, dead tip force")
    ax[1].plot(fol[:, 1], fol[:, 2], "C3.--", label="flexflight, follower tip force")
    ax[1].set_xlabel("tip displacement (m)")
    ax[1].set_ylabel("flutter speed (m/s)")
    ax[1].set_title("against the tip displacement")
    ax[1].set_xlim(0, 3.5)
    ax[2].plot(*np.array(ref_freq).T, "ko", mfc="none", label="Patil et al. 2001 (digitised)")
    ax[2].plot(dead[:, 1], dead[:, 3], "C0.-", label="flexflight, dead tip force")
    ax[2].set_xlabel("tip displacement (m)")
    ax[2].set_ylabel("flutter frequency (rad/s)")
    ax[2].set_xlim(0, 3.5)
    for a in ax:
        a.legend(fontsize=8)
    fig.suptitle("HALE wing bent by a tip force: flutter about deformed equilibria (i-beams, Peters 6 states, "
                 "16 elements)")
    fig.tight_layout()
    fig.savefig(HERE / "patil_hale_nonlinear.png", dpi=110)


def gust():
    model = load_model(aircraft_file("patil_hale", "wing.toml"))
    fig, ax = plt.subplots(1, 2, figsize=(12, 4.2))
    for uns in ("quasi_steady", "wagner", "peters"):
        s = AeroelasticSystem(model, speed=25.0, unsteady=uns)
        r = gust_response(s, t_end=3.0, dt=0.005)
        ax[0].plot(r.t, r.tip_displacement[:, 2], label=uns)
        ax[1].plot(r.t, r.root_load[:, 3], label=uns)
        print(f"{uns}: max tip {r.tip_displacement[:, 2].max():.4f} m, {r.wall_s / (len(r.t) - 1) * 1e3:.2f} ms/step")
    ax[0].set_xlabel("t (s)")
    ax[0].set_ylabel("tip vertical displacement (m)")
    ax[1].set_xlabel("t (s)")
    ax[1].set_ylabel("root moment about x (N m)")
    ax[0].set_title("1-cos gust, U_ds = 2 m/s, H = 10 m, 25 m/s, 20 km")
    ax[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(HERE / "patil_hale_gust.png", dpi=110)


if __name__ == "__main__":
    aerofoil()
    flutter()
    gust()
    nonlinear()
