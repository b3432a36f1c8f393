"""The structural step interface (flexflight.structure) under a moving support."""

import dataclasses

import numpy as np

from flexflight.structure import Structure, SupportState
from flexflight.validation import wing_body_tail_variant as variant


def _wing_alone(model):
    return dataclasses.replace(
        model, points={k: model.points[k] for k in ("wing_root", "wing_right")},
        sections={"wing": model.sections["wing"]},
        members=tuple(m for m in model.members if m.name == "wing_right"),
        supports=(dataclasses.replace(model.supports[0], name="root", point="wing_root"),), loads=())


def test_wing_alone_translates_rigidly_with_its_support():
    """Unloaded, no gravity, support at constant velocity from a state moving with it: the wing
    translates rigidly (positions x0 + V t exactly), with no root load."""
    model = _wing_alone(variant("d", "i"))
    st = Structure(model, dt=0.01)
    v = np.array([20.0, -3.0, 1.0])
    sys = st.system
    local = np.einsum("nji,j->ni", sys.node_frame0[sys.free_nodes], v)  # V = Lambda^T v in each node frame
    st.state[: sys.n_v] = np.concatenate([local, np.zeros_like(local)], axis=1).ravel()
    st.support = SupportState(position=model.points["wing_root"], velocity=v)
    for k in range(1, 11):
        out = st.advance(SupportState(position=model.points["wing_root"] + v * 0.01 * k, velocity=v))
    assert np.allclose(out.points["wing_right"], model.points["wing_right"] + v * 0.1, atol=1e-9)
    assert np.abs(out.interface_loads["root"]).max() <= 1e-6
    assert np.allclose(out.mass_points.velocities, v, atol=1e-9)
    assert abs(out.mass_points.masses.sum() - 20.0 * 15.0) <= 1e-9


def test_mixed_model_follows_its_support_and_reports_interface_loads():
    """Craig-Bampton fuselage + i wings, the nose moved at constant velocity from rest: after the
    start-up transient the structure has moved with the nose; the wings' interface loads are the
    loads they carry (with the follower loads on: about 2 x 45 kN upward at the wing root)."""
    model = variant("modal", "i")
    st = Structure(model, dt=0.01)
    v = np.array([5.0, 0.0, 0.0])
    out = None
    for k in range(1, 6):
        out = st.advance(SupportState(position=v * 0.01 * k, velocity=v), load_scale=0.0)
    # the impulsive start (0 -> 5 m/s in one step) leaves a small axial vibration: a few mm
    assert abs(out.points["tail"][0] - (12.0 + 0.25)) <= 0.01
    assert out.mass_points.positions.shape[0] == out.mass_points.masses.shape[0]
    total = out.mass_points.masses.sum()
    expected = 40.0 * 15.0 + 8.0 * 6.0 + 20.0 * 30.0
    assert abs(total - expected) <= 1e-6 * expected
    # switch the loads on: the interface loads respond (force on the host along +z)
    for k in range(6, 9):
        out = st.advance(SupportState(position=v * 0.01 * k, velocity=v), load_scale=1.0)
    fz = out.interface_loads["wing_root"][2]
    assert 0.0 < fz < 2 * 3000.0 * 15.0 * 1.5
