r"""Strain-based (s-beam) wings in flight: stepped with the body, or the mean-axes exchange.

An aircraft whose wing model's members are all formulation ``"s"`` (or whose ``[wing]`` table says
``formulation = "s"``) flies wings that are :class:`~flexflight.aero.sbeam_system.SBeamAeroelasticSystem`
s: state y = [ε, ε̇, z], the free strains and curvatures of every element, their rates and the strips'
aerodynamic states (docs/sbeam-aeroelastic.md). Three pieces stand in for the intrinsic wing's:

- :class:`SBeamFlexibleWing`, the wing: the methods of
  :class:`~flexflight.flight.coupling.FlexibleWing` that trim and the mean-axes run call
  (``drive_root``, ``shape``, ``trim_state``, ``rigid_loads``, ``outputs``);
- :class:`SBeamWingBodyStep`, the wings stepped with the body (the default, as for i-beam wings):
  :class:`~flexflight.flight.wingbody.WingBodyStep`'s monolithic step and bordered Newton with the
  s-beam's own residual. The unknowns are each wing's [ε, ε̇, z] at the step's end and the body's
  velocity change Δs at the reference point. Over the step the body's velocity grows linearly,
  s(t) = sⁿ + (t − tₙ) Δs/h, and each root is driven by it (velocity at the mid-point, acceleration
  Δs/h): the base acceleration loads the wing through its inertia, as in the mean-axes step, but it
  is now the body's own, solved for. The balance is the i-beam step's,
  Tⁿ⁺¹ − Tⁿ + h X(s½) T½ = h F½ with T = M₀ s + Π, where Π, the free nodes' absolute momentum, is
  computed from the strains, their rates and the root's velocity (at the step's end, s_A + Δs), the
  strips' apparent mass force is −M_a dW/dt at the mid-point (the s-beam carries it as inertia), and
  the wings' air loads are the mid-point strips'. JSBSim gets the same wrench. Where the i-beam has to
  shift its absolute velocities when JSBSim's body ends a little off the step's end, the s-beam's
  velocities follow the root: Πⁿ is taken with the root at JSBSim's velocity.
- :class:`SBeamMeanAxesStep`, the mean-axes step (``inertial_coupling = false``), in place of
  :class:`~flexflight.flight.wingbody.WingBodyStep` with ``coupled=False``, with its semantics:
  the step's body velocity at the reference point A is JSBSim's, extrapolated to the step's
  mid-point with JSBSim's rates,

  .. math::

     s_{1/2} = s_A^n + \tfrac h2\,\dot s_A^n,\qquad s_A = (v_{cg} + \omega\times(A - c),\ \omega),\quad
     \dot s_A = (\dot v_{cg} + \dot\omega\times(A - c),\ \dot\omega),

  with c the CG of the step's starting shape; each root is driven at
  v_{1/2} + ω_{1/2} × (root − A), ω_{1/2}, gravity turned to the mid-point attitude
  g − (h/2) ω_{1/2} × g; a mirrored (symmetric) run projects s, ṡ, the wind and gravity on the
  plane of symmetry. Each wing then takes one implicit mid-point step on its own
  (:class:`~flexflight.analysis.dynamics.ResidualMidpointStepper`: its state-dependent E needs the
  system's own residual), predicted by the last step's change. Nothing of the wings' relative
  motion goes back to the body; the run hands JSBSim the end state's flexible-minus-rigid air
  loads, one structural step late.
"""

from __future__ import annotations

from contextlib import contextmanager

import numpy as np

from flexflight.aero.sbeam_system import SBeamAeroelasticSystem
from flexflight.aero.strip import resultant
from flexflight.analysis.dynamics import ResidualMidpointStepper
from flexflight.beams.tree import NS
from flexflight.errors import InputError
from flexflight.flight.aircraft import Aircraft
from flexflight.flight.coupling import FlexibleWing, _bending_kernel
from flexflight.flight.wingbody import (_MIRROR_TERMS, MIRROR6, MassModel, WingBodyStep, _fixed_loads_kernel,
                                        _momentum, _norm, rest_inertia)
