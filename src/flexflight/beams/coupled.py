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

from flexflight.errors import InputError, NotConvergedError
from flexflight.model import Model, Support
from flexflight.numerics import SimplifiedNewton, factorise, norm, on_unknowns
from flexflight.rotations import FORM_Q, FORM_T, FORM_TT, form_apply, form_matrix
from flexflight.beams.dbeam import rotation_vector_increment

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
    fe = model.substructure.structure
    if fe is not None:  # the host is a linear structure from an FE model: every member is a branch
        if host_members:
            raise InputError(model.source, f"members.{host_members[0].name}.formulation",
                             f"'i' or 's': with substructure.structure the host is the linear structure of "
                             f"{fe.source}", host_members[0].formulation)
        host_code = "modal"
        host_points = set(fe.structure.points)
        host_lines = set(fe.structure.lines)
    else:
        host_codes = sorted({m.formulation for m in host_members})
        if len(host_codes) > 1:
            raise InputError(model.source, "members.*.formulation",
                             "one host formulation in a mixed model ('d' or 'modal', not both)", host_codes)
        if not host_members:
            raise InputError(model.source, "members.*.formulation",
                             "a host of 'd' or 'modal' members in a model that mixes formulations",
                             sorted(set(codes)))
        host_code = host_codes[0]
        host_points = {m.start for m in host_members} | {m.end for m in host_members}
        host_lines = {m.name for m in host_members}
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
                       if (ld.kind.startswith("distributed") and ld.target in host_lines)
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
    #: (q, v, a) of the held dofs imposed from outside (the flight plugin's support); None: the model's
    prescribed_override = None

    def __init__(self, model: Model):
        from flexflight.beams.dbeam import DBeamSystem

        self.system = DBeamSystem(model.with_formulation("d"))
        self.mesh = self.system.mesh
        self.x0 = self.system.x0
        self.point_nodes = dict(self.mesh.point_nodes)
        self.n = self.system.n_dof
        self.free = self.system.free_dofs
        self.rotation_dofs = self.system.rotation_dofs

    @property
    def lines(self) -> dict:
        """Node indices of the host's members, name -> (n,), for drawing."""
        conn, em = self.mesh.connectivity, self.mesh.element_member
        return {m.name: np.concatenate([conn[em == i][:, :-1].ravel(), conn[em == i][-1:, -1]])
                for i, m in enumerate(self.system.model.members)}

    def linear_mass(self):
        """The linear mass matrix about the undeformed state, six dofs per node."""
        return self.system.linear_matrices()[0].toarray()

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

    def energy(self, q, v):
        return self.system.kinetic_energy(q, v) + self.system.strain_energy(q)

    def prescribed(self, t):
        if self.prescribed_override is not None:
            return self.prescribed_override
        return self.system.prescribed(t)

    @property
    def fixed(self):
        return self.system.fixed_dofs

    def mass_matrix(self, q):
        return self.system.mass_matrix(q).tocsc()[self.free][:, self.free]


