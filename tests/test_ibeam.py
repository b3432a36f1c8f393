"""Consistency and validation tests of the intrinsic beams (flexflight.beams.ibeam).

Models are built with the dataclasses of flexflight.model (as in
test_dbeam_tangents.py) or loaded from the shipped validation files with
``formulation = "i"``:

* the 45-degree circular bend (radius 100, root tangent +y, arc centre (100, 0, 0))
  with a random SPD section stiffness, a centre-of-mass offset, pretwist, a root
  clamp, loads of every kind (point / distributed, force / moment, dead /
  follower) and gravity; 2- and 3-noded elements (3 is split into two i-elements);
* a tree: root -> a straight, and from a one member forward to b and one member
  defined c -> a (pointing toward the root: reversed elements and master-slave
  rotations at the junction), with dead loads and gravity at the far ends.

Checked: the exact Jacobian of the right-hand side against central differences
(and that the dead-load part matters), the output equation (kinematics), static
benchmarks (bend, full circle), d/i agreement, energy conservation of the
implicit mid-point rule, a moving support, modes and the linear state space.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest
import scipy.sparse.linalg as spla

from flexflight.analysis.dynamics import simulate
from flexflight.analysis.linearize import linearize
from flexflight.analysis.modes import modes
from flexflight.analysis.static import solve_static
from flexflight.beams.ibeam import IBeam, IBeamSystem
from flexflight.model import HarmonicMotion, Load, Member, Model, Section, Support
from flexflight.rotations import exp_so3, tangent
from helpers import fd_jacobian, shipped
from test_dbeam_tangents import ALL_LOADS, ARC_CENTER, POINTS

ARC_POINTS = POINTS
NODES = [2, 3]

SIMO_VU_QUOC = np.array([22.33, 58.84, 40.08])
PAPER_IBEAM = np.array([22.25, 58.79, 40.17])  # paper Table 1, intrinsic element, 20 elements
EB_BETA_L = np.array([1.8751040687, 4.6940911330, 7.8547574382, 10.9955407349])
GREENHILL = 7.8373

ARC_LOADS = ALL_LOADS  # every load kind on the bend (shared with the d-beam tangent tests)
GRAVITY = (0.0, 0.0, -9.81)


# --------------------------------------------------------------------------------------
# helpers


def _random_spd(rng, n=6):
    a = rng.normal(size=(n, n))
    return a @ a.T + n * np.eye(n)


def _section(rng, *, cg=(0.0, 0.1, 0.05), mass=1.0, inertia_cg=(0.3, 0.2, 0.15), stiffness=None):
    """Section with a random SPD stiffness; inertia about the reference line includes the cg offset
    (parallel axes), so the sectional mass matrix is positive definite."""
    xi = np.array(cg, float)
    inertia = np.diag(inertia_cg) + mass * (xi @ xi * np.eye(3) - np.outer(xi, xi))
    return Section(name="s", stiffness=_random_spd(rng) if stiffness is None else stiffness,
                   mass_per_length=mass, inertia=inertia, cg_offset=xi)


def arc_model(nodes_per_element, *, elements=3, loads=ARC_LOADS, gravity=GRAVITY, twist=0.3):
    section = _section(np.random.default_rng(1234))
    member = Member(name="bend", start="root", end="tip", section="s", elements=elements,
                    nodes_per_element=nodes_per_element, orientation=[0.0, 0.0, 1.0], arc_center=ARC_CENTER,
                    twist=twist, formulation="i")
    return Model(points=ARC_POINTS, sections={"s": section}, members=(member,),
                 supports=(Support(name="clamp", point="root", kind="clamped"),), loads=tuple(loads),
                 gravity=gravity)


TREE_POINTS = {"root": [0.0, 0.0, 0.0], "a": [3.0, 0.0, 0.0], "b": [4.0, 2.0, 0.5], "c": [3.5, -1.0, 2.0]}
TREE_LOADS = (
    Load(name="pb", kind="point_force", target="b", value=[1.0, -2.0, 3.0]),
    Load(name="mb", kind="point_moment", target="b", value=[-0.4, 0.3, 0.2]),
    Load(name="pc", kind="point_force", target="c", value=[-1.0, 0.5, 2.0]),
    Load(name="mc", kind="point_moment", target="c", value=[0.5, 0.2, -1.0]),
    Load(name="fb", kind="point_force", target="b", value=[0.3, 0.2, 0.1], follower=True),
    Load(name="dback", kind="distributed_force", target="back", value=[0.1, 0.2, -0.3]),
)


def tree_model(loads=TREE_LOADS, gravity=GRAVITY):
    """root -> a (straight trunk); a -> b forward; c -> a defined toward the root (reversed)."""
    section = _section(np.random.default_rng(77), cg=(0.0, 0.1, -0.05), mass=1.3)
    members = (
        Member(name="trunk", start="root", end="a", section="s", elements=3, orientation=[0.0, 0.0, 1.0],
               twist=0.2, formulation="i"),
        Member(name="fwd", start="a", end="b", section="s", elements=2, orientation=[0.0, 0.0, 1.0],
               twist=-0.3, formulation="i"),
        Member(name="back", start="c", end="a", section="s", elements=3, orientation=[1.0, 0.0, 0.0],
               twist=0.4, formulation="i"),
    )
    return Model(points=TREE_POINTS, sections={"s": section}, members=members,
                 supports=(Support(name="clamp", point="root", kind="clamped"),), loads=tuple(loads),
                 gravity=gravity)


def twisted_straight_model():
    section = _section(np.random.default_rng(5))
    member = Member(name="beam", start="root", end="tip", section="s", elements=5, orientation=[0.3, 1.0, 0.2],
                    twist=1.1, formulation="i")
    return Model(points={"root": [0.0, 0.0, 0.0], "tip": [2.0, -1.0, 1.5]}, sections={"s": section},
                 members=(member,), supports=(Support(name="clamp", point="root", kind="clamped"),))


def no_dead(model):
    """The same model without dead loads and gravity (follower loads kept)."""
    return dataclasses.replace(model, loads=tuple(l for l in model.loads if l.follower), gravity=[0.0, 0.0, 0.0])


@functools.lru_cache(maxsize=None)
def arc_system(nn, dead_load_jacobian=True):
    return IBeamSystem(arc_model(nn), dead_load_jacobian=dead_load_jacobian)


@functools.lru_cache(maxsize=None)
def tree_system(dead_load_jacobian=True):
    return IBeamSystem(tree_model(), dead_load_jacobian=dead_load_jacobian)


def random_state(sys_, seed, *, velocity=1.0, rate=0.1, strain=0.01):
    """Velocities ~ 1 m/s, angular velocities ~ 0.1 rad/s, forces = stiffness x strains ~ 1 %."""
    rng = np.random.default_rng(seed)
    x = np.zeros(sys_.n_state)
    v = x[: sys_.n_v].reshape(-1, 6)
    v[:, :3] = velocity * rng.normal(size=(len(v), 3))
    v[:, 3:] = rate * rng.normal(size=(len(v), 3))
    eps = strain * rng.normal(size=(sys_.n_elements, 6))
    x[sys_.n_v:] = np.linalg.solve(sys_.compliance, eps[..., None])[..., 0].ravel()
    return x


def rel_err(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def _rhs(sys_, **kw):
    return lambda y: sys_.rhs(y, 0.0, jacobian=False, **kw)[0]


# --------------------------------------------------------------------------------------
# 0. the models are what we think they are


@pytest.mark.parametrize("nn", NODES)
def test_arc_layout(nn):
    s = arc_system(nn)
    assert s.n_elements == 3 * (nn - 1)  # higher-order elements are split into two-noded i-elements
    assert s.n_nodes == s.n_elements + 1
    assert s.n_state == 6 * (s.n_nodes - 1) + 6 * s.n_elements
    np.testing.assert_allclose(np.linalg.norm(s.x0 - ARC_CENTER, axis=1), 100.0, rtol=1e-14)
    np.testing.assert_allclose(s.ds.sum(), 100.0 * np.pi / 4, rtol=1e-14)
    # untwisted circular arcs have reference tangent e1; with pretwist the element frames no longer
    # turn about a fixed axis and t0 differs slightly (measured 2e-3), chord reproduced exactly
    e1 = np.tile([1.0, 0.0, 0.0], (s.n_elements, 1))
    np.testing.assert_allclose(IBeamSystem(arc_model(nn, twist=0.0)).t0, e1, atol=1e-12)
    assert np.abs(s.t0 - e1).max() < 1e-2
    assert np.all(np.linalg.norm(s.k0, axis=1) > 0.9 / 100)
    # lumped nodal mass matrices are symmetric positive definite (E is)
    assert np.all(np.linalg.eigvalsh(s.node_mass[s.free_nodes]) > 0)
    assert np.all(np.linalg.eigvalsh(s.compliance) > 0)


def test_tree_layout():
    s = tree_system()
    nodes = s.mesh.point_nodes
    # the reversed member's elements run toward the root: negative direction sign
    assert np.sum(s.elem_sign < 0) == 3 and np.sum(s.elem_sign > 0) == 5
    # junction a: one master element (the trunk's last), the others see it through constant rotations
    a = nodes["a"]
    at_a = np.nonzero((s.connectivity == a).any(axis=1))[0]
    assert len(at_a) == 3
    assert s.parent_node[nodes["b"]] >= 0 and s.parent_node[nodes["c"]] >= 0
    for e in at_a:
        rot = s.rot_a[e] if s.connectivity[e, 0] == a else s.rot_b[e]
        np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-14)
    assert np.abs(s.rot_b[at_a[0]] - np.eye(3)).max() < 1e-14  # master: the trunk's own frame


# --------------------------------------------------------------------------------------
# 1. Jacobian of the right-hand side


@pytest.mark.parametrize("nn", NODES)
def test_arc_jacobian_matches_fd(nn):
    s = arc_system(nn)
    x = random_state(s, 100 + nn)
    r, jac = s.rhs(x, 0.0)
    jfd = fd_jacobian(_rhs(s), x)
    err = rel_err(jac.toarray(), jfd)
    print(f"\narc nn={nn}: Jacobian rel. error vs FD {err:.2e}")
    assert err < 1e-6
    np.testing.assert_array_equal(s.rhs(x, 0.0, jacobian=False)[0], r)


@pytest.mark.parametrize("nn", NODES)
@pytest.mark.parametrize("include_inertia,load_scale", [(False, 1.0), (True, 0.4), (False, 0.0)])
def test_arc_jacobian_options_match_fd(nn, include_inertia, load_scale):
    s = arc_system(nn)
    x = random_state(s, 150 + nn)
    _, jac = s.rhs(x, 0.0, include_inertia=include_inertia, load_scale=load_scale)
    jfd = fd_jacobian(_rhs(s, include_inertia=include_inertia, load_scale=load_scale), x)
    assert rel_err(jac.toarray(), jfd) < 1e-6


def test_tree_jacobian_matches_fd():
    s = tree_system()
    x = random_state(s, 200)
    _, jac = s.rhs(x, 0.0)
    jfd = fd_jacobian(_rhs(s), x)
    err = rel_err(jac.toarray(), jfd)
    print(f"\ntree: Jacobian rel. error vs FD {err:.2e}")
    assert err < 1e-6


def _dead_load_part(model, sys_full, x):
    """FD Jacobian of the dead-load and gravity terms alone: rhs(model) - rhs(model without them)."""
    s_nd = IBeamSystem(no_dead(model))
    return fd_jacobian(lambda y: sys_full.rhs(y, 0.0, jacobian=False)[0] - s_nd.rhs(y, 0.0, jacobian=False)[0], x)


@pytest.mark.parametrize("case", ["arc2", "arc3", "tree"])
def test_dead_load_jacobian_part(case):
    """With dead_load_jacobian=False the Jacobian misses exactly the dead-load part, and that part matters."""
    if case == "tree":
        model, full, part = tree_model(), tree_system(True), tree_system(False)
    else:
        nn = int(case[-1])
        model, full, part = arc_model(nn), arc_system(nn, True), arc_system(nn, False)
    x = random_state(full, 300 + len(case))
    r1, j1 = full.rhs(x, 0.0)
    r0, j0 = part.rhs(x, 0.0)
    np.testing.assert_array_equal(r0, r1)  # the residual itself is the same
    jfd = fd_jacobian(_rhs(full), x)
    dead = _dead_load_part(model, full, x)
    # the dead loads depend on the orientations, i.e. on the forces only, never on velocities
    assert np.max(np.abs(dead[:, : full.n_v])) <= 1e-8 * np.max(np.abs(dead))
    err_without = rel_err(j0.toarray(), jfd)
    print(f"\n{case}: without dead-load Jacobian rel. error vs FD {err_without:.2e}")
    assert err_without > 1e-2  # disabled, the Jacobian does not match: the part matters
    assert rel_err(jfd - j0.toarray(), dead) < 1e-6  # ... and the mismatch is exactly the dead-load part
    assert rel_err((j1 - j0).toarray(), dead) < 1e-6


@pytest.mark.parametrize("case", ["arc2", "arc3", "tree"])
def test_unloaded_power_balance(case):
    """No loads, clamped root: the energy's rate sum_i v_i . r_v,i + sum_e ds_e f_e . r_f,e vanishes exactly
    (stiffness terms cancel in pairs, gyroscopic ones vanish), so energy() is an invariant of the
    semi-discrete system. (E holds the compliance per unit length: the element rows carry a weight ds.)"""
    model = tree_model(loads=(), gravity=(0, 0, 0)) if case == "tree" else arc_model(int(case[-1]), loads=(),
                                                                                       gravity=(0, 0, 0))
    s = IBeamSystem(model)
    weight = np.concatenate([np.ones(s.n_v), np.repeat(s.ds, 6)])
    for seed in (1, 2, 3):
        x = random_state(s, 400 + seed, velocity=3.0, rate=1.0, strain=0.05)
        r, _ = s.rhs(x, 0.0, jacobian=False)
        assert abs(x @ (weight * r)) <= 1e-13 * np.abs(x) @ np.abs(weight * r)
        assert s.energy(x) == pytest.approx(0.5 * x @ (weight * (s.E @ x)), rel=1e-13)


# --------------------------------------------------------------------------------------
# 2. kinematics (the output equation)


def _kin_cases():
    return {"arc2": IBeamSystem(arc_model(2)), "arc3": IBeamSystem(arc_model(3)),
            "twisted": IBeamSystem(twisted_straight_model()), "tree": IBeamSystem(tree_model())}


@pytest.mark.parametrize("case", ["arc2", "arc3", "twisted", "tree"])
def test_kinematics_at_zero_is_reference_mesh(case):
    s = _kin_cases()[case]
    frames, pos = s.kinematics(np.zeros(s.n_state))
    np.testing.assert_allclose(pos, s.x0, rtol=0, atol=1e-10)
    np.testing.assert_allclose(frames, s.node_frame0, rtol=0, atol=1e-10)
    # master frames are proper rotations; named points are where the model puts them
    np.testing.assert_allclose(s.node_frame0 @ np.swapaxes(s.node_frame0, -1, -2),
                               np.broadcast_to(np.eye(3), frames.shape), atol=1e-13)
    np.testing.assert_allclose(np.linalg.det(s.node_frame0), 1.0, atol=1e-13)
    for name, p in s.point_positions(np.zeros(s.n_state)).items():
        np.testing.assert_allclose(p, s.model.points[name], atol=1e-10)


@pytest.mark.parametrize("case", ["arc2", "arc3", "twisted", "tree"])
def test_kinematics_integrates_strains_along_every_element(case):
    """At a random strained state, across every element (forward or reversed):
    Lambda_b = Lambda_a exp((k + kappa) ds) and X_b - X_a = Lambda_a ds T((k + kappa) ds) (t + gamma)
    (paper Eq. 8 and 12), with Lambda the element's frames recovered at its end nodes. (The arc of two
    elements turns each by more than 1 rad: the coefficients' closed forms; the others their series.)"""
    s = _kin_cases()[case]
    x = random_state(s, 500, strain=0.03)
    frames, pos = s.kinematics(x)
    eps = s.strains(x)
    conn = s.connectivity
    la = frames[conn[:, 0]] @ s.rot_a
    lb = frames[conn[:, 1]] @ s.rot_b
    psi = (s.k0 + eps[:, 3:]) * s.ds[:, None]
    np.testing.assert_allclose(lb, la @ exp_so3(psi), atol=1e-12)
    chord = np.einsum("eij,ej->ei", la @ (s.ds[:, None, None] * tangent(psi)), s.t0 + eps[:, :3])
    np.testing.assert_allclose(pos[conn[:, 1]] - pos[conn[:, 0]], chord, atol=1e-12 * np.abs(s.x0).max())
    np.testing.assert_allclose(pos[s.root], s.x0[s.root], atol=0)