from flexflight.rotations import cross

_SYM = 0.5 * (np.eye(6) + MIRROR6)  # the projection on motions symmetric about the x-z plane
_IN_PLANE = np.array([1.0, 0.0, 1.0])  # a vector's part in the plane of symmetry


def is_sbeam(aircraft: Aircraft) -> bool:
    """Whether the aircraft's wings are strain-based beams."""
    return aircraft.wing_formulation == "s"


def check_coupling(aircraft: Aircraft, inertial_coupling, *, source=None, key="inertial_coupling") -> None:
    """InputError if the wings' inertial coupling is asked for (``True``) on an aircraft with s-beam wings and a
    flexible fuselage: the wings and a flexible fuselage stepped with the body together is i-beam only.
    ``source``/``key`` name where it was asked (a scenario's ``run.inertial_coupling``; default the aircraft
    file and the keyword)."""
    if inertial_coupling and is_sbeam(aircraft) and aircraft.fuselage is not None:
        raise InputError(source or aircraft.source, key, "false or absent for an aircraft with s-beam wings "
                         "(formulation 's') and a flexible fuselage: the wings and the fuselage stepped with the "
                         "body together is i-beam only (docs/flight.md, 's-beam wings')", inertial_coupling)


class SBeamFlexibleWing(FlexibleWing):
    """One flexible s-beam semi-wing whose root rides on the aircraft (structural frame): the interface of
    :class:`~flexflight.flight.coupling.FlexibleWing` that the mean-axes exchange uses.

    ``y`` is the system's state [ε, ε̇, z]. The free nodes' absolute velocities are not in it: they
    follow from the root's drive and the strain rates (``system.free_node_velocities``)."""

    def __init__(self, name, model, aircraft: Aircraft, *, density, gust=None, stiffness_scale: float = 1.0):
        self._common(name, model, aircraft, SBeamAeroelasticSystem, density, gust, stiffness_scale)
        self._root_frame = np.array(self.beam.node_frame0[self.beam.root], float)
        self.y = None
        self.controls = {}

    def drive_root(self, v_root, omega, wind, gravity, *, acceleration=None, angular_acceleration=None, t_ref=0.0):
        """Drive the root with velocity ``v_root`` and the body rates (structural axes), held over a step,
        or, with the root's ``acceleration`` and ``angular_acceleration``, taken at ``t_ref`` and growing
        linearly (:meth:`SBeamAeroelasticSystem.drive_root`)."""
        self.system.drive_root(v_root, omega, wind=wind, gravity=gravity, position=self.root, frame=self._root_frame,
                               acceleration=acceleration, angular_acceleration=angular_acceleration, t_ref=t_ref)

    def shape(self, y):
        """(positions, frames) of every node in state ``y``, structural axes."""
        frames, pos = self.system.kinematics(y)
        return pos, frames

    def trim_state(self, v_ref, wind, gravity, y0=None):
        """Static equilibrium in steady straight flight (no rates): the wing at rest in the body frame. The
        strain rates are zero; the uniform translation at ``v_ref`` is the root's drive."""
        eq = self._at_rest(v_ref, wind, gravity, y0)
        self.drive_root(v_ref, np.zeros(3), wind, gravity)  # no rates: the root moves with the reference point
        self.y = eq.y.copy()
        return eq.y

    def outputs(self, t, v_ref, omega, wind, v_ref_tables=None, *, correction: bool = True):
        """As :meth:`FlexibleWing.outputs`: deformed node positions and frames, the strips' air loads and
        their flexible-minus-rigid correction about the reference point (structural axes), the tip, the
        root bending moment (the whole wing's balance with the strain accelerations of its equations of
        motion, :meth:`SBeamAeroelasticSystem.balance`) and the elements' largest bending moment
        (stiffness times curvature), in the current drive."""
        beam, sysm = self.beam, self.system
        sysm.wind = wind
        # the root's velocity of the step's drive, at its mid-point, as the rigid loads subtracted (and as the
        # intrinsic wing, whose drive is held over the step)
        acc, beam.root_acceleration = beam.root_acceleration, None
        try:
            frames, pos, loads, root = sysm.balance(self.y, t)
        finally:
            beam.root_acceleration = acc
        nodes = sysm.strip.nodes
        f, force, moment = resultant(frames[nodes], pos[nodes], loads, self.ref)
        eps = sysm.strains(self.y).reshape(beam.n_strain_elements, NS)
        elem = np.linalg.norm(np.einsum("eij,ej->ei", beam.stiffness, eps)[:, 4:6], axis=1)
        root_m, bending = np.empty(3), np.empty(1 + len(elem))
        _bending_kernel(np.ascontiguousarray(frames[beam.root]), np.ascontiguousarray(root[3:]), elem, root_m, bending)
        return self._output_record(frames, pos, f, force, moment, root_m, bending, correction, v_ref, v_ref_tables,
                                   omega, wind)


