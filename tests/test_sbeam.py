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
from flexflight.rotations import unskew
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
@pytest.mark.parametrize("mass_at", ["nodes", "centres"])
@pytest.mark.parametrize("shear", [True, False])
def test_analytic_load_jacobian_is_the_complex_step_of_the_loads(name, mass_at, shear):
    """The analytic dQ/d eps (rigid motion of every subtree, the elements' own maps by a six-column complex step)
    against the complex step of Q over every free strain, with the root off its reference pose: equal to
    round-off (measured 1e-15 relative)."""
    sys_ = _on_moving_support(MODELS[name](), mass_at)
    sys_ = SBeamSystem(sys_.model, mass_at=mass_at, shear=shear)
    eps = _random_strains(sys_, 7, 0.05)
    free = sys_.free_dofs
    batch = np.repeat(eps.reshape(1, -1).astype(complex), len(free), axis=0)
    batch[np.arange(len(free)), free] += 1j * 1e-30
    cstep = (sys_._coarse(sys_.generalized_loads(sys_._fine(batch), 2.5)).imag / 1e-30)[:, free].T
    jac = sys_.load_jacobian(eps, 2.5)
    assert np.abs(jac - cstep).max() <= 1e-12 * np.abs(cstep).max()


@pytest.mark.parametrize("name", list(MODELS))
def test_rotation_increment_is_the_linearised_nodal_rotation(name):
    """The largest nodal rotation of a strain update against the kinematic Jacobian's rotation rows (global)."""
    sys_ = SBeamSystem(MODELS[name]())
    eps, deps = _random_strains(sys_, 8, 0.05), _random_strains(sys_, 9, 0.01)
    rot = np.einsum("nij,j->ni", sys_.kinematic_jacobian(eps, local=False)[:, 3:], deps[sys_.free_dofs])
    assert sys_.rotation_increment(eps, deps) == pytest.approx(np.linalg.norm(rot, axis=1).max(), rel=1e-12)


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
    res = solve_static(model, system=SBeam(solver="fixed_point").discretize(model))
    radius = ei / moment
    exact = np.array([radius * np.sin(10.0 / radius), 0.0, radius * (1 - np.cos(10.0 / radius))])
    assert res.iterations == 1 and res.load_steps == 1
    assert np.linalg.norm(res.points["tip"] - exact) < 1e-9 * radius


@pytest.mark.parametrize("solver", ["fixed_point", "newton"])
def test_bend45_dead_matches_simo_vu_quoc(solver):
    model = shipped("bend45_dead").with_formulation("s")
    res = solve_static(model, system=SBeam(solver=solver).discretize(model), max_iterations=200)
    assert res.load_steps == 1
    assert np.all(np.abs(res.points["tip"] - SIMO_VU_QUOC) <= 0.4)


def _terminal_order(history, floor=1e-13):
    """Slope of log r_{k+1} against log r_k over the terminal iterations (r_k < 0.1, r_{k+1} above round-off):
    2 for quadratic convergence, 1 for linear."""
    r = np.asarray(history)
    pairs = [(a, b) for a, b in zip(r[:-1], r[1:]) if a < 0.1 and b > floor]
    assert len(pairs) >= 2, history
    x, y = np.log(np.array(pairs)).T
    return np.polyfit(x, y, 1)[0]


@pytest.mark.parametrize("name,alpha", [("bend45_follower", 1.0), ("bend45_dead", 2.0), ("elastica", 10.0)])
def test_newton_converges_quadratically(name, alpha):
    """The default s-beam static solver is Newton with the consistent tangent: on the follower-loaded bend
    (8 elements), the dead-loaded bend at 600 N and the elastica at alpha = 10 its residual history, on the
    whole load in one step, shows the quadratic terminal rate (measured slopes 2.02, 1.78, 1.99: the constant of
    r_{k+1} ~ C r_k^2 still settling over the dead load's last three iterations); the fixed point on the same
    follower case converges linearly (slope 1.0)."""
    model = shipped(name).with_formulation("s").scaled_loads(alpha)
    res = solve_static(model)
    assert res.load_steps == 1 and res.iterations <= 15
    assert _terminal_order(res.residual_history[0]) > 1.6, res.residual_history
    if name == "bend45_follower":
        fixed = solve_static(model, system=SBeam(solver="fixed_point").discretize(model))
        assert abs(_terminal_order(fixed.residual_history[0]) - 1.0) < 0.1


