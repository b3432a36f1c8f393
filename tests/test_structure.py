"""The structural module (flexflight.structure): the mass JSBSim carries, the momentum the parts carry, and the
coupled step's conservation of momentum in free fall for every kind of part."""

from __future__ import annotations

import numpy as np
import pytest

from flexflight.flight import units
from flexflight.flight.aircraft import load_aircraft
from flexflight.flight.simulation import FlightSimulation
from flexflight.paths import aircraft_file
from flexflight.structure.body import MIRROR_TERMS, MassModel, point_inertia, spatial_inertia
from flexflight.structure.motion import Drive
from flexflight.structure.wing import predicted


@pytest.fixture(scope="module")
def aircraft():
    return load_aircraft(aircraft_file("patil_hale", "aircraft.toml"))


def _mass_model(aircraft):
    pts = aircraft.wing_point_masses()
    return MassModel(aircraft.rigid_mass_properties(), [m for _, m, _ in pts], [x for _, _, x in pts])


def test_mass_model_equals_the_aircraft_definition(aircraft):
    """The mass model (rigid parts plus point masses) is Aircraft.total_mass_properties, undeformed and at moved
    nodes, and so is its evaluation from the parts' point-mass sums (the step's, compiled)."""
    model = _mass_model(aircraft)
    pts = model.positions0
    rng = np.random.default_rng(1)
    for pos in (pts, pts + rng.normal(scale=0.5, size=pts.shape)):
        m0, c0, j0 = aircraft.total_mass_properties(pos)
        sums = np.zeros(31)
        sums[18] = model.masses.sum()
        sums[19:22] = model.masses @ pos
        sums[22:31] = (pos.T * model.masses @ pos).ravel()
        for m1, c1, j1 in (model.properties(pos), model.from_terms(sums)):
            assert m1 == pytest.approx(m0, rel=1e-14)
            np.testing.assert_allclose(c1, c0, rtol=0, atol=1e-12)
            np.testing.assert_allclose(j1, j0, rtol=0, atol=1e-11 * np.abs(j0).max())


def test_step_mass_properties_from_a_deformed_state(aircraft):
    """The parts' point-mass terms (compiled, from their states) give the mass properties of the nodes' deformed
    positions (the parts' outputs): both wings computed, then one with its mirror image."""
    rng = np.random.default_rng(3)
    for symmetric in (False, True):
        sim = FlightSimulation(aircraft, altitude=20000.0, symmetric=symmetric)
        step = sim.step
        total, pos = np.zeros(31), []
        drive = Drive(ref=aircraft.reference_point, v=np.zeros(3), w=np.zeros(3), gravity=np.zeros(3),
                      wind=np.zeros(3))
        for part in step.parts:  # element forces that bend and twist the wing well out of its plane
            y = np.zeros(part.n)
            y[part.beam.n_v:part.system.n_s] = rng.normal(scale=[20.0, 2.0, 2.0, 30.0, 300.0, 60.0],
                                                          size=(part.beam.n_elements, 6)).ravel()
            t = part.mass_terms(y)
            total += t + (MIRROR_TERMS * t if symmetric else 0.0)
            out = part.outputs(y, drive)
            pos += [out.positions] + ([out.mirror().positions] if symmetric else [])
        pos = np.concatenate(pos)
        assert np.abs(pos - step.mass.positions0).max() > 0.5
        m0, c0, j0 = step.mass.properties(pos)
        m1, c1, j1 = step.mass.from_terms(total)
        assert m1 == pytest.approx(m0, rel=1e-14)
        np.testing.assert_allclose(c1, c0, rtol=0, atol=1e-12)
        np.testing.assert_allclose(j1, j0, rtol=0, atol=1e-11 * np.abs(j0).max())