@pytest.mark.parametrize("fraction", [0.5, 0.75, 1.0])
def test_tip_moment_rolls_beam_into_circle(fraction):
    """Tip moment M about -y: a circle of radius R = EI/M; i-beams have no 2 pi limit (full circle).

    Constant moment means constant strains, and the output equation integrates constant strains
    exactly (H0, H1): the error is round-off (measured ~2e-15 R for all three, one iteration),
    far inside the 2e-3 R tolerance used for the d-beam.
    """
    base = shipped("tip_moment_circle").with_formulation("i")
    ei = base.sections["strip"].stiffness[4, 4]
    length = float(np.linalg.norm(base.points["tip"] - base.points["root"]))
    moment = 2 * np.pi * fraction * ei / length
    radius = ei / moment
    model = dataclasses.replace(base, loads=(Load(name="tip", kind="point_moment", target="tip",
                                                  value=[0.0, -moment, 0.0]),))
    res = solve_static(model)
    assert res.converged and res.load_steps == 1
    angle = length / radius
    exact = np.array([radius * np.sin(angle), 0.0, radius * (1 - np.cos(angle))])
    tip = res.points["tip"]
    err = np.linalg.norm(tip - exact) / radius
    print(f"\nfraction {fraction}: tip {tip}, exact {exact}, error {err:.1e} R, {res.iterations} iterations")
    assert err < 2e-3
    assert err < 1e-9
    pos = res.system.node_positions(res.state)
    np.testing.assert_allclose(np.linalg.norm(pos - [0.0, 0.0, radius], axis=1), radius, rtol=1e-9)
    if fraction == 1.0:
        np.testing.assert_allclose(tip, model.points["root"], atol=2e-3 * radius)
        frames, _ = res.system.kinematics(res.state)
        np.testing.assert_allclose(frames[res.system.mesh.point_nodes["tip"]], np.eye(3), atol=1e-9)


