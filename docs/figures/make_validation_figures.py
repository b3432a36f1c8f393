#!/usr/bin/env python
"""Regenerate the validation figures of docs/validation/ and print the numbers quoted there.

Run from anywhere (the package must be installed, e.g. ``pip install -e .``)::

    python docs/figures/make_validation_figures.py

Every case is loaded from the shipped file ``scenarios/validation/<case>.toml``
through :func:`flexflight.model_io.load_model` and
:func:`flexflight.paths.validation_file`; meshes are changed in memory with
:func:`dataclasses.replace`, exactly as the tests do (tests/helpers.py). No model
data is copied here: the only numbers in this file are the *published reference
values* (paper Table 1) and the mesh sizes of the studies.

Writes, next to this script:

* ``bend45_dead.png``        45-degree bend, 300 N dead tip load
* ``bend45_follower.png``    45-degree bend, follower tip load 0-3000 N (cf. paper Fig. 1)
* ``tip_moment_circle.png``  cantilever rolled into arcs by a tip moment; mesh convergence
* ``cantilever_modes.png``   Euler-Bernoulli cantilever frequencies; mesh convergence

and prints the measured numbers quoted in docs/validation/*.md as markdown tables on
stdout. Runtime is about 80 s of CPU (31 follower load levels on two meshes, each solved
from scratch, dominate). Wall times and, occasionally, the last Newton iteration count
vary between runs; everything else is reproducible.
"""

from __future__ import annotations

import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from flexflight.analysis.static import solve_static  # noqa: E402
from flexflight.paths import load_validation as shipped  # noqa: E402
from flexflight.validation import EB_BETA_L, SIMO_VU_QUOC_TIP, bending_frequencies  # noqa: E402

FIG_DIR = Path(__file__).resolve().parent
DPI = 150

# Published tip positions of the 45-degree bend under the 300 N dead load, all with
# 20 two-noded elements: the paper's Table 1 (seed/000_9e5bbeb07e3fe4b0.txt).
TABLE1 = {
    "Simo & Vu-Quoc 1986": SIMO_VU_QUOC_TIP,
    "Géradin & Cardona 2001": (22.14, 58.64, 40.35),
    "paper d-beam": (21.90, 59.10, 40.05),
    "paper i-beam": (22.25, 58.79, 40.17),
}
TABLE1_STYLE = {
    "Simo & Vu-Quoc 1986": dict(marker="*", s=160, color="tab:red"),
    "Géradin & Cardona 2001": dict(marker="P", s=110, color="tab:purple"),
    "paper d-beam": dict(marker="s", s=80, color="tab:orange"),
    "paper i-beam": dict(marker="D", s=70, color="tab:green"),
}


def section_of(model):
    return next(iter(model.sections.values()))


def length_of(model) -> float:
    return float(np.linalg.norm(model.points["tip"] - model.points["root"]))


def order_fit(ns, errs) -> float:
    """Convergence order p in err ~ h^p = N^-p (least squares on log-log)."""
    return float(-np.polyfit(np.log(np.asarray(ns, float)), np.log(np.asarray(errs, float)), 1)[0])


def fmt3(v) -> str:
    return "(" + ", ".join(f"{x:.3f}" for x in v) + ")"


def set_equal_3d(ax, pts):
    pts = np.asarray(pts)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    ax.set_box_aspect(np.maximum(hi - lo, 1e-3 * np.max(hi - lo)))


