"""The wings stepped with the body (flexflight.flight.wingbody): mass bookkeeping, momentum, free fall."""

from __future__ import annotations

import numpy as np
import pytest

from flexflight.flight import units
from flexflight.flight.aircraft import load_aircraft
from flexflight.flight.simulation import FlightSimulation
from flexflight.flight.wingbody import MassModel, _momentum, _rigid_part, predicted, rigid_field, spatial_inertia
from flexflight.paths import aircraft_file


@pytest.fixture(scope="module")
def aircraft():
    return load_aircraft(aircraft_file("patil_hale", "aircraft.toml"))


def test_mass_model_equals_the_aircraft_definition(aircraft):
    """The vectorised mass model is Aircraft.total_mass_properties, undeformed and at moved nodes."""
    model = MassModel(aircraft)
    pts = np.array([x for _, _, x in aircraft.wing_point_masses()])
    rng = np.random.default_rng(1)
    for pos in (pts, pts + rng.normal(scale=0.5, size=pts.shape)):
        m0, c0, j0 = aircraft.total_mass_properties(pos)
        m1, c1, j1 = model.properties(pos)
        assert m1 == pytest.approx(m0, rel=1e-14)
        np.testing.assert_allclose(c1, c0, rtol=0, atol=1e-13)
        np.testing.assert_allclose(j1, j0, rtol=0, atol=1e-11 * np.abs(j0).max())


def test_step_mass_properties_from_a_deformed_state(aircraft):
    """The step's mass properties from the point masses' sums (compiled) equal the mass model at the same
    wing shape: both wings computed, then one with its mirror image."""
    rng = np.random.default_rng(3)
    for symmetric in (False, True):
        sim = FlightSimulation(aircraft, altitude=20000.0, symmetric=symmetric)
        cpl = sim.coupler
        ys = []
        for w in cpl.wings:  # element forces that bend and twist the wing well out of its plane
            y = np.zeros(w.system.n_state)
            y[w.beam.n_v:w.system.n_s] = rng.normal(scale=[20.0, 2.0, 2.0, 30.0, 300.0, 60.0],
                                                    size=(w.beam.n_elements, 6)).ravel()
            ys.append(y)
        parts, terms = cpl._terms(ys)
        pos = cpl.positions([p[0] for p in parts])
        assert np.abs(pos - cpl.positions([w.root + w.beam.x0 - w.beam.x0[w.beam.root] for w in cpl.wings])).max() > 0.5
        m0, c0, j0 = cpl.mass.properties(pos)
        m1, c1, j1 = cpl._mass_properties(terms)
        assert m1 == pytest.approx(m0, rel=1e-14)
        np.testing.assert_allclose(c1, c0, rtol=0, atol=1e-12)
        np.testing.assert_allclose(j1, j0, rtol=0, atol=1e-11 * np.abs(j0).max())


def test_rest_inertia_does_not_depend_on_the_shape(aircraft):
    """M0 = the aircraft's spatial inertia less what JSBSim's point masses give the free wing nodes:
    the same (to round-off) whatever the wings' shape, so the body's momentum balance has a constant
    mass matrix."""
    sim = FlightSimulation(aircraft, altitude=20000.0, symmetric=False)
    cpl, ref = sim.coupler, aircraft.reference_point
    rng = np.random.default_rng(2)
    pos = np.array([x for _, _, x in aircraft.wing_point_masses()])
    off = np.cumsum([0] + [w.beam.n_nodes for w in cpl.wings])
    for k, w in enumerate(cpl.wings):  # the free nodes move, the roots stay on the body
        pos[off[k] + w.beam.free_nodes] += rng.normal(scale=0.3, size=(len(w.beam.free_nodes), 3))
    m_all = spatial_inertia(*cpl.mass.properties(pos), ref)
    rest = m_all - sum(_rigid_part(w, pos[off[k]:off[k + 1]], ref) for k, w in enumerate(cpl.wings))
    np.testing.assert_allclose(rest, cpl.m0, rtol=0, atol=1e-10 * np.abs(cpl.m0).max())