# --------------------------------------------------------------------------------------
# 3. statics


@functools.lru_cache(maxsize=None)
def bend_dead():
    return solve_static(shipped("bend45_dead").with_formulation("i"))


def test_bend45_dead_tip():
    """20 elements, one load step. Measured tip (22.2505, 58.7892, 40.1691): within 0.001 m of the
    paper's i-beam (22.25, 58.79, 40.17) and 0.09 m of Simo & Vu-Quoc (22.33, 58.84, 40.08)."""
    res = bend_dead()
    tip = res.points["tip"]
    print(f"\nbend45_dead i: tip {tip}, {res.iterations} iterations, {res.load_steps} load step(s)")
    assert res.converged and res.load_steps == 1
    assert np.all(np.abs(tip - SIMO_VU_QUOC) <= 0.4)
    assert np.all(np.abs(tip - PAPER_IBEAM) <= 0.02)


def test_bend45_follower_paper_convergence():
    """Paper Sec. IV.A: 8 i-elements, no load steps, <= 8 iterations to a relative residual < 1e-8.
    Measured: 8 iterations, final residual 3.6e-15."""
    res = solve_static(shipped("bend45_follower").with_formulation("i"))
    hist = res.residual_history[-1]
    print(f"\nbend45_follower i: tip {res.points['tip']}, {res.iterations} iterations, residuals {hist}")
    assert res.converged and res.load_steps == 1
    assert res.iterations <= 8
    assert hist[-1] < 1e-8


