r"""Strain-based beams (s-beams), paper section II.B: statics, modes and dynamics.

The unknowns are the constant strains and curvatures of every element,
:math:`\bar\varepsilon = (\bar\gamma, \bar\kappa)` (Eq. 16), shear included unless
``SBeam(shear=False)`` (the classical formulation, :math:`\gamma_{12} = \gamma_{13} = 0`).
Positions and orientations follow in closed form from the products of :math:`H^0`
and :math:`H^1` along the open chains from the support (Eq. 12; the output equation
shared with the intrinsic beams, :class:`flexflight.beams.tree.BeamTree`).

Static equilibrium is the principle of virtual work with the virtual displacements of
Eq. (13)-(15):

.. math::

    \mathcal K_s\,\bar\varepsilon = Q(\bar\varepsilon),\qquad
    \mathcal K_s = \mathrm{diag}(\Delta s_n C_n),

with the generalised loads of element n, from the total force :math:`F_n` and the
moment :math:`M_n` (about the element's far end) of every load beyond it, and
:math:`A_n` the global frame of the element at its root-side end,
:math:`\psi_n = (k_n + \kappa_n)\Delta s_n`, :math:`\sigma = \pm 1` its direction in
the tree:

.. math::

    Q_{\gamma,n} = \sigma\Delta s\,T(\sigma\psi)^T A^T F_n,\qquad
    Q_{\kappa,n} = \Delta s^2 J_T(\sigma\psi;\tau)^T A^T F_n + \sigma\Delta s\,T(\sigma\psi)^T A^T M_n,

where :math:`J_T(\psi;\tau) = \partial(T(\psi)\tau)/\partial\psi` and
:math:`\tau = t + \gamma`. :math:`\mathcal K_s` is constant and block diagonal.
Two iterations are offered (``SBeam(solver=...)``, a model file's ``static.solver``):

* ``"newton"`` (default): Newton with the consistent tangent
  :math:`\mathcal K_s - \partial Q/\partial\bar\varepsilon` (:meth:`SBeamSystem.load_jacobian`, analytic,
  O(n^2)): quadratic convergence from the undeformed state;
* ``"fixed_point"``: :math:`\mathcal K_s\bar\varepsilon_{k+1} = Q(\bar\varepsilon_k)`, the paper's
  "inversion of a constant matrix" (exact in one solve for a planar tip moment). It converges linearly at
  the rate of the spectral radius of :math:`\mathcal K_s^{-1}\partial Q/\partial\bar\varepsilon` at the
  solution, and not at all once that exceeds one -- a property of the load level, which load steps cannot
  change.

Modes use the mass matrix :math:`\mathcal M_s = \sum_i J_i^T \mathcal M_i J_i` of the
lumped nodal masses (the dynamic equations evaluated at the nodes, the paper's Fig. 5
variant), :math:`J_i` the Jacobian of node i's local displacements and rotations with
respect to the strains, and the stiffness :math:`\mathcal K_s - \partial Q/\partial\bar\varepsilon`
about the loaded equilibrium.
"""

from __future__ import annotations

from dataclasses import dataclass

import dataclasses

import math

import numpy as np
import scipy.sparse as sp
from numba import njit

from flexflight.beams.tree import NS, BeamTree
from flexflight.model import STATIC_SOLVERS, Model
from flexflight.rotations import SERIES, SERIES_SWITCH, coefficients_at, unskew

_CSTEP = 1e-30


@dataclass(frozen=True)
class SBeam:
    """The strain-based formulation (pass it to an analysis).

    ``solver``: ``"newton"`` (default: the consistent tangent) or ``"fixed_point"`` (the constant strain
    stiffness; module docstring). ``shear``: keep the two shear strains as unknowns (True) or hold them at zero
    (the classical strain-based beam). ``mass_at``: the dynamic equations' masses at the ``"nodes"`` or the
    element ``"centres"``.
    """

    code: str = "s"
    solver: str = "newton"
    shear: bool = True
    mass_at: str = "nodes"

    def discretize(self, model: Model) -> "SBeamSystem":
        return SBeamSystem(model, solver=self.solver, shear=self.shear, mass_at=self.mass_at)


