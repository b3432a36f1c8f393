r"""The monolithic aeroelastic system: intrinsic beam plus strip aerodynamics, one first-order ODE.

State ``y = [x (beam: V, Omega at the nodes; F, M at the elements), z (aerodynamic states,
n_z per strip)]`` with :math:`E\,\dot y = r(y, t)`: E holds the structural mass plus the
strips' apparent mass, the beam compliance, and the aerodynamic state matrices (identity;
Peters' A with its coupling to the section accelerations). The implicit mid-point rule
integrates all of it in one Newton iteration per step -- aerodynamic states are never a
step behind the structure.

The Jacobian is exact: the beam's analytic blocks, the strips' local derivatives (a
batched complex step, strips being independent) and the dependence of the air velocity in
each strip's frame, :math:`C_i^T w`, on the curvature of every element between the strip
and the root (the same chain as the beam's dead loads). Gust fields' spatial gradients are
left out (they change the Newton matrix only).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numba import njit

from flexflight.aero.strip import StripAero, leading_edges_kernel, strip_kernel, to_local_kernel
from flexflight.aero.strip_lattice import StripLattice
from flexflight.beams.ibeam import IBeamSystem, ibeam_residual_kernel
from flexflight.beams.tree import NS, kinematics_kernel
from flexflight.errors import InputError
from flexflight.rotations import SERIES, skew

_NO_GUST = np.zeros((1, 3))


#: :meth:`StripAir.set_air`'s default for an argument it leaves as it is
KEEP = object()


class StripAir:
    """The air an aeroelastic wing's strips fly in — ``wind`` (the global air velocity), ``gust`` (a field or None),
    ``controls`` (flap name -> deflection, rad) — and the one way to set it."""

    #: the vortex lattice's induced velocity at every strip (na, 3), global axes, or None (strip theory)
    induced = None

    def set_air(self, *, wind=None, gust=KEEP, controls=None, induced=KEEP):
        """Set the air; an argument left out (None, or :data:`KEEP` for the gust and the induced velocity)
        keeps its value. ``induced``: the lattice's induced velocity at every strip (na, 3), held until set
        again (:meth:`AeroelasticSystem.induced_velocity`), or None."""
        if wind is not None:
            self.wind = np.array(wind, float)
        if gust is not KEEP:
            self.gust = gust
        if controls is not None:
            self.controls = dict(controls)
        if induced is not KEEP:
            self.induced = None if induced is None else np.array(induced, float)


class AeroelasticSystem(StripAir):
    """A clamped (or root-driven) intrinsic-beam wing with strip aerodynamics.

    Parameters default to the model's ``[aero]`` table: ``speed`` [m/s] of the free
    stream, ``density``, ``root_angle`` [rad] (the stream's angle of attack at the first
    strip, about its span axis), ``gust`` (a field with ``velocity(t, points)``),
    ``controls`` (flap deflections [rad]), ``unsteady`` model, ``aero_model`` ("strip", or "vlm": the strips
    corrected by a vortex lattice on the deformed wing, :mod:`flexflight.aero.strip_lattice`, its induced
    velocity held as a value of the air, :meth:`induced_velocity`).
    """

    order = 1

    def __init__(self, model, *, speed=None, density=None, root_angle=None, gust="model", controls=None,
                 unsteady=None, beam=None, aero_model=None):
        aero = model.aero
        if aero is None:
            raise InputError(model.source, "aero", "an [aero] table with at least one lifting surface")
        bad = [m.name for m in model.members if m.formulation != "i"]
        if bad:
            raise InputError(model.source, f"members.{bad[0]}.formulation",
                             "'i' for every member of an aeroelastic wing model (intrinsic beams carry the "
                             "strip aerodynamics)", model.members[[m.name for m in model.members].index(bad[0])]
                             .formulation)
        self.model = model
        self.aero = aero
        self.beam = IBeamSystem(model) if beam is None else beam
        self.mesh = self.beam.mesh
        self.strip = StripAero(self.beam, aero, density=density, unsteady=unsteady)
        self.density = self.strip.rho
        self.speed = aero.speed if speed is None else float(speed)
        self.root_angle = aero.root_angle if root_angle is None else float(root_angle)
        self.gust = aero.gust if isinstance(gust, str) and gust == "model" else gust
        self.controls = dict(aero.controls if controls is None else controls)
        self.aero_model = aero.model if aero_model is None else aero_model
        if self.aero_model == "vlm":
            self.lattice = StripLattice(self.strip, chord_panels=aero.vlm_chord_panels, mirror_y=aero.vlm_mirror_y)
        elif self.aero_model == "strip":
            self.lattice = None
        else:
            raise ValueError(f"aero_model is 'strip' or 'vlm', not {self.aero_model!r}")
        beam, st = self.beam, self.strip
        self.n_s = beam.n_state
        self.n_z = st.n_z
        self.n_state = self.n_s + st.na * st.n_z
        self.n_dof = self.n_state
        # free-stream direction from the first strip's undeformed chord and lift directions
        _, rot, pos = beam.root_velocity(0.0)
        frames0, _ = beam.kinematics_from_strains(np.zeros((beam.n_elements, NS)), rot, pos)
        k0 = st.nodes[0]
        self.chord_dir = frames0[k0] @ st.c[0]
        self.lift_dir = frames0[k0] @ st.n[0]
        self.wind = self.free_stream(self.speed)
        self._build_E()
        slot = beam.node_slot[st.nodes]
        self._strip_free = slot >= 0
        self._vel_rows = NS * slot  # valid where _strip_free
        self._z_rows = self.n_s + st.n_z * np.arange(st.na)
        self._pair_nodes = tuple(int(n) for n in st.nodes[self._strip_free])
        self._strip_of_node = -np.ones(beam.n_nodes, dtype=int)
        self._strip_of_node[st.nodes] = np.arange(st.na)

    # ------------------------------------------------------------------ set-up
    def free_stream(self, speed: float) -> np.ndarray:
        """Global air velocity of the free stream at ``speed``: along the chord, tilted by the root angle."""
        a = self.root_angle
        return speed * (np.cos(a) * self.chord_dir + np.sin(a) * self.lift_dir)

    def drive_root(self, v_root, omega, *, wind=None, gravity=None, position=None, frame=None):
        """Drive the root node with velocity ``v_root`` and angular velocity ``omega`` (global axes, held until
        the next call), optionally setting the air velocity ``wind`` and ``gravity`` (global) and the root's
        ``position`` and ``frame`` (default: the undeformed ones)."""
        beam = self.beam
        x0 = beam.x0[beam.root] if position is None else position
        c0 = beam.node_frame0[beam.root] if frame is None else frame
        beam.drive_root(np.array(x0, float), np.array(c0, float), np.array(v_root, float), np.array(omega, float))
        if gravity is not None:
            beam.set_gravity(gravity)
        self.set_air(wind=wind)


    def kernel_arguments(self):
        """The constant arguments of the compiled residual pass (:func:`wing_frames_kernel`, then
        :func:`wing_residual_kernel`): (frame arguments: free velocities' count, compliance, the tree's
        geometry, the series' coefficients, strip nodes and leading-edge offsets; residual arguments: root,
        slots, connectivity, element rotations, nodal masses, follower and dead loads and whether there are
        any, whether the frames are needed for dead loads, the strips' data, the beam's state count; the
        element rotations after whether the transport is exact)."""
        beam, st = self.beam, self.strip
        geometry, polar, width, code, n_motion, consts, rho = st.kernel_data()
        frame_args = (beam.n_v, beam.compliance, beam.k0, beam.t0, beam.ds, beam.elem_sign, beam.rot_par,
                      beam.rot_chi, beam.bfs_order, beam.parent_node, beam.parent_elem, SERIES,
                      np.asarray(st.nodes, np.int64), np.ascontiguousarray(st.r_le, float))
        res_args = (beam.root, beam.node_slot, beam.connectivity, beam.exact, beam.rot_a, beam.rot_b, beam.node_mass,
                    beam.follower_load, beam.dead_load, beam._has_follower, bool(beam.has_dead and beam._has_dead_load),
                    bool(beam.has_dead), geometry, polar, width, code, n_motion, consts, rho, self.n_s)
        return frame_args, res_args

    def _build_E(self):
        beam, st = self.beam, self.strip
        nz, na = st.n_z, st.na
        rows, cols, vals = [], [], []
        e = beam.E.tocoo()
        rows.append(e.row)
        cols.append(e.col)
        vals.append(e.data)
        slot = beam.node_slot[st.nodes]
        rr = np.arange(6)
        for k in np.nonzero(slot >= 0)[0]:
            r0 = NS * slot[k]
            rows.append(np.repeat(r0 + rr, 6))
            cols.append(np.tile(r0 + rr, 6))
            vals.append(st.added_mass[k].ravel())
        z0 = self.n_s + nz * np.arange(na)
        zz = np.arange(nz)
        if nz:
            blk = np.eye(nz)
            if st.unsteady == "peters":
                blk[: st.n_motion, : st.n_motion] = st.peters[0]
            for k in range(na):
                rows.append(np.repeat(z0[k] + zz, nz))
                cols.append(np.tile(z0[k] + zz, nz))
                vals.append(blk.ravel())
                if st.unsteady == "peters" and slot[k] >= 0:
                    pc = st.peters[2]
                    rows.append(np.repeat(z0[k] + np.arange(st.n_motion), 6))
                    cols.append(np.tile(NS * slot[k] + rr, st.n_motion))
                    vals.append(np.outer(pc, st.g34[k]).ravel())
        n = self.n_state
        self.E = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))

    @property
    def last_strip_loads(self):
        """(frames, positions, loads) of the strips in the last real right-hand side evaluated;
        :attr:`last_kinematics` holds every node's frame and position with the strips' loads."""
        frames, pos, loads = self.last_kinematics
        nodes = self.strip.nodes
        return frames[nodes], pos[nodes], loads

    # ------------------------------------------------------------------ layout
    def split(self, y):
        return y[: self.n_s], y[self.n_s:].reshape(self.strip.na, self.n_z)

    def initial_state(self) -> np.ndarray:
        return np.zeros(self.n_state)

    @property
    def velocity_dofs(self):
        """The free nodes' velocities (zero in a static equilibrium)."""
        return np.arange(self.beam.n_v)

    @property
    def free_dofs(self):
        """Static unknowns: element forces and aerodynamic states (velocities are zero)."""
        return np.arange(self.beam.n_v, self.n_state)

    @property
    def static_rows(self):
        """Static equations: the nodes' momentum balances and the aerodynamic state equations."""
        return np.concatenate([np.arange(self.beam.n_v), np.arange(self.n_s, self.n_state)])

    # ------------------------------------------------------------------ kinematics and flow
    def _flow(self, x, t):
        beam, st = self.beam, self.strip
        vroot, rroot, proot = beam.root_velocity(t)
        eps = beam.strains(x)
        frames, pos = beam.kinematics_from_strains(eps, rroot, proot)
        vn, _ = beam._split(np.asarray(x, dtype=np.result_type(x, vroot)))
        vn[beam.root] = vroot
        nodes = st.nodes
        a_loc, g_loc, g_glob = st.local_flow(frames[nodes], pos[nodes], self.wind, self.gust, t)
        if self.induced is not None:
            a_loc = a_loc + np.einsum("nji,nj->ni", frames[nodes], self.induced)
        return eps, frames, pos, vn, a_loc, g_loc, g_glob

    def strip_air(self):
        """The air velocity each strip's free-stream input carries, (1, 3) or (na, 3) global: the free stream,
        plus the lattice's induced velocity if one is set."""
        wind = np.asarray(self.wind).reshape(1, 3)
        return wind if self.induced is None else wind + self.induced

    def induced_velocity(self, y, t: float = 0.0):
        """The vortex lattice's induced velocity at every strip (na, 3) in the state ``y``: the deformed shape,
        the strips' motion and the gust (:meth:`StripLattice.induced_velocity`); None for strip theory."""
        if self.lattice is None:
            return None
        x, _ = self.split(np.asarray(y, float))
        _, frames, pos, vn, _, _, g_glob = self._flow(x, t)
        nodes = self.strip.nodes
        return self.lattice.induced_velocity(frames[nodes], pos[nodes], vn[nodes], self.wind, g_glob)

    def strip_outputs(self, y, t: float = 0.0) -> dict:
        """Per strip: angle of attack, cl, lift per unit length, spanwise position (deformed, global)."""
        x, z = self.split(np.asarray(y, float))
        _, frames, pos, vn, a_loc, g_loc, _ = self._flow(x, t)
        st = self.strip
        _, _, out = st.evaluate(vn[st.nodes], a_loc, g_loc, z, self.controls, outputs=True)
        out["positions"] = pos[st.nodes]
        return out

    # ------------------------------------------------------------------ the right-hand side
    def rhs(self, y, t: float = 0.0, *, jacobian: bool = True, load_scale=1.0, dead_load_jacobian=None,
            frame_jacobian: bool = True, **_):
        """r(y, t) of E dy/dt = r and its exact Jacobian (sparse csc); complex ``y`` without Jacobian."""
        if not jacobian:
            return self._residual(y, t, load_scale), None
        beam, st = self.beam, self.strip
        y = np.asarray(y)
        x, z = self.split(y)
        eps, frames, pos, vn, a_loc, g_loc, g_glob = self._flow(x, t)
        nodes = st.nodes
        loads, zdot = st.evaluate(vn[nodes], a_loc, g_loc, z, self.controls)
        if not np.iscomplexobj(loads):  # the strips' frames, positions and loads, for a caller that needs them too
            self.last_kinematics = (frames, pos, loads)
        node_loads = np.zeros((beam.n_nodes, NS), dtype=loads.dtype)
        node_loads[nodes] = loads
        r_s, j_s = beam.rhs(x, t, jacobian=jacobian, load_scale=load_scale, frames=frames,
                            dead_load_jacobian=dead_load_jacobian, node_loads=node_loads)
        r = np.concatenate([r_s, zdot.ravel()])
        if not jacobian:
            return r, None
        dv, da, dg, dz = st.local_jacobians(vn[nodes], a_loc, g_loc, z, self.controls)
        nz = self.n_z
        free = self._strip_free
        vr, zr = self._vel_rows, self._z_rows
        parts = []
        # rows: loads of free strips (6) and every strip's state equations (nz)
        if free.any():
            parts.append((vr[free], vr[free], dv[free, :6, :]))
            parts.append((zr[free], vr[free], dv[free, 6:, :]))
            if nz:
                parts.append((vr[free], zr[free], dz[free, :6, :]))
        if nz:
            parts.append((zr, zr, dz[:, 6:, :]))
        if frame_jacobian and self._pair_nodes:
            pn, pe, ci_t, at, dpsi = beam.frame_sensitivity(self._pair_nodes, frames, eps)
            k = self._strip_of_node[pn]
            air = np.broadcast_to(self.strip_air(), (st.na, 3))[k]
            dvec = ci_t @ skew(air) @ at @ dpsi  # d(C^T w)/d(F, M): (np, 3, 6)
            blocks = da[k] @ dvec
            if g_glob is not None:
                blocks = blocks + dg[k] @ (ci_t @ skew(g_glob[k]) @ at @ dpsi)
            cols = beam.n_v + NS * pe
            parts.append((vr[k], cols, blocks[:, :6, :]))
            if nz:
                parts.append((zr[k], cols, blocks[:, 6:, :]))
        rows, cols, vals = [], [], []
        for r0, c0, blk in parts:
            nb, br, bc = blk.shape
            rows.append((r0[:, None, None] + np.arange(br)[None, :, None] + np.zeros(bc, int)).ravel())
            cols.append((c0[:, None, None] + np.zeros((1, br, 1), int) + np.arange(bc)[None, None, :]).ravel())
            vals.append(blk.ravel())
        js = j_s.tocoo()
        rows.append(js.row)
        cols.append(js.col)
        vals.append(js.data)
        n = self.n_state
        jac = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
        return r, jac

    def _residual(self, y, t, load_scale=1.0):
        """r(y, t) alone: the output equation, the gust at the leading edges, then the strips, the beam
        and the state equations in one compiled pass (:func:`wing_residual_kernel`); complex-safe."""
        beam, st = self.beam, self.strip
        vroot, rroot, proot = beam.root_velocity(t)
        if (type(y) is np.ndarray and y.dtype == np.float64 and y.flags.c_contiguous and load_scale == 1.0
                and vroot.dtype == np.float64 and rroot.dtype == np.float64 and proot.dtype == np.float64):
            return self._real_residual(y, t, vroot, rroot, proot)
        y, wind = np.asarray(y), np.asarray(self.wind)
        ls = np.asarray(load_scale)
        dtype = np.dtype(complex if any(a.dtype.kind == "c" for a in (y, vroot, rroot, proot, wind, ls)) else float)
        y = np.ascontiguousarray(y, dtype=dtype)
        nn, na = beam.n_nodes, st.na
        frames = np.empty((1, nn, 3, 3), dtype)
        pos = np.empty((1, nn, 3), dtype)
        x_le = np.empty((na, 3), dtype)
        wing_frames_kernel(y, beam.n_v, beam.compliance, beam.k0, beam.t0, beam.ds, beam.elem_sign, beam.rot_par,
                     beam.rot_chi, beam.bfs_order, beam.parent_node, beam.parent_elem,
                     np.ascontiguousarray(rroot, dtype=dtype).reshape(1, 3, 3),
                     np.ascontiguousarray(proot, dtype=dtype).reshape(1, 3), SERIES, st.nodes, st.r_le, frames, pos,
                     x_le)
        g = np.zeros((1, 3)) if self.gust is None else st.gust_at(self.gust, x_le, wind, t)
        delta = st._delta(self.controls)
        delta = np.zeros(na, dtype) if delta is None else np.ascontiguousarray(delta, dtype=dtype)
        if delta.dtype != dtype:  # complex controls on a real state
            return self._residual(y.astype(complex), t, load_scale)
        need_frames = beam.has_dead
        code, consts = st._model
        out = np.empty(self.n_state, dtype)
        loads = np.empty((na, 6), dtype)
        wing_residual_kernel(y, np.ascontiguousarray(vroot, dtype=dtype), frames[0], np.ascontiguousarray(g, dtype=dtype),
                       np.ascontiguousarray(self.strip_air(), dtype=dtype), delta, dtype.type(load_scale),
                       beam.root, beam.node_slot, beam.connectivity, beam.compliance, beam.k0, beam.t0, beam.ds,
                       beam.exact, beam.rot_a, beam.rot_b, beam.node_mass, beam.follower_load, beam.dead_load,
                       np.asarray(beam.gravity, float), beam._has_follower, need_frames and beam._has_dead_load,
                       need_frames and bool(np.asarray(beam.gravity).any()), st.nodes, st._geometry, st._polar, st._width, code,
                       st.n_motion, consts, st.rho, self.n_s, out, loads)
        if dtype.kind != "c":  # the strips' frames, positions and loads, for a caller that needs them too
            self.last_kinematics = (frames[0], pos[0], loads)
        return out

    def _real_residual(self, y, t, vroot, rroot, proot):
        """:meth:`_residual` of a real state at load scale 1 (the time-stepping path): the same kernels
        with their constant arguments gathered once."""
        beam, st = self.beam, self.strip
        args = self.__dict__.get("_kernel_args")
        key = (tuple(self.controls.items()), beam.has_dead)  # (the gravity changes with the drive: passed apart)
        if args is None or args[0] != key:
            need_frames = beam.has_dead
            delta = st._delta(self.controls)
            code, consts = st._model
            frame_args = (beam.n_v, beam.compliance, beam.k0, beam.t0, beam.ds, beam.elem_sign, beam.rot_par,
                          beam.rot_chi, beam.bfs_order, beam.parent_node, beam.parent_elem)
            res_args = (beam.root, beam.node_slot, beam.connectivity, beam.compliance, beam.k0, beam.t0, beam.ds,
                        beam.exact, beam.rot_a, beam.rot_b, beam.node_mass, beam.follower_load, beam.dead_load)
            strip_args = (st.nodes, st._geometry, st._polar, st._width, code, st.n_motion, consts, st.rho, self.n_s)
            delta = np.zeros(st.na) if delta is None else np.ascontiguousarray(delta, dtype=float)
            args = self._kernel_args = (key, (beam._has_follower, need_frames and beam._has_dead_load), frame_args,
                                        res_args, delta, strip_args)
        gravity = np.ascontiguousarray(beam.gravity, dtype=float)
        with_gravity = bool(beam.has_dead) and bool(gravity[0] != 0.0 or gravity[1] != 0.0 or gravity[2] != 0.0)
        nn, na = beam.n_nodes, st.na
        frames = np.empty((1, nn, 3, 3))
        pos = np.empty((1, nn, 3))
        x_le = np.empty((na, 3))
        wing_frames_kernel(y, *args[2], np.ascontiguousarray(rroot).reshape(1, 3, 3), np.ascontiguousarray(proot).reshape(1, 3),
                     SERIES, st.nodes, st.r_le, frames, pos, x_le)
        wind = np.asarray(self.wind, dtype=float)
        g = _NO_GUST if self.gust is None else np.ascontiguousarray(st.gust_at(self.gust, x_le, wind, t), dtype=float)
        out = np.empty(self.n_state)
        loads = np.empty((na, 6))
        wing_residual_kernel(y, np.ascontiguousarray(vroot), frames[0], g, np.ascontiguousarray(self.strip_air()), args[4],
                       1.0, *args[3], gravity, *args[1], with_gravity, *args[5], out, loads)
        self.last_kinematics = (frames[0], pos[0], loads)
        return out

    # ------------------------------------------------------------------ outputs
    def node_positions(self, y, t: float = 0.0) -> np.ndarray:
        return self.beam.node_positions(np.asarray(y)[: self.n_s], t)

    def point_positions(self, y) -> dict:
        return self.beam.point_positions(np.asarray(y)[: self.n_s])

    def root_balance(self, x, t, strip_loads):
        """The root node's balance (local frame) with its strip's loads: what the wing puts on its root."""
        return self.beam.root_balance(x, t) + self.strip.root_load(strip_loads)

    def root_load(self, y, t: float = 0.0) -> np.ndarray:
        """Force and moment the wing puts on its root support, global axes (6,)."""
        x, z = self.split(np.asarray(y, float))
        _, frames, _, vn, a_loc, g_loc, _ = self._flow(x, t)
        loads, _ = self.strip.evaluate(vn[self.strip.nodes], a_loc, g_loc, z, self.controls)
        root = self.root_balance(x, t, loads)
        c0 = frames[self.beam.root]
        return np.concatenate([c0 @ root[:3], c0 @ root[3:]])


