r"""Intrinsic beams (i-beams), paper section II.C, Eq. (21)-(34).

States are the velocities :math:`(V, \Omega)` and internal forces :math:`(F, M)` in
the local deformed frame; positions and rotations are outputs, recovered from the
strains (Eq. 8 and 12). The two fields are staggered: velocities live at the nodes
and forces at the element midpoints. This is the finite-volume reading of the weak
form (22)-(23) -- velocity weights piecewise constant on the dual cells around the
nodes, force weights piecewise constant on the elements -- and it is the
finite-difference scheme of Hodges (2003) that the paper names as equivalent. With
:math:`\Delta s` the element length, :math:`K = k + \kappa` (initial plus elastic
curvature), :math:`\tau = t + \gamma` (reference tangent, ``e1`` for straight and
circular members, plus strain) and :math:`h = \Delta s/2`:

* each element adds to the momentum equations of its first node ``a`` and last
  node ``b`` (its frame at the node, turned into the node's frame by the constant
  master-slave rotation)

  .. math::

     f_{a,b} = \pm F + h\,K\times F,\qquad m_{a,b} = \pm M + h\,(K\times M + \tau\times F),

  i.e. :math:`\int (F' + \tilde K F)\,ds` and :math:`\int (M' + \tilde K M +
  \tilde\tau F)\,ds` over the dual cell with first-order transport between the
  element's midpoint and node frames;
* the compatibility equations of each element are

  .. math::

     C\,\frac{d}{dt}\{F; M\} = \Big\{\frac{V_b - V_a}{\Delta s} + K\times\bar V + \tau\times\bar\Omega;\;
     \frac{\Omega_b - \Omega_a}{\Delta s} + K\times\bar\Omega\Big\},

  with :math:`\bar{(\ )}` the mean of the two nodes and C the 6x6 compliance;
* the nodal momentum equations are
  :math:`\mathcal M_i\,\frac{d}{dt}\{V; \Omega\} + \{\Omega\times P;\ \Omega\times H +
  V\times P\} = \sum f, m + Q_{ext}` with the lumped sectional mass of the dual cell.

Mass and compliance matrices are constant; all nonlinearities are quadratic, as the
paper says. The semi-discrete system conserves the quadratic energy
:math:`\tfrac12\sum_i \{V,\Omega\}^T\mathcal M_i\{V,\Omega\} + \tfrac12\sum_e \Delta s\,\{F,M\}^T C\{F,M\}`
exactly (the stiffness terms cancel in pairs, the gyroscopic ones vanish), so the
implicit mid-point rule conserves it too.

Trees of members are assembled master-slave: a node's states are in the frame of
the element that reaches it from the root; other elements at the node see them
through a constant rotation. One support, clamped or with prescribed motion, is the
root; its velocities (the aircraft's v_a, omega_a at the wing root) are inputs.

Dead loads and gravity depend on the nodal orientations recovered from the strains;
their derivatives with respect to the curvatures of every element between the node
and the root are included in the Jacobian (``dead_load_jacobian=True``; the paper
had not done this yet).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numba import njit

from flexflight.beams.tree import NS, BeamTree, segment_coefficients
from flexflight.model import Model
from flexflight.rotations import FORM_Q, FORM_T, SERIES, form_apply, form_matrix, skew


#: how an element's midpoint forces and moments reach its nodes (and its nodes' velocities its midpoint)
TRANSPORTS = ("first_order", "exact")


@dataclass(frozen=True)
class IBeam:
    """The intrinsic-beam formulation (pass it to an analysis).

    ``transport``: ``"first_order"`` (default: the paper's scheme, f = +-F + h K x F, ...; all nonlinearities
    quadratic) or ``"exact"`` (the midpoint's loads and the nodes' velocities carried rigidly over the deformed
    half elements, the output equation's own H0 and H1: the same order, a smaller error where the curvature
    times the internal force is large; module docstring)."""

    code: str = "i"
    dead_load_jacobian: bool = True
    transport: str = "first_order"

    def discretize(self, model: Model) -> "IBeamSystem":
        return IBeamSystem(model, dead_load_jacobian=self.dead_load_jacobian, transport=self.transport)


class IBeamSystem(BeamTree):
    """A discretised intrinsic-beam model.

    State vector ``x = [V, Omega at every non-root node (6 each); F, M at every element
    (6 each)]`` in local frames. ``order = 1``: a first-order system
    ``E dx/dt = r(x, t)`` with constant ``E``.
    """

    order = 1
    formulation = IBeam()

    def __init__(self, model: Model, *, dead_load_jacobian: bool = True, transport: str = "first_order"):
        if transport not in TRANSPORTS:
            raise ValueError(f"transport must be one of {TRANSPORTS}")
        super().__init__(model)
        self.dead_load_jacobian = dead_load_jacobian
        self.transport = transport
        self.exact = transport == "exact"
        ne = self.n_elements
        self.n_v = NS * len(self.free_nodes)
        self.n_state = self.n_v + NS * ne
        self.n_dof = self.n_state
        self._patterns = {}
        self._build_constant_matrices()

    # ------------------------------------------------------------------ layout helpers
    def _split(self, x):
        nf = len(self.free_nodes)
        vn = np.zeros((self.n_nodes, NS), dtype=x.dtype)
        vn[self.free_nodes] = x[: self.n_v].reshape(nf, NS)
        fm = x[self.n_v:].reshape(self.n_elements, NS)
        return vn, fm

    def _build_constant_matrices(self):
        self._has_follower = bool(np.any(self.follower_load) or np.any(self.thrust_load))
        self._has_dead_load = bool(np.any(self.dead_load))
        self.rot_a, self.rot_b = np.ascontiguousarray(self.rot_a), np.ascontiguousarray(self.rot_b)

        nf = len(self.free_nodes)
        blocks_m = self.node_mass[self.free_nodes]
        mass = sp.block_diag(list(blocks_m), format="csr") if nf else sp.csr_matrix((0, 0))
        comp = sp.block_diag(list(self.compliance * 1.0), format="csr")
        self.E = sp.block_diag([mass, comp], format="csc")
        self._mass_free = mass

    # ------------------------------------------------------------------ loads
    # ------------------------------------------------------------------ kinematics (output equation)
    def strains(self, x):
        """Element strains (gamma, kappa), (ne, 6)."""
        _, fm = self._split(x)
        return np.einsum("eij,ej->ei", self.compliance, fm)

    def kinematics(self, x, root_rotation=None, root_position=None):
        """Global frames and positions of the nodes from the forces (through the strains)."""
        return self.kinematics_from_strains(self.strains(x), root_rotation, root_position)

    # ------------------------------------------------------------------ residual and Jacobian
    def rhs(self, x, t: float = 0.0, *, jacobian: bool = True, include_inertia: bool = True, load_scale=1.0,
            frames=None, dead_load_jacobian: bool | None = None, root_row: bool = False, node_loads=None):
        """Right-hand side r(x, t) of E dx/dt = r and its Jacobian dr/dx (sparse csc).

        ``dead_load_jacobian`` overrides the system's setting for this call: time
        integrators leave the orientation dependence of dead loads out of their iteration
        matrix (its cost grows with nodes x depth; E/h dominates it at any sensible step).
        Without the Jacobian, complex ``x`` and root poses are allowed (complex-step
        differentiation). ``root_row=True`` appends the root node's balance, the value of
        :meth:`root_balance`, which this pass computes anyway. ``node_loads`` (n_nodes, 6),
        local frames, are added to the momentum equations (aerodynamic loads; their
        Jacobian is the caller's).
        """
        with_dead = self.dead_load_jacobian if dead_load_jacobian is None else dead_load_jacobian
        conn, ne, nnode = self.connectivity, self.n_elements, self.n_nodes
        vroot, root_rot, root_pos = self.root_velocity(t)
        x = np.asarray(x)
        need_frames = self.has_dead
        if need_frames and frames is None:
            frames, _ = self.kinematics(np.asarray(x, dtype=np.result_type(x, vroot, root_rot, root_pos)),
                                        root_rot, root_pos)
        parts = [x, vroot, np.asarray(load_scale)] + ([np.asarray(node_loads)] if node_loads is not None else []) \
            + ([np.asarray(frames)] if need_frames else [])
        dtype = np.dtype(complex if any(a.dtype.kind == "c" for a in parts) else float)
        use_dead = need_frames and self._has_dead_load
        use_gravity = need_frames and bool(np.asarray(self.gravity).any())
        out = np.empty(self.n_state, dtype)
        node_rhs = np.empty((nnode, NS), dtype)
        ibeam_residual_kernel(np.ascontiguousarray(x, dtype=dtype), np.ascontiguousarray(vroot, dtype=dtype), self.root,
                         self.node_slot, conn, self.compliance, self.k0, self.t0, self.ds, self.exact, self.rot_a, self.rot_b,
                         self.node_mass, self.follower_load, self.dead_load, np.asarray(self.gravity, float),
                         np.ascontiguousarray(frames, dtype=dtype) if need_frames else np.zeros((0, 3, 3), dtype),
                         np.zeros((0, NS), dtype) if node_loads is None else np.ascontiguousarray(node_loads, dtype=dtype),
                         dtype.type(load_scale), include_inertia, self._has_follower, use_dead, use_gravity,
                         out, node_rhs)
        if not jacobian:
            return (out, None, node_rhs[self.root].copy()) if root_row else (out, None)

        # ---------------- Jacobian (the states' intermediate quantities again, in their arrays)
        vn, fm = self._split(np.asarray(x, dtype=dtype))
        vn[self.root] = vroot
        comp, ra, rb = self.compliance, self.rot_a, self.rot_b
        F, M = fm[:, :3], fm[:, 3:]
        eps = np.einsum("eij,ej->ei", comp, fm)
        K, tau, h = self.k0 + eps[:, 3:], self.t0 + eps[:, :3], 0.5 * self.ds[:, None]
        vbar = 0.5 * (np.einsum("eji,ej->ei", ra, vn[conn[:, 0], :3]) + np.einsum("eji,ej->ei", rb, vn[conn[:, 1], :3]))
        wbar = 0.5 * (np.einsum("eji,ej->ei", ra, vn[conn[:, 0], 3:]) + np.einsum("eji,ej->ei", rb, vn[conn[:, 1], 3:]))
        inv_ds = (1.0 / self.ds)[:, None]
        mass = self.node_mass
        ph = np.einsum("nij,nj->ni", mass, vn)
        P, H = ph[:, :3], ph[:, 3:]
        Vn, Wn = vn[:, :3], vn[:, 3:]
        fn = self.free_nodes
        nv = self.n_v
        slot = self.node_slot
        erow = nv + NS * np.arange(ne)  # element state offsets
        cgf, cgm = comp[:, :3, :3], comp[:, :3, 3:]
        ckf, ckm = comp[:, 3:, :3], comp[:, 3:, 3:]
        eye = np.broadcast_to(np.eye(3), (ne, 3, 3))
        if self.exact:
            d_end, d_vel, d_comp = self._exact_transport_blocks(K, tau, h, fm, ra, rb, vn)
        else:
            Ks, Fs, Ms, Ts = skew(K), skew(F), skew(M), skew(tau)
            h3 = h[:, :, None]
            d_end = np.zeros((2, ne, 6, 6))  # d(end loads at a, b)/d(F, M), element frame
            d_end[0, :, :3, :3] = eye + h3 * (Ks - Fs @ ckf)
            d_end[0, :, :3, 3:] = h3 * (-Fs @ ckm)
            d_end[0, :, 3:, :3] = h3 * (-Ms @ ckf + Ts - Fs @ cgf)
            d_end[0, :, 3:, 3:] = eye + h3 * (Ks - Ms @ ckm - Fs @ cgm)
            d_end[1] = d_end[0]
            d_end[1, :, :3, :3] -= 2 * eye
            d_end[1, :, 3:, 3:] -= 2 * eye
            d_vel = np.zeros((2, ne, 6, 6))  # d(compatibility)/d(end velocities), element frame
            for k, sgn in ((0, -1.0), (1, 1.0)):
                dd = sgn * eye * inv_ds[:, :, None] + 0.5 * Ks
                d_vel[k, :, :3, :3] = dd
                d_vel[k, :, :3, 3:] = 0.5 * Ts
                d_vel[k, :, 3:, 3:] = dd
            Vbs, Wbs = skew(vbar), skew(wbar)
            d_comp = np.zeros((ne, 6, 6))  # d(compatibility)/d(F, M)
            d_comp[:, :3, :3] = -Vbs @ ckf - Wbs @ cgf
            d_comp[:, :3, 3:] = -Vbs @ ckm - Wbs @ cgm
            d_comp[:, 3:, :3] = -Wbs @ ckf
            d_comp[:, 3:, 3:] = -Wbs @ ckm
        mats = []
        for k, (rot, node) in enumerate(((ra, conn[:, 0]), (rb, conn[:, 1]))):
            ok = slot[node] >= 0
            r6 = np.zeros((ok.sum(), 6, 6))
            r6[:, :3, :3] = rot[ok]
            r6[:, 3:, 3:] = rot[ok]
            mats.append((NS * slot[node[ok]], erow[ok], r6 @ d_end[k][ok]))
            # compatibility wrt the node's velocities (its frame -> the element's: R^T)
            mats.append((erow[ok], NS * slot[node[ok]], d_vel[k][ok] @ np.swapaxes(r6, -1, -2)))
        mats.append((erow, erow, d_comp))
        # gyroscopic
        if include_inertia and len(fn):
            m_ = mass[fn]
            Ws, Vs, Pss, Hss = skew(Wn[fn]), skew(Vn[fn]), skew(P[fn]), skew(H[fn])
            blocks = np.zeros((len(fn), 6, 6))
            blocks[:, :3, :3] = -(Ws @ m_[:, :3, :3])
            blocks[:, :3, 3:] = -(Ws @ m_[:, :3, 3:] - Pss)
            blocks[:, 3:, :3] = -(Ws @ m_[:, 3:, :3] + Vs @ m_[:, :3, :3] - Pss)
            blocks[:, 3:, 3:] = -(Ws @ m_[:, 3:, 3:] - Hss + Vs @ m_[:, :3, 3:])
            rows = NS * np.arange(len(fn))
            mats.append((rows, rows, blocks))
        if need_frames and with_dead:
            part = self._dead_load_jacobian(x, frames, eps, load_scale)
            if part is not None:
                mats.append(part)
        jac = self._assemble(mats, (include_inertia, bool(need_frames and with_dead)))
        return (out, jac, node_rhs[self.root].copy()) if root_row else (out, jac)

    def _exact_transport_blocks(self, K, tau, h, fm, ra, rb, vn):
        """The element blocks of the Jacobian with ``transport="exact"``: d(end loads at a, b)/d(F, M) and
        d(compatibility)/d(end velocities) (2, ne, 6, 6), element frame, and d(compatibility)/d(F, M) (ne, 6, 6).
        The transport's dependence on the strains by one complex step of six columns (every element's strain k
        in column k), through the strains' compliance C."""
        conn, ne = self.connectivity, self.n_elements
        va = np.concatenate([np.einsum("eji,ej->ei", ra, vn[conn[:, 0], :3]), np.einsum("eji,ej->ei", ra, vn[conn[:, 0], 3:])], 1)
        vb = np.concatenate([np.einsum("eji,ej->ei", rb, vn[conn[:, 1], :3]), np.einsum("eji,ej->ei", rb, vn[conn[:, 1], 3:])], 1)

        def maps(kk, tt):
            """(A_a, A_b, B_a, B_b) (..., ne, 6, 6): end loads A (F, M), compatibility B_b v_b + B_a v_a."""
            psi = h * kk
            rot = form_matrix(FORM_Q, psi)
            p = h * form_apply(FORM_T, psi, tt)
            ps = skew(p)
            rt = np.swapaxes(rot, -1, -2)
            shape = rot.shape[:-2] + (6, 6)
            a_a, a_b, b_a, b_b = (np.zeros(shape, dtype=rot.dtype) for _ in range(4))
            a_a[..., :3, :3] = rot
            a_a[..., 3:, :3] = ps @ rot
            a_a[..., 3:, 3:] = rot
            a_b[..., :3, :3] = -rt
            a_b[..., 3:, :3] = rt @ ps
            a_b[..., 3:, 3:] = -rt
            inv = (1.0 / self.ds)[:, None, None]
            b_b[..., :3, :3] = rot * inv
            b_b[..., :3, 3:] = ps @ rot * inv
            b_b[..., 3:, 3:] = rot * inv
            b_a[..., :3, :3] = -rt * inv
            b_a[..., :3, 3:] = rt @ ps * inv
            b_a[..., 3:, 3:] = -rt * inv
            return a_a, a_b, b_a, b_b

        a_a, a_b, b_a, b_b = maps(K, tau)
        step = 1e-30
        strains = np.concatenate([tau - self.t0, K - self.k0], axis=1)  # (gamma, kappa)
        col = np.repeat(strains[None].astype(complex), NS, axis=0)
        col[np.arange(NS), :, np.arange(NS)] += 1j * step
        ca_a, ca_b, cb_a, cb_b = (m.imag / step for m in maps(self.k0 + col[..., 3:], self.t0 + col[..., :3]))
        # d(A y)/d strain k = (dA/d strain k) y; then through d strain / d(F, M) = C
        d_ends = np.stack([np.einsum("keij,ej->eik", ca_a, fm), np.einsum("keij,ej->eik", ca_b, fm)])
        d_end = np.stack([a_a, a_b]) + d_ends @ self.compliance
        d_comp = (np.einsum("keij,ej->eik", cb_b, vb) + np.einsum("keij,ej->eik", cb_a, va)) @ self.compliance
        return d_end, np.stack([b_a, b_b]), d_comp

    def root_balance(self, x, t: float = 0.0, *, load_scale=1.0, include_inertia: bool = True):
        """The root node's momentum balance (local frame): its elements' end loads, its own loads
        and gyroscopic terms -- the load the beam puts on whatever holds its root. The root's row
        of :meth:`rhs` (which needs no node frame but the root's own), in one compiled pass
        (:func:`root_balance_kernel`); complex-safe."""
        _, c0, v0, w0 = self.root_motion(t)
        x = np.asarray(x)
        dtype = np.dtype(complex if np.result_type(x, c0, v0, w0, load_scale).kind == "c" else float)
        out = np.empty(6, dtype)
        root_balance_kernel(np.ascontiguousarray(x, dtype=dtype), np.ascontiguousarray(c0, dtype=dtype),
                             np.ascontiguousarray(v0, dtype=dtype), np.ascontiguousarray(w0, dtype=dtype), self.root,
                             self.node_slot, self.connectivity, self.compliance, self.k0, self.t0, self.ds, self.exact,
                             self.rot_a, self.rot_b, self.node_mass, self.follower_load, self.dead_load,
                             np.ascontiguousarray(self.gravity, dtype=float), dtype.type(load_scale),
                             include_inertia, self._has_follower, self._has_dead_load, bool(self.has_dead), out)
        return out

    def _assemble(self, parts, key):
        """Sparse csc matrix from (row0, col0, blocks) parts, on a sparsity pattern built once per key.

        Duplicate entries are summed with one ``bincount`` into the cached pattern, so a
        Jacobian costs one vectorised pass instead of building and adding sparse matrices.
        """
        key = (key,) + tuple(len(p[0]) for p in parts)
        cache = self._patterns.get(key)
        if cache is None:
            rows, cols = [], []
            for r0, c0, blocks in parts:
                nb, br, bc = blocks.shape
                rr = r0[:, None, None] + np.arange(br)[None, :, None] + 0 * np.arange(bc)[None, None, :]
                cc = c0[:, None, None] + 0 * np.arange(br)[None, :, None] + np.arange(bc)[None, None, :]
                rows.append(rr.ravel())
                cols.append(cc.ravel())
            rows, cols = np.concatenate(rows), np.concatenate(cols)
            n = self.n_state
            lin = cols.astype(np.int64) * n + rows  # column-major order for csc
            uniq, inverse = np.unique(lin, return_inverse=True)
            indices = (uniq % n).astype(np.int32)
            colidx = (uniq // n).astype(np.int64)
            indptr = np.zeros(n + 1, dtype=np.int32)
            np.add.at(indptr, colidx + 1, 1)
            indptr = np.cumsum(indptr).astype(np.int32)
            # E on the same pattern (its blocks are a subset of the node-node and element-element blocks)
            e_coo = self.E.tocoo()
            e_lin = e_coo.col.astype(np.int64) * n + e_coo.row
            pos = np.searchsorted(uniq, e_lin)
            if np.any(pos >= len(uniq)) or np.any(uniq[np.minimum(pos, len(uniq) - 1)] != e_lin):
                e_data = None
            else:
                e_data = np.zeros(len(uniq))
                np.add.at(e_data, pos, e_coo.data)
            cache = (inverse, indices, indptr, len(uniq), e_data)
            self._patterns[key] = cache
        inverse, indices, indptr, nnz, e_data = cache
        vals = np.concatenate([p[2].ravel() for p in parts])
        data = np.bincount(inverse, weights=vals, minlength=nnz)
        mat = sp.csc_matrix((data, indices, indptr), shape=(self.n_state, self.n_state))
        mat._flexflight_e_data = e_data  # E on this pattern, for iteration matrices E/h - J/2
        return mat

    def _dead_load_jacobian(self, x, frames, eps, load_scale):
        """d(local dead loads)/d(F, M) through the orientations of every ancestor element.

        For a node i and an element n between it and the root, with A the global frame of
        n at its parent end and psi_n = K_n ds_n: d(C_i^T f)/d psi_n = C_i^T f~ A T(s psi_n) s,
        s = +-1 the traversal direction; then d psi / d(F, M) = ds [C_kf, C_km].
        """
        gl = load_scale * self.dead_load
        fglob, mglob = gl[:, :3], gl[:, 3:]
        grav = np.any(self.gravity)
        mass = self.node_mass
        loaded = np.nonzero(np.any(fglob != 0, axis=1) | np.any(mglob != 0, axis=1)
                            | (grav & (mass[:, 0, 0] > 0)))[0]
        loaded = loaded[self.node_slot[loaded] >= 0]
        if not len(loaded):
            return None
        pn, pe, ci_t, at, dpsi = self.frame_sensitivity(tuple(loaded), frames, eps)
        # d(C_i^T f)/d psi for the dead forces and moments (fixed global vectors)
        dforce = ci_t @ skew(fglob[pn]) @ at
        dmom = ci_t @ skew(mglob[pn]) @ at
        if grav:
            # gravity: local force m C^T g, local moment S x C^T g (S fixed in the local frame)
            dg = ci_t @ skew(np.broadcast_to(self.gravity, (len(pn), 3))) @ at
            dforce = dforce + mass[pn, 0, 0][:, None, None] * dg
            dmom = dmom + mass[pn, 3:, :3] @ dg
        blocks = np.zeros((len(pn), 6, 6))
        blocks[:, :3, :] = dforce @ dpsi
        blocks[:, 3:, :] = dmom @ dpsi
        rows = NS * self.node_slot[pn]
        cols = self.n_v + NS * pe
        return rows, cols, blocks

    def frame_sensitivity(self, nodes: tuple, frames, eps):
        """How the local components C_i^T g of fixed global vectors g change with the element forces.

        For every (node i, ancestor element n) pair: d(C_i^T g)/d(F, M)_n = ci_t g~ at dpsi, with
        ``ci_t`` = C_i^T, ``at`` = A_n T(s psi_n) s (A_n the element's global frame at its root-side
        end, s = +-1 its direction) and ``dpsi`` = ds C_kappa (psi = (k + kappa) ds). Returns
        (pair nodes, pair elements, ci_t, at, dpsi).
        """
        pn, pe = self._ancestor_pairs(nodes)
        psi = (self.k0 + eps[:, 3:]) * self.ds[:, None]
        sgn = self.elem_sign[pe]
        a_frame = self.element_root_frames(frames)[pe]
        tmat = form_matrix(FORM_T, sgn[:, None] * psi[pe]) * sgn[:, None, None]
        ci_t = np.swapaxes(frames[pn], -1, -2)
        dpsi = self.ds[pe][:, None, None] * self.compliance[pe][:, 3:, :]  # (np, 3, 6)
        return pn, pe, ci_t, a_frame @ tmat, dpsi

    # ------------------------------------------------------------------ analysis hooks
    @property
    def free_dofs(self):
        """Unknowns of the static problem: the element forces (velocities are zero)."""
        return np.arange(self.n_v, self.n_state)

    @property
    def fixed_dofs(self):
        return np.arange(self.n_v)

    def initial_state(self) -> np.ndarray:
        return np.zeros(self.n_state)

    def static_residual(self, x, lam: float):
        """Static equations (momentum with V = Omega = 0) on the element forces."""
        x = x.copy()
        x[: self.n_v] = 0.0
        r, jac = self.rhs(x, 0.0, include_inertia=False, load_scale=lam)
        rows = slice(0, self.n_v)
        free = self.free_dofs
        res = -r[rows]
        j = -jac[rows][:, free]
        # d r / d lam: the loads are linear in lam, r(lam) = r(0) + lam (r(1) - r(0)): one more evaluation
        r0, _ = self.rhs(x, 0.0, jacobian=False, include_inertia=False, load_scale=0.0)
        if lam == 1.0:
            dr = -(r - r0)[rows]
        elif lam != 0.0:
            dr = -((r - r0) / lam)[rows]
        else:
            r1, _ = self.rhs(x, 0.0, jacobian=False, include_inertia=False, load_scale=1.0)
            dr = -(r1 - r0)[rows]
        floor = 1e3 * np.finfo(float).eps * max(np.abs(x).max(initial=0.0), 1.0) * max(1.0, np.abs(self.k0).max())
        return res, j.tocsc(), dr, floor

    def point_positions(self, x) -> dict:
        _, rot, pos = self.root_velocity(0.0)
        _, p = self.kinematics(x, rot, pos)
        return {name: p[i] for name, i in self.mesh.point_nodes.items()}

    def node_positions(self, x, t: float = 0.0) -> np.ndarray:
        _, rot, pos = self.root_velocity(t)
        return self.kinematics(x, rot, pos)[1]

    def modal_matrices(self, x):
        """Paper Eq. (32): omega^2 M phi_V = -D T1^-1 T_gamma phi_V about an equilibrium at rest.

        With the first-order system split into velocity (v) and force (f) blocks,
        E_v dv/dt = J_vf f, E_f df/dt = J_fv v (+ J_ff f, zero at rest), eliminating f
        gives -E_v d2v/dt2 = -J_vf E_f^-1 J_fv v.
        """
        x = x.copy()
        x[: self.n_v] = 0.0
        _, jac = self.rhs(x, 0.0)
        nv = self.n_v
        jvf = jac[:nv][:, nv:]
        jfv = jac[nv:][:, :nv]
        ef = self.E[nv:][:, nv:]
        import scipy.sparse.linalg as spla

        lu = spla.splu(ef.tocsc())
        kmat = -(jvf @ sp.csc_matrix(lu.solve(jfv.toarray())))
        return sp.csc_matrix(kmat), self._mass_free.tocsc()

    def expand_mode_shapes(self, vec, eigenvalues=None, x=None):
        """Full-state mode shapes about ``x``: velocity part phi_V and force part (i/omega) T1^-1 T_gamma phi_V (Eq. 33)."""
        nv = self.n_v
        shapes = np.zeros((self.n_state, vec.shape[1]), dtype=complex)
        shapes[:nv] = vec
        if eigenvalues is not None:
            x = np.zeros(self.n_state) if x is None else np.array(x, float)
            x[:nv] = 0.0
            _, jac = self.rhs(x, 0.0)
            jfv = jac[nv:][:, :nv]
            import scipy.sparse.linalg as spla

            lu = spla.splu(self.E[nv:][:, nv:].tocsc())
            omega = np.sqrt(np.asarray(eigenvalues, dtype=complex))
            rhs = jfv @ vec
            sol = lu.solve(np.ascontiguousarray(rhs.real)) + 1j * lu.solve(np.ascontiguousarray(rhs.imag))
            with np.errstate(divide="ignore", invalid="ignore"):
                shapes[nv:] = sol * np.where(omega != 0, -1j / np.where(omega != 0, omega, 1), 0)
        return shapes

    def linear_system(self, x):
        """Linearisation about the state ``x`` (paper Eq. 34) as plain arrays.

        Returns (A, B, C, D, state_names, input_names, output_names) with
        dx/dt = A x + B u, y = C x + D u. Inputs: the root's velocities (V, Omega in its
        local frame; the aircraft's v_a, omega_a for a wing) and a follower force and
        moment at every named point (local frame); outputs: the positions of the named
        points relative to the root (the output equation g(x) of Eq. 28, linearised by
        complex-step differentiation, exact to round-off).
        """
        nv, n = self.n_v, self.n_state
        r0, jac = self.rhs(x, 0.0)
        e_inv = np.linalg.inv(self.E.toarray())
        a_mat = e_inv @ jac.toarray()
        # root velocity inputs: r is affine in them, so differences are exact
        sup_v = np.zeros((n, 6))
        for j in range(6):
            vr = np.zeros(6)
            vr[j] = 1.0
            sup_v[:, j] = self._rhs_with_root_velocity(x, vr) - self._rhs_with_root_velocity(x, np.zeros(6))
        names = list(self.mesh.point_nodes)
        b_load = np.zeros((n, 6 * len(names)))
        for k, name in enumerate(names):
            node = self.mesh.point_nodes[name]
            if self.node_slot[node] >= 0:
                b_load[NS * self.node_slot[node]: NS * self.node_slot[node] + 6, 6 * k: 6 * k + 6] = np.eye(6)
        b_mat = e_inv @ np.hstack([sup_v, b_load])
        h = 1e-30
        c_mat = np.zeros((3 * len(names), n))
        idx = np.array([self.mesh.point_nodes[nm] for nm in names])
        _, root_rot, root_pos = self.root_velocity(0.0)
        for j in range(nv, n):  # positions depend on the forces (strains) only
            xc = x.astype(complex)
            xc[j] += 1j * h
            c_mat[:, j] = (self.kinematics(xc, root_rot, root_pos)[1][idx].imag / h).ravel()
        d_mat = np.zeros((c_mat.shape[0], b_mat.shape[1]))
        slot_names = [f"{nm}.{q}" for nm in (f"node{i}" for i in self.free_nodes) for q in ("Vx", "Vy", "Vz", "Wx", "Wy", "Wz")]
        state_names = slot_names + [f"elem{e}.{q}" for e in range(self.n_elements)
                                    for q in ("F1", "F2", "F3", "M1", "M2", "M3")]
        input_names = [f"root.{q}" for q in ("V1", "V2", "V3", "W1", "W2", "W3")] + [
            f"{nm}.{q}" for nm in names for q in ("f1", "f2", "f3", "m1", "m2", "m3")]
        output_names = [f"{nm}.{q}" for nm in names for q in ("x", "y", "z")]
        return a_mat, b_mat, c_mat, d_mat, state_names, input_names, output_names

    def _rhs_with_root_velocity(self, x, vroot):
        saved = self.root_velocity
        try:
            self.root_velocity = lambda t: (vroot, saved(t)[1], saved(t)[2])
            return self.rhs(x, 0.0, jacobian=False)[0]
        finally:
            del self.root_velocity

    def modal_translations(self, x, shapes) -> np.ndarray:
        """Global translational components (n_nodes, 3, n_modes) of velocity mode shapes about ``x``."""
        frames, _ = self.kinematics(x)
        nf = len(self.free_nodes)
        v = np.zeros((self.n_nodes, 3, shapes.shape[1]), dtype=shapes.dtype)
        loc = shapes[: self.n_v].reshape(nf, NS, -1)[:, :3]
        v[self.free_nodes] = np.einsum("nij,njm->nim", frames[self.free_nodes], loc)
        return v

    def energy(self, x) -> float:
        """Kinetic plus complementary strain energy (the conserved quadratic invariant)."""
        vn, fm = self._split(x)
        ke = 0.5 * np.einsum("ni,nij,nj->", vn, self.node_mass, vn)
        se = 0.5 * np.einsum("e,ei,eij,ej->", self.ds, fm, self.compliance, fm)
        return float(ke + se)


@njit(cache=True)
def half_element_pose(kk, tau, h, rot, chord):
    """The deformed half element from its midpoint to its far end (constant curvature K = ``kk`` and tangent
    ``tau``, length ``h``): ``rot`` = Q(h K), the far end's frame in the midpoint's, and ``chord`` = h T(h K) tau,
    the far end's position from the midpoint in the midpoint's frame (paper Eq. 8-12,
    :func:`~flexflight.beams.tree.segment_coefficients`); by symmetry also the midpoint's frame and position from
    the near end in the near end's frame. Real or complex."""
    p0, p1, p2 = h * kk[0], h * kk[1], h * kk[2]
    s = p0 * p0 + p1 * p1 + p2 * p2
    c1, c2, c3 = segment_coefficients(s, SERIES)
    rot[0, 0] = 1.0 + c2 * (p0 * p0 - s)
    rot[1, 1] = 1.0 + c2 * (p1 * p1 - s)
    rot[2, 2] = 1.0 + c2 * (p2 * p2 - s)
    rot[0, 1] = c2 * p0 * p1 - c1 * p2
    rot[1, 0] = c2 * p0 * p1 + c1 * p2
    rot[0, 2] = c2 * p0 * p2 + c1 * p1
    rot[2, 0] = c2 * p0 * p2 - c1 * p1
    rot[1, 2] = c2 * p1 * p2 - c1 * p0
    rot[2, 1] = c2 * p1 * p2 + c1 * p0
    pt = p0 * tau[0] + p1 * tau[1] + p2 * tau[2]
    chord[0] = h * ((1 - c3 * s) * tau[0] + c2 * (p1 * tau[2] - p2 * tau[1]) + c3 * pt * p0)
    chord[1] = h * ((1 - c3 * s) * tau[1] + c2 * (p2 * tau[0] - p0 * tau[2]) + c3 * pt * p1)
    chord[2] = h * ((1 - c3 * s) * tau[2] + c2 * (p0 * tau[1] - p1 * tau[0]) + c3 * pt * p2)


@njit(cache=True)
def _cross_add(out, o, scale, a, b):
    """out[o:o+3] += scale * (a x b) for 3-vectors a, b."""
    out[o] += scale * (a[1] * b[2] - a[2] * b[1])
    out[o + 1] += scale * (a[2] * b[0] - a[0] * b[2])
    out[o + 2] += scale * (a[0] * b[1] - a[1] * b[0])


@njit(cache=True)
def _end_to_node(node_rhs, node, rot, end, o):
    """node_rhs[node] += (R f, R m), the element-end loads end[o:o+6] turned into the node's frame."""
    for i in range(3):
        node_rhs[node, i] += rot[i, 0] * end[o] + rot[i, 1] * end[o + 1] + rot[i, 2] * end[o + 2]
        node_rhs[node, 3 + i] += rot[i, 0] * end[o + 3] + rot[i, 1] * end[o + 4] + rot[i, 2] * end[o + 5]


@njit(cache=True)
def root_balance_kernel(x, c0, v0, w0, root, slot, conn, comp, k0, t0, ds, exact, rot_a, rot_b, mass, follower, dead,
                        gravity, load_scale, inertia, with_follower, with_dead, need_frames, out):
    """:meth:`IBeamSystem.root_balance`, ``out`` (6,): the root node's row of :func:`ibeam_residual_kernel` with the
    root's local velocity (C0^T v0, C0^T w0) from its global frame ``c0`` and rates, and, when the beam has
    dead loads or gravity (``need_frames``), every node's frame taken as C0 (the root's row sees only its own)."""
    dt = out.dtype
    nn = mass.shape[0]
    vroot = np.empty(6, dt)
    for i in range(3):
        vroot[i] = c0[0, i] * v0[0] + c0[1, i] * v0[1] + c0[2, i] * v0[2]
        vroot[3 + i] = c0[0, i] * w0[0] + c0[1, i] * w0[1] + c0[2, i] * w0[2]
    frames = np.empty((nn if need_frames else 0, 3, 3), dt)
    for n in range(frames.shape[0]):
        frames[n, :, :] = c0
    with_gravity = need_frames and (gravity[0] != 0.0 or gravity[1] != 0.0 or gravity[2] != 0.0)
    res = np.empty(x.shape[0], dt)
    node_rhs = np.empty((nn, 6), dt)
    ibeam_residual_kernel(x, vroot, root, slot, conn, comp, k0, t0, ds, exact, rot_a, rot_b, mass, follower, dead,
                          gravity, frames, np.zeros((0, 6), dt), load_scale, inertia, with_follower,
                          need_frames and with_dead, with_gravity, res, node_rhs)
    for k in range(6):
        out[k] = node_rhs[root, k]


@njit(cache=True)
def ibeam_residual_kernel(x, vroot, root, slot, conn, comp, k0, t0, ds, exact, rot_a, rot_b, mass, follower, dead,
                          gravity, frames, node_loads, load_scale, inertia, with_follower, with_dead, with_gravity, out,
                          node_rhs):
    """r(x) of :meth:`IBeamSystem.rhs` (the module docstring's equations), element by element then node
    by node: ``out`` (n_state,) the free nodes' momentum balances and the elements' compatibility, and
    ``node_rhs`` (n_nodes, 6) every node's balance (the root's too). ``frames`` (n_nodes, 3, 3) when dead
    loads or gravity act; ``node_loads`` (n_nodes, 6) or empty. ``exact``: the half elements' transport
    ``"exact"`` (:func:`half_element_pose`) instead of first order."""
    ne, nn = conn.shape[0], node_rhs.shape[0]
    nv = x.shape[0] - 6 * ne
    dt = out.dtype
    vn = np.empty((nn, 6), dtype=dt)
    for n in range(nn):
        if n == root:
            for k in range(6):
                vn[n, k] = vroot[k]
        else:
            for k in range(6):
                vn[n, k] = x[6 * slot[n] + k]
    node_rhs[:, :] = 0.0
    work = np.empty(75, dtype=dt)  # (one allocation for the temporaries)
    fm, eps, va, vb, bar, tmp, gl = work[0:6], work[6:12], work[12:18], work[18:24], work[24:30], work[30:36], work[36:42]
    kk, tau, gloc, pp = work[42:45], work[45:48], work[48:51], work[63:66]
    end = work[51:63]  # f, m at end a then at end b, element frame
    rr = work[66:75].reshape(3, 3)
    for e in range(ne):
        for k in range(6):
            fm[k] = x[nv + 6 * e + k]
        for i in range(6):
            acc = fm[0] * 0.0
            for j in range(6):
                acc += comp[e, i, j] * fm[j]
            eps[i] = acc
        for i in range(3):
            kk[i] = k0[e, i] + eps[3 + i]
            tau[i] = t0[e, i] + eps[i]
        h = 0.5 * ds[e]
        a, b = conn[e, 0], conn[e, 1]
        # the ends' velocities in the element frame
        for i in range(3):
            va[i] = rot_a[e, 0, i] * vn[a, 0] + rot_a[e, 1, i] * vn[a, 1] + rot_a[e, 2, i] * vn[a, 2]
            va[3 + i] = rot_a[e, 0, i] * vn[a, 3] + rot_a[e, 1, i] * vn[a, 4] + rot_a[e, 2, i] * vn[a, 5]
            vb[i] = rot_b[e, 0, i] * vn[b, 0] + rot_b[e, 1, i] * vn[b, 1] + rot_b[e, 2, i] * vn[b, 2]
            vb[3 + i] = rot_b[e, 0, i] * vn[b, 3] + rot_b[e, 1, i] * vn[b, 4] + rot_b[e, 2, i] * vn[b, 5]
        inv_ds = 1.0 / ds[e]
        o = nv + 6 * e
        if exact:
            # the midpoint's (F, M) carried rigidly over the deformed half elements: at a (R F, R M + p x R F),
            # at b (R^T F, R^T (M - p x F)); the ends' (V, Omega) carried to the midpoint the same way
            half_element_pose(kk, tau, h, rr, pp)
            for i in range(3):
                tmp[i] = rr[i, 0] * fm[0] + rr[i, 1] * fm[1] + rr[i, 2] * fm[2]  # R F
                tmp[3 + i] = rr[i, 0] * fm[3] + rr[i, 1] * fm[4] + rr[i, 2] * fm[5]  # R M
            for k in range(6):
                end[k] = tmp[k]
            _cross_add(end, 3, 1.0, pp, tmp[0:3])
            for k in range(3):
                bar[k] = fm[3 + k]  # M - p x F
            _cross_add(bar, 0, -1.0, pp, fm[0:3])
            for i in range(3):
                end[6 + i] = -(rr[0, i] * fm[0] + rr[1, i] * fm[1] + rr[2, i] * fm[2])
                end[9 + i] = -(rr[0, i] * bar[0] + rr[1, i] * bar[1] + rr[2, i] * bar[2])
            for i in range(3):
                tmp[i] = rr[i, 0] * vb[0] + rr[i, 1] * vb[1] + rr[i, 2] * vb[2]  # R V_b
                tmp[3 + i] = rr[i, 0] * vb[3] + rr[i, 1] * vb[4] + rr[i, 2] * vb[5]  # R Omega_b
            _cross_add(tmp, 0, 1.0, pp, tmp[3:6])
            for k in range(3):
                bar[k] = va[k]  # V_a - p x Omega_a
            _cross_add(bar, 0, -1.0, pp, va[3:6])
            for i in range(3):
                out[o + i] = (tmp[i] - (rr[0, i] * bar[0] + rr[1, i] * bar[1] + rr[2, i] * bar[2])) * inv_ds
                out[o + 3 + i] = (tmp[3 + i] - (rr[0, i] * va[3] + rr[1, i] * va[4] + rr[2, i] * va[5])) * inv_ds
        else:
            # f = +-F + h K x F, m = +-M + h (K x M + tau x F)
            for k in range(6):
                tmp[k] = 0.0
            _cross_add(tmp, 0, 1.0, kk, fm[0:3])
            _cross_add(tmp, 3, 1.0, kk, fm[3:6])
            _cross_add(tmp, 3, 1.0, tau, fm[0:3])
            for k in range(6):
                end[k] = fm[k] + h * tmp[k]
                end[6 + k] = h * tmp[k] - fm[k]
            # compatibility: the ends' difference and mean
            for k in range(6):
                bar[k] = 0.5 * (va[k] + vb[k])
                out[o + k] = (vb[k] - va[k]) * inv_ds
            _cross_add(out, o, 1.0, kk, bar[0:3])
            _cross_add(out, o, 1.0, tau, bar[3:6])
            _cross_add(out, o + 3, 1.0, kk, bar[3:6])
        _end_to_node(node_rhs, a, rot_a[e], end, 0)
        _end_to_node(node_rhs, b, rot_b[e], end, 6)
    for n in range(nn):
        if inertia:  # - (Omega x P, Omega x H + V x P), (P, H) = M (V, Omega)
            for i in range(6):
                acc = vn[n, 0] * 0.0
                for j in range(6):
                    acc += mass[n, i, j] * vn[n, j]
                tmp[i] = acc
            for k in range(6):
                bar[k] = 0.0
            _cross_add(bar, 0, 1.0, vn[n, 3:6], tmp[0:3])
            _cross_add(bar, 3, 1.0, vn[n, 3:6], tmp[3:6])
            _cross_add(bar, 3, 1.0, vn[n, 0:3], tmp[0:3])
            for k in range(6):
                node_rhs[n, k] -= bar[k]
        if with_follower:
            for k in range(6):
                node_rhs[n, k] += load_scale * follower[n, k]
        if node_loads.shape[0]:
            for k in range(6):
                node_rhs[n, k] += node_loads[n, k]
        if with_dead:  # dead loads, global: C^T (load_scale f)
            for k in range(6):
                gl[k] = load_scale * dead[n, k]
            for i in range(3):
                node_rhs[n, i] += frames[n, 0, i] * gl[0] + frames[n, 1, i] * gl[1] + frames[n, 2, i] * gl[2]
                node_rhs[n, 3 + i] += frames[n, 0, i] * gl[3] + frames[n, 1, i] * gl[4] + frames[n, 2, i] * gl[5]
        if with_gravity:  # the node's mass in gravity, local: M[:, :3] C^T g
            for i in range(3):
                gloc[i] = frames[n, 0, i] * gravity[0] + frames[n, 1, i] * gravity[1] + frames[n, 2, i] * gravity[2]
            for k in range(6):
                node_rhs[n, k] += mass[n, k, 0] * gloc[0] + mass[n, k, 1] * gloc[1] + mass[n, k, 2] * gloc[2]
        if n != root:
            for k in range(6):
                out[6 * slot[n] + k] = node_rhs[n, k]