class SBeamSystem(BeamTree):
    """A discretised strain-based beam tree. State: the element strains, (ne * 6,)."""

    order = 2

    def __init__(self, model: Model, *, solver: str = "newton", shear: bool = True, mass_at: str = "nodes"):
        if solver not in STATIC_SOLVERS:
            raise ValueError(f"solver must be one of {STATIC_SOLVERS}")
        if mass_at not in ("nodes", "centres"):
            raise ValueError("mass_at must be 'nodes' or 'centres'")
        # "centres": an internal tree with every element split in two, the halves' strains tied
        # (constant-strain element) and the element's mass at the shared midpoint node
        self._rep = 2 if mass_at == "centres" else 1
        inner = model if self._rep == 1 else dataclasses.replace(
            model, members=tuple(dataclasses.replace(m, elements=2 * m.elements) for m in model.members))
        super().__init__(inner)
        self.model = model
        self.solver, self.shear, self.mass_at = solver, shear, mass_at
        rep = self._rep
        ne = self.n_elements // rep  # strain elements (the unknowns)
        self.n_strain_elements = ne
        self.n_dof = NS * ne
        secs = [model.sections[model.members[m].section] for m in self.elem_member[::rep]]
        self.stiffness = np.array([s.stiffness for s in secs])
        self.stiffness = 0.5 * (self.stiffness + np.swapaxes(self.stiffness, -1, -2))
        ds_strain = self.ds.reshape(ne, rep).sum(axis=1)
        ks = ds_strain[:, None, None] * self.stiffness
        keep = np.ones((ne, NS), dtype=bool)
        if not shear:
            keep[:, 1:3] = False
        self.free_dofs = np.nonzero(keep.ravel())[0]
        self.fixed_dofs = np.nonzero(~keep.ravel())[0]
        self.K_s = sp.block_diag(list(ks), format="csc")
        self._ks_free = self.K_s[self.free_dofs][:, self.free_dofs].tocsc()
        self._ks_free_dense = self._ks_free.toarray()
        if rep == 2:
            # all of each element's mass at its midpoint node, in that node's frame
            conn = self.connectivity
            first, second = conn[0::2], conn[1::2]
            mid = np.where((first[:, 1] == second[:, 0]) | (first[:, 1] == second[:, 1]), first[:, 1], first[:, 0])
            end_is_b = conn[0::2, 1] == mid
            rot = np.where(end_is_b[:, None, None], self.rot_b[0::2], self.rot_a[0::2])
            r6 = np.zeros((ne, 6, 6))
            r6[:, :3, :3] = rot
            r6[:, 3:, 3:] = rot
            smass = np.array([s.mass_matrix for s in secs])
            node_mass = np.zeros_like(self.node_mass)
            np.add.at(node_mass, mid, ds_strain[:, None, None] * (r6 @ smass @ np.swapaxes(r6, -1, -2)))
            self.node_mass = node_mass + self.attached_mass
        # first mass moment of each node (local frame) from the lumped mass
        nm = self.node_mass
        self._s_loc = np.stack([nm[:, 5, 1], nm[:, 3, 2], nm[:, 4, 0]], axis=1)
        self._m_node = nm[:, 0, 0]
        #: (node, element) pairs: every element between each free node and the root
        self._free_pairs = self._ancestor_pairs(tuple(self.free_nodes))
        self._dyn_cache = None
        # a fixed-point iteration converges linearly: allow it more iterations than Newton
        self.default_max_iterations = 400 if solver == "fixed_point" else 40
        #: Newton's updates are capped at this largest nodal rotation [rad] (:meth:`rotation_increment`): the first
        #: update from a straight beam under a large tip force is its linear solution, which curls it (tip rotation
        #: alpha / 2 for alpha = P L^2 / EI) far beyond the basin of the solution. 2 rad took the fewest iterations
        #: over the validation cases (docs/sbeams.md); the fixed point is never capped.
        self.default_max_rotation_increment = 2.0 if solver == "newton" else None
        #: (a0, alpha0, t_ref): with ``root_override``, the root's velocity and angular velocity grow
        #: linearly in time from their values at t_ref (a driven root's acceleration; :meth:`root_motion`)
        self.root_acceleration = None

    def accelerate_root(self, acceleration=None, angular_acceleration=None, t_ref: float = 0.0):
        """A driven root's velocities grow linearly from their values at ``t_ref`` at ``acceleration`` and
        ``angular_acceleration`` (global; both None: held)."""
        if acceleration is None and angular_acceleration is None:
            self.root_acceleration = None
            return
        z3 = np.zeros(3)
        self.root_acceleration = (np.array(z3 if acceleration is None else acceleration, float),
                                  np.array(z3 if angular_acceleration is None else angular_acceleration, float),
                                  float(t_ref))

    def root_motion(self, t):
        """:meth:`BeamTree.root_motion`, plus a driven root's acceleration: with ``root_override``
        (x0, C0, v0, w0) and ``root_acceleration`` (a0, alpha0, t_ref), the root's velocity is
        v0 + (t - t_ref) a0 and its angular velocity w0 + (t - t_ref) alpha0, its position and frame
        held (the drive's convention: the structure is described in the moving frame of its root, whose
        turning is in the gyroscopic terms). A complex t carries the acceleration into dW/dt, so the
        base's acceleration loads the wing through its inertia."""
        x0, c0, v0, w0 = super().root_motion(t)
        acc = self.root_acceleration
        if acc is None or self.root_override is None:
            return x0, c0, v0, w0
        a0, alpha0, t_ref = acc
        dt = t - t_ref
        return x0, c0, v0 + dt * a0, w0 + dt * alpha0

    def _fine(self, eps_flat):
        """Strains of the unknowns (..., n_dof) -> strains of the tree's elements (..., ne, 6)."""
        eps = np.asarray(eps_flat)
        eps = eps.reshape(eps.shape[:-1] + (self.n_strain_elements, NS))
        return np.repeat(eps, self._rep, axis=-2) if self._rep > 1 else eps

    def _coarse(self, q):
        """Generalised forces on the tree's elements (..., ne, 6) -> on the unknowns (..., ne_s * 6)."""
        if self._rep > 1:
            q = q.reshape(q.shape[:-2] + (self.n_strain_elements, self._rep, NS)).sum(axis=-2)
        return q.reshape(q.shape[:-2] + (-1,))

    # ------------------------------------------------------------------ loads
    def _nodal_loads(self, frames, lam):
        """Global force and moment at every node, (..., n_nodes, 3) each, at the node frames (..., n_nodes, 3, 3),
        real or complex: ``lam`` times the dead and follower loads and the weight (:func:`nodal_loads_kernel`)."""
        frames = np.asarray(frames)
        batch = frames.shape[:-3]
        nb, nn = math.prod(batch), self.n_nodes
        fr = _flat(frames, 3, batch, frames.dtype, nb)
        f = np.empty((nb, nn, 3), frames.dtype)
        m = np.empty((nb, nn, 3), frames.dtype)
        nodal_loads_kernel(fr, self.follower_load, self.dead_load, self.gravity, self._m_node, self._s_loc, float(lam),
                           f, m)
        return f.reshape(batch + (nn, 3)), m.reshape(batch + (nn, 3))

    def inertial_loads(self, frames, loc, wdot, accel_mass=None):
        """Global inertial forces and moments of the nodes (..., n_nodes, 3) each, from their frames, local
        velocities W = (V, Omega) and accelerations dW/dt (batch axes broadcast, real or complex):
        C (M_a dW/dt + (Omega x P, Omega x H + V x P)), (P, H) = M W the lumped masses' momenta and M_a
        ``accel_mass`` (nn, 6, 6) (default: the lumped masses; an aeroelastic wing adds its strips' apparent
        mass) (:func:`inertial_loads_kernel`)."""
        frames, loc, wdot = np.asarray(frames), np.asarray(loc), np.asarray(wdot)
        batch = np.broadcast_shapes(frames.shape[:-3], loc.shape[:-2], wdot.shape[:-2])
        dtype = np.result_type(frames, loc, wdot)
        nb, nn = math.prod(batch), self.n_nodes
        f = np.empty((nb, nn, 3), dtype)
        m = np.empty((nb, nn, 3), dtype)
        inertial_loads_kernel(_flat(frames, 3, batch, dtype, nb), _flat(loc, 2, batch, dtype, nb),
                              _flat(wdot, 2, batch, dtype, nb), self.node_mass,
                              self.node_mass if accel_mass is None else accel_mass, f, m)
        return f.reshape(batch + (nn, 3)), m.reshape(batch + (nn, 3))

    def generalized_loads(self, eps, lam=1.0):
        """Q(eps) of the module docstring, (..., ne, 6); ``eps`` (..., ne, 6), real or complex."""
        eps = np.asarray(eps)
        frames, pos = self.kinematics_from_strains(eps, *self._root_pose())
        f, m = self._nodal_loads(frames, lam)
        return self._project(eps, frames, pos, f, m)

    def _project(self, eps, frames, pos, f, m, rates=None):
        """Generalised forces on the strains of global nodal forces f and moments m (virtual work), (..., ne, 6).

        Per element the total force F and moment M (about its far end) of the loads beyond it, then
        Q_gam = G_gam^T A^T F and Q_kap = G_kap^T A^T F + G_gam^T A^T M (:func:`_project_kernel`); batch axes
        broadcast, real or complex. ``rates`` the element rates of ``eps`` and ``frames`` from :meth:`_rates`
        if known."""
        eps, frames, pos, f, m = (np.asarray(a) for a in (eps, frames, pos, f, m))
        batch = np.broadcast_shapes(eps.shape[:-2], frames.shape[:-3], pos.shape[:-2], f.shape[:-2], m.shape[:-2])
        dtype = np.result_type(eps, frames, pos, f, m)
        nb = math.prod(batch)
        if rates is None or rates[0].dtype != dtype or rates[0].shape[0] not in (1, nb) or (
                rates[0].shape[0] == 1 < nb and (eps.shape[:-2] or frames.shape[:-3])):
            rates = self._rates(eps, frames, batch, dtype)
        posb, fb, mb = (_flat(a, 2, batch, dtype, nb) for a in (pos, f, m))
        out = np.empty((nb, self.n_elements, NS), dtype)
        _project_kernel(*rates, posb, fb, mb, self.bfs_order, self.parent_node, self.elem_child, out)
        return out.reshape(batch + (self.n_elements, NS))

    def _rates(self, eps, frames, batch=None, dtype=None):
        """Per element the frame A at its root-side end and the maps of its strain increments, (A, G_gam, G_kap),
        (nb, ne, 3, 3) each over ``batch`` (default: eps' and frames' broadcast, flattened) in ``dtype``
        (:func:`_element_rates_kernel`).

        The far-end displacement is A (G_gam dgamma + G_kap dkappa) and the rotation of everything beyond
        it A G_gam dkappa (global), with G_gam = sigma ds T(sigma psi), G_kap = ds^2 J_T(sigma psi; tau).
        """
        if batch is None:
            batch = np.broadcast_shapes(eps.shape[:-2], frames.shape[:-3])
        if dtype is None:
            dtype = np.result_type(eps, frames)
        nb, ne = math.prod(batch), self.n_elements
        epsb = _flat(eps, 2, batch, dtype, nb)
        frb = _flat(frames, 3, batch, dtype, nb)
        a_frame = np.empty((nb, ne, 3, 3), dtype)
        g_gam = np.empty((nb, ne, 3, 3), dtype)
        g_kap = np.empty((nb, ne, 3, 3), dtype)
        _element_rates_kernel(epsb, frb, self.k0, self.t0, self.ds, self.elem_sign, self.parent_node[self.elem_child],
                              self.rot_par, SERIES, a_frame, g_gam, g_kap)
        return a_frame, g_gam, g_kap

    def _root_pose(self):
        _, rot, pos = self.root_velocity(0.0)
        return rot, pos

    def load_jacobian(self, eps, lam=1.0):
        r"""dQ/d eps on the free strains (dense, rows Q), analytic (:func:`_load_jacobian_kernel`): O(n^2).

        A change of element e's strains moves everything beyond its far end rigidly, by
        :math:`\delta u = A(G_\gamma\delta\gamma + G_\kappa\delta\kappa)` and
        :math:`\delta\theta = A G_\gamma\delta\kappa` (global). That changes

        * Q_e through its own maps G_gam, G_kap (their derivatives by one complex step of six columns,
          every element's strain component k perturbed in column k) and through the total force and moment
          beyond it: the follower parts turn with the subtree, the dead parts' levers turn;
        * Q_a of every element a between e and the root (ancestor) through the same force and moment, carried
          to a's far end over the lever x_c(e) - x_c(a), which grows by delta u;
        * Q_a of every element a beyond e (descendant) through the turning of a's frame A_a against the dead
          loads beyond it (follower loads turn with it and leave A_a^T F and A_a^T M unchanged).
        """
        eps_f = self._fine(np.asarray(eps, float))
        frames, pos = self.kinematics_from_strains(eps_f, *self._root_pose())
        a_frame, g_gam, g_kap = (r[0] for r in self._rates(eps_f, frames))
        step = np.repeat(eps_f[None].astype(complex), NS, axis=0)
        for k in range(NS):
            step[k, :, k] += 1j * _CSTEP
        _, dg_gam, dg_kap = self._rates(step, frames)
        ne = self.n_elements
        jac = np.zeros((ne, NS, ne, NS))
        _load_jacobian_kernel(a_frame, g_gam, g_kap, np.ascontiguousarray(dg_gam.imag / _CSTEP),
                              np.ascontiguousarray(dg_kap.imag / _CSTEP), frames, pos, self.follower_load,
                              self.dead_load, self.gravity, self._m_node, self._s_loc, self.bfs_order,
                              self.parent_node, self.parent_elem, self.elem_child, self.root, jac)
        if self._rep > 1:
            ns, rep = self.n_strain_elements, self._rep
            jac = jac.reshape(ns, rep, NS, ns, rep, NS).sum(axis=(1, 4))
        jac = jac.reshape(self.n_dof, self.n_dof)
        free = self.free_dofs
        return lam * jac[np.ix_(free, free)]

    # ------------------------------------------------------------------ analysis hooks
    def initial_state(self) -> np.ndarray:
        return np.zeros(self.n_dof)

    def static_residual(self, eps_flat, lam: float):
        """K_s eps - lam Q(eps) on the free strains; its Jacobian (Newton: K_s - lam dQ/d eps, dense; fixed point:
        the constant K_s, sparse, the same object at every call), -Q and the round-off floor."""
        q = self._coarse(self.generalized_loads(self._fine(eps_flat), 1.0))
        free = self.free_dofs
        r = (self.K_s @ eps_flat)[free] - lam * q[free]
        if self.solver == "fixed_point":
            jac = self._ks_free
        else:
            jac = self._ks_free_dense - self.load_jacobian(eps_flat, lam)
        floor = 1e3 * np.finfo(float).eps * max(np.abs(q).max(initial=0.0), 1e-300)
        return r, jac, -q[free], floor

    def rotation_increment(self, eps_flat, deps_flat) -> float:
        """The largest nodal rotation [rad] of the strain update ``deps`` at ``eps``, linearised:
        |sum over the elements e between node and root of A_e G_gam,e d kappa_e|."""
        eps = self._fine(eps_flat)
        frames, _ = self.kinematics_from_strains(eps, *self._root_pose())
        a_frame, g_gam, _ = (r[0] for r in self._rates(eps, frames))
        turn = np.einsum("eij,ejk,ek->ei", a_frame, g_gam, self._fine(deps_flat)[:, 3:])
        pn, pe = self._free_pairs
        nodes = np.stack([np.bincount(pn, weights=turn[pe, k], minlength=self.n_nodes) for k in range(3)], axis=1)
        return float(np.sqrt((nodes ** 2).sum(axis=1).max(initial=0.0)))

    def point_positions(self, eps_flat) -> dict:
        _, pos = self.kinematics_from_strains(self._fine(eps_flat), *self._root_pose())
        return {name: pos[i] for name, i in self.mesh.point_nodes.items()}

    def node_positions(self, eps_flat, t: float = 0.0) -> np.ndarray:
        x0, c0, _, _ = self.root_motion(t)
        return self.kinematics_from_strains(self._fine(eps_flat), c0, x0)[1]

    def strains(self, eps_flat):
        return np.asarray(eps_flat).reshape(self.n_strain_elements, NS)

    def kinematic_jacobian(self, eps_flat, *, local: bool = True, t: float | None = None):
        """d(displacement, rotation) of every node / d(free strains): (n_nodes, 6, n_free).

        In each node's local frame (``local``) or in global axes; by complex step; with the
        root pose of time ``t`` (default: the static pose).
        """
        free = self.free_dofs
        nf = len(free)
        batch = np.repeat(eps_flat.reshape(1, -1).astype(complex), nf, axis=0)
        batch[np.arange(nf), free] += 1j * _CSTEP
        pose = self._root_pose() if t is None else self.root_motion(t)[1::-1]
        frames, pos = self.kinematics_from_strains(self._fine(batch), *pose)
        c0 = frames.real[0]  # (n_nodes, 3, 3)
        dpos = pos.imag / _CSTEP  # (nf, n_nodes, 3)
        dframe = frames.imag / _CSTEP  # (nf, n_nodes, 3, 3)
        if local:
            dx = np.einsum("nji,fnj->nif", c0, dpos)
            dth = unskew(np.einsum("nji,fnjk->fnik", c0, dframe))  # C^T dC = skew(d theta_local)
            dth = np.moveaxis(dth, 0, -1)
        else:
            dx = np.moveaxis(dpos, 0, -1)
            dth = np.moveaxis(unskew(np.einsum("fnij,nkj->fnik", dframe, c0)), 0, -1)  # dC C^T
        return np.concatenate([dx, dth], axis=1)

    def modal_matrices(self, eps_flat):
        """Stiffness K_s - dQ/d eps and mass sum_i J_i^T M_i J_i on the free strains."""
        kmat = self._ks_free_dense - self.load_jacobian(eps_flat, 1.0)
        return sp.csc_matrix(kmat), sp.csc_matrix(self.dynamic_mass_matrix(eps_flat))

    def expand_mode_shapes(self, vec, eigenvalues=None, q=None):
        shapes = np.zeros((self.n_dof, vec.shape[1]), dtype=vec.dtype)
        shapes[self.free_dofs] = vec
        self._modal_state = q
        return shapes

    def modal_translations(self, eps_flat, shapes) -> np.ndarray:
        """Global translations (n_nodes, 3, n_modes) of strain mode shapes."""
        jac = self.kinematic_jacobian(eps_flat, local=False)
        return np.einsum("nai,im->nam", jac[:, :3], shapes[self.free_dofs])

    # ------------------------------------------------------------------ dynamics (Eq. 19-20)
    def node_velocities(self, eps, eps_dot, t, *, with_rates: bool = False):
        """Local (V, Omega) of every node (..., n_nodes, 6) for strains, strain rates and time; also the
        node frames and positions (and with ``with_rates`` the element rates, :meth:`_rates`, flattened,
        for :meth:`_project`).

        Analytic in all arguments (complex-safe): the root's rigid motion plus, for every element
        between the node and the root, its strain rates carried through the tree (:func:`_velocity_kernel`).
        """
        eps, eps_dot = np.asarray(eps), np.asarray(eps_dot)
        x0, c0, v0, w0 = self.root_motion(t)
        frames, pos = self.kinematics_from_strains(eps, c0, x0)
        batch = np.broadcast_shapes(eps.shape[:-2], eps_dot.shape[:-2])
        dtype = np.result_type(frames, eps_dot, v0, w0, x0)
        rates = self._rates(eps, frames, batch, dtype)
        nb, nn = math.prod(batch), self.n_nodes
        posb, frb = _flat(pos, 2, batch, dtype, nb), _flat(frames, 3, batch, dtype, nb)
        edb = _flat(eps_dot, 2, batch, dtype, nb)
        root = np.empty((3, 3), dtype)
        root[0], root[1], root[2] = x0, v0, w0
        loc = np.empty((nb, nn, 6), dtype)
        pn, pe = self._free_pairs
        _velocity_kernel(*rates, edb, posb, frb, pn, pe, self.elem_child, root, loc)
        loc = loc.reshape(batch + (nn, 6))
        if frames.shape[:-3] != batch:
            frames = np.broadcast_to(frames, batch + frames.shape[-3:])
            pos = np.broadcast_to(pos, batch + pos.shape[-2:])
        return (loc, frames, pos, rates) if with_rates else (loc, frames, pos)

    def inertial_force(self, eps_flat, eps_dot_flat, eps_ddot_flat, t: float):
        """Generalised inertial forces sum_i J_i^T (M_i dW_i/dt + gyroscopic terms) on the strains.

        dW/dt is the exact total time derivative of the local nodal velocities along
        (eps_dot, eps_ddot, t), by one complex-step evaluation of the analytic velocity map.
        """
        eps, ed, edd = (self._fine(a) for a in (eps_flat, eps_dot_flat, eps_ddot_flat))
        loc, frames, pos = self.node_velocities(eps, ed, t)
        locc, _, _ = self.node_velocities(eps + 1j * _CSTEP * ed, ed + 1j * _CSTEP * edd, t + 1j * _CSTEP)
        f, m = self.inertial_loads(frames, loc, locc.imag / _CSTEP)
        return self._coarse(self._project(eps, frames, pos, f, m))

    def local_jacobian(self, eps_flat, t: float = 0.0):
        """Analytic d(local displacement, rotation of every node)/d(free strains), (n_nodes, 6, n_free).

        For node i and an element n on its path to the root (frame A at its root-side end):
        d R_i = A G_gam d gamma + (A G_kap - (R_i - R_c)~ A G_gam) d kappa, d theta_i = A G_gam d kappa,
        turned into node i's frame (:func:`_local_jacobian_kernel`). Real or complex (strains or time).
        """
        x0, c0, _, _ = self.root_motion(t)
        eps = self._fine(eps_flat)
        frames, pos = self.kinematics_from_strains(eps, c0, x0)
        dtype = np.result_type(frames, pos)
        rates = self._rates(eps, frames, (), dtype)
        pn, pe = self._free_pairs
        jac = np.zeros((self.n_nodes, 6, self.n_elements, 6), dtype)
        _local_jacobian_kernel(*(r[0] for r in rates), np.ascontiguousarray(pos, dtype),
                               np.ascontiguousarray(frames, dtype), pn, pe, self.elem_child, jac)
        if self._rep > 1:
            jac = jac.reshape(self.n_nodes, 6, self.n_strain_elements, self._rep, 6).sum(axis=3)
        return np.ascontiguousarray(jac.reshape(self.n_nodes, 6, self.n_dof)[:, :, self.free_dofs])

    def dynamic_mass_matrix(self, eps_flat, t: float = 0.0):
        """M_s(eps) = sum_i J_i^T M_i J_i on the free strains, with the root pose at time t."""
        return mass_matrix(self.local_jacobian(eps_flat, t), self.node_mass)

    def kinetic_energy(self, eps_flat, eps_dot_flat, t: float = 0.0) -> float:
        loc, _, _ = self.node_velocities(self._fine(eps_flat), self._fine(eps_dot_flat), t)
        return 0.5 * float(np.einsum("ni,nij,nj->", loc, self.node_mass, loc))

    def loads_at(self, eps_flat, t: float, lam: float = 1.0):
        """Generalised external loads with the root pose of time t."""
        x0, c0, _, _ = self.root_motion(t)
        eps = self._fine(eps_flat)
        frames, pos = self.kinematics_from_strains(eps, c0, x0)
        f, m = self._nodal_loads(frames, lam)
        return self._coarse(self._project(eps, frames, pos, f, m))

    # generalised-alpha hooks (flexflight.analysis.simulate)
    def prescribed(self, t):
        """The held strains (shear, when neglected) stay zero; the root motion enters through t."""
        z = np.zeros(len(self.fixed_dofs))
        return z, z, z

    def initial_acceleration(self, eps, eps_dot, t, load_scale):
        free = self.free_dofs
        rhs = self.loads_at(eps, t, load_scale) - self.K_s @ eps - self.inertial_force(eps, eps_dot,
                                                                                      np.zeros_like(eps), t)
        acc = np.zeros(self.n_dof)
        acc[free] = np.linalg.solve(self.dynamic_mass_matrix(eps, t), rhs[free])
        return acc

    def dynamic_residual(self, eps, eps_dot, eps_ddot, t, load_scale):
        """Eq. (20): M_s eps'' + gyroscopic and support-motion terms + K_s eps - Q = 0 (free strains)."""
        free = self.free_dofs
        fin = self.inertial_force(eps, eps_dot, eps_ddot, t)
        fk = self.K_s @ eps
        q = self.loads_at(eps, t, load_scale)
        scale = max(np.linalg.norm(fin[free]), np.linalg.norm(fk[free]), np.linalg.norm(q[free]), 1e-300)
        return (fin + fk - q)[free], scale

    def dynamic_matrix(self, eps, eps_dot, eps_ddot, t, load_scale, cq, cv):
        """Iteration matrix K_s + cq M_s(eps): constant stiffness plus the configuration's mass
        (the gyroscopic and load derivatives are left out: a modified Newton). The mass matrix is
        evaluated once per time step (at its first iteration) and reused within the step."""
        key = (t, cq)
        if self._dyn_cache is None or self._dyn_cache[0] != key:
            mat = sp.csc_matrix(self._ks_free.toarray() + cq * self.dynamic_mass_matrix(eps, t))
            self._dyn_cache = (key, mat)
        return self._dyn_cache[1]

    def residual_floor(self, eps):
        return 0.0

    def strain_energy(self, eps_flat) -> float:
        return 0.5 * float(eps_flat @ (self.K_s @ eps_flat))



