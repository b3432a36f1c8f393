r"""Geometrically-exact displacement-based beams (d-beams), paper section II.A.

Degrees of freedom per node: displacement :math:`u` and the Cartesian rotation
vector :math:`\psi` of the rotation from the reference section frame to the
current one, both in global axes (Géradin & Cardona 2001, ch. 5; Cardona &
Géradin 1988). With :math:`Q = e^{\tilde\psi}`, the current section frame is
:math:`\Lambda = Q\Lambda_0` and the material strains are

.. math::

    \Gamma = \Lambda_0^T\,(Q^T x' - x_0'),\qquad \kappa = \Lambda_0^T\,T^T(\psi)\,\psi',

where primes are derivatives with respect to the reference arc length, :math:`x_0'`
the interpolated reference tangent (so the undeformed element is strain free) and
:math:`T` the tangent operator (:mod:`flexflight.rotations`). A uniform rigid
rotation leaves both strains exactly zero. Stresses are
:math:`(N, M) = C(\Gamma, \kappa)` with the 6x6 section stiffness.

Elements have 2 or 3 nodes with Lagrange interpolation of :math:`(u, \psi)`. The
strain energy is integrated with reduced Gauss quadrature (1 point for 2-noded, 2
for 3-noded elements: no shear locking); inertia and distributed loads with full
quadrature (2 and 3 points).

The internal-force tangent is exact: material part :math:`B^T C B` plus the
geometric part from the Hessians of :math:`n\cdot Q^T x'` and
:math:`m\cdot T^T\psi'` (:func:`flexflight.rotations.form_hessian`). Follower and
dead loads contribute their configuration dependence to the load stiffness.

Inertia (kinetic energy with the 6x6 section mass matrix of Eq. (2), centre of
mass offset included) gives generalised inertial forces

.. math::

    f_u = \Lambda(\dot P + \Omega\times P),\qquad
    f_\psi = T\Lambda_0(\dot H + \Omega\times H + V\times P),

with material velocities :math:`V = \Lambda^T\dot x`,
:math:`\Omega = \Lambda_0^T T^T\dot\psi`. The mass matrix :math:`E^T M_s E` is
exact; the velocity- and configuration-dependence of the inertial forces is left
out of the time-integration iteration matrix (a modified Newton there; it is exact
for the linearisation about rest used by :func:`flexflight.analysis.modes`).

The total rotation vector is singular at :math:`|\psi| = 2\pi`: a node may rotate
by less than a full turn from its reference.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from flexflight.beams.mesh import Mesh, build_mesh, lagrange
from flexflight.model import Model
from flexflight.rotations import (
    cross,
    FORM_Q,
    FORM_QT,
    FORM_T,
    FORM_TT,
    coefficients,
    form_apply,
    form_hessian,
    form_jacobian,
    form_matrix,
    skew,
)

NDOF_NODE = 6


def _gauss(n: int):
    x, w = np.polynomial.legendre.leggauss(n)
    return x, w


@dataclass(frozen=True)
class DBeam:
    """The d-beam formulation (pass it to an analysis)."""

    code: str = "d"

    def discretize(self, model: Model) -> "DBeamSystem":
        return DBeamSystem(model)


class _Quadrature:
    """Shape functions, weights and reference frames at the Gauss points of every element."""

    def __init__(self, mesh: Mesh, npts: int):
        xi, w = _gauss(npts)
        nn = mesh.nodes_per_element
        n, dn = lagrange(nn, xi)
        s0, s1 = mesh.element_s[:, 0], mesh.element_s[:, 1]
        le = s1 - s0
        self.n = n  # (ng, nn)
        self.dn = dn[None, :, :] * (2.0 / le)[:, None, None]  # (ne, ng, nn) d/ds
        self.wl = w[None, :] * (le / 2)[:, None]  # (ne, ng)
        s_g = s0[:, None] + (xi[None, :] + 1) * le[:, None] / 2  # (ne, ng)
        frames = np.empty(s_g.shape + (3, 3))
        for im, geo in enumerate(mesh.geometries):
            sel = mesh.element_member == im
            frames[sel] = geo.frame(s_g[sel])
        self.frame = frames  # Lambda_0 at Gauss points (ne, ng, 3, 3)


class _InertiaPoints:
    """Every carrier of inertia and weight, as rows of element-like data: each element's full-quadrature points
    with its section's mass, then each point mass (``[masses]``) as a row of its own on an element holding its
    node, whose first point sits on that node with weight 1, global reference axes and the point's 6x6 mass (its
    other points weigh nothing). One set of inertia, mass-matrix and weight routines serves both."""

    def __init__(self, model: Model, mesh: Mesh, qm: _Quadrature, secs, edofs: np.ndarray):
        ne, ng = qm.wl.shape
        nn = mesh.nodes_per_element
        rows = []  # (element, local node, PointMass)
        for pm in model.masses:
            node = mesh.point_nodes[pm.point]
            e, a = map(int, np.argwhere(mesh.connectivity == node)[0])
            rows.append((e, a, pm))
        npm = len(rows)
        self.n = np.concatenate([np.broadcast_to(qm.n, (ne, ng, nn)), np.zeros((npm, ng, nn))])
        self.wl = np.concatenate([qm.wl, np.zeros((npm, ng))])
        self.frame = np.concatenate([qm.frame, np.broadcast_to(np.eye(3), (npm, ng, 3, 3))])
        self.mass6 = np.concatenate([np.array([s.mass_matrix for s in secs]).reshape(ne, 6, 6),
                                     np.array([pm.mass_matrix(np.eye(3)) for _, _, pm in rows]).reshape(npm, 6, 6)])
        self.mass = np.concatenate([[s.mass_per_length for s in secs], [pm.mass for _, _, pm in rows]])
        self.cg = np.concatenate([np.array([s.cg_offset for s in secs]).reshape(ne, 3),
                                  np.array([pm.offset for _, _, pm in rows]).reshape(npm, 3)])
        for k, (e, a, _) in enumerate(rows):
            self.n[ne + k, 0, a] = 1.0
            self.wl[ne + k, 0] = 1.0
        self.edofs = np.concatenate([edofs, edofs[[e for e, _, _ in rows]].reshape(npm, edofs.shape[1])])
        nd = self.edofs.shape[1]
        self.rows = np.repeat(self.edofs, nd, axis=1).ravel()
        self.cols = np.tile(self.edofs, (1, nd)).ravel()
        self.count = ne + npm


class DBeamSystem:
    """A discretised d-beam model: the workspace that analyses operate on.

    State vector ``q`` (length ``n_dof``) holds, node by node, displacement (3)
    and rotation vector (3). The reference configuration is ``q = 0``.
    """

    formulation = DBeam()

    def __init__(self, model: Model):
        self.model = model
        self.mesh = mesh = build_mesh(model)
        self.n_nodes = mesh.n_nodes
        self.n_dof = NDOF_NODE * self.n_nodes
        nn = mesh.nodes_per_element
        conn = mesh.connectivity
        ne = len(conn)
        self.n_elements = ne
        self.x0 = mesh.node_positions
        # element dof indices (ne, 6 nn), node-major
        self.edofs = (NDOF_NODE * conn[:, :, None] + np.arange(NDOF_NODE)[None, None, :]).reshape(ne, -1)
        rows = np.repeat(self.edofs, 6 * nn, axis=1)
        cols = np.tile(self.edofs, (1, 6 * nn))
        self._rows, self._cols = rows.ravel(), cols.ravel()

        secs = [model.sections[model.members[im].section] for im in mesh.element_member]
        self.stiffness = np.array([s.stiffness for s in secs])  # (ne, 6, 6)

        self.qk = _Quadrature(mesh, nn - 1)  # stiffness (reduced)
        self.qm = _Quadrature(mesh, nn)  # mass and loads (full)
        self.inertia_points = _InertiaPoints(model, mesh, self.qm, secs, self.edofs)
        x0e = self.x0[conn]  # (ne, nn, 3)
        self.x0p = np.einsum("egi,eik->egk", self.qk.dn, x0e)  # reference x' at stiffness points

        self._setup_loads()
        self._setup_supports()

    # ------------------------------------------------------------------ helpers
    def _gather(self, q: np.ndarray):
        qe = q[self.edofs].reshape(self.n_elements, -1, NDOF_NODE)
        return qe[..., :3], qe[..., 3:]

    def _assemble_vector(self, fe: np.ndarray, edofs=None) -> np.ndarray:
        out = np.zeros(self.n_dof)
        np.add.at(out, (self.edofs if edofs is None else edofs).ravel(), fe.ravel())
        return out

    def _assemble_matrix(self, ke: np.ndarray, rows_cols=None) -> sp.csr_matrix:
        rows, cols = (self._rows, self._cols) if rows_cols is None else rows_cols
        return sp.csr_matrix((ke.ravel(), (rows, cols)), shape=(self.n_dof, self.n_dof))

    def _gather_inertia(self, q: np.ndarray):
        """(u, psi) on the rows of :attr:`inertia_points`, each (rows, nn, 3)."""
        ip = self.inertia_points
        qe = q[ip.edofs].reshape(ip.count, -1, NDOF_NODE)
        return qe[..., :3], qe[..., 3:]

    def _expand(self, n: np.ndarray, dn: np.ndarray) -> np.ndarray:
        """D matrix (ne, ng, 9, 6 nn) mapping element dofs to z = (x', psi, psi')."""
        ne, ng, nn = dn.shape
        d = np.zeros((ne, ng, 9, nn, NDOF_NODE))
        eye = np.eye(3)
        d[:, :, 0:3, :, 0:3] = dn[:, :, None, :, None] * eye[None, None, :, None, :]
        d[:, :, 3:6, :, 3:6] = n[None, :, None, :, None] * eye[None, None, :, None, :]
        d[:, :, 6:9, :, 3:6] = dn[:, :, None, :, None] * eye[None, None, :, None, :]
        return d.reshape(ne, ng, 9, nn * NDOF_NODE)

    @cached_property
    def _dk(self):
        return self._expand(self.qk.n, self.qk.dn)

    # ------------------------------------------------------------------ strains
    def strains(self, q: np.ndarray) -> np.ndarray:
        """Material strains (Gamma, kappa) at the stiffness Gauss points, (ne, ng, 6)."""
        u, psi = self._gather(q)
        return self._strain_parts(u, psi)[0]

    def _strain_parts(self, u, psi):
        qk = self.qk
        xe = self.x0[self.mesh.connectivity] + u
        xp = np.einsum("egi,eik->egk", qk.dn, xe)
        pg = np.einsum("gi,eik->egk", qk.n, psi)
        pp = np.einsum("egi,eik->egk", qk.dn, psi)
        lam0 = qk.frame
        cf = coefficients(np.einsum("egk,egk->eg", pg, pg))
        gam = np.einsum("egji,egj->egi", lam0, form_apply(FORM_QT, pg, xp, cf) - self.x0p)
        kap = np.einsum("egji,egj->egi", lam0, form_apply(FORM_TT, pg, pp, cf))
        return np.concatenate([gam, kap], axis=-1), xp, pg, pp, cf

    def strain_energy(self, q: np.ndarray) -> float:
        eps = self.strains(q)
        return 0.5 * float(np.einsum("eg,egi,eij,egj->", self.qk.wl, eps, self.stiffness, eps))

    # ------------------------------------------------------------------ internal forces
    def internal(self, q: np.ndarray, *, tangent: bool = True):
        """Internal force vector and its exact tangent (sparse) at ``q``."""
        u, psi = self._gather(q)
        eps, xp, pg, pp, cf = self._strain_parts(u, psi)
        lam0 = self.qk.frame
        lam0t = np.swapaxes(lam0, -1, -2)
        sig = np.einsum("eij,egj->egi", self.stiffness, eps)
        ne, ng = eps.shape[:2]
        bz = np.zeros((ne, ng, 6, 9))
        bz[..., 0:3, 0:3] = lam0t @ form_matrix(FORM_QT, pg, cf)
        bz[..., 0:3, 3:6] = lam0t @ form_jacobian(FORM_QT, pg, xp, cf)
        bz[..., 3:6, 3:6] = lam0t @ form_jacobian(FORM_TT, pg, pp, cf)
        bz[..., 3:6, 6:9] = lam0t @ form_matrix(FORM_TT, pg, cf)
        dk = self._dk
        b = bz @ dk  # (ne, ng, 6, 6nn)
        fe = np.einsum("eg,egki,egk->ei", self.qk.wl, b, sig)
        f = self._assemble_vector(fe)
        if not tangent:
            return f, None
        n_glob = np.einsum("egij,egj->egi", lam0, sig[..., :3])
        m_glob = np.einsum("egij,egj->egi", lam0, sig[..., 3:])
        gz = np.zeros((ne, ng, 9, 9))
        jq = form_jacobian(FORM_Q, pg, n_glob, cf)
        jt = form_jacobian(FORM_T, pg, m_glob, cf)
        gz[..., 0:3, 3:6] = jq
        gz[..., 3:6, 0:3] = np.swapaxes(jq, -1, -2)
        gz[..., 3:6, 3:6] = form_hessian(FORM_QT, pg, xp, n_glob, cf) + form_hessian(FORM_TT, pg, pp, m_glob, cf)
        gz[..., 6:9, 3:6] = jt
        gz[..., 3:6, 6:9] = np.swapaxes(jt, -1, -2)
        kz = np.einsum("egki,ekl,eglj->egij", bz, self.stiffness, bz) + gz
        ke = np.einsum("eg,egia,egij,egjb->eab", self.qk.wl, dk, kz, dk, optimize=True)
        return f, self._assemble_matrix(ke)

    # ------------------------------------------------------------------ inertia
    def _mass_point_kinematics(self, q):
        ip = self.inertia_points
        _, psi = self._gather_inertia(q)
        pg = np.einsum("egi,eik->egk", ip.n, psi)
        cf = coefficients(np.einsum("egk,egk->eg", pg, pg))
        lam = form_matrix(FORM_Q, pg, cf) @ ip.frame
        er = np.swapaxes(ip.frame, -1, -2) @ form_matrix(FORM_TT, pg, cf)  # Lambda0^T T^T
        return pg, lam, er, cf

    def mass_matrix(self, q: np.ndarray) -> sp.csr_matrix:
        """Consistent mass matrix E^T M_s E at configuration ``q`` (symmetric), the point masses' included."""
        ip = self.inertia_points
        pg, lam, er, cf = self._mass_point_kinematics(q)
        ne, ng = pg.shape[:2]
        e6 = np.zeros((ne, ng, 6, 6))
        e6[..., :3, :3] = np.swapaxes(lam, -1, -2)
        e6[..., 3:, 3:] = er
        mp = np.einsum("egki,ekl,eglj->egij", e6, ip.mass6, e6)
        nn = self.mesh.nodes_per_element
        me = np.einsum("eg,ega,egb,egij->eaibj", ip.wl, ip.n, ip.n, mp).reshape(ne, 6 * nn, 6 * nn)
        return self._assemble_matrix(me, (ip.rows, ip.cols))

    def _inertial_elements(self, u, psi, ud, pd, uacc, pacc, elems):
        """Element inertial forces (len(elems), 6 nn) from element-gathered kinematics.

        ``elems`` selects the rows of :attr:`inertia_points` (frames, mass, weights) of each row,
        so rows may repeat one (used by the complex-step tangent).
        """
        ip = self.inertia_points
        n = ip.n[elems]
        lam0 = ip.frame[elems]
        pg = np.einsum("egi,eik->egk", n, psi)
        cf = coefficients(np.einsum("egk,egk->eg", pg, pg))
        lam = form_matrix(FORM_Q, pg, cf) @ lam0
        er = np.swapaxes(lam0, -1, -2) @ form_matrix(FORM_TT, pg, cf)
        xd = np.einsum("egi,eik->egk", n, ud)
        xdd = np.einsum("egi,eik->egk", n, uacc)
        psd = np.einsum("egi,eik->egk", n, pd)
        psdd = np.einsum("egi,eik->egk", n, pacc)
        lamt = np.swapaxes(lam, -1, -2)
        vel = np.einsum("egij,egj->egi", lamt, xd)
        om = np.einsum("egij,egj->egi", er, psd)
        omd = np.einsum("egji,egj->egi", lam0, form_apply(FORM_TT, pg, psdd, cf)
                        + np.einsum("egij,egj->egi", form_jacobian(FORM_TT, pg, psd, cf), psd))
        veld = np.einsum("egij,egj->egi", lamt, xdd) - cross(om, vel)
        ms = ip.mass6[elems][:, None]
        w6 = np.concatenate([vel, om], axis=-1)
        w6d = np.concatenate([veld, omd], axis=-1)
        ph = np.einsum("egij,egj->egi", ms, w6)  # (P, H)
        phd = np.einsum("egij,egj->egi", ms, w6d)
        mom, ang = ph[..., :3], ph[..., 3:]
        fu = np.einsum("egij,egj->egi", lam, phd[..., :3] + cross(om, mom))
        hr = phd[..., 3:] + cross(om, ang) + cross(vel, mom)
        fpsi = form_apply(FORM_T, pg, np.einsum("egij,egj->egi", lam0, hr), cf)
        fe = np.einsum("eg,ega,egk->eak", ip.wl[elems], n, np.concatenate([fu, fpsi], axis=-1))
        return fe.reshape(len(elems), -1)

    def inertial_force(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Generalised inertial forces at displacement q, velocity v, acceleration a."""
        u, psi = self._gather_inertia(q)
        ud, pd = self._gather_inertia(v)
        uacc, pacc = self._gather_inertia(a)
        ip = self.inertia_points
        fe = self._inertial_elements(u, psi, ud, pd, uacc, pacc, np.arange(ip.count))
        return self._assemble_vector(fe, ip.edofs)

    def inertial(self, q: np.ndarray, v: np.ndarray, a: np.ndarray):
        """Inertial forces and their exact derivatives with respect to q and v (sparse).

        The derivatives are obtained element by element by complex-step
        differentiation of the analytic inertial forces (exact to round-off; every
        operation in the chain is complex-analytic), in one vectorised evaluation.
        """
        ip = self.inertia_points
        ne = ip.count
        nd = ip.edofs.shape[1]
        qe, ve, ae = (x[ip.edofs] for x in (q, v, a))
        h = 1e-30
        # rows: (element, which in {q, v}, dof); perturb one dof of q or v per row
        elems = np.repeat(np.arange(ne), 2 * nd)
        pert = np.zeros((ne, 2, nd, 2, nd), dtype=complex)
        idx = np.arange(nd)
        pert[:, 0, idx, 0, idx] = 1j * h
        pert[:, 1, idx, 1, idx] = 1j * h
        pert = pert.reshape(ne * 2 * nd, 2, nd)
        qc = np.repeat(qe, 2 * nd, axis=0) + pert[:, 0]
        vc = np.repeat(ve, 2 * nd, axis=0) + pert[:, 1]
        ac = np.repeat(ae, 2 * nd, axis=0).astype(complex)
        sh = lambda x: x.reshape(len(elems), -1, NDOF_NODE)  # noqa: E731
        qc, vc, ac = sh(qc), sh(vc), sh(ac)
        fe = self._inertial_elements(qc[..., :3], qc[..., 3:], vc[..., :3], vc[..., 3:], ac[..., :3], ac[..., 3:],
                                     elems)
        d = (fe.imag / h).reshape(ne, 2, nd, nd)  # [e, which, perturbed dof, force dof]
        f = self._assemble_vector(fe.real.reshape(ne, 2 * nd, nd)[:, 0], ip.edofs)
        kq = self._assemble_matrix(np.swapaxes(d[:, 0], 1, 2), (ip.rows, ip.cols))
        cv = self._assemble_matrix(np.swapaxes(d[:, 1], 1, 2), (ip.rows, ip.cols))
        return f, kq, cv

    def kinetic_energy(self, q: np.ndarray, v: np.ndarray) -> float:
        ip = self.inertia_points
        pg, lam, er, cf = self._mass_point_kinematics(q)
        ud, pd = self._gather_inertia(v)
        vel = np.einsum("egji,egj->egi", lam, np.einsum("egi,eik->egk", ip.n, ud))
        om = np.einsum("egij,egj->egi", er, np.einsum("egi,eik->egk", ip.n, pd))
        w6 = np.concatenate([vel, om], axis=-1)
        return 0.5 * float(np.einsum("eg,egi,eij,egj->", ip.wl, w6, ip.mass6, w6))

    # ------------------------------------------------------------------ loads
    def _setup_loads(self):
        model, mesh = self.model, self.mesh
        member_index = {m.name: i for i, m in enumerate(model.members)}
        pts = {"force_dead": [], "force_follower": [], "moment_dead": [], "moment_follower": []}
        dist = {"force_dead": [], "force_follower": [], "moment_dead": [], "moment_follower": []}
        for load in model.loads:
            kind = "force" if load.kind.endswith("force") else "moment"
            key = f"{kind}_{'follower' if load.follower else 'dead'}"
            if load.kind.startswith("point"):
                pts[key].append((mesh.point_nodes[load.target], np.asarray(load.value, float)))
            else:
                im = member_index[load.target]
                for e in np.nonzero(mesh.element_member == im)[0]:
                    dist[key].append((e, np.asarray(load.value, float)))
        self._point_loads = {k: (np.array([n for n, _ in v], dtype=int), np.array([x for _, x in v]).reshape(-1, 3))
                             for k, v in pts.items()}
        self._dist_loads = {k: (np.array([n for n, _ in v], dtype=int), np.array([x for _, x in v]).reshape(-1, 3))
                            for k, v in dist.items()}
        self.gravity = np.asarray(model.gravity, float)

    def external(self, q: np.ndarray, *, tangent: bool = True, load_scale: float = 1.0):
        """Generalised external force and its load stiffness d f_ext / d q.

        All applied loads are multiplied by ``load_scale``; gravity is always applied in full.
        """
        f = np.zeros(self.n_dof)
        rows, cols, vals = [], [], []
        psi_n = q.reshape(-1, NDOF_NODE)[:, 3:]

        def add_point(nodes, vec, off, kblocks=None):
            np.add.at(f, (NDOF_NODE * nodes[:, None] + off + np.arange(3)[None, :]).ravel(), load_scale * vec.ravel())
            if kblocks is not None and tangent:
                kblocks = load_scale * kblocks
                r = NDOF_NODE * nodes[:, None, None] + off + np.arange(3)[None, :, None]
                c = NDOF_NODE * nodes[:, None, None] + 3 + np.arange(3)[None, None, :]
                rows.append(np.broadcast_to(r, kblocks.shape).ravel())
                cols.append(np.broadcast_to(c, kblocks.shape).ravel())
                vals.append(kblocks.ravel())

        nodes, vec = self._point_loads["force_dead"]
        if len(nodes):
            add_point(nodes, vec, 0)
        nodes, vec = self._point_loads["force_follower"]
        if len(nodes):
            p = psi_n[nodes]
            add_point(nodes, form_apply(FORM_Q, p, vec), 0, form_jacobian(FORM_Q, p, vec))
        nodes, vec = self._point_loads["moment_dead"]
        if len(nodes):  # spatial moment M: generalised T^T M
            p = psi_n[nodes]
            add_point(nodes, form_apply(FORM_TT, p, vec), 3, form_jacobian(FORM_TT, p, vec))
        nodes, vec = self._point_loads["moment_follower"]
        if len(nodes):  # M = Q M0: generalised T^T Q M0 = T M0
            p = psi_n[nodes]
            add_point(nodes, form_apply(FORM_T, p, vec), 3, form_jacobian(FORM_T, p, vec))

        # distributed loads and gravity at the full-quadrature points
        if not np.any(self.gravity) and not any(len(e) for e, _ in self._dist_loads.values()):
            kmat = None
            if tangent:
                kmat = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                                     shape=(self.n_dof, self.n_dof)) if rows else sp.csr_matrix((self.n_dof,) * 2)
            return f, kmat
        kmat = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                             shape=(self.n_dof, self.n_dof)) if (rows and tangent) else None
        _, psi = self._gather(q)
        pg = np.einsum("gi,eik->egk", self.qm.n, psi)
        fg = np.zeros(pg.shape[:2] + (6,))
        kg = np.zeros(pg.shape[:2] + (6, 3))  # derivative wrt psi at the point
        for key, (elems, vec) in self._dist_loads.items():
            if not len(elems):
                continue
            p = pg[elems]
            v = np.broadcast_to(load_scale * vec[:, None, :], p.shape)
            if key == "force_dead":
                np.add.at(fg, (elems, slice(None), slice(0, 3)), v)
            elif key == "force_follower":
                np.add.at(fg, (elems, slice(None), slice(0, 3)), form_apply(FORM_Q, p, v))
                np.add.at(kg, (elems, slice(None), slice(0, 3)), form_jacobian(FORM_Q, p, v))
            elif key == "moment_dead":
                np.add.at(fg, (elems, slice(None), slice(3, 6)), form_apply(FORM_TT, p, v))
                np.add.at(kg, (elems, slice(None), slice(3, 6)), form_jacobian(FORM_TT, p, v))
            else:
                np.add.at(fg, (elems, slice(None), slice(3, 6)), form_apply(FORM_T, p, v))
                np.add.at(kg, (elems, slice(None), slice(3, 6)), form_jacobian(FORM_T, p, v))
        if any(len(e) for e, _ in self._dist_loads.values()):
            n = np.broadcast_to(self.qm.n, pg.shape[:2] + self.qm.n.shape[1:])
            f, kmat = self._add_point_loads(f, kmat, n, self.qm.wl, fg, kg, self.edofs, None, tangent)
        if np.any(self.gravity):  # the weight of the sections and the point masses
            ip = self.inertia_points
            _, psi = self._gather_inertia(q)
            pg = np.einsum("egi,eik->egk", ip.n, psi)
            fg = np.zeros(pg.shape[:2] + (6,))
            kg = np.zeros(pg.shape[:2] + (6, 3))
            wgt = ip.mass[:, None, None] * self.gravity  # (rows, 1, 3)
            fg[..., 0:3] += wgt
            if np.any(ip.cg):
                # moment of the weight about the reference line: (Q Lambda0 xi) x m g, generalised by T^T
                b = np.einsum("egij,ej->egi", ip.frame, ip.cg)
                rb = form_apply(FORM_Q, pg, b)
                mom = cross(rb, np.broadcast_to(wgt, rb.shape))
                fg[..., 3:6] += form_apply(FORM_TT, pg, mom)
                dmom = -skew(np.broadcast_to(wgt, rb.shape)) @ form_jacobian(FORM_Q, pg, b)
                kg[..., 3:6, :] += form_jacobian(FORM_TT, pg, mom) + form_matrix(FORM_TT, pg) @ dmom
            f, kmat = self._add_point_loads(f, kmat, ip.n, ip.wl, fg, kg, ip.edofs, (ip.rows, ip.cols), tangent)
        if tangent and kmat is None:
            kmat = sp.csr_matrix((self.n_dof,) * 2)
        return f, kmat

    def _add_point_loads(self, f, kmat, n, wl, fg, kg, edofs, rows_cols, tangent):
        """``f`` and ``kmat`` plus the loads ``fg`` (rows, ng, 6) at quadrature points of shape functions ``n``
        (rows, ng, nn) and weights ``wl``, with their derivatives ``kg`` (rows, ng, 6, 3) in the points' rotation
        vectors, assembled on ``edofs``."""
        rows_n, _, nn = n.shape
        fe = np.einsum("eg,ega,egk->eak", wl, n, fg).reshape(rows_n, -1)
        f = f + self._assemble_vector(fe, edofs)
        if not tangent:
            return f, None
        # element block: d fe[a, k] / d psi_b = sum_g wl N_a N_b kg[k, :]
        ke = np.zeros((rows_n, nn, 6, nn, 6))
        ke[:, :, :, :, 3:6] = np.einsum("eg,ega,egb,egkj->eakbj", wl, n, n, kg)
        km = self._assemble_matrix(ke.reshape(rows_n, 6 * nn, 6 * nn), rows_cols)
        return f, km if kmat is None else kmat + km

    def static_residual(self, q: np.ndarray, lam: float):
        """Static residual f_int - lam f_ext on the free dofs, its Jacobian, d r / d lam and round-off floor."""
        free = self.free_dofs
        fi, ki = self.internal(q)
        fe, ke = self.external(q)
        r = (fi - lam * fe)[free]
        jac = (ki - lam * ke).tocsc()[free][:, free]
        floor = np.finfo(float).eps * np.abs(ki.diagonal()).max() * max(np.abs(self.x0).max(initial=1.0),
                                                                         np.abs(q).max(initial=0.0))
        return r, jac, -fe[free], floor

    def modal_matrices(self, q: np.ndarray):
        """Tangent stiffness (internal minus load stiffness) and mass on the free dofs at ``q``."""
        free = self.free_dofs
        _, ki = self.internal(q)
        _, ke = self.external(q)
        return (ki - ke).tocsc()[free][:, free], self.mass_matrix(q).tocsc()[free][:, free]

    def expand_mode_shapes(self, vec: np.ndarray, eigenvalues=None, q=None) -> np.ndarray:
        """Mode shapes over all dofs (zero at the supports) from free-dof eigenvectors."""
        shapes = np.zeros((self.n_dof, vec.shape[1]), dtype=vec.dtype)
        shapes[self.free_dofs] = vec
        return shapes

    def modal_translations(self, q, shapes) -> np.ndarray:
        """Global translational components (n_nodes, 3, n_modes) of mode shapes."""
        return shapes.reshape(self.n_nodes, NDOF_NODE, -1)[:, :3]

    # ------------------------------------------------------------------ dynamics hooks
    def _external_dyn(self, q, load_scale):
        if not self.model.loads and not np.any(self.gravity):
            return np.zeros(self.n_dof), None
        return self.external(q, load_scale=load_scale)

    def initial_acceleration(self, q, v, t, load_scale):
        """Accelerations consistent with the equations of motion at (q, v, t)."""
        free = self.free_dofs
        acc = np.zeros(self.n_dof)
        acc[self.fixed_dofs] = self.prescribed(t)[2]
        fi, _ = self.internal(q, tangent=False)
        fe, _ = self._external_dyn(q, load_scale)
        rhs = fe - fi - self.inertial_force(q, v, acc)
        mmat = self.mass_matrix(q).tocsc()
        acc[free] += spla.spsolve(mmat[free][:, free], rhs[free])
        return acc

    def dynamic_residual(self, q, v, a, t, load_scale):
        """Equations of motion f_in + f_int - f_ext on the free dofs, and their force scale."""
        free = self.free_dofs
        fi, _ = self.internal(q, tangent=False)
        fe, _ = self._external_dyn(q, load_scale)
        fin = self.inertial_force(q, v, a)
        scale = max(np.linalg.norm(fe[free]), np.linalg.norm(fi[free]), np.linalg.norm(fin[free]), 1e-300)
        return (fin + fi - fe)[free], scale

    def dynamic_matrix(self, q, v, a, t, load_scale, cq, cv):
        """Exact iteration matrix K + K_in + cv C_in + cq M - K_load on the free dofs."""
        free = self.free_dofs
        _, ki = self.internal(q)
        _, ke = self._external_dyn(q, load_scale)
        _, kin, cin = self.inertial(q, v, a)
        jac = ki + kin + cv * cin + cq * self.mass_matrix(q)
        if ke is not None:
            jac = jac - ke
        return jac.tocsc()[free][:, free]

    def residual_floor(self, q):
        """Round-off level of the internal forces (stiff axial terms times positions)."""
        k0 = self.internal(q)[1]
        return 10 * np.finfo(float).eps * np.abs(k0.diagonal()).max() * max(np.abs(self.x0).max(initial=1.0), 1.0)

    # ------------------------------------------------------------------ supports
    def _setup_supports(self):
        self.fixed_dofs, self.fixed_values, self._motions = support_constraints(
            self.model.supports, lambda name: NDOF_NODE * self.mesh.point_nodes[name] + np.arange(NDOF_NODE))
        mask = np.ones(self.n_dof, dtype=bool)
        mask[self.fixed_dofs] = False
        self.free_dofs = np.nonzero(mask)[0]
        #: indices of the rotation-vector dofs, node by node (n_nodes * 3)
        self.rotation_dofs = (NDOF_NODE * np.arange(self.n_nodes)[:, None] + 3 + np.arange(3)).ravel()

    #: a static Newton update is capped at this largest rotation-vector change of a node [rad]
    default_max_rotation_increment = 1.0

    def rotation_increment(self, q, dq) -> float:
        """The largest change of a nodal rotation vector [rad] in the update ``dq``."""
        return rotation_vector_increment(dq, self.rotation_dofs)

    def prescribed(self, t: float):
        """Values, velocities and accelerations of the fixed dofs at time t."""
        return prescribed_values(self.fixed_values, self._motions, t)

    # ------------------------------------------------------------------ outputs
    def initial_state(self) -> np.ndarray:
        """Starting state: the reference, moved rigidly with the support if there is exactly one.

        With a single support whose pose is prescribed, every node starts displaced by that
        rigid motion (a good Newton start; exact when nothing else loads the structure).
        """
        q = np.zeros(self.n_dof)
        qp = self.prescribed(0.0)[0]
        supports = self.model.supports
        if len(supports) == 1 and supports[0].kind == "prescribed" and np.any(qp):
            node = self.mesh.point_nodes[supports[0].point]
            d, r = qp[:3], qp[3:6]
            rot = form_matrix(FORM_Q, r)
            qn = q.reshape(-1, NDOF_NODE)
            qn[:, :3] = (self.x0 - self.x0[node]) @ rot.T + self.x0[node] + d - self.x0
            qn[:, 3:] = r
        q[self.fixed_dofs] = qp
        return q

    def node_positions(self, q: np.ndarray, t: float = 0.0) -> np.ndarray:
        return self.x0 + q.reshape(-1, NDOF_NODE)[:, :3]

    def point_positions(self, q: np.ndarray) -> dict:
        pos = self.node_positions(q)
        return {name: pos[i] for name, i in self.mesh.point_nodes.items()}

    def linear_matrices(self):
        """Mass and stiffness of the linearisation about the undeformed, unloaded state (symmetric)."""
        q = np.zeros(self.n_dof)
        return self.mass_matrix(q), self.internal(q)[1]


def support_constraints(supports, point_dofs):
    """(fixed dofs, their values, [(dofs, motion or None)]) of a model's supports.

    ``point_dofs(name)`` gives the six (u, psi) dof indices of a point. Clamped: all six at
    zero; pinned: the translations; prescribed: all six at the support's displacement and
    rotation, plus its harmonic motion.
    """
    fixed, values, motions = [], [], []
    for sup in supports:
        idx = np.asarray(point_dofs(sup.point))
        if sup.kind == "pinned":
            idx, val = idx[:3], np.zeros(3)
        elif sup.kind == "clamped":
            val = np.zeros(6)
        else:
            val = np.concatenate([sup.displacement, sup.rotation])
        fixed.append(idx)
        values.append(val)
        motions.append((idx, sup.motion if sup.kind == "prescribed" else None))
    return (np.concatenate(fixed) if fixed else np.zeros(0, dtype=int),
            np.concatenate(values) if values else np.zeros(0), motions)


def prescribed_values(fixed_values, motions, t):
    """Values, velocities and accelerations of the fixed dofs at time t."""
    q = fixed_values.copy()
    v = np.zeros_like(q)
    a = np.zeros_like(q)
    pos = 0
    for idx, motion in motions:
        k = len(idx)
        if motion is not None:
            d, dd, ddd, r, rd, rdd = motion.evaluate(t)
            q[pos:pos + k] += np.concatenate([d, r])[:k]
            v[pos:pos + k] = np.concatenate([dd, rd])[:k]
            a[pos:pos + k] = np.concatenate([ddd, rdd])[:k]
        pos += k
    return q, v, a


def rotation_vector_increment(dq, rotation_dofs) -> float:
    """The largest norm of the three-component groups ``dq[rotation_dofs]``: a nodal rotation vector's change [rad]."""
    return float(np.max(np.linalg.norm(dq[rotation_dofs].reshape(-1, 3), axis=1), initial=0.0))
