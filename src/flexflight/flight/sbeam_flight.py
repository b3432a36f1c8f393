r"""Strain-based (s-beam) wings in flight: the mean-axes exchange.

An aircraft whose wing model's members are all formulation ``"s"`` (or whose ``[wing]`` table says
``formulation = "s"``) flies wings that are :class:`~flexflight.aero.sbeam_system.SBeamAeroelasticSystem`
s: state y = [ε, ε̇, z], the free strains and curvatures of every element, their rates and the strips'
aerodynamic states (docs/sbeam-aeroelastic.md). Two pieces stand in for the intrinsic wing's:

- :class:`SBeamFlexibleWing`, the wing: the methods of
  :class:`~flexflight.flight.coupling.FlexibleWing` that trim and the mean-axes run call
  (``drive_root``, ``shape``, ``trim_state``, ``rigid_loads``, ``outputs``);
- :class:`SBeamMeanAxesStep`, the structural step, in place of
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

The inertially coupled step (the wings' momentum solved with the body) is i-beam only: it carries the
free nodes' absolute velocities as states, which the s-beam computes from the strain rates and the
root's motion instead. An s-beam aircraft therefore flies mean-axes wings by default, and asking for
the coupling is an error (:func:`check_coupling`).
"""

from __future__ import annotations

import numpy as np

from flexflight.aero.sbeam_system import SBeamAeroelasticSystem
from flexflight.aero.strip import resultant
from flexflight.analysis.dynamics import ResidualMidpointStepper
from flexflight.beams.tree import NS
from flexflight.errors import InputError
from flexflight.flight.aircraft import Aircraft
from flexflight.flight.coupling import FlexibleWing, _bending_kernel
from flexflight.flight.wingbody import MIRROR6, MassModel, WingBodyStep, _momentum, rest_inertia
from flexflight.rotations import cross

_SYM = 0.5 * (np.eye(6) + MIRROR6)  # the projection on motions symmetric about the x-z plane
_IN_PLANE = np.array([1.0, 0.0, 1.0])  # a vector's part in the plane of symmetry


def is_sbeam(aircraft: Aircraft) -> bool:
    """Whether the aircraft's wings are strain-based beams."""
    return aircraft.wing_formulation == "s"


def check_coupling(aircraft: Aircraft, inertial_coupling, *, source=None, key="inertial_coupling") -> None:
    """InputError if the wings' inertial coupling is asked for (``True``) on an aircraft with s-beam wings:
    the wing-body step is i-beam only. ``source``/``key`` name where it was asked (a scenario's
    ``run.inertial_coupling``; default the aircraft file and the keyword)."""
    if inertial_coupling and is_sbeam(aircraft):
        raise InputError(source or aircraft.source, key, "false or absent for an aircraft with s-beam wings "
                         "(formulation 's'): they fly mean-axes wings only, the wings stepped with the body is "
                         "i-beam only (docs/flight.md, 's-beam wings')", inertial_coupling)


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

    def momentum(self, s_cg, cg):
        """(linear momentum, angular momentum about ``cg``) of the whole aircraft, structural axes, for
        JSBSim's body velocity ``s_cg`` = (v_cg, ω): the rest of it moving with JSBSim's rigid body, the
        wings' free nodes with their absolute velocities in the current drive (the mirror image's the
        reflection)."""
        pi = np.zeros(6)
        for w in self.wings:
            pos, frames = w.shape(w.y)
            v6 = w.system.free_node_velocities(w.y, self._t)
            pi += _momentum(w, v6, w.free_mass, frames, pos, self.ref)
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
