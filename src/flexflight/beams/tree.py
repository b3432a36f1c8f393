"""The tree of constant-strain elements shared by the strain-based and intrinsic beams.

Both formulations describe a member as two-noded elements of constant strain and
curvature whose geometry follows in closed form (paper Eq. 8 and 12): this module holds
what they share -- the mesh split into two-noded elements, the tree from the single
support (the root) with master-slave node frames, the reference curvature and tangent of
each element, the lumped nodal masses, the loads per node, the support motion, and the
output equation (node frames and positions from the element strains).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
from numba import njit

from flexflight.beams.mesh import build_mesh
from flexflight.errors import InputError
from flexflight.model import Model
from flexflight.rotations import SERIES, SERIES_SWITCH, FORM_Q, FORM_T, coefficients_at, form_matrix, log_so3, tangent_inverse

NS = 6


class BeamTree:
    """Reference geometry, tree structure, masses and loads of a one-support beam tree.

    Attributes
    ----------
    connectivity : (ne, 2) node indices of the two-noded elements
    ds, k0, t0 : element lengths, initial curvatures and reference tangents (element frame)
    root, parent_elem, parent_node, elem_child, elem_sign : the tree from the support
    node_frame0 : (n_nodes, 3, 3) master frame of each node in the reference state
    rot_a, rot_b : constant rotations element-end frame -> node master frame
    node_mass : (n_nodes, 6, 6) lumped sectional mass of each node's dual cell plus the point masses on the node
        (local frame)
    attached_mass : (n_nodes, 6, 6) the model's point masses (``[masses]``) about their nodes (local frame)
    follower_load, dead_load : (n_nodes, 6) loads per node (local, global)
    """

    def __init__(self, model: Model):
        self.model = model
        if len(model.supports) != 1 or model.supports[0].kind == "pinned":
            raise InputError(model.source, "supports",
                             "exactly one clamped or prescribed support for intrinsic beams (an open tree on one root)",
                             [f"{s.name} ({s.kind})" for s in model.supports])
        mesh = build_mesh(model)
        self.mesh = mesh
        nn = mesh.nodes_per_element
        # split higher-order elements into two-noded segments
        segs, seg_member, seg_s = [], [], []
        for e, con in enumerate(mesh.connectivity):
            s0, s1 = mesh.element_s[e]
            ss = np.linspace(s0, s1, nn)
            for k in range(nn - 1):
                segs.append((con[k], con[k + 1]))
                seg_member.append(mesh.element_member[e])
                seg_s.append((ss[k], ss[k + 1]))
        conn = np.array(segs, dtype=int)
        emember = np.array(seg_member)
        self.elem_member = emember  # member index of each two-noded element
        es = np.array(seg_s)
        self.connectivity = conn
        ne = len(conn)
        nnode = mesh.n_nodes
        self.n_elements, self.n_nodes = ne, nnode
        self.x0 = mesh.node_positions

        # element reference frames at both ends
        fr_a = np.empty((ne, 3, 3))
        fr_b = np.empty((ne, 3, 3))
        for im, geo in enumerate(mesh.geometries):
            sel = emember == im
            fr_a[sel] = geo.frame(es[sel, 0])
            fr_b[sel] = geo.frame(es[sel, 1])
        ds = es[:, 1] - es[:, 0]
        self.ds = ds
        self.k0 = log_so3(np.swapaxes(fr_a, -1, -2) @ fr_b) / ds[:, None]  # initial curvature, element frame
        # reference tangent t = H1(k ds)^-1 Lambda_a^T (X_b - X_a) (e1 for straight and circular members)
        chord = np.einsum("eji,ej->ei", fr_a, self.x0[conn[:, 1]] - self.x0[conn[:, 0]])
        self.t0 = np.einsum("eij,ej->ei", tangent_inverse(self.k0 * ds[:, None]), chord / ds[:, None])

        # tree from the single support
        root = mesh.point_nodes[model.supports[0].point]
        self.root = root
        adj = [[] for _ in range(nnode)]
        for e, (a, b) in enumerate(conn):
            adj[a].append(e)
            adj[b].append(e)
        parent_elem = -np.ones(nnode, dtype=int)
        parent_node = -np.ones(nnode, dtype=int)
        order = [root]
        seen = np.zeros(nnode, dtype=bool)
        seen[root] = True
        used = np.zeros(ne, dtype=bool)
        queue = deque([root])
        while queue:
            n = queue.popleft()
            for e in adj[n]:
                if used[e]:
                    continue
                used[e] = True
                other = conn[e, 1] if conn[e, 0] == n else conn[e, 0]
                if seen[other]:
                    raise InputError(model.source, "members",
                                     "an open tree of members (intrinsic beams cannot close a loop)")
                seen[other] = True
                parent_elem[other], parent_node[other] = e, n
                order.append(other)
                queue.append(other)
        if not seen.all():
            raise InputError(model.source, "members", "every member connected to the support")
        self.parent_elem, self.parent_node = parent_elem, parent_node
        self.bfs_order = np.array(order)
        depth = np.zeros(nnode, dtype=int)
        for n in order[1:]:
            depth[n] = depth[parent_node[n]] + 1
        # master frame of each node: the parent element's frame at that node (root: first element)
        node_frame = np.empty((nnode, 3, 3))
        for n in range(nnode):
            e = parent_elem[n] if n != root else adj[root][0]
            node_frame[n] = fr_a[e] if conn[e, 0] == n else fr_b[e]
        self.node_frame0 = node_frame
        # constant rotations element end frame -> node master frame: R = Lambda_node^T Lambda_elem_end
        self.rot_a = np.swapaxes(node_frame[conn[:, 0]], -1, -2) @ fr_a
        self.rot_b = np.swapaxes(node_frame[conn[:, 1]], -1, -2) @ fr_b
        # direction: +1 if the element's first node is its parent (nearer the root)
        child = np.where(parent_elem[conn[:, 1]] == np.arange(ne), conn[:, 1], conn[:, 0])
        self.elem_child = child
        self.elem_sign = np.where(child == conn[:, 1], 1.0, -1.0)
        up = self.elem_sign[:, None, None] > 0
        self.rot_par = np.ascontiguousarray(np.where(up, self.rot_a, self.rot_b))  # element's root-side end -> that node's frame
        self.rot_chi = np.ascontiguousarray(np.where(up, self.rot_b, self.rot_a))  # element's far end -> that node's frame

        # state layout
        free_nodes = np.array([n for n in range(nnode) if n != root], dtype=int)  # all but the root
        self.free_nodes = free_nodes
        node_slot = -np.ones(nnode, dtype=int)
        node_slot[free_nodes] = np.arange(len(free_nodes))
        self.node_slot = node_slot

        # sections: compliance and mass
        secs = [model.sections[model.members[m].section] for m in emember]
        self.compliance = np.array([s.compliance for s in secs])
        self.compliance = 0.5 * (self.compliance + np.swapaxes(self.compliance, -1, -2))
        smass = np.array([s.mass_matrix for s in secs])
        # lumped nodal mass: sum over attached elements of (ds/2) R6 M_s R6^T
        node_mass = np.zeros((nnode, 6, 6))
        for rot, idx in ((self.rot_a, conn[:, 0]), (self.rot_b, conn[:, 1])):
            r6 = np.zeros((ne, 6, 6))
            r6[:, :3, :3] = rot
            r6[:, 3:, 3:] = rot
            np.add.at(node_mass, idx, 0.5 * ds[:, None, None] * (r6 @ smass @ np.swapaxes(r6, -1, -2)))
        self.attached_mass = attached_masses(model, mesh.point_nodes, node_frame)
        self.node_mass = node_mass + self.attached_mass
        self._pairs = {}
        #: (x0, C0, v0, w0) imposed on the root by a host structure (coupled models); None: the support's
        self.root_override = None
        self._setup_loads()

    def _setup_loads(self):
        model, mesh = self.model, self.mesh
        nnode = self.n_nodes
        follower = np.zeros((nnode, 6))
        dead = np.zeros((nnode, 6))  # global force, global moment
        member_index = {m.name: i for i, m in enumerate(model.members)}
        seg_member = np.array([mesh.element_member[e] for e in range(len(mesh.connectivity))
                               for _ in range(mesh.nodes_per_element - 1)])
        for load in model.loads:
            off = 0 if load.kind.endswith("force") else 3
            if load.kind.startswith("point"):
                nodes = np.array([mesh.point_nodes[load.target]])
                weights = np.array([1.0])
            else:
                sel = np.nonzero(seg_member == member_index[load.target])[0]
                nodes = self.connectivity[sel].ravel()
                weights = np.repeat(0.5 * self.ds[sel], 2)
            for n, w in zip(nodes, weights):
                if load.follower:  # constant in the local frame: its initial components there
                    follower[n, off:off + 3] += w * self.node_frame0[n].T @ load.value
                else:
                    dead[n, off:off + 3] += w * load.value
        #: the engines' thrust at full throttle, a follower load per node (local force; local moment of the offset)
        thrust = np.zeros((nnode, 6))
        for eng in model.engines:
            n = mesh.point_nodes[eng.point]
            c = self.node_frame0[n]
            f = c.T @ (eng.max_thrust * eng.direction)
            thrust[n, :3] += f
            thrust[n, 3:] += np.cross(c.T @ eng.offset, f)
        self.thrust_load = thrust
        self._model_follower = follower.copy()
        self.throttle = 0.0
        self.follower_load = follower
        self.dead_load = dead
        self.gravity = np.asarray(model.gravity, float)
        self.has_dead = bool(np.any(dead) or np.any(self.gravity))

    def element_root_frames(self, frames):
        """Global frame of every element at its root-side end, (..., ne, 3, 3), from node frames."""
        return frames[..., self.parent_node[self.elem_child], :, :] @ self.rot_par

    def kinematics_from_strains(self, eps, root_rotation=None, root_position=None):
        """Global frames (..., n_nodes, 3, 3) and positions (..., n_nodes, 3) of the nodes from strains.

        The output equation (paper Eq. 8 and 12): constant-strain elements integrated exactly
        with H0/H1 along the tree from the root (the compiled :func:`kinematics_kernel`). ``eps``
        is (..., ne, 6), leading axes a batch; it may be complex (complex-step differentiation).
        """
        eps = np.asarray(eps)
        r0 = self.node_frame0[self.root] if root_rotation is None else np.asarray(root_rotation)
        x0 = self.x0[self.root] if root_position is None else np.asarray(root_position)
        dtype = np.dtype(complex if any(a.dtype.kind == "c" for a in (eps, r0, x0)) else float)
        batch = eps.shape[:-2]
        nb, ne, nn = math.prod(batch), self.n_elements, self.n_nodes
        e = np.ascontiguousarray(eps, dtype=dtype).reshape(nb, ne, 6)
        if r0.shape != batch + (3, 3):
            r0 = np.broadcast_to(r0, batch + (3, 3))
        if x0.shape != batch + (3,):
            x0 = np.broadcast_to(x0, batch + (3,))
        r0 = np.ascontiguousarray(r0, dtype=dtype).reshape(nb, 3, 3)
        x0 = np.ascontiguousarray(x0, dtype=dtype).reshape(nb, 3)
        frames = np.empty((nb, nn, 3, 3), dtype)
        pos = np.empty((nb, nn, 3), dtype)
        kinematics_kernel(e, self.k0, self.t0, self.ds, self.elem_sign, self.rot_par, self.rot_chi,
                           self.bfs_order, self.parent_node, self.parent_elem, r0, x0, SERIES, frames, pos)
        return frames.reshape(batch + (nn, 3, 3)), pos.reshape(batch + (nn, 3))

    def drive_root(self, position, frame, velocity, angular_velocity):
        """Hold the root at ``position`` with ``frame`` (columns: the local axes), moving at ``velocity`` and
        ``angular_velocity`` (global; complex for complex-step derivatives), in place of its support's motion: the
        root of a branch on a host structure or of a wing on a flying body (:meth:`root_motion`)."""
        self.root_override = (position, frame, velocity, angular_velocity)

    def set_throttle(self, throttle: float):
        """The engines' throttle (0 at construction): the follower loads become the model's plus throttle times the
        engines' thrust (:attr:`thrust_load`), in place (compiled passes holding the array see it)."""
        throttle = float(throttle)
        if throttle != self.throttle:
            self.throttle = throttle
            np.add(self._model_follower, throttle * self.thrust_load, out=self.follower_load)

    def set_gravity(self, gravity):
        """The gravitational acceleration [m/s²] the structure's own weight takes (global)."""
        self.gravity = np.array(gravity, float)

    def root_motion(self, t):
        """Root pose and rates at time t (real, or complex for complex-step derivatives).

        Returns (x0, C0, v0, w0): position, frame (columns = local axes), velocity and
        angular velocity of the root, all global. The support's static ``displacement`` and
        ``rotation`` plus, for a prescribed support, its harmonic ``motion``; with
        C0 = exp(r~) Lambda0 the angular velocity is w0 = T(r) r_dot.
        """
        if self.root_override is not None:
            return self.root_override
        sup = self.model.supports[0]
        lam0 = self.node_frame0[self.root]
        x0 = self.x0[self.root] + sup.displacement
        r = sup.rotation.astype(complex) if np.iscomplexobj(t) else sup.rotation.copy()
        v0 = np.zeros(3, dtype=r.dtype)
        w0 = np.zeros(3, dtype=r.dtype)
        if sup.kind == "prescribed" and sup.motion is not None:
            d, dd, _, rr, rd, _ = sup.motion.evaluate(t)
            x0 = x0 + d
            r = r + rr
            v0 = v0 + dd
            w0 = form_matrix(FORM_T, r) @ rd
        return x0, form_matrix(FORM_Q, r) @ lam0, v0, w0

    def root_velocity(self, t: float):
        """(V, Omega) of the root in its local frame at time t, and its global frame and position."""
        x0, c0, v0, w0 = self.root_motion(t)
        return np.concatenate([c0.T @ v0, c0.T @ w0]), c0, x0

    def _ancestor_pairs(self, loaded):
        """(node, element) pairs: every element on the path from each loaded node to the root (cached)."""
        if loaded not in self._pairs:
            pairs_node, pairs_elem = [], []
            for i in loaded:
                k = i
                while k != self.root:
                    pairs_node.append(i)
                    pairs_elem.append(self.parent_elem[k])
                    k = self.parent_node[k]
            self._pairs[loaded] = (np.array(pairs_node, dtype=int), np.array(pairs_elem, dtype=int))
        return self._pairs[loaded]