def test_rest_inertia_does_not_depend_on_the_shape(aircraft):
    """M0 = the aircraft's spatial inertia less what JSBSim's point masses give the free wing nodes: the same (to
    round-off) whatever the wings' shape, so the body's momentum balance has a constant mass matrix."""
    sim = FlightSimulation(aircraft, altitude=20000.0, symmetric=False)
    step, ref = sim.step, aircraft.reference_point
    rng = np.random.default_rng(2)
    pos = step.mass.positions0.copy()
    off = np.cumsum([0] + [p.beam.n_nodes for p in step.parts])
    rest = None
    for k, part in enumerate(step.parts):  # the free nodes move, the roots stay on the body
        fn = part.layout.free_nodes
        pos[off[k] + fn] += rng.normal(scale=0.3, size=(len(fn), 3))
    m_all = spatial_inertia(*step.mass.properties(pos), ref)
    rest = m_all - sum(point_inertia(p.layout.point_masses[p.layout.free_nodes], pos[off[k] + p.layout.free_nodes], ref,
                                     p.layout.free_rotary0) for k, p in enumerate(step.parts))
    np.testing.assert_allclose(rest, step.m0, rtol=0, atol=1e-10 * np.abs(step.m0).max())


@pytest.mark.parametrize("name", ["patil_hale", "patil_hale_sbeam"])
def test_a_wing_moving_with_the_body_has_no_relative_momentum(name):
    """An undeformed wing whose nodes move with the rigid body has exactly the momentum JSBSim's rigid body gives
    its point masses and rotary inertia: i-beam (absolute nodal velocities V = Cᵀ (v + ω × r), Ω = Cᵀ ω as its
    states) and s-beam (its strain rates zero, the root moving with the body)."""
    ac = load_aircraft(aircraft_file(name, "aircraft.toml"))
    sim = FlightSimulation(ac, altitude=20000.0, symmetric=False)
    part, ref = sim.step.parts[0], ac.reference_point
    lay = part.layout
    s = np.array([-25.0, 0.4, -2.0, 0.05, -0.03, 0.02])
    y = np.zeros(part.n)
    fn = lay.free_nodes
    if hasattr(part.beam, "n_v"):
        frames = part.beam.node_frame0
        v_nodes = s[:3] + np.cross(s[3:], lay.positions0[fn] - ref)
        v6 = np.concatenate([np.einsum("nji,nj->ni", frames[fn], v_nodes), np.einsum("nji,j->ni", frames[fn], s[3:])],
                            axis=1)
        y[: part.beam.n_v] = v6.ravel()
    rigid = point_inertia(lay.point_masses[fn], lay.positions0[fn], ref, lay.free_rotary0) @ s
    np.testing.assert_allclose(part.momentum(y, s), rigid, rtol=0, atol=1e-11 * np.abs(rigid).max())


