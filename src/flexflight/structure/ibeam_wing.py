r"""An intrinsic-beam (i-beam) wing as a part of the structural step.

The wing is an :class:`~flexflight.aero.system.AeroelasticSystem` (intrinsic beam plus strips, state
y = [V, Ω at the free nodes; F, M at the elements; aerodynamic states], E ẏ = r(y)) whose root rides on the
body. Over a step [t, t + h] with the body's velocity change Δs (:mod:`flexflight.structure.motion`) the root
is driven at the step's mid-point, v½ + ω½ × (root − A), ω½, held, with gravity turned to the mid-point
attitude; the step's residual is the implicit mid-point rule's

.. math::

    g(y^{n+1}) = E\,\frac{y^{n+1} - y^n}{h} - r\!\left(\tfrac12(y^n + y^{n+1})\right),

evaluated, with the gust at the strips' leading edges and the wing's terms of the body's balance
(:mod:`flexflight.structure.body`) at the end state, in one compiled pass. The wing's velocities are
absolute: where JSBSim's body ends a step a little off the end the step solved for, the wing takes that
difference rigidly at the next step's start (:meth:`IBeamWing.begin`), so it stays on the body and the
momentum stays its own.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numba import njit

from flexflight.aero.gusts import NO_GUST, gust_extent_error, gust_velocity_kernel
from flexflight.aero.system import AeroelasticSystem, wing_frames_kernel, wing_residual_kernel
from flexflight.analysis.aeroelastic import equilibrium
from flexflight.aero.strip import resultant_kernel
from flexflight.beams.ibeam import root_balance_kernel
from flexflight.numerics import SimplifiedNewton, factorise, norm, sparse_factor
from flexflight.packed import Packed
from flexflight.structure.body import (add_loads_kernel, loads_and_masses_kernel, momentum_kernel,
                                       rigid_field_kernel)
from flexflight.structure.motion import Drive
from flexflight.structure.wing import (WingLayout, WingOutputs, bending_kernel, predicted, scaled_stiffness,
                                      strip_aero_only)

#: entries of the step's iteration matrix at or below this fraction of their row's largest are round-off of
#: structural zeros (about half the Jacobian's entries at 1e-16 and below, none between 1e-16 and 1e-12 on
#: aircraft/patil_hale); left out of the factors, they would triple the fill
_ROUND_OFF = 1e-14

def engine_throttle(controls) -> float:
    """The engines' throttle (0..1) among a drive's ``controls`` (its ``"throttle"``; none: 0)."""
    return float((controls or {}).get("throttle", 0.0))


class IBeamStep:
    """One step of an :class:`IBeamWing` (its :meth:`~IBeamWing.begin`): the start state ``y_n`` (shifted with
    the body), its momentum ``pi_n``, the compiled evaluation's per-step arguments, the motion."""

    __slots__ = ("y_n", "pi_n", "args", "motion", "ey_norm", "gust")

    def __init__(self, y_n, pi_n, args, motion, ey_norm, gust):
        self.y_n, self.pi_n, self.args, self.motion, self.ey_norm, self.gust = y_n, pi_n, args, motion, ey_norm, gust