class ModalHost:
    """Linear host reduced by Craig–Bampton onto its interface and support nodes.

    The host is a :class:`~flexflight.model.LinearStructure`: the model's ``modal`` members as
    linear d-beams (:func:`~flexflight.beams.substructure.beam_structure`) or the FE model of
    ``[substructure] structure`` (:func:`~flexflight.fe_io.read_structure`), whose interface points
    must then include every point a branch attaches at. Reduced state ``q = [boundary dofs (physical u, psi of
    every interface and support node, node by node), modal coordinates, static-correction coordinates]``;
    full displacements ``T q``. Loads are linear (undeformed directions, follower = dead;
    :func:`~flexflight.beams.substructure.structure_loads`).
    """

    code = "modal"
    linear = True
    prescribed_override = None

    def __init__(self, model: Model, interface_points):
        from flexflight.beams.dbeam import support_constraints
        from flexflight.beams.substructure import beam_structure, craig_bampton, structure_loads

        fe = model.substructure.structure
        if fe is not None:
            missing = [p for p in interface_points if p not in fe.interface]
            if missing:
                raise InputError(fe.source, "interface", f"the points where branches attach ({', '.join(missing)}) "
                                 "among the interface grids of the linear structure", list(fe.interface))
            structure = fe.structure
        else:
            structure = beam_structure(model)
        self.structure = structure
        self.x0 = np.asarray(structure.nodes, float)
        self.point_nodes = dict(structure.points)
        nodes = []
        for name in list(interface_points) + [s.point for s in model.supports]:
            node = self.point_nodes[name]
            if node not in nodes:
                nodes.append(node)
        bdofs = np.concatenate([NDOF * n + np.arange(NDOF) for n in nodes])
        f_load, f_grav = structure_loads(structure, model.loads, model.gravity)
        opts = model.substructure
        vectors = [f for f in (f_load, f_grav) if np.any(f)] if opts.load_vectors else []
        n_interior = structure.n_dof - len(bdofs)
        red = craig_bampton(structure.mass, structure.stiffness, bdofs, min(opts.modes, n_interior),
                            load_vectors=np.array(vectors).T if vectors else None)
        self.reduced = red
        self.n = red.M.shape[0]
        self.M, self.K = red.M, red.K
        self.f_load = red.T.T @ f_load
        self.f_grav = red.T.T @ f_grav
        self._full_to_reduced = {int(d): k for k, d in enumerate(red.boundary)}
        self.fixed, self.fixed_values, self._motions = support_constraints(model.supports, self.point_dofs)
        mask = np.ones(self.n, dtype=bool)
        mask[self.fixed] = False
        self.free = np.nonzero(mask)[0]
        self.rotation_dofs = None
        self._kfree = sp.csc_matrix(self.K[np.ix_(self.free, self.free)])
        self._kmax = np.abs(self.K).max()
        self._mfree = sp.csc_matrix(self.M[np.ix_(self.free, self.free)])

    @property
    def lines(self) -> dict:
        """Node indices of the host's lines (members), name -> (n,), for drawing."""
        return dict(self.structure.lines)

    def linear_mass(self) -> np.ndarray:
        """The full (unreduced) linear mass matrix, six dofs per node."""
        return self.structure.mass

    def point_dofs(self, name):
        full = NDOF * self.point_nodes[name] + np.arange(NDOF)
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
        floor = 1e3 * np.finfo(float).eps * self._kmax * max(np.abs(q).max(initial=0.0), 1.0)
        return r, self._kfree, -self.f_load[free], floor

    def node_positions(self, q):
        return self.x0 + (self.reduced.T @ q).reshape(-1, NDOF)[:, :3]

    def point_positions(self, q):
        pos = self.node_positions(q)
        return {name: pos[i] for name, i in self.point_nodes.items()}

    def dynamic_residual(self, q, v, a, t, lam):
        free = self.free
        fi = self.K @ q
        fe = lam * self.f_load + self.f_grav
        fin = self.M @ a
        scale = max(np.linalg.norm(fe[free]), np.linalg.norm(fi[free]), np.linalg.norm(fin[free]), 1e-300)
        return (fin + fi - fe)[free], scale

    def dynamic_matrix(self, q, v, a, t, lam, cq, cv):
        return self._kfree + cq * self._mfree

    def energy(self, q, v):
        return 0.5 * v @ self.M @ v + 0.5 * q @ self.K @ q

    def prescribed(self, t):
        from flexflight.beams.dbeam import prescribed_values

        if self.prescribed_override is not None:
            return self.prescribed_override
        return prescribed_values(self.fixed_values, self._motions, t)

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
        self.system = (IBeamSystem(spec.model) if spec.code == "i"
                       else SBeamSystem(spec.model, solver=spec.model.static.solver))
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
        self.system.drive_root(x0, c0, z3 if v0 is None else v0, z3 if w0 is None else w0)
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
            w = s.root_balance(x, 0.0, load_scale=lam, include_inertia=False)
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


# ------------------------------------------------------------------------------------------
# dynamics and linearisation (i-beam branches)