def mass_centres(node_mass):
    """(masses (n,), local offsets of their centres from the nodes (n, 3), rotary inertias about those centres
    (n, 3, 3), local) of lumped nodal masses (n, 6, 6) [[m I, -m r~], [m r~, J]]: r from the first moment
    m r = (M[5, 1], M[3, 2], M[4, 0]), J_c = J + m r~ r~ (zero offset where m = 0)."""
    from flexflight.rotations import skew

    m = node_mass[:, 0, 0]
    first = np.stack([node_mass[:, 5, 1], node_mass[:, 3, 2], node_mass[:, 4, 0]], axis=1)
    r = np.divide(first, m[:, None], out=np.zeros_like(first), where=m[:, None] > 0)
    rs = skew(r)
    return m, r, node_mass[:, 3:, 3:] + m[:, None, None] * rs @ rs


def attached_masses(model: Model, point_nodes, node_frames) -> np.ndarray:
    """(n_nodes, 6, 6): the model's point masses as rigid-body masses about their nodes, in each node's frame
    ``node_frames`` (n_nodes, 3, 3) (:meth:`flexflight.model.PointMass.mass_matrix`); ``point_nodes`` maps point
    names to nodes. Being a part of the node's lumped mass, a point mass enters the inertia, the weight and the
    momentum of every formulation that lumps its mass at the nodes."""
    out = np.zeros((len(node_frames), 6, 6))
    for pm in model.masses:
        n = point_nodes[pm.point]
        out[n] += pm.mass_matrix(node_frames[n])
    return out