def _free_fall(aircraft, structure_dt, coupled=True, duration=2.0, jsbsim_hz=120, throttle=0.0):
    """The aircraft without air loads, released at 25 m/s from its flexible parts' 1 g sag (the HALE's wings:
    2.9 m at the tip): the wings spring up and swing about the body. Returns the histories of the total momentum
    less its start and the weight's and Earth's Coriolis impulse, and of the angular momentum about the CG less its
    start (earth axes), the largest relative momentum of the wings, and how far JSBSim's pitch rate ends each step
    from the step's end (rad/s). JSBSim steps at ``jsbsim_hz``. At a ``throttle`` the thrust's impulse (force, and
    moment about the CG, earth axes) is part of the expected change: the body's engine at its location and the
    wings' along their deformed thrust lines (the nodes' frames and positions the step ends with)."""
    sim = FlightSimulation(aircraft, altitude=20000.0, symmetric=True, aerodynamics=False,
                           substeps=int(round(structure_dt * jsbsim_hz)), jsbsim_dt=1.0 / jsbsim_hz,
                           inertial_coupling=coupled)
    sim.throttle = throttle
    sim.jsb.initialise(altitude=20000.0, speed=25.0, alpha=0.0, throttle=throttle)
    sim.settle_static()
    sim.jsb.fdm.run_ic()
    mass = aircraft.total_mass_properties()[0]
    rows = []
    follow = [0.0]
    body_thrust = np.array([-throttle * aircraft.max_thrust, 0.0, 0.0])  # forward: structural x is aft
    thrust_nodes = [(w.thrust_nodes, throttle * w.beam.thrust_load[w.thrust_nodes]) if hasattr(w, "thrust_nodes")
                    else ((), ()) for w in sim.wings]  # (an s-beam wing carries no engines)

    def thrust(st):
        """The engines' force and moment about JSBSim's CG, earth axes."""
        f, m = body_thrust.copy(), np.cross(aircraft.thrust_location - st.cg_struct, body_thrust)
        outs = sim.last_wing_outputs
        for k, out in enumerate(outs):
            nodes, loads = thrust_nodes[min(k, len(thrust_nodes) - 1)]
            for n, load in zip(nodes, loads):
                fn = out.frames[n] @ load[:3]
                f += fn
                m += np.cross(out.positions[n] - st.cg_struct, fn) + out.frames[n] @ load[3:]
        return st.rot_se @ f, st.rot_se @ m

    def sample(_rec=None):
        p, h = sim.momentum()
        st = sim.jsb.state()
        s = np.concatenate([units.body_to_struct(st.v_cg_body), units.body_to_struct(st.omega_body)])
        rel = np.linalg.norm(sim.step.momentum(s, st.cg_struct)[0] - mass * s[:3])
        rows.append((st.t, p, h, st.gravity_ned, st.latitude, rel) + thrust(st))
        if _rec is not None and coupled:
            follow[0] = max(follow[0], abs(s[4] - sim.step.last.s_end[4]))  # pitch (the plane of symmetry)

    sample()
    sim.run(duration, on_output=sample)
    t = np.array([r[0] for r in rows])
    p, h, g = (np.array([r[k] for r in rows]) for k in (1, 2, 3))
    lat = np.array([r[4] for r in rows])
    om = units.EARTH_RATE * np.stack([np.cos(lat), 0 * lat, -np.sin(lat)], axis=1)  # NED components
    f_thrust, m_thrust = (np.array([r[k] for r in rows]) for k in (6, 7))
    force = mass * g - 2.0 * np.cross(om, p) + f_thrust  # Earth-relative momentum: weight, Coriolis force, thrust

    def impulse(f):  # the trapezoidal rule over the steps
        return np.concatenate([[np.zeros(3)], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(t)[:, None], axis=0)])

    return p - p[0] - impulse(force), h - h[0] - impulse(m_thrust), max(r[5] for r in rows), follow[0]


@pytest.mark.parametrize("name", ["patil_hale", "patil_hale_sbeam"])
def test_free_fall_conserves_momentum(name):
    """With no air loads the aircraft's total momentum (JSBSim's rigid body plus the wings' relative momentum)
    changes by the weight's and the Earth's Coriolis impulse alone, and its angular momentum about the CG not at
    all. Reference: exact conservation. i-beam and s-beam wings (the s-beam's momentum comes from its strains,
    their rates and the root's drive).

    Measured over 2 s, against the wings' 74 N s relative momentum: momentum error 0.007 N s fore-aft, 0.025 N s
    vertical (i-beam; s-beam 0.015 N s); pitch angular momentum drift 0.126 N m s (s-beam 0.017) at a 25 ms step,
    0.019 (0.0014) at 8.3 ms: the step's own truncation error, second order, which the bound requires; JSBSim's
    body follows each step's end to round-off (the wrench is taken about the CG JSBSim has over the step). The
    mean-axes approximation, without the relative-motion inertia, misses most of it: the check fails without
    the coupling. Plane of symmetry only (north, down, pitch)."""
    ac = load_aircraft(aircraft_file(name, "aircraft.toml"))
    err, dh, rel, follow = _free_fall(ac, 0.025)
    assert rel > 60.0  # the wings swing hard
    assert np.abs(err[:, [0, 2]]).max() < 1e-3 * rel
    assert follow < 1e-8
    h25 = np.abs(dh[:, 1]).max()
    assert h25 < 0.3
    _, dh8, _, _ = _free_fall(ac, 1 / 120)
    assert np.abs(dh8[:, 1]).max() < 0.25 * h25  # second order: 1/9 for a third of the step
    err_mean_axes, _, _, _ = _free_fall(ac, 0.025, coupled=False)
    assert np.abs(err_mean_axes[:, 2]).max() > 0.5 * rel


