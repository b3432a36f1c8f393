"""JSBSim as the plugin sees it: the generated aircraft loaded once, its state in SI units and structural axes,
and the exchange (point masses, the plugin's external force and moment, controls).

The generated JSBSim root is written to a temporary folder (:func:`flexflight.scratch.scratch_dir`) that is
removed as soon as JSBSim has read it.
"""

from __future__ import annotations

import math
import os
from collections import deque
from dataclasses import dataclass
from operator import call

import numpy as np

from flexflight.errors import NotConvergedError
from flexflight.flight import units
from flexflight.flight.jsbsim_xml import (AERO_SCALE, CONTROLS, FORCE_NAMES, MOMENT_NAMES, WING_AERO_SCALE, control_gain,
                                          write_jsbsim_root)
from flexflight.rotations import cross
from flexflight.scratch import scratch_dir


class JSBSimModel:
    """The JSBSim side: the aircraft generated from ``aircraft`` (written to a temporary JSBSim root that is
    removed once JSBSim has read it), loaded once, with SI accessors; ``dt`` JSBSim's step [s].

    ``outputs``: JSBSim output directives (the XML text of one ``<output>`` element each, e.g. a FlightGear
    native-fdm socket), loaded with the aircraft; they write only when :meth:`send_outputs` says so (once per
    structural step of a run: not the trim's steps, nor the steps that only evaluate JSBSim's accelerations)."""

    def __init__(self, aircraft, *, dt: float = 1.0 / 120.0, outputs=()):
        os.environ.setdefault("JSBSIM_DEBUG", "0")
        import jsbsim

        self.aircraft = aircraft
        with scratch_dir("jsbsim") as root:
            write_jsbsim_root(aircraft, str(root))
            fdm = jsbsim.FGFDMExec(str(root))
            fdm.set_debug_level(0)
            if not fdm.load_model(aircraft.name):
                raise RuntimeError(f"JSBSim could not load the aircraft generated from {aircraft.source}")
            for k, text in enumerate(outputs):  # before the first run_ic, which opens their sockets
                directive = root / f"output_{k}.xml"
                directive.write_text(text)
                if not fdm.set_output_directive(str(directive)):
                    raise RuntimeError(f"JSBSim did not take the output directive {text!r}")
        self.n_outputs = len(outputs)
        if outputs:
            fdm.disable_output()  # none at its own rate: send_outputs
        fdm.set_dt(dt)
        self.fdm = fdm
        fdm.set_property_value(AERO_SCALE, 1.0)
        fdm.set_property_value(WING_AERO_SCALE, 1.0)
        self.dt = dt
        self.n_points = len(aircraft.wing_point_masses())
        self._pm = fdm.get_property_manager()
        self._nodes = {}
        self.n_engines = len(aircraft.engines)
        if self.n_engines:
            if fdm.get_propulsion().get_num_engines() != self.n_engines:
                raise RuntimeError(f"JSBSim loaded {fdm.get_propulsion().get_num_engines()} engines of the "
                                   f"{self.n_engines} generated from {aircraft.source}")
            # every engine running from the start. (propulsion/set-running = -1 leaves an electric engine's
            # flag at 0 in JSBSim 1.3.3, and settles the propellers at full throttle.)
            for i in range(self.n_engines):
                self.set(f"propulsion/engine[{i}]/set-running", 1)
        # the property nodes read and written at every step, looked up once
        self.exchange = Exchange(fdm, points=range(self.n_points))
        self._v_ned_nodes = self.exchange.v_ned_nodes
        # the controls are JSBSim's commands; its flight control system (jsbsim_xml.flight_control_xml) moves the
        # surfaces by each control's gain
        self._control_nodes = [(name, self._node(f"fcs/{name}-cmd-norm").set_double_value, control_gain(aircraft, name))
                               for name in CONTROLS]
        # the thrust force of an aircraft without engines; the engines' throttle commands otherwise
        self._thrust_node = (None if self.n_engines else
                             self._node("external_reactions/thrust/magnitude").set_double_value)
        self._throttle_properties = [f"fcs/throttle-cmd-norm[{i}]" for i in range(self.n_engines)]
        # the wings' engines as JSBSim forces (set while the wings are rigid, :meth:`carry_wing_thrust`)
        self._wing_thrust = [(self._node(f"external_reactions/{name}/magnitude").set_double_value, t)
                             for name, t, _, _ in aircraft.wing_engines()]
        self._wing_thrust_on = True
        self._throttle = 0.0

    def send_outputs(self):
        """Every one of JSBSim's own outputs (``outputs``) writes the current state now (``simulation/force-output``,
        JSBSim's FGOutput::ForceOutput)."""
        for k in range(self.n_outputs):
            self.fdm.set_property_value("simulation/force-output", k)

    def _node(self, prop):
        """JSBSim's property node ``prop`` (cached), or None if it does not exist yet."""
        node = self._nodes.get(prop)
        if node is None:
            node = self._pm.get_node(prop)
            if node is not None:
                self._nodes[prop] = node
        return node

    def property_writable(self, prop) -> bool | None:
        """Whether the loaded model has the property ``prop`` and it can be set: None (no such property, and a
        ``set`` would create an unused one), False (read-only), True."""
        import jsbsim

        node = self._pm.get_node(prop)
        return None if node is None else bool(node.get_attribute(jsbsim.Attribute.WRITE))

    def get(self, prop):
        node = self._node(prop)
        return self.fdm.get_property_value(prop) if node is None else node.get_double_value()

    def set(self, prop, value):
        node = self._node(prop)
        if node is None:  # JSBSim creates it
            self.fdm.set_property_value(prop, float(value))
        else:
            node.set_double_value(float(value))

    def set_controls(self, controls: dict, throttle: float):
        """The control surfaces [rad], as JSBSim's commands ``fcs/<name>-cmd-norm`` (the deflection over the FCS's
        gain), and the throttle (0..1): every engine's ``fcs/throttle-cmd-norm[i]``,
        or, without engines, the thrust force throttle x max_thrust."""
        for name, setter, gain in self._control_nodes:
            setter(float(controls.get(name, 0.0)) / gain)
        if self.n_engines:
            for prop in self._throttle_properties:
                self.set(prop, throttle)
        else:
            self._thrust_node(float(units.n_to_lbf(throttle * self.aircraft.max_thrust)))
        on = 1.0 if self._wing_thrust_on else 0.0
        for setter, max_thrust in self._wing_thrust:
            setter(float(units.n_to_lbf(on * throttle * max_thrust)))
        self._throttle = float(throttle)

    def carry_wing_thrust(self, on: bool):
        """Whether JSBSim applies the wings' engines at their undeformed places (True: the wings are rigid, as at
        the start) or the flexible wings carry them (False: their thrust comes with the plugin's loads)."""
        on = bool(on)
        if on != self._wing_thrust_on:
            self._wing_thrust_on = on
            for setter, max_thrust in self._wing_thrust:
                setter(float(units.n_to_lbf((1.0 if on else 0.0) * self._throttle * max_thrust)))

    def initialise(self, *, altitude, speed, alpha, theta=None, controls=None, throttle=0.0):
        """Straight flight at ``speed`` (body x-z plane), angle of attack ``alpha``, pitch ``theta``; the
        propellers, if any, turning at their steady state for that throttle and air
        (:meth:`settle_propellers`)."""
        th = alpha if theta is None else theta
        for prop, v in (("ic/h-sl-ft", units.m_to_ft(altitude)), ("ic/u-fps", units.m_to_ft(speed * np.cos(alpha))),
                        ("ic/v-fps", 0.0), ("ic/w-fps", units.m_to_ft(speed * np.sin(alpha))),
                        ("ic/theta-rad", th), ("ic/phi-rad", 0.0), ("ic/psi-true-rad", 0.0),
                        ("ic/p-rad_sec", 0.0), ("ic/q-rad_sec", 0.0), ("ic/r-rad_sec", 0.0)):
            self.set(prop, v)
        self.set_controls(controls or {}, throttle)
        self.fdm.run_ic()
        if self.n_engines:
            self.settle_propellers()

    #: a propeller this slow is at rest: JSBSim's steady-state iteration cannot start from it (see below)
    RPM_AT_REST = 1.0
    #: relative mismatch of absorbed and motor power accepted as steady (JSBSim's iteration ends on
    #: thrust changes below 1e-4 lbf for 120 steps; from a warm start it reaches round-off)
    STEADY_TOLERANCE = 1e-9
    #: JSBSim's integrators of the body's rates and position: set to 0 (none), the airframe holds its state
    _INTEGRATORS = tuple(f"simulation/integrator/{a}/{b}" for a in ("rate", "position")
                         for b in ("rotational", "translational"))

    def settle_propellers(self):
        """Bring every propeller to its steady state at the current throttle and air data, and recompute
        JSBSim's forces and derivatives with it (an initial condition: the time does not advance).

        First JSBSim's own way, ``FGPropulsion::GetSteadyState`` (what its trim uses): it steps each
        shaft equation I dOmega/dt = (P_motor - P_absorbed)/Omega with explicit 0.5 s steps until the
        thrust settles. It fails where that step is unstable: a shaft time constant under 0.25 s (small
        propellers, dense air), and from rest, where its first step divides the power by
        Omega = 1 rad/s and flings the propeller to tens of thousands of rpm. There, each propeller is
        placed at the speed our definition predicts (:meth:`Engine.steady_state`, the same model) by
        JSBSim's own shaft step with the airframe frozen (:meth:`_place_propellers`). Either way the
        result is JSBSim's, and checked: every propeller must absorb its motor's power to
        ``STEADY_TOLERANCE``."""
        at_rest = any(self.get(f"propulsion/engine[{i}]/propeller-rpm") < self.RPM_AT_REST
                      and self.get(f"fcs/throttle-cmd-norm[{i}]") > 0 for i in range(self.n_engines))
        if not at_rest:
            self.fdm.get_propulsion().get_steady_state()
            self.fdm.run_ic()  # forces and derivatives at the settled speeds
        if at_rest or self._power_mismatch() is not None:
            self._place_propellers()
        bad = self._power_mismatch()
        if bad is not None:
            i, ratio = bad
            raise NotConvergedError(
                f"{self.aircraft.source}: engine {self.aircraft.engines[i].name}: JSBSim's propeller did not reach "
                f"its steady state (it absorbs {ratio:.6g} of the motor's power at "
                f"{self.get(f'propulsion/engine[{i}]/propeller-rpm'):.1f} rpm)")

    def _power_mismatch(self):
        """(engine index, absorbed / motor power) of the first propeller not at its steady state, or None.

        The mismatch is measured against the larger of the motor's power and what the propeller would
        absorb at its speed without inflow, C_P(0) rho n^3 D^5: near windmilling (C_P -> 0) a round-off
        in the speed is a large fraction of a small motor power."""
        rho = self.get("atmosphere/rho-slugs_ft3")
        for i, e in enumerate(self.aircraft.engines):
            p_motor = self.get(f"propulsion/engine[{i}]/power-hp") * 550.0  # ft lbf/s
            p_prop = self.get(f"propulsion/engine[{i}]/propeller-power-ftlbps")
            n = self.get(f"propulsion/engine[{i}]/propeller-rpm") / 60.0
            d_ft = units.m_to_ft(e.propeller.diameter)
            p_scale = max(p_motor, e.propeller.power_coefficient[0] * rho * n ** 3 * d_ft ** 5)
            if p_motor > 0 and not abs(p_prop - p_motor) <= self.STEADY_TOLERANCE * p_scale:
                return i, p_prop / p_motor
        return None

    def _place_propellers(self, max_steps: int = 20):
        """Put each propeller at its predicted steady speed n* through JSBSim's own shaft step,
        n' = n + (P_motor - P_absorbed) / (Omega 2 pi I) dt, with the airframe frozen (its integrators
        off) and dt chosen to land on n*. One step lands every engine that needs the same dt (a
        mirrored pair); the others move part of the way, and the next step takes the next. The
        integrators, time step and simulation time are restored, and ``run_ic`` recomputes the forces."""
        st = self.state()
        v_air = -units.body_to_struct(units.ft_to_m(np.array([self.get(f"velocities/{c}-aero-fps") for c in "uvw"])))
        target = [e.steady_state(self.get(f"fcs/throttle-pos-norm[{i}]"), v_air, st.density)["rpm"]
                  for i, e in enumerate(self.aircraft.engines)]
        saved = [self.get(p) for p in self._INTEGRATORS]
        t0, dt0 = self.get("simulation/sim-time-sec"), self.fdm.get_delta_t()
        try:
            for p in self._INTEGRATORS:
                self.set(p, 0)
            for _ in range(max_steps):
                self.fdm.run_ic()  # the absorbed power at the current speeds
                steps = []
                for i, e in enumerate(self.aircraft.engines):
                    rpm = self.get(f"propulsion/engine[{i}]/propeller-rpm")
                    if abs(rpm - target[i]) <= 1e-13 * max(target[i], 1.0):
                        continue
                    omega = 2.0 * np.pi * rpm / 60.0
                    excess = (self.get(f"propulsion/engine[{i}]/power-hp") * 550.0
                              - self.get(f"propulsion/engine[{i}]/propeller-power-ftlbps"))  # ft lbf/s
                    torque = excess / omega if omega > 0.01 else excess  # FGPropeller's shaft step
                    dn = (target[i] - rpm) / 60.0
                    if torque * dn > 0:
                        steps.append(dn * 2.0 * np.pi * units.kgm2_to_slugft2(e.propeller.inertia) / torque)
                if not steps:
                    break
                self.fdm.set_dt(min(steps))
                self.fdm.run()
        finally:
            for p, v in zip(self._INTEGRATORS, saved):
                self.set(p, v)
            self.fdm.set_dt(dt0)
            self.fdm.set_sim_time(t0)
        self.fdm.run_ic()

    def engine_states(self) -> list[dict]:
        """Per engine, from JSBSim: propeller ``rpm``, ``advance_ratio``, ``thrust`` [N], motor ``power``
        [W] and the propeller's reaction ``torque`` [N m] about its axis."""
        out = []
        for i in range(self.n_engines):
            def g(p, i=i):
                return self.get(f"propulsion/engine[{i}]/{p}")

            out.append({"rpm": g("propeller-rpm"), "advance_ratio": g("advance-ratio"),
                        "thrust": g("thrust-lbs") * units.LBF, "power": g("power-hp") * 550.0 * units.LBF * units.FT,
                        "torque": g("propeller-torque-ftlb") * units.LBF * units.FT})
        return out

    def set_point_masses(self, positions_struct):
        self.exchange.set_point_masses(positions_struct)

    def set_correction(self, force_struct, moment_struct):
        """The plugin's external force [N] and moment [N m] at the reference point, structural axes
        (:meth:`Exchange.set_correction`)."""
        self.exchange.set_correction(force_struct, moment_struct)

    def apply(self):
        """Make what was just set act in the coming ``run()`` (:meth:`Exchange.apply`)."""
        self.exchange.apply()

    def v_ned(self) -> np.ndarray:
        """The CG's velocity over the ground, NED axes [m/s]."""
        return units.ft_to_m(np.array([g() for g in self._v_ned_nodes]))

    def step(self, position_ned, n: int = 1) -> np.ndarray:
        """``n`` JSBSim steps (``fdm.run``); returns the earth position ``position_ned`` [m] (NED) advanced over
        each with the CG's velocity over the ground at its start, x + v dt (in scalar arithmetic)."""
        dt, ft, run = self.dt, units.FT, self.fdm.run
        g0, g1, g2 = self._v_ned_nodes
        x0, x1, x2 = np.asarray(position_ned, float).tolist()
        for _ in range(n):
            v0, v1, v2 = g0() * ft, g1() * ft, g2() * ft
            run()
            x0, x1, x2 = x0 + v0 * dt, x1 + v1 * dt, x2 + v2 * dt
        return np.array([x0, x1, x2])

    def state(self) -> "FlightState":
        """The current state in SI units (:meth:`Exchange.state`)."""
        return self.exchange.state()