def _flat(a, ntail, batch, dtype, nb):
    """``a`` (leading axes broadcast to ``batch``, then ``ntail`` axes of its own) as a contiguous
    (nb, ...) array of ``dtype``."""
    a = np.asarray(a)
    tail = a.shape[a.ndim - ntail:]
    if a.shape[: a.ndim - ntail] != batch:
        a = np.broadcast_to(a, batch + tail)
    return np.ascontiguousarray(a, dtype=dtype).reshape((nb,) + tail)


@njit(cache=True)
def nodal_loads_kernel(frames, follower, dead, gravity, m_node, s_loc, lam, f, m):
    """The model's global nodal forces ``f`` and moments ``m`` (nb, nn, 3) at the node frames C (nb, nn, 3, 3):
    lam (dead + C follower) and, with gravity g, lam m g and lam (C s) x g (m the nodes' masses, s their first
    mass moments, local) (:meth:`SBeamSystem._nodal_loads`)."""
    nb, nn = frames.shape[0], frames.shape[1]
    grav = gravity[0] != 0.0 or gravity[1] != 0.0 or gravity[2] != 0.0
    for b in range(nb):
        for n in range(nn):
            for i in range(3):
                fi = dead[n, i] + frames[b, n, i, 0] * follower[n, 0] + frames[b, n, i, 1] * follower[n, 1] \
                    + frames[b, n, i, 2] * follower[n, 2]
                mi = dead[n, 3 + i] + frames[b, n, i, 0] * follower[n, 3] + frames[b, n, i, 1] * follower[n, 4] \
                    + frames[b, n, i, 2] * follower[n, 5]
                f[b, n, i] = lam * fi
                m[b, n, i] = lam * mi
            if grav:
                for i in range(3):
                    f[b, n, i] = f[b, n, i] + lam * m_node[n] * gravity[i]
                s0 = frames[b, n, 0, 0] * s_loc[n, 0] + frames[b, n, 0, 1] * s_loc[n, 1] + frames[b, n, 0, 2] * s_loc[n, 2]
                s1 = frames[b, n, 1, 0] * s_loc[n, 0] + frames[b, n, 1, 1] * s_loc[n, 1] + frames[b, n, 1, 2] * s_loc[n, 2]
                s2 = frames[b, n, 2, 0] * s_loc[n, 0] + frames[b, n, 2, 1] * s_loc[n, 1] + frames[b, n, 2, 2] * s_loc[n, 2]
                m[b, n, 0] = m[b, n, 0] + lam * (s1 * gravity[2] - s2 * gravity[1])
                m[b, n, 1] = m[b, n, 1] + lam * (s2 * gravity[0] - s0 * gravity[2])
                m[b, n, 2] = m[b, n, 2] + lam * (s0 * gravity[1] - s1 * gravity[0])