class SBeamMeanAxesStep:
    """One mean-axes structural step of the computed s-beam wings (module docstring): the interface of
    :class:`~flexflight.flight.wingbody.WingBodyStep` with ``coupled=False``.

    ``wings``: the computed :class:`SBeamFlexibleWing` s; ``mirrored``: a second, mirror-image wing that
    is not computed (symmetric flight)."""

    coupled = False

    def __init__(self, wings, aircraft, *, mirrored: bool = False, coupled: bool = False, tol: float = 1e-8,
                 max_iterations: int = 20, contraction: float = 0.2):
        if coupled:
            check_coupling(aircraft, True)
        self.wings = list(wings)
        self.mirrored = bool(mirrored)
        self.ref = np.asarray(aircraft.reference_point, float)
        self.mass = MassModel(aircraft)
        self.m0 = rest_inertia(self)  # for the momentum observer
        self._t = 0.0  # the time the wings' drive was last stepped to
        self.steppers = [ResidualMidpointStepper(w.system, tol=tol, max_iterations=max_iterations,
                                                 contraction=contraction) for w in self.wings]
        self.last_iterations = 0
        self.wrench = np.zeros(6)  # nothing of the wings' relative motion reaches JSBSim
        self.aero = np.zeros(6)
        self._dy = None  # the wings' change over the last step (the next step's predictor)
        self._h = None
        #: drive the roots with JSBSim's acceleration over the step (module docstring); False holds the
        #: mid-point velocity, and the wings never feel the body's acceleration (a study switch)
        self.base_acceleration = True

    def reset(self, aero, other=None):
        """The wings were put at rest in the body (trim); ``aero`` (force; moment about the reference point)
        is their air loads (``other`` is ignored: mean axes)."""
        self.wrench = np.zeros(6)
        self.aero = np.asarray(aero, float)
        self._dy = None

    positions = WingBodyStep.positions
    _to_ref = WingBodyStep._to_ref

    def momentum(self, s_cg, cg, dt=None):
        """(linear momentum, angular momentum about ``cg``) of the whole aircraft, structural axes, for
        JSBSim's body velocity ``s_cg`` = (v_cg, ω): the rest of it moving with JSBSim's rigid body, the
        wings' free nodes with their absolute velocities in the current drive (the mirror image's the
        reflection). ``dt`` is ignored (no flexible fuselage)."""
        pi = np.zeros(6)
        for w in self.wings:
            pi += _free_momentum(w, w.y, *w.shape(w.y), self.ref, self._t)
        if self.mirrored:
            pi += MIRROR6 @ pi
        t = self.m0 @ self._to_ref(np.asarray(s_cg, float), cg) + pi
        return t[:3], t[3:] + cross(self.ref - cg, t[:3])

    def step(self, t, h, s_n, sdot_jsb, wind, gravity, other=None, *, substeps: int = 1, rest=None):
        """Step the wings over [t, t + h], driven by JSBSim's body velocity ``s_n`` = (v_cg, ω) and rates
        ``sdot_jsb`` (structural axes) extrapolated to the step's mid-point. Returns (velocity of the
        reference point and ω at the mid-point, the CG of the starting shape, Newton iterations).
        ``other``, ``substeps`` and ``rest`` are ignored (mean axes: nothing is balanced with the body)."""
        s_n, sdot = np.asarray(s_n, float), np.asarray(sdot_jsb, float)
        if self.mirrored:  # the mirror image follows the computed wing: the body moves in the plane of symmetry
            s_n, sdot = _SYM @ s_n, _SYM @ sdot
            gravity = gravity * _IN_PLANE
            wind = wind * _IN_PLANE
        _, cg, _ = self.mass.properties(self.positions([w.shape(w.y)[0] for w in self.wings]))
        arm = self.ref - cg
        s_a = np.concatenate([s_n[:3] + cross(s_n[3:], arm), s_n[3:]])
        sdot_a = np.concatenate([sdot[:3] + cross(sdot[3:], arm), sdot[3:]])
        s_mid = s_a + 0.5 * h * sdot_a
        g_mid = gravity - 0.5 * h * cross(s_mid[3:], gravity)  # an earth vector at the mid-point attitude
        for w in self.wings:
            arm_w = w.root - self.ref
            if self.base_acceleration:
                w.drive_root(s_mid[:3] + cross(s_mid[3:], arm_w), s_mid[3:], wind, g_mid,
                             acceleration=sdot_a[:3] + cross(sdot_a[3:], arm_w), angular_acceleration=sdot_a[3:],
                             t_ref=t + 0.5 * h)
            else:
                w.drive_root(s_mid[:3] + cross(s_mid[3:], arm_w), s_mid[3:], wind, g_mid)
        predict = self._dy is not None and self._h == h
        its = 0
        dys = []
        for k, (w, stepper) in enumerate(zip(self.wings, self.steppers)):
            y_new, it = stepper.step(w.y, t, h, guess=w.y + self._dy[k] if predict else None,
                                     what=f"{w.name}: structural step")
            dys.append(y_new - w.y)
            w.y = y_new
            its = max(its, it)
        self._dy, self._h, self._t = dys, h, t + h
        self.last_iterations = its
        return s_mid[:3], s_mid[3:], cg, its


