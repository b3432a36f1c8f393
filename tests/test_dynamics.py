"""Nonlinear dynamics of d-beams with generalised-alpha, including moving supports."""

import dataclasses

import numpy as np
import pytest

from flexflight.analysis.dynamics import simulate
from flexflight.analysis.modes import modes
from flexflight.analysis.static import solve_static
from flexflight.model import HarmonicMotion, Load, Support
from helpers import shipped


def _soft_cantilever(elements=6):
    """The shipped cantilever with moderate axial/shear stiffness and rotary inertia (1 m, EI 100)."""
    model = shipped("cantilever_modes", elements=elements, nodes_per_element=2)
    sec = dataclasses.replace(model.sections["strip"], stiffness=np.diag([1e5, 1e5, 1e5, 100.0, 100.0, 400.0]),
                              inertia=np.diag([2e-4, 1e-4, 1e-4]))
    return dataclasses.replace(model, sections={"strip": sec})


def _released(model, force):
    """Static deflection under a tip force along z, to be released."""
    loaded = dataclasses.replace(model, loads=(Load(name="p", kind="point_force", target="tip", value=[0, 0, force]),))
    return solve_static(loaded).state


def _energy(system, hist):
    return np.array([system.strain_energy(q) + system.kinetic_energy(q, v) for q, v in zip(hist.q, hist.v)])


def test_small_free_vibration_period_matches_first_mode():
    # Trapezoidal rule (rho_inf = 1) lengthens the period by (omega h)^2 / 12 (Hughes 1987, sec. 9.3).
    model = _soft_cantilever()
    res = modes(model, count=2)
    f1 = res.frequencies_hz[0]
    period = 1.0 / f1
    steps = 100
    phi = res.shapes[:, 0].real
    q0 = 1e-4 / np.abs(phi[2::6]).max() * phi  # released from the first mode shape, small amplitude
    hist = simulate(model, t_end=2 * period, dt=period / steps, rho_inf=1.0, q0=q0, system=res.system)
    z = hist.point_history("tip")[:, 2]
    down = np.nonzero((z[:-1] > 0) & (z[1:] <= 0))[0]
    t_cross = hist.t[down] + z[down] / (z[down] - z[down + 1]) * (hist.t[1] - hist.t[0])
    measured = np.diff(t_cross).mean() / period
    expected = 1 + (2 * np.pi / steps) ** 2 / 12
    assert abs(measured - expected) < 2e-4, (measured, expected)


def test_large_amplitude_free_vibration_conserves_energy():
    # 20 % tip deflection released from rest; with rho_inf = 1 the scheme adds no
    # numerical dissipation: energy stays within 1e-3 over a period (measured 1.7e-4
    # over three with 8 elements).
    model = _soft_cantilever(elements=6)
    res = modes(model, count=1)
    period = 1.0 / res.frequencies_hz[0]
    q0 = _released(model, 60.0)
    tip0 = res.system.point_positions(q0)["tip"]
    assert tip0[2] > 0.18  # genuinely large deflection
    hist = simulate(model, t_end=period, dt=period / 150, rho_inf=1.0, q0=q0, system=res.system)
    e = _energy(res.system, hist)
    assert (e.max() - e.min()) / e[0] < 1e-3
    assert hist.iterations.max() <= 5  # exact inertial tangent: Newton converges in a few iterations


def test_numerical_dissipation_with_rho_inf_below_one():
    model = _soft_cantilever(elements=4)
    res = modes(model, count=1)
    period = 1.0 / res.frequencies_hz[0]
    hist = simulate(model, t_end=period, dt=period / 10, rho_inf=0.0, q0=_released(model, 1.0), system=res.system)
    e = _energy(res.system, hist)
    assert e[-1] < 0.9 * e[0]


def _with_base_motion(model, motion):
    sup = Support(name="base", point="root", kind="prescribed", motion=motion)
    return dataclasses.replace(model, supports=(sup,))


def test_slow_base_translation_is_followed_rigidly():
    # f = 0.05 f1: the elastic response to the base acceleration is ~ A (f/f1)^2 times the
    # tip participation (~1.6), about 0.4 % of A; bound 2 % of A.
    base = _soft_cantilever(elements=4)
    f1 = modes(base, count=1).frequencies_hz[0]
    amp = 0.05
    motion = HarmonicMotion(frequency_hz=0.05 * f1, translation_amplitude=[0.0, 0.0, amp])
    model = _with_base_motion(base, motion)
    from flexflight.formulations import discretize

    system = discretize(model)
    v0 = np.zeros(system.n_dof)
    v0[2::6] = amp * 2 * np.pi * motion.frequency_hz  # start with the base's rigid velocity
    period = 1 / motion.frequency_hz
    hist = simulate(model, t_end=0.5 * period, dt=period / 80, rho_inf=0.8, v0=v0, system=system)
    base_z = amp * np.sin(2 * np.pi * motion.frequency_hz * hist.t)
    rel = hist.point_history("tip")[:, 2] - base_z
    assert np.abs(rel).max() < 0.02 * amp
    assert np.abs(hist.point_history("root")[:, 2] - base_z).max() < 1e-12


def test_prescribed_support_rotation_rotates_stiff_beam_rigidly():
    base = _soft_cantilever(elements=4)
    f1 = modes(base, count=1).frequencies_hz[0]
    theta = 0.3
    motion = HarmonicMotion(frequency_hz=0.02 * f1, rotation_amplitude=[0.0, 0.0, theta])
    model = _with_base_motion(base, motion)
    from flexflight.formulations import discretize

    system = discretize(model)
    period = 1 / motion.frequency_hz
    omega0 = theta * 2 * np.pi * motion.frequency_hz
    v0 = np.zeros(system.n_dof)
    x0 = system.x0
    v0.reshape(-1, 6)[:, 0:3] = np.cross([0.0, 0.0, omega0], x0)
    v0.reshape(-1, 6)[:, 5] = omega0
    hist = simulate(model, t_end=0.25 * period, dt=period / 100, rho_inf=0.8, v0=v0, system=system)
    ang = theta * np.sin(2 * np.pi * motion.frequency_hz * hist.t)
    tip = hist.point_history("tip")
    rigid = np.stack([np.cos(ang), np.sin(ang), 0 * ang], axis=1)
    assert np.abs(tip - rigid).max() < 0.01 * theta


@pytest.mark.parametrize("kind", ["translation", "rotation"])
def test_static_prescribed_support_motion_is_rigid(kind):
    base = shipped("bend45_dead")
    disp = [0.0, 0.0, 1.5] if kind == "translation" else [0.0, 0.0, 0.0]
    rot = [0.0, 0.0, 0.0] if kind == "translation" else [0.2, -0.1, 0.4]
    sup = Support(name="r", point="root", kind="prescribed", displacement=disp, rotation=rot)
    model = dataclasses.replace(base, supports=(sup,), loads=())
    res = solve_static(model)
    from flexflight.rotations import exp_so3

    pos = res.system.node_positions(res.state)
    expected = exp_so3(np.array(rot)) @ res.system.x0.T
    expected = expected.T + np.array(disp)
    assert np.abs(pos - expected).max() < 1e-8