class IBeamWing:
    """A flexible i-beam wing (module docstring): ``model`` its beam model with an [aero] surface, ``root`` its
    root's position on the aircraft and ``ref`` the reference point (structural axes), the air ``density``,
    the strips' ``unsteady`` model, the sections' stiffness times ``stiffness_scale``."""

    def __init__(self, name, model, *, root, ref, density, unsteady=None, stiffness_scale: float = 1.0):
        strip_aero_only(model)
        system = AeroelasticSystem(scaled_stiffness(model, stiffness_scale), speed=0.0, density=density, gust=None,
                                   unsteady=unsteady)
        system.strip.gust_in_air_mass = False  # the gust is posed in the body's axes
        beam = system.beam
        beam.set_gravity(np.zeros(3))
        beam.has_dead = True  # gravity comes with the drive
        self.system, self.beam, self.name = system, beam, name
        self.layout = lay = WingLayout(name, beam, system.strip, model.aero, root=root, ref=ref, density=density)
        self.n = system.n_state
        st = system.strip
        # the strips' apparent mass at the free nodes (local 6x6): its force -M_a dV/dt is inside E
        free_added = np.zeros_like(lay.free_mass)
        slot = beam.node_slot[st.nodes]
        for k in np.nonzero(slot >= 0)[0]:
            free_added[slot[k]] = st.added_mass[k]
        root_strip = np.nonzero(st.nodes == beam.root)[0]
        e = sp.csr_matrix(system.E, copy=True)
        e.sum_duplicates()
        e.eliminate_zeros()
        e_csr = (e.indptr.astype(np.int64), e.indices.astype(np.int64), e.data.astype(float))
        frame_args, res_args = system.kernel_arguments()
        #: the nodes carrying engines and their thrust at full throttle (local, :attr:`IBeamSystem.thrust_load`)
        self.thrust_nodes = np.nonzero(np.any(beam.thrust_load != 0.0, axis=1))[0].astype(np.int64)
        thrust = np.ascontiguousarray(beam.thrust_load[self.thrust_nodes], float)
        #: the compiled passes' constants
        self.packed = Packed((e_csr, lay.ref, lay.root, lay.root_frame, frame_args, res_args,
                              (lay.free_nodes, lay.free_mass, free_added, lay.point_masses, lay.mass_offsets),
                              (int(root_strip[0]) if len(root_strip) else -1, self.thrust_nodes, thrust)))
        self._no_residual = np.empty(self.n)  # (the residual's buffer when it is not wanted)
        self._steady_solver = SimplifiedNewton(tol=0.0, max_iterations=5, contraction=None, step_tol=1e-12)

    # ------------------------------------------------------------------ the part's interface
    def initial_state(self):
        return np.zeros(self.n)

    def exchange_inertia(self):
        return self.layout.exchange_inertia()

    def first_moment(self, y, h=None):
        return np.zeros(3)  # JSBSim holds the wing's deformed masses

    def mass_terms(self, y):
        """The 31 terms (:mod:`flexflight.structure.body`) of state ``y`` without loads: its momentum and its point
        masses' sums."""
        out = np.empty(31)
        ibeam_begin_kernel(np.array(y, float), self.packed, False, np.zeros(6), np.empty(self.n), out)
        return out

    def momentum(self, y, s, h=None):
        """The free nodes' absolute momentum about the reference point in state ``y`` (the body's velocity ``s``
        does not enter: the velocities are absolute)."""
        return self.mass_terms(y)[:6]

    def begin(self, y_n, motion, s_end=None) -> IBeamStep:
        """The step's fixed data from the state ``y_n`` at its start, the :class:`StepMotion` ``motion``; ``s_end``
        the body's velocity the last step ended with (None: the wing is at rest in the body, no shift)."""
        y = np.array(y_n, float)
        ey = np.empty(self.n)
        terms = np.empty(31)
        shift = s_end is not None
        ibeam_begin_kernel(y, self.packed, shift, motion.s_a - s_end if shift else np.zeros(6), ey, terms)
        gust = NO_GUST if motion.gust is None else motion.gust.compiled()
        throttle = engine_throttle(motion.controls)
        self.beam.set_throttle(throttle)
        args = (y, ey, motion.h, motion.s_a, motion.gravity, motion.wind, gust, motion.t + 0.5 * motion.h,
                self.system.strip.deflections(motion.controls), throttle)
        return IBeamStep(y, terms[:6].copy(), args, motion, norm(ey) / motion.h, gust)

    def guess(self, step: IBeamStep, changes):
        return predicted(step.y_n, changes)

    def evaluate(self, step: IBeamStep, x, ds, terms, g):
        """The residual into ``g`` (None: not wanted); (‖g‖, the 31 terms at the end state (if ``terms``), the wing's
        force level max(‖r‖, ‖E yⁿ‖/h))."""
        out = np.empty(31)
        residual = g is not None
        g_norm, r_norm, status = ibeam_step_kernel(x, ds, step.args, self.packed, terms, residual,
                                                   g if residual else self._no_residual, out)
        if status >= 0:
            raise self._gust_error(step.gust, status, step.motion.t_mid)
        return g_norm, (out if terms else None), max(r_norm, step.ey_norm, 1e-300)

    def _gust_error(self, gust, status, t):
        """The gust field's error for a turbulence component evaluated beyond its grid (at the leading edges)."""
        st = self.system.strip
        lay = self.layout
        x_le = lay.positions0[lay.strip_nodes] + np.einsum("nij,nj->ni", self.beam.node_frame0[lay.strip_nodes], st.r_le)
        return gust_extent_error(gust, status, t, x_le)

    def factorise(self, step: IBeamStep, x, ds):
        """The solve with the iteration matrix E/h − J/2 at the mid-point of (yⁿ, ``x``) in the drive of ``ds``."""
        motion = step.motion
        self._drive(motion.drive(ds, accelerating=False))
        ym = 0.5 * (step.y_n + x)
        _, jac = self.system.rhs(ym, motion.t_mid, jacobian=True, dead_load_jacobian=False)
        return sparse_factor(self.system.E / motion.h - 0.5 * jac, drop=_ROUND_OFF)

    def end(self, step: IBeamStep, x):
        return x

    # ------------------------------------------------------------------ outputs and trim
    def _drive(self, drive: Drive):
        """The system's root driven by ``drive`` (the system is this part's own workspace)."""
        lay = self.layout
        v, w, _, _ = drive.at(lay.root)
        self.system.drive_root(v, w, wind=drive.wind, gravity=drive.gravity, position=lay.root,
                               frame=lay.root_frame)
        self.system.set_air(gust=drive.gust, controls=drive.controls or {})
        self.beam.set_throttle(engine_throttle(drive.controls))

    def outputs(self, y, drive: Drive) -> WingOutputs:
        """The wing in state ``y`` in the (held) ``drive``: deformed geometry, strip and air loads, tip, bending
        moments (one compiled pass)."""
        lay = self.layout
        v, w, _, _ = drive.at(lay.root)
        nn, na = self.beam.n_nodes, self.system.strip.na
        frames, pos = np.empty((1, nn, 3, 3)), np.empty((1, nn, 3))
        loads, f = np.empty((na, 6)), np.empty((na, 3))
        sums = np.empty(10 + self.beam.n_elements)
        gust = NO_GUST if drive.gust is None else drive.gust.compiled()
        self.beam.set_throttle(engine_throttle(drive.controls))
        status = ibeam_outputs_kernel(float(self.beam.throttle), np.ascontiguousarray(y, float), np.asarray(v, float), np.asarray(w, float),
                                      np.asarray(drive.gravity, float),
                             np.ascontiguousarray(drive.wind, float), gust, float(drive.t),
                                      self.system.strip.deflections(drive.controls), self.packed, frames, pos, loads, f,
                                      sums)
        if status >= 0:
            raise self._gust_error(gust, status, drive.t)
        return lay.record(frames[0], pos[0], f, sums[0:3], sums[3:6], sums[6:9], sums[9:])

    def rigid_loads(self, v_ref_tables, omega, wind, controls):
        """The undeformed wing's quasi-steady air loads (force, moment about the reference point) in the rigid
        motion (v_ref_tables, omega): what JSBSim's tables apply for it."""
        return self.layout.rigid.loads(v_ref_tables, omega, wind, controls)

    def trim_state(self, drive: Drive, y0=None):
        """The wing in steady straight flight at the drive's velocity (no rates): its static aeroelastic
        equilibrium at rest in the body frame, then the steady state r(y) = 0 of its equations of motion with
        the uniform translation's velocities (the static equilibrium satisfies them only to the discretisation
        of the velocity–strain compatibility, a relative 5e-7 of a step's residual on the Patil HALE, which would
        set the near-rigid axial modes ringing at the step rate). Returns (state, static state)."""
        lay, beam = self.layout, self.beam
        rest = Drive(ref=drive.ref, v=np.zeros(3), w=np.zeros(3), gravity=drive.gravity, wind=drive.wind - drive.v,
                     controls=drive.controls)
        self._drive(rest)
        eq = equilibrium(self.system, y0=y0)
        y = eq.y.copy()
        frames, _ = beam.kinematics(y[: beam.n_state], lay.root_frame, lay.root)
        vn = np.einsum("nji,j->ni", frames, drive.v)  # the uniform translation, local components
        fn = lay.free_nodes
        y[: beam.n_v] = np.concatenate([vn[fn], np.zeros((len(fn), 3))], axis=1).ravel()
        self._drive(Drive(ref=drive.ref, v=drive.v, w=np.zeros(3), gravity=drive.gravity, wind=drive.wind,
                          controls=drive.controls))
        scale = max(norm(self.system.rhs(y, 0.0, jacobian=False)[0]), 1e-300)
        y = self._steady_solver.solve(_Steady(self.system, scale), y, what=f"{self.name}: the trimmed wing's steady "
                                      "state").x
        return y, eq.y


