"""The Helios flying wing (aircraft/helios): a whole flying wing as one flexible member tree equals the mirrored
pair, and the shipped scenarios' trims (docs/validation/helios_trim.md has the payload sweep)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from flexflight.flight.aircraft import load_aircraft, mirror_wing
from flexflight.flight.simulation import FlightSimulation
from flexflight.paths import aircraft_file

SPEED = 40 * 0.3048  # 40 ft/s


def whole_tree(semi):
    """The semi-wing and its mirror image as one member tree rooted at the centre (its left half's names with
    ``_left``; the left surface's flap keeps the right one's name: the flaps move together as the elevator)."""
    left = mirror_wing(semi)
    root = semi.supports[0].point
    name = {p: (p if p == root else f"{p}_left") for p in left.points}
    members = tuple(dataclasses.replace(m, name=f"{m.name}_left", start=name[m.start], end=name[m.end])
                    for m in left.members)
    masses = tuple(dataclasses.replace(pm, name=f"{pm.name}_left", point=name[pm.point]) for pm in left.masses)
    engines = tuple(dataclasses.replace(e, name=f"{e.name}_left", point=name[e.point]) for e in left.engines)
    surfaces = tuple(dataclasses.replace(s, name=f"{s.name}_left", members=tuple(f"{m}_left" for m in s.members),
                                         flap=semi.aero.surfaces[k].flap)
                     for k, s in enumerate(left.aero.surfaces))
    points = dict(semi.points) | {name[p]: x for p, x in left.points.items()}
    return dataclasses.replace(semi, points=points, members=semi.members + members, masses=semi.masses + masses,
                               engines=semi.engines + engines,
                               aero=dataclasses.replace(semi.aero, surfaces=semi.aero.surfaces + surfaces))


@pytest.fixture(scope="module")
def helios():
    return load_aircraft(aircraft_file("helios_payload", "aircraft.toml"))


def test_whole_flying_wing_as_one_tree_equals_the_mirrored_pair(helios):
    """Reference: the same structure (the tree's root node carries both halves' root cells and the halves meet
    clamped there; each half's masses and engines); the flexible trim, 500 lb, within 1e-6 deg and the tip within 1e-6 m, the trims' tolerance
    (1e-13 on the accelerations, flexflight.flight.simulation.TRIM_TOL)."""
    tree = dataclasses.replace(helios, wing_model=whole_tree(helios.wing_model), wing_mirror=False)
    assert len(tree.wing_models()) == 1 and not tree.symmetric_about_xz()
    rig = FlightSimulation(helios, altitude=0.0, flexible=False).trim(SPEED)
    x0 = [rig.alpha, rig.elevator, rig.throttle]
    pair = FlightSimulation(helios, altitude=0.0, flexible=True)
    a = pair.trim(SPEED, x0=x0)
    one = FlightSimulation(tree, altitude=0.0, flexible=True)
    b = one.trim(SPEED, x0=x0)
    assert np.degrees(abs(a.alpha - b.alpha)) < 1e-6
    assert np.degrees(abs(a.elevator - b.elevator)) < 1e-6
    tip_pair = pair.last_wing_outputs[0].positions[:, 2].max()
    tip_tree = one.last_wing_outputs[0].positions[:, 2].max()
    assert tip_tree == pytest.approx(tip_pair, abs=1e-6)
    assert tip_pair > 7.0  # the 500 lb wing bends a lot


def test_side_pods_ride_on_the_flexible_wing(helios):
    """The side pods are point masses of the wing model (not of the body): the aircraft's mass is the wing's
    sections, its pods and the body's masses, and JSBSim's wing point masses include the pods at their centres,
    0.9144 m below the joints."""
    wm = helios.wing_model
    semi_span_mass = sum(wm.sections[m.section].mass_per_length
                         * np.linalg.norm(wm.points[m.end] - wm.points[m.start]) for m in wm.members)
    pods = sum(p.mass for p in wm.masses)
    body = sum(m for _, m, _ in helios.masses)
    total = helios.total_mass_properties()[0]
    assert total == pytest.approx(2 * (semi_span_mass + pods) + body, rel=1e-12)
    pts = helios.wing_point_masses()
    joint = wm.points["joint"]
    name, m, x = min(pts, key=lambda p: np.linalg.norm(p[2][:2] - joint[:2]))
    assert m > pods
    np.testing.assert_allclose(x, joint + [0.0, 0.0, -0.9144 * pods / m], atol=1e-12)