def test_a_wing_moving_with_the_body_has_no_relative_momentum(aircraft):
    """An undeformed wing whose nodes move with the rigid body (V = C^T (v + w x r), Omega = C^T w) has
    exactly the momentum JSBSim's rigid body gives its point masses and rotary inertia."""
    sim = FlightSimulation(aircraft, altitude=20000.0, symmetric=False)
    w, ref = sim.wings[0], aircraft.reference_point
    beam = w.beam
    y = np.zeros(w.system.n_state)
    frames = beam.node_frame0
    pos = w.root + beam.x0 - beam.x0[beam.root]
    s = np.array([-25.0, 0.4, -2.0, 0.05, -0.03, 0.02])
    fn = beam.free_nodes
    v_nodes = s[:3] + np.cross(s[3:], pos[fn] - ref)
    v6 = np.concatenate([np.einsum("nji,nj->ni", frames[fn], v_nodes),
                         np.einsum("nji,j->ni", frames[fn], s[3:])], axis=1)
    y[: beam.n_v] = v6.ravel()
    pos1, frames1 = w.shape(y)
    np.testing.assert_allclose(pos1, pos, atol=1e-12)
    # the step's Π (the other wing at rest)
    _, terms = sim.coupler._terms([y, np.zeros_like(y)])
    np.testing.assert_allclose(terms[:6], _rigid_part(w, pos, ref) @ s, rtol=0, atol=1e-11)
    # the same momentum through the rigid-field helper the step's start uses
    moving = _momentum(w, rigid_field(w, frames1, pos1, ref, s), w.free_mass, frames1, pos1, ref)
    np.testing.assert_allclose(moving, _rigid_part(w, pos, ref) @ s, rtol=0, atol=1e-11)


def _free_fall(aircraft, structure_dt, coupled=True, duration=2.0, jsbsim_hz=120):
    """The HALE without air loads, released at 25 m/s from its wings' 1 g sag (2.9 m at the tip): the
    wings spring up and swing about the body. Returns the histories of the total momentum less its start
    and the weight's and Earth's Coriolis impulse, and of the angular momentum about the CG less its
    start (earth axes), and the largest relative momentum of the wings. JSBSim steps at ``jsbsim_hz``."""
    sim = FlightSimulation(aircraft, altitude=20000.0, symmetric=True, aerodynamics=False,
                           substeps=int(round(structure_dt * jsbsim_hz)), jsbsim_dt=1.0 / jsbsim_hz,
                           inertial_coupling=coupled)
    sim.jsb.initialise(altitude=20000.0, speed=25.0, alpha=0.0)
    sim._apply_static_wings(25.0, 0.0, {}, [None, None])
    sim.jsb.fdm.run_ic()
    mass = aircraft.total_mass_properties()[0]
    rows = []
    follow = [0.0]  # JSBSim's pitch rate after each step against the step's end (rad/s)

    def sample(_rec=None):
        p, h = sim.momentum()
        st = sim.jsb.state()
        s = np.concatenate([units.body_to_struct(st.v_cg_body), units.body_to_struct(st.omega_body)])
        rel = np.linalg.norm(sim.coupler.momentum(s, st.cg_struct)[0] - mass * s[:3])
        rows.append((st.t, p, h, st.gravity_ned, st.latitude, rel))
        if _rec is not None and sim.coupler.coupled:
            follow[0] = max(follow[0], abs(s[4] - sim.coupler._s_end[4]))  # pitch (the plane of symmetry)

    sample()
    sim.run(duration, on_output=sample)
    t = np.array([r[0] for r in rows])
    p, h, g = (np.array([r[k] for r in rows]) for k in (1, 2, 3))
    lat = np.array([r[4] for r in rows])
    om = units.EARTH_RATE * np.stack([np.cos(lat), 0 * lat, -np.sin(lat)], axis=1)  # NED components
    force = mass * g - 2.0 * np.cross(om, p)  # Earth-relative momentum: the weight and the Coriolis force
    impulse = np.concatenate([[np.zeros(3)], np.cumsum(0.5 * (force[1:] + force[:-1]) * np.diff(t)[:, None], axis=0)])
    return p - p[0] - impulse, h - h[0], max(r[5] for r in rows), follow[0]