@njit(cache=True)
def inertial_loads_kernel(frames, loc, wdot, node_mass, accel_mass, f, m):
    """Global inertial forces ``f`` and moments ``m`` (nb, nn, 3) of the nodes (:meth:`SBeamSystem.inertial_loads`):
    C (M_a dW/dt + (Omega x P, Omega x H + V x P)), (P, H) = M W, from the frames C (nb, nn, 3, 3), the local
    velocities W = (V, Omega) and accelerations dW/dt (nb, nn, 6), the lumped masses M and ``accel_mass`` M_a
    (nn, 6, 6)."""
    nb, nn = frames.shape[0], frames.shape[1]
    fin = np.empty(6, dtype=f.dtype)
    ph = np.empty(6, dtype=f.dtype)
    for b in range(nb):
        for n in range(nn):
            for a in range(6):
                acc = accel_mass[n, a, 0] * wdot[b, n, 0]
                for c in range(1, 6):
                    acc += accel_mass[n, a, c] * wdot[b, n, c]
                fin[a] = acc
                acc = node_mass[n, a, 0] * loc[b, n, 0]
                for c in range(1, 6):
                    acc += node_mass[n, a, c] * loc[b, n, c]
                ph[a] = acc
            v0, v1, v2 = loc[b, n, 0], loc[b, n, 1], loc[b, n, 2]
            w0, w1, w2 = loc[b, n, 3], loc[b, n, 4], loc[b, n, 5]
            fin[0] += w1 * ph[2] - w2 * ph[1]
            fin[1] += w2 * ph[0] - w0 * ph[2]
            fin[2] += w0 * ph[1] - w1 * ph[0]
            fin[3] += (w1 * ph[5] - w2 * ph[4]) + (v1 * ph[2] - v2 * ph[1])
            fin[4] += (w2 * ph[3] - w0 * ph[5]) + (v2 * ph[0] - v0 * ph[2])
            fin[5] += (w0 * ph[4] - w1 * ph[3]) + (v0 * ph[1] - v1 * ph[0])
            for i in range(3):
                f[b, n, i] = frames[b, n, i, 0] * fin[0] + frames[b, n, i, 1] * fin[1] + frames[b, n, i, 2] * fin[2]
                m[b, n, i] = frames[b, n, i, 0] * fin[3] + frames[b, n, i, 1] * fin[4] + frames[b, n, i, 2] * fin[5]


