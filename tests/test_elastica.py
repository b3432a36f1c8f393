"""Cantilever elastica under a dead tip force normal to the beam (``elastica.toml``): d-, i- and s-beams.

Reference: the inextensible, unshearable elastica (Bisshopp & Drucker, Q. Appl. Math. 3, 1945), computed from
its elliptic integrals (``flexflight.validation.cantilever_elastica_tip``, which the first test checks against
a quadrature of the elastica's first integral and Bisshopp & Drucker's tabulated value). With theta the tip rotation, k^2 = (1 + sin theta) / 2 and sin phi_1 = 1 / (k sqrt 2):
sqrt(alpha) = K(k) - F(phi_1, k), x_tip / L = sqrt(2 sin theta / alpha), z_tip / L = 1 - 2 (E(k) - E(phi_1, k)) /
sqrt(alpha), alpha = P L^2 / EI. The file's EA = GA = 1e9 N make the strains the elastica leaves out move the
tip by under 1e-5 m (P / EA <= 1e-6).

Tolerance: 1e-3 L at 20 two-noded elements, for every formulation and alpha. The error is the elements'
O(h^2) discretisation error (the rate is checked), measured at most 4.8e-4 L (i-beams at alpha = 10;
d-beams 2.5e-4 L, s-beams 4.2e-4 L).
"""

import numpy as np
import pytest
from scipy.integrate import quad

from flexflight.analysis.static import solve_static
from flexflight.validation import cantilever_elastica_tip as elastica_tip
from helpers import shipped

LENGTH = 10.0  # m, the file's


@pytest.mark.parametrize("alpha", [1.0, 5.0, 10.0])
def test_elliptic_solution_satisfies_the_elastica_integrals(alpha):
    """The first integral of EI theta'' = -P cos theta, EI theta'^2 / 2 = P (sin theta_tip - sin theta), gives
    L = sqrt(EI / 2P) int_0^theta_tip dtheta / sqrt(sin theta_tip - sin theta) and z_tip likewise with sin theta
    in the numerator: by quadrature (theta = theta_tip - u^2 removes the end singularity) they agree with the
    elliptic form to 1e-10 (quadrature tolerance 1e-13); alpha = 1 is Bisshopp & Drucker's tabulated case,
    z_tip / L = 0.3017."""
    x, z, theta = elastica_tip(alpha)

    def weight(u):
        return 2 * u / np.sqrt(np.sin(theta) - np.sin(theta - u * u)) if u > 0 else 2 / np.sqrt(np.cos(theta))

    length = quad(weight, 0, np.sqrt(theta), epsabs=1e-14, epsrel=1e-13, limit=200)[0] / np.sqrt(2 * alpha)
    height = quad(lambda u: np.sin(theta - u * u) * weight(u), 0, np.sqrt(theta), epsabs=1e-14, epsrel=1e-13,
                  limit=200)[0] / np.sqrt(2 * alpha)
    assert length == pytest.approx(1.0, abs=1e-10)
    assert height == pytest.approx(z, abs=1e-10)
    if alpha == 1.0:
        assert z == pytest.approx(0.3017, abs=5e-5)


def _tip(formulation, alpha, elements=20):
    model = shipped("elastica", elements=elements).with_formulation(formulation)
    unit = model.sections["strip"].stiffness[4, 4] / LENGTH ** 2  # the load of alpha = 1
    res = solve_static(model.scaled_loads(alpha * unit / np.linalg.norm(model.loads[0].value)))
    return res


@pytest.mark.parametrize("formulation", ["d", "i", "s"])
@pytest.mark.parametrize("alpha", [1.0, 5.0, 10.0])
def test_tip_matches_the_elastica(formulation, alpha):
    x, z, _ = elastica_tip(alpha)
    exact = LENGTH * np.array([x, 0.0, z])
    res = _tip(formulation, alpha)
    assert res.converged
    assert np.abs(res.points["tip"] - exact).max() <= 1e-3 * LENGTH, res.points["tip"] - exact
    if formulation == "s":  # Newton on the whole load (the fixed point stops near alpha = 3.1: docs/sbeams.md)
        assert res.load_steps == 1 and res.iterations <= 15, (res.iterations, res.load_steps)


@pytest.mark.parametrize("formulation", ["d", "i", "s"])
def test_error_is_second_order(formulation):
    """alpha = 10: the tip error falls by 4 per halving of the elements (20 -> 40), measured 3.99-4.02."""
    x, z, _ = elastica_tip(10.0)
    exact = LENGTH * np.array([x, 0.0, z])
    e20, e40 = (np.abs(_tip(formulation, 10.0, ne).points["tip"] - exact).max() for ne in (20, 40))
    assert 3.6 < e20 / e40 < 4.4, (e20, e40)