@njit(cache=True)
def _identity(r) -> bool:
    """Whether the 3x3 ``r`` is exactly the identity."""
    return (r[0, 0] == 1.0 and r[1, 1] == 1.0 and r[2, 2] == 1.0 and r[0, 1] == 0.0 and r[0, 2] == 0.0
            and r[1, 0] == 0.0 and r[1, 2] == 0.0 and r[2, 0] == 0.0 and r[2, 1] == 0.0)


@njit(cache=True)
def segment_coefficients(s, series):
    """(c1, c2, c3) of a constant-strain segment's frame H0 = Q(psi) = I + c1 psi~ + c2 psi~^2 and chord
    T(psi) tau = (1 - c3 s) tau + c2 psi x tau + c3 (psi . tau) psi at s = |psi|^2 (paper Eq. 8-12;
    :func:`~flexflight.rotations.coefficients_at`: the Taylor series below s = 1, of which only the three
    columns, cut off where the rest is below round-off). Real or complex."""
    if s.real < SERIES_SWITCH:
        c1, c2, c3 = s * 0.0, s * 0.0, s * 0.0
        power = s * 0.0 + 1.0
        for q in range(series.shape[0]):
            c1 += power * series[q, 0]
            c2 += power * series[q, 3]
            c3 += power * series[q, 6]
            power = power * s
            if abs(power.real) < 1e-18:  # the rest (|s| < 1, coefficients below 1) is below round-off
                break
        return c1, c2, c3
    cf = np.zeros(9) + s * 0.0  # (complex with s)
    coefficients_at(s, series, cf)
    return cf[0], cf[3], cf[6]


