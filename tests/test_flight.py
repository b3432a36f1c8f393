"""The JSBSim plugin: conversions, the generated aircraft, trim, the coupling checks, scenarios and `run`."""

from __future__ import annotations

import csv
import dataclasses
import json

import numpy as np
import pytest

from flexflight.cli import main
from flexflight.errors import InputError
from flexflight.flight import units
from flexflight.aero.rigid import RigidAero
from flexflight.flight.aircraft import load_aircraft, rigid_aero, surface_controls
from flexflight.flight.jsbsim import JSBSimModel
from flexflight.flight.scenario import load_scenario
from flexflight.flight.simulation import FlightSimulation
from flexflight.paths import aircraft_file, scenarios_dir

AIRCRAFT = aircraft_file("patil_hale", "aircraft.toml")


@pytest.fixture(scope="module")
def aircraft():
    return load_aircraft(AIRCRAFT)


def test_unit_conversions_and_frames():
    assert units.m_to_ft(0.3048) == pytest.approx(1.0)
    assert units.n_to_lbf(4.4482216152605) == pytest.approx(1.0)
    assert units.kg_to_lbm(0.45359237) == pytest.approx(1.0)
    assert units.slugft3_to_kgm3(0.0023769) == pytest.approx(1.2250, rel=1e-4)  # sea-level density
    # structural (x aft, y right, z up) <-> body (x fwd, y right, z down): a half turn about y
    assert np.allclose(units.struct_to_body([1.0, 2.0, 3.0]), [-1.0, 2.0, -3.0])
    assert np.linalg.det(units.STRUCT_TO_BODY) == pytest.approx(1.0)
    r = units.body_to_earth(0.1, -0.2, 0.7)
    assert np.allclose(r @ r.T, np.eye(3)) and np.linalg.det(r) == pytest.approx(1.0)
    # nose up by theta: the body x axis points up (-z in NED)
    assert np.allclose(units.body_to_earth(0.0, 0.3, 0.0) @ [1, 0, 0], [np.cos(0.3), 0, -np.sin(0.3)])
    # structural z (up) is earth -z in level flight
    assert np.allclose(units.struct_to_earth(0.0, 0.0, 0.0) @ [0, 0, 1], [0, 0, -1])


def test_jsbsim_mass_properties_equal_ours(aircraft):
    """Total mass, CG and inertia JSBSim computes from the generated XML (empty mass + one point mass per
    wing node) equal the undeformed model's (JSBSim keeps ~9 significant digits in the XML)."""
    jsb = JSBSimModel(aircraft)
    jsb.initialise(altitude=1000.0, speed=20.0, alpha=0.0)
    m, cg, j = aircraft.total_mass_properties()
    assert units.SLUG * jsb.get("inertia/mass-slugs") == pytest.approx(m, rel=1e-7)
    cg_j = units.INCH * np.array([jsb.get(f"inertia/cg-{a}-in") for a in "xyz"])
    assert np.allclose(cg_j, cg, atol=1e-6)
    jb = units.STRUCT_TO_BODY @ j @ units.STRUCT_TO_BODY
    for name, ours in (("ixx", jb[0, 0]), ("iyy", jb[1, 1]), ("izz", jb[2, 2])):
        theirs = jsb.get(f"inertia/{name}-slugs_ft2") * units.SLUG * units.FT ** 2
        assert theirs == pytest.approx(ours, rel=1e-6)
    # the whole tensor, products of inertia included (JSBSim's own body-axis matrix)
    jj = np.array(np.asarray(jsb.fdm.get_mass_balance().get_J()).tolist(), float) * units.SLUG * units.FT ** 2
    assert np.abs(jj - jb).max() <= 1e-6 * np.abs(jb).max()
    assert abs(jb[0, 2]) > 1e-3  # the fin and tail make a product of inertia to check


@pytest.mark.parametrize("alpha_deg, q, controls", [(4.0, 0.0, {}), (-3.0, 0.05, {"elevator": 0.05}),
                                                    (8.0, -0.02, {"aileron": 0.03, "rudder": -0.02})])
def test_jsbsim_rigid_aero_equals_strip_model(aircraft, alpha_deg, q, controls):
    """JSBSim's aerodynamic force and moment (its tables and derivatives) equal the strip model of the
    undeformed aircraft: exactly on the alpha grid for the tables (4, -3, 8 degrees are grid points),
    and to first order in the rates and controls (tolerance 1e-3 of the lift: the strip loads are
    nonlinear in q and the flap angles, the tables linear)."""
    speed, alt = 20.0, 1000.0
    jsb = JSBSimModel(aircraft)
    a = np.radians(alpha_deg)
    jsb.initialise(altitude=alt, speed=speed, alpha=a, controls=controls)
    jsb.set("ic/q-rad_sec", q)
    jsb.fdm.run_ic()
    st = jsb.state()
    f_j = units.LBF * np.array([jsb.get(f"forces/fb{c}-aero-lbs") for c in "xyz"])
    ra = rigid_aero(aircraft, st.density)
    # JSBSim's initial u, w are the CG's velocity; the aircraft turns about the CG, so the reference
    # point moves with v_cg + omega x (ref - cg) (the tables are built the same way)
    v_cg = units.body_to_struct(speed * np.array([np.cos(a), 0.0, np.sin(a)]))
    omega = units.body_to_struct(np.array([0.0, q, 0.0]))
    cg = aircraft.total_mass_properties()[1]
    assert np.linalg.norm(aircraft.reference_point - cg) > 0.3  # the rate terms are exercised
    f_s, _ = ra.loads(v_cg + np.cross(omega, aircraft.reference_point - cg), omega, np.zeros(3),
                      surface_controls(controls))
    f_b = units.struct_to_body(f_s)
    lift_scale = 0.5 * st.density * speed ** 2 * aircraft.area
    assert np.abs(f_j - f_b).max() <= 1e-3 * lift_scale