@njit(cache=True)
def _element_rates_kernel(eps, frames, k0, t0, ds, sign, root_node, rot_par, series, a_frame, g_gam, g_kap):
    """Per batch column b and element e: the global frame A = C_p R_par at the element's root-side end
    (node p = ``root_node[e]``), G_gam = sigma ds T(sigma psi) and G_kap = ds^2 d(T(sigma psi) tau)/d psi
    at psi = (k + kappa) ds, tau = t + gamma (:meth:`SBeamSystem._rates`; T = I + c2 psi~ + c3 psi~^2,
    :func:`flexflight.rotations.form_jacobian` of ``FORM_T``). Writes (nb, ne, 3, 3) each."""
    nb, ne = eps.shape[0], eps.shape[1]
    cf = np.empty(9, dtype=eps.dtype)
    p = np.empty(3, dtype=eps.dtype)
    v = np.empty(3, dtype=eps.dtype)
    pxv = np.empty(3, dtype=eps.dtype)
    for b in range(nb):
        for e in range(ne):
            sg, h = sign[e], ds[e]
            for i in range(3):
                p[i] = sg * (k0[e, i] + eps[b, e, 3 + i]) * h
                v[i] = t0[e, i] + eps[b, e, i]
            s = p[0] * p[0] + p[1] * p[1] + p[2] * p[2]
            if s.real < SERIES_SWITCH:  # the Taylor series of coefficients_at, only the four columns T needs
                c1, c1s, c2, c2s = s * 0.0, s * 0.0, s * 0.0, s * 0.0
                for k in range(series.shape[0] - 1, -1, -1):
                    c1 = c1 * s + series[k, 3]
                    c1s = c1s * s + series[k, 4]
                    c2 = c2 * s + series[k, 6]
                    c2s = c2s * s + series[k, 7]
            else:
                coefficients_at(s, series, cf)
                c1, c1s, c2, c2s = cf[3], cf[4], cf[6], cf[7]
            dsv = -c2 - s * c2s
            pv = p[0] * v[0] + p[1] * v[1] + p[2] * v[2]
            pxv[0] = p[1] * v[2] - p[2] * v[1]
            pxv[1] = p[2] * v[0] - p[0] * v[2]
            pxv[2] = p[0] * v[1] - p[1] * v[0]
            n = root_node[e]
            for i in range(3):
                for j in range(3):
                    a_frame[b, e, i, j] = (frames[b, n, i, 0] * rot_par[e, 0, j] + frames[b, n, i, 1] * rot_par[e, 1, j]
                                           + frames[b, n, i, 2] * rot_par[e, 2, j])
                    # T = I + c1 p~ + c2 (p p^T - s I)
                    tij = c2 * p[i] * p[j]
                    jij = (2 * dsv * v[i] * p[j] + 2 * c1s * pxv[i] * p[j] + 2 * c2s * pv * p[i] * p[j]
                           + c2 * p[i] * v[j])
                    if i == j:
                        tij += 1.0 - c2 * s
                        jij += c2 * pv
                    g_gam[b, e, i, j] = tij
                    g_kap[b, e, i, j] = jij
            # the skew parts: c1 p~ in T, -c1 v~ in the Jacobian
            g_gam[b, e, 0, 1] -= c1 * p[2]
            g_gam[b, e, 0, 2] += c1 * p[1]
            g_gam[b, e, 1, 0] += c1 * p[2]
            g_gam[b, e, 1, 2] -= c1 * p[0]
            g_gam[b, e, 2, 0] -= c1 * p[1]
            g_gam[b, e, 2, 1] += c1 * p[0]
            g_kap[b, e, 0, 1] += c1 * v[2]
            g_kap[b, e, 0, 2] -= c1 * v[1]
            g_kap[b, e, 1, 0] -= c1 * v[2]
            g_kap[b, e, 1, 2] += c1 * v[0]
            g_kap[b, e, 2, 0] += c1 * v[1]
            g_kap[b, e, 2, 1] -= c1 * v[0]
            for i in range(3):
                for j in range(3):
                    g_gam[b, e, i, j] *= sg * h
                    g_kap[b, e, i, j] *= h * h


