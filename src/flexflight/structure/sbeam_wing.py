r"""A strain-based (s-beam) wing as a part of the structural step.

The wing is a :class:`~flexflight.aero.sbeam_system.SBeamAeroelasticSystem` (state y = [ε, ε̇, z]: the free
strains and curvatures of every element, their rates and the strips' aerodynamic states; docs/sbeam-aeroelastic.md)
whose root rides on the body. Over a step with the body's velocity change Δs the root is driven by the body's
velocity growing linearly through the step, s(τ) = s_a + (τ − tₙ) Δs/h (velocity at the mid-point, acceleration
Δs/h), so the base acceleration loads the wing through its inertia. The step's residual is the system's own
implicit mid-point residual (its E depends on the strains). The wing's terms of the body's balance
(:mod:`flexflight.structure.body`): the free nodes' absolute momentum at the end, from the strains, their
rates and the root's velocity there (s_a + Δs); the strips' apparent-mass force −M_a dW/dt at the mid-point
(the s-beam carries it as inertia) times h; the mid-point strips' air loads; the point masses at the end.
The s-beam's velocities follow the root, so nothing needs shifting when JSBSim's body ends a step a little off:
Πⁿ is taken with the root at the body's velocity at the step's start.
"""

from __future__ import annotations

import numpy as np

from flexflight.errors import InputError

from flexflight.aero.sbeam_system import SBeamAeroelasticSystem
from flexflight.aero.strip import resultant
from flexflight.analysis.aeroelastic import equilibrium
from flexflight.beams.tree import NS
from flexflight.numerics import norm
from flexflight.structure.body import loads_and_masses_kernel, momentum_kernel
from flexflight.structure.motion import Drive
from flexflight.structure.wing import (WingLayout, WingOutputs, bending_kernel, predicted, scaled_stiffness,
                                      strip_aero_only)


class SBeamStep:
    """One step of an :class:`SBeamWing`: the start state ``y_n``, its momentum ``pi_n``, the motion."""

    __slots__ = ("y_n", "pi_n", "motion")

    def __init__(self, y_n, pi_n, motion):
        self.y_n, self.pi_n, self.motion = y_n, pi_n, motion