def _plain_newton(system, tol=1e-10, max_iterations=300):
    """Newton (or chord, without the dead-load part) on static_residual at the full load, no safeguards."""
    q = system.initial_state()
    scale = None
    for it in range(max_iterations + 1):
        r, jac, dr, _ = system.static_residual(q, 1.0)
        scale = max(np.linalg.norm(dr), np.linalg.norm(r)) if scale is None else scale
        if np.linalg.norm(r) <= tol * scale:
            return q, it
        q = q.copy()
        q[system.free_dofs] += spla.spsolve(jac, -r)
    raise AssertionError("no convergence")


def test_dead_load_jacobian_saves_iterations():
    """The paper's i-beam omitted the dead-load derivatives (36 iterations there, no steps).

    Measured, one load step each: 5 Newton iterations with the full Jacobian, 84 without the
    dead-load part (a linearly convergent iteration, rate 0.76 at the solution), same tip.
    The same count comes out of plain, unsafeguarded Newton on the residual.
    """
    model = shipped("bend45_dead").with_formulation("i")
    full = solve_static(model, system=IBeam().discretize(model), max_iterations=200)
    without = solve_static(model, system=IBeam(dead_load_jacobian=False).discretize(model), max_iterations=200)
    print(f"\nbend45_dead Newton iterations: full Jacobian {full.iterations}, without dead-load part "
          f"{without.iterations}")
    assert full.load_steps == without.load_steps == 1
    assert full.iterations <= 6 < 40 < without.iterations
    q_plain, it_plain = _plain_newton(IBeam().discretize(model))
    assert it_plain == full.iterations
    np.testing.assert_allclose(without.points["tip"], full.points["tip"], rtol=0, atol=1e-8)


# --------------------------------------------------------------------------------------
# 4. d- and i-beams converge to the same continuum solution


@pytest.mark.parametrize("name,tol", [("bend45_dead", 0.1), ("bend45_follower", 0.1)])
def test_d_and_i_beams_agree(name, tol):
    """80 elements each. Measured tip differences (norm): dead 4.0e-4 m, follower 0.064 m.

    The follower difference is discretisation: with 20/40/80/160 elements both converge at
    O(h^2) and their Richardson extrapolations agree to 1e-4 m ((-16.076, 36.414, -1.200) m).
    """
    tips = {f: solve_static(shipped(name, elements=80).with_formulation(f)).points["tip"] for f in "di"}
    diff = np.linalg.norm(tips["d"] - tips["i"])
    print(f"\n{name}: d tip {tips['d']}, i tip {tips['i']}, |difference| {diff:.2e} m")
    assert np.all(np.abs(tips["d"] - tips["i"]) <= tol)


# --------------------------------------------------------------------------------------
# 5. dynamics


def _dynamic_cantilever(elements=4):
    """The shipped 1 m cantilever (EI 100) with a random SPD stiffness about moderate axial/shear
    stiffness (1e5), a cg offset and consistent rotary inertia."""
    model = shipped("cantilever_modes", elements=elements, nodes_per_element=2).with_formulation("i")
    rng = np.random.default_rng(11)
    d = np.sqrt([1e5, 1e5, 1e5, 100.0, 100.0, 400.0])
    a = 0.1 * rng.normal(size=(6, 6))
    stiffness = d[:, None] * (np.eye(6) + a @ a.T) * d[None, :]
    sec = _section(rng, cg=(0.0, 0.02, -0.01), mass=1.0, inertia_cg=(2e-4, 1e-4, 1e-4), stiffness=stiffness)
    sec = dataclasses.replace(sec, name="strip")
    return dataclasses.replace(model, sections={"strip": sec})