def test_free_fall_conserves_momentum(aircraft):
    """Issue 7's coupled free-fall check. With no air loads, the aircraft's total momentum (JSBSim's
    rigid body plus the wings' relative momentum) changes by the weight's and the Earth's Coriolis
    impulse alone, and its angular momentum about the CG not at all. Reference: exact conservation.

    Measured over 2 s, against the wings' 74 N s relative momentum:
    - momentum error 0.007 N s fore-aft, 0.025 N s vertical (3e-4), whatever JSBSim's step;
    - pitch angular momentum drift 0.126 N m s at a 25 ms structural step, 0.019 at 8.3 ms: the step's
      own truncation error, second order (x 1/6.6 here, x 1/4.1 from 50 ms), which the bound requires;
    - JSBSim's body follows each step's end: its pitch rate agrees to round-off (1e-10 rad/s; the
      wrench is taken about the CG JSBSim has over the step, the new shape's: about the old one it was
      2e-5 rad/s off every step).
    The mean-axes approximation, without the relative-motion inertia, misses 64 N s: the check fails
    without the coupling. Plane of symmetry only (north, down, pitch): the mirrored run keeps the wings
    in it while JSBSim's Coriolis force drifts the body east."""
    err, dh, rel, follow = _free_fall(aircraft, 0.025)
    assert rel > 60.0  # the wings swing hard
    assert np.abs(err[:, [0, 2]]).max() < 1e-3 * rel
    assert follow < 1e-8
    h25 = np.abs(dh[:, 1]).max()
    assert h25 < 0.3
    _, dh8, _, _ = _free_fall(aircraft, 1 / 120)
    assert np.abs(dh8[:, 1]).max() < 0.25 * h25  # second order: 1/9 for a third of the step
    err_mean_axes, _, _, _ = _free_fall(aircraft, 0.025, coupled=False)
    assert np.abs(err_mean_axes[:, 2]).max() > 0.5 * rel


def test_sbeam_free_fall_conserves_momentum():
    """The same check with s-beam wings stepped with the body (:class:`SBeamWingBodyStep`): its Π comes from
    the strains, their rates and the root's drive instead of states. Reference: exact conservation.

    Measured over 2 s, against the wings' 74 N s relative momentum: momentum error 0.015 N s (2e-4); pitch
    angular momentum drift 0.017 N m s at 25 ms and 0.0014 at 8.3 ms (x 1/12: second order, as the i-beam
    step's, whose drift is 7x larger at 25 ms); JSBSim's pitch rate follows each step's end to 2e-10 rad/s.
    The bounds are the i-beam test's. Mean axes, the s-beam misses most of the relative momentum too."""
    sbeam = load_aircraft(aircraft_file("patil_hale_sbeam", "aircraft.toml"))
    err, dh, rel, follow = _free_fall(sbeam, 0.025)
    assert rel > 60.0
    assert np.abs(err[:, [0, 2]]).max() < 1e-3 * rel
    assert follow < 1e-8
    h25 = np.abs(dh[:, 1]).max()
    assert h25 < 0.3
    _, dh8, _, _ = _free_fall(sbeam, 1 / 120)
    assert np.abs(dh8[:, 1]).max() < 0.25 * h25
    err_mean_axes, _, _, _ = _free_fall(sbeam, 0.025, coupled=False)
    assert np.abs(err_mean_axes[:, 2]).max() > 0.5 * rel