class SBeamWing:
    """A flexible s-beam wing (module docstring); the arguments as :class:`~flexflight.structure.ibeam_wing.IBeamWing`."""

    def __init__(self, name, model, *, root, ref, density, unsteady=None, stiffness_scale: float = 1.0):
        strip_aero_only(model)
        if model.engines:
            raise InputError(model.source, "engines", "no [engines] on an s-beam wing in flight (they fly on i-beam "
                             "wings, formulation \"i\")", [e.name for e in model.engines], has_got=True)
        system = SBeamAeroelasticSystem(scaled_stiffness(model, stiffness_scale), speed=0.0, density=density,
                                        gust=None, unsteady=unsteady)
        system.strip.gust_in_air_mass = False
        system.beam.set_gravity(np.zeros(3))
        self.system, self.beam, self.name = system, system.beam, name
        self.layout = WingLayout(name, system.beam, system.strip, model.aero, root=root, ref=ref, density=density)
        self.n = system.n_state
        # the free nodes' apparent mass (local 6x6): the s-beam carries its force -M_a dW/dt as inertia
        self._free_added = np.ascontiguousarray(system.apparent_mass()[self.layout.free_nodes])

    # ------------------------------------------------------------------ the part's interface
    def initial_state(self):
        return np.zeros(self.n)

    def exchange_inertia(self):
        return self.layout.exchange_inertia()

    def first_moment(self, y, h=None):
        return np.zeros(3)  # JSBSim holds the wing's deformed masses

    def _drive(self, drive: Drive):
        """The system's root driven by ``drive`` (this part's own workspace)."""
        lay = self.layout
        v, w, a, alpha = drive.at(lay.root)
        accelerating = bool(a.any() or alpha.any())
        self.system.drive_root(v, w, wind=drive.wind, gravity=drive.gravity, position=lay.root, frame=lay.root_frame,
                               acceleration=a if accelerating else None,
                               angular_acceleration=alpha if accelerating else None, t_ref=drive.t_ref)
        self.system.set_air(gust=drive.gust, controls=drive.controls or {})

    def _momentum(self, y, t, out):
        """The free nodes' absolute momentum about the reference point in state ``y`` into ``out`` (6,), the root's
        velocity that of the current drive at time ``t``; returns the nodes' (frames, positions)."""
        lay = self.layout
        loc, frames, pos = self.system.node_motion(y, t)
        frames, pos = np.ascontiguousarray(frames), np.ascontiguousarray(pos)
        momentum_kernel(np.ascontiguousarray(loc[lay.free_nodes]), lay.free_mass, frames, pos, lay.free_nodes,
                        lay.ref, out)
        return frames, pos

    def _terms(self, y, t, ev, h):
        """The 31 terms at the end state ``y`` (root velocity at time ``t``), with the mid-point evaluation ``ev``
        (None: no loads)."""
        lay = self.layout
        out = np.zeros(31)
        frames, pos = self._momentum(y, t, out[0:6])
        if ev is None:
            loads, frames_m, pos_m, nodes = np.zeros((0, 6)), frames, pos, lay.strip_nodes[:0]
        else:
            frames_m, pos_m = np.ascontiguousarray(ev["frames"]), np.ascontiguousarray(ev["pos"])
            momentum_kernel(np.ascontiguousarray(ev["wdot"][lay.free_nodes]), self._free_added, frames_m, pos_m,
                            lay.free_nodes, lay.ref, out[6:12])
            out[6:12] *= h
            loads, nodes = np.ascontiguousarray(ev["loads"]), lay.strip_nodes
        loads_and_masses_kernel(frames_m, pos_m, loads, nodes, lay.point_masses, np.ascontiguousarray(frames),
                                np.ascontiguousarray(pos), lay.mass_offsets, lay.ref, out)
        return out

    def mass_terms(self, y):
        frames, pos = self.system.kinematics(y)
        out = np.zeros(31)
        loads_and_masses_kernel(frames, pos, np.zeros((0, 6)), self.layout.strip_nodes[:0], self.layout.point_masses,
                                np.ascontiguousarray(frames), np.ascontiguousarray(pos), self.layout.mass_offsets,
                                self.layout.ref, out)
        return out

    def momentum(self, y, s, h=None):
        """The free nodes' absolute momentum about the reference point, the root moving with the body's velocity
        ``s`` = (v_A, ω)."""
        self._drive(Drive(ref=self.layout.ref, v=s[:3], w=s[3:], gravity=np.zeros(3), wind=np.zeros(3)))
        out = np.empty(6)
        self._momentum(y, 0.0, out)
        return out

    def begin(self, y_n, motion, s_end=None) -> SBeamStep:
        """The step's fixed data: Πⁿ with the root at the body's velocity at the start (``s_end`` is not needed)."""
        y = np.array(y_n, float)
        return SBeamStep(y, self.momentum(y, motion.s_a), motion)

    def guess(self, step: SBeamStep, changes):
        return predicted(step.y_n, changes)

    def evaluate(self, step: SBeamStep, x, ds, terms, g):
        """The residual into ``g`` (None: not wanted); (‖g‖, the 31 terms at the end state (if ``terms``), the step's
        force level)."""
        m = step.motion
        self._drive(m.drive(ds))
        r, _, level = self.system.step_residual(step.y_n, x, m.t, m.h, jacobian=False)
        if g is not None:
            g[:] = r
        out = self._terms(x, m.t + m.h, self.system.last_evaluation, m.h) if terms else None
        return norm(r), out, level

    def factorise(self, step: SBeamStep, x, ds):
        m = step.motion
        self._drive(m.drive(ds))
        _, jac, _ = self.system.step_residual(step.y_n, x, m.t, m.h, jacobian=True)
        solve = self.system.step_solver(jac, m.h)

        def solve_any(b):
            return np.column_stack([solve(b[:, j]) for j in range(b.shape[1])]) if b.ndim == 2 else solve(b)

        return solve_any

    def end(self, step: SBeamStep, x):
        return x

    # ------------------------------------------------------------------ outputs and trim
    def outputs(self, y, drive: Drive) -> WingOutputs:
        """The wing in state ``y`` in the held ``drive``: deformed geometry, the strips' air loads, the tip, the
        root bending moment (the whole wing's balance with the strain accelerations of its equations of motion)
        and the elements' largest bending moment (stiffness times curvature)."""
        held = Drive(ref=drive.ref, v=drive.v, w=drive.w, gravity=drive.gravity, wind=drive.wind, gust=drive.gust,
                     t=drive.t, controls=drive.controls)
        self._drive(held)
        lay, beam, sysm = self.layout, self.beam, self.system
        frames, pos, loads, root = sysm.balance(y, drive.t)
        nodes = lay.strip_nodes
        f, force, moment = resultant(frames[nodes], pos[nodes], loads, lay.ref)
        eps = sysm.strains(y).reshape(beam.n_strain_elements, NS)
        elem = np.linalg.norm(np.einsum("eij,ej->ei", beam.stiffness, eps)[:, 4:6], axis=1)
        root_m, bending = np.empty(3), np.empty(1 + len(elem))
        bending_kernel(np.ascontiguousarray(frames[beam.root]), np.ascontiguousarray(root[3:]), elem, root_m, bending)
        return lay.record(frames, pos, f, force, moment, root_m, bending)

    def rigid_loads(self, v_ref_tables, omega, wind, controls):
        return self.layout.rigid.loads(v_ref_tables, omega, wind, controls)

    def trim_state(self, drive: Drive, y0=None):
        """The wing in steady straight flight at the drive's velocity: its static equilibrium at rest in the body
        frame (strain rates zero; the uniform translation is the root's drive). Returns (state, static state)."""
        self._drive(Drive(ref=drive.ref, v=np.zeros(3), w=np.zeros(3), gravity=drive.gravity,
                          wind=drive.wind - drive.v, controls=drive.controls))
        eq = equilibrium(self.system, y0=y0)
        return eq.y.copy(), eq.y