@njit(cache=True)
def _velocity_kernel(a_frame, g_gam, g_kap, eps_dot, pos, frames, pairs_node, pairs_elem, elem_child, root, loc):
    """Local (V, Omega) of every node (nb, nn, 6) (:meth:`SBeamSystem.node_velocities`): per element its far
    end's velocity A (G_gam gamma' + G_kap kappa') and angular velocity A G_gam kappa', carried to each node
    beyond it with the lever from the element's far end; plus the root's rigid field (``root`` rows: x0,
    v0, w0, global), then turned into the node's frame."""
    nb, ne, nn = a_frame.shape[0], a_frame.shape[1], pos.shape[1]
    drc = np.empty((ne, 3), dtype=loc.dtype)
    dth = np.empty((ne, 3), dtype=loc.dtype)
    u = np.empty(3, dtype=loc.dtype)
    r = np.empty(3, dtype=loc.dtype)
    vg = np.empty((nn, 3), dtype=loc.dtype)
    wg = np.empty((nn, 3), dtype=loc.dtype)
    x0, v0, w0 = root[0], root[1], root[2]
    for b in range(nb):
        for e in range(ne):
            for i in range(3):
                u[i] = (g_gam[b, e, i, 0] * eps_dot[b, e, 0] + g_gam[b, e, i, 1] * eps_dot[b, e, 1]
                        + g_gam[b, e, i, 2] * eps_dot[b, e, 2]
                        + g_kap[b, e, i, 0] * eps_dot[b, e, 3] + g_kap[b, e, i, 1] * eps_dot[b, e, 4]
                        + g_kap[b, e, i, 2] * eps_dot[b, e, 5])
                r[i] = (g_gam[b, e, i, 0] * eps_dot[b, e, 3] + g_gam[b, e, i, 1] * eps_dot[b, e, 4]
                        + g_gam[b, e, i, 2] * eps_dot[b, e, 5])
            for i in range(3):
                drc[e, i] = a_frame[b, e, i, 0] * u[0] + a_frame[b, e, i, 1] * u[1] + a_frame[b, e, i, 2] * u[2]
                dth[e, i] = a_frame[b, e, i, 0] * r[0] + a_frame[b, e, i, 1] * r[1] + a_frame[b, e, i, 2] * r[2]
        for n in range(nn):
            for i in range(3):
                vg[n, i] = 0.0
                wg[n, i] = 0.0
        for k in range(pairs_node.shape[0]):
            n, e = pairs_node[k], pairs_elem[k]
            c = elem_child[e]
            for i in range(3):
                r[i] = pos[b, n, i] - pos[b, c, i]
            vg[n, 0] += drc[e, 0] + (dth[e, 1] * r[2] - dth[e, 2] * r[1])
            vg[n, 1] += drc[e, 1] + (dth[e, 2] * r[0] - dth[e, 0] * r[2])
            vg[n, 2] += drc[e, 2] + (dth[e, 0] * r[1] - dth[e, 1] * r[0])
            for i in range(3):
                wg[n, i] += dth[e, i]
        for n in range(nn):
            for i in range(3):
                r[i] = pos[b, n, i] - x0[i]
            vg[n, 0] += v0[0] + (w0[1] * r[2] - w0[2] * r[1])
            vg[n, 1] += v0[1] + (w0[2] * r[0] - w0[0] * r[2])
            vg[n, 2] += v0[2] + (w0[0] * r[1] - w0[1] * r[0])
            for i in range(3):
                wg[n, i] += w0[i]
            for i in range(3):
                loc[b, n, i] = frames[b, n, 0, i] * vg[n, 0] + frames[b, n, 1, i] * vg[n, 1] + frames[b, n, 2, i] * vg[n, 2]
                loc[b, n, 3 + i] = (frames[b, n, 0, i] * wg[n, 0] + frames[b, n, 1, i] * wg[n, 1]
                                    + frames[b, n, 2, i] * wg[n, 2])