def test_stiff_wings_reproduce_plain_jsbsim(aircraft):
    """Coupling check: with the wing stiffness x 1e4 and quasi-steady strips, the coupled aircraft flies
    plain JSBSim's trajectory through an elevator doublet (rigid trim for both). Plain JSBSim integrates
    its loads with rectangular Euler; the coupled step takes them at its mid-point (linearised in the
    body's velocity change), so the two differ at first order in the step, d = a + b h: measured at
    1/60 and 1/120 s, the difference must fall, and its limit a = 2 d(h/2) - d(h) is the stiff wing's
    residual deflection and the strip loads' nonlinearity in the rates, which the tables linearise:
    within 2e-4 rad in alpha. The altitude within 2 cm at both steps."""
    qs = dataclasses.replace(aircraft, unsteady="quasi_steady",
                             wing_model=dataclasses.replace(aircraft.wing_model, aero=dataclasses.replace(
                                 aircraft.wing_model.aero, unsteady="quasi_steady")))
    doublet = lambda t: {"elevator": np.radians(2.0) if 0.5 <= t < 1.0 else (-np.radians(2.0) if 1.0 <= t < 1.5
                                                                            else 0.0)}  # noqa: E731
    d_alpha = {}
    for hz in (60, 120):
        out = {}
        for flex in (False, True):
            sim = FlightSimulation(qs, altitude=20000.0, flexible=flex, stiffness_scale=1e4, jsbsim_dt=1 / hz,
                                   substeps=1)
            sim.trim(25.0, flexible=False, x0=[0.127, -0.017, 0.089])
            rec = []
            sim.run(3.0, on_output=rec.append, control_input=doublet)
            out[flex] = rec
        a0 = np.array([r["alpha"] for r in out[False]])
        a1 = np.array([r["alpha"] for r in out[True]])
        h0 = np.array([r["altitude"] for r in out[False]])
        h1 = np.array([r["altitude"] for r in out[True]])
        assert np.ptp(a0) > 0.01  # the doublet moves the aircraft
        assert np.abs(h1 - h0).max() < 0.02
        d_alpha[hz] = np.abs(a1 - a0).max()
    assert d_alpha[120] < 0.8 * d_alpha[60]  # the integrators' difference falls with the step
    assert 2.0 * d_alpha[120] - d_alpha[60] < 2e-4


def test_the_trimmed_wing_is_at_its_equations_steady_state(aircraft):
    """The flexible trim leaves each i-beam wing at the steady state of its first-order equations, r(y) = 0 in
    the trimmed drive, not only at its static equilibrium with the uniform translation's velocities (those
    satisfy the equations to the discretisation of the velocity-strain compatibility: 5.4e-7 of the step's
    residual scale, 0.27 N of internal force, 0.94 mm at the tip on 16 elements, second order in the mesh).
    The step's residual from the trimmed state with the body held (x = yⁿ, Δs = 0: g = -r) is at round-off of
    its scale. From it the main job's calm flight before the gust is steady: the load factor's second difference
    over the first 1.5 s is below 2e-5 (measured 3.4e-6), where the remainder set the near-rigid axial modes
    ringing at the step rate, 1e-3 from step to step, undamped by the mid-point rule."""
    from flexflight.structure.motion import StepMotion

    sim = FlightSimulation(aircraft, altitude=20000.0, symmetric=True, substeps=6)
    sim.trim(25.0)
    part, y = sim.step.parts[0], sim.step.states[0]
    st = sim.jsb.state()
    ref = aircraft.reference_point
    v, w, wind, gravity = st.struct_kinematics(ref)
    motion = StepMotion(t=0.0, h=sim.dt, s_a=np.concatenate([v, w]), gravity=gravity, wind=wind, ref=ref,
                        cg=st.cg_struct, controls=surface_controls(sim.controls))
    g_norm, _, level = part.evaluate(part.begin(y, motion), y, np.zeros(6), False, np.empty(part.n))
    assert g_norm < 1e-12 * level
    rec = []
    sim.run(1.5, on_output=rec.append)
    n = np.array([r["load_factor"] for r in rec])
    assert np.abs(np.diff(n, 2)).max() < 2e-5