class Exchange:
    """The plugin's exchange with a loaded JSBSim model ``fdm`` (the generated one or a user's aircraft with what
    the coupling adds): its state read in SI units and structural axes, the point masses ``points`` (JSBSim's
    point-mass indices the plugin moves) placed, the plugin's force and moment (the external reactions
    :data:`FORCE_NAMES`, :data:`MOMENT_NAMES`) set. Every property node is looked up once."""

    def __init__(self, fdm, *, points=()):
        self.fdm = fdm
        pm = fdm.get_property_manager()

        def node(prop):
            n = pm.get_node(prop)
            if n is None:
                raise RuntimeError(f"the loaded JSBSim model has no property {prop}")
            return n

        self._state_nodes = [node(p).get_double_value for p in _STATE_PROPERTIES]
        self.v_ned_nodes = [node(p).get_double_value for p in _STATE_PROPERTIES[15:18]]
        self._mass_nodes = [node(f"inertia/pointmass-location-{c}-inches[{i}]").set_double_value
                            for i in points for c in "XYZ"]
        self._correction_nodes = [node(f"external_reactions/{n}/magnitude").set_double_value for n in FORCE_NAMES] \
            + [node(f"external_reactions/{n}/magnitude-lbsft").set_double_value for n in MOMENT_NAMES]

    def set_point_masses(self, positions_struct):
        """The point masses at ``positions_struct`` (n, 3) [m], structural axes."""
        pin = units.m_to_in(positions_struct)
        deque(map(call, self._mass_nodes, pin.ravel().tolist()), maxlen=0)  # every setter (the loop in C)

    def set_correction(self, force_struct, moment_struct):
        """The plugin's external force [N] and moment [N m] at the reference point, structural axes (in
        JSBSim's body axes, lbf and lbf ft: the half turn (x, y, z) -> (-x, y, -z), in scalar arithmetic)."""
        f0, f1, f2 = np.asarray(force_struct, float).tolist()
        m0, m1, m2 = np.asarray(moment_struct, float).tolist()
        lbf, lbfft = units.LBF, units.LBF * units.FT
        for setter, v in zip(self._correction_nodes, (-f0 / lbf, f1 / lbf, -f2 / lbf,
                                                      -m0 / lbfft, m1 / lbfft, -m2 / lbfft)):
            setter(v)

    def apply(self):
        """Make what was just set (corrections, point masses, controls) act in the coming ``run()``.

        JSBSim integrates each step with the derivatives of the previous one, so a force set before a
        ``run()`` would act one step late. A run with integration suspended recomputes the mass
        properties, forces and derivatives at the current time without advancing it. It runs every model,
        the FCS included: on an aircraft whose FCS has state (actuator lags, rate limits, hysteresis,
        integrators) those advance once more per call; the generated models' FCS has none (gain and clip)."""
        self.fdm.suspend_integration()
        self.fdm.run()
        self.fdm.resume_integration()

    def state(self) -> "FlightState":
        """The current state in SI units: every property of :data:`_STATE_PROPERTIES` read once."""
        r = [g() for g in self._state_nodes]
        si = np.array(r) * _STATE_TO_SI  # ft -> m, in -> m, the others times 1
        # (the fields in their order: t, v_cg_body, omega_body, euler, wind_ned, cg_struct, v_ned, altitude, density,
        # alpha, airspeed, load_factor, accel_body, omega_dot_body, gravity, latitude, radius)
        return FlightState(r[18], si[0:3], si[3:6], si[6:9], si[9:12], si[12:15], si[15:18], si[19],
                           np.float64(r[20] * units.SLUG / _FT3), r[21], si[22], r[23], si[27:30], si[24:27], si[30],
                           r[31], si[32])