class _Dynamics:
    """Implicit mid-point rule for the coupled system (mixed into :class:`CoupledSystem`).

    State ``y = [q_host, v_host, x_branch...]`` (host displacements and velocities, branch
    intrinsic states). One step from t to t + h solves, for q_{n+1} (free host dofs) and the
    branch states x_{n+1},

    * host: f(q_m, v_m, (v_{n+1} - v_n)/h) = interface loads at the mid-point, with
      q_{n+1} = q_n + h v_m (the mid-point rule on the host's first-order form),
    * branch: E (x_{n+1} - x_n)/h = r(x_m) with the root pose at q_m and root velocities the
      mean of the interface node's velocities (in the root frame) at both ends,
    * interface load: the root node's balance at the mid-point minus its momentum rate
      M_root (X_{n+1} - X_n)/h.

    The Newton matrix is exact: host and branch blocks analytic, coupling columns by
    complex step; it is refactorised when the contraction rate degrades.
    """

    def _require_dynamics(self):
        bad = [b.interface for b in self.branches if b.code != "i"]
        if bad:
            raise InputError(self.model.source, "members.*.formulation",
                             "i-beam branches for the dynamics and modes of a mixed model "
                             "(s-beam branches are supported in statics)", "s")

    @property
    def n_state(self):
        return 2 * self.host.n + sum(b.n for b in self.branches)

    def split_state(self, y):
        nh = self.host.n
        q, v = y[:nh], y[nh: 2 * nh]
        xs, off = [], 2 * nh
        for b in self.branches:
            xs.append(y[off: off + b.n])
            off += b.n
        return q, v, xs

    def dynamic_state(self, z=None):
        """A dynamic state at rest from a static state ``z`` (default: the initial state)."""
        z = self.initial_state() if z is None else z
        qh, xs = self._parts(z)
        return np.concatenate([qh, np.zeros(self.host.n)] + list(xs))

    def _angular(self, psi, psidot):
        return psidot if self.host.linear else form_apply(FORM_T, psi, psidot)

    def _root_velocity(self, b, q, v):
        """Local root velocities X = [C0^T v, C0^T omega] of branch b from host (q, v); complex-safe."""
        _, c0 = b.pose(q)
        d = b.host_dofs
        w = self._angular(q[d[3:]], v[d[3:]])
        return np.concatenate([c0.T @ v[d[:3]], c0.T @ w])

    def _branch_eval(self, b, qn, vn, q1, v1, xn, x1, tm, h, lam, jacobian=False):
        """(g_b, generalised interface load, J_b) of the mid-point step; complex-safe without J."""
        s = b.system
        qm = 0.5 * (qn + q1)
        x0m, c0m = b.pose(qm)
        xr_n = self._root_velocity(b, qn, vn)
        xr_1 = self._root_velocity(b, q1, v1)
        xr_m = 0.5 * (xr_n + xr_1)
        s.drive_root(x0m, c0m, c0m @ xr_m[:3], c0m @ xr_m[3:])
        xm = 0.5 * (xn + x1)
        r, jac, nrr = s.rhs(xm, tm, load_scale=lam, jacobian=jacobian, root_row=True, dead_load_jacobian=False)
        g = s.E @ (x1 - xn) / h - r
        w = nrr - s.node_mass[s.root] @ (xr_1 - xr_n) / h
        wg = np.concatenate([c0m @ w[:3], c0m @ w[3:]])
        if not np.iscomplexobj(wg):
            b.last_interface_load = wg  # global force and moment on the host, at the mid-point
        return g, self.host.generalised(qm[b.host_dofs[3:]], wg), jac

    def _new_velocity(self, qn, vn, q1, v_fixed, h):
        """v_{n+1} from q_{n+1} by the mid-point rule (free dofs); the prescribed velocities on the fixed."""
        v1 = 2.0 * (q1 - qn) / h - vn
        v1[self.host.fixed] = v_fixed
        return v1

    def step(self, y, t, h, *, load_scale=1.0, tol=1e-9, max_iterations=25):
        """Advance the dynamic state ``y`` from t to t + h; returns (y_new, Newton iterations).

        Simplified Newton (:class:`~flexflight.numerics.SimplifiedNewton`) on :class:`_CoupledStep`, from
        the predictor q_{n+1} = q_n + h v_n, x_{n+1} = x_n; the iteration matrix is kept from step to step
        for the same step size and load scale, rebuilt at the start of a step after one that needed more
        than 3 iterations and within a step whenever an iteration reduces the residual by less than 10x;
        ``tol`` is relative to the step's force level at the first iterate."""
        self._require_dynamics()
        newton = self._step_newton
        newton.tol, newton.max_iterations = tol, max_iterations
        problem = _CoupledStep(self, y, t, h, load_scale)
        qn, vn, xns = problem.qn, problem.vn, problem.xns
        q1 = qn + h * vn
        q1[self.host.fixed] = problem.qf
        res = newton.solve(problem, np.concatenate([q1] + xns), key=(h, load_scale), raise_on_failure=False)
        if not res.converged:
            raise NotConvergedError(f"coupled time step at t = {t + h:.6g} s did not converge: residual "
                                    f"{res.history[-1]:.3e} after {res.iterations} iterations",
                                    iterations=res.iterations, residual=res.history[-1])
        q1, x1s = problem.split(res.x)
        v1 = self._new_velocity(qn, vn, q1, problem.vf, h)
        return np.concatenate([q1, v1] + x1s), res.iterations

    def _step_matrix(self, qn, vn, q1, v1, xns, x1s, jbs, tm, h, lam, fpos, offs):
        host = self.host
        qm, vm, acc = 0.5 * (qn + q1), 0.5 * (vn + v1), (v1 - vn) / h
        jh = sp.coo_matrix(0.5 * host.dynamic_matrix(qm, vm, acc, tm, lam, 4.0 / h ** 2, 2.0 / h))
        rows, cols, vals = [jh.row], [jh.col], [jh.data]
        for k, (b, xn, x1, jb) in enumerate(zip(self.branches, xns, x1s, jbs)):
            s = b.system
            boff = offs[k + 1]
            jbb = sp.coo_matrix(s.E / h - 0.5 * jb)
            rows.append(jbb.row + boff)
            cols.append(jbb.col + boff)
            vals.append(jbb.data)
            hp = fpos[b.host_dofs]
            hm = hp >= 0
            # interface columns (host dofs at n+1 move the root pose, velocities and momentum rate)
            for j in np.nonzero(hm)[0]:
                qc = q1.astype(complex)
                qc[b.host_dofs[j]] += 1j * _CSTEP
                vc = self._new_velocity(qn, vn, qc, v1[host.fixed], h)
                g, wgen, _ = self._branch_eval(b, qn, vn, qc, vc, xn, x1, tm, h, lam)
                dg, dw = g.imag / _CSTEP, wgen.imag / _CSTEP
                nz = np.nonzero(dg)[0]
                rows += [boff + nz, hp[hm]]
                cols += [np.full(len(nz), hp[j]), np.full(hm.sum(), hp[j])]
                vals += [dg[nz], -dw[hm]]
            # branch columns of the interface load (forces of the root's elements)
            # (the root balance at the mid-point: half its derivative wrt the forces at n+1)
            qm = 0.5 * (qn + q1)
            xr_m = 0.5 * (self._root_velocity(b, qn, vn) + self._root_velocity(b, q1, v1))
            x0m, c0m = b.pose(qm)
            s.drive_root(x0m, c0m, c0m @ xr_m[:3], c0m @ xr_m[3:])
            xm = 0.5 * (xn + x1)
            for c in b.wrench_cols:
                xc = xm.astype(complex)
                xc[c] += 0.5j * _CSTEP
                w = s.root_balance(xc, tm, load_scale=lam)
                dw = self.host.generalised(qm[b.host_dofs[3:]], np.concatenate([c0m @ w[:3], c0m @ w[3:]])).imag / _CSTEP
                rows.append(hp[hm])
                cols.append(np.full(hm.sum(), boff + c))
                vals.append(-dw[hm])
        n = offs[-1]
        return sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))

    # ------------------------------------------------------------------ linearisation
    def _branch_continuous(self, b, q, v, a, x, xdot, lam):
        """(E xdot - r, generalised interface load) of branch b, continuous form; complex-safe."""
        s = b.system
        x0, c0 = b.pose(q)
        xr = self._root_velocity(b, q, v)
        xr_dot = self._root_velocity(b, q, a)  # exact at rest (the terms dropped are quadratic in v)
        s.drive_root(x0, c0, c0 @ xr[:3], c0 @ xr[3:])
        r, _, nrr = s.rhs(x, 0.0, load_scale=lam, jacobian=False, root_row=True)
        g = s.E @ xdot - r
        w = nrr - s.node_mass[s.root] @ xr_dot
        wg = np.concatenate([c0 @ w[:3], c0 @ w[3:]])
        return g, self.host.generalised(q[b.host_dofs[3:]], wg)

    def linearize(self, y, lam: float = 1.0):
        """B dy/dt = A y about a state at rest ``y`` (dense), on [host free q, host free v, branch states].

        Host blocks from the host's own tangent and mass; branch blocks from the intrinsic
        Jacobian and E; coupling (root pose, root velocities, the root's momentum rate and
        the interface load) by complex step.
        """
        self._require_dynamics()
        host = self.host
        q, v, xs = self.split_state(y)
        free = host.free
        nf = len(free)
        nb = [b.n for b in self.branches]
        n = 2 * nf + sum(nb)
        a_mat = np.zeros((n, n))
        b_mat = np.zeros((n, n))
        zero = np.zeros_like(q)
        kmat = host.dynamic_matrix(q, zero, zero, 0.0, lam, 0.0, 0.0)
        kmat = kmat.toarray() if hasattr(kmat, "toarray") else np.asarray(kmat)
        mmat = host.mass_matrix(q)
        mmat = mmat.toarray() if hasattr(mmat, "toarray") else np.asarray(mmat)
        iq, iv = np.arange(nf), nf + np.arange(nf)
        b_mat[np.ix_(iq, iq)] = np.eye(nf)
        a_mat[np.ix_(iq, iv)] = np.eye(nf)
        b_mat[np.ix_(iv, iv)] = mmat
        a_mat[np.ix_(iv, iq)] = -kmat
        fpos = -np.ones(host.n, dtype=int)
        fpos[free] = np.arange(nf)
        off = 2 * nf
        for b, x in zip(self.branches, xs):
            s = b.system
            ib = off + np.arange(b.n)
            xd0 = np.zeros(b.n)
            _, jac = s.rhs(x, 0.0, load_scale=lam)
            b_mat[np.ix_(ib, ib)] = s.E.toarray()
            a_mat[np.ix_(ib, ib)] = jac.toarray()
            hp = fpos[b.host_dofs]
            hm = hp >= 0
            rows_h = iv[hp[hm]]
            for j in np.nonzero(hm)[0]:
                for kind in ("q", "v", "a"):
                    qc, vc, ac = q.astype(complex), v.astype(complex), zero.astype(complex)
                    {"q": qc, "v": vc, "a": ac}[kind][b.host_dofs[j]] += 1j * _CSTEP
                    g, wg = self._branch_continuous(b, qc, vc, ac, x, xd0, lam)
                    dg, dw = g.imag / _CSTEP, wg.imag / _CSTEP
                    col = {"q": iq, "v": iv, "a": iv}[kind][hp[j]]
                    if kind == "a":
                        b_mat[rows_h, col] -= dw[hm]
                    else:
                        a_mat[rows_h, col] += dw[hm]
                        a_mat[ib, col] -= dg
            for c in b.wrench_cols:
                xc = x.astype(complex)
                xc[c] += 1j * _CSTEP
                _, wg = self._branch_continuous(b, q, v, zero, xc, xd0, lam)
                a_mat[rows_h, off + c] += wg.imag[hm] / _CSTEP
            off += b.n
        return a_mat, b_mat

    def linear_modes(self, y, count: int = 10, lam: float = 1.0):
        """Natural modes of the coupled system about the state at rest ``y``.

        Returns (frequencies_hz, eigenvalues, vectors, n_rigid): the eigenvalues
        lambda = i omega of B y' = A y with positive imaginary part, ascending, and the
        number of (near-)zero eigenvalue pairs, reported first as 0 Hz (rigid-body modes
        of a free-free model).
        """
        import scipy.linalg as sla

        a_mat, b_mat = self.linearize(y, lam)
        ev, vec = sla.eig(a_mat, b_mat)
        ok = np.isfinite(ev)
        ev, vec = ev[ok], vec[:, ok]
        big = np.abs(ev).max(initial=1.0)
        zero = np.abs(ev) <= 1e-6 * max(big, 1.0) ** 0.5
        n_rigid = int(round(zero.sum() / 2))
        osc = (~zero) & (ev.imag > 1e-9 * np.abs(ev))
        order = np.argsort(np.abs(ev[osc]))
        lam_o = ev[osc][order]
        freqs = np.concatenate([np.zeros(n_rigid), np.abs(lam_o) / (2 * np.pi)])[:count]
        vecs = np.concatenate([vec[:, zero][:, :n_rigid], vec[:, osc][:, order]], axis=1)[:, :count]
        return freqs, np.concatenate([np.zeros(n_rigid), lam_o])[:count], vecs, n_rigid

    def energy(self, y):
        """Kinetic plus strain energy of host and branches (no load potential)."""
        q, v, xs = self.split_state(y)
        e = self.host.energy(q, v)
        for b, x in zip(self.branches, xs):
            s = b.system
            xr = self._root_velocity(b, q, v)
            e += s.energy(x) + 0.5 * xr @ s.node_mass[s.root] @ xr
        return float(e)

    def dynamic_point_positions(self, y) -> dict:
        q, _, xs = self.split_state(y)
        z = np.concatenate([q] + list(xs))
        return self.point_positions(z)