def test_flexible_trim_stays_trimmed(aircraft):
    """No gust, no input: from the flexible trim the aircraft keeps its angle of attack, altitude and
    wing deflection (drift limits: 1e-3 rad, 0.1 m, 1 cm over 2 s -- the explicit parts of the exchange
    are the only sources)."""
    sim = FlightSimulation(aircraft, altitude=20000.0, flexible=True, jsbsim_dt=1 / 60, substeps=1)
    tr = sim.trim(25.0, x0=[0.154, -0.107, 0.038])
    assert tr.flexible and tr.residual < 1e-6
    rpm0 = np.array([e["rpm"] for e in sim.jsb.engine_states()])
    rec, rpm = [], []

    def record(r):
        rec.append(r)
        rpm.append([e["rpm"] for e in sim.jsb.engine_states()])

    sim.run(2.0, on_output=record)
    alpha = np.array([r["alpha"] for r in rec])
    alt = np.array([r["altitude"] for r in rec])
    tip = np.array([r["tip"] for r in rec])
    assert np.abs(alpha - tr.alpha).max() < 1e-3
    assert np.abs(alt - 20000.0).max() < 0.1
    assert np.abs(tip - tr.tip_displacement).max() < 0.01
    # the trim leaves the propellers at their steady state: their speed follows only the airspeed's drift
    # (2e-4 m/s: 0.01 rpm); measured 1.5e-6 of the 1478 rpm. One not settled would run away from it
    # at (P_motor - P_absorbed) / (I Omega) -- a 1 % power mismatch moves it 0.7 rpm/s.
    assert rpm0.min() > 1000.0 and np.abs(np.array(rpm) / rpm0 - 1.0).max() < 1e-5
    # the flexible aircraft trims at a higher angle of attack than the rigid one (the bent wing's lift
    # is tilted inboard, and twist-down of the swept-up tips)
    rigid = FlightSimulation(aircraft, altitude=20000.0, flexible=False).trim(25.0)
    assert tr.alpha > rigid.alpha


def _scenario(tmp_path, **run):
    text = (scenarios_dir() / "hale_gust.toml").read_text()
    text = text.replace("duration = 8.0", f"duration = {run.get('duration', 0.5)}")
    (tmp_path / "s.toml").write_text(text.replace('aircraft = "patil_hale"', f'aircraft = "{AIRCRAFT.parent}"'))
    return tmp_path / "s.toml"


def test_run_cli_writes_history_as_it_goes(tmp_path, capsys):
    path = _scenario(tmp_path, duration=0.5)
    out = tmp_path / "h.csv"
    code = main(["run", str(path), "--out", str(out), "--json"])
    summary = json.loads(capsys.readouterr().out)
    assert code == 0
    rows = list(csv.DictReader(out.open()))
    assert len(rows) == 10  # 0.5 s of 50 ms structural steps
    assert {"t", "alpha", "altitude", "load_factor", "tip", "root_moment", "lift_0"} <= set(rows[0])
    assert summary["sim_time_s"] == pytest.approx(0.5)
    assert summary["max_tip_deflection_m"] == pytest.approx(max(abs(float(r["tip"])) for r in rows))
    assert summary["trim"]["alpha_deg"] > summary["trim"]["rigid_alpha_deg"]
    rpm = summary["trim"]["propeller_rpm"]  # the counter-rotating pair, at one speed
    assert len(rpm) == 2 and rpm[0] == pytest.approx(rpm[1], rel=1e-12) and 1000.0 < rpm[0] < 2500.0


@pytest.mark.parametrize("edit, key", [
    (("[flight]", "[flight]\nspam = 1"), "flight.spam"),
    (('aircraft = "patil_hale"', 'aircraft = "nope"'), "aircraft"),
    (("speed = 25.0", "speed = -1.0"), "flight.speed"),
    (("duration = 8.0", "duration = 0"), "run.duration"),
    (('trim = "flexible"', 'trim = "wobbly"'), "flight.trim"),
    (("gradient = 10.0", "gradient = -10.0"), "gust"),
    (("structure_dt = 0.05", "structure_dt = 0.02"), "run.structure_dt"),
])
def test_bad_scenario_names_the_key(tmp_path, edit, key):
    text = (scenarios_dir() / "hale_gust.toml").read_text().replace(*edit)
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(InputError) as err:
        load_scenario(p)
    assert key in str(err.value) and "bad.toml" in str(err.value)


def test_structural_failure_stops_the_run_and_keeps_the_history(tmp_path, capsys):
    """A bending-moment limit between the trimmed root moment (2561 N m) and its gust peak (2709 N m) stops the run with exit
    status 4 and a message naming the wing and the limit; the rows written so far stay on disk as the history's
    partial (h.partial.csv, its last line saying why), and h.csv is not made."""
    text = AIRCRAFT.read_text().replace('cd0 = 0.01\n\n[surfaces.htail]',
                                        'cd0 = 0.01\nbending_moment_limit = 2620.0\n\n[surfaces.htail]')
    adir = tmp_path / "hale"
    adir.mkdir()
    (adir / "aircraft.toml").write_text(text)
    (adir / "wing.toml").write_text((AIRCRAFT.parent / "wing.toml").read_text())
    sc = (scenarios_dir() / "hale_gust.toml").read_text().replace('aircraft = "patil_hale"', f'aircraft = "{adir}"')
    sc = sc.replace("duration = 8.0", "duration = 3.0")
    (tmp_path / "s.toml").write_text(sc)
    out = tmp_path / "h.csv"
    code = main(["run", str(tmp_path / "s.toml"), "--out", str(out), "--json"])
    err = capsys.readouterr().err
    assert code == 4
    assert "structural failure" in err and "bending_moment_limit" in err and "wing_" in err
    partial = tmp_path / "h.partial.csv"
    assert not out.exists() and str(partial) in err
    lines = partial.read_text().splitlines()
    assert lines[-1].startswith("# partial: structural failure at t = ") and lines[-1].endswith("(exit status 4)")
    rows = list(csv.DictReader(lines[:-1]))
    assert 1.6 < float(rows[-1]["t"]) < 3.0  # the gust reaches the wing after 1.6 s; the run stopped inside it


