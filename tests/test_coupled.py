"""Mixed models (flexflight.beams.coupled): partition, coupled statics, dynamics and modes."""

import dataclasses

import numpy as np
import pytest

from flexflight.analysis.modes import modes
from flexflight.analysis.static import solve_static
from flexflight.beams.coupled import CoupledSystem
from flexflight.errors import InputError
from flexflight.formulations import discretize
from flexflight.model import Member
from flexflight.validation import wing_body_tail_variant as variant


def _with_gravity(model):
    return dataclasses.replace(model, gravity=np.array([0.0, 0.0, -9.81]))


def test_partition_makes_one_branch_per_wing():
    sys = discretize(variant("modal", "i"))
    assert isinstance(sys, CoupledSystem)
    assert sorted(b.interface for b in sys.branches) == ["wing_root", "wing_root"]
    assert sys.host.code == "modal"


def test_branch_attached_at_two_host_points_is_an_input_error():
    model = variant("d", "i")
    extra = Member(name="strut", start="wing_right", end="tail", section="wing", elements=2, formulation="i")
    bad = dataclasses.replace(model, members=model.members + (extra,))
    with pytest.raises(InputError, match="exactly one point"):
        discretize(bad)


def test_mixed_host_formulations_are_an_input_error():
    model = variant("d", "i")
    members = tuple(dataclasses.replace(m, formulation="modal") if m.name == "fin" else m for m in model.members)
    with pytest.raises(InputError, match="one host formulation"):
        discretize(dataclasses.replace(model, members=members))


@pytest.mark.parametrize("host", ["d", "modal"])
def test_coupled_static_jacobian_matches_finite_differences(host):
    """Exact Newton matrix, gravity included (the branch equations then depend on the host's rotation)."""
    model = _with_gravity(variant(host, "i")).scaled_loads(0.3)
    sys = discretize(model)
    z = solve_static(model, system=sys).state
    r, jac, dr, _ = sys.static_residual(z, 0.7)
    free = sys.free_dofs
    rng = np.random.default_rng(1)
    d = rng.standard_normal(len(free)) * 1e-6 * np.maximum(np.abs(z[free]), 1e-3)
    zp, zm = z.copy(), z.copy()
    zp[free] += d
    zm[free] -= d
    fd = 0.5 * (sys.static_residual(zp, 0.7)[0] - sys.static_residual(zm, 0.7)[0])
    # central differences: truncation ~ |d|^2, round-off ~ 1e-16 |r| / |d|: 1e-6 is far above both
    assert np.linalg.norm(fd - jac @ d) <= 1e-6 * np.linalg.norm(fd)
    fdl = (sys.static_residual(z, 0.7 + 1e-6)[0] - sys.static_residual(z, 0.7 - 1e-6)[0]) / 2e-6
    assert np.linalg.norm(fdl - dr) <= 1e-6 * np.linalg.norm(dr)


def test_stiff_host_reproduces_the_clamped_wing():
    """With the fuselage 1e6 times stiffer, each wing is a cantilever clamped at its root."""
    model = variant("d", "i")
    sections = dict(model.sections)
    for name in ("fuselage", "htail"):
        sec = sections[name]
        sections[name] = dataclasses.replace(sec, stiffness=sec.stiffness * 1e6)
    stiff = dataclasses.replace(model, sections=sections)
    res = solve_static(stiff)
    wing = dataclasses.replace(
        model, points={k: model.points[k] for k in ("wing_root", "wing_right")},
        sections={"wing": model.sections["wing"]},
        members=tuple(m for m in model.members if m.name == "wing_right"),
        supports=(dataclasses.replace(model.supports[0], name="root", point="wing_root"),),
        loads=tuple(ld for ld in model.loads if ld.target == "wing_right"))
    alone = solve_static(wing)
    rel = res.points["wing_right"] - res.points["wing_root"]
    ref = alone.points["wing_right"] - alone.points["wing_root"]
    # host compliance 1e-6 of the real one: the wing root rotates by ~1e-7 rad -> ~1e-6 m at the tip
    assert np.abs(rel - ref).max() <= 1e-4


