r"""The flexible fuselage and tail in flight: a linear Craig–Bampton model riding on the aircraft.

The fuselage and tail (``[fuselage]`` of ``aircraft.toml``: a beam model clamped at the wing
root) are linear d-beams about their undeformed state, reduced by Craig–Bampton onto the
clamped node (paper section III.B; :func:`flexflight.analysis.substructure.craig_bampton`)
with ``modes`` fixed-interface modes, plus static corrections for the six rigid-body
inertia loads and for a uniform lift on each tail surface (their quasi-static response is
then exact whatever the number of modes). The interior block is re-diagonalised, so the
coordinates :math:`\eta` are mass-normalised modes of frequency :math:`\Omega_j`.

With the clamped node moving with the body, the interior obeys (body axes, small
deformation; the Coriolis and centrifugal terms of the elastic motion are left out):

.. math::

    \ddot\eta + 2\zeta\Omega\dot\eta + \Omega^2\eta
      = \Phi^T G\,L(\eta, \dot\eta) - L_b\,(\hat a_b - \hat g),

with :math:`L_b = \Phi^T M T_b` the coupling of the modes to the boundary's rigid-body
motion :math:`T_b` (for one clamped node the constraint modes are its rigid-body modes),
:math:`\hat a_b` the clamped node's inertial acceleration (translation, rotation),
:math:`\hat g = (g, 0)`, and :math:`L` the strip loads of the tail surfaces. Each strip
rides rigidly on its nearest structural node (displacement :math:`u + \theta\times r`,
rotation :math:`\theta`): a surface modelled in the beam model bends with it, a surface
that is not rides on the node it is attached to. :math:`G` transfers the strip loads to
those nodes; its transpose gives the strips' motion.

The tail's strip loads are evaluated on the deformed tail (quasi-steady, as JSBSim's
tables are), with our gust field; JSBSim receives their difference from the rigid tail's
loads without the gust, which its tables already apply. The deformation is small, so the
fuselage's masses stay at their undeformed positions in JSBSim (docs/flight.md).

Each structural step is one implicit mid-point step of the modal equations, the tail's
loads evaluated at the mid-point and solved by simplified Newton with a finite-difference
Jacobian of the modal aerodynamic force (all its columns in one batched strip evaluation),
rebuilt every ``JACOBIAN_AGE`` steps or when Newton slows.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from flexflight.analysis.substructure import craig_bampton
from flexflight.beams.dbeam import DBeamSystem
from flexflight.errors import NotConvergedError
from flexflight.flight.aircraft import Aircraft, RigidAero
from flexflight.rotations import cross, skew


class ModalFuselage:
    """The aircraft's ``[fuselage]`` model, Craig–Bampton reduced, carrying the tail surfaces' strips."""

    #: steps a Newton matrix serves before it is rebuilt (sooner when Newton needs over 3 iterations)
    JACOBIAN_AGE = 40

    def __init__(self, aircraft: Aircraft, density: float, *, gust=None):
        spec = aircraft.fuselage
        self.spec, self.ref, self.gust = spec, aircraft.reference_point, gust
        system = DBeamSystem(dataclasses.replace(spec.model, supports=()))  # free-free: the boundary is ours
        mmat, kmat = (a.toarray() for a in system.linear_matrices())
        kmat = 0.5 * (kmat + kmat.T)
        self.x0 = x0 = system.x0
        self.point_nodes = dict(system.mesh.point_nodes)
        self.node = node = self.point_nodes[spec.attach]
        self.attach = x0[node]
        self.connectivity = system.mesh.connectivity
        self.member_nodes = {}
        for im, member in enumerate(spec.model.members):
            conn = system.mesh.connectivity[system.mesh.element_member == im]
            self.member_nodes[member.name] = np.concatenate([conn[:, 0], conn[-1:, -1]])
        n_dof = system.n_dof
        boundary = 6 * node + np.arange(6)
        # the rigid-body fields of the clamped node: u = t + theta x (x - x_a), rotation theta
        rigid = np.zeros((n_dof, 6))
        for i in range(len(x0)):
            rigid[6 * i: 6 * i + 3, :3] = np.eye(3)
            rigid[6 * i: 6 * i + 3, 3:] = -skew(x0[i] - self.attach)
            rigid[6 * i + 3: 6 * i + 6, 3:] = np.eye(3)
        # the tail surfaces' strips on their nearest nodes
        self.tail = RigidAero(aircraft, density, include_wings=False)
        pts = np.concatenate([pos for _, _, pos in self.tail.parts])
        self.n_strips = ns = len(pts)
        self.strip_node = near = np.argmin(np.linalg.norm(pts[:, None, :] - x0[None, :, :], axis=2), axis=1)
        transfer = np.zeros((n_dof, 6 * ns))
        for s in range(ns):
            k = near[s]
            transfer[6 * k: 6 * k + 3, 6 * s: 6 * s + 3] = np.eye(3)
            transfer[6 * k + 3: 6 * k + 6, 6 * s: 6 * s + 3] = skew(pts[s] - x0[k])
            transfer[6 * k + 3: 6 * k + 6, 6 * s + 3: 6 * s + 6] = np.eye(3)
        lift = []  # a uniform lift on each surface half (each strip set of the tail)
        start = 0
        for st, frames, pos in self.tail.parts:
            normal = np.einsum("nij,nj->ni", frames, st.n) * st.width[:, None]
            for group in np.unique(st.strip_surface):
                col = np.zeros((ns, 6))
                sel = start + np.nonzero(st.strip_surface == group)[0]
                col[sel, :3] = normal[sel - start]
                lift.append(transfer @ col.ravel())
            start += len(pos)
        red = craig_bampton(mmat, kmat, boundary, spec.modes,
                            load_vectors=np.column_stack([mmat @ rigid] + lift))
        t_b, t_e = red.T[:, :6], red.T[:, 6:]
        lam, vec = np.linalg.eigh(t_e.T @ kmat @ t_e)  # t_e is mass-orthonormal: a standard eigenproblem
        order = np.argsort(lam)
        self.phi = t_e @ vec[:, order]
        self.omega = np.sqrt(np.clip(lam[order], 0.0, None))
        self.frequencies_hz = self.omega / (2 * np.pi)
        self.n_fixed_interface_modes = spec.modes
        self.coupling = self.phi.T @ mmat @ t_b  # L_b (m, 6)
        self.boundary_modes = t_b  # = the rigid-body fields (one clamped node)
        self.rigid_fields = rigid
        self.mass_matrix, self.stiffness_matrix = mmat, kmat
        self.strip_modes = transfer.T @ self.phi  # (6 ns, m): strip (u, theta) per modal coordinate
        self.damping = 2.0 * spec.damping_ratio * self.omega
        m = len(self.omega)
        self.eta, self.eta_dot = np.zeros(m), np.zeros(m)
        self._kin = None
        self._newton, self._newton_age = None, 0  # (inverse Newton matrix, its dt), steps it has served
        self.controls = {}

    # ------------------------------------------------------------------ the pieces
    @property
    def n_modes(self) -> int:
        return len(self.omega)

    def _deformation(self, eta, eta_dot):
        """Per tail part, the strips' (u, theta, u-dot, theta-dot), (..., na, 12), for modal states (..., m)."""
        d = np.einsum("sm,...m->...s", self.strip_modes, eta).reshape(eta.shape[:-1] + (-1, 6))
        v = np.einsum("sm,...m->...s", self.strip_modes, eta_dot).reshape(eta.shape[:-1] + (-1, 6))
        full = np.concatenate([d, v], axis=-1)
        out, start = [], 0
        for _, _, pos in self.tail.parts:
            out.append(full[..., start: start + len(pos), :])
            start += len(pos)
        return out

    def set_kinematics(self, v_ref, omega, wind, gravity, accel_ref, alpha):
        """The body motion over the coming step (structural axes): the reference point's velocity, the
        angular velocity, the air velocity, gravity, the reference point's inertial acceleration and
        the angular acceleration."""
        a_b = accel_ref + cross(alpha, self.attach - self.ref) + cross(omega, cross(omega, self.attach - self.ref))
        self._kin = (v_ref, omega, wind, np.concatenate([a_b - gravity, alpha]))

    def _strip_loads(self, eta, eta_dot, t, gust_on=None):
        v_ref, omega, wind, _ = self._kin
        return self.tail.strip_loads(v_ref, omega, wind, self.controls, gust=self.gust, t=t,
                                     deformation=self._deformation(eta, eta_dot), gust_on=gust_on)

    def modal_force(self, eta, eta_dot, t):
        """Right-hand side Φᵀ G L(η, η̇) - L_b (â_b - ĝ) at the current kinematics; states (..., m)."""
        loads = self._strip_loads(eta, eta_dot, t)
        vec = np.concatenate([np.concatenate([f, m], axis=-1) for f, m, _ in loads], axis=-2)
        vec = vec.reshape(vec.shape[:-2] + (-1,))
        return np.einsum("sm,...s->...m", self.strip_modes, vec) - self.coupling @ self._kin[3]

    def _force_and_jacobians(self, eta, eta_dot, t):
        """The modal force and its finite-difference Jacobians in η and η̇, in one batched evaluation."""
        m = self.n_modes
        he = 1e-6 * np.maximum(1.0, np.abs(eta))
        hv = 1e-6 * np.maximum(1.0, np.abs(eta_dot))
        e = np.concatenate([eta[None], eta + np.diag(he), np.broadcast_to(eta, (m, m))])
        v = np.concatenate([eta_dot[None], np.broadcast_to(eta_dot, (m, m)), eta_dot + np.diag(hv)])
        q = self.modal_force(e, v, t)
        return q[0], ((q[1: m + 1] - q[0]) / he[:, None]).T, ((q[m + 1:] - q[0]) / hv[:, None]).T

    # ------------------------------------------------------------------ static and dynamic solves
    def trim_state(self, v_ref, wind, gravity, *, tol=1e-10, max_iterations=20):
        """Static equilibrium in steady straight flight (no rates, no acceleration): Ω²η = Φᵀ G L(η) + L_b ĝ."""
        self.set_kinematics(v_ref, np.zeros(3), wind, gravity, np.zeros(3), np.zeros(3))
        gust, self.gust = self.gust, None
        om2 = self.omega ** 2
        try:
            self.eta_dot = np.zeros(self.n_modes)
            for _ in range(max_iterations):
                q, j_e, _ = self._force_and_jacobians(self.eta, self.eta_dot, 0.0)
                res = q - om2 * self.eta
                if np.linalg.norm(res) <= tol * max(1.0, np.linalg.norm(om2 * self.eta)):
                    break
                self.eta = self.eta + np.linalg.solve(np.diag(om2) - j_e, res)
            else:
                raise NotConvergedError("the fuselage's static equilibrium did not converge",
                                        iterations=max_iterations, residual=float(np.linalg.norm(res)))
        finally:
            self.gust = gust
        return self.eta.copy()

    def step(self, t, dt, *, tol=1e-9, max_iterations=10):
        """One implicit mid-point step over [t, t + dt] at the kinematics of :meth:`set_kinematics`.

        Unknown: the mid-point modal velocity v_m (η_m = η₀ + dt v_m / 2):
        2 (v_m - η̇₀) - dt (Q(η_m, v_m) - D v_m - Ω² η_m) = 0, solved by Newton with the Jacobian
        taken at the predictor v_m = η̇₀ (one batched evaluation) and kept for up to
        ``JACOBIAN_AGE`` steps while Newton converges in 3 iterations or fewer. Returns the iterations."""
        e0, v0 = self.eta, self.eta_dot
        tm = t + 0.5 * dt
        om2 = self.omega ** 2
        vm = v0.copy()
        q = None
        fresh = self._newton is None or self._newton[1] != dt or self._newton_age >= self.JACOBIAN_AGE
        if fresh:  # the Jacobian at the predictor v_m = eta-dot_0, kept while Newton converges fast
            q, j_e, j_v = self._force_and_jacobians(e0 + 0.5 * dt * vm, vm, tm)
            a = 2.0 * np.eye(self.n_modes) - dt * (0.5 * dt * j_e + j_v - np.diag(self.damping)
                                                  - 0.5 * dt * np.diag(om2))
            self._newton, self._newton_age = (np.linalg.inv(a), dt), 0
        a_inv = self._newton[0]
        self._newton_age += 1
        for it in range(1, max_iterations + 1):
            em = e0 + 0.5 * dt * vm
            if q is None or it > 1:
                q = self.modal_force(em, vm, tm)
            res = 2.0 * (vm - v0) - dt * (q - self.damping * vm - om2 * em)
            dv = -a_inv @ res
            vm = vm + dv
            if np.linalg.norm(dv) <= tol * max(1.0, np.linalg.norm(vm)):
                self.eta = e0 + dt * vm
                self.eta_dot = 2.0 * vm - v0
                if it > 3:
                    self._newton = None  # slow: a fresh Jacobian next step
                return it
        self._newton = None
        raise NotConvergedError(f"the fuselage's structural step at t = {t:.3f} s did not converge",
                                iterations=max_iterations, residual=float(np.linalg.norm(res)))

    # ------------------------------------------------------------------ outputs
    def node_displacements(self, eta=None) -> np.ndarray:
        """(n_nodes, 6): displacement and rotation of every node, structural axes."""
        return (self.phi @ (self.eta if eta is None else eta)).reshape(-1, 6)

    def deform_points(self, points: np.ndarray) -> np.ndarray:
        """Points riding rigidly on their nearest structural node, deformed (structural axes)."""
        points = np.asarray(points, float)
        near = np.argmin(np.linalg.norm(points[:, None, :] - self.x0[None, :, :], axis=2), axis=1)
        d = self.node_displacements()
        return points + d[near, :3] + cross(d[near, 3:], points - self.x0[near])

    def correction(self, t):
        """Force and moment about the reference point (structural axes) for JSBSim: the deformed tail's
        loads with our gust minus the rigid tail's without it (what JSBSim's tables apply)."""
        eta = np.stack([self.eta, np.zeros(self.n_modes)])
        eta_dot = np.stack([self.eta_dot, np.zeros(self.n_modes)])
        loads = self._strip_loads(eta, eta_dot, t, gust_on=np.array([1.0, 0.0]))
        force, moment = np.zeros(3), np.zeros(3)
        for f, m, pos in loads:
            force += f[0].sum(axis=0) - f[1].sum(axis=0)
            moment += (cross(pos[0] - self.ref, f[0]) + m[0]).sum(axis=0) - (cross(pos[1] - self.ref, f[1]) + m[1]).sum(axis=0)
        return force, moment

    def point_displacements(self) -> dict:
        """Displacement [m] of each named point of the fuselage model (structural axes)."""
        d = self.node_displacements()
        return {name: d[k, :3].copy() for name, k in self.point_nodes.items() if name != self.spec.attach}

    def lines(self) -> dict:
        """Deformed member reference lines: member name -> (n, 3), structural axes."""
        pos = self.x0 + self.node_displacements()[:, :3]
        return {name: pos[nodes] for name, nodes in self.member_nodes.items()}
