"""The JSBSim plugin: JSBSim's rigid-body flight with the structural module stepping the flexible parts.

Every structural step (``substeps`` JSBSim steps of ``jsbsim_dt``):

1. **Read JSBSim** (SI, structural axes: :mod:`flexflight.flight.units`): the body's velocity and rates at its
   CG, the attitude (gravity), the wind (JSBSim's own turbulence included), the position.
2. **Step the structure** (:class:`~flexflight.structure.step.CoupledStep`): the flexible wings (and a flexible
   fuselage and tail) with the body's momentum balance, in our gust field posed at the aircraft.
3. **Write back**: every wing node's point mass at its deformed position (JSBSim recomputes CG and inertia),
   and the external force and moment at the reference point: the wrench that makes JSBSim's rigid body follow
   the step, the flexible parts' air loads whole (JSBSim's tables leave the wings' share out) and what JSBSim's
   tables miss on the rigid tail (our gust). With mean axes (``inertial_coupling=False``) the wings step alone,
   driven by JSBSim's extrapolated motion, and the correction is the flexible wing's air loads less the
   undeformed wing's (which JSBSim's tables apply), one step late.

The body's velocity is integrated by JSBSim with rectangular Euler when coupled: a multistep integrator would
carry the previous step's wrench into the next.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from flexflight.aero.gusts import symmetric_about_xz
from flexflight.errors import InputError, NotConvergedError, StructuralFailureError
from flexflight.flight import units
from flexflight.flight.aircraft import Aircraft, rigid_aero, surface_controls
from flexflight.flight.jsbsim import JSBSimModel
from flexflight.flight.jsbsim_xml import AERO_SCALE, WING_AERO_SCALE
from flexflight.numerics import SimplifiedNewton
from flexflight.rotations import cross
from flexflight.structure.body import MassModel, MeanAxes, MomentumBalance
from flexflight.structure.ibeam_wing import IBeamWing
from flexflight.structure.modal import ModalFuselage
from flexflight.structure.motion import rest_drive
from flexflight.structure.sbeam_wing import SBeamWing
from flexflight.structure.step import CoupledStep, StepInputs

#: JSBSim's integrator of the body's velocity (0 none, 1 rectangular Euler, 2 trapezoidal, 3 Adams-Bashforth 2, ...)
TRANSLATIONAL_RATE_INTEGRATOR = "simulation/integrator/rate/translational"
_MIRROR = np.array([1.0, -1.0, 1.0])
#: the wing parts by beam formulation (the one mapping)
WING_PARTS = {"i": IBeamWing, "s": SBeamWing}


@dataclass(frozen=True)
class TrimPoint:
    """Where a trim's search ended, enough to put an identical simulation back there without searching
    (:meth:`FlightSimulation.trim` ``start``): the controls (α, elevator, throttle), the residual and the
    evaluations it took, and the flexible parts' static states its last evaluation started from."""
    x: tuple
    residual: float
    evaluations: int
    static_guess: tuple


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
    point: TrimPoint | None = None  # the search's end (a memo's value: ``trim(start=...)``)


def part_controls(controls: dict | None, throttle: float) -> dict:
    """What the flexible parts are driven with: the flap deflections of the pilot ``controls``
    (:func:`surface_controls`) and the ``throttle`` of the engines on the wings."""
    out = surface_controls(controls)
    out["throttle"] = float(throttle)
    return out


def wing_parts(aircraft: Aircraft, density: float, *, stiffness_scale: float = 1.0) -> list:
    """The aircraft's flexible wings as parts of the structural step (right, then left if mirrored)."""
    cls = WING_PARTS[aircraft.wing_formulation]
    return [cls(name, model, root=aircraft.wing_root, ref=aircraft.reference_point, density=density,
                unsteady=aircraft.unsteady, stiffness_scale=stiffness_scale) for name, model in aircraft.wing_models()]


