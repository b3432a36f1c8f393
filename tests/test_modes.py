"""Modal analysis about loaded equilibria: the classical stability limits as frequency zeros.

* Greenhill (1881): a vertical cantilever standing under its own weight q per length
  buckles at q L^3 / EI = 7.8373 (first zero of a Bessel function J_{-1/3}); the
  lowest omega^2 about the straight equilibrium goes through zero there.
* Beck (1952): a cantilever under a compressive follower tip force loses stability by
  flutter at P L^2 / EI = 20.05: the first two bending eigenvalues coalesce and
  become a complex pair.
Both are Euler-Bernoulli results; the shipped cantilever has EI/(GA L^2) = 1e-7, so
the Timoshenko corrections are negligible and 24 elements put the discretisation
error well below the 1 % tolerance (Greenhill measured 0.1 %).
"""

import dataclasses

import numpy as np

from flexflight.analysis.modes import modes
from flexflight.model import Load
from helpers import shipped

GREENHILL = 7.8373
BECK = 20.051


def _cantilever():
    model = shipped("cantilever_modes", elements=24, nodes_per_element=2)
    sec = model.sections["strip"]
    return model, sec.stiffness[4, 4], sec.mass_per_length, 1.0


def _bisect(fun, lo, hi, iters=14):
    """Root of a sign change of fun on [lo, hi] (fun(lo) > 0 >= fun(hi))."""
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        if fun(mid) > 0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def test_greenhill_self_weight_buckling():
    model, ei, m, length = _cantilever()

    def lowest(q_scaled):  # standing: beam along +x, gravity along -x
        g = q_scaled * ei / length**3 / m
        res = modes(dataclasses.replace(model, gravity=[-g, 0.0, 0.0]), count=1)
        assert res.preloaded
        return res.eigenvalues[0].real

    assert lowest(0.9 * GREENHILL) > 0
    crit = _bisect(lowest, 0.9 * GREENHILL, 1.1 * GREENHILL)
    assert abs(crit / GREENHILL - 1) < 0.01, crit


def test_hanging_beam_is_stiffened_by_gravity():
    model, ei, m, length = _cantilever()
    f0 = modes(model, count=1).frequencies_hz[0]
    g = 5.0 * ei / length**3 / m
    hanging = modes(dataclasses.replace(model, gravity=[g, 0.0, 0.0]), count=1).frequencies_hz[0]
    standing = modes(dataclasses.replace(model, gravity=[-g, 0.0, 0.0]), count=1).frequencies_hz[0]
    assert standing < f0 < hanging


def test_beck_follower_flutter():
    model, ei, _, length = _cantilever()

    def real_spectrum(p_scaled):  # > 0 while the lowest four eigenvalues are real
        p = p_scaled * ei / length**2
        loaded = dataclasses.replace(
            model, loads=(Load(name="p", kind="point_force", target="tip", value=[-p, 0.0, 0.0], follower=True),))
        lam = np.asarray(modes(loaded, count=4).eigenvalues)
        return 1.0 if np.all(np.abs(np.imag(lam)) <= 1e-9 * np.abs(lam)) else -1.0

    assert real_spectrum(0.9 * BECK) > 0 and real_spectrum(1.1 * BECK) < 0
    crit = _bisect(real_spectrum, 0.9 * BECK, 1.1 * BECK)
    assert abs(crit / BECK - 1) < 0.01, crit


def test_free_free_structure_has_six_rigid_body_modes():
    model = dataclasses.replace(shipped("bend45_dead", elements=8), supports=(), loads=())
    res = modes(model, count=8)
    f = res.frequencies_hz
    assert np.all(f[:6] < 1e-5 * f[6])
    assert f[6] > 0


def test_mode_shapes_are_mass_normalised():
    model = shipped("cantilever_modes", elements=8)
    res = modes(model, count=4)
    mmat = res.system.mass_matrix(res.equilibrium).toarray()
    gram = res.shapes.T @ mmat @ res.shapes
    assert np.allclose(gram, np.eye(4), atol=1e-8)


def test_modes_about_a_deformed_state_match_the_first_order_linearisation():
    """Pai's strip sagging 26 % (i-beams): the reduced eigenproblem of modes() must give the
    eigenvalues of the full first-order A = E^-1 J. Regression: a max-norm symmetry test let
    the 1e8 axial entries hide a bending asymmetry and shifted f1 by 0.4 %."""
    from flexflight.analysis.linearize import linearize

    model = shipped("pai_horizontal", elements=20).with_formulation("i")
    res = modes(model, count=3)
    lin = linearize(model, system=res.system, equilibrium=res.equilibrium)
    ev = lin.eigenvalues()
    f_a = np.sort(np.abs(ev.imag[ev.imag > 1e-6])) / (2 * np.pi)
    assert np.allclose(res.frequencies_hz, f_a[:3], rtol=1e-7)
