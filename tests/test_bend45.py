"""45-degree bend (Bathe & Bolourchi 1979): d-, i- and s-beams on the shipped files.

References, tip position [m] under a dead tip load along +z (our frame: root at the origin with
tangent +y, arc centre (100, 0, 0)):

* 300 N: Simo & Vu-Quoc (1986) (22.33, 58.84, 40.08) (the paper's Table 1, REFERENCES.md);
* 450 N: Simo & Vu-Quoc (1986) (18.62, 52.32, 48.39);
* 600 N: Simo & Vu-Quoc (1986) (15.79, 47.23, 53.37); Bathe & Bolourchi (1979) report the displacement
  (-13.4, 53.4, -23.5) in their axes (beam along z, load along y; OpenFAST r-test ``bd_curved_beam``), the tip
  (15.9, 47.2, 53.4) here.

Tolerance 0.4 m per component at every load (about 1 % of the tip displacement): the published solutions
spread by up to 0.27 m at 300 N (Simo & Vu-Quoc against Géradin & Cardona, Table 1) and 0.11 m at 600 N
(Bathe & Bolourchi against Simo & Vu-Quoc); the same band for the three formulations.
"""

from functools import lru_cache

import numpy as np
import pytest

from flexflight.analysis.static import solve_static
from helpers import shipped

SIMO_VU_QUOC = {300.0: np.array([22.33, 58.84, 40.08]), 450.0: np.array([18.62, 52.32, 48.39]),
                600.0: np.array([15.79, 47.23, 53.37])}
BATHE_BOLOURCHI_600 = np.array([29.289 - 13.4, 70.711 - 23.5, 53.4])
PAPER_IBEAM = np.array([22.25, 58.79, 40.17])  # paper Table 1, intrinsic element, 20 elements


def _dead(formulation, load, **mesh):
    model = shipped("bend45_dead", **mesh).with_formulation(formulation)
    return solve_static(model.scaled_loads(load / np.linalg.norm(model.loads[0].value)))


@pytest.mark.parametrize("formulation", ["d", "i", "s"])
@pytest.mark.parametrize("load", sorted(SIMO_VU_QUOC))
def test_dead_load_tip_matches_simo_vu_quoc(formulation, load):
    res = _dead(formulation, load)
    assert res.converged
    assert np.all(np.abs(res.points["tip"] - SIMO_VU_QUOC[load]) <= 0.4), res.points["tip"]
    if load == 600.0:
        assert np.all(np.abs(res.points["tip"] - BATHE_BOLOURCHI_600) <= 0.4)
    if formulation in "is":  # the consistent tangent converges on the whole load at once
        assert res.load_steps == 1 and res.iterations <= 15, (res.iterations, res.load_steps)


@pytest.mark.parametrize("nodes", [2, 3])
def test_three_noded_d_beams_match_simo_vu_quoc(nodes):
    res = solve_static(shipped("bend45_dead", nodes_per_element=nodes))
    assert res.converged
    assert np.all(np.abs(res.points["tip"] - SIMO_VU_QUOC[300.0]) <= 0.4)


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


@pytest.mark.parametrize("formulation", ["d", "i", "s"])
def test_follower_load_converges_at_second_order_to_one_limit(formulation):
    """3000 N follower load. No published tip position (the paper's Fig. 1 is a curve): the three formulations
    are independent discretisations of one continuum problem, so each must converge at its O(h^2) rate and
    their Richardson limits (32 and 64 elements) agree. Measured: the limits within 1.2e-3 m of each other
    (d, s 3e-4 m; i, whose 32-element error is 0.6 m, 1.2e-3 m), the ratio of successive changes 3.9-4.0.
    Tolerance 0.01 m between limits: ten times the measured spread, 2e-4 of the 57 m tip displacement."""
    tips = _follower_tips(formulation)
    ratio = np.linalg.norm(tips[16] - tips[32]) / np.linalg.norm(tips[32] - tips[64])
    assert 3.4 < ratio < 4.6, ratio  # 2^2: second order
    limit = (4 * tips[64] - tips[32]) / 3
    for other in "dis":
        t = _follower_tips(other)
        assert np.abs((4 * t[64] - t[32]) / 3 - limit).max() <= 0.01, (other, limit)


@lru_cache(maxsize=None)
def _follower_tips(formulation):
    return {ne: solve_static(shipped("bend45_follower", elements=ne).with_formulation(formulation)).points["tip"]
            for ne in (16, 32, 64)}


@pytest.mark.parametrize("formulation", ["i", "s"])
@pytest.mark.parametrize("elements", [8, 32, 128])
def test_follower_load_newton_without_load_steps(formulation, elements):
    """Paper Sec. IV.A: the intrinsic beams converge on the whole 3000 N follower load in at most 8 iterations;
    the s-beams' Newton (the consistent tangent) the same way: at most 15 (the issue's bound), measured 7."""
    res = solve_static(shipped("bend45_follower", elements=elements).with_formulation(formulation))
    assert res.load_steps == 1 and res.iterations <= (8 if formulation == "i" else 15), res.iterations