#: the JSBSim properties :meth:`JSBSimModel.state` reads, in the order it unpacks them, with the factor
#: taking each to SI (units.FT, units.INCH; 1: already SI or converted on its own)
_STATE_READS = (
    ("velocities/u-fps", units.FT), ("velocities/v-fps", units.FT), ("velocities/w-fps", units.FT),
    ("velocities/p-rad_sec", 1.0), ("velocities/q-rad_sec", 1.0), ("velocities/r-rad_sec", 1.0),
    ("attitude/phi-rad", 1.0), ("attitude/theta-rad", 1.0), ("attitude/psi-rad", 1.0),
    ("atmosphere/total-wind-north-fps", units.FT), ("atmosphere/total-wind-east-fps", units.FT),
    ("atmosphere/total-wind-down-fps", units.FT),
    ("inertia/cg-x-in", units.INCH), ("inertia/cg-y-in", units.INCH), ("inertia/cg-z-in", units.INCH),
    ("velocities/v-north-fps", units.FT), ("velocities/v-east-fps", units.FT), ("velocities/v-down-fps", units.FT),
    ("simulation/sim-time-sec", 1.0), ("position/h-sl-ft", units.FT), ("atmosphere/rho-slugs_ft3", 1.0),
    ("aero/alpha-rad", 1.0), ("velocities/vt-fps", units.FT), ("accelerations/Nz", 1.0),
    ("accelerations/pdot-rad_sec2", 1.0), ("accelerations/qdot-rad_sec2", 1.0), ("accelerations/rdot-rad_sec2", 1.0),
    ("accelerations/udot-ft_sec2", units.FT), ("accelerations/vdot-ft_sec2", units.FT),
    ("accelerations/wdot-ft_sec2", units.FT),
    ("accelerations/gravity-ft_sec2", units.FT), ("position/lat-gc-rad", 1.0),
    ("position/radius-to-vehicle-ft", units.FT),
)
_STATE_PROPERTIES = tuple(p for p, _ in _STATE_READS)
_STATE_TO_SI = np.array([f for _, f in _STATE_READS])
_FT3 = units.FT ** 3  # units.slugft3_to_kgm3: x SLUG / FT^3


