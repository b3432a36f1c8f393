"""Consistency tests of the d-beam discretisation (flexflight.beams.dbeam).

Small models are built directly with the dataclasses of flexflight.model: a
45-degree circular bend (radius 100, tangent +y at the root, arc centre
(100, 0, 0)) with a full random SPD section stiffness, centre-of-mass offset,
pretwist, a root clamp and loads of every kind. Every derivative the code claims
to be exact (internal tangent, load stiffness, mass matrix, inertial forces) is
checked against central finite differences at a seeded random state, for 2- and
3-noded elements. The last tests check Newton's quadratic convergence on the
Bathe-Bolourchi bend.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
import scipy.sparse.linalg as spla

from flexflight.analysis.static import solve_static
from flexflight.beams.dbeam import DBeamSystem
from flexflight.model import Load, Member, Model, Section, Support
from flexflight.rotations import exp_so3
from helpers import fd_jacobian

C45, S45 = np.cos(np.pi / 4), np.sin(np.pi / 4)
POINTS = {"root": [0.0, 0.0, 0.0], "tip": [100.0 - 100.0 * C45, 100.0 * S45, 0.0]}
ARC_CENTER = [100.0, 0.0, 0.0]
NODES = [2, 3]

ALL_LOADS = (
    Load(name="pfd", kind="point_force", target="tip", value=[1.0, 2.0, 3.0]),
    Load(name="pff", kind="point_force", target="tip", value=[-2.0, 1.0, 0.5], follower=True),
    Load(name="pmd", kind="point_moment", target="tip", value=[0.5, -1.0, 2.0]),
    Load(name="pmf", kind="point_moment", target="tip", value=[1.5, 0.3, -0.7], follower=True),
    Load(name="dfd", kind="distributed_force", target="bend", value=[0.2, -0.1, 0.3]),
    Load(name="dff", kind="distributed_force", target="bend", value=[-0.3, 0.2, 0.1], follower=True),
    Load(name="dmd", kind="distributed_moment", target="bend", value=[0.1, 0.4, -0.2]),
    Load(name="dmf", kind="distributed_moment", target="bend", value=[-0.2, 0.1, 0.3], follower=True),
)


def _random_spd(rng, n=6):
    a = rng.normal(size=(n, n))
    return a @ a.T + n * np.eye(n)


def bend_model(nodes_per_element, *, elements=3, stiffness=None, loads=ALL_LOADS, gravity=(0.0, 0.0, -9.81),
               twist=0.3, cg_offset=(0.0, 0.1, 0.05), inertia=(0.3, 0.2, 0.15)):
    if stiffness is None:
        stiffness = _random_spd(np.random.default_rng(1234))
    section = Section(name="s", stiffness=stiffness, mass_per_length=1.0, inertia=np.diag(inertia),
                      cg_offset=cg_offset)
    member = Member(name="bend", start="root", end="tip", section="s", elements=elements,
                    nodes_per_element=nodes_per_element, orientation=[0.0, 0.0, 1.0], arc_center=ARC_CENTER,
                    twist=twist, formulation="d")
    return Model(points=POINTS, sections={"s": section}, members=(member,),
                 supports=(Support(name="clamp", point="root", kind="clamped"),), loads=tuple(loads),
                 gravity=gravity)


@functools.lru_cache(maxsize=None)
def system(nodes_per_element) -> DBeamSystem:
    return DBeamSystem(bend_model(nodes_per_element))


def random_state(sys_, seed, scale=0.3):
    return scale * np.random.default_rng(seed).normal(size=sys_.n_dof)


def rel_err(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


# --------------------------------------------------------------------------------------
# the model is what we think it is


@pytest.mark.parametrize("nn", NODES)
def test_reference_geometry(nn):
    s = system(nn)
    n_el = 3
    assert s.n_nodes == n_el * (nn - 1) + 1
    # nodes lie on the arc of radius 100, root and tip are the named points
    np.testing.assert_allclose(np.linalg.norm(s.x0 - ARC_CENTER, axis=1), 100.0, rtol=1e-14)
    pos = s.point_positions(np.zeros(s.n_dof))
    np.testing.assert_allclose(pos["root"], POINTS["root"], atol=1e-12)
    np.testing.assert_allclose(pos["tip"], POINTS["tip"], atol=1e-12)
    assert len(s.free_dofs) == s.n_dof - 6


# --------------------------------------------------------------------------------------
# internal forces


@pytest.mark.parametrize("nn", NODES)
def test_internal_tangent_matches_fd(nn):
    s = system(nn)
    q = random_state(s, 100 + nn)
    f, k = s.internal(q)
    k = k.toarray()
    kfd = fd_jacobian(lambda x: s.internal(x, tangent=False)[0], q)
    assert rel_err(k, kfd) < 1e-6
    # the force returned with and without the tangent is the same
    np.testing.assert_array_equal(s.internal(q, tangent=False)[0], f)


@pytest.mark.parametrize("nn", NODES)
def test_internal_tangent_symmetric(nn):
    s = system(nn)
    for seed in (1, 2):
        k = s.internal(random_state(s, 200 + 10 * nn + seed))[1].toarray()
        assert np.max(np.abs(k - k.T)) <= 1e-12 * np.max(np.abs(k))
    k0 = s.internal(np.zeros(s.n_dof))[1].toarray()
    assert np.max(np.abs(k0 - k0.T)) <= 1e-12 * np.max(np.abs(k0))


@pytest.mark.parametrize("nn", NODES)
def test_internal_force_is_strain_energy_gradient(nn):
    s = system(nn)
    q = random_state(s, 300 + nn)
    f = s.internal(q, tangent=False)[0]
    grad = fd_jacobian(lambda x: np.array([s.strain_energy(x)]), q)[0]
    assert rel_err(f, grad) < 1e-6


# --------------------------------------------------------------------------------------
# external forces


@pytest.mark.parametrize("nn", NODES)
def test_external_load_stiffness_matches_fd(nn):
    s = system(nn)
    q = random_state(s, 400 + nn)
    f, k = s.external(q)
    k = k.toarray()
    kfd = fd_jacobian(lambda x: s.external(x, tangent=False)[0], q)
    assert np.max(np.abs(kfd)) > 0  # follower loads and the cg-offset weight do depend on q
    assert rel_err(k, kfd) < 1e-6
    np.testing.assert_allclose(s.external(q, tangent=False)[0], f, rtol=0, atol=1e-14 * np.max(np.abs(f)))


@pytest.mark.parametrize("nn", NODES)
def test_external_load_scale(nn):
    """load_scale multiplies the applied loads and their stiffness, not gravity."""
    s = system(nn)
    q = random_state(s, 450 + nn)
    f1, k1 = s.external(q)
    f2, k2 = s.external(q, load_scale=2.0)
    sg = DBeamSystem(bend_model(nn, loads=()))  # gravity only
    fg, kg = sg.external(q)
    np.testing.assert_allclose(f2 - fg, 2.0 * (f1 - fg), rtol=1e-12, atol=1e-12 * np.max(np.abs(f1)))
    np.testing.assert_allclose((k2 - kg).toarray(), 2.0 * (k1 - kg).toarray(), rtol=1e-12,
                               atol=1e-12 * np.max(np.abs(k1.toarray())))


@pytest.mark.parametrize("nn", NODES)
def test_external_reference_state_resultants(nn):
    """At q = 0 the generalised loads sum to the applied resultant force (plus weight)."""
    s = system(nn)
    f = s.external(np.zeros(s.n_dof), tangent=False)[0].reshape(-1, 6)
    length = 100.0 * np.pi / 4
    expected = (np.array([1.0, 2.0, 3.0]) + np.array([-2.0, 1.0, 0.5])
                + length * (np.array([0.2, -0.1, 0.3]) + np.array([-0.3, 0.2, 0.1]))
                + length * 1.0 * np.array([0.0, 0.0, -9.81]))
    np.testing.assert_allclose(f[:, :3].sum(axis=0), expected, rtol=1e-12)


# --------------------------------------------------------------------------------------
# strain-free states


@pytest.mark.parametrize("nn", NODES)
def test_reference_state_is_strain_free(nn):
    s = system(nn)
    q = np.zeros(s.n_dof)
    np.testing.assert_allclose(s.strains(q), 0.0, rtol=0, atol=1e-15)
    f = s.internal(q, tangent=False)[0]
    np.testing.assert_allclose(f, 0.0, rtol=0, atol=1e-15 * np.max(np.abs(s.stiffness)))
    assert s.strain_energy(q) == pytest.approx(0.0, abs=1e-25)


@pytest.mark.parametrize("nn", NODES)
@pytest.mark.parametrize("angle", [0.5, 1.5, 2.5, 3.0])
def test_rigid_motion_is_strain_free(nn, angle):
    """Same psi at every node and u_i = (Q - I) x0_i (+ a translation): zero strains and forces."""
    s = system(nn)
    rng = np.random.default_rng(int(1000 * angle) + nn)
    axis = rng.normal(size=3)
    psi = angle * axis / np.linalg.norm(axis)
    rot = exp_so3(psi)
    for translation in (np.zeros(3), rng.normal(size=3) * 5.0):
        q = np.zeros((s.n_nodes, 6))
        q[:, :3] = s.x0 @ (rot - np.eye(3)).T + translation
        q[:, 3:] = psi
        q = q.ravel()
        np.testing.assert_allclose(s.strains(q), 0.0, rtol=0, atol=1e-13)
        f = s.internal(q, tangent=False)[0]
        np.testing.assert_allclose(f, 0.0, rtol=0, atol=1e-12 * np.max(np.abs(s.stiffness)))


# --------------------------------------------------------------------------------------
# inertia


@pytest.mark.parametrize("nn", NODES)
def test_mass_matrix_spd_and_kinetic_energy_hessian(nn):
    s = system(nn)
    rng = np.random.default_rng(500 + nn)
    q = random_state(s, 510 + nn)
    m = s.mass_matrix(q).toarray()
    assert np.max(np.abs(m - m.T)) <= 1e-14 * np.max(np.abs(m))
    free = s.free_dofs
    eig = np.linalg.eigvalsh(m[np.ix_(free, free)])
    assert eig[0] > 1e-8 * eig[-1]
    # Hessian of T(q, v) in v by second differences; T is quadratic in v, so the
    # polarisation identity with unit steps is exact up to round-off
    v0 = rng.normal(size=s.n_dof)
    n = s.n_dof
    t0 = s.kinetic_energy(q, v0)
    eye = np.eye(n)
    ti = np.array([s.kinetic_energy(q, v0 + eye[i]) for i in range(n)])
    hess = np.empty((n, n))
    for i in range(n):
        for j in range(i, n):
            tij = s.kinetic_energy(q, v0 + eye[i] + eye[j])
            hess[i, j] = hess[j, i] = tij - ti[i] - ti[j] + t0
    assert rel_err(m, hess) < 1e-9
    # and T = v.M v / 2
    assert s.kinetic_energy(q, v0) == pytest.approx(0.5 * v0 @ m @ v0, rel=1e-12)


@pytest.mark.parametrize("nn", NODES)
def test_inertial_force_at_rest_is_mass_times_acceleration(nn):
    s = system(nn)
    rng = np.random.default_rng(600 + nn)
    q = random_state(s, 610 + nn)
    a = rng.normal(size=s.n_dof)
    f = s.inertial_force(q, np.zeros(s.n_dof), a)
    np.testing.assert_allclose(f, s.mass_matrix(q) @ a, rtol=0, atol=1e-12 * np.max(np.abs(f)))


@pytest.mark.parametrize("nn", NODES)
def test_inertial_force_is_lagrangian(nn):
    """f_inertial = d/dt (dT/dv) - dT/dq along q(t) = q + t v + t^2 a / 2, by finite differences."""
    s = system(nn)
    rng = np.random.default_rng(700 + nn)
    q = random_state(s, 710 + nn)
    v, a = rng.normal(size=s.n_dof), rng.normal(size=s.n_dof)
    f = s.inertial_force(q, v, a)
    h = 1e-5
    momentum = lambda t: s.mass_matrix(q + t * v + 0.5 * t * t * a) @ (v + t * a)  # noqa: E731  dT/dv
    ddt = (momentum(h) - momentum(-h)) / (2 * h)
    dtdq = fd_jacobian(lambda x: np.array([s.kinetic_energy(x, v)]), q)[0]
    assert rel_err(f, ddt - dtdq) < 1e-6
    # the velocity-dependent (gyroscopic) part alone, with a = 0
    f0 = s.inertial_force(q, v, np.zeros(s.n_dof))
    assert np.max(np.abs(f0)) > 1e-3 * np.max(np.abs(f))
    momentum0 = lambda t: s.mass_matrix(q + t * v) @ v  # noqa: E731
    ddt0 = (momentum0(h) - momentum0(-h)) / (2 * h)
    assert rel_err(f0, ddt0 - dtdq) < 1e-6


@pytest.mark.parametrize("nn", NODES)
def test_inertial_power_balance(nn):
    """v . f_inertial(q, v, a) = dT/dt along q(t) = q + t v + t^2 a / 2 (central FD in t)."""
    s = system(nn)
    rng = np.random.default_rng(800 + nn)
    q = random_state(s, 810 + nn)
    v, a = rng.normal(size=s.n_dof), rng.normal(size=s.n_dof)
    h = 1e-5
    for acc in (a, np.zeros(s.n_dof)):
        energy = lambda t, acc=acc: s.kinetic_energy(q + t * v + 0.5 * t * t * acc, v + t * acc)  # noqa: E731
        power = v @ s.inertial_force(q, v, acc)
        dtdt = (energy(h) - energy(-h)) / (2 * h)
        scale = np.abs(v) @ np.abs(s.inertial_force(q, v, acc))
        assert abs(power - dtdt) < 1e-7 * scale


@pytest.mark.parametrize("nn", NODES)
def test_inertial_derivatives_match_fd(nn):
    """DBeamSystem.inertial (complex-step derivatives in q and v) against central FD."""
    s = system(nn)
    if not hasattr(s, "inertial"):
        pytest.skip("DBeamSystem.inertial not available")
    rng = np.random.default_rng(900 + nn)
    q = random_state(s, 910 + nn)
    v, a = rng.normal(size=s.n_dof), rng.normal(size=s.n_dof)
    f, kq, cv = s.inertial(q, v, a)
    np.testing.assert_allclose(f, s.inertial_force(q, v, a), rtol=0, atol=1e-13 * np.max(np.abs(f)))
    kfd = fd_jacobian(lambda x: s.inertial_force(x, v, a), q)
    cfd = fd_jacobian(lambda x: s.inertial_force(q, x, a), v)
    assert rel_err(kq.toarray(), kfd) < 1e-6
    assert rel_err(cv.toarray(), cfd) < 1e-6


# --------------------------------------------------------------------------------------
# Newton's method on the Bathe-Bolourchi 45-degree bend


def bathe_bend(nodes_per_element=2, elements=20):
    return bend_model(nodes_per_element, elements=elements,
                      stiffness=np.diag([1e7, 5e6, 5e6, 8.333e5, 8.333e5, 8.333e5]),
                      loads=(Load(name="tip", kind="point_force", target="tip", value=[0.0, 0.0, 300.0]),),
                      gravity=(0.0, 0.0, 0.0), twist=0.0, cg_offset=(0.0, 0.0, 0.0),
                      inertia=(1 / 6, 1 / 12, 1 / 12))


@functools.lru_cache(maxsize=None)
def bathe_solution():
    return solve_static(bathe_bend())


def _newton_step(sys_, q, cap=None):
    free = sys_.free_dofs
    fi, ki = sys_.internal(q)
    fe, ke = sys_.external(q)
    r = (fi - fe)[free]
    dq = spla.spsolve((ki - ke).tocsc()[free][:, free], -r)
    if cap is not None:
        step = np.zeros(sys_.n_dof)
        step[free] = dq
        big = np.max(np.linalg.norm(step[sys_.rotation_dofs].reshape(-1, 3), axis=1))
        if big > cap:
            dq = dq * (cap / big)
    out = q.copy()
    out[free] += dq
    return out, np.linalg.norm(r) / 300.0


def test_solve_static_bend_converges():
    res = bathe_solution()
    assert res.converged
    assert res.load_steps == 1
    assert res.iterations <= 20
    hist = res.residual_history[-1]
    assert hist[0] == pytest.approx(1.0)
    assert hist[-1] < 1e-8
    # Simo & Vu-Quoc (1986) tip position (22.33, 58.84, 40.08) m
    np.testing.assert_allclose(res.points["tip"], [22.33, 58.84, 40.08], atol=0.25)


def test_newton_local_quadratic_contraction():
    """One exact-tangent Newton step from q* + e0 d: error and residual contract quadratically."""
    res = bathe_solution()
    s = res.system
    qstar = res.state
    for _ in range(2):
        qstar = _newton_step(s, qstar)[0]
    assert np.linalg.norm(res.state - qstar) <= 1e-10 * np.linalg.norm(qstar)
    d = np.zeros(s.n_dof)
    d[s.free_dofs] = np.random.default_rng(31).normal(size=len(s.free_dofs))
    d /= np.linalg.norm(d)
    e0s, e1s, r0s, r1s = [], [], [], []
    for e0 in (1e-3, 1e-4):
        q0 = qstar + e0 * d
        q1, r0 = _newton_step(s, q0)
        r1 = _newton_step(s, q1)[1]
        e0s.append(e0)
        e1s.append(np.linalg.norm(q1 - qstar))
        r0s.append(r0)
        r1s.append(r1)
    order_e = np.log(e1s[1] / e1s[0]) / np.log(e0s[1] / e0s[0])
    order_r = np.log(r1s[1] / r1s[0]) / np.log(r0s[1] / r0s[0])
    assert order_e >= 1.8, (e0s, e1s)
    assert order_r >= 1.8, (r0s, r1s)


def test_newton_path_converges_quadratically():
    """Along the Newton path from q = 0 (solve_static's update rule, 1 rad rotation cap), the
    error order estimate log(e_{k+1}/e_k) / log(e_k/e_{k-1}) >= 1.8 for the last step before
    round-off."""
    res = bathe_solution()
    s = res.system
    qs = [np.zeros(s.n_dof)]
    for _ in range(len(res.residual_history[-1]) + 1):
        qs.append(_newton_step(s, qs[-1], cap=1.0)[0])
    qstar = qs[-1]
    scale = np.linalg.norm(qstar)
    err = np.array([np.linalg.norm(q - qstar) / scale for q in qs[:-2]])
    # the path is the one solve_static took
    np.testing.assert_allclose(qs[len(res.residual_history[-1]) - 1], res.state, rtol=0, atol=1e-10 * scale)
    ks = [k for k in range(1, len(err) - 1) if 1e-7 <= err[k] <= 1e-2 and err[k + 1] > 1e-14]
    assert ks, err
    k = ks[-1]
    order = np.log(err[k + 1] / err[k]) / np.log(err[k] / err[k - 1])
    assert order >= 1.8, err
