#!/usr/bin/env python
"""The statics of the three formulations on the paper's cases and the elastica, and the s-beams' Newton.

Run from anywhere (the package must be installed, with matplotlib)::

    python docs/figures/make_statics_figures.py

Loads the shipped files (``bend45_dead``, ``bend45_follower``, ``elastica``) and changes only their load
(``scaled_loads``) and mesh in memory. Writes, next to this script:

* ``bend45_dead_loads.png``          tip against dead load 0-600 N, d-, i- and s-beams, Simo & Vu-Quoc and
                                     Bathe & Bolourchi marked; Newton iterations per load
* ``bend45_follower_convergence.png`` the follower bend's tip error against elements (8-128), d, i (both
                                     transports) and s, against the formulations' common Richardson limit
* ``elastica.png``                   the elastica at alpha = 1, 5, 10 against Bisshopp & Drucker, and its error
                                     against elements
* ``sbeam_newton_convergence.png``   the s-beams' relative residual per iteration on the whole load, Newton and
                                     fixed point

and prints the tables quoted in docs/sbeams.md, docs/ibeams.md and docs/validation/ (about 1 minute).
"""

from __future__ import annotations

import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy.integrate import quad  # noqa: E402

from flexflight.analysis.static import solve_static  # noqa: E402
from flexflight.beams.ibeam import IBeam  # noqa: E402
from flexflight.beams.sbeam import SBeam  # noqa: E402
from flexflight.formulations import formulation  # noqa: E402
from flexflight.paths import load_validation  # noqa: E402
from flexflight.validation import SIMO_VU_QUOC_TIPS, cantilever_elastica_tip  # noqa: E402

HERE = Path(__file__).resolve().parent
BATHE_BOLOURCHI_600 = (29.289 - 13.4, 70.711 - 23.5, 53.4)  # their displacement (-13.4, 53.4, -23.5), our axes
VARIANTS = {"d": lambda m: formulation("d", m), "i": lambda m: IBeam(), "i exact": lambda m: IBeam(transport="exact"),
            "s": lambda m: SBeam(), "s fixed point": lambda m: SBeam(solver="fixed_point")}


def solve(name, variant, load=1.0, **mesh):
    model = load_validation(name, **mesh).with_formulation(variant[0])
    model = model.scaled_loads(load)
    t0 = time.perf_counter()
    res = solve_static(model, system=VARIANTS[variant](model).discretize(model), raise_on_failure=False)
    return res, time.perf_counter() - t0


