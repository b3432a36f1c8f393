"""Engines on flexible wings ([engines.NAME] of a wing model): their thrust follows the deformed node it is mounted
on, reaches JSBSim through the wing's loads, and flies the rigid limit."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from flexflight.errors import InputError
from flexflight.flight.aircraft import load_aircraft
from flexflight.flight.simulation import FlightSimulation, part_controls
from flexflight.model_io import load_model
from flexflight.paths import aircraft_file
from flexflight.structure.motion import rest_drive

SPEED = 40 * 0.3048  # the Helios's 40 ft/s


@pytest.fixture(scope="module")
def helios():
    return load_aircraft(aircraft_file("helios", "aircraft.toml"))


def _engine_wrench(part, out, throttle, ref):
    """The engines' force and moment about ``ref`` from the deformed frames and positions of ``out`` (the
    independent statement: each engine's undeformed thrust and offset carried by its node's rotation)."""
    beam = part.beam
    force, moment = np.zeros(3), np.zeros(3)
    for e in part.system.beam.model.engines:
        n = beam.mesh.point_nodes[e.point]
        turn = out.frames[n] @ beam.node_frame0[n].T
        f = throttle * e.max_thrust * turn @ e.direction
        x = out.positions[n] + turn @ e.offset
        force += f
        moment += np.cross(x - ref, f)
    return force, moment


def test_thrust_follows_the_deformed_node():
    """The Helios wing with its 500 lb payload and an engine hung 1 m below and 0.5 m ahead of its joint, thrust
    tilted 10 degrees up, trimmed flexibly (the joint turned by the wing's bending): the wing's loads at the
    trimmed state with the throttle less those without are the thrust carried rigidly by the joint's rotation, to round-off."""
    helios = load_aircraft(aircraft_file("helios_payload", "aircraft.toml"))
    wm = helios.wing_model
    tilt = np.radians(10.0)
    hung = dataclasses.replace(wm.engines[1], offset=np.array([-0.5, 0.0, -1.0]),
                               direction=np.array([-np.cos(tilt), 0.0, np.sin(tilt)]))
    ac = dataclasses.replace(helios, wing_model=dataclasses.replace(wm, engines=(wm.engines[0], hung)))
    sim = FlightSimulation(ac, altitude=0.0, symmetric=True)
    trim = sim.trim(SPEED)
    part, y = sim.wings[0], sim.step.states[0]
    st = sim.jsb.state()
    v_ref, _, wind, gravity = st.struct_kinematics(ac.reference_point)
    ref = ac.reference_point

    def outputs(throttle):
        return part.outputs(y, rest_drive(ref, v_ref, wind, gravity,
                                          controls=part_controls({"elevator": trim.elevator}, throttle)))

    with_thrust, without = outputs(trim.throttle), outputs(0.0)
    force, moment = _engine_wrench(part, with_thrust, trim.throttle, ref)
    joint = part.beam.mesh.point_nodes["joint"]
    assert np.linalg.norm(with_thrust.frames[joint] - part.beam.node_frame0[joint]) > 0.05  # it has turned
    np.testing.assert_allclose(with_thrust.force - without.force, force, rtol=0, atol=1e-10 * np.abs(force).max())
    np.testing.assert_allclose(with_thrust.moment - without.moment, moment, rtol=0,
                               atol=1e-10 * np.abs(moment).max())


def test_wing_engines_in_the_rigid_limit(helios):
    """The same aircraft with the five propellers' 600 N lumped in the centre force (the same thrust line while
    the wing is undeformed: all on the spar, along -x): rigid (JSBSim applies the wings' engines at their
    undeformed places) the trims are equal to round-off; through the flexible path at 1e4 times the stiffness
    (the wings carry their engines' thrust themselves) within the stiff wing's residual flexibility: 1e-5 degree
    of angle of attack and elevator, 1e-6 of throttle (measured 4e-7 deg, 5e-6 deg, 1.4e-9; the flexible wing's
    trim moves 0.04 deg)."""
    lumped = dataclasses.replace(helios, max_thrust=600.0,
                                 wing_model=dataclasses.replace(helios.wing_model, engines=()))
    assert helios.max_thrust + sum(t for _, t, _, _ in helios.wing_engines()) == pytest.approx(600.0)
    out = {}
    for name, ac in (("engines", helios), ("lumped", lumped)):
        rigid = FlightSimulation(ac, altitude=0.0, flexible=False).trim(SPEED)
        stiff = FlightSimulation(ac, altitude=0.0, symmetric=True, stiffness_scale=1e4).trim(
            SPEED, x0=[rigid.alpha, rigid.elevator, rigid.throttle])
        out[name] = (rigid, stiff)
    (r1, s1), (r0, s0) = out["engines"], out["lumped"]
    assert r1.throttle > 0.1  # the engines carry the drag
    for a, b, tol in ((r1, r0, 1e-9), (s1, s0, 1e-5)):
        assert np.degrees(abs(a.alpha - b.alpha)) < tol
        assert np.degrees(abs(a.elevator - b.elevator)) < tol
        assert abs(a.throttle - b.throttle) < 0.1 * tol


def test_engines_in_wing_files_are_checked(tmp_path):
    """Bad [engines] input: one clear error naming the file and the key."""
    base = aircraft_file("helios", "wing.toml").read_text()
    block = '[engines.joint]\npoint = "joint"\nmax_thrust = 120.0\ndirection = [-1.0, 0.0, 0.0]\n'
    assert block in base
    for bad, key in (('point = "nowhere"\nmax_thrust = 1.0\ndirection = [-1.0, 0.0, 0.0]', "engines.joint.point"),
                     ('point = "joint"\nmax_thrust = 1.0\ndirection = [0.0, 0.0, 0.0]', "engines.joint.direction"),
                     ('point = "joint"\nmax_thrust = -1.0\ndirection = [-1.0, 0.0, 0.0]', "engines.joint.max_thrust"),
                     ('point = "joint"\nmax_thrust = 1.0', "engines.joint.direction"),
                     ('point = "joint"\nmax_thrust = 1.0\ndirection = [-1.0, 0.0, 0.0]\nspin = 1', "engines.joint")):
        f = tmp_path / "wing.toml"
        f.write_text(base.replace(block, "[engines.joint]\n" + bad + "\n"))
        with pytest.raises(InputError) as err:
            load_model(f)
        assert key in str(err.value) and "wing.toml" in str(err.value)