@njit(cache=True)
def wing_frames_kernel(y, nv, comp, k0, t0, ds, sign, rot_par, rot_chi, order, parent_node, parent_elem, r0, x0, series,
                 strip_nodes, r_le, frames, pos, x_le):
    """The strains C (F, M) of the beam state in ``y``, the node frames and positions from them
    (:func:`kinematics_kernel`) and the strips' leading edges ``x_le`` (:func:`leading_edges_kernel`; none if it is
    empty)."""
    ne = comp.shape[0]
    eps = np.empty((1, ne, 6), dtype=frames.dtype)
    for e in range(ne):
        for i in range(6):
            acc = y[nv] * 0.0
            for j in range(6):
                acc += comp[e, i, j] * y[nv + 6 * e + j]
            eps[0, e, i] = acc
    kinematics_kernel(eps, k0, t0, ds, sign, rot_par, rot_chi, order, parent_node, parent_elem, r0, x0, series,
                       frames, pos)
    leading_edges_kernel(frames[0], pos[0], strip_nodes, r_le, x_le)


@njit(cache=True)
def wing_residual_kernel(y, vroot, frames, g, wind, delta, load_scale, root, slot, conn, comp, k0, t0, ds, exact, rot_a,
                   rot_b, mass, follower, dead, gravity, with_follower, with_dead, with_gravity, strip_nodes, geom, polar,
                   width, model, n_motion, consts, rho, n_s, out, loads_out, beam_rows=True):
    """r of :meth:`AeroelasticSystem.rhs`: the strips' (V, Omega) and air velocities in their frames, their
    loads and state equations (:func:`strip_kernel`), and the beam's residual with those loads on its
    nodes (:func:`ibeam_residual_kernel`); the state equations after the beam's rows. The strips' loads are
    also left in ``loads_out`` (na, 6); without ``beam_rows``, only they and the state equations."""
    na, nn = strip_nodes.shape[0], frames.shape[0]
    dt = out.dtype
    nz = (y.shape[0] - n_s) // na
    pairs6, pairs3, pairs_z = np.empty((2, na, 6), dt), np.empty((2, na, 3), dt), np.empty((2, na, nz), dt)
    vloc, loads = pairs6[0:1], pairs6[1:2]  # (fewer allocations)
    a_loc, g_loc = pairs3[0:1], pairs3[1:2]
    z, zdot = pairs_z[0:1], pairs_z[1:2]
    for i in range(na):
        n = strip_nodes[i]
        for k in range(6):
            vloc[0, i, k] = vroot[k] if n == root else y[6 * slot[n] + k]
    fr = frames[strip_nodes]
    to_local_kernel(fr, wind, a_loc[0])
    to_local_kernel(fr, g, g_loc[0])
    for i in range(na):
        for j in range(nz):
            z[0, i, j] = y[n_s + nz * i + j]
    strip_kernel(vloc, a_loc, g_loc, z, delta, geom, polar, width, model, n_motion, consts, rho, loads, zdot,
                  np.empty((1, na, 5), dt))
    node_loads = np.zeros((nn, 6), dt)
    for i in range(na):
        for k in range(6):
            node_loads[strip_nodes[i], k] = loads[0, i, k]
            loads_out[i, k] = loads[0, i, k]
    if beam_rows:
        ibeam_residual_kernel(y[:n_s], vroot, root, slot, conn, comp, k0, t0, ds, exact, rot_a, rot_b, mass, follower,
                              dead, gravity, frames, node_loads, load_scale, True, with_follower, with_dead, with_gravity,
                              out[:n_s], np.empty((nn, 6), dt))
    for i in range(na):
        for j in range(nz):
            out[n_s + nz * i + j] = zdot[0, i, j]