def test_implicit_midpoint_conserves_energy():
    """Free vibration from random velocities (no loads, clamped): drift < 1e-6 over 1000 steps.
    Measured 4.2e-11 (the Newton tolerance level)."""
    model = _dynamic_cantilever()
    s = IBeamSystem(model)
    f1 = modes(model, count=1, system=s).frequencies_hz[0]
    dt = 1.0 / f1 / 40
    x0 = random_state(s, 600, velocity=0.3, rate=0.3, strain=0.0)
    hist = simulate(model, t_end=1000 * dt, dt=dt, q0=x0, tol=1e-12, system=s)
    assert len(hist.t) == 1001
    e = np.array([s.energy(x) for x in hist.q])
    ke = np.array([0.5 * x[: s.n_v] @ (s.E[: s.n_v, : s.n_v] @ x[: s.n_v]) for x in hist.q])
    drift = np.abs(e - e[0]).max() / e[0]
    print(f"\nenergy drift over 1000 steps: {drift:.2e}; min kinetic fraction {ke.min() / e[0]:.2f}; "
          f"max Newton iterations {hist.iterations.max()}")
    assert ke.min() < 0.5 * e[0]  # energy really moves between kinetic and strain energy
    assert drift < 1e-6


def _moving_base(motion, elements=4):
    base = _dynamic_cantilever(elements)
    base = dataclasses.replace(base, sections={"strip": dataclasses.replace(
        base.sections["strip"], stiffness=np.diag([1e5, 1e5, 1e5, 100.0, 100.0, 400.0]))})
    f1 = modes(base, count=1).frequencies_hz[0]
    motion = motion(f1)
    sup = Support(name="base", point="root", kind="prescribed", motion=motion)
    return dataclasses.replace(base, supports=(sup,)), motion


def test_slow_base_translation_is_followed_rigidly():
    """Base heave at 0.05 f1 (as tests/test_dynamics.py for d-beams). x = 0 is rest in the moving
    frame; the root's velocity at t = 0 is the base velocity, so the nodes start with it too
    (straight beam, frames aligned: V of every node = root V). Measured: tip lags the base by
    0.39 % of the amplitude (0.4 % expected), tip V3 follows the base velocity within 1 %;
    starting from x = 0 instead gives 7.7 %."""
    amp = 0.05
    model, motion = _moving_base(lambda f1: HarmonicMotion(frequency_hz=0.05 * f1,
                                                           translation_amplitude=[0.0, 0.0, amp]))
    s = IBeamSystem(model)
    v_root = s.root_velocity(0.0)[0]
    w = 2 * np.pi * motion.frequency_hz
    np.testing.assert_allclose(v_root, [0, 0, amp * w, 0, 0, 0], atol=1e-15)
    x0 = np.zeros(s.n_state)
    x0[: s.n_v] = np.tile(v_root, len(s.free_nodes))
    period = 1 / motion.frequency_hz
    hist = simulate(model, t_end=0.5 * period, dt=period / 80, q0=x0, system=s, tol=1e-10)
    base_z = amp * np.sin(w * hist.t)
    rel = hist.point_history("tip")[:, 2] - base_z
    tip_slot = s.node_slot[s.mesh.point_nodes["tip"]]
    v_tip = hist.q[:, 6 * tip_slot: 6 * tip_slot + 6]
    v_err = np.abs(v_tip[:, 2] - amp * w * np.cos(w * hist.t)).max() / (amp * w)
    print(f"\nbase heave: tip lag {np.abs(rel).max() / amp:.2e} A, tip velocity error {v_err:.2e}")
    assert np.abs(rel).max() < 0.02 * amp
    assert v_err < 0.02
    assert np.abs(hist.point_history("root")[:, 2] - base_z).max() < 1e-12


def test_slow_base_rotation_rotates_stiff_beam_rigidly():
    """Base yaw 0.3 rad at 0.02 f1: nodes start with V = Omega x X, Omega = root Omega. Measured 1.1e-4 theta."""
    theta = 0.3
    model, motion = _moving_base(lambda f1: HarmonicMotion(frequency_hz=0.02 * f1,
                                                           rotation_amplitude=[0.0, 0.0, theta]))
    s = IBeamSystem(model)
    v_root = s.root_velocity(0.0)[0]
    x0 = np.zeros(s.n_state)
    v = x0[: s.n_v].reshape(-1, 6)
    v[:, 3:] = v_root[3:]
    v[:, :3] = np.cross(v_root[3:], s.x0[s.free_nodes])
    period = 1 / motion.frequency_hz
    hist = simulate(model, t_end=0.25 * period, dt=period / 100, q0=x0, system=s, tol=1e-10)
    ang = theta * np.sin(2 * np.pi * motion.frequency_hz * hist.t)
    rigid = np.stack([np.cos(ang), np.sin(ang), 0 * ang], axis=1)
    assert np.abs(hist.point_history("tip") - rigid).max() < 0.01 * theta


# --------------------------------------------------------------------------------------
# 6. modes


def _xz_bending(res, count=4):
    """Frequencies of the modes whose translational velocity is along local x3 = global z (V3)."""
    nv = res.system.n_v
    v = np.abs(res.shapes[:nv]).reshape(-1, 6, res.shapes.shape[1]) ** 2
    frac = v[:, 2].sum(axis=0) / v[:, :3].sum(axis=(0, 1))
    f = res.frequencies_hz[frac > 0.99]
    assert len(f) >= count
    return f[:count]