def test_second_aircraft_uses_the_same_definitions(tmp_path, capsys):
    """The T-tail HALE (dihedral wings of two members, a T-tail, sea level) goes through the same
    definition, JSBSim generation, flexible trim and run: its JSBSim mass equals ours, it trims
    above its rigid incidence and flies its scenario."""
    a = load_aircraft(aircraft_file("ttail_hale", "aircraft.toml"))
    jsb = JSBSimModel(a)
    jsb.initialise(altitude=0.0, speed=10.0, alpha=0.0)
    m, cg, _ = a.total_mass_properties()
    assert units.SLUG * jsb.get("inertia/mass-slugs") == pytest.approx(m, rel=1e-7)
    assert len(a.wing_point_masses()) == 34
    text = (scenarios_dir() / "ttail_hale_gust.toml").read_text().replace("duration = 8.0", "duration = 0.5")
    text = text.replace('aircraft = "ttail_hale"', f'aircraft = "{aircraft_file("ttail_hale", "aircraft.toml").parent}"')
    (tmp_path / "t.toml").write_text(text)
    code = main(["run", str(tmp_path / "t.toml"), "--out", str(tmp_path / "t.csv"), "--json"])
    s = json.loads(capsys.readouterr().out)
    assert code == 0
    assert s["trim"]["alpha_deg"] > s["trim"]["rigid_alpha_deg"] and 1.0 < s["trim"]["tip_displacement_m"] < 8.0