class _Steady:
    """The steady state r(y) = 0 of the wing's equations in its current drive, for Newton."""

    def __init__(self, system, scale):
        self.system, self.scale = system, scale

    def residual(self, y):
        r, _ = self.system.rhs(y, 0.0, jacobian=False)
        return r, norm(r) / self.scale

    def factorise(self, y, r):
        _, jac = self.system.rhs(y, 0.0, jacobian=True)
        solve = factorise(sp.csc_matrix(jac))
        return lambda x, r: solve(r)


# ---------------------------------------------------------------------- compiled passes
@njit(cache=True)
def ibeam_loads_kernel(y, vroot, gravity, wind, gust, t, delta, wing, frames, pos, r, loads, beam_rows=True):
    """The wing's residual ``r`` at state ``y``, its root at its position and frame moving at ``vroot`` (in that
    frame), in ``gravity`` and ``wind`` (structural axes) and the ``gust`` at the leading edges at time ``t``: the
    node frames and positions (``frames`` (1, nn, 3, 3), ``pos`` (1, nn, 3)) and the strips' loads ``loads``
    (na, 6) on the way (:meth:`AeroelasticSystem.rhs`'s residual, with the same kernels; without ``beam_rows`` only
    the loads and the aerodynamic states' rows). Returns the gust's
    status (:func:`~flexflight.aero.gusts.gust_velocity_kernel`: -1, or a turbulence component beyond its grid)."""
    _, _, root, c0, frame_args, res_args, _, _ = wing.args
    (nv, comp, k0, t0, dsl, sign, rot_par, rot_chi, order, parent_node, parent_elem, series, strip_nodes,
     r_le) = frame_args
    (root_node, slot, conn, exact, rot_a, rot_b, node_mass, follower, dead, with_follower, with_dead, need_gravity,
     geom, polar, width, model, n_motion, consts, rho, n_s) = res_args
    na = strip_nodes.shape[0]
    x_le = np.empty((na, 3))
    wing_frames_kernel(y, nv, comp, k0, t0, dsl, sign, rot_par, rot_chi, order, parent_node, parent_elem,
                       c0.reshape(1, 3, 3), root.reshape(1, 3), series, strip_nodes, r_le, frames, pos, x_le)
    gv = np.zeros((na, 3))
    status = gust_velocity_kernel(x_le, t, gust, gv)
    with_gravity = need_gravity and (gravity[0] != 0.0 or gravity[1] != 0.0 or gravity[2] != 0.0)
    wing_residual_kernel(y, vroot, frames[0], gv, wind.reshape(1, 3), delta, 1.0, root_node, slot, conn, comp, k0, t0,
                         dsl, exact, rot_a, rot_b, node_mass, follower, dead, gravity, with_follower, with_dead, with_gravity,
                         strip_nodes, geom, polar, width, model, n_motion, consts, rho, n_s, r, loads, beam_rows)
    return status