def test_cantilever_frequencies_converge_at_second_order():
    """Modes 1-4 (x-z bending, EI2) vs Euler-Bernoulli. Measured errors at 80 elements
    -4.2e-5, -4.0e-5, 9.0e-5, 3.5e-4; fitted slopes 2.00, 1.95, 2.11, 2.12."""
    meshes = (10, 20, 40, 80)
    errs = []
    for n in meshes:
        model = shipped("cantilever_modes", elements=n, nodes_per_element=2).with_formulation("i")
        sec = model.sections["strip"]
        ref = EB_BETA_L**2 * np.sqrt(sec.stiffness[4, 4] / sec.mass_per_length) / (2 * np.pi)
        f = _xz_bending(modes(model, count=12))
        errs.append(np.abs(f / ref - 1))
    errs = np.array(errs)
    slopes = [np.polyfit(np.log(1.0 / np.array(meshes)), np.log(errs[:, k]), 1)[0] for k in range(4)]
    print(f"\nfrequency errors (rows: 10, 20, 40, 80 elements):\n{errs}\nslopes {np.round(slopes, 3)}")
    assert np.all(np.abs(np.array(slopes) - 2) < 0.3)
    assert np.all(errs[-1] < 5e-4)


def test_modes_agree_with_state_space_eigenvalues():
    """omega from the reduced problem (Eq. 32) = Im(eig(A)) of the first-order state space (Eq. 34).
    Measured 3.5e-9 relative."""
    model = shipped("cantilever_modes", elements=10, nodes_per_element=2).with_formulation("i")
    res = modes(model, count=10)
    ev = np.linalg.eigvals(linearize(model).A)
    assert np.abs(ev.real).max() <= 1e-6 * np.abs(ev).max()  # undamped: imaginary spectrum
    f = np.sort(ev.imag[ev.imag > 0])[:10] / (2 * np.pi)
    err = np.abs(f / res.frequencies_hz - 1).max()
    print(f"\nmodes vs eig(A): {err:.1e}")
    assert err < 1e-6


def _unloaded_and_preloaded():
    model = shipped("cantilever_modes", elements=10, nodes_per_element=2).with_formulation("i")
    return model, dataclasses.replace(model, gravity=[300.0, 0.0, 300.0])  # hanging, sagging sideways


def _first_order_residual(res):
    """|J phi - lambda E phi| / |lambda E phi| of the full-state shapes, lambda = i omega."""
    s = res.system
    _, jac = s.rhs(res.equilibrium, 0.0)
    out = []
    for k in range(res.shapes.shape[1]):
        phi = res.shapes[:, k]
        lam = 1j * np.sqrt(complex(res.eigenvalues[k]))
        ephi = s.E @ phi
        out.append(np.linalg.norm(jac @ phi - lam * ephi) / np.linalg.norm(lam * ephi))
    return np.array(out)


def test_mode_shapes_solve_first_order_problem_unloaded():
    """Velocity and force parts of the expanded shapes (Eq. 33) satisfy J phi = i omega E phi. Measured 2e-8."""
    res = modes(_unloaded_and_preloaded()[0], count=4)
    assert np.all(_first_order_residual(res) < 1e-6)


def test_mode_shapes_solve_first_order_problem_preloaded():
    """Measured 1.5e5, 0.20, 1.7e4, 0.039; with J at the equilibrium: <= 7.5e-7."""
    res = modes(_unloaded_and_preloaded()[1], count=4)
    assert res.preloaded
    assert np.all(_first_order_residual(res) < 1e-5)


def test_greenhill_self_weight_buckling():
    """Standing cantilever (24 elements) under its own weight: the lowest omega^2 crosses zero at
    q L^3 / EI = 7.8373 (as tests/test_modes.py for d-beams). Needs the dead-load Jacobian (without
    it omega^2 stays positive, ~1.6e3 at 1.1 x critical). Measured 7.840 (+0.04 %)."""
    model = shipped("cantilever_modes", elements=24, nodes_per_element=2).with_formulation("i")
    sec = model.sections["strip"]
    ei, m, length = sec.stiffness[4, 4], sec.mass_per_length, 1.0

    def lowest(q_scaled, dead_load_jacobian=True):
        g = q_scaled * ei / length**3 / m
        loaded = dataclasses.replace(model, gravity=[-g, 0.0, 0.0])
        res = modes(loaded, count=1, system=IBeam(dead_load_jacobian=dead_load_jacobian).discretize(loaded))
        assert res.preloaded
        return res.eigenvalues[0].real

    lo, hi = 0.9 * GREENHILL, 1.1 * GREENHILL
    assert lowest(lo) > 0 > lowest(hi)
    assert lowest(hi, dead_load_jacobian=False) > 0
    for _ in range(8):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if lowest(mid) > 0 else (lo, mid)
    crit = 0.5 * (lo + hi)
    print(f"\nGreenhill i-beam: {crit:.4f} ({crit / GREENHILL - 1:+.2%})")
    assert abs(crit / GREENHILL - 1) < 0.01


# --------------------------------------------------------------------------------------
# 7. linear state space


@functools.lru_cache(maxsize=None)
def bend_linear():
    model = shipped("bend45_dead", elements=8).with_formulation("i")
    return model, linearize(model)


def test_linearize_shapes_and_names():
    model, lin = bend_linear()
    s = IBeamSystem(model)
    n, npts = s.n_state, len(model.points)
    assert lin.A.shape == (n, n) and len(lin.state_names) == n
    assert lin.B.shape == (n, 6 + 6 * npts) and len(lin.input_names) == lin.B.shape[1]
    assert lin.C.shape == (3 * npts, n) and len(lin.output_names) == 3 * npts
    assert lin.D.shape == (3 * npts, lin.B.shape[1])
    assert not np.any(lin.D)
    assert lin.input_names[:6] == [f"root.{q}" for q in ("V1", "V2", "V3", "W1", "W2", "W3")]
    assert lin.output_names == [f"{p}.{c}" for p in s.mesh.point_nodes for c in "xyz"]
    assert len(set(lin.state_names)) == n and len(set(lin.input_names)) == len(lin.input_names)
    # linearised about the loaded equilibrium (at rest): A = E^-1 J there
    np.testing.assert_allclose(lin.equilibrium[: s.n_v], 0.0)
    assert np.abs(lin.equilibrium[s.n_v:]).max() > 100
    _, jac = s.rhs(lin.equilibrium, 0.0)
    np.testing.assert_allclose(s.E @ lin.A, jac.toarray(), rtol=0, atol=1e-9 * np.abs(jac.toarray()).max())


