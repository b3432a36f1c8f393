r"""Mixed models: a host structure carrying geometrically-nonlinear branches (paper section III).

A model whose members name different formulations is split into

* the **host**: the members with formulation ``d`` (geometrically-exact displacement-based
  beams) or ``modal`` (linear d-beams reduced by Craig–Bampton, the paper's section III.B),
  which hold the model's supports -- a fuselage and tail;
* **branches**: each connected group of ``i`` (intrinsic) or ``s`` (strain-based) members,
  attached to the host at exactly one point, its interface -- a wing.

The coupled equations are the paper's Eq. (35): the host's equations at its interior
nodes, the host's equations at the interface nodes with the branch's root load added, and
the branch's own equations, whose root moves with the host's interface node (same
displacement, rotation and velocity). A branch root's frame is the host node's rotation
applied to the branch's reference root frame; the load a branch puts on the host is the
momentum balance of the branch's root node (i-beams: its elements' end forces, loads and
inertia) or, for s-beams in statics, the resultant of the branch's loads about the
interface (the reaction its virtual work gives). A ``modal`` host is linear: it sees these
loads as forces and moments in the global axes.

Everything is solved monolithically: one Newton iteration updates host and branches
together, with the coupling blocks of the Jacobian taken by complex-step
differentiation over the six interface dofs (exact to round-off). The state vector is
``z = [host state, branch 1 state, ...]``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.sparse as sp

from flexflight.errors import InputError
from flexflight.model import Model, Support
from flexflight.rotations import FORM_Q, FORM_T, FORM_TT, form_apply, form_matrix

NDOF = 6
HOST_CODES = ("d", "modal")
BRANCH_CODES = ("i", "s")
_CSTEP = 1e-30


@dataclasses.dataclass(frozen=True)
class BranchSpec:
    """One branch: its own one-support model (clamped at ``interface``) and formulation."""

    interface: str
    model: Model
    code: str


def partition(model: Model):
    """Split a mixed model into (host model, host code, [BranchSpec]); errors name the key."""
    codes = [m.formulation for m in model.members]
    host_members = [m for m in model.members if m.formulation in HOST_CODES]
    host_codes = sorted({m.formulation for m in host_members})
    if len(host_codes) > 1:
        raise InputError(model.source, "members.*.formulation",
                         "one host formulation in a mixed model ('d' or 'modal', not both)", host_codes)
    if not host_members:
        raise InputError(model.source, "members.*.formulation",
                         "a host of 'd' or 'modal' members in a model that mixes formulations", sorted(set(codes)))
    host_code = host_codes[0]
    host_points = {m.start for m in host_members} | {m.end for m in host_members}
    for sup in model.supports:
        if sup.point not in host_points:
            raise InputError(model.source, f"supports.{sup.name}.point",
                             "a point on a host ('d' or 'modal') member: branches are held by the host",
                             sup.point)
    # connected groups of branch members, joined at non-host points
    branch_members = [m for m in model.members if m.formulation in BRANCH_CODES]
    parent = {}

    def find(a):
        while parent.setdefault(a, a) != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for m in branch_members:
        ends = [p for p in (m.start, m.end) if p not in host_points]
        parent.setdefault(("member", m.name), ("member", m.name))
        for p in ends:
            ra, rb = find(("member", m.name)), find(("point", p))
            parent[ra] = rb
    groups = {}
    for m in branch_members:
        groups.setdefault(find(("member", m.name)), []).append(m)
    specs = []
    member_names_host = {m.name for m in host_members}
    for members in groups.values():
        pts = {m.start for m in members} | {m.end for m in members}
        ifaces = sorted(pts & host_points)
        label = f"members.{members[0].name}"
        if len(ifaces) != 1:
            raise InputError(model.source, label,
                             "a branch of 'i'/'s' members attached to the host at exactly one point",
                             ifaces or "no host point")
        fcodes = sorted({m.formulation for m in members})
        if len(fcodes) != 1:
            raise InputError(model.source, f"{label}.formulation",
                             "one formulation within a connected branch of 'i'/'s' members", fcodes)
        names = {m.name for m in members}
        iface = ifaces[0]
        loads = tuple(ld for ld in model.loads
                      if (ld.kind.startswith("distributed") and ld.target in names)
                      or (ld.kind.startswith("point") and ld.target in pts and ld.target != iface))
        sub = dataclasses.replace(
            model,
            points={p: model.points[p] for p in model.points if p in pts},
            sections={s: model.sections[s] for s in {m.section for m in members}},
            members=tuple(members),
            supports=(Support(name=f"interface_{iface}", point=iface, kind="clamped"),),
            loads=loads,
        )
        specs.append(BranchSpec(interface=iface, model=sub, code=fcodes[0]))
    host_loads = tuple(ld for ld in model.loads
                       if (ld.kind.startswith("distributed") and ld.target in member_names_host)
                       or (ld.kind.startswith("point") and ld.target in host_points))
    host_model = dataclasses.replace(
        model,
        points={p: model.points[p] for p in model.points if p in host_points},
        sections={s: model.sections[s] for s in {m.section for m in host_members}},
        members=tuple(host_members),
        loads=host_loads,
    )
    return host_model, host_code, specs


# ------------------------------------------------------------------------------------------
# hosts


class DHost:
    """Geometrically-exact d-beam host: state = nodal (u, psi), generalised moment T^T m."""

    code = "d"
    linear = False

    def __init__(self, model: Model):
        from flexflight.beams.dbeam import DBeamSystem

        self.system = DBeamSystem(model.with_formulation("d"))
        self.mesh = self.system.mesh
        self.n = self.system.n_dof
        self.free = self.system.free_dofs
        self.rotation_dofs = self.system.rotation_dofs

    def point_dofs(self, name):
        return NDOF * self.mesh.point_nodes[name] + np.arange(NDOF)

    def generalised(self, psi, wrench):
        """Generalised host forces of a global force and moment at a node with rotation vector psi."""
        return np.concatenate([wrench[:3], form_apply(FORM_TT, psi, wrench[3:])])

    def initial_state(self):
        return self.system.initial_state()

    def static(self, q, lam):
        return self.system.static_residual(q, lam)

    def node_positions(self, q):
        return self.system.node_positions(q)

    def point_positions(self, q):
        return self.system.point_positions(q)

    # dynamics (second order): f_in + f_int - f_ext on the free dofs
    def dynamic_residual(self, q, v, a, t, lam):
        return self.system.dynamic_residual(q, v, a, t, lam)

    def dynamic_matrix(self, q, v, a, t, lam, cq, cv):
        return self.system.dynamic_matrix(q, v, a, t, lam, cq, cv)

    def prescribed(self, t):
        return self.system.prescribed(t)

    @property
    def fixed(self):
        return self.system.fixed_dofs

    def mass_matrix(self, q):
        return self.system.mass_matrix(q).tocsc()[self.free][:, self.free]


class ModalHost:
    """Linear d-beam host reduced by Craig–Bampton onto its interface and support nodes.

    Reduced state ``q = [boundary dofs (physical u, psi of every interface and support
    node, node by node), modal coordinates, static-correction coordinates]``; full
    displacements ``T q``. Loads are linear (undeformed directions, follower = dead).
    """

    code = "modal"
    linear = True

    def __init__(self, model: Model, interface_points):
        from flexflight.analysis.substructure import craig_bampton
        from flexflight.beams.dbeam import DBeamSystem

        free_model = dataclasses.replace(model.with_formulation("d"), supports=())
        dsys = DBeamSystem(free_model)
        self.dsystem = dsys
        self.mesh = dsys.mesh
        mmat, kmat = dsys.linear_matrices()
        nodes = []
        for name in list(interface_points) + [s.point for s in model.supports]:
            node = self.mesh.point_nodes[name]
            if node not in nodes:
                nodes.append(node)
        bdofs = np.concatenate([NDOF * n + np.arange(NDOF) for n in nodes])
        zero = np.zeros(dsys.n_dof)
        f_total = dsys.external(zero, tangent=False, load_scale=1.0)[0]
        f_grav = dsys.external(zero, tangent=False, load_scale=0.0)[0]
        f_load = f_total - f_grav
        opts = model.substructure
        vectors = [f for f in (f_load, f_grav) if np.any(f)] if opts.load_vectors else []
        n_interior = dsys.n_dof - len(bdofs)
        kk = kmat.toarray()
        red = craig_bampton(mmat, 0.5 * (kk + kk.T), bdofs, min(opts.modes, n_interior),
                            load_vectors=np.array(vectors).T if vectors else None)
        self.reduced = red
        self.n = red.M.shape[0]
        self.M, self.K = red.M, red.K
        self.f_load = red.T.T @ f_load
        self.f_grav = red.T.T @ f_grav
        self._full_to_reduced = {int(d): k for k, d in enumerate(red.boundary)}
        fixed, values, motions = [], [], []
        for sup in model.supports:
            idx = self.point_dofs(sup.point)
            if sup.kind == "pinned":
                idx = idx[:3]
                val = np.zeros(3)
            elif sup.kind == "clamped":
                val = np.zeros(6)
            else:
                val = np.concatenate([sup.displacement, sup.rotation])
            fixed.append(idx)
            values.append(val)
            motions.append((idx, sup.motion if sup.kind == "prescribed" else None))
        self.fixed = np.concatenate(fixed) if fixed else np.zeros(0, dtype=int)
        self.fixed_values = np.concatenate(values) if values else np.zeros(0)
        self._motions = motions
        mask = np.ones(self.n, dtype=bool)
        mask[self.fixed] = False
        self.free = np.nonzero(mask)[0]
        self.rotation_dofs = None
        self._kfree = sp.csc_matrix(self.K[np.ix_(self.free, self.free)])
        self._mfree = sp.csc_matrix(self.M[np.ix_(self.free, self.free)])

    def point_dofs(self, name):
        full = NDOF * self.mesh.point_nodes[name] + np.arange(NDOF)
        return np.array([self._full_to_reduced[int(d)] for d in full])

    def generalised(self, psi, wrench):
        return wrench

    def initial_state(self):
        q = np.zeros(self.n)
        q[self.fixed] = self.fixed_values
        return q

    def static(self, q, lam):
        free = self.free
        r = (self.K @ q - lam * self.f_load - self.f_grav)[free]
        floor = 1e3 * np.finfo(float).eps * np.abs(self.K).max() * max(np.abs(q).max(initial=0.0), 1.0)
        return r, self._kfree, -self.f_load[free], floor

    def node_positions(self, q):
        return self.dsystem.x0 + (self.reduced.T @ q).reshape(-1, NDOF)[:, :3]

    def point_positions(self, q):
        pos = self.node_positions(q)
        return {name: pos[i] for name, i in self.mesh.point_nodes.items()}

    def dynamic_residual(self, q, v, a, t, lam):
        free = self.free
        fi = self.K @ q
        fe = lam * self.f_load + self.f_grav
        fin = self.M @ a
        scale = max(np.linalg.norm(fe[free]), np.linalg.norm(fi[free]), np.linalg.norm(fin[free]), 1e-300)
        return (fin + fi - fe)[free], scale

    def dynamic_matrix(self, q, v, a, t, lam, cq, cv):
        return self._kfree + cq * self._mfree

    def prescribed(self, t):
        q = self.fixed_values.copy()
        v = np.zeros_like(q)
        a = np.zeros_like(q)
        pos = 0
        for idx, motion in self._motions:
            k = len(idx)
            if motion is not None:
                d, dd, ddd, r, rd, rdd = motion.evaluate(t)
                q[pos:pos + k] += np.concatenate([d, r])[:k]
                v[pos:pos + k] = np.concatenate([dd, rd])[:k]
                a[pos:pos + k] = np.concatenate([ddd, rdd])[:k]
            pos += k
        return q, v, a

    def mass_matrix(self, q):
        return self._mfree


# ------------------------------------------------------------------------------------------
# branches


class Branch:
    """A branch system (i- or s-beams) driven by its host's interface node."""

    def __init__(self, spec: BranchSpec, host, offset: int):
        from flexflight.beams.ibeam import IBeamSystem
        from flexflight.beams.sbeam import SBeamSystem

        self.spec = spec
        self.code = spec.code
        self.interface = spec.interface
        self.system = IBeamSystem(spec.model) if spec.code == "i" else SBeamSystem(spec.model)
        sysb = self.system
        self.lam0 = sysb.node_frame0[sysb.root]
        self.x_ref = sysb.x0[sysb.root]
        self.host_dofs = host.point_dofs(spec.interface)
        self.offset = offset
        self.n = sysb.n_state if spec.code == "i" else sysb.n_dof
        self.static_free = sysb.free_dofs
        self.depends_on_pose = bool(sysb.has_dead)
        if spec.code == "i":
            conn = sysb.connectivity
            adjacent = np.nonzero((conn[:, 0] == sysb.root) | (conn[:, 1] == sysb.root))[0]
            # state columns the root balance depends on (forces of the root's elements)
            self.wrench_cols = (sysb.n_v + NDOF * adjacent[:, None] + np.arange(NDOF)).ravel()
        else:
            self.wrench_cols = sysb.free_dofs

    def pose(self, qh):
        """Root position and frame from the host state (complex-safe)."""
        u, psi = qh[self.host_dofs[:3]], qh[self.host_dofs[3:]]
        return self.x_ref + u, form_matrix(FORM_Q, psi) @ self.lam0

    def set_pose(self, qh, v0=None, w0=None):
        x0, c0 = self.pose(qh)
        z3 = np.zeros(3)
        self.system.root_override = (x0, c0, z3 if v0 is None else v0, z3 if w0 is None else w0)
        return x0, c0

    def static_rows(self, x, lam):
        """The branch's static equations (complex-safe, no Jacobian), on its static unknowns."""
        s = self.system
        if self.code == "i":
            x = x.copy()
            x[: s.n_v] = 0.0
            r, _ = s.rhs(x, 0.0, jacobian=False, include_inertia=False, load_scale=lam)
            return -r[: s.n_v]
        q = s._coarse(s.generalized_loads(s._fine(x), 1.0))
        return (s.K_s @ x)[s.free_dofs] - lam * q[s.free_dofs]

    def static_wrench(self, x, lam):
        """Global force and moment the branch puts on its interface, about the interface point."""
        s = self.system
        x0, c0, _, _ = s.root_motion(0.0)
        if self.code == "i":
            x = x.copy()
            x[: s.n_v] = 0.0
            _, _, w = s.rhs(x, 0.0, jacobian=False, include_inertia=False, load_scale=lam, root_row=True)
            return np.concatenate([c0 @ w[:3], c0 @ w[3:]])
        eps = s._fine(x)
        frames, pos = s.kinematics_from_strains(eps, c0, x0)
        f, m = s._nodal_loads(frames, lam)
        arm = pos - x0
        mom = m + np.cross(arm, f)
        return np.concatenate([f.sum(axis=-2), mom.sum(axis=-2)], axis=-1)

    def static_wrench_jacobian(self, x, lam):
        """d(static wrench)/d(x) over ``wrench_cols`` (6 x len(cols)), by complex step."""
        s = self.system
        cols = self.wrench_cols
        out = np.zeros((6, len(cols)))
        if self.code == "s":
            x0, c0, _, _ = s.root_motion(0.0)
            batch = np.repeat(x.reshape(1, -1).astype(complex), len(cols), axis=0)
            batch[np.arange(len(cols)), cols] += 1j * _CSTEP
            eps = s._fine(batch)
            frames, pos = s.kinematics_from_strains(eps, c0, x0)
            f, m = s._nodal_loads(frames, lam)
            mom = m + np.cross(pos - x0, f)
            w = np.concatenate([f.sum(axis=-2), mom.sum(axis=-2)], axis=-1)
            return (w.imag / _CSTEP).T
        for k, c in enumerate(cols):
            xc = x.astype(complex)
            xc[c] += 1j * _CSTEP
            out[:, k] = self.static_wrench(xc, lam).imag / _CSTEP
        return out