@njit(cache=True)
def _csr_matvec(ptr, idx, val, x, out):
    """out = A x, A in CSR (``ptr``, ``idx``, ``val``)."""
    for i in range(out.shape[0]):
        acc = 0.0
        for p in range(ptr[i], ptr[i + 1]):
            acc += val[p] * x[idx[p]]
        out[i] = acc


@njit(cache=True)
def ibeam_step_kernel(x, ds, step, wing, with_terms, with_residual, g, terms):
    """The wing's mid-point residual g = E (x − yⁿ)/h − r(y½) at the trial end state ``x`` for the body's velocity
    change ``ds`` (module docstring; ``step`` the step's arguments, :meth:`IBeamWing.begin`, ``wing`` its
    constants; ``with_residual``, else only the loads), and, ``with_terms``, its 31 terms of the balance at the end
    state; returns (‖g‖, ‖r‖, the gust's status)."""
    y_n, ey_n, h, s_a, gravity, wind, gust, t, delta, throttle = step
    e_csr, ref, root, c0, frame_args, _, terms_args, (_, thrust_nodes, thrust) = wing.args
    e_ptr, e_idx, e_val = e_csr
    nv, comp, k0, t0, dsl, sign, rot_par, rot_chi, order, parent_node, parent_elem, series, strip_nodes, r_le = \
        frame_args
    free_nodes, free_mass, free_added, masses, offsets = terms_args
    n = x.shape[0]
    # the drive: the rigid body at the step's mid-point, the weight turned to its attitude
    mid = np.empty(15)
    w, v, g_mid, vroot = mid[0:3], mid[3:6], mid[6:9], mid[9:15]
    for k in range(3):
        w[k] = s_a[3 + k] + 0.5 * ds[3 + k]
        v[k] = s_a[k] + 0.5 * ds[k]
    g_mid[0] = gravity[0] - 0.5 * h * (w[1] * gravity[2] - w[2] * gravity[1])
    g_mid[1] = gravity[1] - 0.5 * h * (w[2] * gravity[0] - w[0] * gravity[2])
    g_mid[2] = gravity[2] - 0.5 * h * (w[0] * gravity[1] - w[1] * gravity[0])
    rx, ry, rz = root[0] - ref[0], root[1] - ref[1], root[2] - ref[2]
    v[0] += w[1] * rz - w[2] * ry
    v[1] += w[2] * rx - w[0] * rz
    v[2] += w[0] * ry - w[1] * rx
    for k in range(3):  # in the root's frame
        vroot[k] = c0[0, k] * v[0] + c0[1, k] * v[1] + c0[2, k] * v[2]
        vroot[3 + k] = c0[0, k] * w[0] + c0[1, k] * w[1] + c0[2, k] * w[2]
    ym = np.empty(n)
    for i in range(n):
        ym[i] = 0.5 * (y_n[i] + x[i])
    nn = node_mass_count = masses.shape[0]
    frames, pos = np.empty((1, nn, 3, 3)), np.empty((1, nn, 3))
    na = strip_nodes.shape[0]
    loads = np.empty((na, 6))
    r = np.empty(n)
    status = ibeam_loads_kernel(ym, vroot, g_mid, wind, gust, t, delta, wing, frames, pos, r, loads, with_residual)
    r2 = g2 = 0.0
    if with_residual:
        _csr_matvec(e_ptr, e_idx, e_val, x, g)
        for i in range(n):  # g = (E x - E y_n)/h - r
            g[i] = (g[i] - ey_n[i]) / h - r[i]
            r2 += r[i] * r[i]
            g2 += g[i] * g[i]
    if with_terms:
        frames_e, pos_e = np.empty((1, node_mass_count, 3, 3)), np.empty((1, node_mass_count, 3))
        wing_frames_kernel(x, nv, comp, k0, t0, dsl, sign, rot_par, rot_chi, order, parent_node, parent_elem,
                           c0.reshape(1, 3, 3), root.reshape(1, 3), series, strip_nodes, r_le, frames_e, pos_e,
                           np.empty((0, 3)))
        nf = free_nodes.shape[0]
        dv6 = np.empty((nf, 6))
        for j in range(nf):
            for k in range(6):
                dv6[j, k] = x[6 * j + k] - y_n[6 * j + k]
        momentum_kernel(x[:6 * nf].reshape((nf, 6)), free_mass, frames_e[0], pos_e[0], free_nodes, ref, terms[0:6])
        momentum_kernel(dv6, free_added, frames_e[0], pos_e[0], free_nodes, ref, terms[6:12])
        loads_and_masses_kernel(frames[0], pos[0], loads, strip_nodes, masses, frames_e[0], pos_e[0], offsets, ref,
                                terms)
        add_loads_kernel(frames[0], pos[0], thrust, thrust_nodes, throttle, ref, terms[12:18])
    return np.sqrt(g2), np.sqrt(r2), status