def test_fuselage_in_the_step_free_fall_conserves_momentum():
    """The T-tail HALE, its flexible fuselage's modes in the wings' and body's step, released into free fall
    from its wings' and fuselage's 1 g sag (no air, 2 s). Reference: exact conservation, as above.

    - At the scenario's 25 ms every fuselage coordinate is quasi-static (too fast for the step against the
      step's own, light body: 12.1 Hz and up): measured 0.033 N s of momentum (the wings' relative
      momentum: 61 N s) and 0.098 N m s of angular momentum; the bounds are the wings' test's.
    - At 8.3 ms the first keeps its inertia, and the release swings it at 12 Hz, the body's pitch rate with
      it (0.19 rad/s). JSBSim's rectangular Euler steps take the rotating axes' terms at each of their
      starts, the step at its mid-point, so JSBSim's velocity ends 0.02 m/s off the step's in such a step:
      0.47 N s and 0.20 N m s at 120 Hz, halving with JSBSim's step (0.235 and 0.100 at 240 Hz). That part
      is JSBSim's first-order integration (ratio 1.6 to 2.4 accepted); what is left at a zero JSBSim step,
      2 e(240 Hz) - e(120 Hz), is the step's: under 0.03 N s and 0.03 N m s.
    Before the angular momentum was taken about the CG that the modes' deformation moves, the same run
    showed 2.7 N m s lost in the release."""
    ttail = load_aircraft(aircraft_file("ttail_hale", "aircraft.toml"))
    err, dh, rel, follow = _free_fall(ttail, 0.025)
    assert rel > 50.0 and follow < 1e-8
    assert np.abs(err[:, [0, 2]]).max() < 1e-3 * rel and np.abs(dh[:, 1]).max() < 0.3
    out = {}
    for hz in (120, 240):
        err, dh, _, _ = _free_fall(ttail, 1 / 120, jsbsim_hz=hz)
        out[hz] = np.array([np.abs(err[:, [0, 2]]).max(), np.abs(dh[:, 1]).max()])
    ratio = out[120] / out[240]
    assert np.all((1.6 < ratio) & (ratio < 2.4)), out
    assert np.all(np.abs(2.0 * out[240] - out[120]) < 0.03), out


def test_two_wings_roll_with_the_body(aircraft):
    """Both wings computed, an aileron step: the light roll channel of the body less its wings (4.7 kg m²
    against 2000 kg m² with them) stays stable and the aircraft rolls. (Before the wings' share of
    JSBSim's tables was switched off, their roll damping taken out one JSBSim step late made this run
    diverge within 0.2 s, the roll rate x(-16) every step.) Newton converges in at most 5 iterations."""
    sim = FlightSimulation(aircraft, altitude=20000.0, symmetric=False)
    assert sim.inertial_coupling and not sim.symmetric
    sim.trim(25.0)
    recs = []
    sim.run(2.0, on_output=recs.append, control_input=lambda t: {"aileron": np.radians(5.0) if t >= 0.5 else 0.0})
    t = np.array([r["t"] for r in recs])
    phi = np.array([r["phi"] for r in recs])
    assert np.all(np.isfinite(phi)) and np.abs(phi).max() > 0.05  # it banks (0.099 rad, then the yaw takes over)
    assert max(r["iterations"] for r in recs) <= 5
    # smooth: the roll rate changes sign at most a few times after the input, not every step (the
    # instability's signature)
    rate = np.diff(phi[t > 0.6])
    assert np.count_nonzero(np.diff(np.sign(rate))) <= 3


def test_the_predictor_is_exact_for_a_quadratic_drift_plus_a_step_rate_alternation():
    """:func:`predicted`: a state x_k = a + b k + c k² + d (-1)^k (a smooth drift plus the mid-point rule's
    step-rate alternation) is predicted exactly from its last three changes, where the last change alone is
    off by 4 d; a cubic drift e k³ leaves -12 e; with fewer changes the last change is repeated."""
    rng = np.random.default_rng(3)
    a, b, c, d, e = (rng.normal(size=5) for _ in range(5))

    def x(k, cubic=0.0):
        return a + b * k + c * k * k + d * (-1.0) ** k + cubic * e * k ** 3

    changes = [x(k) - x(k - 1) for k in (8, 9, 10)]
    np.testing.assert_allclose(predicted(x(10), changes), x(11), rtol=0, atol=1e-9)
    np.testing.assert_allclose(x(10) + changes[-1] - x(11), -2.0 * c + 4.0 * d, rtol=0, atol=1e-9)
    changes = [x(k, 1.0) - x(k - 1, 1.0) for k in (8, 9, 10)]
    np.testing.assert_allclose(predicted(x(10, 1.0), changes) - x(11, 1.0), -12.0 * e, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(predicted(a, [b]), a + b)
    y = predicted(a, [])
    np.testing.assert_array_equal(y, a)
    assert y is not a
