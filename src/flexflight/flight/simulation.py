"""Trim and time runs of the coupled aircraft (JSBSim + flexible wings)."""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from flexflight.aero.strip import StripAero
from flexflight.beams.ibeam import IBeamSystem
from flexflight.errors import NotConvergedError, StructuralFailureError
from flexflight.flight import units
from flexflight.flight.aircraft import AERO_SCALE, WING_AERO_SCALE, Aircraft, RigidAero, surface_controls
from flexflight.aero.gusts import symmetric_about_xz
from flexflight.flight.coupling import EarthGust, FlexibleWing, JSBSimModel, mirror_outputs
from flexflight.flight.fuselage import ModalFuselage
from flexflight.flight.sbeam_flight import (SBeamFlexibleWing, SBeamMeanAxesStep, SBeamWingBodyStep, check_coupling,
                                            is_sbeam)
from flexflight.flight.wingbody import WingBodyStep
from flexflight.flight.wingbody_kernels import posed_gust_arguments
from flexflight.rotations import cross




@dataclass
class Trim:
    speed: float
    altitude: float
    alpha: float
    elevator: float
    throttle: float
    flexible: bool
    residual: float
    evaluations: int
    tip_displacement: float  # right wing, vertical [m]
    propeller_rpm: tuple = ()  # every engine's propeller speed at its steady state (none: a thrust force)


#: JSBSim's integrator of the body's velocity (0 none, 1 rectangular Euler, 2 trapezoidal, 3 Adams-Bashforth 2, ...)
TRANSLATIONAL_RATE_INTEGRATOR = "simulation/integrator/rate/translational"

#: JSBSim (and flexible-fuselage) steps per period of the fuselage's first free elastic mode, at least
#: (docs/flight.md: at 8 steps the T-tail's coupled body-fuselage response is wrong, at 24 it agrees with 48)
STEPS_PER_PERIOD = 20


