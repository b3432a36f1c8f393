"""The validation suite behind ``flexflight validate``.

Each case loads a shipped file from ``scenarios/validation/``, runs an analysis
and compares with a reference value whose source and tolerance are stated beside
it. Tolerances are absolute, in the unit of the quantity.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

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

    @property
    def passed(self) -> bool:
        return bool(np.isfinite(self.value) and abs(self.value - self.reference) <= self.tolerance)

    def as_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["passed"] = self.passed
        return d


SIMO_VU_QUOC_TIP = (22.33, 58.84, 40.08)  # m, Simo & Vu-Quoc (1986), via the paper's Table 1
EB_BETA_L = (1.8751040687, 4.6940911330, 7.8547574382, 10.9955407349)  # cantilever roots of cos cosh = -1


def bend45_dead(formulation: str = "d") -> list[Check]:
    """45-degree bend, 300 N dead tip load, 20 elements: tip within 0.4 m per component.

    0.4 m is about 2 % of the tip displacement (~ 40 m in z), the spread among the
    published solutions in the paper's Table 1 (Simo & Vu-Quoc vs Géradin & Cardona:
    up to 0.27 m).
    """
    model = load_model(validation_file("bend45_dead.toml")).with_formulation(formulation)
    res = solve_static(model)
    tip = res.points["tip"]
    src = "Simo & Vu-Quoc 1986 (paper Table 1)"
    return [Check(f"bend45_dead/{formulation}", f"tip {ax}", float(tip[i]), ref, 0.4, src, "m")
            for i, (ax, ref) in enumerate(zip("xyz", SIMO_VU_QUOC_TIP))]


def tip_moment_circle(formulation: str = "d") -> list[Check]:
    """Cantilever under a tip moment M bends into an arc of radius EI/M (exact).

    With 2-noded elements every element's chord is its reference length while the
    exact arc's chord is shorter by the factor sinc(theta_e/2), theta_e = L_e/R: the
    discretisation error of the tip position is ~ R theta_e^2 / 24 (5.8e-4 R for 40
    elements over 270 degrees). Tolerance: 2e-3 R.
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
    """Lowest ``count`` frequencies of modes whose translations are mainly along ``plane_axis``."""
    res = modes(model, count=4 * count + 4)
    shapes = np.abs(res.shapes)
    along = np.sum(shapes[plane_axis::6] ** 2, axis=0)
    total = sum(np.sum(shapes[k::6] ** 2, axis=0) for k in range(3))
    sel = along > 0.99 * total
    return res.frequencies_hz[sel][:count]


def cantilever_modes(formulation: str = "d") -> list[Check]:
    """First four Euler-Bernoulli cantilever frequencies (bending in x-z).

    32 three-noded elements: the mesh-convergence study (tests/test_convergence.py)
    measures an O(h^4) error below 3e-5 relative at this mesh for the fourth mode;
    shear/rotary-inertia corrections are < 1e-6. Tolerance: 1e-4 relative.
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


#: every validation case, in the order they are reported
CASES = (bend45_dead, tip_moment_circle, cantilever_modes)


def run_all(formulations=("d",)) -> list[Check]:
    checks = []
    for form in formulations:
        for case in CASES:
            checks.extend(case(form))
    return checks