class _CoupledStep:
    """One coupled mid-point step (:meth:`_Dynamics.step`) as a Newton problem in
    u = [q_{n+1} (every host dof), x_{n+1} of each branch]: the residual [host rows on the free dofs
    with the branches' interface loads, each branch's step residual], relative to the step's force
    level (the host's residual scale, |E x_{n+1}|/h of each branch, |residual|, at the first iterate);
    the iteration matrix :meth:`_Dynamics._step_matrix` (SuperLU) updates the free host dofs and the
    branch states."""

    def __init__(self, system, y, t, h, load_scale):
        host = system.host
        self.system, self.host, self.h, self.tm, self.lam = system, host, h, t + 0.5 * h, load_scale
        self.qn, self.vn, self.xns = system.split_state(y)
        self.xns = [np.array(x, float) for x in self.xns]
        self.qf, self.vf, _ = host.prescribed(t + h)
        free = host.free
        nhf = len(free)
        self.offs = np.concatenate([[0], np.cumsum([nhf] + [b.n for b in system.branches])])
        self.fpos = -np.ones(host.n, dtype=int)
        self.fpos[free] = np.arange(nhf)
        nh = host.n
        self.slices = [slice(nh + self.offs[k + 1] - nhf, nh + self.offs[k + 2] - nhf)
                       for k in range(len(system.branches))]
        self.unknowns = np.concatenate([free, np.arange(nh, nh + self.offs[-1] - nhf)])
        self.scale = None

    def split(self, u):
        """(q_{n+1}, [x_{n+1} of each branch]) from u."""
        return u[: self.host.n], [u[sl] for sl in self.slices]

    def residual(self, u):
        system, host, h, tm, lam = self.system, self.host, self.h, self.tm, self.lam
        qn, vn = self.qn, self.vn
        q1, x1s = self.split(u)
        v1 = system._new_velocity(qn, vn, q1, self.vf, h)
        r_h, scale_h = host.dynamic_residual(0.5 * (qn + q1), 0.5 * (vn + v1), (v1 - vn) / h, tm, lam)
        r_h = np.array(r_h, float)
        parts = []
        for b, xn, x1 in zip(system.branches, self.xns, x1s):
            g, wgen, _ = system._branch_eval(b, qn, vn, q1, v1, xn, x1, tm, h, lam)
            hp = self.fpos[b.host_dofs]
            r_h[hp[hp >= 0]] -= wgen.real[hp >= 0]
            parts.append(g.real)
        res = np.concatenate([r_h] + parts)
        rnorm = norm(res)
        if self.scale is None:
            levels = [norm(b.system.E @ x1) / h for b, x1 in zip(system.branches, x1s)]
            self.scale = max(scale_h, *levels, rnorm, 1e-300)
        return res, rnorm / self.scale

    def factorise(self, u, res):
        system, h, tm, lam = self.system, self.h, self.tm, self.lam
        qn, vn = self.qn, self.vn
        q1, x1s = self.split(u)
        v1 = system._new_velocity(qn, vn, q1, self.vf, h)
        jbs = [system._branch_eval(b, qn, vn, q1, v1, xn, x1, tm, h, lam, jacobian=True)[2]
               for b, xn, x1 in zip(system.branches, self.xns, x1s)]
        lu = factorise(system._step_matrix(qn, vn, q1, v1, self.xns, x1s, jbs, tm, h, lam, self.fpos, self.offs))
        return on_unknowns(lu, self.unknowns)


class CoupledSystem(_Dynamics):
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
            #: a static Newton update is capped at this largest rotation-vector change of a host node [rad]
            self.default_max_rotation_increment = 1.0
        # position of every unknown in the free list
        self._free_pos = -np.ones(self.n_dof, dtype=int)
        self._free_pos[self.free_dofs] = np.arange(len(self.free_dofs))
        #: the dynamic step's Newton solver (its iteration matrix kept from step to step; :meth:`step`)
        self._step_newton = SimplifiedNewton(contraction=0.1, refresh_iterations=3)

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
    def rotation_increment(self, z, dz) -> float:
        """The largest change of a d-beam host's nodal rotation vector [rad] in the update ``dz`` (0 for a modal host)."""
        rot = getattr(self, "rotation_dofs", None)
        return 0.0 if rot is None else rotation_vector_increment(dz, rot)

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
