"""Analytic cases: tip moment rolling a cantilever into an arc; Euler-Bernoulli frequencies."""

import numpy as np
import pytest

from flexflight.analysis.static import solve_static
from flexflight.validation import EB_BETA_L, bending_frequencies
from helpers import shipped


def _arc_case(fraction, elements, nodes=2):
    """Tip moment giving `fraction` of a full turn; returns (numerical tip, exact tip, R)."""
    model = shipped("tip_moment_circle", elements=elements, nodes_per_element=nodes)
    sec = next(iter(model.sections.values()))
    ei = sec.stiffness[4, 4]
    length = float(np.linalg.norm(model.points["tip"] - model.points["root"]))
    moment = 2 * np.pi * fraction * ei / length
    model = model.scaled_loads(moment / np.linalg.norm(model.loads[0].value))
    res = solve_static(model)
    radius = ei / moment
    angle = length / radius
    exact = np.array([radius * np.sin(angle), 0.0, radius * (1 - np.cos(angle))])
    return res, exact, radius


@pytest.mark.parametrize("fraction", [0.25, 0.5, 0.75])
def test_tip_moment_gives_circular_arc(fraction):
    # exact: arc of radius EI/M; 2-noded chord error R theta_e^2/24 -> bound 2e-3 R at 40 elements
    res, exact, radius = _arc_case(fraction, 40)
    assert res.converged and res.load_steps == 1
    assert np.linalg.norm(res.points["tip"] - exact) <= 2e-3 * radius


def test_tip_moment_all_nodes_on_circle():
    res, exact, radius = _arc_case(0.5, 40)
    pos = res.system.node_positions(res.state)
    centre = np.array([0.0, 0.0, radius])
    dist = np.linalg.norm(pos - centre, axis=1)
    # each node lies on a circle through the root whose radius differs from R by the chord factor
    assert np.allclose(dist, radius, rtol=2e-3)


def test_tip_moment_convergence_rate_is_second_order():
    errs = []
    hs = np.array([10, 20, 40, 80])
    for ne in hs:
        res, exact, radius = _arc_case(0.5, int(ne))
        errs.append(np.linalg.norm(res.points["tip"] - exact) / radius)
    slope = np.polyfit(np.log(1.0 / hs), np.log(errs), 1)[0]
    assert 1.9 < slope < 2.1, slope


def _eb_reference(model):
    sec = next(iter(model.sections.values()))
    length = float(np.linalg.norm(model.points["tip"] - model.points["root"]))
    return np.array(EB_BETA_L) ** 2 * np.sqrt(sec.stiffness[4, 4] / (sec.mass_per_length * length**4)) / (2 * np.pi)


@pytest.mark.parametrize("nodes,order", [(2, 2.0), (3, 4.0)])
def test_cantilever_frequency_convergence_order(nodes, order):
    # 2-noded (linear, reduced integration) elements: eigenvalue error O(h^2);
    # 3-noded (quadratic): O(h^4). Fit slope of log error vs log h for modes 1-4.
    # meshes kept well above the floor set by shear and rotary inertia (2.6e-7 ... 7.9e-6, modes 1-4)
    meshes = [4, 6, 8, 12] if nodes == 3 else [8, 16, 32, 64]
    errs = []
    for ne in meshes:
        model = shipped("cantilever_modes", elements=ne, nodes_per_element=nodes)
        ref = _eb_reference(model)
        f = bending_frequencies(model, 4, plane_axis=2)
        errs.append(np.abs(f / ref - 1))
    errs = np.array(errs)
    for mode in range(4):
        e = errs[:, mode]
        # use the asymptotic range: drop the coarsest mesh for the higher modes
        sel = slice(1, None) if mode >= 2 else slice(None)
        slope = np.polyfit(np.log(1.0 / np.array(meshes)[sel]), np.log(e[sel]), 1)[0]
        assert abs(slope - order) < 0.35, (mode, slope, e)


def test_shipped_cantilever_frequencies_within_1e4():
    model = shipped("cantilever_modes")
    f = bending_frequencies(model, 4, plane_axis=2)
    assert np.all(np.abs(f / _eb_reference(model) - 1) < 1e-4)


@pytest.mark.parametrize("elements", [8, 80, 320])
def test_stiff_cantilever_small_tip_load_linear_limit(elements):
    """Tip deflection under a small tip force: P L^3 / (3 EI) (shear adds P L / GA = 1e-10 m).

    A badly conditioned case (EA L_e^2 / EI up to 1e7 x n^-2): the residual's round-off floor lies
    far above 1e-10 of the load, so convergence is judged on the Newton update. Two-noded
    elements with one-point integration under-estimate the tip deflection by 1/(4 n^2)
    relative; the geometric nonlinearity at 3e-4 rad is ~1e-7.
    """
    import dataclasses

    from flexflight.model import Load

    model = shipped("cantilever_modes", elements=elements, nodes_per_element=2, formulation="d")
    ei = model.sections["strip"].stiffness[4, 4]
    force = 0.1
    model = dataclasses.replace(model, loads=(Load(name="p", kind="point_force", target="tip", value=[0, 0, force]),))
    res = solve_static(model)
    exact = force / (3 * ei)
    assert res.converged and res.load_steps == 1 and res.iterations <= 6
    assert res.points["tip"][2] == pytest.approx(exact * (1 - 1 / (4 * elements**2)), rel=2e-6)