def test_coupled_statics_converge_without_load_steps():
    res = solve_static(variant("modal", "i"))
    assert res.load_steps == 1 and res.iterations <= 6
    res = solve_static(variant("d", "i"))
    assert res.load_steps == 1 and res.iterations <= 15


def test_craig_bampton_host_is_exact_with_static_correction():
    exact = solve_static(variant("modal", "i", modes=10 ** 6)).points["htail_right"]
    reduced = solve_static(variant("modal", "i", modes=0)).points["htail_right"]
    assert np.abs(reduced - exact).max() <= 1e-8
    base = variant("modal", "i", modes=0)
    plain = dataclasses.replace(base, substructure=dataclasses.replace(base.substructure, load_vectors=False))
    # without the correction vectors Guyan misses the tail's own load: the check above can fail
    assert np.abs(solve_static(plain).points["htail_right"] - exact).max() > 0.1


@pytest.mark.parametrize("host, tol", [("modal", 1e-6), ("d", 1e-5)])
def test_coupled_dynamics_conserve_energy(host, tol):
    """Mid-point rule: free vibration from a loaded equilibrium (2 m tip swing). With a linear
    host the discrete coupling (mean root velocities, momentum rate of the root node) keeps the
    energy to Newton tolerance (1.6e-8 measured); a d-beam host's rotation-vector kinematics are
    not quadratic, so the mid-point rule keeps its energy only to O(h^2) (2.4e-7 measured)."""
    model = variant(host, "i").scaled_loads(0.1)
    sys = discretize(model)
    y = sys.dynamic_state(solve_static(model, system=sys).state)
    e0 = sys.energy(y)
    t = 0.0
    for _ in range(40):
        y, _ = sys.step(y, t, 0.01, load_scale=0.0)
        t += 0.01
    assert abs(sys.energy(y) / e0 - 1) <= tol
    assert sys.dynamic_point_positions(y)["wing_right"][2] < 1.0  # it moved (from 1.96 m)


@pytest.mark.slow
def test_coupled_dynamics_match_all_d_beams():
    """d-beam host + i wings vs all-d generalised-alpha (rho_inf = 1), released from 30 % load:
    the wing tip histories agree within 0.5 % of the 11.5 m swing (mesh difference; 0.2 % measured)."""
    from flexflight.analysis.dynamics import simulate

    h, n = 0.005, 60
    md = variant("d", "d").scaled_loads(0.3)
    th = simulate(md, t_end=n * h, dt=h, rho_inf=1.0, q0=solve_static(md).state, load_factor=lambda t: 0.0)
    zd = th.point_history("wing_right")[:, 2]
    mi = variant("d", "i").scaled_loads(0.3)
    sys = discretize(mi)
    y0 = sys.dynamic_state(solve_static(mi, system=sys).state)
    tc = simulate(mi, t_end=n * h, dt=h, q0=y0, system=sys, load_factor=lambda t: 0.0)
    zi = tc.point_history("wing_right")[:, 2]
    assert np.abs(zi - zd).max() <= 0.005 * 11.5


def test_modes_clamped_and_free_free():
    """Craig-Bampton (10 modes) frequencies are Rayleigh-Ritz upper bounds of the full linear
    host's, within 0.1 %; d + i agrees with all-d within 1 % (lumped vs consistent wing mass on
    the 1 m mesh; 0.8 % measured at mode 7); free-free models have six rigid-body modes."""
    fd = modes(variant("d", "d").scaled_loads(0.0), count=8).frequencies_hz
    fi = modes(variant("d", "i").scaled_loads(0.0), count=8).frequencies_hz
    fm = modes(variant("modal", "i").scaled_loads(0.0), count=8).frequencies_hz
    assert np.all(fm >= fi * (1 - 1e-9)) and np.all(fm <= fi * 1.001)
    assert np.all(np.abs(fi / fd - 1) <= 0.01)
    free = dataclasses.replace(variant("modal", "i"), supports=(), loads=())
    sys = discretize(free)
    f, _, _, n_rigid = sys.linear_modes(sys.dynamic_state(), count=8)
    assert n_rigid == 6 and np.all(f[:6] == 0) and f[6] > 0.1