def _c_against_fd(model, lin):
    s = IBeamSystem(model)
    names = list(s.mesh.point_nodes)
    fun = lambda x: np.concatenate([s.point_positions(x)[nm] for nm in names])  # noqa: E731
    return rel_err(lin.C, fd_jacobian(fun, lin.equilibrium, h=1e-4))


def test_linearize_output_matrix_matches_fd():
    """C = d(point positions)/dx at the loaded equilibrium of the bend. Measured 1e-7 (FD truncation)."""
    model, lin = bend_linear()
    err = _c_against_fd(model, lin)
    print(f"\nC vs FD: {err:.1e}")
    assert err < 1e-6


def test_linearize_output_matrix_with_rotated_support():
    base = shipped("bend45_dead", elements=8).with_formulation("i")
    sup = Support(name="r", point="root", kind="prescribed", displacement=[0.0, 0.0, 1.0], rotation=[0.2, -0.1, 0.4])
    model = dataclasses.replace(base, supports=(sup,))
    assert _c_against_fd(model, linearize(model)) < 1e-6


def test_linearize_root_velocity_and_load_inputs():
    """At x = 0 (unloaded arc): a root moving at constant velocity u gives dx/dt = B[:, :6] u, and
    follower point loads at the tip give dx/dt = B[:, tip] (f, m) in the tip's local frame. The
    root motion is imposed independently, through a prescribed support with harmonic motion at t = 0."""
    model = arc_model(2, elements=4, loads=(), gravity=(0.0, 0.0, 0.0))
    lin = linearize(model)
    s = IBeamSystem(model)
    np.testing.assert_array_equal(lin.equilibrium, 0.0)
    rng = np.random.default_rng(4)
    a, b, freq = rng.normal(size=3), 0.1 * rng.normal(size=3), 0.7
    w = 2 * np.pi * freq
    moving = dataclasses.replace(model, supports=(Support(
        name="r", point="root", kind="prescribed",
        motion=HarmonicMotion(frequency_hz=freq, translation_amplitude=a, rotation_amplitude=b)),))
    sm = IBeamSystem(moving)
    lam0 = s.node_frame0[s.root]
    u = np.concatenate([lam0.T @ (a * w), lam0.T @ (b * w)])  # root velocities in the root frame
    r, _ = sm.rhs(np.zeros(sm.n_state), 0.0, jacobian=False)
    xdot = spla.spsolve(sm.E.tocsc(), r)
    assert np.abs(xdot).max() > 1.0
    np.testing.assert_allclose(lin.B[:, :6] @ u, xdot, rtol=0, atol=1e-12 * np.abs(xdot).max())
    # the state derivative is linear in the root velocity: twice the motion, twice the rate
    twice = dataclasses.replace(moving, supports=(dataclasses.replace(moving.supports[0], motion=HarmonicMotion(
        frequency_hz=freq, translation_amplitude=2 * a, rotation_amplitude=2 * b)),))
    s2 = IBeamSystem(twice)
    xdot2 = spla.spsolve(s2.E.tocsc(), s2.rhs(np.zeros(s2.n_state), 0.0, jacobian=False)[0])
    np.testing.assert_allclose(xdot2, 2 * xdot, rtol=0, atol=1e-12 * np.abs(xdot).max())
    # follower loads at the tip
    fl, ml = rng.normal(size=3), rng.normal(size=3)
    loaded = dataclasses.replace(model, loads=(
        Load(name="f", kind="point_force", target="tip", value=fl, follower=True),
        Load(name="m", kind="point_moment", target="tip", value=ml, follower=True)))
    sl = IBeamSystem(loaded)
    r, _ = sl.rhs(np.zeros(sl.n_state), 0.0, jacobian=False)
    xdot = spla.spsolve(sl.E.tocsc(), r)
    tip = s.mesh.point_nodes["tip"]
    k = lin.input_names.index("tip.f1")
    uf = np.concatenate([s.node_frame0[tip].T @ fl, s.node_frame0[tip].T @ ml])
    np.testing.assert_allclose(lin.B[:, k:k + 6] @ uf, xdot, rtol=0, atol=1e-12 * np.abs(xdot).max())


def test_root_balance_equals_the_root_row_of_rhs():
    """The cheap root balance and the full right-hand side's root row are one quantity
    (moving root, loads, gravity, nonzero velocities)."""
    import dataclasses

    from flexflight.beams.ibeam import IBeamSystem
    from flexflight.paths import load_validation

    model = dataclasses.replace(load_validation("bend45_follower"), gravity=np.array([0.0, 0.0, -9.81]))
    sys = IBeamSystem(model.with_formulation("i"))
    rng = np.random.default_rng(3)
    x = rng.standard_normal(sys.n_state) * 100
    from flexflight.rotations import exp_so3

    for frame in (np.eye(3), exp_so3(np.array([0.3, -0.5, 0.2]))):  # a turned root too
        sys.drive_root(np.zeros(3), frame, np.array([1.0, 2.0, 3.0]), np.array([0.1, -0.2, 0.3]))
        _, _, row = sys.rhs(x, 0.0, load_scale=0.7, jacobian=False, root_row=True)
        bal = sys.root_balance(x, 0.0, load_scale=0.7)
        assert np.allclose(bal, row, rtol=1e-13, atol=1e-9)
        # the compiled pass is complex-safe (complex-step derivatives through it)
        assert np.allclose(sys.root_balance(x + 0j, 0.0, load_scale=0.7), bal, rtol=1e-15, atol=1e-12)


# --------------------------------------------------------------------------------------
# the exact transport over the half elements (IBeam(transport="exact"))


def _exact(model):
    return IBeamSystem(model, transport="exact")