def wing_increment(wings, outs, v_ref, omega, wind, controls, *, mirrored: bool = False):
    """(force, moment about the reference point): the flexible wings' air loads in ``outs`` less the rigid strip
    loads of the same undeformed wings (``part.rigid_loads``) in the rigid motion (``v_ref`` of the reference point,
    ``omega``) and ``wind`` with the flaps at ``controls``: what a rigid aircraft's aerodynamics (JSBSim's tables)
    miss of the deformed wings. ``mirrored``: the one wing stands for itself and its mirror image (its increment's
    reflection added)."""
    force, moment = np.zeros(3), np.zeros(3)
    own = []
    for part, out in zip(wings, outs):
        fr, mr = part.rigid_loads(v_ref, omega, wind, controls)
        own.append((out.force - fr, out.moment - mr))
    if mirrored:
        own.append((own[0][0] * [1.0, -1.0, 1.0], own[0][1] * [-1.0, 1.0, -1.0]))
    for df, dm in own:
        force, moment = force + df, moment + dm
    return force, moment


def fuselage_part(aircraft: Aircraft, density: float, *, symmetric: bool = False) -> ModalFuselage:
    """The aircraft's flexible fuselage and tail as a part of the structural step, carrying the tail surfaces."""
    spec = aircraft.fuselage
    mass, cg0, _ = aircraft.total_mass_properties()
    return ModalFuselage(spec.structure, attach=spec.attach, modes=spec.modes,
                         damping_ratio=spec.damping_ratio, tail=rigid_aero(aircraft, density, include_wings=False),
                         ref=aircraft.reference_point, jsbsim_points=aircraft.structure_points(), cg0=cg0,
                         total_mass=mass, symmetric=symmetric)


#: the trim's unknowns (α [rad], elevator [rad], throttle) stay within these bounds
TRIM_BOUNDS = (np.array([-0.3, -0.35, 0.0]), np.array([0.35, 0.35, 1.0]))
#: a trim has converged when its residual (u̇/g, ẇ/g, q̇ [rad/s²]) is at or below TRIM_TOL; one that stops
#: decreasing (the round-off floor of its static solves) is accepted at or below TRIM_ACCEPT
TRIM_TOL, TRIM_ACCEPT = 1e-13, 1e-6
#: the forward-difference step of the trim's first Jacobian
TRIM_FD_STEP = 1e-6


class _TrimProblem:
    """Level-flight trim as a root of ``residual(u)`` (3 unknowns) for :class:`~flexflight.numerics.SimplifiedNewton`:
    the iteration matrix is a forward-difference Jacobian (3 evaluations), kept and improved after every
    iteration by Broyden's rank-one update (no further evaluation: each iteration costs one, the flexible trim's
    being a static aeroelastic solve); the updates stay within :data:`TRIM_BOUNDS`."""

    def __init__(self, residual):
        self.evaluate = residual
        self.last = None  # (u, r) of the previous update: Broyden's secant
        self.previous = None  # the previous residual's size (the round-off floor's test)

    def residual(self, u):
        r = self.evaluate(u)
        return r, float(np.abs(r).max())

    def converged(self, u, r, rel):
        floor = self.previous is not None and rel <= TRIM_ACCEPT and rel > 0.5 * self.previous
        self.previous = rel
        return floor

    def factorise(self, u, r):
        jac = np.empty((3, 3))
        for i in range(3):
            du = np.zeros(3)
            du[i] = TRIM_FD_STEP * (1.0 if u[i] + TRIM_FD_STEP <= TRIM_BOUNDS[1][i] else -1.0)
            jac[:, i] = (self.evaluate(u + du) - r) / du[i]
        self.last = None
        return jac

    def solve(self, jac, u, r):
        if self.last is not None:  # Broyden: the matrix now maps the last update onto the residual's change
            du = u - self.last[0]
            jac += np.outer(r - self.last[1] - jac @ du, du) / (du @ du)
        self.last = (u.copy(), r.copy())
        return np.linalg.solve(jac, r)

    def limit(self, u, du):
        return u - np.clip(u - du, *TRIM_BOUNDS)