def test_free_fall_with_point_masses_conserves_momentum():
    """The Helios flying wing with its 500 lb payload (aircraft/helios_payload): kinked wings carrying pods hung
    0.91 m below their joints ([masses]), released into free fall from their 1 g sag (no air, 2 s): the wings
    spring up hard (6960 N s of relative momentum). Reference: exact conservation.

    Linear momentum: measured 1.57 N s at a 25 ms step, 0.67 at 8.3 ms with JSBSim at 120 Hz, halving with
    JSBSim's step (0.35 at 240 Hz: its rectangular Euler, docs/flight.md "Limits"); bound 1e-3 of the relative
    momentum, the wings' test's. Pitch angular momentum: the pods' weight and momentum act at their offset mass
    centres (JSBSim holds each node's mass there): with the pods hung the drift is that of the same pods at their
    nodes (20.8 against 21.2 N m s; with JSBSim holding them at the nodes it was 215). The part of it that
    neither the structural nor JSBSim's step removes, 17.3 N m s at 8.3 ms and 120 to 480 Hz, is 2.5e-3 of the
    relative momentum times the 1 m chord-scale arm; bound 5e-3 of that. The mean-axes run misses most of the
    relative momentum."""
    import dataclasses

    ac = load_aircraft(aircraft_file("helios_payload", "aircraft.toml"))
    err, dh, rel, follow = _free_fall(ac, 0.025)
    assert rel > 5000.0 and follow < 1e-8
    assert np.abs(err[:, [0, 2]]).max() < 1e-3 * rel
    assert np.abs(dh[:, 1]).max() < 5e-3 * rel * 1.0
    at_nodes = dataclasses.replace(ac, wing_model=dataclasses.replace(
        ac.wing_model, masses=tuple(dataclasses.replace(p, offset=np.zeros(3)) for p in ac.wing_model.masses)))
    _, dh0, _, _ = _free_fall(at_nodes, 0.025)
    assert np.abs(dh[:, 1]).max() < 1.2 * np.abs(dh0[:, 1]).max()
    err_mean_axes, _, _, _ = _free_fall(ac, 0.025, coupled=False)
    assert np.abs(err_mean_axes[:, 2]).max() > 0.5 * rel


def _without_wing_engines(ac):
    import dataclasses

    return dataclasses.replace(ac, wing_model=dataclasses.replace(ac.wing_model, engines=()))


def test_free_fall_with_the_body_engine_at_full_throttle_conserves_momentum():
    """The Helios with its payload in free fall as above, its centre propeller (JSBSim's force on the body, 120 N,
    at the spar 5.3 m above the sagging aircraft's CG) at full throttle, the wings' engines removed: the momentum
    changes by the weight's, the Coriolis force's and the thrust's impulse (:func:`_free_fall`). Reference: exact.
    Without the thrust's impulse in the balance the error would be 240 N s.

    The thrust's moment pitches the aircraft (about 1 rad/s² … 0.3 rad/s in 2 s), and JSBSim's rectangular Euler
    steps take the rotating axes' terms at each of their starts: measured 33.6 N s at 120 Hz, 17.1 at 240 Hz,
    first order in JSBSim's step (ratio 1.6 to 2.4 accepted, as for the T-tail); what is left at a zero JSBSim
    step, 2 e(240 Hz) − e(120 Hz) = 0.5 N s, is the structural step's own: bound 1e-3 of the relative momentum,
    the test without thrust's. The pitch angular momentum less the thrust moment's impulse drifts by 78 N m s
    (56 at 240 Hz; 555 without the moment's impulse): not asserted, open (issue 27)."""
    ac = _without_wing_engines(load_aircraft(aircraft_file("helios_payload", "aircraft.toml")))
    out = {}
    for hz in (120, 240):
        err, _, rel, follow = _free_fall(ac, 0.025, jsbsim_hz=hz, throttle=1.0)
        assert rel > 5000.0 and follow < 1e-8
        out[hz] = np.abs(err[:, [0, 2]]).max()
    assert 1.6 < out[120] / out[240] < 2.4, out
    assert abs(2.0 * out[240] - out[120]) < 1e-3 * rel, out