@dataclass
class FlightState:
    t: float
    v_cg_body: np.ndarray
    omega_body: np.ndarray
    euler: np.ndarray
    wind_ned: np.ndarray
    cg_struct: np.ndarray
    v_ned: np.ndarray
    altitude: float
    density: float
    alpha: float
    airspeed: float
    load_factor: float
    accel_body: np.ndarray
    omega_dot_body: np.ndarray
    gravity: float  # JSBSim's gravitation [m/s^2]
    latitude: float  # geocentric [rad]
    radius: float  # from the Earth's centre [m]

    @property
    def rot_se(self):
        """Structural -> earth rotation (computed once per attitude)."""
        key = tuple(self.euler.tolist()) if isinstance(self.euler, np.ndarray) else tuple(self.euler)
        cached = self.__dict__.get("_rot_se")
        if cached is None or cached[0] != key:
            cached = (key, units.struct_to_earth(*key))  # (in float arithmetic, not NumPy scalars')
            self.__dict__["_rot_se"] = cached
        return cached[1]

    @property
    def gravity_ned(self) -> np.ndarray:
        """The apparent gravity in earth (NED) axes [m/s^2]: JSBSim's gravitation minus the centrifugal
        acceleration of the Earth's rotation, Ω² r cos φ (cos φ up - sin φ north) at geocentric
        latitude φ and radius r. It is what JSBSim's trim balances: in steady level flight its total
        force over its mass is exactly minus this (tests/test_flight.py); the structure uses it, with
        the Earth-relative accelerations JSBSim reports, so the two weigh the aircraft alike."""
        return np.array(self._gravity_ned())

    def _gravity_ned(self):
        """:attr:`gravity_ned`'s three floats, computed once per radius, latitude and gravitation."""
        key = (self.radius, self.latitude, self.gravity)
        cached = self.__dict__.get("_gravity_ned_cache")
        if cached is None or cached[0] != key:
            w2r = units.EARTH_RATE ** 2 * self.radius
            c, s = math.cos(self.latitude), math.sin(self.latitude)
            cached = (key, (float(-w2r * c * s), 0.0, float(self.gravity - w2r * c * c)))
            self.__dict__["_gravity_ned_cache"] = cached
        return cached[1]

    def struct_specific_force(self, point):
        """(specific force at ``point``, angular acceleration), structural axes: the Earth-relative
        acceleration of the CG (u-dot + omega x v from JSBSim) minus the apparent gravity, carried to
        the point as on a rigid body."""
        omega = units.body_to_struct(self.omega_body)
        alpha = units.body_to_struct(self.omega_dot_body)
        a_cg = units.body_to_struct(self.accel_body + cross(self.omega_body, self.v_cg_body))
        r = point - self.cg_struct
        gravity = self.rot_se.T @ self.gravity_ned
        return a_cg - gravity + cross(alpha, r) + cross(omega, cross(omega, r)), alpha

    def struct_kinematics(self, ref, ahead: float = 0.0, turn_about=None):
        """(velocity of ``ref`` [struct axes], angular velocity [struct], air velocity [struct], gravity [struct]).

        ``ahead`` [s]: the body-axis velocities extrapolated that far with JSBSim's current rates
        (u-dot, ..., r-dot), to drive a structural step at its mid-point instead of its start.
        ``turn_about``: the point the rotation is taken about (default the current CG; JSBSim's
        tables turn the aircraft about its undeformed CG)."""
        return (*self.struct_velocity(ref, ahead, turn_about), *self.struct_air_gravity())

    def struct_velocity(self, ref, ahead: float = 0.0, turn_about=None):
        """(velocity of ``ref``, angular velocity), structural axes: the first two of :meth:`struct_kinematics`."""
        # three-vectors in scalar arithmetic (the same operations as on arrays, without their overhead);
        # body -> structural axes is the half turn (x, y, z) -> (-x, y, -z)
        (w0, w1, w2), (dw0, dw1, dw2) = self.omega_body.tolist(), self.omega_dot_body.tolist()
        (u0, u1, u2), (du0, du1, du2) = self.v_cg_body.tolist(), self.accel_body.tolist()
        o0, o1, o2 = -(w0 + ahead * dw0), w1 + ahead * dw1, -(w2 + ahead * dw2)
        (r0, r1, r2), (c0, c1, c2) = np.asarray(ref).tolist(), np.asarray(
            self.cg_struct if turn_about is None else turn_about).tolist()
        d0, d1, d2 = r0 - c0, r1 - c1, r2 - c2
        v_ref = np.array([-(u0 + ahead * du0) + (o1 * d2 - o2 * d1), (u1 + ahead * du1) + (o2 * d0 - o0 * d2),
                          -(u2 + ahead * du2) + (o0 * d1 - o1 * d0)])
        return v_ref, np.array([o0, o1, o2])

    def struct_air_gravity(self):
        """(air velocity [struct], gravity [struct]): those of :meth:`struct_kinematics` alone (copies)."""
        wind, gravity = self._struct_air_gravity()
        return wind.copy(), gravity.copy()

    def struct_motion(self):
        """(v_cg, ω) and its rate (u-dot, v-dot, w-dot, p-dot, q-dot, r-dot) from JSBSim, (6,) each in
        structural axes."""
        # (the half turn (x, y, z) -> (-x, y, -z) on each: signs flipped)
        (u0, u1, u2), (w0, w1, w2) = self.v_cg_body.tolist(), self.omega_body.tolist()
        (a0, a1, a2), (d0, d1, d2) = self.accel_body.tolist(), self.omega_dot_body.tolist()
        return np.array([-u0, u1, -u2, -w0, w1, -w2]), np.array([-a0, a1, -a2, -d0, d1, -d2])

    def _struct_air_gravity(self):
        """(wind, apparent gravity) in structural axes, computed once per attitude, wind and gravity."""
        wind = tuple(np.asarray(self.wind_ned, float).tolist())
        key = (tuple(np.asarray(self.euler).tolist()), wind, self.radius, self.latitude, self.gravity)
        cached = self.__dict__.get("_air_gravity")
        if cached is None or cached[0] != key:
            (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = self.rot_se.tolist()
            turned = []  # R^T v, in scalar arithmetic (the matrix product's operations)
            for x, y, z in (wind, self._gravity_ned()):
                turned.append(np.array([r00 * x + r10 * y + r20 * z, r01 * x + r11 * y + r21 * z,
                                        r02 * x + r12 * y + r22 * z]))
            cached = (key, tuple(turned))
            self.__dict__["_air_gravity"] = cached
        return cached[1]


