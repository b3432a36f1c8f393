"""The validation suite behind ``flexflight validate``.

Each case loads a shipped file from ``scenarios/validation/``, runs an analysis
and compares with a reference value whose source and tolerance are stated beside
it. Tolerances are absolute, in the unit of the quantity.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from flexflight.analysis.modes import modes
from flexflight.analysis.static import solve_static
from flexflight.model_io import load_model
from flexflight.paths import validation_file


@dataclass(frozen=True)
class Check:
    case: str
    quantity: str
    value: float
    reference: float
    tolerance: float
    source: str
    unit: str = ""
    #: "within": |value - reference| <= tolerance; "at_most": value <= reference + tolerance; "at_least":
    #: value >= reference - tolerance
    comparison: str = "within"

    @property
    def passed(self) -> bool:
        if not np.isfinite(self.value):
            return False
        if self.comparison == "at_most":
            return bool(self.value <= self.reference + self.tolerance)
        if self.comparison == "at_least":
            return bool(self.value >= self.reference - self.tolerance)
        return bool(abs(self.value - self.reference) <= self.tolerance)

    def as_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["passed"] = self.passed
        return d


#: m, tip positions of the 45-degree bend under a dead tip load [N]: Simo & Vu-Quoc (1986) (300 N via the
#: paper's Table 1, REFERENCES.md; 450 and 600 N their table, as the literature quotes it)
SIMO_VU_QUOC_TIPS = {300.0: (22.33, 58.84, 40.08), 450.0: (18.62, 52.32, 48.39), 600.0: (15.79, 47.23, 53.37)}
SIMO_VU_QUOC_TIP = SIMO_VU_QUOC_TIPS[300.0]
EB_BETA_L = (1.8751040687, 4.6940911330, 7.8547574382, 10.9955407349)  # cantilever roots of cos cosh = -1


def bend45_dead(formulation: str = "d") -> list[Check]:
    """45-degree bend, dead tip load of 300, 450 and 600 N (the shipped file's 300 N scaled), 20 elements: tip
    within 0.4 m per component of Simo & Vu-Quoc.

    0.4 m is about 1 % of the tip displacement and above the spread among the published solutions (the
    paper's Table 1 at 300 N, Simo & Vu-Quoc vs Géradin & Cardona: up to 0.27 m; at 600 N Bathe & Bolourchi
    vs Simo & Vu-Quoc: 0.11 m).
    """
    model = load_model(validation_file("bend45_dead.toml")).with_formulation(formulation)
    unit = float(np.linalg.norm(model.loads[0].value))
    checks = []
    for load, ref_tip in SIMO_VU_QUOC_TIPS.items():
        tip = solve_static(model.scaled_loads(load / unit)).points["tip"]
        src = "Simo & Vu-Quoc 1986" + (" (paper Table 1)" if load == 300.0 else "")
        suffix = "" if load == 300.0 else f" at {load:g} N"
        checks += [Check(f"bend45_dead/{formulation}", f"tip {ax}{suffix}", float(tip[i]), ref, 0.4, src, "m")
                   for i, (ax, ref) in enumerate(zip("xyz", ref_tip))]
    return checks


def cantilever_elastica_tip(alpha: float) -> tuple[float, float, float]:
    """(x_tip / L, z_tip / L, tip rotation [rad]) of the inextensible, unshearable cantilever elastica under a
    dead tip force P normal to it, alpha = P L^2 / EI (Bisshopp & Drucker, Q. Appl. Math. 3, 1945).

    With theta the tip rotation, k^2 = (1 + sin theta) / 2 and sin phi_1 = 1 / (k sqrt 2):
    sqrt(alpha) = K(k) - F(phi_1, k), x_tip / L = sqrt(2 sin theta / alpha) and
    z_tip / L = 1 - 2 (E(k) - E(phi_1, k)) / sqrt(alpha) (complete and incomplete elliptic integrals).
    """
    from scipy.optimize import brentq
    from scipy.special import ellipe, ellipeinc, ellipk, ellipkinc

    def residual(theta):
        m = (1 + np.sin(theta)) / 2
        return ellipk(m) - ellipkinc(np.arcsin(1 / np.sqrt(2 * m)), m) - np.sqrt(alpha)

    theta = brentq(residual, 1e-12, np.pi / 2 - 1e-12, xtol=1e-15)
    m = (1 + np.sin(theta)) / 2
    phi1 = np.arcsin(1 / np.sqrt(2 * m))
    return (float(np.sqrt(2 * np.sin(theta) / alpha)), float(1 - 2 * (ellipe(m) - ellipeinc(phi1, m)) / np.sqrt(alpha)),
            float(theta))


def elastica(formulation: str = "s") -> list[Check]:
    """Cantilever elastica (``elastica.toml``, 20 elements) under a dead tip force normal to the beam,
    alpha = P L^2 / EI = 1, 5, 10: tip x and z within 1e-3 L of :func:`cantilever_elastica_tip`.

    The 20-element error is the elements' O(h^2) discretisation error, measured at most 4.8e-4 L (i-beams at
    alpha = 10); the axial and shear strains the elastica leaves out move the tip by < 1e-5 m."""
    model = load_model(validation_file("elastica.toml")).with_formulation(formulation)
    length = float(np.linalg.norm(model.points["tip"] - model.points["root"]))
    unit = model.sections["strip"].stiffness[4, 4] / length ** 2 / float(np.linalg.norm(model.loads[0].value))
    checks = []
    for alpha in (1.0, 5.0, 10.0):
        tip = solve_static(model.scaled_loads(alpha * unit)).points["tip"]
        x, z, _ = cantilever_elastica_tip(alpha)
        src = "Bisshopp & Drucker 1945 elastica (analytic)"
        checks += [Check(f"elastica/{formulation}", f"tip {ax} at alpha {alpha:g}", float(tip[i]), float(length * ref),
                         1e-3 * length, src, "m") for i, ax, ref in ((0, "x", x), (2, "z", z))]
    return checks


def tip_moment_circle(formulation: str = "d") -> list[Check]:
    """Cantilever under a tip moment M bends into an arc of radius EI/M (exact).

    With 2-noded d-beam elements every element's chord is its reference length while
    the exact arc's chord is shorter by the factor sinc(theta_e/2), theta_e = L_e/R: the
    discretisation error of the tip position is ~ |x_tip| theta_e^2 / 24 (8.2e-4 R for 40
    elements over 270 degrees, measured). Tolerance: 2e-3 R. (i-beams integrate constant
    curvature exactly: error at round-off.)
    """
    model = load_model(validation_file("tip_moment_circle.toml")).with_formulation(formulation)
    res = solve_static(model)
    sec = next(iter(model.sections.values()))
    ei = sec.stiffness[4, 4]
    moment = float(np.linalg.norm(model.loads[0].value))
    radius = ei / moment
    length = float(np.linalg.norm(model.points["tip"] - model.points["root"]))
    angle = length / radius
    ref_x, ref_z = radius * np.sin(angle), radius * (1 - np.cos(angle))
    tip = res.points["tip"]
    src = "analytic: circular arc of radius EI/M"
    tol = 2e-3 * radius
    return [Check(f"tip_moment_circle/{formulation}", "tip x", float(tip[0]), float(ref_x), tol, src, "m"),
            Check(f"tip_moment_circle/{formulation}", "tip z", float(tip[2]), float(ref_z), tol, src, "m")]


def bending_frequencies(model, count: int = 4, plane_axis: int = 2) -> np.ndarray:
    """Lowest ``count`` frequencies of modes whose translations are mainly along global axis ``plane_axis``."""
    res = modes(model, count=4 * count + 4)
    trans = np.abs(res.system.modal_translations(res.equilibrium, res.shapes)) ** 2  # (nodes, 3, modes)
    along = trans[:, plane_axis].sum(axis=0)
    total = trans.sum(axis=(0, 1))
    # bending modes translate; torsional ones (translation ~ round-off) are left out
    sel = (along > 0.99 * total) & (total > 1e-8 * total.max())
    return res.frequencies_hz[sel][:count]


def cantilever_modes(formulation: str = "d") -> list[Check]:
    """First four Euler-Bernoulli cantilever frequencies (bending in x-z).

    32 three-noded elements: the mesh-convergence study (tests/test_analytic.py)
    measures an O(h^4) error of 2.1e-5 relative at this mesh for the fourth mode;
    shear/rotary-inertia corrections are -2.6e-7 ... -7.9e-6 (modes 1-4).
    Tolerance: 1e-4 relative.
    """
    model = load_model(validation_file("cantilever_modes.toml")).with_formulation(formulation)
    sec = next(iter(model.sections.values()))
    ei, m = sec.stiffness[4, 4], sec.mass_per_length
    length = float(np.linalg.norm(model.points["tip"] - model.points["root"]))
    ref = np.array(EB_BETA_L) ** 2 * np.sqrt(ei / (m * length**4)) / (2 * np.pi)
    f = bending_frequencies(model, 4, plane_axis=2)
    src = "analytic Euler-Bernoulli, beta_n L = 1.8751, 4.6941, 7.8548, 10.9955"
    return [Check(f"cantilever_modes/{formulation}", f"f{i + 1}", float(f[i]), float(ref[i]), 1e-4 * float(ref[i]),
                  src, "Hz") for i in range(4)]


def tip_mass_frequencies(ei: float, m: float, length: float, tip_mass: float, tip_inertia: float,
                         count: int = 2) -> np.ndarray:
    """The lowest ``count`` bending frequencies [Hz] of an Euler-Bernoulli cantilever (EI, m per length, L) with a
    point mass M and rotary inertia J at its free end.

    The classical boundary-value problem (Blevins, *Formulas for Natural Frequency and Mode Shape*, 1979, table
    8-8; Laura, Pombo & Susemihl, J. Sound Vib. 37, 1974): w = a (cos bx - cosh bx) + c (sin bx - sinh bx),
    clamped at x = 0; at x = L the tip's rotary inertia and mass give EI w'' = J om^2 w' and EI w''' = -M om^2 w,
    om^2 = b^4 EI / m; the frequencies are the roots in bL of the 2x2 determinant. With J = 0 and M / m L = 1 the
    first root is bL = 1.24792 (Blevins' table; tested)."""
    def det(lam):
        b = lam / length
        kr, kt = tip_inertia * b**4 / m, tip_mass * b**4 / m
        c, s, ch, sh = np.cos(lam), np.sin(lam), np.cosh(lam), np.sinh(lam)
        w0 = np.array([c - ch, s - sh])
        w1 = b * np.array([-s - sh, c - ch])
        w2 = b**2 * np.array([-c - ch, -s - sh])
        w3 = b**3 * np.array([s - sh, -c - ch])
        a = np.array([w2 - kr * w1, w3 + kt * w0])
        return float(np.linalg.det(a / np.abs(a).max()))

    grid = np.linspace(1e-3, 4.0 * (count + 1), 400 * (count + 1))
    vals = np.array([det(x) for x in grid])
    roots = [brentq(det, grid[i], grid[i + 1]) for i in range(len(grid) - 1) if vals[i] * vals[i + 1] < 0.0]
    return np.array([(r / length) ** 2 * np.sqrt(ei / m) / (2 * np.pi) for r in roots[:count]])


def cantilever_tip_mass(formulation: str = "i") -> list[Check]:
    """A cantilever carrying a point mass with rotary inertia at its tip (``cantilever_tip_mass.toml``): the tip's
    static deflection under gravity, q L^4 / 8 EI + M g L^3 / 3 EI, and the first two bending frequencies against
    :func:`tip_mass_frequencies`. Tolerance 0.5 % (the issue's figure: a point mass lumped at a node is exact in
    the limit of the mesh; on the shipped 40 two-noded elements the discretisation error on the second frequency is
    3e-4 for i- and s-beams and 8e-4 for d-beams, 1e-4 on the deflection)."""
    model = load_model(validation_file("cantilever_tip_mass.toml")).with_formulation(formulation)
    sec = next(iter(model.sections.values()))
    ei, m = sec.stiffness[4, 4], sec.mass_per_length
    length = float(np.linalg.norm(model.points["tip"] - model.points["root"]))
    tip = model.masses[0]
    g = -float(model.gravity[2])
    ref_w = m * g * length**4 / (8 * ei) + tip.mass * g * length**3 / (3 * ei)
    w = -float(solve_static(model).points["tip"][2] - model.points["tip"][2])
    ref_f = tip_mass_frequencies(ei, m, length, tip.mass, float(tip.inertia[0, 0]), 2)
    f = bending_frequencies(dataclasses.replace(model, gravity=np.zeros(3)), 2, plane_axis=2)
    case = f"cantilever_tip_mass/{formulation}"
    src = "analytic: Euler-Bernoulli cantilever with tip mass and rotary inertia (Blevins 1979, table 8-8)"
    return [Check(case, "static tip deflection", w, ref_w, 5e-3 * ref_w, src, "m")] + [
        Check(case, f"f{i + 1}", float(f[i]), float(ref_f[i]), 5e-3 * float(ref_f[i]), src, "Hz") for i in range(2)]


def bend45_follower(formulation: str = "i") -> list[Check]:
    """45-degree bend, 3000 N follower tip load, 8 elements: the paper's convergence claim.

    Paper (Sec. IV.A): the intrinsic model "obtains a solution without the need of
    applying the force in steps and with no more than 8 iterations for a result with a
    relative error smaller than 1e-8".
    """
    model = load_model(validation_file("bend45_follower.toml")).with_formulation(formulation)
    res = solve_static(model, tol=1e-8)
    src = "paper Sec. IV.A (8 elements)"
    name = f"bend45_follower/{formulation}"
    return [Check(name, "load steps", float(res.load_steps), 1.0, 0.0, src, "", "at_most"),
            Check(name, "Newton iterations", float(res.iterations), 8.0, 0.0, src, "", "at_most"),
            Check(name, "final residual", float(res.residual_history[-1][-1]), 1e-8, 0.0, src, "", "at_most")]


def heavy_elastica_deflection(load_parameter: float) -> float:
    """Tip deflection / length of an inextensible cantilever sagging under its own weight.

    Solves EI theta'' = -q (L - s) cos(theta), theta(0) = 0, theta'(L) = 0 for
    alpha = q L^3 / EI (scipy's collocation BVP solver, tolerance 1e-10) and integrates
    sin(theta): the classical heavy elastica (e.g. Frisch-Fay, *Flexible Bars*, 1962).
    """
    from scipy.integrate import solve_bvp

    def rhs(s, y):
        return np.vstack([y[1], -load_parameter * (1 - s) * np.cos(y[0])])

    s = np.linspace(0, 1, 401)
    sol = solve_bvp(rhs, lambda ya, yb: np.array([ya[0], yb[1]]), s, np.zeros((2, s.size)), tol=1e-10)
    ss = np.linspace(0, 1, 20001)
    return float(np.trapezoid(np.sin(sol.sol(ss)[0]), ss))


def pai_horizontal(formulation: str = "i") -> list[Check]:
    """Pai's titanium strip sagging under its own weight: tip deflection / length.

    Reference: the exact heavy elastica of the stated beam (alpha = m g L^3 / EI = 2.228),
    26.289 %. Discretisation error of 40 elements is O(h^2), measured 1e-5 relative;
    shear and extension add < 1e-5. Tolerance 1e-3 relative. The paper quotes 27.06 % for
    its 40-element i-beam: that is the elastica at a 3.3 % larger alpha (e.g. E = 123 GPa),
    not reproducible from the stated data; see docs/validation/pai.md.
    """
    model = load_model(validation_file("pai_horizontal.toml")).with_formulation(formulation)
    res = solve_static(model)
    length = float(np.linalg.norm(model.points["tip"] - model.points["root"]))
    sec = next(iter(model.sections.values()))
    alpha = sec.mass_per_length * float(np.linalg.norm(model.gravity)) * length**3 / sec.stiffness[4, 4]
    ref = 100 * heavy_elastica_deflection(alpha)
    value = -100 * float(res.points["tip"][2] - model.points["tip"][2]) / length
    return [Check(f"pai_horizontal/{formulation}", "tip deflection", value, ref, 1e-3 * ref,
                  "exact heavy elastica (paper: 27.06 %)", "% of L")]


PAI_FREQUENCIES_HZ = (1.41, 10.44, 29.72, 58.28)  # Pai et al. 2000, measured, with gravity (via the paper)


def pai_upright(formulation: str = "i") -> list[Check]:
    """Pai's strip standing on its base under gravity: first four out-of-plane frequencies.

    Reference: the measured resonant frequencies 1.41, 10.44, 29.72, 58.28 Hz. Tolerance
    3 %: the beam model uses nominal properties; f scales as t sqrt(E / rho), so a 1 %
    thickness and 3 % modulus uncertainty alone give about +-2 % (mode 1, the most
    gravity-sensitive, also depends on the clamp).
    """
    model = load_model(validation_file("pai_upright.toml")).with_formulation(formulation)
    f = bending_frequencies(model, 4, plane_axis=1)  # out of plane: the thickness direction, y
    src = "Pai et al. 2000 experiment (paper Sec. IV.B)"
    return [Check(f"pai_upright/{formulation}", f"f{i + 1}", float(f[i]), ref, 0.03 * ref, src, "Hz")
            for i, ref in enumerate(PAI_FREQUENCIES_HZ)]


WING_BODY_TAIL_TIPS = ("wing_right", "htail_right")


def wing_body_tail_variant(host: str, wings: str, *, refine: int = 1, modes: int | None = None,
                           host_refine: int = 1):
    """The shipped wing-body-tail model with the fuselage/tail members on ``host`` ('d' or
    'modal') and the wings on ``wings`` ('d', 'i' or 's'); elements x ``refine`` (the fuselage and
    tail's x ``refine * host_refine``)."""
    base = load_model(validation_file("wing_body_tail.toml"))
    members = tuple(dataclasses.replace(m, elements=m.elements * refine * (1 if m.name.startswith("wing")
                                                                           else host_refine),
                                        formulation=wings if m.name.startswith("wing") else host)
                    for m in base.members)
    sub = base.substructure if modes is None else dataclasses.replace(base.substructure, modes=modes)
    return dataclasses.replace(base, members=members, substructure=sub)


def wing_body_tail_fe(fe, *, refine: int = 1, modes: int | None = None):
    """The shipped wing-body-tail model with its fuselage and tail replaced by the linear structure ``fe`` (an
    :class:`~flexflight.fe_io.FEStructure` with the shipped host's points and members as its points
    and lines, e.g. exported from OpenSees), the wings i-beams, their elements x ``refine``: the model a file
    with ``[substructure] structure`` gives."""
    base = wing_body_tail_variant("modal", "i", refine=refine, modes=modes)
    wings = tuple(m for m in base.members if m.formulation == "i")
    points = {p: x for p, x in base.points.items() if any(p in (m.start, m.end) for m in wings)}
    points.update({p: fe.structure.nodes[n] for p, n in fe.structure.points.items()})
    return dataclasses.replace(base, points=points, members=wings,
                               sections={m.section: base.sections[m.section] for m in wings},
                               substructure=dataclasses.replace(base.substructure, structure=fe))


def wing_body_tail(formulation: str = "mixed") -> list[Check]:
    """The paper's wing-body-tail at 3000 N/m follower load: four models' tips.

    Models: all d-beams; d-beam fuselage/tail + i-beam wings; Craig-Bampton fuselage/tail
    (10 modes + static correction) + i-beam wings; the same + s-beam wings. References:

    * d + i and modal + s against all-d and modal + i: the same structure discretised
      differently. A mesh study (1, 0.5, 0.25 m elements, docs/validation/wing_body_tail.md)
      shows each model converging to a common limit, with 1 m errors up to 0.027 m (d),
      0.043 m (i) and 0.013 m (s); tolerance 0.1 m per component, above the sum of two
      models' discretisation errors.
    * Craig-Bampton against the exact linear substructure (every interior mode): the
      static correction vectors make the reduced statics exact for the applied load
      shapes and Guyan condensation is exact for the interface loads; tolerance 1e-6 m
      (the Newton tolerance).
    * Craig-Bampton (a linear fuselage) against all-d: bounded by the foreshortening the
      linear host leaves out, L theta^2 / 2 with L the fuselage length and theta the
      largest fuselage rotation of the all-d solution (``at_most``).
    """
    cases = {"all-d": ("d", "d"), "d+i": ("d", "i"), "modal+i": ("modal", "i"), "modal+s": ("modal", "s")}
    tips, results = {}, {}
    for name, (host, wings) in cases.items():
        res = solve_static(wing_body_tail_variant(host, wings))
        results[name] = res
        tips[name] = {p: res.points[p] for p in WING_BODY_TAIL_TIPS}
    exact = solve_static(wing_body_tail_variant("modal", "i", modes=10 ** 6))
    checks = []
    src_mesh = "mesh study of the same structure (docs/validation/wing_body_tail.md)"
    for name, ref in (("d+i", "all-d"), ("modal+s", "modal+i")):
        for p in WING_BODY_TAIL_TIPS:
            for i, ax in enumerate("xyz"):
                checks.append(Check(f"wing_body_tail/{name}", f"{p} {ax} vs {ref}", float(tips[name][p][i]),
                                    float(tips[ref][p][i]), 0.1, src_mesh, "m"))
    for p in WING_BODY_TAIL_TIPS:
        dev = float(np.abs(tips["modal+i"][p] - exact.points[p]).max())
        checks.append(Check("wing_body_tail/modal+i", f"{p} vs all interior modes (max abs)", dev, 0.0, 1e-6,
                            "exactness of Guyan + static correction", "m", comparison="at_most"))
    # linear-host bound from the all-d fuselage rotation
    sysd = results["all-d"].system
    q = results["all-d"].state.reshape(-1, 6)
    fus = [sysd.mesh.point_nodes[n] for n in ("wing_root", "tail")]
    theta = float(np.linalg.norm(q[fus, 3:], axis=1).max())
    model = wing_body_tail_variant("d", "d")
    length = float(np.linalg.norm(model.points["tail"] - model.points["nose"]))
    bound = length * theta ** 2 / 2
    for p in WING_BODY_TAIL_TIPS:
        dev = float(np.abs(tips["modal+i"][p] - tips["all-d"][p]).max())
        checks.append(Check("wing_body_tail/modal+i", f"{p} vs all-d (max abs)", dev, 0.0, bound,
                            f"linear-fuselage foreshortening L theta^2/2, theta = {theta:.3f} rad", "m",
                            comparison="at_most"))
    return checks


def unsteady_aerofoil(model: str = "wagner") -> list[Check]:
    """The strip model on a rigid aerofoil against Wagner, Küssner and Theodorsen.

    * Step in angle of attack: lift / steady lift against R.T. Jones' phi(s) (the model's
      own indicial function) -- the mid-point integration with ds = 0.05 is second order,
      error below 1e-4; and against the exact Wagner function (from Theodorsen's C(k) by
      quadrature): Jones' two-term fit is good to about 1 % of the final lift (largest
      deviation found on s = 0.5..50: 0.0065), tolerance 0.01.
    * Sharp-edged gust: lift against the two-term Küssner psi(s), same integration bound.
    * Harmonic pitch and plunge, k = 0.01..2, elastic axis at 35 % chord: lift and moment
      from the strip's exact linearisation against Theodorsen's closed form with the
      model's own C(k) (Jones or Peters): the same function, so round-off (1e-9 relative);
      and that C(k) against the exact one: within 0.02 (the two-pole fits are good to
      about 1.5 % of C(0) = 1, Peters' with 6 states likewise).
    """
    from flexflight.aero.section import RigidSection
    from flexflight.aero.unsteady import KUSSNER, WAGNER, peters_transfer, theodorsen, wagner_exact

    checks = []
    case = f"aerofoil/{model}"
    if model == "wagner":
        sec = RigidSection(speed=10.0, density=1.2, unsteady="wagner")
        s = np.arange(0.0, 30.0 + 1e-9, 0.05)
        t = s * sec.b / sec.speed
        alpha = 1e-4
        lift = sec.step_response(t, alpha=alpha) / (0.5 * 1.2 * 100.0 * 2 * np.pi * alpha)
        checks.append(Check(case, "step vs Jones", float(np.abs(lift - WAGNER(s)).max()), 0.0, 1e-4,
                            "Jones 1938 phi(s) (REFERENCES.md)"))
        pick = np.isin(np.round(s, 6), [0.5, 1.0, 2.0, 5.0, 10.0, 20.0])
        checks.append(Check(case, "step vs Wagner", float(np.abs(lift[pick] - wagner_exact(s[pick])).max()), 0.0,
                            0.01, "Wagner's function from Theodorsen's C(k)"))
        gust = 1e-3
        lift_g = sec.step_response(t, gust=gust) / (0.5 * 1.2 * 10.0 * 2 * np.pi * gust)
        checks.append(Check(case, "gust vs Kussner", float(np.abs(lift_g - KUSSNER(s)).max()), 0.0, 1e-3,
                            "two-term Kussner psi(s) (REFERENCES.md)"))
    k = np.array([0.01, 0.05, 0.1, 0.2, 0.4, 0.7, 1.0, 2.0])
    sec = RigidSection(speed=10.0, density=1.2, elastic_axis=0.35, unsteady=model)
    c_model = WAGNER.transfer(k) if model == "wagner" else peters_transfer(k, 6)
    om = k * sec.speed / sec.b
    worst = 0.0
    for motion in ("plunge", "pitch"):
        lift, mom = sec.frequency_response(om, motion)
        lt, mt = sec.theodorsen_loads(om, motion, c_model)
        worst = max(worst, float(np.max(np.abs(lift - lt) / np.abs(lt))), float(np.max(np.abs(mom - mt) / np.abs(mt))))
    checks.append(Check(case, "Theodorsen form", worst, 0.0, 1e-9, "Theodorsen 1935 (NACA 496), same C(k)"))
    checks.append(Check(case, "C(k) vs exact", float(np.abs(c_model - theodorsen(k)).max()), 0.0, 0.02,
                        "Theodorsen 1935, Hankel functions"))
    return checks


#: Patil, Hodges & Cesnik 2001 (J. Aircraft 38(1)) HALE wing, linear results about the undeformed wing
PATIL_FLUTTER = (32.21, 22.61, 37.29)  # flutter m/s, flutter rad/s, divergence m/s
#: their flutter speed against tip displacement (Fig. of the same paper), digitised points
#: (m, m/s) as published with AeroBeams.jl's test data; before the mode switch near 1.8 m
PATIL_NONLINEAR = ((0.6325, 29.518), (1.307, 24.384), (1.600, 22.512))
#: their flutter speed against the (dead, vertical) tip force, digitised points (N, m/s) as published with
#: AeroBeams.jl's test data (test/referenceData/SMW/flutterSpeedVsTipLoadk0.txt): both sides of the switch of
#: the critical mode near 31 N (the whole curve: docs/figures/data/patil2001_flutter_vs_tip_load.csv)
PATIL_NONLINEAR_LOAD = ((7.950, 30.830), (16.384, 27.468), (23.872, 24.184), (31.205, 22.245), (37.321, 22.796))


def patil_hale_wing(model_name: str = "peters") -> list[Check]:
    """The Patil-Hodges-Cesnik HALE wing (``aircraft/patil_hale/wing.toml``), 16 elements.

    * In-vacuo frequencies against the Euler-Bernoulli / St-Venant values the paper quotes as
      exact (2.243, 14.056, 39.356 rad/s flap; 31.046 torsion; 31.718 chord): tolerance 0.5 %:
      the 16-element error is at most 0.25 % and converges at second order (32, 64 elements),
      and the chordwise rotary inertia, which the analytic value leaves out, lowers it 0.13 %.
    * Divergence against the analytic strip-theory value for a uniform clamped wing,
      q_D = pi^2 GJ / (4 L^2 e c cl_alpha) (37.154 m/s), within 0.05 m/s.
    * Linear flutter and divergence with Peters' inflow (the paper's aerodynamics, 6 states):
      flutter speed and divergence within 0.5 m/s (1.5 %), flutter frequency within 0.5 rad/s
      (2 %): the paper gives its own discretisation's values, and our two inflow models
      (Peters, Jones) differ by 1.6 % in speed -- the size of an aerodynamic-model choice.
    * Nonlinear flutter, the wing bent by a dead tip force (no gravity): flutter speed at the digitised
      tip forces on both sides of the mode switch (the published curve against tip force), and at the
      digitised tip displacements before the switch, within 1.25 m/s (5 %): the figures' reading and the
      different beam and inflow discretisations grow with deflection (against the force: 0.37-0.87 m/s
      below, the same shape). The published curve against tip displacement has its axis at about 0.82 of
      the stated wing's static displacement under the force of the same flutter speed (docs/validation/
      patil_hale.md), so beyond the switch only the force curve is compared.
    """
    from flexflight.analysis.aeroelastic import flutter_sweep
    from flexflight.model import Load
    from flexflight.paths import aircraft_file

    model = load_model(aircraft_file("patil_hale", "wing.toml"))
    case = f"patil_hale/{model_name}"
    src = "Patil, Hodges & Cesnik 2001"
    checks = []
    beam_modes = modes(model, count=5)
    w = np.sort(np.asarray(beam_modes.frequencies_hz) * 2 * np.pi)
    L = 16.0
    flap = [(bl / L) ** 2 * np.sqrt(2e4 / 0.75) for bl in EB_BETA_L[:3]]
    exact = np.sort([flap[0], flap[1], np.pi / (2 * L) * np.sqrt(1e4 / 0.1),
                     (EB_BETA_L[0] / L) ** 2 * np.sqrt(4e6 / 0.75), flap[2]])
    for i, (v, ref) in enumerate(zip(w, exact)):
        checks.append(Check(case, f"omega {i + 1}", float(v), float(ref), 0.005 * ref, src + " (exact, analytic)",
                            "rad/s"))
    res = flutter_sweep(model, np.linspace(20.0, 40.0, 11), unsteady=model_name)
    uf, wf, ud = PATIL_FLUTTER
    checks.append(Check(case, "flutter U", float(res.flutter_speed or np.nan), uf, 0.5, src, "m/s"))
    checks.append(Check(case, "flutter w", float(res.flutter_frequency or np.nan), wf, 0.5, src, "rad/s"))
    checks.append(Check(case, "diverg. U", float(res.divergence_speed or np.nan), ud, 0.5, src, "m/s"))
    # strip-theory torsional divergence of a uniform clamped wing: q_D = pi^2 GJ / (4 L^2 e c cl_alpha),
    # e = 0.25 m from the aerodynamic centre to the elastic axis; the 16-element torsion is 0.04 %
    # stiff-soft (its frequency error), bisection resolves 1e-4 relative: tolerance 0.05 m/s (0.13 %)
    q_d = np.pi ** 2 * 1e4 / (4 * L ** 2 * 0.25 * 1.0 * 2 * np.pi)
    u_d = float(np.sqrt(2 * q_d / 0.0889))
    checks.append(Check(case, "diverg. U analytic", float(res.divergence_speed or np.nan), u_d, 0.05,
                        "analytic strip-theory divergence", "m/s"))
    # nonlinear flutter: the tip force that gives each digitised tip displacement (no aerodynamic
    # load at zero incidence, so the deflection is the structure's), then the flutter speed there
    from flexflight.analysis.static import solve_static

    tip_model = dataclasses.replace(model, loads=(Load(name="tip", kind="point_force", target="tip",
                                                       value=np.array([0.0, 0.0, 1.0])),))
    for disp, ref in PATIL_NONLINEAR:
        force = force_for_tip_displacement(tip_model, disp, solve_static)
        r = flutter_sweep(tip_model, np.linspace(ref - 6.0, ref + 6.0, 7), load_scale=force, unsteady=model_name,
                          n_modes=4)
        checks.append(Check(case, f"U at {disp:.2f} m", float(r.flutter_speed or np.nan), ref, 1.25,
                            src + " (digitised figure)", "m/s"))
    for force, ref in PATIL_NONLINEAR_LOAD:
        r = flutter_sweep(tip_model, np.linspace(ref - 6.0, ref + 6.0, 7), load_scale=force, unsteady=model_name,
                          n_modes=4)
        checks.append(Check(case, f"U at {force:.1f} N", float(r.flutter_speed or np.nan), ref, 1.25,
                            src + " (digitised figure, AeroBeams.jl data)", "m/s"))
    return checks


def force_for_tip_displacement(model, disp, solve_static):
    """Tip force [N] giving a vertical tip displacement ``disp`` (secant iteration on statics)."""
    def tip_z(f):
        return float(solve_static(model.scaled_loads(f)).points["tip"][2] - model.points["tip"][2])

    f0, f1 = 0.0, disp / 0.0683  # linear cantilever: d = F L^3 / (3 EI) = 0.0683 F
    z0, z1 = 0.0, tip_z(f1)
    for _ in range(20):
        if abs(z1 - disp) < 1e-6:
            break
        f0, f1, z0 = f1, f1 + (disp - z1) * (f1 - f0) / (z1 - z0), z1
        z1 = tip_z(f1)
    return f1


#: Patil, Hodges & Cesnik 2001, conventional HALE at 20 km: trim angle of attack [deg] against
#: airspeed [m/s], elastic and rigid, and the trimmed wing's shape at 25 m/s (spanwise position,
#: vertical displacement [m]); read off the paper's figures, as digitised in AeroBeams.jl's test data
#: (test/referenceData/conventionalHALE)
PATIL_TRIM_ELASTIC = ((20.096, 20.821, 21.724, 22.583, 23.576, 24.733, 25.342, 26.426, 27.138, 28.490, 29.783,
                       30.987, 32.415),
                      (14.802, 13.736, 12.340, 11.215, 10.059, 8.9332, 8.4229, 7.5673, 7.1020, 6.3215, 5.6611,
                       5.1808, 4.7005))
PATIL_TRIM_RIGID = ((20.105, 20.655, 21.394, 22.356, 23.422, 24.592, 25.263, 26.640, 27.467, 28.965, 30.550,
                     32.032),
                    (11.390, 10.816, 10.069, 9.1820, 8.3127, 7.5476, 7.1303, 6.4174, 6.0523, 5.4437, 4.8874, 4.4701))
PATIL_TRIM_SHAPE_25 = ((0.12764, 1.4842, 3.1413, 4.5785, 6.2060, 7.7079, 9.0047, 10.333, 11.488, 12.643, 13.593),
                       (0.068294, 0.23919, 0.63064, 1.2280, 2.0934, 3.0698, 4.0150, 5.0391, 5.9846, 6.9617, 7.7812))


def hale_trim(model_name: str = "flexible") -> list[Check]:
    """Level-flight trim of the Patil HALE aircraft (``aircraft/patil_hale/aircraft.toml``) in JSBSim.

    * Rigid trim angle of attack at 22, 25, 28, 31 m/s against the paper's rigid curve: within
      0.15 deg. The figure reads to about 0.05 deg, and the aircraft's unpublished details
      (boom and tail masses, payload position, tail aerodynamics: docs/flight.md) move the tail
      load, worth about 0.1 deg.
    * Flexible trim angle of attack at the same speeds against the elastic curve: within 0.3 deg,
      the rigid allowance plus the wing's different discretisation and the trimmed shape's
      sensitivity to it (below).
    * The trimmed wing's vertical displacement at 25 m/s along the span against the paper's
      shape: within 0.5 m (6 % of the 7.8 m published tip value).
    """
    from flexflight.flight.aircraft import load_aircraft
    from flexflight.flight.simulation import FlightSimulation
    from flexflight.paths import aircraft_file

    aircraft = load_aircraft(aircraft_file("patil_hale", "aircraft.toml"))
    src = "Patil, Hodges & Cesnik 2001 (digitised figure)"
    checks = []
    guess = None
    for u in (22.0, 25.0, 28.0, 31.0):
        rig = FlightSimulation(aircraft, altitude=20000.0, flexible=False).trim(u)
        checks.append(Check("hale_trim/rigid", f"alpha at {u:g} m/s", float(np.degrees(rig.alpha)),
                            float(np.interp(u, *PATIL_TRIM_RIGID)), 0.15, src, "deg"))
        sim = FlightSimulation(aircraft, altitude=20000.0, flexible=True)
        fl = sim.trim(u, x0=guess or [rig.alpha, rig.elevator, rig.throttle])
        guess = [fl.alpha, fl.elevator, fl.throttle]
        checks.append(Check(f"hale_trim/{model_name}", f"alpha at {u:g} m/s", float(np.degrees(fl.alpha)),
                            float(np.interp(u, *PATIL_TRIM_ELASTIC)), 0.3, src, "deg"))
        if u == 25.0:
            pos = sim.last_wing_outputs[0].positions  # the trimmed right wing
            ys, zs = (np.array(v) for v in PATIL_TRIM_SHAPE_25)
            diff = np.interp(ys, pos[:, 1], pos[:, 2]) - zs
            checks.append(Check(f"hale_trim/{model_name}", "shape at 25 m/s (max abs)",
                                float(np.abs(diff).max()), 0.0, 0.5, src, "m"))
    return checks


#: Helios-like flying wing, trim root angle of attack [deg] against payload [lb] at 40 ft/s, sea level: Patil &
#: Hodges 2006, their figure digitised (AeroBeams.jl's test data, test/referenceData/Helios), flexible and rigid
HELIOS_TRIM_FLEXIBLE = (
    (3.6665, 45.837, 82.299, 116.56, 167.04, 224.23, 291.55, 335.32, 375.88, 414.65, 432.57, 450.40, 474.74, 497.97),
    (3.0715, 3.1784, 3.2762, 3.3818, 3.5343, 3.7012, 3.9150, 4.0728, 4.2357, 4.4078, 4.5003, 4.5968, 4.7532, 4.9174))
HELIOS_TRIM_RIGID = (
    (4.7229, 21.011, 36.608, 52.107, 67.802, 83.103, 98.897, 114.99, 130.58, 146.08, 161.78, 177.67, 193.66, 208.77,
     225.15, 240.26, 256.05, 271.65, 288.04, 303.04, 318.64, 335.02, 352.10, 366.71, 381.81, 397.31, 413.21, 429.10,
     444.40, 460.29, 476.09, 491.59),
    (3.1194, 3.1606, 3.2081, 3.2441, 3.2916, 3.3404, 3.3867, 3.4342, 3.4818, 3.5255, 3.5730, 3.6167, 3.6552, 3.7002,
     3.7452, 3.7953, 3.8403, 3.8840, 3.9315, 3.9739, 4.0214, 4.0754, 4.1319, 4.1808, 4.2321, 4.2771, 4.3298, 4.3748,
     4.4197, 4.4737, 4.5200, 4.5611))
#: lb -> kg (exact)
LB_KG = 0.45359237


def helios_trims(payloads_lb, *, flexible: bool):
    """Level-flight trims of ``aircraft/helios`` at 40 ft/s at sea level with each payload [lb] in its centre pod
    (3 ft below the spar, as ``aircraft/helios_payload``): a list of (payload, trim, the trimmed right wing's
    outputs or None)."""
    from flexflight.flight.aircraft import load_aircraft
    from flexflight.flight.simulation import FlightSimulation
    from flexflight.paths import aircraft_file

    base = load_aircraft(aircraft_file("helios", "aircraft.toml"))
    pod = dict((name, x) for name, _, x in base.masses)["centre_pod"]
    out, guess = [], None
    for p in payloads_lb:
        ac = dataclasses.replace(base, masses=base.masses + (("payload", p * LB_KG, pod),)) if p > 0 else base
        if guess is None and flexible:  # start from the rigid trim
            rig = FlightSimulation(ac, altitude=0.0, flexible=False).trim(40 * 0.3048)
            guess = [rig.alpha, rig.elevator, rig.throttle]
        sim = FlightSimulation(ac, altitude=0.0, flexible=flexible)
        tr = sim.trim(40 * 0.3048, x0=guess)
        guess = [tr.alpha, tr.elevator, tr.throttle]
        out.append((p, tr, sim.last_wing_outputs[0] if flexible else None))
    return out


def helios_trim(model_name: str = "flexible") -> list[Check]:
    """Trim of the Helios-like flying wing (``aircraft/helios``) at 40 ft/s at sea level over its payload, 0, 250
    and 500 lb, flexible and rigid, against Patil & Hodges' curves (:data:`HELIOS_TRIM_FLEXIBLE`,
    :data:`HELIOS_TRIM_RIGID`): within 0.3 deg, the allowance for the digitised figure (the issue's), and the
    trimmed wing's dihedral growing with payload (docs/validation/helios_trim.md)."""
    src = "Patil & Hodges 2006 (digitised figure, AeroBeams.jl test data)"
    checks = []
    payloads = (0.0, 250.0, 500.0)
    for p, tr, _ in helios_trims(payloads, flexible=False):
        checks.append(Check("helios_trim/rigid", f"alpha at {p:g} lb", float(np.degrees(tr.alpha)),
                            float(np.interp(p, *HELIOS_TRIM_RIGID)), 0.3, src, "deg"))
    tips = []
    for p, tr, wing in helios_trims(payloads, flexible=True):
        checks.append(Check(f"helios_trim/{model_name}", f"alpha at {p:g} lb", float(np.degrees(tr.alpha)),
                            float(np.interp(p, *HELIOS_TRIM_FLEXIBLE)), 0.3, src, "deg"))
        tips.append(float(wing.tip_displacement[2]))
    checks.append(Check(f"helios_trim/{model_name}", "tip rise 500 lb less 250 lb, 250 less 0 (smaller)",
                        min(tips[2] - tips[1], tips[1] - tips[0]), 0.0, 0.0, "the published trend: dihedral grows "
                        "with payload", "m", comparison="at_least"))
    return checks


#: every validation case and the formulations it is run with, in the order reported
#: McAlister, Pucci, McCroskey & Carr (1982), NASA TM 84245, frame 10022: NACA 0012 pitching about the quarter
#: chord, alpha = 12 + 9.9 sin(w t) deg, k = 0.098, M = 0.301; the loops digitised (as published with AeroBeams.jl's
#: test data) in docs/figures/data/mcalister1982_frame10022.csv, whose extremes these are: (alpha deg, value)
MCALISTER_10022 = {"alpha_mean_deg": 12.0, "alpha_amplitude_deg": 9.9, "k": 0.098,
                   "cl_max": (19.194, 1.8942), "cm_min": (19.801, -0.29657)}
#: NACA 0012 at M = 0.3, Leishman & Beddoes (1989), Table 1: normal-force slope 0.113 /deg, zero-lift angle
#: 0.17 deg, cd0 0.005, cm0 -0.0037 (the other constants: flexflight.model.LeishmanBeddoes' defaults)
NACA0012_M03 = {"cl_alpha": 0.113 * 180.0 / np.pi, "alpha0_deg": 0.17, "cd0": 0.005, "cm0": -0.0037}


def naca0012_frame_10022(*, steps_per_cycle: int = 400, cycles: int = 3, stall: str = "leishman_beddoes"):
    """McAlister et al.'s frame 10022 on one strip: the NACA 0012 section of :data:`NACA0012_M03` (Wagner's
    attached flow, Leishman-Beddoes dynamic stall, or the quasi-static blend with ``stall="quasi_static"`` at
    the static stall angle of the same fit, alpha1) pitched about its quarter chord as in
    :data:`MCALISTER_10022`, from rest at the mean angle, ``cycles`` cycles. Returns the last cycle's
    (alpha deg, cl, cd, cm about the quarter chord), nose-up positive."""
    from flexflight.aero.section import RigidSection
    from flexflight.model import LeishmanBeddoes

    sec = NACA0012_M03
    cla = sec["cl_alpha"]
    extra = {"alpha_stall": LeishmanBeddoes().alpha1} if stall == "quasi_static" else {}
    section = RigidSection(chord=1.0, elastic_axis=0.25, aerodynamic_centre=0.25, speed=1.0, density=1.0,
                           unsteady="wagner", stall=stall, cl_alpha=cla, cl0=-cla * np.radians(sec["alpha0_deg"]),
                           cd0=sec["cd0"], cm0=sec["cm0"], **extra)
    case = MCALISTER_10022
    w = case["k"] * section.speed / section.b
    am, aa = np.radians(case["alpha_mean_deg"]), np.radians(case["alpha_amplitude_deg"])
    t = np.linspace(0.0, cycles * 2 * np.pi / w, cycles * steps_per_cycle + 1)
    cl, cd, cm = section.pitch_history(t, lambda s: am + aa * np.sin(w * s), lambda s: aa * w * np.cos(w * s),
                                       lambda s: -aa * w * w * np.sin(w * s))
    last = slice((cycles - 1) * steps_per_cycle, None)
    return np.degrees(am + aa * np.sin(w * t[last])), cl[last], cd[last], cm[last]


CASES = (
    (bend45_dead, ("d", "i", "s")),
    (bend45_follower, ("i", "s")),
    (elastica, ("d", "i", "s")),
    (tip_moment_circle, ("d", "i", "s")),
    (cantilever_modes, ("d",)),
    (cantilever_tip_mass, ("d", "i", "s")),
    (pai_horizontal, ("d", "i", "s")),
    (pai_upright, ("d", "i", "s")),
    (wing_body_tail, ("mixed",)),
    (unsteady_aerofoil, ("wagner", "peters")),
    (patil_hale_wing, ("peters",)),
    (hale_trim, ("flexible",)),
    (helios_trim, ("flexible",)),
)


def run_all(on_case=None) -> list[Check]:
    """Every case of :data:`CASES`; ``on_case(k, n, name)``, if given, before each of the ``n`` (progress)."""
    plan = [(case, form) for case, formulations in CASES for form in formulations]
    checks = []
    for k, (case, form) in enumerate(plan):
        if on_case is not None:
            on_case(k, len(plan), f"{case.__name__} ({form})")
        checks.extend(case(form))
    return checks