# ---------------------------------------------------------------------------- 1. dead bend
def bend45_dead():
    print("\n## bend45_dead (scenarios/validation/bend45_dead.toml)\n")
    print("| nodes/element | elements | tip x [m] | tip y [m] | tip z [m] | max dev. from Simo & Vu-Quoc [m] "
          "| Newton iterations | load steps | wall [s] |")
    print("|---|---|---|---|---|---|---|---|---|")
    svq = np.array(SIMO_VU_QUOC_TIP)
    results = {}
    for nn in (2, 3):
        for ne in (8, 20, 80):
            res = solve_static(shipped("bend45_dead", elements=ne, nodes_per_element=nn))
            tip = res.points["tip"]
            results[nn, ne] = res
            print(f"| {nn} | {ne} | {tip[0]:.4f} | {tip[1]:.4f} | {tip[2]:.4f} | {np.abs(tip - svq).max():.3f} "
                  f"| {res.iterations} | {res.load_steps} | {res.wall_s:.3f} |")
    res = results[2, 20]  # the shipped mesh
    print("\nshipped mesh (20 two-noded): residual history (relative) =",
          ", ".join(f"{r:.1e}" for r in res.residual_history[0]))
    for name, ref in TABLE1.items():
        d = res.points["tip"] - np.array(ref)
        print(f"  ours(20x2) - {name}: {fmt3(d)} m, max |.| = {np.abs(d).max():.3f} m")
    conv = results[3, 80].points["tip"]
    print(f"  converged (80x3) tip {fmt3(conv)}; ours(20x2) - converged = {fmt3(res.points['tip'] - conv)}")

    model = shipped("bend45_dead")
    x0 = res.system.x0
    xd = res.system.node_positions(res.state)
    th = np.linspace(0, np.pi / 4, 100)  # exact undeformed arc, for the plot
    arc = np.stack([100 - 100 * np.cos(th), 100 * np.sin(th), 0 * th], axis=1)
    tip0 = model.points["tip"]
    ours = res.points["tip"]

    fig, axes = plt.subplots(2, 2, figsize=(12.5, 10.5))
    for ax, (i, j), title in ((axes[0, 0], (0, 1), "plan view (x–y)"), (axes[0, 1], (1, 2), "side view (y–z)")):
        ax.plot(arc[:, i], arc[:, j], "k--", lw=1, label="undeformed arc (R = 100 m)")
        ax.plot(x0[:, i], x0[:, j], "k.", ms=5, label="undeformed nodes")
        ax.plot(xd[:, i], xd[:, j], "-o", color="tab:blue", ms=4, lw=1.5, label="deformed, 20 two-noded d-beams")
        ax.plot(0, 0, "ks", ms=8, label="clamped root")
        for name, ref in TABLE1.items():
            st = TABLE1_STYLE[name]
            ax.scatter(ref[i], ref[j], marker=st["marker"], s=st["s"] / 2, color=st["color"], zorder=3)
        if j == 2:
            ax.annotate("", xy=(xd[-1, i], xd[-1, j] + 12), xytext=(xd[-1, i], xd[-1, j]),
                        arrowprops=dict(arrowstyle="-|>", color="tab:red", lw=1.5))
            ax.text(xd[-1, i] + 2, xd[-1, j] + 8, "P = 300 N, dead, +z", color="tab:red", fontsize=9)
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
        ax.set_xlabel("xyz"[i] + " [m]")
        ax.set_ylabel("xyz"[j] + " [m]")
        ax.set_title(title)
    axes[0, 1].legend(fontsize=8, loc="upper left")
    axes[0, 1].set_ylim(-8, 58)

    for k, (i, j) in enumerate(((0, 2), (1, 2))):
        a2 = axes[1, k]
        for name, ref in TABLE1.items():
            st = TABLE1_STYLE[name]
            a2.scatter(ref[i], ref[j], marker=st["marker"], s=st["s"], color=st["color"], label=name, zorder=3)
        for ne, mk, sz in ((8, "^", 90), (20, "o", 200), (80, "v", 90)):
            p = results[2, ne].points["tip"]
            a2.scatter(p[i], p[j], marker=mk, s=sz, facecolor="none", edgecolor="tab:blue", lw=1.5,
                       label=f"flexflight, {ne} two-noded", zorder=4)
        a2.scatter(conv[i], conv[j], marker="x", s=50, color="k", label="flexflight, 80 three-noded", zorder=5)
        a2.add_patch(plt.Rectangle((svq[i] - 0.4, svq[j] - 0.4), 0.8, 0.8, fill=False, ls=":", color="tab:red",
                                   label="validate band: Simo & Vu-Quoc ± 0.4 m"))
        a2.set_xlim(ours[i] - 0.7, ours[i] + 0.7)
        a2.set_ylim(ours[j] - 0.7, ours[j] + 0.7)
        a2.set_aspect("equal")
        a2.grid(alpha=0.3)
        a2.set_xlabel("tip " + "xyz"[i] + " [m]")
        a2.set_ylabel("tip " + "xyz"[j] + " [m]")
        a2.set_title(f"deformed tip, zoom ({'xyz'[i]}–{'xyz'[j]})")
    axes[1, 0].legend(fontsize=8, loc="lower left")
    fig.suptitle("45° bend, 300 N dead tip load: undeformed tip " + fmt3(tip0)
                 + " m; flexflight tip (20 two-noded) " + fmt3(ours) + " m", fontsize=11)
    fig.tight_layout()
    fig.savefig(FIG_DIR / "bend45_dead.png", dpi=DPI)
    plt.close(fig)