@njit(cache=True)
def _project_kernel(a_frame, g_gam, g_kap, pos, f, m, order, parent_node, elem_child, out):
    """Generalised forces (nb, ne, 6) of global nodal forces f and moments m (:meth:`SBeamSystem._project`):
    per element the total force F and moment M (about its far end) of the loads beyond it, then
    Q_gam = G_gam^T A^T F and Q_kap = G_kap^T A^T F + G_gam^T A^T M. F and M are gathered node by node in
    reverse breadth-first ``order`` (each node's subtree total about the node handed to its parent node, the
    lever x_n - x_p carrying the force): O(n) per column of the loads. The element rates may be one set
    (leading axis 1) for every column of the loads."""
    nb, ne, nn = out.shape[0], a_frame.shape[1], pos.shape[1]
    one = a_frame.shape[0] == 1  # one set of element rates for every column
    fs = np.empty((nn, 3), dtype=out.dtype)
    ms = np.empty((nn, 3), dtype=out.dtype)
    af = np.empty(3, dtype=out.dtype)
    am = np.empty(3, dtype=out.dtype)
    for b in range(nb):
        for n in range(nn):
            for i in range(3):
                fs[n, i] = f[b, n, i]
                ms[n, i] = m[b, n, i]
        for k in range(order.shape[0] - 1, 0, -1):  # leaves first: a node's subtree is complete when it is reached
            n = order[k]
            p = parent_node[n]
            rx, ry, rz = pos[b, n, 0] - pos[b, p, 0], pos[b, n, 1] - pos[b, p, 1], pos[b, n, 2] - pos[b, p, 2]
            fx, fy, fz = fs[n, 0], fs[n, 1], fs[n, 2]
            fs[p, 0] += fx
            fs[p, 1] += fy
            fs[p, 2] += fz
            ms[p, 0] += ms[n, 0] + (ry * fz - rz * fy)
            ms[p, 1] += ms[n, 1] + (rz * fx - rx * fz)
            ms[p, 2] += ms[n, 2] + (rx * fy - ry * fx)
        rb = 0 if one else b
        for e in range(ne):
            c = elem_child[e]
            for i in range(3):
                af[i] = a_frame[rb, e, 0, i] * fs[c, 0] + a_frame[rb, e, 1, i] * fs[c, 1] + a_frame[rb, e, 2, i] * fs[c, 2]
                am[i] = a_frame[rb, e, 0, i] * ms[c, 0] + a_frame[rb, e, 1, i] * ms[c, 1] + a_frame[rb, e, 2, i] * ms[c, 2]
            for i in range(3):
                out[b, e, i] = g_gam[rb, e, 0, i] * af[0] + g_gam[rb, e, 1, i] * af[1] + g_gam[rb, e, 2, i] * af[2]
                out[b, e, 3 + i] = (g_kap[rb, e, 0, i] * af[0] + g_kap[rb, e, 1, i] * af[1] + g_kap[rb, e, 2, i] * af[2]
                                    + g_gam[rb, e, 0, i] * am[0] + g_gam[rb, e, 1, i] * am[1] + g_gam[rb, e, 2, i] * am[2])


@njit(cache=True)
def _cross_into(a, b, out):
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@njit(cache=True)
def _skew_into(v, out):
    out[0, 0], out[0, 1], out[0, 2] = 0.0, -v[2], v[1]
    out[1, 0], out[1, 1], out[1, 2] = v[2], 0.0, -v[0]
    out[2, 0], out[2, 1], out[2, 2] = -v[1], v[0], 0.0


@njit(cache=True)
def _load_jacobian_kernel(a_frame, g_gam, g_kap, dg_gam, dg_kap, frames, pos, follower, dead, gravity, m_node, s_loc,
                          order, parent_node, parent_elem, elem_child, root, out):
    """dQ/d eps (ne, 6, ne, 6) at unit load factor into ``out`` (zero on entry) (:meth:`SBeamSystem.load_jacobian`).

    Per node, gathered over its subtree in reverse breadth-first order (levers rho from the node): the total
    force F and its follower part F_r and dead part F_d (with the weight), the moment M about the node, its
    follower part M_r = sum m_r + rho x f_r, the dead couples M_d and T = sum f_d rho^T + g (C s)^T (the weight's
    levers, the first mass moments C s included). A rigid turn d theta of a subtree changes its moment about
    its (moving) node by W d theta, W = -M_r~ + T^T - tr(T) I, and its force by -F_r~ d theta. With
    P_e = [[A G_gam, A G_kap], [0, A G_gam]] (strains -> far-end motion) and Gamma_e = P_e^T-like
    [[(A G_gam)^T, 0], [(A G_kap)^T, (A G_gam)^T]] (force, moment -> Q):

    * J[e, e] = dGamma_e (F, M) + Gamma_e [[0, -F_r~], [0, W]] [0 | A G_gam];
    * a an ancestor of e, d = x_c(e) - x_c(a): J[a, e] = Gamma_a ([[0, -F_r~], [-F~, W - d~ F_r~]] P_e);
    * a a descendant of e: J[a, e] = Gamma_a [[F_d~], [M_d~ + T - tr(T) I]] [0 | A_e G_gam,e]
      (quantities at the far end c of the element named, a's for a descendant's own).
    ``dg_gam``, ``dg_kap`` (6, ne, 3, 3): the derivatives of G with respect to the element's own strain k."""
    ne, nn = a_frame.shape[0], pos.shape[0]
    ftot = np.zeros((nn, 3))
    frot = np.zeros((nn, 3))
    fdead = np.zeros((nn, 3))
    mtot = np.zeros((nn, 3))
    mrot = np.zeros((nn, 3))
    mdead = np.zeros((nn, 3))
    tt = np.zeros((nn, 3, 3))
    v3 = np.empty(3)
    w3 = np.empty(3)
    for n in range(nn):
        for i in range(3):
            fr, mr, cs = 0.0, 0.0, 0.0
            for j in range(3):
                fr += frames[n, i, j] * follower[n, j]
                mr += frames[n, i, j] * follower[n, 3 + j]
                cs += frames[n, i, j] * s_loc[n, j]
            frot[n, i], mrot[n, i], v3[i] = fr, mr, cs
            fdead[n, i] = dead[n, i] + m_node[n] * gravity[i]
            mdead[n, i] = dead[n, 3 + i]
            ftot[n, i] = fr + fdead[n, i]
        _cross_into(v3, gravity, w3)
        for i in range(3):
            mtot[n, i] = mrot[n, i] + mdead[n, i] + w3[i]
            for j in range(3):
                tt[n, i, j] = gravity[i] * v3[j]
    r = np.empty(3)
    for k in range(order.shape[0] - 1, 0, -1):
        n = order[k]
        p = parent_node[n]
        for i in range(3):
            r[i] = pos[n, i] - pos[p, i]
        _cross_into(r, frot[n], v3)
        _cross_into(r, ftot[n], w3)
        for i in range(3):
            ftot[p, i] += ftot[n, i]
            frot[p, i] += frot[n, i]
            fdead[p, i] += fdead[n, i]
            mrot[p, i] += mrot[n, i] + v3[i]
            mdead[p, i] += mdead[n, i]
            mtot[p, i] += mtot[n, i] + w3[i]
            for j in range(3):
                tt[p, i, j] += tt[n, i, j] + fdead[n, i] * r[j]
    agg = np.empty((ne, 3, 3))  # A G_gam
    agk = np.empty((ne, 3, 3))  # A G_kap
    zz = np.zeros((ne, 6, 6))  # [[0, -F_r~], [-F~, W]] P
    vv = np.empty((ne, 3, 3))  # F_r~ A G_gam
    bd = np.empty((ne, 6, 3))  # Gamma [[F_d~], [M_d~ + T - tr(T) I]]
    sk = np.empty((3, 3))
    sk2 = np.empty((3, 3))
    wm = np.empty((3, 3))
    xm = np.empty((3, 3))
    fl = np.empty(3)
    ml = np.empty(3)
    for e in range(ne):
        c = elem_child[e]
        for i in range(3):
            for j in range(3):
                s1, s2 = 0.0, 0.0
                for q in range(3):
                    s1 += a_frame[e, i, q] * g_gam[e, q, j]
                    s2 += a_frame[e, i, q] * g_kap[e, q, j]
                agg[e, i, j], agk[e, i, j] = s1, s2
        trt = tt[c, 0, 0] + tt[c, 1, 1] + tt[c, 2, 2]
        _skew_into(mrot[c], sk)
        for i in range(3):
            for j in range(3):
                wm[i, j] = -sk[i, j] + tt[c, j, i]
            wm[i, i] -= trt
        _skew_into(frot[c], sk)  # F_r~
        _skew_into(ftot[c], sk2)  # F~
        for i in range(3):
            for j in range(3):
                a1, a2, a3, a4 = 0.0, 0.0, 0.0, 0.0
                for q in range(3):
                    a1 += sk[i, q] * agg[e, q, j]
                    a2 += sk2[i, q] * agg[e, q, j]
                    a3 += sk2[i, q] * agk[e, q, j]
                    a4 += wm[i, q] * agg[e, q, j]
                vv[e, i, j] = a1
                zz[e, i, 3 + j] = -a1
                zz[e, 3 + i, j] = -a2
                zz[e, 3 + i, 3 + j] = -a3 + a4
        # the self block: d Gamma (F, M) and Gamma [[0, -F_r~ A G_gam], [0, W A G_gam]]
        for i in range(3):
            s1, s2 = 0.0, 0.0
            for q in range(3):
                s1 += a_frame[e, q, i] * ftot[c, q]
                s2 += a_frame[e, q, i] * mtot[c, q]
            fl[i], ml[i] = s1, s2
        for k in range(6):
            for i in range(3):
                s1, s2 = 0.0, 0.0
                for q in range(3):
                    s1 += dg_gam[k, e, q, i] * fl[q]
                    s2 += dg_kap[k, e, q, i] * fl[q] + dg_gam[k, e, q, i] * ml[q]
                out[e, i, e, k] += s1
                out[e, 3 + i, e, k] += s2
        # W A G_gam (zz's moment-curvature block without its -F~ A G_kap)
        for i in range(3):
            for j in range(3):
                a4 = 0.0
                for q in range(3):
                    a4 += wm[i, q] * agg[e, q, j]
                xm[i, j] = a4
        for i in range(3):
            for j in range(3):
                t1, t2 = 0.0, 0.0
                for q in range(3):
                    t1 += agg[e, q, i] * (-vv[e, q, j])
                    t2 += agk[e, q, i] * (-vv[e, q, j]) + agg[e, q, i] * xm[q, j]
                out[e, i, e, 3 + j] += t1
                out[e, 3 + i, e, 3 + j] += t2
        # the descendant factor
        _skew_into(fdead[c], sk)
        _skew_into(mdead[c], sk2)
        for i in range(3):
            for j in range(3):
                xm[i, j] = sk2[i, j] + tt[c, i, j]
            xm[i, i] -= trt
        for i in range(3):
            for j in range(3):
                t1, t2 = 0.0, 0.0
                for q in range(3):
                    t1 += agg[e, q, i] * sk[q, j]
                    t2 += agk[e, q, i] * sk[q, j] + agg[e, q, i] * xm[q, j]
                bd[e, i, j] = t1
                bd[e, 3 + i, j] = t2
    d = np.empty(3)
    dv = np.empty((3, 3))
    for a in range(ne):  # a with every element e on its way to the root
        ca = elem_child[a]
        p = parent_node[ca]
        while p != root:
            e = parent_elem[p]
            # J[a, e], a beyond e: bd_a A_e G_gam,e on e's curvatures
            for i in range(6):
                for j in range(3):
                    acc = 0.0
                    for q in range(3):
                        acc += bd[a, i, q] * agg[e, q, j]
                    out[a, i, e, 3 + j] += acc
            # J[e, a], e between a and the root: Gamma_e (zz_a - [[0, 0], [0, d~ vv_a]]), d = x_c(a) - x_c(e)
            for i in range(3):
                d[i] = pos[ca, i] - pos[p, i]
            _skew_into(d, sk)
            for i in range(3):
                for j in range(3):
                    acc = 0.0
                    for q in range(3):
                        acc += sk[i, q] * vv[a, q, j]
                    dv[i, j] = acc
            for i in range(3):
                for j in range(6):
                    t1, t2 = 0.0, 0.0
                    for q in range(3):
                        t1 += agg[e, q, i] * zz[a, q, j]
                        t2 += agk[e, q, i] * zz[a, q, j] + agg[e, q, i] * zz[a, 3 + q, j]
                    out[e, i, a, j] += t1
                    out[e, 3 + i, a, j] += t2
                for j in range(3):
                    acc = 0.0
                    for q in range(3):
                        acc += agg[e, q, i] * dv[q, j]
                    out[e, 3 + i, a, 3 + j] -= acc
            p = parent_node[p]