@njit(cache=True)
def kinematics_kernel(eps, k0, t0, ds, sign, rot_par, rot_chi, order, parent_node, parent_elem, r0, x0, series,
                       frames, pos):
    """Node frames and positions from the element strains, node by node in breadth-first order.

    Element e from its parent node p to node n, psi = (k + kappa) ds and tau = t + gamma: across it the
    frame turns by H0 = Q(psi) = I + c1 psi~ + c2 psi~^2 and the reference line advances by
    d = ds T(psi) tau = ds ((1 - c3 s) tau + c2 psi x tau + c3 (psi . tau) psi) (:func:`segment_coefficients`;
    paper Eq. 8-12; a reversed element, sign < 0, is traversed backwards: H0^T and -H0^T d). With the constant master-slave
    rotations, C_n = C_p R_par H R_chi^T and x_n = x_p + C_p R_par d. ``eps`` (nb, ne, 6), ``r0``/``x0``
    the root's frame and position per batch column; writes ``frames`` (nb, nn, 3, 3), ``pos`` (nb, nn, 3).
    """
    nb = eps.shape[0]
    mats = np.empty((6, 3, 3), dtype=frames.dtype)  # (one allocation for the temporaries)
    h, rel, nrel, par_rel = mats[0], mats[1], mats[2], mats[3:]
    vecs = np.empty((4, 3), dtype=frames.dtype)
    psi, tau, d, off = vecs[0], vecs[1], vecs[2], vecs[3]
    root = order[0]
    for b in range(nb):
        for i in range(3):
            pos[b, root, i] = x0[b, i]
            for j in range(3):
                frames[b, root, i, j] = r0[b, i, j]
        for k in range(1, order.shape[0]):
            n = order[k]
            p = parent_node[n]
            e = parent_elem[n]
            for i in range(3):
                psi[i] = (k0[e, i] + eps[b, e, 3 + i]) * ds[e]
                tau[i] = t0[e, i] + eps[b, e, i]
            s = psi[0] * psi[0] + psi[1] * psi[1] + psi[2] * psi[2]
            c1, c2, c3 = segment_coefficients(s, series)
            # H0 = I + c1 psi~ + c2 psi~^2, psi~^2 = psi psi^T - s I
            for i in range(3):
                for j in range(3):
                    h[i, j] = c2 * psi[i] * psi[j]
                h[i, i] += 1.0 - c2 * s
            h[0, 1] -= c1 * psi[2]
            h[0, 2] += c1 * psi[1]
            h[1, 0] += c1 * psi[2]
            h[1, 2] -= c1 * psi[0]
            h[2, 0] -= c1 * psi[1]
            h[2, 1] += c1 * psi[0]
            pt = psi[0] * tau[0] + psi[1] * tau[1] + psi[2] * tau[2]
            d[0] = ds[e] * ((1 - c3 * s) * tau[0] + c2 * (psi[1] * tau[2] - psi[2] * tau[1]) + c3 * pt * psi[0])
            d[1] = ds[e] * ((1 - c3 * s) * tau[1] + c2 * (psi[2] * tau[0] - psi[0] * tau[2]) + c3 * pt * psi[1])
            d[2] = ds[e] * ((1 - c3 * s) * tau[2] + c2 * (psi[0] * tau[1] - psi[1] * tau[0]) + c3 * pt * psi[2])
            if sign[e] > 0:
                for i in range(3):
                    off[i] = d[i]
                    for j in range(3):
                        rel[i, j] = h[i, j]
            else:
                for i in range(3):
                    off[i] = -(h[0, i] * d[0] + h[1, i] * d[1] + h[2, i] * d[2])
                    for j in range(3):
                        rel[i, j] = h[j, i]
            # node_rel = R_par rel R_chi^T, node offset R_par off (parent node frame); the sum over m, q of
            # (R_par[i, m] rel[m, q]) R_chi[j, q], its first products formed once for every j; with both
            # rotations the identity (a straight member's elements) node_rel = rel
            if _identity(rot_par[e]) and _identity(rot_chi[e]):
                for i in range(3):
                    d[i] = off[i]
                    for j in range(3):
                        nrel[i, j] = rel[i, j]
            else:
                for i in range(3):
                    for m in range(3):
                        for q in range(3):
                            par_rel[i, m, q] = rot_par[e, i, m] * rel[m, q]
                for i in range(3):
                    for j in range(3):
                        acc = rel[0, 0] * 0.0
                        for m in range(3):
                            for q in range(3):
                                acc += par_rel[i, m, q] * rot_chi[e, j, q]
                        nrel[i, j] = acc
                for i in range(3):
                    d[i] = rot_par[e, i, 0] * off[0] + rot_par[e, i, 1] * off[1] + rot_par[e, i, 2] * off[2]
            for i in range(3):
                pos[b, n, i] = pos[b, p, i] + (frames[b, p, i, 0] * d[0] + frames[b, p, i, 1] * d[1]
                                               + frames[b, p, i, 2] * d[2])
                for j in range(3):
                    frames[b, n, i, j] = (frames[b, p, i, 0] * nrel[0, j] + frames[b, p, i, 1] * nrel[1, j]
                                          + frames[b, p, i, 2] * nrel[2, j])