# ---------------------------------------------------------------------------- 2. follower bend
def bend45_follower():
    print("\n## bend45_follower (scenarios/validation/bend45_follower.toml)\n")
    loads = np.linspace(0.0, 3000.0, 31)
    meshes = {"8 two-noded (shipped)": {}, "40 three-noded (reference)": dict(elements=40, nodes_per_element=3)}
    shape_loads = (500.0, 1000.0, 1500.0, 2000.0, 2500.0, 3000.0)
    sweep = {}
    for label, ch in meshes.items():
        base = shipped("bend45_follower", **ch)
        f0 = float(np.linalg.norm(base.loads[0].value))
        tip0 = base.points["tip"]
        u, its, steps, tries, shapes = [], [], [], [], {}
        t0 = time.perf_counter()
        for f in loads:
            res = solve_static(base.scaled_loads(f / f0))  # each load level solved from scratch
            u.append(res.points["tip"] - tip0)
            its.append(res.iterations)
            steps.append(res.load_steps)
            tries.append(len(res.residual_history))
            if f in shape_loads or f == 0.0:
                shapes[f] = res.system.node_positions(res.state)
        sweep[label] = dict(u=np.array(u), its=its, steps=steps, tries=tries, shapes=shapes,
                            wall=time.perf_counter() - t0)
    print("Tip displacement u = tip - undeformed tip [m], each load level an independent solve "
          "(iterations / accepted load steps / Newton attempts incl. failed ones):\n")
    print("| load [N] | u (8 two-noded) | its/steps/attempts | u (40 three-noded) | its/steps/attempts |")
    print("|---|---|---|---|---|")
    a, b = sweep.values()
    for k, f in enumerate(loads):
        if f % 500 == 0 or f in (100.0, 200.0, 300.0):
            print(f"| {f:.0f} | {fmt3(a['u'][k])} | {a['its'][k]}/{a['steps'][k]}/{a['tries'][k]} "
                  f"| {fmt3(b['u'][k])} | {b['its'][k]}/{b['steps'][k]}/{b['tries'][k]} |")
    for label, s in sweep.items():
        one = sum(1 for st in s["steps"][1:] if st == 1)
        print(f"  {label}: sweep wall {s['wall']:.1f} s; load levels solved in one step: {one} of {len(loads) - 1}; "
              f"max accepted steps {max(s['steps'])}")
    d = np.linalg.norm(a["u"] - b["u"], axis=1)
    print(f"  |u(8x2) - u(40x3)|: max {d.max():.3f} m at {loads[d.argmax()]:.0f} N; "
          f"at 3000 N {d[-1]:.3f} m (|u| = {np.linalg.norm(b['u'][-1]):.2f} m)")

    print("\nFull 3000 N load, one solve per mesh:\n")
    print("| mesh | tip [m] | |tip - ref| [m] | Newton iterations | accepted load steps | attempts | wall [s] |")
    print("|---|---|---|---|---|---|---|")
    ref = shipped("bend45_follower", elements=40, nodes_per_element=3)
    ref_tip = solve_static(ref).points["tip"]
    for nn, ne in ((2, 8), (2, 20), (2, 80), (3, 8), (3, 20), (3, 40)):
        res = solve_static(shipped("bend45_follower", elements=ne, nodes_per_element=nn))
        tip = res.points["tip"]
        print(f"| {ne} x {nn}-noded | {fmt3(tip)} | {np.linalg.norm(tip - ref_tip):.3f} | {res.iterations} "
              f"| {res.load_steps} | {len(res.residual_history)} | {res.wall_s:.2f} |")
    e = {}
    for ne in (10, 20, 40):
        e[ne] = np.linalg.norm(solve_static(shipped("bend45_follower", elements=ne)).points["tip"] - ref_tip)
    print(f"  two-noded tip error vs 40x3: 10 el {e[10]:.4f}, 20 el {e[20]:.4f}, 40 el {e[40]:.4f} m; "
          f"observed orders {np.log2(e[10] / e[20]):.2f}, {np.log2(e[20] / e[40]):.2f}")

    fig, axes = plt.subplots(1, 3, figsize=(17, 5.8), gridspec_kw=dict(width_ratios=(1.25, 1, 1)))
    ax = axes[0]
    colors = ("tab:blue", "tab:orange", "tab:green")
    for i in range(3):
        ax.plot(loads, a["u"][:, i], "o", color=colors[i], ms=4.5, mfc="none")
        ax.plot(loads, b["u"][:, i], "-", color=colors[i], lw=1.5, label=f"u{i + 1} (along {'xyz'[i]})")
    ax.plot([], [], "o", color="gray", mfc="none", label="8 two-noded (shipped file)")
    ax.plot([], [], "-", color="gray", label="40 three-noded (reference)")
    ax.axhline(0, color="k", lw=0.6)
    ax.set_xlabel("follower tip load [N]")
    ax.set_ylabel("tip displacement u = tip − undeformed tip [m]")
    ax.set_xlim(0, 3000)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8.5, loc="upper right")
    ax.set_title("Tip displacement vs follower load\n(each point an independent solve)")

    cmap = plt.get_cmap("viridis")
    for ax, (i, j), title in ((axes[1], (0, 1), "deformed shapes, plan view (x–y)"),
                              (axes[2], (1, 2), "deformed shapes, side view (y–z)")):
        for k, f in enumerate((0.0,) + shape_loads):
            c = "k" if f == 0 else cmap((k - 1) / (len(shape_loads) - 1) * 0.9)
            xs = b["shapes"][f]
            ax.plot(xs[:, i], xs[:, j], "--" if f == 0 else "-", color=c, lw=1.0 if f == 0 else 1.6,
                    label="undeformed" if f == 0 else f"{f:.0f} N")
            ax.plot(a["shapes"][f][:, i], a["shapes"][f][:, j], "o", color=c, ms=3.5, mfc="none")
        ax.plot(0, 0, "ks", ms=7)
        ax.plot([], [], "o", color="gray", mfc="none", ms=3.5, label="nodes, 8 two-noded")
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
        ax.set_xlabel("xyz"[i] + " [m]")
        ax.set_ylabel("xyz"[j] + " [m]")
        ax.set_title(title + "\nlines: 40 three-noded; ■ clamped root")
    axes[1].legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    fig.savefig(FIG_DIR / "bend45_follower.png", dpi=DPI)
    plt.close(fig)