# ------------------------------------------------------------------------------------------


class CoupledSystem:
    """A discretised mixed model: host plus branches, solved monolithically.

    Analysis hooks: ``static_residual`` (for :func:`flexflight.analysis.static.solve_static`),
    ``point_positions``, ``node_positions``.
    """

    def __init__(self, model: Model):
        self.model = model
        host_model, host_code, specs = partition(model)
        self.host_model = host_model
        interfaces = sorted({s.interface for s in specs})
        self.host = DHost(host_model) if host_code == "d" else ModalHost(host_model, interfaces)
        offset = self.host.n
        self.branches = []
        for spec in specs:
            b = Branch(spec, self.host, offset)
            self.branches.append(b)
            offset += b.n
        self.n_dof = offset
        free = [self.host.free] + [b.offset + b.static_free for b in self.branches]
        self.free_dofs = np.concatenate(free)
        if self.host.rotation_dofs is not None:
            self.rotation_dofs = self.host.rotation_dofs
        # position of every unknown in the free list
        self._free_pos = -np.ones(self.n_dof, dtype=int)
        self._free_pos[self.free_dofs] = np.arange(len(self.free_dofs))
        self.formulation_codes = (host_code,) + tuple(sorted({b.code for b in self.branches}))

    # ------------------------------------------------------------------ state helpers
    def initial_state(self):
        z = np.zeros(self.n_dof)
        z[: self.host.n] = self.host.initial_state()
        for b in self.branches:
            z[b.offset: b.offset + b.n] = b.system.initial_state()
        return z

    def _parts(self, z):
        return z[: self.host.n], [z[b.offset: b.offset + b.n] for b in self.branches]

    # ------------------------------------------------------------------ statics
    def static_residual(self, z, lam: float):
        """Coupled static residual on the free unknowns, Jacobian, d r / d lam and round-off floor."""
        qh, xs = self._parts(z)
        host = self.host
        r_h, j_h, dr_h, floor = host.static(qh, lam)
        r_h = np.array(r_h, dtype=float)
        dr_h = np.array(dr_h, dtype=float)
        nfree = len(self.free_dofs)
        fpos = self._free_pos
        rows, cols, vals = [], [], []
        jh = sp.coo_matrix(j_h)
        rows.append(jh.row)
        cols.append(jh.col)
        vals.append(jh.data)
        res_parts, dr_parts = [r_h], [dr_h]
        for b, xb in zip(self.branches, xs):
            b.set_pose(qh)
            r_b, j_b, dr_b, fl_b = b.system.static_residual(xb, lam)
            floor = max(floor, fl_b)
            jb = sp.coo_matrix(j_b)
            boff = fpos[b.offset + b.static_free[0]]
            rows.append(jb.row + boff)
            cols.append(jb.col + boff)
            vals.append(jb.data)
            psi = qh[b.host_dofs[3:]]
            w = b.static_wrench(xb, lam)
            wgen = host.generalised(psi, w)
            hpos = fpos[b.host_dofs]  # host free positions of the interface dofs (-1: held)
            hmask = hpos >= 0
            r_h[hpos[hmask]] -= wgen[hmask]
            # d r / d lam of the wrench (affine in lam)
            w1 = host.generalised(psi, b.static_wrench(xb, 1.0))
            w0 = host.generalised(psi, b.static_wrench(xb, 0.0))
            dr_h[hpos[hmask]] -= (w1 - w0)[hmask]
            # host rows, branch columns
            dw = np.array([host.generalised(psi, col) for col in b.static_wrench_jacobian(xb, lam).T]).T
            cpos = fpos[b.offset + b.wrench_cols]
            rr, cc = np.meshgrid(hpos[hmask], cpos, indexing="ij")
            rows.append(rr.ravel())
            cols.append(cc.ravel())
            vals.append(-dw[hmask].ravel())
            # interface columns: the wrench (rotates with the node) and, with dead loads, the branch rows
            hcols = np.nonzero(hmask)[0]
            for k in hcols:
                qc = qh.astype(complex)
                qc[b.host_dofs[k]] += 1j * _CSTEP
                b.set_pose(qc)
                wc = host.generalised(qc[b.host_dofs[3:]], b.static_wrench(xb, lam)).imag / _CSTEP
                rows.append(hpos[hmask])
                cols.append(np.full(hmask.sum(), hpos[k]))
                vals.append(-wc[hmask])
                if b.depends_on_pose:
                    rc = b.static_rows(xb, lam).imag / _CSTEP
                    nz = np.nonzero(rc)[0]
                    rows.append(boff + nz)
                    cols.append(np.full(len(nz), hpos[k]))
                    vals.append(rc[nz])
            b.set_pose(qh)
            res_parts.append(np.asarray(r_b, float))
            dr_parts.append(np.asarray(dr_b, float))
        res = np.concatenate(res_parts)
        dr = np.concatenate(dr_parts)
        jac = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                            shape=(nfree, nfree))
        return res, jac, dr, floor

    # ------------------------------------------------------------------ outputs
    def point_positions(self, z) -> dict:
        qh, xs = self._parts(z)
        out = dict(self.host.point_positions(qh))
        for b, xb in zip(self.branches, xs):
            b.set_pose(qh)
            for name, p in b.system.point_positions(xb).items():
                out.setdefault(name, p)
        return out

    def member_node_positions(self, z) -> dict:
        """Node positions of every part, {'host': (n, 3), 'branch <interface> <k>': (n, 3)}, for plots."""
        qh, xs = self._parts(z)
        out = {"host": self.host.node_positions(qh)}
        for k, (b, xb) in enumerate(zip(self.branches, xs)):
            b.set_pose(qh)
            out[f"branch{k}"] = b.system.node_positions(xb)
        return out