@njit(cache=True)
def ibeam_begin_kernel(y, wing, shift, ds_j, ey, terms):
    """The wing at the step's start: its state ``y`` with, ``shift``, the rigid-body field ``ds_j`` added to the
    free nodes' velocities (in place); ``ey`` = E y; ``terms`` its momentum (with the field's) and point
    masses' sums (no loads)."""
    e_csr, ref, root, c0, frame_args, _, terms_args, _ = wing.args
    nv, comp, k0, t0, dsl, sign, rot_par, rot_chi, order, parent_node, parent_elem, series, strip_nodes, r_le = \
        frame_args
    free_nodes, free_mass, _, masses, offsets = terms_args
    nn = masses.shape[0]
    frames, pos = np.empty((1, nn, 3, 3)), np.empty((1, nn, 3))
    wing_frames_kernel(y, nv, comp, k0, t0, dsl, sign, rot_par, rot_chi, order, parent_node, parent_elem,
                       c0.reshape(1, 3, 3), root.reshape(1, 3), series, strip_nodes, r_le, frames, pos, np.empty((0, 3)))
    nf = free_nodes.shape[0]
    if shift:
        v6 = np.empty((nf, 6))
        rigid_field_kernel(frames[0], pos[0], free_nodes, ref, ds_j, v6)
        for j in range(nf):
            for k in range(6):
                y[6 * j + k] += v6[j, k]
    momentum_kernel(y[:6 * nf].reshape((nf, 6)), free_mass, frames[0], pos[0], free_nodes, ref, terms[0:6])
    for k in range(6, 12):
        terms[k] = 0.0
    loads_and_masses_kernel(frames[0], pos[0], np.zeros((0, 6)), strip_nodes[:0], masses, frames[0], pos[0], offsets,
                            ref, terms)
    e_ptr, e_idx, e_val = e_csr
    _csr_matvec(e_ptr, e_idx, e_val, y, ey)