class FlightSimulation:
    """The aircraft in JSBSim with flexible (or rigid) wings and our gust field (module docstring).

    ``flexible=False``: JSBSim alone plus our gust's increment on the rigid strips. ``stiffness_scale`` multiplies
    the wing stiffness (1e4: practically rigid wings through the flexible path, the coupling's check).
    ``inertial_coupling`` (default True): the structure steps with the body's momentum balance; False: mean axes
    (not with a flexible fuselage, whose modes always step with the body). ``symmetric``: the flight stays in the
    plane of symmetry (a mirrored wing pair, a symmetric gust, no aileron or rudder input): the left wing is the
    right one's mirror image and is not computed. ``aerodynamics=False``: no air loads anywhere (structural checks).
    ``jsbsim_outputs``: JSBSim output directives (:class:`~flexflight.flight.jsbsim.JSBSimModel`'s ``outputs``).
    """

    def __init__(self, aircraft: Aircraft, *, altitude: float, gust=None, flexible: bool = True,
                 substeps: int = 3, jsbsim_dt: float = 1.0 / 120.0, stiffness_scale: float = 1.0,
                 inertial_coupling: bool | None = None, symmetric: bool = False, aerodynamics: bool = True,
                 jsbsim_outputs=()):
        coupled = True if inertial_coupling is None else bool(inertial_coupling)
        if flexible and aircraft.fuselage is not None and not coupled:
            raise InputError(aircraft.source, "inertial_coupling", "true or absent for an aircraft with a flexible "
                             "fuselage (its modes step with the body and the wings)", inertial_coupling)
        self.aircraft, self.flexible = aircraft, flexible
        self.inertial_coupling = coupled and flexible
        self.cg0 = aircraft.total_mass_properties()[1]  # the undeformed CG, about which JSBSim's tables turn
        self.jsb = JSBSimModel(aircraft, dt=jsbsim_dt, outputs=jsbsim_outputs)
        if self.inertial_coupling:
            self.jsb.set(TRANSLATIONAL_RATE_INTEGRATOR, 1)
            self.jsb.set(WING_AERO_SCALE, 0.0)  # the wings' air loads come whole from the plugin
        self.jsb.initialise(altitude=altitude, speed=20.0, alpha=0.0)
        self.aerodynamics = bool(aerodynamics)
        if not self.aerodynamics:
            self.jsb.set(AERO_SCALE, 0.0)
        self.density = self.jsb.state().density if self.aerodynamics else 0.0
        self.altitude0 = altitude
        self.substeps = int(substeps)
        self.dt = self.substeps * jsbsim_dt
        self.gust = gust  # the field in earth (NED) axes, origin at the start position
        ref = aircraft.reference_point
        wings = wing_parts(aircraft, self.density, stiffness_scale=stiffness_scale) if flexible else []
        self.symmetric = bool(symmetric) and len(wings) == 2 and aircraft.wing_mirror
        if self.symmetric and not (symmetric_about_xz(gust) and aircraft.symmetric_about_xz()):
            raise ValueError("a symmetric run needs an aircraft and a gust field symmetric about the x-z plane")
        self.wings = wings[:1] if self.symmetric else wings  # the computed wings
        self.fuselage = None
        if flexible and aircraft.fuselage is not None:
            self.fuselage = fuselage_part(aircraft, self.density, symmetric=self.symmetric)
        # the rigid strips JSBSim's tables cover, whose gust increment the plugin adds: the tail (unless it is
        # flexible), the wings too when they are rigid
        self.rigid_tail = None if self.fuselage is not None else rigid_aero(aircraft, self.density,
                                                                             include_wings=not flexible)
        parts = self.wings + ([self.fuselage] if self.fuselage is not None else [])
        self.step = None
        if parts:
            pts = aircraft.wing_point_masses()
            mass = MassModel(aircraft.rigid_mass_properties(), [m for _, m, _ in pts], [x for _, _, x in pts])
            self.step = CoupledStep(parts, mass, ref, body=MomentumBalance() if self.inertial_coupling else MeanAxes(),
                                    mirrored=[self.symmetric] * len(self.wings) + [False] * (self.fuselage is not None))
        self.position_ned = np.zeros(3)
        self.controls = {}
        self.throttle = 0.0
        self.trim_result = None
        self._wing_out = []  # the computed wings' outputs of the last structural step
        self._static_guess = [None] * len(self.wings)  # the wings' last static equilibria (settle_static)

    @property
    def last_wing_outputs(self) -> list:
        """Every wing's outputs of the last structural step (or the trim), a mirrored wing's included (observers
        read them)."""
        out = self._wing_out
        return out + [out[0].mirror()] if self.symmetric and out else list(out)

    def _point_masses(self, outs):
        """The wings' nodes' mass centres for JSBSim's point masses from the computed wings' outputs ``outs``."""
        pos = [p.layout.mass_centres(o.frames, o.positions) for p, o in zip(self.wings, outs)]
        if self.symmetric:
            pos.append(pos[0] * _MIRROR)
        return np.concatenate(pos)

    # ------------------------------------------------------------------ the JSBSim state as the structure sees it
    def _posed_gust(self, st, ahead):
        """Our gust field posed in structural axes at the CG's earth position ``ahead`` seconds after ``st``."""
        if self.gust is None:
            return None
        rot = st.rot_se
        return self.gust.posed(rot, self.position_ned + ahead * st.v_ned - rot @ st.cg_struct)

    def _table_velocity(self, st, ahead: float = 0.0):
        """The reference point's velocity as JSBSim's tables see it: turned about the undeformed CG."""
        return st.struct_velocity(self.aircraft.reference_point, ahead, turn_about=self.cg0)[0]

    def _tail_correction(self, st, controls, t, gust, h=None):
        """(force, moment) JSBSim's tables miss on the rigid strips over an interval of ``h`` (default the structural
        step) from ``st`` at ``t``, taken at its mid-point (``gust``: our field posed there)."""
        if self.rigid_tail is None:
            return np.zeros(3), np.zeros(3)
        ahead = 0.5 * (self.dt if h is None else h)
        v, w, wind, _ = st.struct_kinematics(self.aircraft.reference_point, ahead=ahead)
        return self.rigid_tail.tail_correction(v, self._table_velocity(st, ahead), w, wind, controls, gust, t + ahead)

    # ------------------------------------------------------------------ observers
    def pose(self):
        """(rotation structural -> earth NED, earth NED position [m] of the structural origin, relative to the run's
        start point) at the current JSBSim state: a structural point x is at origin + R @ x."""
        st = self.jsb.state()
        rot = st.rot_se
        return rot, self.position_ned - rot @ st.cg_struct

    def momentum(self):
        """(linear momentum [N s], angular momentum about the CG [N m s]) of the aircraft, earth (NED) axes:
        JSBSim's rigid body plus the parts' own (:meth:`CoupledStep.momentum`)."""
        st = self.jsb.state()
        s = np.concatenate([units.body_to_struct(st.v_cg_body), units.body_to_struct(st.omega_body)])
        if self.step is not None:
            p, h = self.step.momentum(s, st.cg_struct, dt=self.dt)
        else:
            mass, _, inertia = self.aircraft.total_mass_properties()
            p, h = mass * s[:3], inertia @ s[3:]
        return st.rot_se @ p, st.rot_se @ h

    def geometry(self) -> dict:
        """The current deformed geometry in structural axes [m], for observers (telemetry): ``wings`` name ->
        (leading-edge, trailing-edge) node lines (n, 3), root first; ``wing_lift`` name -> lift per unit span at
        each strip [N/m]; ``surfaces`` rigid surface name -> list of (leading, trailing) lines (one per half);
        ``bodies`` name -> (2, 3) reference line of each rigid body; ``fuselage`` (a flexible one) member name ->
        (n, 3) deformed reference line."""
        wings, lift = {}, {}
        names = [n for n, _ in self.aircraft.wing_models()]
        for k, name in enumerate(names):
            lines, values = self._wing_lines(k, name)
            wings[name], lift[name] = lines, values
        fus, y_fus = self.fuselage, (self.step.states[-1] if self.fuselage is not None else None)
        surfaces = {}
        for surf in self.aircraft.surfaces:
            halves = [(surf.root, surf.tip)] + ([(surf.root * [1, -1, 1], surf.tip * [1, -1, 1])] if surf.mirror else [])
            lines = []
            for a, b in halves:
                line = np.linspace(a, b, surf.strips + 1)
                off = surf.chord * surf.chord_direction / np.linalg.norm(surf.chord_direction)
                le, te = line - surf.elastic_axis * off, line + (1.0 - surf.elastic_axis) * off
                lines.append((le, te) if fus is None else (fus.deform_points(y_fus, le), fus.deform_points(y_fus, te)))
            surfaces[surf.name] = lines
        out = {"wings": wings, "wing_lift": lift, "surfaces": surfaces,
               "bodies": {name: np.array([a, b]) for name, a, b, _ in self.aircraft.bodies}}
        if fus is not None:
            out["fuselage"] = fus.lines(y_fus)
        return out

    def _wing_lines(self, k, name):
        """The k-th wing's (leading edges, trailing edges) and lift per span: deformed after a step, else
        undeformed."""
        if k < len(self.last_wing_outputs):
            o = self.last_wing_outputs[k]
            part = self.wings[min(k, len(self.wings) - 1)]
            nodes, st = part.layout.strip_nodes, part.system.strip
            frames, pos = o.frames[nodes], o.positions[nodes]
            values = o.lift_per_span
        else:
            cache = self.__dict__.setdefault("_rigid_lines", {})
            if name not in cache:
                from flexflight.aero.strip import StripAero
                from flexflight.beams.ibeam import IBeamSystem

                wm = dict(self.aircraft.wing_models())[name]
                beam = IBeamSystem(wm)
                st = StripAero(beam, wm.aero, density=1.0, unsteady="quasi_steady")
                cache[name] = (st, beam.node_frame0[st.nodes],
                               self.aircraft.wing_root + beam.x0[st.nodes] - beam.x0[beam.root])
            st, frames, pos = cache[name]
            values = np.zeros(st.na)
        le = pos + np.einsum("nij,nj->ni", frames, st.r_le)
        te = pos + np.einsum("nij,nj->ni", frames, st.r_le + st.chord[:, None] * st.c)
        return (le, te), values

    # ------------------------------------------------------------------ trim
    def trim(self, speed: float, *, flexible: bool | None = None, x0=None, start: TrimPoint | None = None) -> Trim:
        """Level flight at ``speed``: angle of attack, elevator and throttle with u̇ = ẇ = q̇ = 0.

        Flexible trim puts the flexible parts in their static aeroelastic equilibrium at each trial (their air
        loads — whole when coupled, flexible minus rigid otherwise — and their deformed masses go to JSBSim);
        rigid trim does not. Engines' propellers are at their steady state for each trial's throttle and airspeed
        (:meth:`JSBSimModel.settle_propellers`).

        ``start``: the :attr:`Trim.point` of the same trim of an identical simulation (same aircraft, condition
        and options; a memo's value): no search, one evaluation at its controls from its parts' states. Every
        new simulation started from one point ends in the same state to the bit; the search's own simulation
        ends within round-off of it (JSBSim's propellers start each evaluation from the last one's speed).

        The search is Newton's method with a forward-difference Jacobian at ``x0`` improved by Broyden's update
        after every iteration (:class:`_TrimProblem`): one evaluation an iteration."""
        flex = self.flexible if flexible is None else flexible
        count = [0]
        alt = self.altitude0
        self.jsb.set(WING_AERO_SCALE, 0.0 if flex and self.inertial_coupling else 1.0)
        self.jsb.carry_wing_thrust(not (flex and self.step is not None))  # (the parts carry it once settled)

        def residual(u):
            alpha, elev, thr = u
            count[0] += 1
            self.jsb.initialise(altitude=alt, speed=speed, alpha=alpha, controls={"elevator": elev}, throttle=thr)
            if flex and self.step is not None:
                self.settle_static({"elevator": elev}, throttle=thr)
                self.jsb.fdm.run_ic()
            st = self.jsb.state()
            return np.array([st.accel_body[0] / units.G0, st.accel_body[2] / units.G0, st.omega_dot_body[1]])

        if start is None:
            u0 = np.clip(np.array(x0 if x0 is not None else [0.1, -0.05, 0.3], float), *TRIM_BOUNDS)
            sol = SimplifiedNewton(tol=TRIM_TOL, max_iterations=40, contraction=0.5).solve(
                _TrimProblem(residual), u0, raise_on_failure=False)
            res = sol.history[-1]
            if not sol.converged or res > TRIM_ACCEPT:
                a, e, t = sol.x
                raise NotConvergedError(f"trim at {speed:g} m/s not found (residual {res:.3e} after {count[0]} "
                                        f"evaluations; alpha {np.degrees(a):.2f} deg, elevator {np.degrees(e):.2f} "
                                        f"deg, throttle {t:.3f})", iterations=count[0], residual=res)
            guesses = self._static_guess
            point = TrimPoint(x=tuple(float(v) for v in sol.x), residual=res, evaluations=count[0],
                              static_guess=tuple(None if y is None else np.array(y) for y in guesses))
        else:
            point, res = start, start.residual
            self._static_guess = [None if y is None else np.array(y) for y in start.static_guess]
        residual(np.array(point.x))  # leave JSBSim and the parts at the solution
        count[0] = point.evaluations
        alpha, elev, thr = point.x
        if self.step is not None and not flex:
            # rigid trim of a flexible aircraft: its parts start at rest in that state
            self.jsb.set(WING_AERO_SCALE, 0.0 if self.inertial_coupling else 1.0)
            self.settle_static({"elevator": elev}, throttle=thr)
            self.jsb.fdm.run_ic()  # JSBSim's accelerations with the parts' loads (the first step starts from them)
        self.controls = {"elevator": float(elev)}
        self.throttle = float(thr)
        tip = float(self.last_wing_outputs[0].tip_displacement[2]) if flex and self.wings else 0.0
        self.trim_result = Trim(speed=speed, altitude=alt, alpha=float(alpha), elevator=float(elev),
                                throttle=float(thr), flexible=flex, residual=res, evaluations=count[0],
                                tip_displacement=tip,
                                propeller_rpm=tuple(float(e["rpm"]) for e in self.jsb.engine_states()),
                                point=point)
        self._prime()
        return self.trim_result

    def settle_static(self, controls=None, *, throttle=None):
        """Every flexible part at rest in the body in its static aeroelastic equilibrium in JSBSim's current
        state (steady straight flight, no rates) with the ``controls`` and the wings' engines at ``throttle``
        (default the simulation's); their deformed masses and loads (the wings' engines' thrust among them) to
        JSBSim (what the flexible trim does at each trial). The last equilibria are the next call's first
        guesses."""
        ys = self._static_guess
        st = self.jsb.state()
        v_ref, omega, wind, gravity = st.struct_kinematics(self.aircraft.reference_point)
        v_tab = self._table_velocity(st)
        ctrl = part_controls(controls, self.throttle if throttle is None else throttle)
        drive = rest_drive(self.aircraft.reference_point, v_ref, wind, gravity, controls=ctrl)
        states, outs = [], []
        force, moment, air = np.zeros(3), np.zeros(3), np.zeros(6)
        for k, part in enumerate(self.wings):
            y, ys[k] = part.trim_state(drive, y0=ys[k])
            states.append(y)
            outs.append(part.outputs(y, drive))
        self._wing_out = outs
        for out in self.last_wing_outputs:
            air += np.concatenate([out.force, out.moment])
        if self.inertial_coupling:
            force, moment = air[:3].copy(), air[3:].copy()
        else:
            force, moment = self._wing_correction(outs, v_tab, omega, wind, ctrl)
        if self.fuselage is not None:
            y_f, corr = self.fuselage.trim_state(drive, v_tab)
            states.append(y_f)
            force, moment, air = force + corr[:3], moment + corr[3:], air + corr
        if outs:
            self.jsb.set_point_masses(self._point_masses(outs))
        self.step.reset(states, air if self.inertial_coupling else None)
        self.jsb.carry_wing_thrust(False)
        self.jsb.set_correction(force, moment)

    def _wing_correction(self, outs, v_tab, omega, wind, controls):
        """(force, moment): the wings' air loads in ``outs`` less the undeformed wings' at the tables' velocity
        ``v_tab`` (what JSBSim's tables apply for them): :func:`wing_increment`."""
        return wing_increment(self.wings, outs, v_tab, omega, wind, controls, mirrored=self.symmetric)

    def _inputs(self, st, t, controls, gust, other=None) -> StepInputs:
        """The step's inputs from JSBSim's state ``st`` at ``t`` (``gust``: our field posed at the mid-point)."""
        wind, gravity = st.struct_air_gravity()
        s_n, sdot = st.struct_motion()
        return StepInputs(t=t, h=self.dt, s_n=s_n, sdot=sdot, wind=wind, gravity=gravity, gust=gust,
                          controls=controls, other=other,
                          rest=self.fuselage.tail if self.fuselage is not None else self.rigid_tail,
                          substeps=self.substeps)

    def _prime(self):
        """The first step's iteration matrices built on the trimmed state (:meth:`CoupledStep.prime`), from the
        inputs that step gets without control inputs; also loads the compiled code the run calls."""
        if self.step is None:
            return
        st = self.jsb.state()
        controls = part_controls(self.controls, self.throttle)
        gust = self._posed_gust(st, 0.5 * self.dt)
        other = np.concatenate(self._tail_correction(st, controls, 0.0, gust)) if self.inertial_coupling else None
        self.step.prime(self._inputs(st, 0.0, controls, gust, other))

    # ------------------------------------------------------------------ time run
    def run(self, duration: float, *, on_output=None, control_input=None, stop=None) -> dict:
        """Fly ``duration`` seconds from the current (trimmed) state; ``on_output(record)`` after every structural
        step; ``control_input(t) -> dict`` of control increments [rad] over the trim; ``stop()`` ends the run
        after a step when it returns True."""
        t = 0.0
        n = int(round(duration / self.dt))
        wall0 = time.perf_counter()
        peaks = {"tip": 0.0, "root_moment": 0.0, "load_factor_max": -np.inf, "load_factor_min": np.inf}
        coupled = self.inertial_coupling
        ref = self.aircraft.reference_point
        last = None  # the last state read while nothing can have changed JSBSim since (no callbacks)
        self.jsb.set_controls(self.controls, self.throttle)
        applied = self.controls  # the controls JSBSim has: set again only when they change
        k = -1
        for k in range(n):
            ctrl = dict(self.controls)
            if control_input is not None:
                for name, dv in control_input(t).items():
                    ctrl[name] = ctrl.get(name, 0.0) + dv
            for name, lim in self.aircraft.control_limits.items():
                if name in ctrl:
                    ctrl[name] = float(min(max(ctrl[name], -lim), lim))  # (np.clip's, NaN kept)
            if self.symmetric and (ctrl.get("aileron", 0.0) != 0.0 or ctrl.get("rudder", 0.0) != 0.0):
                raise ValueError(f"a symmetric run got an aileron or rudder input at t = {t:.3f} s")
            if coupled and (k or ctrl != applied):
                # JSBSim's accelerations at this instant with the step's controls: the step's starting rates and
                # loads (a control that changes acts in the step, not only in JSBSim's steps after it)
                if ctrl != applied:
                    self.jsb.set_controls(ctrl, self.throttle)
                    applied = ctrl
                self.jsb.apply()
                last = None
            st = self.jsb.state() if last is None else last
            controls = part_controls(ctrl, self.throttle)
            gust = self._posed_gust(st, 0.5 * self.dt)
            # the rigid tail's gust increment: once per structural step at its mid-point, held (coupled: part of the
            # body's balance; a rigid aircraft); with mean-axes wings at every JSBSim step (below)
            force = moment = np.zeros(3)
            if coupled or self.step is None:
                force, moment = self._tail_correction(st, controls, t, gust)
            wing_out, its = [], 0
            if self.step is not None:
                res = self.step.step(self._inputs(st, t, controls, gust,
                                                  np.concatenate([force, moment]) if coupled else None))
                its = res.iterations
                drive = res.motion.held(res.ds, gust=self._posed_gust(st, self.dt), t=t + self.dt)
                wing_out = [w.outputs(y, drive) for w, y in zip(self.wings, self.step.states)]
                if coupled:
                    # the wrench about JSBSim's CG over the step as a force at the reference point plus a couple; the
                    # parts' loads, solved with it
                    w_f, w_m = res.wrench[:3], res.wrench[3:]
                    force = force + w_f + res.loads[:3]
                    moment = moment + w_m + cross(res.cg - ref, w_f) + res.loads[3:]
                else:  # the end state's flexible-minus-rigid air loads, one step late
                    df, dm = self._wing_correction(wing_out, self._table_velocity(st, 0.5 * self.dt), drive.w,
                                                   drive.wind, controls)
                    force, moment = force + df, moment + dm
                self._wing_out = wing_out
                if wing_out:
                    self.jsb.set_point_masses(self._point_masses(wing_out))
            if ctrl != applied:
                self.jsb.set_controls(ctrl, self.throttle)
                applied = ctrl
            if coupled or self.step is None:
                self.jsb.set_correction(force, moment)
                self.jsb.apply()
                self.position_ned = self.jsb.step(self.position_ned, self.substeps)
            else:
                h = self.jsb.dt
                for j in range(self.substeps):
                    st_j = st if j == 0 else self.jsb.state()
                    tail = self._tail_correction(st_j, controls, t + j * h, self._posed_gust(st_j, 0.5 * h), h)
                    self.jsb.set_correction(force + tail[0], moment + tail[1])
                    self.jsb.apply()
                    self.position_ned = self.jsb.step(self.position_ned)
                force, moment = force + tail[0], moment + tail[1]
            t += self.dt
            st = self.jsb.state()
            if not all(map(math.isfinite, st.v_cg_body.tolist())) or st.altitude < -1000.0:
                raise NotConvergedError(f"the flight diverged at t = {t:.3f} s")
            rec = self._record(t, st, ctrl, wing_out, force, moment, its)
            for key in ("tip", "root_moment"):
                peaks[key] = max(peaks[key], abs(rec[key]))
            peaks["load_factor_max"] = max(peaks["load_factor_max"], rec["load_factor"])
            peaks["load_factor_min"] = min(peaks["load_factor_min"], rec["load_factor"])
            if on_output is not None:
                on_output(rec)
            limit = self.aircraft.bending_moment_limit
            if limit is not None:
                for w, o in zip(self.aircraft.wing_models(), wing_out):
                    if o.max_bending_moment > limit:
                        where = "root" if o.max_bending_element < 0 else f"element {o.max_bending_element}"
                        raise StructuralFailureError(
                            f"structural failure at t = {t:.3f} s: {w[0]} {where} carries a bending moment of "
                            f"{o.max_bending_moment:.1f} N m, above the wing's bending_moment_limit of {limit:g} N m "
                            f"({self.aircraft.source})")
            if stop is not None and stop():
                break
            last = st if on_output is None and stop is None else None
        return {"sim_time_s": t, "wall_s": time.perf_counter() - wall0, "steps": k + 1, **peaks}

    def _record(self, t, st, ctrl, wing_out, force, moment, its):
        rec = {"t": t, "north": self.position_ned[0], "east": self.position_ned[1], "altitude": st.altitude,
               "phi": st.euler[0], "theta": st.euler[1], "psi": st.euler[2], "alpha": st.alpha,
               "airspeed": st.airspeed, "load_factor": st.load_factor, "elevator": ctrl.get("elevator", 0.0),
               "throttle": self.throttle, "q": st.omega_body[1], "corr_fz": force[2], "corr_my": moment[1]}
        if wing_out:
            o = wing_out[0]
            rec["tip"] = float(o.tip_displacement[2])
            rec["root_moment"] = math.sqrt(o.root_bending @ o.root_bending)
            lift = o.lift_per_span
            names = self.__dict__.get("_lift_names")
            if names is None or len(names) != len(lift):
                names = self._lift_names = [f"lift_{i}" for i in range(len(lift))]
            rec.update(zip(names, lift.tolist()))
            rec["iterations"] = its
        else:
            rec["tip"] = 0.0
            rec["root_moment"] = 0.0
        if self.fuselage is not None:
            d = self.fuselage.node_displacements(self.step.states[-1])
            for name, node in self.fuselage.point_nodes.items():
                if name != self.fuselage.attach_name:
                    rec[f"fus_{name}_dz"] = float(d[node, 2])
                    rec[f"fus_{name}_ry"] = float(d[node, 4])
        return rec