# ---------------------------------------------------------------------------- 3. tip moment
def arc_case(fraction, elements, nodes=2):
    model = shipped("tip_moment_circle", elements=elements, nodes_per_element=nodes)
    ei = section_of(model).stiffness[4, 4]
    length = length_of(model)
    moment = 2 * np.pi * fraction * ei / length
    model = model.scaled_loads(moment / np.linalg.norm(model.loads[0].value))
    res = solve_static(model, raise_on_failure=False)
    radius = ei / moment
    angle = length / radius
    exact = np.array([radius * np.sin(angle), 0.0, radius * (1 - np.cos(angle))])
    return res, exact, radius


def tip_moment_circle():
    print("\n## tip_moment_circle (scenarios/validation/tip_moment_circle.toml)\n")
    fractions = (0.25, 0.5, 0.75)
    ns = (10, 20, 40, 80, 160)
    model = shipped("tip_moment_circle")
    length = length_of(model)
    print("Tip error |tip - exact| / R (two-noded elements); in brackets the chord estimate "
          "|x_tip,exact| theta_e^2 / (24 R), theta_e = L_e / R:\n")
    print("| elements | " + " | ".join(f"{f:g} turn" for f in fractions) + " |")
    print("|---|" + "---|" * len(fractions))
    errs = {f: [] for f in fractions}
    info = {}
    for ne in ns:
        cells = []
        for f in fractions:
            res, exact, radius = arc_case(f, ne)
            err = np.linalg.norm(res.points["tip"] - exact) / radius
            errs[f].append(err)
            est = np.linalg.norm(exact) / radius * (length / ne / radius) ** 2 / 24
            cells.append(f"{err:.3e} [{est:.3e}]")
            info[f, ne] = res
        print(f"| {ne} | " + " | ".join(cells) + " |")
    print("\n| turn | R [m] | Newton its at 10/20/40/80/160 el | load steps | fitted order |")
    print("|---|---|---|---|---|")
    for f in fractions:
        radius = length / (2 * np.pi * f)
        its = "/".join(str(info[f, ne].iterations) for ne in ns)
        st = "/".join(str(info[f, ne].load_steps) for ne in ns)
        print(f"| {f:g} | {radius:.4f} | {its} | {st} | {order_fit(ns, errs[f]):.3f} |")

    # three-noded comparison at 40 elements
    for f in fractions:
        res, exact, radius = arc_case(f, 40, nodes=3)
        print(f"  three-noded, 40 el, {f:g} turn: error/R = {np.linalg.norm(res.points['tip'] - exact) / radius:.2e}"
              f" ({res.iterations} its, {res.load_steps} steps)")
    # the full turn: |psi| = 2 pi at the tip node
    print("\nFull-turn behaviour, 40 two-noded elements (shipped mesh):")
    for f in (0.75, 0.95, 1.0):
        res, exact, radius = arc_case(f, 40)
        sysm = res.system
        _, ki = sysm.internal(res.state)
        _, ke = sysm.external(res.state)
        jac = (ki - ke).toarray()[np.ix_(sysm.free_dofs, sysm.free_dofs)]
        sv = np.linalg.svd(jac, compute_uv=False)
        psi_tip = np.linalg.norm(res.state.reshape(-1, 6)[sysm.mesh.point_nodes["tip"], 3:])
        print(f"  {f:g} turn: converged={res.converged}, its={res.iterations}, load steps={res.load_steps}, "
              f"attempts={len(res.residual_history)}, |psi_tip|/2pi={psi_tip / (2 * np.pi):.6f}, "
              f"tip={fmt3(res.points['tip'])}, exact={fmt3(exact)}, tangent cond={sv[0] / sv[-1]:.2e}, "
              f"two smallest singular values {sv[-2]:.1e}, {sv[-1]:.1e}")

    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(13, 5.6))
    colors = ("tab:blue", "tab:orange", "tab:green")
    phi = np.linspace(0, 2 * np.pi, 300)
    ax.plot([0, length], [0, 0], "k--", lw=1, label="undeformed (L = 10 m)")
    for f, c in zip(fractions, colors):
        res = info[f, 40]
        radius = length / (2 * np.pi * f)
        xs = res.system.node_positions(res.state)
        ax.plot(radius * np.sin(phi), radius * (1 - np.cos(phi)), ":", color=c, lw=1.2)
        ax.plot(xs[:, 0], xs[:, 2], "-o", color=c, ms=2.5, lw=1.2,
                label=f"{f:g} turn: M = {'' if 2 * f == 1 else f'{2 * f:g}'}π EI/L, R = {radius:.3f} m")
    ax.plot([], [], "k:", label="exact circles, radius EI/M")
    ax.plot([0], [0], "ks", ms=7, label="clamped root")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    ax.set_title("Tip-moment cantilever, 40 two-noded d-beams (shipped mesh)")

    for f, c in zip(fractions, colors):
        p = order_fit(ns, errs[f])
        ax2.loglog(ns, errs[f], "o-", color=c, label=f"{f:g} turn, fitted order {p:.2f}")
        radius = length / (2 * np.pi * f)
        est = [np.sqrt(2 - 2 * np.cos(2 * np.pi * f)) * (length / ne / radius) ** 2 / 24 for ne in ns]
        ax2.loglog(ns, est, "x", color="k", ms=6, zorder=4)
    ax2.plot([], [], "kx", label="chord estimate |x_tip| θₑ²/(24R), θₑ = Lₑ/R")
    ax2.axhline(2e-3, color="tab:red", ls="--", lw=1, label="validate tolerance 2e-3 R (applied at 40 el)")
    ax2.set_xticks(ns)
    ax2.set_xticklabels([str(n) for n in ns])
    ax2.minorticks_off()
    ax2.set_xlabel("number of two-noded elements")
    ax2.set_ylabel("|tip − exact tip| / R")
    ax2.grid(alpha=0.3, which="major")
    ax2.legend(fontsize=8, loc="lower left")
    ax2.set_title("Mesh convergence of the tip position")
    fig.tight_layout()
    fig.savefig(FIG_DIR / "tip_moment_circle.png", dpi=DPI)
    plt.close(fig)