def mass_matrix(jac, node_mass):
    """sum_i J_i^T M_i J_i (n_q, n_q), symmetrised, of local kinematic Jacobians ``jac`` (nn, 6, n_q) and
    nodal masses (nn, 6, 6), real or complex (:func:`_mass_kernel`, skipping the zeros of J: node i
    moves only with the strains between it and the root; no BLAS threads)."""
    dtype = np.result_type(jac, node_mass)
    jac = np.ascontiguousarray(jac, dtype=dtype)
    out = np.zeros((jac.shape[2], jac.shape[2]), dtype)
    _mass_kernel(jac, np.ascontiguousarray(node_mass, dtype=dtype), out)
    return 0.5 * (out + out.T)


@njit(cache=True)
def _mass_kernel(jac, mass, out):
    nn, nq = jac.shape[0], jac.shape[2]
    mj = np.empty((6, nq), dtype=out.dtype)
    for n in range(nn):
        for a in range(6):
            for j in range(nq):
                acc = mass[n, a, 0] * jac[n, 0, j]
                for b in range(1, 6):
                    acc += mass[n, a, b] * jac[n, b, j]
                mj[a, j] = acc
        for a in range(6):
            for i in range(nq):
                jai = jac[n, a, i]
                if jai != 0.0:
                    for j in range(nq):
                        out[i, j] += jai * mj[a, j]


@njit(cache=True)
def _local_jacobian_kernel(a_frame, g_gam, g_kap, pos, frames, pairs_node, pairs_elem, elem_child, out):
    """The blocks of :meth:`SBeamSystem.local_jacobian` into ``out`` (nn, 6, ne, 6) (zero elsewhere):
    for node n beyond element e, with AG = A G_gam and the lever r = x_n - x_c from the element's far end,
    C_n^T [[AG, A G_kap - r~ AG], [0, AG]]."""
    ag = np.empty((3, 3), dtype=out.dtype)
    top = np.empty((3, 3), dtype=out.dtype)
    for k in range(pairs_node.shape[0]):
        n, e = pairs_node[k], pairs_elem[k]
        c = elem_child[e]
        r0, r1, r2 = pos[n, 0] - pos[c, 0], pos[n, 1] - pos[c, 1], pos[n, 2] - pos[c, 2]
        for i in range(3):
            for j in range(3):
                ag[i, j] = a_frame[e, i, 0] * g_gam[e, 0, j] + a_frame[e, i, 1] * g_gam[e, 1, j] + a_frame[e, i, 2] * g_gam[e, 2, j]
                top[i, j] = a_frame[e, i, 0] * g_kap[e, 0, j] + a_frame[e, i, 1] * g_kap[e, 1, j] + a_frame[e, i, 2] * g_kap[e, 2, j]
        for j in range(3):
            top[0, j] -= r1 * ag[2, j] - r2 * ag[1, j]
            top[1, j] -= r2 * ag[0, j] - r0 * ag[2, j]
            top[2, j] -= r0 * ag[1, j] - r1 * ag[0, j]
        for i in range(3):
            for j in range(3):
                u = frames[n, 0, i] * ag[0, j] + frames[n, 1, i] * ag[1, j] + frames[n, 2, i] * ag[2, j]
                out[n, i, e, j] = u
                out[n, 3 + i, e, 3 + j] = u
                out[n, i, e, 3 + j] = frames[n, 0, i] * top[0, j] + frames[n, 1, i] * top[1, j] + frames[n, 2, i] * top[2, j]