@njit(cache=True)
def ibeam_outputs_kernel(throttle, y, v0, w0, gravity, wind, gust, t, delta, wing, frames, pos, loads, f, sums):
    """:meth:`IBeamWing.outputs` in one pass: the residual pass (node frames and positions, the gust at the leading
    edges, the strips' loads), then the strips' global forces ``f`` and ``sums[0:6]`` their total force and moment
    about the reference point; ``sums[6:9]`` the bending part of the moment the wing puts on its root (the root
    node's balance plus its strip's loads, turned to structural axes) and ``sums[9:]`` the bending moments, the
    root's then every element's |(M2, M3)|."""
    _, ref, root, c0, _, res_args, _, (root_strip, thrust_nodes, thrust) = wing.args
    (root_node, slot, conn, exact, rot_a, rot_b, node_mass, follower, dead, with_follower, with_dead, need_gravity, _,
     _, _, _, _, _, _, n_s) = res_args
    comp, k0, t0, ds = wing.args[4][1], wing.args[4][2], wing.args[4][3], wing.args[4][4]
    strip_nodes = wing.args[4][12]
    vroot = np.empty(6)
    for k in range(3):  # (V, Ω) of the root in its frame: C0ᵀ (v0, w0)
        vroot[k] = c0[0, k] * v0[0] + c0[1, k] * v0[1] + c0[2, k] * v0[2]
        vroot[3 + k] = c0[0, k] * w0[0] + c0[1, k] * w0[1] + c0[2, k] * w0[2]
    status = ibeam_loads_kernel(y, vroot, gravity, wind, gust, t, delta, wing, frames, pos, np.empty(y.shape[0]), loads,
                                False)
    na = loads.shape[0]
    sf = np.empty((na, 3, 3))
    sp_ = np.empty((na, 3))
    for i in range(na):
        sf[i] = frames[0, strip_nodes[i]]
        sp_[i] = pos[0, strip_nodes[i]]
    resultant_kernel(sf, sp_, loads, ref, f, sums[0:6])
    add_loads_kernel(frames[0], pos[0], thrust, thrust_nodes, throttle, ref, sums[0:6])
    x = y[:n_s]
    bal = np.empty(6)
    root_balance_kernel(x, c0, v0, w0, root_node, slot, conn, comp, k0, t0, ds, exact, rot_a, rot_b, node_mass, follower,
                        dead, gravity, 1.0, True, with_follower, with_dead, need_gravity, bal)
    if root_strip >= 0:
        for k in range(6):
            bal[k] = bal[k] + loads[root_strip, k]
    fr = frames[0]
    m_root = np.empty(3)
    for r in range(3):
        m_root[r] = fr[root_node, r, 0] * bal[3] + fr[root_node, r, 1] * bal[4] + fr[root_node, r, 2] * bal[5]
    ne = conn.shape[0]
    nv = x.shape[0] - 6 * ne
    elements = np.empty(ne)
    for e in range(ne):
        m2, m3 = x[nv + 6 * e + 4], x[nv + 6 * e + 5]
        elements[e] = np.sqrt(m2 * m2 + m3 * m3)
    bending_kernel(fr[root_node], m_root, elements, sums[6:9], sums[9:])
    return status