@pytest.mark.xfail(strict=True, reason="the wings' engines: the momentum is off by 40 N s (vertical) in the first "
                                       "step at full throttle, halving with JSBSim's step (open, issue 27)")
def test_free_fall_with_the_wing_engines_at_full_throttle_conserves_momentum():
    """The Helios with its payload in free fall, its four wing propellers (follower forces at the joints, 120 N
    each) at full throttle, the centre one off: the momentum changes by the weight's, the Coriolis force's and
    the thrusts' impulse along the deformed thrust lines. Reference: exact; the bounds of the test without
    thrust. Measured (0.2 s, 25 ms step): 40.8 N s vertical in the first step at JSBSim's 120 Hz, 21.0 at 240 Hz
    (77 and 39 without the payload), linear in the throttle; 18 at an 8.3 ms step. The centre engine alone, a
    JSBSim force, has 1.5 N s in that step: the wings' thrust enters JSBSim's rectangular Euler steps through
    a path the step's balance does not model (open: compare the plugin's correction with the balance's loads
    over the first step)."""
    import dataclasses

    ac = load_aircraft(aircraft_file("helios_payload", "aircraft.toml"))
    ac = dataclasses.replace(ac, max_thrust=0.0)
    err, dh, rel, follow = _free_fall(ac, 0.025, throttle=1.0)
    assert rel > 5000.0 and follow < 1e-8
    assert np.abs(err[:, [0, 2]]).max() < 1e-3 * rel


def test_fuselage_in_the_step_free_fall_conserves_momentum():
    """The T-tail HALE, its Craig–Bampton fuselage's modes in the step, released into free fall from its wings' and
    fuselage's 1 g sag (no air, 2 s). Reference: exact conservation.

    - At the scenario's 25 ms every fuselage coordinate is quasi-static (too fast for the step against the step's
      own, light body: 12.1 Hz and up): measured 0.033 N s of momentum (the wings' relative momentum: 61 N s) and
      0.098 N m s of angular momentum; the bounds are the wings' test's.
    - At 8.3 ms the first keeps its inertia, and the release swings it at 12 Hz, the body's pitch rate with it.
      JSBSim's rectangular Euler steps take the rotating axes' terms at each of their starts, the step at its
      mid-point: 0.47 N s and 0.20 N m s at 120 Hz, halving with JSBSim's step (ratio 1.6 to 2.4 accepted); what
      is left at a zero JSBSim step, 2 e(240 Hz) − e(120 Hz), is the step's own: under 0.03 N s and 0.03 N m s."""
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
    """Both wings computed, an aileron step: the light roll channel of the body less its wings (4.7 kg m² against
    2000 kg m² with them) stays stable and the aircraft rolls; Newton converges in at most 5 iterations."""
    sim = FlightSimulation(aircraft, altitude=20000.0, symmetric=False)
    assert sim.inertial_coupling and not sim.symmetric
    sim.trim(25.0)
    recs = []
    sim.run(2.0, on_output=recs.append, control_input=lambda t: {"aileron": np.radians(5.0) if t >= 0.5 else 0.0})
    t = np.array([r["t"] for r in recs])
    phi = np.array([r["phi"] for r in recs])
    assert np.all(np.isfinite(phi)) and np.abs(phi).max() > 0.05  # it banks
    assert max(r["iterations"] for r in recs) <= 5
    rate = np.diff(phi[t > 0.6])  # smooth: the roll rate changes sign a few times, not every step
    assert np.count_nonzero(np.diff(np.sign(rate))) <= 3


def test_the_predictor_is_exact_for_a_quadratic_drift_plus_a_step_rate_alternation():
    """:func:`predicted`: a state x_k = a + b k + c k² + d (-1)^k (a smooth drift plus the mid-point rule's
    step-rate alternation) is predicted exactly from its last three changes, where the last change alone is off by
    4 d; a cubic drift e k³ leaves -12 e; with fewer changes the last change is repeated."""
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