def test_jsbsim_own_gust_reaches_the_wings(tmp_path, capsys):
    """JSBSim's own (uniform, time-based) cosine gust, set through the scenario's [jsbsim] table, is
    part of the wind the plugin reads: the flexible aircraft's load factor and wing respond."""
    text = (scenarios_dir() / "hale_gust.toml").read_text()
    text = text[:text.index("[gust]")] + text[text.index("[run]"):]  # no gust field of ours
    text = text.replace('aircraft = "patil_hale"', f'aircraft = "{AIRCRAFT.parent}"').replace("duration = 8.0",
                                                                                            "duration = 2.0")
    text += '''
[jsbsim]
"atmosphere/cosine-gust/startup-duration-sec" = 0.3
"atmosphere/cosine-gust/steady-duration-sec" = 0.2
"atmosphere/cosine-gust/end-duration-sec" = 0.3
"atmosphere/cosine-gust/magnitude-ft_sec" = 5.0
"atmosphere/cosine-gust/frame" = 2
"atmosphere/cosine-gust/Z-velocity-ft_sec" = -1.0
"atmosphere/cosine-gust/start" = 1
'''
    (tmp_path / "j.toml").write_text(text)
    out = tmp_path / "j.csv"
    assert main(["run", str(tmp_path / "j.toml"), "--out", str(out), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    rows = list(csv.DictReader(out.open()))
    assert s["max_load_factor"] - float(rows[0]["load_factor"]) > 0.02
    assert max(float(r["tip"]) for r in rows) > float(rows[0]["tip"]) + 0.01


def test_bad_jsbsim_property_names_the_key(tmp_path):
    text = (scenarios_dir() / "hale_gust.toml").read_text() + '\n[jsbsim]\n"not a property" = 1.0\n'
    (tmp_path / "b.toml").write_text(text)
    with pytest.raises(InputError, match="jsbsim.not a property"):
        load_scenario(tmp_path / "b.toml")


@pytest.mark.parametrize("edit, key", [
    (("[reference]", "[reference]\nspam = 1"), "reference.spam"),
    (('mirror = true\nunsteady = "wagner"', 'mirror = "yes"\nunsteady = "wagner"'), "wing.mirror"),
    (('unsteady = "wagner"', 'unsteady = "vortex"'), "wing.unsteady"),
    (("strips = 5\ncd0 = 0.01\nflap = \"elevator\"", "strips = 0\ncd0 = 0.01\nflap = \"elevator\""),
     "surfaces.htail.strips"),
    (("mass = 50.0", "mass = \"heavy\""), "masses.payload.mass"),
    (('model = "wing.toml"', 'model = "nope.toml"'), "wing.model"),
])
def test_bad_aircraft_names_the_key(tmp_path, edit, key):
    text = AIRCRAFT.read_text()
    assert edit[0] in text
    (tmp_path / "aircraft.toml").write_text(text.replace(*edit))
    (tmp_path / "wing.toml").write_text((AIRCRAFT.parent / "wing.toml").read_text())
    with pytest.raises(InputError) as err:
        load_aircraft(tmp_path / "aircraft.toml")
    assert key in str(err.value) and "aircraft.toml" in str(err.value)


def test_geometry_for_observers_follows_the_deformed_wing(aircraft):
    """sim.geometry(): the wing lines are the last step's deformed nodes (chord 1 m apart), and
    pose() places the structural origin so that the CG is at the run's earth position."""
    sim = FlightSimulation(aircraft, altitude=20000.0)
    sim.trim(25.0)
    sim.run(0.05)
    g = sim.geometry()
    le, te = g["wings"]["wing_right"]
    out = sim.last_wing_outputs[0]
    nodes = sim.wings[0].layout.strip_nodes
    assert np.allclose(0.5 * (le + te), out.positions[nodes], atol=1e-12)  # elastic axis at mid-chord
    assert np.allclose(np.linalg.norm(te - le, axis=1), 1.0, atol=1e-12)
    assert le[-1, 2] > 5.0  # the trimmed tip is several metres up (Patil 2001: about 7.8 m)
    assert np.allclose(g["wing_lift"]["wing_right"], out.lift_per_span)
    rot, origin = sim.pose()
    cg = sim.jsb.state().cg_struct
    assert np.allclose(origin + rot @ cg, sim.position_ned, atol=1e-9)


def test_symmetric_flight_computes_one_wing_and_equals_two(aircraft):
    """The shipped gust is symmetric: the run mirrors the right wing instead of computing the left.
    The two-wing run is symmetric only to its Newton tolerance (1e-8 of the step's force level): it
    drifts to a roll angle of 7e-7 rad over these 3 s (the mirrored run to 1.2e-7, from JSBSim's
    round-off alone). The two agree to well above that asymmetry level and well below the gust's
    effect: 1e-5 in load factor and angle of attack, 1e-4 m at the tip."""
    from flexflight.flight.run import is_symmetric

    sc = load_scenario(scenarios_dir() / "hale_gust.toml")
    assert is_symmetric(sc, aircraft)
    assert not is_symmetric(dataclasses.replace(sc, jsbsim_properties=(("atmosphere/psiw-rad", 1.0),)), aircraft)
    out = {}
    for sym in (False, True):
        sim = FlightSimulation(aircraft, altitude=sc.altitude, gust=sc.gust, symmetric=sym)
        assert sim.symmetric == sym
        sim.trim(sc.speed)
        recs = []
        sim.run(3.0, on_output=recs.append)
        out[sym] = {k: np.array([r[k] for r in recs]) for k in ("load_factor", "alpha", "tip", "phi", "east")}
    # in the plane up to JSBSim's own round-off (its point-mass sums leave a CG y of ~1e-16 m)
    assert np.abs(out[True]["phi"]).max() < 1e-6 and np.abs(out[True]["east"]).max() < 1e-4
    assert np.abs(out[True]["load_factor"] - out[False]["load_factor"]).max() < 1e-5
    assert np.abs(out[True]["alpha"] - out[False]["alpha"]).max() < 1e-5
    assert np.abs(out[True]["tip"] - out[False]["tip"]).max() < 1e-4
    assert out[True]["load_factor"].max() > out[True]["load_factor"][0] + 0.05  # the gust was met
    with pytest.raises(ValueError, match="aileron"):
        sim.run(0.05, control_input=lambda t: {"aileron": 0.01})


def test_structure_weighs_the_aircraft_as_jsbsim_does(aircraft):
    """In a trimmed steady state JSBSim's total force over its mass is minus the apparent gravity
    (gravitation less the Earth's centrifugal relief, 0.034 m/s^2 at the equator: 0.35 % of g). The
    structure's specific force (Earth-relative acceleration minus FlightState.gravity_ned) must equal
    it to the trim's residual (1e-9 g), and the bare gravitation would miss it by that 0.35 %."""
    sim = FlightSimulation(aircraft, altitude=20000.0, flexible=False)
    sim.trim(25.0)
    st, g = sim.jsb.state(), sim.jsb.get
    jsb = units.body_to_struct(units.ft_to_m(np.array([g(f"forces/fb{c}-total-lbs") for c in "xyz"]))
                               / g("inertia/mass-slugs"))
    ours, _ = st.struct_specific_force(st.cg_struct)
    assert np.abs(ours - jsb).max() < 1e-8 * units.G0
    w2r = units.EARTH_RATE ** 2 * st.radius
    assert abs(np.linalg.norm(jsb) - (st.gravity - w2r)) < 1e-8 * units.G0
    assert w2r > 3e-3 * st.gravity  # the relief is real at this latitude (the equator)


def test_symmetry_predicates():
    """Which gusts and aircraft are mirror-symmetric about the x-z plane (the one-wing shortcut)."""
    from flexflight.aero.gusts import CompositeGust, NoGust, OneMinusCosine, symmetric_about_xz

    base = dict(amplitude=1.0, gradient=5.0, direction=(0, 0, -1), front=(10, 0, 0), normal=(-1, 0, 0))
    assert symmetric_about_xz(None) and symmetric_about_xz(NoGust()) and symmetric_about_xz(OneMinusCosine(**base))
    assert symmetric_about_xz(OneMinusCosine(**base, lateral_axis=(0, -1, 0), lateral_wavelength=30.0))
    for change in ({"direction": (0, 0.6, -0.8)}, {"front": (10, 2, 0)}, {"normal": (-0.8, 0.6, 0)}):
        assert not symmetric_about_xz(OneMinusCosine(**{**base, **change}))
    assert not symmetric_about_xz(OneMinusCosine(**base, lateral_axis=(0, 0.6, 0.8), lateral_wavelength=30.0))
    assert not symmetric_about_xz(CompositeGust([OneMinusCosine(**base), OneMinusCosine(**{**base, "front": (0, 1, 0)})]))
    a = load_aircraft(aircraft_file("patil_hale", "aircraft.toml"))
    assert a.symmetric_about_xz()
    right, left = a.engines
    for change in ({"wing_root": np.array([0.0, 0.5, 0.0])}, {"thrust_location": np.array([0.0, 1.0, 0.0])},
                   {"masses": (("pod", 5.0, np.array([0.0, 2.0, 0.0])),)}, {"wing_mirror": False},
                   {"surfaces": (dataclasses.replace(a.surfaces[0], mirror=False),)},
                   {"engines": (right, dataclasses.replace(left, sense=right.sense))},
                   {"engines": (right,)}):
        assert not dataclasses.replace(a, **change).symmetric_about_xz(), change


def _strip_parts(a, density=0.0889):
    """The HALE's undeformed strip sets one by one (wings, then every rigid surface half)."""
    from flexflight.aero.strip import StripAero
    from flexflight.beams.ibeam import IBeamSystem
    from flexflight.flight.aircraft import surface_models

    plist = []
    for _, wm in a.wing_models():
        wm = dataclasses.replace(wm, aero=dataclasses.replace(wm.aero, unsteady="quasi_steady"))
        beam = IBeamSystem(wm)
        st = StripAero(beam, wm.aero, density=density, unsteady="quasi_steady")
        plist.append((st, beam.node_frame0[st.nodes], a.wing_root + beam.x0[st.nodes] - beam.x0[beam.root]))
    for surf in a.surfaces:
        for sm in surface_models(surf):
            beam = IBeamSystem(sm)
            st = StripAero(beam, sm.aero, density=density, unsteady="quasi_steady")
            plist.append((st, beam.node_frame0[st.nodes], beam.x0[st.nodes]))
    return plist


def test_concatenated_strips_equal_their_parts():
    """RigidAero evaluates all its surfaces as one strip set: the loads equal the sum of the parts' one by one
    (round-off), with flaps remapped to the union of names."""
    a = load_aircraft(aircraft_file("patil_hale", "aircraft.toml"))
    plist = _strip_parts(a)
    merged = RigidAero(a.reference_point, plist)
    ctrl = surface_controls({"elevator": 0.05, "aileron": -0.03, "rudder": 0.02})
    args = (np.array([-25.0, 1.0, -2.0]), np.array([0.05, -0.1, 0.02]), np.zeros(3), ctrl)
    fm, mm = merged.loads(*args)
    fp, mp = np.zeros(3), np.zeros(3)
    for part in plist:
        f, m = RigidAero(a.reference_point, [part]).loads(*args)
        fp, mp = fp + f, mp + m
    assert np.allclose(fm, fp, rtol=1e-12, atol=1e-10) and np.allclose(mm, mp, rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("include_wings", [False, True])
def test_load_jacobian_equals_complex_steps_and_differences(aircraft, include_wings):
    """RigidAero.load_jacobian (central differences in one compiled pass, what the wing-body step linearises
    JSBSim's loads with) equals six complex-step calls of ``loads`` (exact to round-off) within the central
    differences' error: O(h²) truncation and O(ε/h) round-off for the relative step h = 1e-6 of its kernel, 1e-10 of
    the largest derivative with a margin; the same differences taken in NumPy with another step agree to their
    truncation error; some columns only (symmetric flight's) are those columns of it exactly, the others zero."""
    from flexflight.aero.strip import ALL_COLUMNS

    ra = rigid_aero(aircraft, 0.0889, include_wings=include_wings)
    rng = np.random.default_rng(7)
    ctrl = surface_controls({"elevator": 0.05, "aileron": -0.03, "rudder": 0.02})
    s = np.array([-25.0, 0.5, -2.0, 0.0, 0.0, 0.0]) + rng.normal(size=6) * [1.0, 1.0, 1.0, 0.05, 0.05, 0.05]
    wind = rng.normal(size=3)
    k = ra.load_jacobian(s[:3], s[3:], wind, ctrl, ALL_COLUMNS)
    cols = np.array([0, 2, 4])
    some = ra.load_jacobian(s[:3], s[3:], wind, ctrl, cols)
    np.testing.assert_array_equal(some[:, cols], k[:, cols])
    assert not some[:, [1, 3, 5]].any()
    cs, fd = np.empty((6, 6)), np.empty((6, 6))
    for j in range(6):
        sj = s.astype(complex)
        sj[j] += 1e-30j
        f, m = ra.loads(sj[:3], sj[3:], wind, ctrl)
        cs[:, j] = np.concatenate([f.imag, m.imag]) / 1e-30
        e = np.zeros(6)
        e[j] = 1e-5
        fp, mp = ra.loads(*np.split(s + e, 2), wind, ctrl)
        fm, mm = ra.loads(*np.split(s - e, 2), wind, ctrl)
        fd[:, j] = np.concatenate([fp - fm, mp - mm]) / 2e-5
    scale = np.abs(cs).max()
    assert scale > 1.0
    assert np.abs(k - cs).max() <= 1e-10 * scale
    assert np.abs(k - fd).max() <= 1e-6 * scale


def test_tail_correction_equals_its_two_evaluations(aircraft):
    """RigidAero.tail_correction of the undeformed tail (both columns in one compiled pass) equals the NumPy
    evaluation of its two terms (RigidAero.strip_loads, StripAero.evaluate_global): the strips' loads in the
    motion with the gust less those at the tables' velocity without it, at a seeded random motion with the
    flaps deflected and every strip inside a 1-cos gust; the compiled kernel is complex-safe."""
    from flexflight.aero.gusts import OneMinusCosine

    ra = rigid_aero(aircraft, 0.0889, include_wings=False)
    gust = OneMinusCosine(amplitude=3.0, gradient=30.0, direction=np.array([0.2, 0.3, 1.0]) / np.linalg.norm([0.2, 0.3, 1.0]),
                          front=(40.0, 0.0, 0.0), normal=(1.0, 0.0, 0.0))
    rng = np.random.default_rng(11)
    ctrl = surface_controls({"elevator": 0.04, "rudder": -0.02})
    v = np.array([25.0, 0.0, -2.0]) + rng.normal(size=3)
    v_tab, w, wind = v + 0.3 * rng.normal(size=3), 0.05 * rng.normal(size=3), 0.5 * rng.normal(size=3)
    assert np.abs(gust.velocity(0.3, ra.leading_edges)).min(axis=0)[2] > 0.1  # every strip in the gust
    f, m = ra.tail_correction(v, v_tab, w, wind, ctrl, gust, 0.3)

    def total(v_ref, g):
        fs, ms, pos = ra.strip_loads(v_ref, w, wind, ctrl, gust=g, t=0.3)
        return np.concatenate([fs.sum(axis=0), (np.cross(pos - ra.ref, fs) + ms).sum(axis=0)])

    f1, f0 = total(v, gust), total(v_tab, None)
    scale = np.abs(f1).max()
    assert np.abs(f1 - f0).max() > 1e-2 * scale  # a correction to check
    assert np.abs(np.concatenate([f, m]) - (f1 - f0)).max() <= 1e-12 * scale
    args = (ra.frames, ra.offsets, v, v_tab - v, w, wind, gust.velocity(0.3, ra.leading_edges), ctrl)
    real = ra.strips.rigid_motion_difference(*args)
    cplx = ra.strips.rigid_motion_difference(*args[:2], v + 1e-30j * np.array([1.0, 0.0, 0.0]), *args[3:])
    assert np.abs(cplx.real - real).max() <= 1e-12 * scale and np.abs(cplx.imag).max() > 0.0
    # nothing to correct: undeformed, no strip in the gust, the two velocities alike
    calm = OneMinusCosine(amplitude=2.0, gradient=3.0, front=(500.0, 0.0, 0.0), normal=(-1.0, 0.0, 0.0))
    assert not np.concatenate(ra.tail_correction(v, v + 1e-10, w, wind, ctrl, calm, 0.3)).any()


def test_jsbsim_exchange_helpers_equal_the_unit_conversions(aircraft):
    """The per-step exchange in scalar arithmetic (JSBSimModel.set_correction, JSBSimModel.step, the
    FlightState's rot_se, struct_motion and struct_air_gravity) gives what the unit conversions give."""
    jsb = JSBSimModel(aircraft)
    jsb.initialise(altitude=1000.0, speed=20.0, alpha=0.05)
    rng = np.random.default_rng(5)
    force, moment = rng.normal(size=3) * 100.0, rng.normal(size=3) * 50.0
    jsb.set_correction(force, moment)
    got = [jsb.get(f"external_reactions/{n}/magnitude") for n in ("flex_fx", "flex_fy", "flex_fz")] \
        + [jsb.get(f"external_reactions/{n}/magnitude-lbsft") for n in ("flex_mx", "flex_my", "flex_mz")]
    want = np.concatenate([units.n_to_lbf(units.struct_to_body(force)), units.nm_to_lbfft(units.struct_to_body(moment))])
    assert np.array_equal(got, want)
    st = jsb.state()
    g = jsb.get  # (the state's fields are JSBSim's properties, in SI)
    assert (st.t, st.alpha, st.load_factor, st.latitude) == (g("simulation/sim-time-sec"), g("aero/alpha-rad"),
                                                             g("accelerations/Nz"), g("position/lat-gc-rad"))
    assert st.accel_body[2] == g("accelerations/wdot-ft_sec2") * units.FT and st.omega_dot_body[1] == g(
        "accelerations/qdot-rad_sec2") and st.v_ned[0] == g("velocities/v-north-fps") * units.FT
    assert st.gravity == g("accelerations/gravity-ft_sec2") * units.FT and st.radius == g(
        "position/radius-to-vehicle-ft") * units.FT and st.airspeed == g("velocities/vt-fps") * units.FT
    s, sdot = st.struct_motion()
    assert np.array_equal(s, np.concatenate([units.body_to_struct(st.v_cg_body), units.body_to_struct(st.omega_body)]))
    assert np.array_equal(sdot, np.concatenate([units.body_to_struct(st.accel_body),
                                                units.body_to_struct(st.omega_dot_body)]))
    assert np.array_equal(st.rot_se, units.struct_to_earth(*st.euler))  # (floats as NumPy scalars)
    wind, gravity = st.struct_air_gravity()
    _, _, wind_k, gravity_k = st.struct_kinematics(aircraft.reference_point)
    assert np.array_equal(wind, wind_k) and np.array_equal(gravity, gravity_k)
    x = rng.normal(size=3)
    v = jsb.v_ned()
    assert np.array_equal(jsb.step(x), x + v * jsb.dt)
    assert jsb.state().t == pytest.approx(st.t + jsb.dt)
    # n steps in one call: as many single steps (a twin model alongside)
    twin = JSBSimModel(aircraft)
    twin.initialise(altitude=1000.0, speed=20.0, alpha=0.05)
    twin.set_correction(force, moment)
    twin.step(x)
    y = x
    for _ in range(3):
        y = twin.step(y)
    assert np.array_equal(jsb.step(x, 3), y)
    a, b = jsb.state(), twin.state()
    assert all(np.array_equal(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a))


def test_run_without_callbacks_flies_as_with_them(aircraft):
    """A run without callbacks reuses the end-of-step state at the next step (nothing can change JSBSim in
    between): the rigid aircraft through a 1-cos gust flies exactly as with an on_output callback."""
    from flexflight.aero.gusts import OneMinusCosine

    gust = OneMinusCosine(amplitude=1.5, gradient=10.0, direction=(0.0, 0.0, -1.0), front=(20.0, 0.0, 0.0),
                          normal=(-1.0, 0.0, 0.0))
    out = []
    for callback in (None, lambda rec: None):
        sim = FlightSimulation(aircraft, altitude=20000.0, gust=gust, flexible=False)
        sim.trim(25.0, x0=[0.127, -0.017, 0.089])
        res = sim.run(1.5, on_output=callback)
        out.append((res, sim.position_ned.copy(), sim.jsb.state().v_cg_body.copy()))
    (r0, p0, v0), (r1, p1, v1) = out
    assert r0["tip"] == r1["tip"] and r0["load_factor_max"] == r1["load_factor_max"] != 1.0
    assert r0["load_factor_min"] == r1["load_factor_min"]
    assert np.array_equal(p0, p1) and np.array_equal(v0, v1)


def test_wing_outputs_equal_their_numpy_evaluation(aircraft):
    """IBeamWing.outputs' sums in one compiled pass (the strips' resultant, the moment on the root, the elements'
    bending) equal their NumPy evaluation from the system's residual pass (strip.resultant,
    AeroelasticSystem.root_balance, the force states' norms) at a seeded random state and drive."""
    from flexflight.aero.strip import resultant
    from flexflight.beams.tree import NS
    from flexflight.structure.ibeam_wing import IBeamWing
    from flexflight.structure.motion import Drive

    name, model = aircraft.wing_models()[0]
    wing = IBeamWing(name, model, root=aircraft.wing_root, ref=aircraft.reference_point, density=0.0889)
    beam, sysm = wing.beam, wing.system
    rng = np.random.default_rng(13)
    y = rng.normal(size=sysm.n_state) * np.concatenate([np.full(beam.n_v, 0.5), np.full(sysm.n_s - beam.n_v, 50.0),
                                                        np.full(sysm.n_state - sysm.n_s, 0.1)])
    ref = aircraft.reference_point
    drive = Drive(ref=ref, v=np.array([-25.0, 0.3, -1.0]), w=0.05 * rng.normal(size=3), gravity=np.array([0.3, 0.0, -9.8]),
                  wind=0.5 * rng.normal(size=3), t=0.4, controls=surface_controls({"elevator": 0.02}))
    out = wing.outputs(y, drive)
    v_root, w_root, _, _ = drive.at(aircraft.wing_root)
    sysm.drive_root(v_root, w_root, wind=drive.wind, gravity=drive.gravity, position=aircraft.wing_root)
    sysm.set_air(controls=drive.controls)
    sysm.rhs(y, 0.4, jacobian=False)
    frames, pos, loads = sysm.last_kinematics
    nodes = sysm.strip.nodes
    f, force, moment = resultant(frames[nodes], pos[nodes], loads, ref)
    x = y[: sysm.n_s]
    m_root = frames[beam.root] @ sysm.root_balance(x, 0.4, loads)[3:]
    span = frames[beam.root][:, 0]
    root_m = m_root - (m_root @ span) * span
    bending = np.concatenate([[np.linalg.norm(root_m)],
                              np.linalg.norm(x[beam.n_v:].reshape(beam.n_elements, NS)[:, 4:6], axis=1)])
    assert np.abs(force).max() > 1.0 and np.abs(root_m).max() > 1.0

    def tol(a):
        return 1e-12 * max(1.0, np.abs(a).max())

    assert np.abs(out.lift - f).max() <= tol(f)
    assert np.abs(out.force - force).max() <= tol(force) and np.abs(out.moment - moment).max() <= tol(moment)
    assert np.abs(out.root_bending - root_m).max() <= tol(root_m)
    assert out.max_bending_moment == pytest.approx(bending.max(), rel=1e-13)
    assert out.max_bending_element == int(bending.argmax()) - 1
    assert np.allclose(out.positions, pos, rtol=0, atol=1e-12) and np.allclose(out.frames, frames, rtol=0, atol=1e-12)