def test_fixed_point_stops_where_its_iteration_matrix_reaches_minus_one():
    """The fixed point converges at the rate of the spectral radius of K_s^-1 dQ/d eps at the solution. For the
    planar elastica the in-plane part is what acts (the out-of-plane strains stay exactly zero); its largest
    eigenvalue is negative and reaches -1 near alpha = 3.2 (measured -0.92 at 3, -1.007 at 3.2, -1.77 at 5):
    beyond, the fixed point diverges at any load step, and Newton is needed."""
    base = shipped("elastica").with_formulation("s")
    radius = {}
    for alpha in (3.0, 3.2):
        res = solve_static(base.scaled_loads(alpha))
        s = res.system
        it = np.linalg.solve(s._ks_free_dense, s.load_jacobian(res.state))
        comp = np.tile(np.arange(6), s.n_strain_elements)[s.free_dofs]
        plane = np.isin(comp, (0, 2, 4))  # extension, shear and bending in the x-z plane
        radius[alpha] = np.abs(np.linalg.eigvals(it[np.ix_(plane, plane)])).max()
    assert radius[3.0] < 1.0 < radius[3.2]
    fixed = base.scaled_loads(5.0)
    assert not solve_static(fixed, system=SBeam(solver="fixed_point").discretize(fixed),
                            raise_on_failure=False).converged


def test_newton_and_fixed_point_reach_the_same_equilibrium():
    model = shipped("bend45_follower").with_formulation("s")
    full = solve_static(model, system=SBeam(solver="newton").discretize(model))
    fixed = solve_static(model, system=SBeam(solver="fixed_point").discretize(model), max_iterations=200)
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


# --------------------------------------------------------------------------------------
# dynamics (Eq. 19-20)


@pytest.mark.parametrize("name", ["arc2", "tree"])
def test_inertial_forces_satisfy_lagranges_equations(name):
    """sum J^T (M dW/dt + gyro) = d/dt dT/d eps_dot - dT/d eps along eps(t) = eps + t eps_dot + t^2 eps_ddot / 2.

    Nested central differences of the kinetic energy (steps 1e-5, 1e-6): agreement to 1e-5 is
    their truncation/round-off level.
    """
    sys_ = SBeamSystem(MODELS[name]())
    rng = np.random.default_rng(0)
    e, ed, edd = (rng.normal(size=sys_.n_dof) * c for c in (0.02, 0.5, 2.0))

    def dt_ded(e_, ed_):
        return fd_jacobian(lambda x: np.array([sys_.kinetic_energy(e_, x)]), ed_)[0]

    h = 1e-5
    lhs = (dt_ded(e + h * ed + 0.5 * h**2 * edd, ed + h * edd) - dt_ded(e - h * ed + 0.5 * h**2 * edd, ed - h * edd)) / (
        2 * h)
    lagrange = lhs - fd_jacobian(lambda x: np.array([sys_.kinetic_energy(x, ed)]), e)[0]
    fin = sys_.inertial_force(e, ed, edd, 0.0)
    assert np.abs(fin - lagrange).max() <= 1e-5 * np.abs(lagrange).max()