class FlightSimulation:
    """The aircraft in JSBSim with flexible (or rigid) wings and our gust field.

    ``flexible=False`` is the rigid aircraft: JSBSim alone plus the gust increment of the
    rigid strips. ``stiffness_scale`` multiplies the wing stiffness (1e4: a practically rigid
    wing through the flexible path -- the coupling check). ``inertial_coupling`` feeds the wings'
    relative-motion inertia back to JSBSim (-sum m (a_rel + 2 omega x v_rel), its moment, J-dot omega and
    the relative angular momentum), solved with the body inside the wing step
    (:mod:`flexflight.flight.wingbody`; a flexible fuselage's modes with them); ``False`` is the mean-axes
    approximation (a flexible fuselage then steps with JSBSim); ``None`` (default) couples them. s-beam wings
    are stepped with the body by :class:`~flexflight.flight.sbeam_flight.SBeamWingBodyStep`; with a flexible
    fuselage they fly mean axes only (``True`` is then an InputError). ``symmetric``: the flight stays in the
    aircraft's plane of symmetry (a mirrored wing pair, a gust symmetric about the earth x-z plane, no aileron
    or rudder input): the left wing is then the mirror image of the right one and is not computed (the default
    gust runs 1.7x faster; :func:`flexflight.flight.run.is_symmetric` decides it for a scenario).
    """

    def __init__(self, aircraft: Aircraft, *, altitude: float, gust=None, flexible: bool = True,
                 substeps: int = 3, jsbsim_dt: float = 1.0 / 120.0, stiffness_scale: float = 1.0,
                 inertial_coupling: bool | None = None, symmetric: bool = False, aerodynamics: bool = True):
        self.aircraft = aircraft
        has_fuselage = flexible and aircraft.fuselage is not None
        sbeam = flexible and is_sbeam(aircraft)
        if sbeam:
            check_coupling(aircraft, inertial_coupling)
        if inertial_coupling is None:
            # (s-beam wings and a flexible fuselage are not stepped with the body together: check_coupling)
            inertial_coupling = not (sbeam and has_fuselage)
        self.inertial_coupling = bool(inertial_coupling) and flexible
        self.cg0 = aircraft.total_mass_properties()[1]  # the undeformed CG, about which JSBSim's tables turn
        self.jsb = JSBSimModel(aircraft, dt=jsbsim_dt)
        if self.inertial_coupling:
            # the wings' wrench is held over each exchange and changes at the next: a multistep integrator
            # (JSBSim's translational default, Adams-Bashforth 2) would integrate 1.5 W_n - 0.5 W_(n-1) in the
            # first JSBSim step after an exchange, so the body's momentum would not take the wings' impulse.
            # Rectangular Euler, JSBSim's default for the rotational rates already (docs/flight.md)
            self.jsb.set(TRANSLATIONAL_RATE_INTEGRATOR, 1)
            # the wings' air loads come whole from the plugin: JSBSim's tables leave their share out
            self.jsb.set(WING_AERO_SCALE, 0.0)
        self.jsb.initialise(altitude=altitude, speed=20.0, alpha=0.0)
        # aerodynamics=False: no air loads anywhere (JSBSim's tables scaled by 0, the strips at zero
        # density) -- the structural checks (free fall)
        self.aerodynamics = bool(aerodynamics)
        if not self.aerodynamics:
            self.jsb.set(AERO_SCALE, 0.0)
        self.density = self.jsb.state().density if self.aerodynamics else 0.0
        self.altitude0 = altitude
        self.flexible = flexible
        self.substeps = int(substeps)
        self.dt = self.substeps * jsbsim_dt
        self.gust = None if gust is None else EarthGust(gust)
        self._gust_posed = (None, None, None)  # see _pose_gust
        wing_class, step_class = FlexibleWing, WingBodyStep
        if sbeam:
            wing_class = SBeamFlexibleWing
            step_class = SBeamWingBodyStep if self.inertial_coupling else SBeamMeanAxesStep
        self.wings = [wing_class(n, m, aircraft, density=self.density, gust=self.gust,
                                 stiffness_scale=stiffness_scale) for n, m in aircraft.wing_models()] if flexible else []
        # symmetric flight: the left wing is the right one's mirror image, not computed
        self.symmetric = bool(symmetric) and len(self.wings) == 2 and aircraft.wing_mirror
        if self.symmetric and not (symmetric_about_xz(gust) and aircraft.symmetric_about_xz()):
            raise ValueError("a symmetric run needs an aircraft and a gust field symmetric about the x-z plane")
        # the flexible fuselage and tail (Craig-Bampton), if the aircraft has one
        self.fuselage = (ModalFuselage(aircraft, self.density, gust=self.gust)
                         if flexible and aircraft.fuselage is not None else None)
        # the computed wings stepped with the body (the mirrored one follows), and a flexible fuselage with them
        extra = {"fuselage": self.fuselage} if step_class is WingBodyStep else {}
        self.coupler = (step_class(self.wings[:1] if self.symmetric else self.wings, aircraft,
                                   mirrored=self.symmetric, coupled=self.inertial_coupling, **extra)
                        if self.wings else None)
        if self.fuselage is not None:
            self.fuselage.set_body(*aircraft.total_mass_properties())
            f1 = self.fuselage.free_frequencies_hz[0]
            # stepped with JSBSim (mean-axes wings): an accuracy warning, not an error (stiff is fine). Stepped with
            # the wings and the body, its accuracy is the step's (docs/flight.md, "The flexible fuselage and tail")
            if not self.inertial_coupling and jsbsim_dt * f1 * STEPS_PER_PERIOD > 1.0:
                warnings.warn(f"{aircraft.source}: the fuselage steps with JSBSim, {1e3 * jsbsim_dt:.2f} ms, that is "
                              f"{1 / (jsbsim_dt * f1):.1f} steps per period of its first free mode ({f1:.3g} Hz); "
                              f"{STEPS_PER_PERIOD} or more resolve it (jsbsim_dt <= "
                              f"{1e3 / (STEPS_PER_PERIOD * f1):.2f} ms)", stacklevel=2)
        # gust increments on the rigid parts: the tail unless it is flexible, the wings too when they are rigid
        self.rigid_gust = RigidAero(aircraft, self.density, include_wings=not flexible) if self.fuselage is None else None
        self.position_ned = np.zeros(3)
        self.controls = {}
        self.throttle = 0.0
        self.trim_result = None
        self.last_wing_outputs = []  # the wings' outputs of the last structural step (observers read them)

    # ------------------------------------------------------------------ observers
    def pose(self):
        """(rotation structural -> earth NED, earth NED position [m] of the structural origin, relative to
        the run's start point) at the current JSBSim state: a structural point x is at origin + R @ x."""
        st = self.jsb.state()
        rot = st.rot_se
        return rot, self.position_ned - rot @ st.cg_struct

    def geometry(self) -> dict:
        """The current deformed geometry in structural axes [m], for observers (telemetry):

        - ``wings``: name -> (leading-edge, trailing-edge) node lines, each (n, 3), root first,
          from the last structural step (the undeformed wings before the first step);
        - ``wing_lift``: name -> lift per unit span at each strip [N/m] (zeros before a step);
        - ``surfaces``: rigid surface name -> list of (leading, trailing) lines (one per half);
        - ``bodies``: name -> (2, 3) reference line of each rigid body (fuselage, boom);
        - ``fuselage`` (a flexible fuselage only): member name -> (n, 3) deformed reference line.
        """
        wings, lift = {}, {}
        for k, w in enumerate(self.wings):
            st = w.system.strip
            if k < len(self.last_wing_outputs):
                o = self.last_wing_outputs[k]
                frames, pos = o["frames"][st.nodes], o["positions"][st.nodes]
                lift[w.name] = o["lift"][:, 2] / st.width
            else:
                frames = w.beam.node_frame0[st.nodes]
                pos = w.root + w.beam.x0[st.nodes] - w.beam.x0[w.beam.root]
                lift[w.name] = np.zeros(st.na)
            le = pos + np.einsum("nij,nj->ni", frames, st.r_le)
            te = pos + np.einsum("nij,nj->ni", frames, st.r_le + st.chord[:, None] * st.c)
            wings[w.name] = (le, te)
        if not self.wings:  # rigid aircraft: the undeformed wings, built once
            if getattr(self, "_rigid_wing_lines", None) is None:
                self._rigid_wing_lines = {}
                for name, wm in self.aircraft.wing_models():
                    beam = IBeamSystem(wm)
                    st = StripAero(beam, wm.aero, density=self.density, unsteady="quasi_steady")
                    frames = beam.node_frame0[st.nodes]
                    pos = self.aircraft.wing_root + beam.x0[st.nodes] - beam.x0[beam.root]
                    le = pos + np.einsum("nij,nj->ni", frames, st.r_le)
                    self._rigid_wing_lines[name] = (le, le + np.einsum("nij,nj->ni", frames, st.chord[:, None] * st.c))
            for name, lines in self._rigid_wing_lines.items():
                wings[name] = lines
                lift[name] = np.zeros(len(lines[0]))
        surfaces = {}
        for surf in self.aircraft.surfaces:
            halves = [(surf.root, surf.tip)]
            if surf.mirror:
                m = np.array([1.0, -1.0, 1.0])
                halves.append((surf.root * m, surf.tip * m))
            lines = []
            for a, b in halves:
                line = np.linspace(a, b, surf.strips + 1)
                off = surf.chord * surf.chord_direction / np.linalg.norm(surf.chord_direction)
                lines.append((line - surf.elastic_axis * off, line + (1.0 - surf.elastic_axis) * off))
            if self.fuselage is not None:  # the surfaces ride on the deformed fuselage and tail
                lines = [(self.fuselage.deform_points(le), self.fuselage.deform_points(te)) for le, te in lines]
            surfaces[surf.name] = lines
        bodies = {name: np.array([a, b]) for name, a, b, _ in self.aircraft.bodies}
        out = {"wings": wings, "wing_lift": lift, "surfaces": surfaces, "bodies": bodies}
        if self.fuselage is not None:
            out["fuselage"] = self.fuselage.lines()
        return out

    def momentum(self):
        """(linear momentum [N s], angular momentum about the CG [N m s]) of the aircraft, earth (NED)
        axes, Earth-relative velocities: JSBSim's rigid body (m v_cg, J ω) plus the wings' relative
        momentum (:mod:`flexflight.flight.wingbody`), and a flexible fuselage's elastic momentum when it is
        stepped with them (its modes that keep their inertia)."""
        st = self.jsb.state()
        s = np.concatenate([units.body_to_struct(st.v_cg_body), units.body_to_struct(st.omega_body)])
        if self.coupler is not None:
            p, h = self.coupler.momentum(s, st.cg_struct, dt=self.dt)
        else:
            mass, _, inertia = self.aircraft.total_mass_properties()
            p, h = mass * s[:3], inertia @ s[3:]
        return st.rot_se @ p, st.rot_se @ h

    # ------------------------------------------------------------------ trim
    def trim(self, speed: float, *, flexible: bool | None = None, x0=None) -> Trim:
        """Level flight at ``speed``: angle of attack, elevator and throttle with udot = wdot = qdot = 0.

        Flexible trim puts the wings in their static aeroelastic equilibrium at each trial (their
        air loads, whole when the wings are coupled, flexible minus rigid otherwise, and their deformed
        masses go to JSBSim); rigid trim does not. Engines'
        propellers are at their steady state for each trial's throttle and airspeed
        (:meth:`JSBSimModel.settle_propellers`), so the trimmed thrust is the steady one and the
        propellers hold their speed when the run starts.
        """
        flex = self.flexible if flexible is None else flexible
        ys = [None] * len(self.wings)
        count = [0]
        alt = self.altitude0
        # a rigid trim flies JSBSim's tables whole, the wings' share included
        self.jsb.set(WING_AERO_SCALE, 0.0 if flex and self.inertial_coupling else 1.0)

        def residual(u):
            alpha, elev, thr = u
            count[0] += 1
            self.jsb.initialise(altitude=alt, speed=speed, alpha=alpha, controls={"elevator": elev}, throttle=thr)
            if flex and (self.wings or self.fuselage is not None):
                self._apply_static_wings(speed, alpha, {"elevator": elev}, ys)
                self.jsb.fdm.run_ic()
            st = self.jsb.state()
            return np.array([st.accel_body[0] / units.G0, st.accel_body[2] / units.G0, st.omega_dot_body[1]])

        u0 = np.array(x0 if x0 is not None else [0.1, -0.05, 0.3])
        sol = least_squares(residual, u0, bounds=([-0.3, -0.35, 0.0], [0.35, 0.35, 1.0]), xtol=1e-12, ftol=1e-12,
                            gtol=1e-12, max_nfev=200)
        res = float(np.abs(sol.fun).max())
        if res > 1e-6:
            raise NotConvergedError(f"trim at {speed:g} m/s not found (residual {res:.3e}; "
                                    f"alpha {np.degrees(sol.x[0]):.2f} deg, elevator {np.degrees(sol.x[1]):.2f} deg, "
                                    f"throttle {sol.x[2]:.3f})", iterations=count[0], residual=res)
        residual(sol.x)  # leave JSBSim and the wings at the solution
        alpha, elev, thr = sol.x
        if (self.wings or self.fuselage is not None) and not flex:
            # rigid trim of a flexible aircraft: its wings (and fuselage) start at rest in that state
            self.jsb.set(WING_AERO_SCALE, 0.0 if self.inertial_coupling else 1.0)
            self._apply_static_wings(speed, alpha, {"elevator": elev}, ys)
            self.jsb.fdm.run_ic()  # JSBSim's accelerations with the wings' loads (the first step starts from them)
        self.controls = {"elevator": float(elev)}
        self.throttle = float(thr)
        tip = 0.0
        if flex and self.wings:
            out = self.wings[0].outputs(0.0, *self._kin()[:3])
            tip = float(out["tip_displacement"][2])
        self.trim_result = Trim(speed=speed, altitude=alt, alpha=float(alpha), elevator=float(elev),
                                throttle=float(thr), flexible=flex, residual=res, evaluations=count[0],
                                tip_displacement=tip,
                                propeller_rpm=tuple(float(e["rpm"]) for e in self.jsb.engine_states()))
        self._load_compiled()
        self._prime()
        return self.trim_result

    def _prime(self):
        """The inertially coupled wings' first step prepared at set-up, on the trimmed state: its iteration
        matrices (:meth:`WingBodyStep.prime`), which the run's first step would otherwise build (6 ms, a
        thirtieth of the main job), from the inputs that step gets without control inputs."""
        cpl = self.coupler
        if not isinstance(cpl, WingBodyStep) or not cpl.coupled or cpl.fus is not None:
            return
        st = self.jsb.state()
        ahead = 0.5 * self.dt
        wind, gravity = st.struct_air_gravity()
        controls = surface_controls(self.controls)
        fus_f, fus_m, _ = self._tail_correction(st, 0.0, self.dt, controls, v_tab=self._table_velocity(st, ahead))
        self._pose_gust(st, ahead)
        for w in self.wings:
            w.system.controls = controls
        s_n, sdot = st.struct_motion()
        # (a first step that does not converge keeps no matrices: the run's first step says so, the trim stands)
        cpl.prime(0.0, self.dt, s_n, sdot, wind, gravity, other=np.concatenate([fus_f, fus_m]), substeps=self.substeps,
                  rest=(self.rigid_gust, controls))

    def _load_compiled(self):
        """Load the compiled code a run calls and the trim did not, on the trimmed state (nothing of it
        changes): numba loads a cached function at its first call, 60 ms that would fall in the run's first
        step. The rigid tail's correction (compiled for no gust or a 1-cos; the general path's kernels in calm
        air and in another field's gust) and JSBSim's load derivatives (the wing-body step loads its own,
        :meth:`WingBodyStep._load_compiled`)."""
        if self.rigid_gust is None:
            return
        st = self.jsb.state()
        controls = surface_controls(self.controls)
        self._tail_correction(st, 0.0, self.dt, controls)
        v, w, wind, _ = st.struct_kinematics(self.aircraft.reference_point)
        self.rigid_gust.load_jacobian(v, w, wind, controls)
        if self.gust is not None and posed_gust_arguments(self.gust, 0.0) is None:
            # the general path's correction with the strips in the gust (still calm here: sampled as zero)
            self.rigid_gust._rigid_difference(v, np.zeros(3), w, wind, controls,
                                              [np.zeros((len(pos), 3)) for _, _, pos in self.rigid_gust.parts])

    def _pose_gust(self, st, ahead):
        """Place the gust field's frame at the CG's earth position ``ahead`` seconds after state ``st`` (once:
        posed again at the same state, instant and start position, it stays as it is)."""
        if self.gust is not None:
            # the last pose's (state, ahead, position); a state and the position array never change in place
            last = self._gust_posed
            if last[0] is st and last[1] == ahead and last[2] is self.position_ned:
                return
            rot = st.rot_se
            self.gust.set_pose(rot, self.position_ned + ahead * st.v_ned - rot @ st.cg_struct)
            self._gust_posed = (st, ahead, self.position_ned)

    def _table_velocity(self, st, ahead: float = 0.0):
        """The reference point's velocity as JSBSim's tables see it: turned about the undeformed CG."""
        return st.struct_velocity(self.aircraft.reference_point, ahead, turn_about=self.cg0)[0]

    def _kin(self):
        return self.jsb.state().struct_kinematics(self.aircraft.reference_point)

    def _apply_static_wings(self, speed, alpha, controls, ys):
        v_ref, omega, wind, gravity = self._kin()
        pos, force, moment, outs = [], np.zeros(3), np.zeros(3), []
        fus_other = None  # a flexible fuselage's tail correction (force; moment about the reference point)
        for k, w in enumerate(self.wings):
            if k == 1 and self.symmetric:
                out = mirror_outputs(outs[0])
            else:
                w.system.controls = surface_controls(controls)
                ys[k] = w.trim_state(v_ref, wind, gravity, y0=ys[k])
                out = w.outputs(0.0, v_ref, omega, wind, v_ref_tables=self._table_velocity(self.jsb.state()))
            outs.append(out)
            pos.append(out["positions"])
            # coupled: the wings' air loads whole (JSBSim's tables leave the wings out); else flexible minus rigid
            force += out["air" if self.inertial_coupling else "aero"][0]
            moment += out["air" if self.inertial_coupling else "aero"][1]
        if self.fuselage is not None:
            fus = self.fuselage
            fus.controls = surface_controls(controls)
            st = self.jsb.state()
            fus.set_body(*self.aircraft.total_mass_properties(np.concatenate(pos) if pos else None))
            fus.trim_state(v_ref, wind, -gravity, v_ref_tables=self._table_velocity(st))  # at rest in the body
            df, dm = fus.correction(0.0)
            force += df
            moment += dm
            fus_other = np.concatenate([df, dm])
        if pos:
            self.jsb.set_point_masses(np.concatenate(pos))
        if self.coupler is not None:  # at rest in the body: no relative momentum, no wrench to take out
            self.coupler.reset(np.concatenate([sum(o["air"][0] for o in outs), sum(o["air"][1] for o in outs)]),
                               fus_other)
        self.jsb.set_correction(force, moment)
        self.last_wing_outputs = outs  # the trimmed wings, for observers

    # ------------------------------------------------------------------ time run
    def run(self, duration: float, *, on_output=None, control_input=None, stop=None) -> dict:
        """Fly ``duration`` seconds from the current (trimmed) state; ``on_output(record)`` after every
        structural step; ``control_input(t) -> dict`` of control increments [rad] over the trim."""
        t = 0.0
        n = int(round(duration / self.dt))
        wall0 = time.perf_counter()
        peaks = {"tip": 0.0, "root_moment": 0.0, "load_factor_max": -np.inf, "load_factor_min": np.inf}
        coupled = self.coupler is not None and self.coupler.coupled
        last = None  # the last state read while nothing can have changed JSBSim since (no callbacks)
        self.jsb.set_controls(self.controls, self.throttle)
        applied = self.controls  # the controls JSBSim has: set again only when they change
        for k in range(n):
            ctrl = dict(self.controls)
            if control_input is not None:
                for name, dv in control_input(t).items():
                    ctrl[name] = ctrl.get(name, 0.0) + dv
            for name, lim in self.aircraft.control_limits.items():
                if name in ctrl:
                    ctrl[name] = float(min(max(ctrl[name], -lim), lim))  # (np.clip's, NaN kept)
            if coupled and (k or ctrl != applied):
                # JSBSim's accelerations at this instant, with the step's controls: the body step's starting rates
                # and loads (a control that changes acts in the step, not only in JSBSim's steps after it)
                if ctrl != applied:
                    self.jsb.set_controls(ctrl, self.throttle)
                    applied = ctrl
                self.jsb.apply()
                last = None
            st = self.jsb.state() if last is None else last
            ahead = 0.5 * self.dt  # the step's mid-point
            wind, gravity = st.struct_air_gravity()
            v_tab = self._table_velocity(st, ahead)  # the same instant as the wings' drive
            force, moment = np.zeros(3), np.zeros(3)
            positions, wing_out = [], []
            if self.symmetric and (ctrl.get("aileron", 0.0) != 0.0 or ctrl.get("rudder", 0.0) != 0.0):
                raise ValueError(f"a symmetric run got an aileron or rudder input at t = {t:.3f} s")
            controls = surface_controls(ctrl)
            fus = self.fuselage
            # the tail's corrections: a flexible fuselage steps with JSBSim, at every JSBSim step (its modes
            # coupled with the body are fast), and so does the rigid tail's correction with mean-axes wings
            # (the flexible fuselage's stiff limit); with the wings stepped with the body, the rigid tail's
            # correction is taken once per structural step at its mid-point, as the wings' air loads, held
            # over the step and part of the body's balance (docs/flight.md); a rigid aircraft's once per step
            fus_in_step = fus is not None and coupled  # the fuselage's modes in the wings' and body's step
            every_step = (fus is not None and not fus_in_step) or (bool(self.wings) and not coupled)
            if not every_step and not fus_in_step:
                fus_f, fus_m, fus_its = self._tail_correction(st, t, self.dt, controls, v_tab=v_tab)
            if fus_in_step:
                fus.controls = controls
            if self.wings:
                # the computed wings over [t, t + dt], with the body when the inertia is coupled (else driven by
                # JSBSim's motion extrapolated to the step's mid-point)
                self._pose_gust(st, ahead)  # the step is evaluated at its mid-point
                for w in self.wings:
                    w.system.controls = controls
                s_n, sdot = st.struct_motion()
                v_end, w_end, cg_w, its = self.coupler.step(
                    t, self.dt, s_n, sdot, wind, gravity,
                    other=None if every_step or fus_in_step else np.concatenate([fus_f, fus_m]),
                    substeps=self.substeps,
                    rest=(self.rigid_gust if fus is None else fus.tail, controls))
                if fus_in_step:  # the deformed tail's correction over the step (its reaction is in the wrench)
                    fus_f, fus_m, fus_its = self.coupler.fus_correction[:3], self.coupler.fus_correction[3:], its
                self._pose_gust(st, self.dt)
                if self.coupler.coupled:
                    # the wings' relative-motion inertia, about the CG: a force at the reference point plus a
                    # couple; and their aerodynamic correction, solved with it
                    wrench = self.coupler.wrench  # about the CG JSBSim has over the step (the new shape's)
                    force += wrench[:3] + self.coupler.aero[:3]
                    moment += (wrench[3:] + cross(cg_w - self.aircraft.reference_point, wrench[:3])
                               + self.coupler.aero[3:])
            for k_w, w in enumerate(self.wings):
                if k_w == 1 and self.symmetric:
                    out = mirror_outputs(wing_out[0])
                else:
                    out = w.outputs(t + self.dt, v_end, w_end, wind, v_ref_tables=v_tab,
                                    correction=not self.coupler.coupled)
                    out["iterations"] = its
                wing_out.append(out)
                positions.append(out["positions"])
                if not self.coupler.coupled:  # the end state's, one step late
                    force += out["aero"][0]
                    moment += out["aero"][1]
            self.last_wing_outputs = wing_out
            if positions:
                self.jsb.set_point_masses(np.concatenate(positions))
            if ctrl != applied:  # (coupled, already set before the step's start)
                self.jsb.set_controls(ctrl, self.throttle)
                applied = ctrl
            if not every_step:
                corr = (force + fus_f, moment + fus_m)  # JSBSim's correction over the step
                self.jsb.set_correction(*corr)
                self.jsb.apply()
                self.position_ned = self.jsb.step(self.position_ned, self.substeps)  # held over JSBSim's steps
            for j in range(self.substeps if every_step else 0):
                t_j = t + j * self.jsb.dt
                fus_f, fus_m, its_j = self._tail_correction(st if j == 0 else self.jsb.state(), t_j,
                                                            self.jsb.dt, controls)
                fus_its = its_j if j == 0 else max(fus_its, its_j)
                corr = (force + fus_f, moment + fus_m)
                self.jsb.set_correction(*corr)
                self.jsb.apply()  # acting in this JSBSim step, not the next
                self.position_ned = self.jsb.step(self.position_ned)
            t += self.dt
            st = self.jsb.state()
            # a blow-up (there is no terrain: a sea-level scenario may dip below 0 m; a kilometre down is not flight)
            if not all(map(math.isfinite, st.v_cg_body.tolist())) or st.altitude < -1000.0:
                raise NotConvergedError(f"the flight diverged at t = {t:.3f} s")
            rec = self._record(t, st, ctrl, wing_out, *corr)
            if fus is not None:
                rec["fuselage_iterations"] = fus_its
            for key in ("tip", "root_moment"):
                peaks[key] = max(peaks[key], abs(rec[key]))
            peaks["load_factor_max"] = max(peaks["load_factor_max"], rec["load_factor"])
            peaks["load_factor_min"] = min(peaks["load_factor_min"], rec["load_factor"])
            if on_output is not None:
                on_output(rec)
            limit = self.aircraft.bending_moment_limit
            if limit is not None:
                for w, o in zip(self.wings, wing_out):
                    if o["max_bending_moment"] > limit:
                        raise StructuralFailureError(
                            f"structural failure at t = {t:.3f} s: {w.name} "
                            f"{'root' if o['max_bending_element'] < 0 else 'element ' + str(o['max_bending_element'])} "
                            f"carries a bending moment of {o['max_bending_moment']:.1f} N m, above the wing's "
                            f"bending_moment_limit of {limit:g} N m ({self.aircraft.source})")
            if stop is not None and stop():
                break
            last = st if on_output is None and stop is None else None
        return {"sim_time_s": t, "wall_s": time.perf_counter() - wall0, "steps": k + 1 if n else 0, **peaks}

    def _tail_correction(self, st, t, h, controls, v_tab=None):
        """(force, moment, fuselage Newton iterations) for JSBSim's step [t, t + h] from state ``st``, taken
        at its mid-point: the flexible fuselage stepped over it and its correction, or the rigid tail's
        (rigid surfaces, and the wings when they are rigid too). ``v_tab``: the tables' velocity at the
        mid-point if known (:meth:`_table_velocity`)."""
        ref = self.aircraft.reference_point
        v, w, wind, _ = st.struct_kinematics(ref, ahead=0.5 * h)
        if v_tab is None:
            v_tab = self._table_velocity(st, 0.5 * h)
        self._pose_gust(st, 0.5 * h)
        fus = self.fuselage
        if fus is None:
            return (*self.rigid_gust.tail_correction(v, v_tab, w, wind, controls, self.gust, t + 0.5 * h), 0)
        fus.controls = controls
        fus.set_kinematics(v, w, wind, *st.struct_specific_force(fus.attach), v_ref_tables=v_tab)
        its = fus.step(t, h)
        return (*fus.correction(t + 0.5 * h), its)

    def _record(self, t, st, ctrl, wing_out, force, moment):
        rec = {"t": t, "north": self.position_ned[0], "east": self.position_ned[1], "altitude": st.altitude,
               "phi": st.euler[0], "theta": st.euler[1], "psi": st.euler[2], "alpha": st.alpha,
               "airspeed": st.airspeed, "load_factor": st.load_factor, "elevator": ctrl.get("elevator", 0.0),
               "throttle": self.throttle, "q": st.omega_body[1], "corr_fz": force[2], "corr_my": moment[1]}
        if wing_out:
            w0 = self.wings[0]
            rec["tip"] = float(wing_out[0]["tip_displacement"][2])
            root = wing_out[0]["root_bending"]
            rec["root_moment"] = math.sqrt(root @ root)  # its norm
            lift = wing_out[0]["lift"][:, 2] / w0.system.strip.width
            names = self.__dict__.get("_lift_names")
            if names is None or len(names) != len(lift):
                names = self._lift_names = [f"lift_{i}" for i in range(len(lift))]
            rec.update(zip(names, lift.tolist()))
            rec["iterations"] = max(o["iterations"] for o in wing_out)
        else:
            rec["tip"] = 0.0
            rec["root_moment"] = 0.0
        if self.fuselage is not None:
            d = self.fuselage.node_displacements()
            for name, k in self.fuselage.point_nodes.items():
                if name != self.fuselage.spec.attach:
                    rec[f"fus_{name}_dz"] = float(d[k, 2])
                    rec[f"fus_{name}_ry"] = float(d[k, 4])
        return rec