def bend_dead():
    loads = np.arange(50.0, 601.0, 50.0)
    fig, ax = plt.subplots(1, 2, figsize=(12, 4.6))
    print("\n45-degree bend, dead tip load, 20 elements (tip [m]; Newton iterations / load steps)\n")
    print("| load [N] | d | i | s (Newton) | s (fixed point) | Simo & Vu-Quoc |\n|---|---|---|---|---|---|")
    its = {v: [] for v in ("d", "i", "s", "s fixed point")}
    for variant, style in (("d", "C0-"), ("i", "C1--"), ("s", "C2:")):
        tips = np.array([solve("bend45_dead", variant, p / 300.0)[0].points["tip"] for p in loads])
        for k, lab in enumerate("xyz"):
            ax[0].plot(loads, tips[:, k], style, label=f"{variant}-beams" if k == 0 else None)
    for p in (300.0, 450.0, 600.0):
        row = []
        for variant in its:
            res, _ = solve("bend45_dead", variant, p / 300.0)
            its[variant].append((res.iterations, res.load_steps, res.converged))
            tip = res.points["tip"]
            row.append(f"({tip[0]:.2f}, {tip[1]:.2f}, {tip[2]:.2f}) {res.iterations}/{res.load_steps}" if res.converged
                       else f"not converged ({res.iterations} iterations)")
        print(f"| {p:g} | " + " | ".join(row) + f" | {SIMO_VU_QUOC_TIPS[p]} |")
    for p, ref in SIMO_VU_QUOC_TIPS.items():
        ax[0].plot([p] * 3, ref, "ko", mfc="none", label="Simo & Vu-Quoc 1986" if p == 300.0 else None)
    ax[0].plot([600.0] * 3, BATHE_BOLOURCHI_600, "k+", ms=10, label="Bathe & Bolourchi 1979")
    for k, lab in enumerate("xyz"):
        ax[0].annotate(f"tip {lab}", (600.0, [15.7, 47.2, 53.4][k]), textcoords="offset points", xytext=(6, -3))
    ax[0].set_xlabel("dead tip load (N)")
    ax[0].set_ylabel("tip position (m)")
    ax[0].set_title("tip against load, 20 elements, each load solved from the undeformed state")
    ax[0].legend(fontsize=8)
    width = 12
    for j, variant in enumerate(its):
        vals = [i if c else 0 for i, _, c in its[variant]]
        ax[1].bar(np.array([300, 450, 600]) + (j - 1.5) * width, vals, width, label=variant)
    ax[1].set_yscale("log")
    ax[1].set_xlabel("dead tip load (N)")
    ax[1].set_ylabel("Newton iterations (all load steps)")
    ax[1].set_title("effort (no bar: the fixed point does not converge)")
    ax[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(HERE / "bend45_dead_loads.png", dpi=110)


def follower_convergence():
    meshes = (8, 16, 32, 64, 128)
    tips, its = {}, {}
    for variant in ("d", "i", "i exact", "s"):
        for ne in meshes:
            res, wall = solve("bend45_follower", variant, elements=ne)
            tips[variant, ne] = res.points["tip"]
            its[variant, ne] = (res.iterations, res.load_steps, wall)
    limits = {v: (4 * tips[v, 128] - tips[v, 64]) / 3 for v in ("d", "i", "i exact", "s")}
    limit = np.mean([limits[v] for v in ("d", "s", "i exact")], axis=0)
    print("\nFollower bend, 3000 N: Richardson limits (64, 128 elements):")
    for v, lim in limits.items():
        print(f"  {v}: ({lim[0]:.4f}, {lim[1]:.4f}, {lim[2]:.4f})  |lim - mean| {np.linalg.norm(lim - limit):.1e} m")
    print("\n| elements | " + " | ".join(f"{v}: error [m], its/steps" for v in ("d", "i", "i exact", "s")) + " |")
    print("|---" * 5 + "|")
    errors = {v: np.array([np.linalg.norm(tips[v, ne] - limit) for ne in meshes]) for v in ("d", "i", "i exact", "s")}
    for k, ne in enumerate(meshes):
        print(f"| {ne} | " + " | ".join(f"{errors[v][k]:.3f}, {its[v, ne][0]}/{its[v, ne][1]}"
                                        for v in ("d", "i", "i exact", "s")) + " |")
    print("\nobserved orders log2(e_n / e_2n):")
    for v in errors:
        print(f"  {v}: " + ", ".join(f"{o:.2f}" for o in np.log2(errors[v][:-1] / errors[v][1:])))
    fig, ax = plt.subplots(figsize=(6.5, 4.6))
    for v, style in (("d", "C0o-"), ("i", "C1s-"), ("i exact", "C1s--"), ("s", "C2^-")):
        ax.loglog(meshes, errors[v], style, label=f"{v}-beams" if v != "i exact" else "i-beams, exact transport")
    ax.loglog(meshes, errors["i"][0] * (np.array(meshes) / 8.0) ** -2, "k:", label="slope -2")
    ax.set_xlabel("elements")
    ax.set_ylabel("|tip - common limit| (m)")
    ax.set_title("45-degree bend, 3000 N follower load")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(HERE / "bend45_follower_convergence.png", dpi=110)


def elastica_shape(alpha, n=200):
    """(x, z) / L along the elastica, by quadrature of its first integral from the root to the tip rotation."""
    _, _, theta_tip = cantilever_elastica_tip(alpha)
    scale = 1 / np.sqrt(2 * alpha)
    thetas = np.linspace(0.0, theta_tip, n)
    x = [scale * 2 * (np.sqrt(np.sin(theta_tip)) - np.sqrt(np.sin(theta_tip) - np.sin(t))) for t in thetas]
    z = [scale * quad(lambda u: np.sin(u) / np.sqrt(np.sin(theta_tip) - np.sin(u)), 0, t, limit=200)[0]
         for t in thetas]
    return np.array(x), np.array(z)


def elastica():
    length = 10.0
    fig, ax = plt.subplots(1, 2, figsize=(12, 4.6))
    print("\nElastica (20 elements): tip error [m] and Newton iterations/load steps\n")
    print("| alpha | exact tip (x, z) [m] | d | i | s (Newton) | s (fixed point) |\n|---|---|---|---|---|---|")
    for alpha, color in ((1.0, "C0"), (5.0, "C1"), (10.0, "C2")):
        x, z, _ = cantilever_elastica_tip(alpha)
        exact = length * np.array([x, 0.0, z])
        sx, sz = elastica_shape(alpha)
        ax[0].plot(length * sx, length * sz, color, label=f"alpha = {alpha:g}, Bisshopp & Drucker")
        row = []
        for variant in ("d", "i", "s", "s fixed point"):
            res, _ = solve("elastica", variant, alpha)
            err = np.abs(res.points["tip"] - exact).max()
            row.append(f"{err:.1e}, {res.iterations}/{res.load_steps}" if res.converged else
                       f"not converged ({res.iterations} iterations)")
            if variant == "s":
                pos = res.system.node_positions(res.state)
                ax[0].plot(pos[:, 0], pos[:, 2], color + "o", mfc="none", ms=4)
        print(f"| {alpha:g} | ({exact[0]:.4f}, {exact[2]:.4f}) | " + " | ".join(row) + " |")
    ax[0].set_aspect("equal")
    ax[0].set_xlabel("x (m)")
    ax[0].set_ylabel("z (m)")
    ax[0].set_title("shapes: analytic (lines), s-beam nodes (circles), 20 elements")
    ax[0].legend(fontsize=8)
    meshes = np.array([10, 20, 40, 80])
    x, z, _ = cantilever_elastica_tip(10.0)
    exact = length * np.array([x, 0.0, z])
    for variant, style in (("d", "C0o-"), ("i", "C1s-"), ("s", "C2^-")):
        err = [np.abs(solve("elastica", variant, 10.0, elements=int(ne))[0].points["tip"] - exact).max()
               for ne in meshes]
        ax[1].loglog(meshes, err, style, label=f"{variant}-beams")
        print(f"alpha = 10, {variant}: errors {', '.join(f'{e:.2e}' for e in err)}; orders "
              + ", ".join(f"{o:.2f}" for o in np.log2(np.array(err[:-1]) / np.array(err[1:]))))
    ax[1].loglog(meshes, 2e-2 * (meshes / 10.0) ** -2, "k:", label="slope -2")
    ax[1].set_xlabel("elements")
    ax[1].set_ylabel("max |tip - exact| (m)")
    ax[1].set_title("alpha = P L^2 / EI = 10")
    ax[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(HERE / "elastica.png", dpi=110)


def newton_convergence():
    cases = (("bend45_dead", 1.0, "bend, 300 N dead"), ("bend45_dead", 2.0, "bend, 600 N dead"),
             ("bend45_follower", 1.0, "bend, 3000 N follower"), ("elastica", 10.0, "elastica, alpha = 10"))
    fig, ax = plt.subplots(figsize=(7, 4.6))
    print("\ns-beam residual histories (20 elements; follower 8):")
    for k, (name, load, label) in enumerate(cases):
        for variant, style in (("s", "-o"), ("s fixed point", ":")):
            res, wall = solve(name, variant, load)
            hist = np.asarray(res.residual_history[0])  # the attempt on the whole load
            ax.semilogy(np.arange(len(hist)), np.maximum(hist, 1e-17), f"C{k}{style}", ms=3,
                        label=f"{label}, {'Newton' if variant == 's' else 'fixed point'}")
            print(f"  {label}, {variant}: converged {res.converged}, {res.iterations} iterations, "
                  f"{res.load_steps} steps, {wall * 1e3:.1f} ms; " + " ".join(f"{h:.1e}" for h in hist[:12]))
    ax.set_xlim(0, 80)
    ax.set_ylim(1e-17, 1e3)
    ax.set_xlabel("iteration, on the whole load at once")
    ax.set_ylabel("relative residual")
    ax.set_title("s-beams: Newton (consistent tangent) against the fixed point")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(HERE / "sbeam_newton_convergence.png", dpi=110)


if __name__ == "__main__":
    bend_dead()
    follower_convergence()
    elastica()
    newton_convergence()