def _free_momentum(wing, y, pos, frames, point, t=0.0):
    """(6,): an s-beam wing's free nodes' absolute momentum about ``point`` in state ``y`` (shape ``pos``, ``frames``),
    their velocities from the strain rates and the root's drive at time ``t``."""
    return _momentum(wing, wing.system.free_node_velocities(y, t), wing.free_mass, frames, pos, point)


class _Solve:
    """A factorised iteration matrix as the wing-body step uses one: ``solve(b)``."""

    __slots__ = ("solve",)

    def __init__(self, solve):
        self.solve = solve


class SBeamWingBodyStep(WingBodyStep):
    """One structural step of the computed s-beam wings with the body (module docstring): the coupled
    :class:`~flexflight.flight.wingbody.WingBodyStep` with the wings' parts of it for the s-beam's state.

    ``wings``: the computed :class:`SBeamFlexibleWing` s; ``mirrored``: a second, mirror-image wing that is
    not computed (symmetric flight). Coupled only (:class:`SBeamMeanAxesStep` is the mean-axes step)."""

    def __init__(self, wings, aircraft, *, mirrored: bool = False, coupled: bool = True, tol: float = 1e-8,
                 max_iterations: int = 20, contraction: float = 0.2):
        if not coupled:
            raise ValueError("SBeamWingBodyStep steps the wings with the body: SBeamMeanAxesStep is the mean-axes step")
        super().__init__(wings, aircraft, mirrored=mirrored, coupled=True, tol=tol, max_iterations=max_iterations,
                         contraction=contraction)
        # the free nodes' apparent mass (local 6x6): the s-beam carries its force -M_a dW/dt as inertia
        self._free_added = [np.ascontiguousarray(w.system._added[w.beam.free_nodes]) for w in self.wings]

    @contextmanager
    def _wings_kept(self):
        """:meth:`WingBodyStep._wings_kept`, the roots' acceleration and the systems' last evaluation too."""
        kept = [(w.beam.root_acceleration, w.system.last_strip_loads, w.system.last_evaluation) for w in self.wings]
        try:
            with WingBodyStep._wings_kept(self):
                yield
        finally:
            for w, (acc, loads, ev) in zip(self.wings, kept):
                w.beam.root_acceleration, w.system.last_strip_loads, w.system.last_evaluation = acc, loads, ev

    def _wing_terms(self, k, y, pos, frames, t=None, ev=None, h=1.0):
        """Wing ``k``'s terms of the body's balance (:func:`~flexflight.flight.wingbody_kernels._wing_terms_kernel`'s
        layout) in state ``y`` of shape ``pos``, ``frames``: [0:6] Π, with the root's drive at time ``t`` (if
        given); [6:12] h times the strips' apparent-mass force M_a dW/dt and [12:18] the strips' air loads, of the
        mid-point evaluation ``ev`` (if given); [18:31] the point masses' sums."""
        w, ref, out = self.wings[k], self.ref, np.zeros(31)
        if t is not None:
            out[0:6] = _free_momentum(w, y, pos, frames, ref, t)
        if ev is not None:
            fn, nodes = w.beam.free_nodes, w.system.strip.nodes
            frames_m, pos_m = np.ascontiguousarray(ev["frames"]), np.ascontiguousarray(ev["pos"])
            out[6:12] = h * _momentum(w, ev["wdot"][fn], self._free_added[k], frames_m, pos_m, ref)
            _, out[12:15], out[15:18] = resultant(frames_m[nodes], pos_m[nodes], ev["loads"], ref)
        m = self._point_masses[k]
        out[18] = m.sum()
        out[19:22] = m @ pos
        out[22:31] = (pos.T * m @ pos).ravel()
        return out

    def _mirrored(self, terms):
        return terms + _MIRROR_TERMS * terms if self.mirrored else terms

    def _start_general(self, c, sdot, gravity, other):
        """The step's start (:meth:`WingBodyStep._start`): the mass properties of the starting shape, then Πⁿ
        with the roots at JSBSim's velocity (where the step's drive starts, whatever Δs)."""
        shapes = [w.shape(y) for w, y in zip(self.wings, c.y_n)]
        terms = self._mirrored(sum(self._wing_terms(k, y, *shapes[k]) for k, y in enumerate(c.y_n)))
        c.mass, c.cg, c.j_n = self._mass_properties(terms)
        c.s_a = self._to_ref(c.s_n, c.cg)
        self._drive_all(c, np.zeros(6))
        pi = sum(_free_momentum(w, y, *shapes[k], self.ref, c.t) for k, (w, y) in enumerate(zip(self.wings, c.y_n)))
        c.pi_n = pi + MIRROR6 @ pi if self.mirrored else pi
        c.scale_b = _fixed_loads_kernel(c.mass, c.j_n, sdot, c.s_n, self.wrench, c.cg, self.ref, self.aero,
                                        self.other, other, self.m0, c.s_a, c.pi_n, c.h, _norm(gravity), c.ds0,
                                        c.f_fixed, c.t_n)

    def _drive_all(self, c, ds):
        """Drive every computed wing for the body velocity change ``ds`` over the step (unless they are already):
        the root's velocity and ω at the step's mid-point, growing at Δs/h through it (t_ref the mid-point), with
        gravity (an earth vector) turned to the mid-point attitude."""
        ds = np.asarray(ds, float)
        key = ds.tobytes()
        if c.driven == key:
            return
        s_mid, acc = c.s_a + 0.5 * ds, ds / c.h
        g_mid = c.gravity - 0.5 * c.h * cross(s_mid[3:], c.gravity)
        for w in self.wings:
            arm = w.root - self.ref
            w.drive_root(s_mid[:3] + cross(s_mid[3:], arm), s_mid[3:], c.wind, g_mid,
                         acceleration=acc[:3] + cross(acc[3:], arm), angular_acceleration=acc[3:], t_ref=c.tm)
        c.driven = key

    def _wings(self, c, x_new, ds, jacobian):
        """The wings' mid-point residuals with the drive of ``ds`` (:meth:`SBeamAeroelasticSystem.step_residual`):
        (g, g, Jacobians or None, None, the largest relative residual); the scale of each wing's its first
        trial's force level."""
        self._drive_all(c, ds)
        gs, jacs, rel = [], [], 0.0
        for k, w in enumerate(self.wings):
            g, jac, level = w.system.step_residual(c.y_n[k], x_new[k], c.t, c.h, jacobian=jacobian)
            if c.scales[k] is None:
                c.scales[k] = level
            rel = max(rel, _norm(g) / c.scales[k])
            gs.append(g)
            jacs.append(jac)
        return gs, gs, jacs, [None] * len(gs), rel

    def _balance_terms(self, c, x_new, ds, fresh):
        """The wings' summed terms of the balance: Π at the step's end (the roots then at s_A + Δs), the
        apparent-mass force and the air loads of the mid-point evaluation (made unless ``fresh``)."""
        if not fresh:
            self._wings(c, x_new, ds, False)
        t_end = c.t + c.h
        terms = sum(self._wing_terms(k, y, *w.shape(y), t=t_end, ev=w.system.last_evaluation, h=c.h)
                    for k, (w, y) in enumerate(zip(self.wings, x_new)))
        return self._mirrored(terms)

    def _iteration_matrices(self, c, jacs):
        """Per wing its step Jacobian's solve (:meth:`SBeamAeroelasticSystem.step_solver`)."""
        return [_Solve(w.system.step_solver(jac, c.h)) for w, jac in zip(self.wings, jacs)]

    def _residual_change(self, c, k, g, ym, x):
        """Wing ``k``'s residual's change when the drive moved (its velocity and acceleration), from its residual
        ``g`` at ``x``."""
        g_p, _, _ = self.wings[k].system.step_residual(c.y_n[k], x, c.t, c.h, jacobian=False)
        return g_p - g

    def _solve_columns(self, k, b):
        """Wing ``k``'s step Jacobian's solve of the columns of ``b``."""
        return np.column_stack([self._lu[k].solve(b[:, j]) for j in range(b.shape[1])])

    def momentum(self, s_cg, cg, dt=None):
        """(linear momentum, angular momentum about ``cg``) of the whole aircraft, structural axes, for JSBSim's
        body velocity ``s_cg`` = (v_cg, ω): the rest of it moving with JSBSim's rigid body, the wings' free nodes
        with their absolute velocities, the roots moving with it (the mirror image's the reflection). ``dt`` is
        ignored (no flexible fuselage)."""
        s_a = self._to_ref(np.asarray(s_cg, float), cg)
        pi = np.zeros(6)
        with self._wings_kept():
            for w in self.wings:
                w.drive_root(s_a[:3] + cross(s_a[3:], w.root - self.ref), s_a[3:], w.system.wind, w.beam.gravity)
                pi += _free_momentum(w, w.y, *w.shape(w.y), self.ref)
        if self.mirrored:
            pi += MIRROR6 @ pi
        t = self.m0 @ s_a + pi
        return t[:3], t[3:] + cross(self.ref - cg, t[:3])