def _on_moving_support(model, mass_at="nodes"):
    """The s-beam of ``model`` on a support in harmonic translation and rotation (1.3 Hz): the root's position,
    frame, velocity and angular velocity all depend on time."""
    from flexflight.model import HarmonicMotion, Support

    motion = HarmonicMotion(frequency_hz=1.3, translation_amplitude=[0.2, -0.1, 0.3],
                            rotation_amplitude=[0.3, -0.2, 0.4], phase=0.4)
    sup = Support(name="base", point="root", kind="prescribed", motion=motion)
    return SBeamSystem(dataclasses.replace(model, supports=(sup,)), mass_at=mass_at)


def _rel(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


@pytest.mark.parametrize("name", list(MODELS))
@pytest.mark.parametrize("mass_at", ["nodes", "centres"])
def test_analytic_kinematic_jacobian_matches_complex_step(name, mass_at):
    """The analytic local Jacobian against the complex step of the kinematics, with a moving root's pose."""
    sys_ = _on_moving_support(MODELS[name](), mass_at)
    e = _random_strains(sys_, 5)
    a, b = sys_.local_jacobian(e, 0.37), sys_.kinematic_jacobian(e, local=True, t=0.37)
    assert np.abs(a - b).max() <= 1e-12 * np.abs(b).max()


@pytest.mark.parametrize("name", ["arc2", "tree"])
def test_local_jacobian_is_analytic_in_the_strains(name):
    """Complex strains (a complex step through the Jacobian): the real part is the Jacobian of the real strains
    and the imaginary part over the step its derivative along the step, against central differences over
    tau = 1e-6 (their truncation and round-off: measured 4e-10)."""
    sys_ = _on_moving_support(MODELS[name]())
    e = _random_strains(sys_, 6)
    d = np.random.default_rng(7).normal(size=sys_.n_dof)
    h, tau = 1e-30, 1e-6
    jc = sys_.local_jacobian(e + 1j * h * d, 0.37)
    fd = (sys_.local_jacobian(e + tau * d, 0.37) - sys_.local_jacobian(e - tau * d, 0.37)) / (2 * tau)
    assert np.abs(jc.imag).max() > 0
    assert _rel(jc.real, sys_.local_jacobian(e, 0.37)) < 1e-15
    assert _rel(jc.imag / h, fd) < 1e-8


@pytest.mark.parametrize("name", list(MODELS))
@pytest.mark.parametrize("mass_at", ["nodes", "centres"])
def test_velocity_map_is_the_time_derivative_of_the_kinematics(name, mass_at):
    """The nodes' local (V, Omega) for a batch of strains and strain rates on a moving support equal the time
    derivatives of the output equation along eps(t) = eps + (t - t0) eps_dot with the root's pose at t:
    C V = dx/dt and C Omega = axial(dC/dt C^T), by complex step in t (exact to round-off)."""
    sys_ = _on_moving_support(MODELS[name](), mass_at)
    rng = np.random.default_rng(8)
    eps, ed = 0.02 * rng.normal(size=(3, sys_.n_dof)), 0.5 * rng.normal(size=(3, sys_.n_dof))
    t0, h = 0.37, 1e-30
    loc, frames, pos = sys_.node_velocities(sys_._fine(eps), sys_._fine(ed), t0)
    x0, c0, _, _ = sys_.root_motion(t0 + 1j * h)
    frc, posc = sys_.kinematics_from_strains(sys_._fine(eps + 1j * h * ed), c0, x0)
    np.testing.assert_array_equal(frc.real, frames)
    np.testing.assert_array_equal(posc.real, pos)
    v = np.einsum("bnji,bnj->bni", frames, posc.imag / h)
    w = np.einsum("bnji,bnj->bni", frames, unskew(np.einsum("bnij,bnkj->bnik", frc.imag / h, frames)))
    assert loc.shape == (3, sys_.n_nodes, 6)
    assert _rel(loc[..., :3], v) < 1e-12
    assert _rel(loc[..., 3:], w) < 1e-12


@pytest.mark.parametrize("name", ["arc2", "tree"])
def test_complex_step_through_the_velocity_map_is_its_total_time_derivative(name):
    """dW/dt along (eps_dot, eps_ddot, 1) by one complex step in strains, rates and time (what the inertial forces
    and the aeroelastic residual take) against central differences of real evaluations over tau = 1e-6 (their
    truncation and round-off: measured 5e-10)."""
    sys_ = _on_moving_support(MODELS[name](), "centres")
    rng = np.random.default_rng(9)
    e, ed, edd = (sys_._fine(c * rng.normal(size=(3, sys_.n_dof))) for c in (0.02, 0.5, 2.0))
    t0, h, tau = 0.37, 1e-30, 1e-6
    locc = sys_.node_velocities(e + 1j * h * ed, ed + 1j * h * edd, t0 + 1j * h)[0]
    fd = (sys_.node_velocities(e + tau * ed, ed + tau * edd, t0 + tau)[0]
          - sys_.node_velocities(e - tau * ed, ed - tau * edd, t0 - tau)[0]) / (2 * tau)
    assert _rel(locc.real, sys_.node_velocities(e, ed, t0)[0]) < 1e-15
    assert _rel(locc.imag / h, fd) < 1e-8


@pytest.mark.parametrize("name", list(MODELS))
@pytest.mark.parametrize("mass_at", ["nodes", "centres"])
def test_projection_is_the_virtual_work_of_the_nodal_loads(name, mass_at):
    """Generalised forces of a batch of global nodal forces and moments on one deformed state:
    Q_j = sum_n f_n . dx_n/d eps_j + m_n . d theta_n/d eps_j, the global kinematic Jacobian by complex step."""
    sys_ = SBeamSystem(MODELS[name](), mass_at=mass_at)
    e = _random_strains(sys_, 10)
    rng = np.random.default_rng(11)
    f, m = rng.normal(size=(2, 3, sys_.n_nodes, 3))
    fine = sys_._fine(e)
    frames, pos = sys_.kinematics_from_strains(fine, *sys_._root_pose())
    q = sys_._coarse(sys_._project(fine, frames, pos, f, m))[:, sys_.free_dofs]
    jac = sys_.kinematic_jacobian(e, local=False)
    work = np.einsum("nai,bna->bi", jac, np.concatenate([f, m], axis=-1))
    assert _rel(q, work) < 1e-12


@pytest.mark.parametrize("mass_at", ["nodes", "centres"])
def test_mass_matrix_is_the_kinetic_energy(mass_at):
    """On a fixed support T(eps, eps_dot) = eps_dot^T M_s(eps) eps_dot / 2 exactly (the velocity map is linear in
    the strain rates)."""
    sys_ = SBeamSystem(tree_model(), mass_at=mass_at)
    e = _random_strains(sys_, 12)
    ed = np.random.default_rng(13).normal(size=sys_.n_dof)
    mmat = sys_.dynamic_mass_matrix(e)
    assert abs(0.5 * ed @ mmat @ ed - sys_.kinetic_energy(e, ed)) < 1e-12 * sys_.kinetic_energy(e, ed)


def _soft_cantilever(elements):
    model = shipped("cantilever_modes", elements=elements, nodes_per_element=2)
    sec = dataclasses.replace(model.sections["strip"], stiffness=np.diag([1e5, 1e5, 1e5, 100.0, 100.0, 400.0]),
                              inertia=np.diag([2e-4, 1e-4, 1e-4]))
    return dataclasses.replace(model, sections={"strip": sec})


def test_large_free_vibration_agrees_with_i_beams():
    """20 % tip deflection released: s (generalised alpha on Eq. 20) and i (mid-point on Eq. 24) beams
    share kinematics and lumped masses; their tips agree to 1e-4 m over a period (measured 7e-5 m)."""
    from flexflight.model import Load

    model = _soft_cantilever(10)
    loaded = dataclasses.replace(model, loads=(Load(name="p", kind="point_force", target="tip",
                                                    value=[0, 0, 60.0]),))
    period = 1 / modes(model.with_formulation("i"), count=1).frequencies_hz[0]
    tips = {}
    for f in "si":
        start = solve_static(loaded.with_formulation(f)).state
        hist = simulate(model.with_formulation(f), t_end=period, dt=period / 150, rho_inf=1.0, q0=start)
        tips[f] = hist.point_history("tip")
        if f == "s":
            sys_ = hist.system
            energy = np.array([sys_.strain_energy(q) + sys_.kinetic_energy(q, v) for q, v in zip(hist.q, hist.v)])
            assert (energy.max() - energy.min()) / energy[0] < 1e-3  # rho_inf = 1: no numerical damping
    assert tips["s"][:, 2].min() < -0.18  # it swung through
    assert np.abs(tips["s"] - tips["i"]).max() < 1e-4


def test_moving_base_agrees_with_i_beams():
    """Pai's strip on a 32 Hz base (V_base = 0.3414 m/s), 20 elements, one period from rest:
    the tip out-of-plane motion of s- and i-beams agrees to 1 % (0.1 % measured at 40 elements
    over three periods)."""
    from flexflight.model import HarmonicMotion, Support

    f = 32.0
    motion = HarmonicMotion(frequency_hz=f, translation_amplitude=[0, 0.3414 / (2 * np.pi * f), 0], phase=np.pi / 2)
    base = dataclasses.replace(shipped("pai_upright", elements=20),
                               supports=(Support(name="base", point="root", kind="prescribed", motion=motion),))
    tips = {}
    for form in "si":
        model = base.with_formulation(form)
        eq = solve_static(model)
        hist = simulate(model, t_end=1 / f, dt=0.01 / f, q0=eq.state, system=eq.system, rho_inf=1.0, tol=1e-10)
        tips[form] = hist.point_history("tip")[:, 1]
    assert np.abs(tips["s"] - tips["i"]).max() <= 0.01 * np.abs(tips["i"]).max()


def test_mass_at_nodes_or_centres_both_converge_and_bracket_euler_bernoulli():
    """The paper's Fig. 5 variant (dynamic equations at the nodes) against element centres:
    first frequency of the shipped cantilever, both O(h^2), from opposite sides (measured
    -1.7e-4 and +2.6e-4 at 40 elements)."""
    from flexflight.validation import EB_BETA_L

    ref = EB_BETA_L[0] ** 2 * 10.0 / (2 * np.pi)
    errs = {"nodes": [], "centres": []}
    for ne in (10, 20, 40):
        model = shipped("cantilever_modes", elements=ne, nodes_per_element=2).with_formulation("s")
        for where in errs:
            f1 = modes(model, count=1, system=SBeam(mass_at=where).discretize(model)).frequencies_hz[0]
            errs[where].append(f1 / ref - 1)
    assert errs["nodes"][-1] < 0 < errs["centres"][-1]
    for where, e in errs.items():
        slope = np.polyfit(np.log([1 / 10, 1 / 20, 1 / 40]), np.log(np.abs(e)), 1)[0]
        assert abs(slope - 2) < 0.15, (where, slope)


def test_statics_do_not_depend_on_where_the_mass_is():
    model = shipped("bend45_dead").with_formulation("s")
    tips = [solve_static(model, system=SBeam(mass_at=w).discretize(model)).points["tip"] for w in ("nodes", "centres")]
    assert np.abs(tips[0] - tips[1]).max() < 1e-9


def test_modes_about_the_sagged_equilibrium():
    """Pai's strip sagging 26 % under its own weight: s-beam modes about the deformed state agree
    with the i-beam's (same discretisation up to the preload's O(h^2) term)."""
    model = shipped("pai_horizontal", elements=20)
    rs = modes(model.with_formulation("s"), count=4)
    ri = modes(model.with_formulation("i"), count=4)
    assert rs.preloaded and ri.preloaded
    assert np.allclose(rs.frequencies_hz, ri.frequencies_hz, rtol=2e-3)
