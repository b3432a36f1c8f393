"""Strain-based beams (flexflight.beams.sbeam): statics and modes.

Uses the arc and tree models of test_ibeam (curved, pretwisted, random SPD section, cg
offset, every load kind, gravity, a reversed member at a junction) and the shipped files.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from flexflight.analysis.dynamics import simulate
from flexflight.analysis.modes import modes
from flexflight.analysis.static import solve_static
from flexflight.beams.sbeam import SBeam, SBeamSystem
from flexflight.errors import InputError
from helpers import fd_jacobian, shipped
from test_ibeam import SIMO_VU_QUOC, arc_model, tree_model

MODELS = {"arc2": lambda: arc_model(2), "arc3": lambda: arc_model(3), "tree": tree_model}


def _dead_only(model):
    return dataclasses.replace(model, loads=tuple(l for l in model.loads if not l.follower and
                                                  l.kind.endswith("force")))


def _random_strains(sys_, seed, size=0.02):
    return size * np.random.default_rng(seed).normal(size=sys_.n_dof)


@pytest.mark.parametrize("name", list(MODELS))
def test_generalised_loads_are_the_gradient_of_the_load_potential(name):
    """For dead forces and gravity (cg offset included) Q = -dV/d eps, V = -sum f.R - sum g.(m R + C S)."""
    model = _dead_only(MODELS[name]())
    sys_ = SBeamSystem(model)
    eps = _random_strains(sys_, 3)
    g = np.asarray(model.gravity)

    def work(e):
        frames, pos = sys_.kinematics_from_strains(e.reshape(-1, 6), *sys_._root_pose())
        w = np.sum(sys_.dead_load[:, :3] * pos)
        w += np.sum(sys_._m_node[:, None] * pos * g) + np.sum(np.einsum("nij,nj->ni", frames, sys_._s_loc) * g)
        return np.array([w])

    grad = fd_jacobian(work, eps)[0]
    q = sys_.generalized_loads(eps.reshape(-1, 6)).ravel()
    assert np.max(np.abs(q - grad)) <= 1e-6 * np.max(np.abs(q))


@pytest.mark.parametrize("name", list(MODELS))
def test_load_jacobian_matches_finite_differences(name):
    sys_ = SBeamSystem(MODELS[name]())
    eps = _random_strains(sys_, 4)
    jac = sys_.load_jacobian(eps)
    fd = fd_jacobian(lambda e: sys_.generalized_loads(e.reshape(-1, 6)).ravel(), eps)
    assert np.max(np.abs(jac - fd)) <= 1e-6 * np.max(np.abs(fd))


def test_reference_geometry_is_reproduced_at_zero_strain():
    for make in MODELS.values():
        sys_ = SBeamSystem(make())
        frames, pos = sys_.kinematics_from_strains(np.zeros((sys_.n_elements, 6)))
        assert np.abs(pos - sys_.x0).max() < 1e-10
        assert np.abs(frames - sys_.node_frame0).max() < 1e-10


@pytest.mark.parametrize("fraction", [0.5, 1.0])
def test_planar_tip_moment_is_exact_in_one_constant_stiffness_solve(fraction):
    """Constant curvature M / EI is the exact solution and the loads do not change with it."""
    model = shipped("tip_moment_circle").with_formulation("s")
    ei = model.sections["strip"].stiffness[4, 4]
    moment = 2 * np.pi * fraction * ei / 10.0
    model = model.scaled_loads(moment / np.linalg.norm(model.loads[0].value))
    res = solve_static(model, system=SBeam(jacobian="constant").discretize(model))
    radius = ei / moment
    exact = np.array([radius * np.sin(10.0 / radius), 0.0, radius * (1 - np.cos(10.0 / radius))])
    assert res.iterations == 1 and res.load_steps == 1
    assert np.linalg.norm(res.points["tip"] - exact) < 1e-9 * radius


@pytest.mark.parametrize("jacobian", ["constant", "full"])
def test_bend45_dead_matches_simo_vu_quoc(jacobian):
    model = shipped("bend45_dead").with_formulation("s")
    res = solve_static(model, system=SBeam(jacobian=jacobian).discretize(model), max_iterations=200)
    assert res.load_steps == 1
    assert np.all(np.abs(res.points["tip"] - SIMO_VU_QUOC) <= 0.4)


def test_newton_and_fixed_point_reach_the_same_equilibrium():
    model = shipped("bend45_follower").with_formulation("s")
    full = solve_static(model, system=SBeam(jacobian="full").discretize(model))
    fixed = solve_static(model, system=SBeam(jacobian="constant").discretize(model), max_iterations=200)
    assert full.iterations < fixed.iterations
    assert np.abs(full.points["tip"] - fixed.points["tip"]).max() < 1e-6


@pytest.mark.parametrize("name,tol", [("bend45_dead", 0.01), ("bend45_follower", 0.1)])
def test_three_formulations_agree(name, tol):
    """80 elements: d, i and s converge to the same continuum solution (O(h^2) each).

    Measured: dead tips within 1e-3 m of each other; follower within 0.06 m (s vs i 0.06,
    s vs d 0.03), the discretisation differences at this mesh.
    """
    tips = {f: solve_static(shipped(name, elements=80).with_formulation(f)).points["tip"] for f in "dis"}
    for a in "di":
        assert np.abs(tips[a] - tips["s"]).max() <= tol, (a, tips)


def test_s_and_i_modes_coincide():
    """Same constant-strain kinematics and the same lumped masses: the linearised s- and
    i-beams are the same discrete system, so their frequencies agree to round-off."""
    model = shipped("cantilever_modes", elements=20, nodes_per_element=2)
    fs = modes(model.with_formulation("s"), count=8).frequencies_hz
    fi = modes(model.with_formulation("i"), count=8).frequencies_hz
    assert np.allclose(fs, fi, rtol=1e-7)


def test_gravity_preloaded_modes_converge_to_the_i_beams():
    """With a preload the two differ in how the geometric stiffness is discretised (i: first-order
    transport of the internal forces between midpoint and node frames; s: exact virtual work of the
    nodal loads): the difference is O(h^2) (measured 2.6e-4 at 20 and 6.5e-5 at 40 elements, mode 1)."""
    diffs = []
    for ne in (20, 40):
        model = shipped("pai_upright", elements=ne)
        fs = modes(model.with_formulation("s"), count=3).frequencies_hz
        fi = modes(model.with_formulation("i"), count=3).frequencies_hz
        diffs.append(np.abs(fs / fi - 1).max())
    assert diffs[0] < 1e-3
    assert 3.0 < diffs[0] / diffs[1] < 5.0


def test_classical_no_shear_option_is_close_for_a_slender_bend():
    """gamma_12 = gamma_13 = 0: for the bend (GA L^2 / EI = 6e4) the tip moves by < 1 cm."""
    model = shipped("bend45_dead").with_formulation("s")
    with_shear = solve_static(model, system=SBeam(shear=True).discretize(model), max_iterations=200)
    without = solve_static(model, system=SBeam(shear=False).discretize(model), max_iterations=200)
    assert 0 < np.abs(with_shear.points["tip"] - without.points["tip"]).max() < 0.01


def test_dynamics_is_refused_clearly():
    model = shipped("cantilever_modes", elements=4).with_formulation("s")
    with pytest.raises(InputError, match="formulation"):
        simulate(model, t_end=0.01, dt=0.001)
