"""45-degree bend (Bathe & Bolourchi 1979), d-beams.

Reference (paper Table 1): Simo & Vu-Quoc (1986) tip position (22.33, 58.84, 40.08) m
under a 300 N dead tip load, 20 two-noded elements; the literature spread between
Simo & Vu-Quoc and Géradin & Cardona is up to 0.27 m, so 0.4 m per component
(~1 % of the 40 m tip deflection) is the acceptance band.
"""

import numpy as np
import pytest

from flexflight.analysis.static import solve_static
from helpers import shipped

SIMO_VU_QUOC = np.array([22.33, 58.84, 40.08])
PAPER_IBEAM = np.array([22.25, 58.79, 40.17])  # paper Table 1, intrinsic element, 20 elements


@pytest.mark.parametrize("nodes", [2, 3])
def test_dead_load_tip_matches_simo_vu_quoc(nodes):
    res = solve_static(shipped("bend45_dead", nodes_per_element=nodes))
    assert res.converged
    assert np.all(np.abs(res.points["tip"] - SIMO_VU_QUOC) <= 0.4)


def test_dead_load_converges_without_load_steps():
    # The paper's d-beam needed 22 load increments (>= 10 iterations each); with the
    # consistent tangent including geometric stiffness, full Newton converges at once.
    res = solve_static(shipped("bend45_dead"))
    assert res.load_steps == 1
    assert res.iterations <= 15


def test_dead_load_agrees_with_paper_ibeam_table1():
    # Same mesh (20 elements) as the paper's intrinsic result; two converged
    # geometrically-exact models differ only by discretisation: 0.05 m is ~0.1 %.
    res = solve_static(shipped("bend45_dead"))
    assert np.all(np.abs(res.points["tip"] - PAPER_IBEAM) <= 0.05)


def test_follower_load_converges_and_mesh_converges():
    # No published numbers for the 3000 N follower case; we check that the solution
    # exists and that it converges with mesh refinement at the element's O(h^2) rate.
    tips = {}
    for ne in (10, 20, 40):
        res = solve_static(shipped("bend45_follower", elements=ne))
        assert res.converged
        tips[ne] = res.points["tip"]
    ref = solve_static(shipped("bend45_follower", elements=40, nodes_per_element=3)).points["tip"]
    e = {ne: np.linalg.norm(tips[ne] - ref) for ne in tips}
    rate = np.log2(e[10] / e[20]), np.log2(e[20] / e[40])
    assert min(rate) > 1.7, (e, rate)
