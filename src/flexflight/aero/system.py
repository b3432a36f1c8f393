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

from flexflight.aero.strip import StripAero
from flexflight.beams.ibeam import IBeamSystem
from flexflight.beams.tree import NS
from flexflight.errors import InputError
from flexflight.rotations import skew


class AeroelasticSystem:
    """A clamped (or root-driven) intrinsic-beam wing with strip aerodynamics.

    Parameters default to the model's ``[aero]`` table: ``speed`` [m/s] of the free
    stream, ``density``, ``root_angle`` [rad] (the stream's angle of attack at the first
    strip, about its span axis), ``gust`` (a field with ``velocity(t, points)``),
    ``controls`` (flap deflections [rad]), ``unsteady`` model.
    """

    order = 1

    def __init__(self, model, *, speed=None, density=None, root_angle=None, gust="model", controls=None,
                 unsteady=None, beam=None):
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

    # ------------------------------------------------------------------ layout
    def split(self, y):
        return y[: self.n_s], y[self.n_s:].reshape(self.strip.na, self.n_z)

    def initial_state(self) -> np.ndarray:
        return np.zeros(self.n_state)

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
        return eps, frames, pos, vn, a_loc, g_loc, g_glob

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
        beam, st = self.beam, self.strip
        y = np.asarray(y)
        x, z = self.split(y)
        eps, frames, pos, vn, a_loc, g_loc, g_glob = self._flow(x, t)
        nodes = st.nodes
        loads, zdot = st.evaluate(vn[nodes], a_loc, g_loc, z, self.controls)
        if not np.iscomplexobj(loads):  # the strips' frames, positions and loads, for a caller that needs them too
            self.last_strip_loads = (frames[nodes], pos[nodes], loads)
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
            dvec = ci_t @ skew(np.broadcast_to(self.wind, (len(pn), 3))) @ at @ dpsi  # d(C^T w)/d(F, M): (np, 3, 6)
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