@pytest.mark.parametrize("case", ["arc2", "arc3", "tree"])
@pytest.mark.parametrize("include_inertia,load_scale", [(True, 1.0), (False, 0.4)])
def test_exact_transport_jacobian_is_the_complex_step(case, include_inertia, load_scale):
    """The analytic blocks (the transport's strain dependence by a six-column complex step) against the complex
    step of the whole right-hand side over every state, with every load kind, gravity and a moving root state:
    equal to round-off (measured 3e-16 to 7e-16)."""
    s = _exact(tree_model() if case == "tree" else arc_model(int(case[-1])))
    x = random_state(s, 800 + len(case), velocity=1.0, rate=1.0, strain=0.05)
    _, jac = s.rhs(x, 0.3, include_inertia=include_inertia, load_scale=load_scale)
    cstep = np.empty((s.n_state, s.n_state))
    for j in range(s.n_state):
        xc = x.astype(complex)
        xc[j] += 1e-30j
        cstep[:, j] = s.rhs(xc, 0.3, jacobian=False, include_inertia=include_inertia, load_scale=load_scale)[0].imag / 1e-30
    assert rel_err(jac.toarray(), cstep) < 1e-13


@pytest.mark.parametrize("case", ["arc2", "arc3", "tree"])
def test_exact_transport_conserves_the_energy(case):
    """The momentum equations carry the midpoint's loads to the nodes by the adjoint of the map that carries the
    nodes' velocities to the midpoint, so the stiffness terms still cancel in pairs: the semi-discrete system's
    energy rate vanishes as for the first-order scheme (test_unloaded_power_balance)."""
    model = tree_model(loads=(), gravity=(0, 0, 0)) if case == "tree" else arc_model(int(case[-1]), loads=(),
                                                                                       gravity=(0, 0, 0))
    s = _exact(model)
    weight = np.concatenate([np.ones(s.n_v), np.repeat(s.ds, 6)])
    for seed in (1, 2, 3):
        x = random_state(s, 900 + seed, velocity=3.0, rate=1.0, strain=0.05)
        r, _ = s.rhs(x, 0.0, jacobian=False)
        assert abs(x @ (weight * r)) <= 1e-13 * np.abs(x) @ np.abs(weight * r)


@pytest.mark.parametrize("transport", ["first_order", "exact"])
def test_rigid_motion_of_a_deformed_beam_has_no_strain_rate(transport):
    """Nodal velocities of a rigid motion (v0 + w x (x_n - x0), w) of a deformed arc: the exact transport's
    compatibility gives no strain rate to round-off; the first-order one an O((h K)^2) residue."""
    s = IBeamSystem(arc_model(2, loads=(), gravity=(0, 0, 0)), transport=transport)
    x = random_state(s, 950, velocity=0.0, rate=0.0, strain=0.2)
    frames, pos = s.kinematics(x)
    v0, w = np.array([0.3, -1.0, 0.5]), np.array([0.7, 0.2, -0.4])
    vn = np.zeros((s.n_nodes, 6))
    for n in range(s.n_nodes):
        vn[n, :3] = frames[n].T @ (v0 + np.cross(w, pos[n] - pos[s.root]))
        vn[n, 3:] = frames[n].T @ w
    s.drive_root(pos[s.root], frames[s.root], v0, w)
    x[: s.n_v] = vn[s.free_nodes].ravel()
    rate = s.rhs(x, 0.0, jacobian=False)[0][s.n_v:]
    size = np.abs(vn).max() / s.ds.min()
    if transport == "exact":
        assert np.abs(rate).max() <= 1e-13 * size
    else:
        assert np.abs(rate).max() > 1e-4 * size


def test_exact_transport_root_balance_is_the_root_row():
    model = dataclasses.replace(shipped("bend45_follower"), gravity=np.array([0.0, 0.0, -9.81])).with_formulation("i")
    s = _exact(model)
    x = np.random.default_rng(4).standard_normal(s.n_state) * 100
    s.drive_root(np.zeros(3), exp_so3(np.array([0.3, -0.5, 0.2])), np.array([1.0, 2.0, 3.0]), np.array([0.1, -0.2, 0.3]))
    _, _, row = s.rhs(x, 0.0, load_scale=0.7, jacobian=False, root_row=True)
    assert np.allclose(s.root_balance(x, 0.0, load_scale=0.7), row, rtol=1e-13, atol=1e-9)


def test_exact_transport_is_the_first_order_scheme_on_a_straight_unloaded_beam():
    """Zero strain on a straight member: R = I and p = h t, which is the first-order transport exactly; the
    linearised systems, hence the modes, are the same (to round-off)."""
    model = shipped("cantilever_modes", elements=10, nodes_per_element=2).with_formulation("i")
    fa = modes(model, count=6, system=IBeamSystem(model)).frequencies_hz
    fb = modes(model, count=6, system=_exact(model)).frequencies_hz
    assert np.allclose(fa, fb, rtol=1e-10)


def test_follower_bend_exact_transport_converges_with_a_quarter_of_the_error():
    """The 3000 N follower-loaded bend, 8 to 32 elements: both transports converge at second order (ratio of
    successive changes 3.5-4.5), the exact one with about a quarter of the first-order error at each mesh
    (measured distances to the three formulations' common Richardson limit: 8.50/2.33/0.60 m first order,
    2.27/0.57/0.14 m exact; the s-beams, which share the kinematics, 2.37/0.59/0.15 m)."""
    tips = {}
    for transport in ("first_order", "exact"):
        for ne in (8, 16, 32):
            model = shipped("bend45_follower", elements=ne).with_formulation("i")
            res = solve_static(model, system=IBeam(transport=transport).discretize(model))
            assert res.load_steps == 1 and res.iterations <= 8
            tips[transport, ne] = res.points["tip"]
    for transport in ("first_order", "exact"):
        d1 = np.linalg.norm(tips[transport, 8] - tips[transport, 16])
        d2 = np.linalg.norm(tips[transport, 16] - tips[transport, 32])
        assert 3.5 < d1 / d2 < 4.5, (transport, d1, d2)
    change = {t: np.linalg.norm(tips[t, 16] - tips[t, 32]) for t in ("first_order", "exact")}
    assert change["exact"] < 0.35 * change["first_order"], change