# ---------------------------------------------------------------------------- 4. modes
ROUNDOFF = 3e-7  # spread of mode 1 between dense eigensolvers at 32 three-noded elements (printed below)


def cantilever_modes():
    print("\n## cantilever_modes (scenarios/validation/cantilever_modes.toml)\n")
    model = shipped("cantilever_modes")
    sec = section_of(model)
    ei, m, length = sec.stiffness[4, 4], sec.mass_per_length, length_of(model)
    ref = np.array(EB_BETA_L) ** 2 * np.sqrt(ei / (m * length**4)) / (2 * np.pi)
    print("Euler-Bernoulli reference [Hz]:", ", ".join(f"{x:.6f}" for x in ref))
    studies = {2: (8, 16, 32, 64, 128), 3: (4, 6, 8, 12, 16)}
    rel = {}
    for nn, meshes in studies.items():
        rows = []
        for ne in meshes:
            f = bending_frequencies(shipped("cantilever_modes", elements=ne, nodes_per_element=nn), 4, plane_axis=2)
            rows.append(f / ref - 1)
        rel[nn] = np.array(rows)
    f = bending_frequencies(model, 4, plane_axis=2)
    shipped_rel = f / ref - 1

    print("\nSigned relative error f/f_EB - 1:\n")
    print("| nodes/element | elements | mode 1 | mode 2 | mode 3 | mode 4 |")
    print("|---|---|---|---|---|---|")
    for nn, meshes in studies.items():
        for ne, row in zip(meshes, rel[nn]):
            print(f"| {nn} | {ne} | " + " | ".join(f"{x:+.3e}" for x in row) + " |")
    print("| 3 | 32 (shipped) | " + " | ".join(f"{x:+.3e}" for x in shipped_rel) + " |")
    print("shipped-mesh frequencies [Hz]:", ", ".join(f"{x:.6f}" for x in f))

    # First-order effect of shear flexibility and rotary inertia (Timoshenko vs Euler-Bernoulli),
    # from the Rayleigh quotient with the EB mode shapes w (bending about x2: EI2, GA3, J2):
    # d(omega^2)/omega^2 = -EI/(GA L^2) int(w3^2)/int(w2^2) - J/(m L^2) int(w1^2)/int(w0^2),
    # wk the k-th derivative of w with respect to x/L.
    ga, jrot = sec.stiffness[2, 2], sec.inertia[1, 1]
    x = np.linspace(0.0, 1.0, 20001)
    corr = []
    for bl in EB_BETA_L:
        sig = (np.cosh(bl) + np.cos(bl)) / (np.sinh(bl) + np.sin(bl))
        w0 = np.cosh(bl * x) - np.cos(bl * x) - sig * (np.sinh(bl * x) - np.sin(bl * x))
        w1 = bl * (np.sinh(bl * x) + np.sin(bl * x) - sig * (np.cosh(bl * x) - np.cos(bl * x)))
        w2 = bl**2 * (np.cosh(bl * x) + np.cos(bl * x) - sig * (np.sinh(bl * x) + np.sin(bl * x)))
        w3 = bl**3 * (np.sinh(bl * x) - np.sin(bl * x) - sig * (np.cosh(bl * x) + np.cos(bl * x)))

        def integ(f):
            return np.trapezoid(f**2, x)

        d_om2 = -ei / (ga * length**2) * integ(w3) / integ(w2) - jrot / (m * length**2) * integ(w1) / integ(w0)
        corr.append(d_om2 / 2)
    print("first-order shear + rotary-inertia correction of f (Timoshenko/EB - 1), modes 1-4: "
          + ", ".join(f"{c:+.2e}" for c in corr))
    print("shipped mesh minus that correction (discretisation + round-off): "
          + ", ".join(f"{e - c:+.2e}" for e, c in zip(shipped_rel, corr)))

    # Round-off check of the lowest frequency: two different dense eigensolvers on the same
    # undeformed linearisation (mode 1 is the lowest mode of all, so no mode selection is
    # needed): the symmetric-definite pencil (M, K) and the general eigenproblem of K^-1 M.
    import scipy.linalg as sla

    from flexflight.formulations import discretize

    for ne in (16, 32):
        msh = shipped("cantilever_modes", elements=ne, nodes_per_element=3)
        sysm = discretize(msh)
        mm, kk = sysm.linear_matrices()
        fr = sysm.free_dofs
        kk, mm = kk.toarray()[np.ix_(fr, fr)], mm.toarray()[np.ix_(fr, fr)]
        mu_sym = sla.eigh(mm, kk, eigvals_only=True).max()  # mu = 1/omega^2
        mu_gen = np.abs(sla.eigvals(np.linalg.solve(kk, mm))).max()
        f1_pkg = bending_frequencies(msh, 1, plane_axis=2)[0]
        e_sym, e_gen = (1 / np.sqrt(mu) / (2 * np.pi) / ref[0] - 1 for mu in (mu_sym, mu_gen))
        print(f"  mode 1, {ne} three-noded, f/f_EB - 1: flexflight.modes {f1_pkg / ref[0] - 1:+.3e}; "
              f"eigh(M, K) {e_sym:+.3e}; eig(K^-1 M) {e_gen:+.3e}; cond(K_free) = {np.linalg.cond(kk):.1e}")

    def fit_mask(nn, mode):
        e = np.abs(rel[nn][:, mode])
        keep = e > 10 * abs(corr[mode])  # stay clear of the Timoshenko (shear + rotary inertia) floor
        if mode >= 2:
            keep[0] = False  # coarsest mesh not yet asymptotic for modes 3, 4
        return keep

    print("\nFitted orders p (error ~ h^p); points used in brackets:\n")
    print("| nodes/element | mode 1 | mode 2 | mode 3 | mode 4 |")
    print("|---|---|---|---|---|")
    orders = {}
    for nn, meshes in studies.items():
        cells = []
        for mode in range(4):
            keep = fit_mask(nn, mode)
            ms = np.array(meshes)[keep]
            p = order_fit(ms, np.abs(rel[nn][keep, mode]))
            orders[nn, mode] = p
            cells.append(f"{p:.2f} ({ms.min()}–{ms.max()})")
        print(f"| {nn} | " + " | ".join(cells) + " |")

    fig, axes = plt.subplots(1, 2, figsize=(13, 5.4), sharey=True)
    colors = ("tab:blue", "tab:orange", "tab:green", "tab:red")
    for ax, (nn, meshes) in zip(axes, studies.items()):
        for mode in range(4):
            e = np.abs(rel[nn][:, mode])
            keep = fit_mask(nn, mode)
            ax.loglog(meshes, e, "-", color=colors[mode], lw=1.2)
            ax.loglog(np.array(meshes)[keep], e[keep], "o", color=colors[mode],
                      label=f"mode {mode + 1}: fitted order {orders[nn, mode]:.2f}")
            ax.loglog(np.array(meshes)[~keep], e[~keep], "o", mfc="none", color=colors[mode])
        if nn == 3:
            for mode in range(4):
                ax.loglog([32], [abs(shipped_rel[mode])], "*", color=colors[mode], ms=11, mec="k", mew=0.5)
            ax.plot([], [], "*", color="gray", ms=11, mec="k", mew=0.5,
                    label="shipped mesh (32 el), |error| of modes 1–4")
        for mode in range(4):
            ax.axhline(abs(corr[mode]), color=colors[mode], ls="--", lw=0.9)
        ax.plot([], [], "--", color="gray", lw=0.9, label="|shear + rotary-inertia correction| (first order)")
        ax.axhspan(1e-9, ROUNDOFF, color="0.88", zorder=0)
        ax.text(meshes[-1], 1.4e-8, "eigensolver round-off on mode 1 (~3e-7)", fontsize=8, color="0.3",
                ha="right")
        ax.plot([], [], "o", mfc="none", color="gray", label="not used in fit (error < 10x correction, or pre-asymptotic)")
        ticks = list(meshes) + ([32] if nn == 3 else [])
        ax.set_xticks(ticks)
        ax.set_xticklabels([str(t) for t in ticks])
        ax.minorticks_off()
        ax.set_xlabel(f"number of {nn}-noded elements")
        ax.grid(alpha=0.3, which="major")
        ax.legend(fontsize=8, loc="upper right")
        ax.set_title(f"{nn}-noded d-beams ({'linear' if nn == 2 else 'quadratic'}): |f/f_EB − 1|")
        ax.set_ylim(1e-8, 3.0)
        ax.set_yticks([10.0**k for k in range(-8, 1)])
    axes[0].set_ylabel("relative frequency error vs Euler–Bernoulli")
    fig.tight_layout()
    fig.savefig(FIG_DIR / "cantilever_modes.png", dpi=DPI)
    plt.close(fig)


def main():
    t0 = time.perf_counter()
    for case in (bend45_dead, bend45_follower, tip_moment_circle, cantilever_modes):
        t = time.perf_counter()
        case()
        print(f"\n[{case.__name__}: {time.perf_counter() - t:.1f} s]")
    print(f"\nfigures written to {FIG_DIR}; total {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
