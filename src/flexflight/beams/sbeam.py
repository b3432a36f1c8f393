r"""Strain-based beams (s-beams), paper section II.B: statics and modes.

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
Two iterations are offered (``SBeam(jacobian=...)``):

* ``"constant"`` (default, the faster here): :math:`\mathcal K_s\bar\varepsilon_{k+1} =
  Q(\bar\varepsilon_k)`, the paper's "inversion of a constant matrix" (a fixed-point
  iteration; exact in one solve for a planar tip moment);
* ``"full"``: Newton with :math:`\mathcal K_s - \partial Q/\partial\bar\varepsilon`,
  the load Jacobian by complex-step differentiation of :math:`Q` over all strains in one
  batched evaluation (exact to round-off).

Modes use the mass matrix :math:`\mathcal M_s = \sum_i J_i^T \mathcal M_i J_i` of the
lumped nodal masses (the dynamic equations evaluated at the nodes, the paper's Fig. 5
variant), :math:`J_i` the Jacobian of node i's local displacements and rotations with
respect to the strains, and the stiffness :math:`\mathcal K_s - \partial Q/\partial\bar\varepsilon`
about the loaded equilibrium.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from flexflight.beams.tree import NS, BeamTree
from flexflight.model import Model
from flexflight.rotations import FORM_T, cross, form_jacobian, form_matrix, unskew

_CSTEP = 1e-30


@dataclass(frozen=True)
class SBeam:
    """The strain-based formulation (pass it to an analysis).

    ``jacobian``: ``"constant"`` (default: the fixed point on the constant, block-diagonal
    strain stiffness -- measured faster on every benchmark case from 20 elements up,
    ``benchmarks/bench_sbeam.py``) or ``"full"`` (Newton with the consistent load Jacobian:
    fewer iterations, but the complex-step Jacobian costs O(n^3)). ``shear``: keep the two shear strains
    as unknowns (True) or hold them at zero (the classical strain-based beam).
    """

    code: str = "s"
    jacobian: str = "constant"
    shear: bool = True

    def discretize(self, model: Model) -> "SBeamSystem":
        return SBeamSystem(model, jacobian=self.jacobian, shear=self.shear)


class SBeamSystem(BeamTree):
    """A discretised strain-based beam tree. State: the element strains, (ne * 6,)."""

    order = 2
    supports_dynamics = False

    def __init__(self, model: Model, *, jacobian: str = "constant", shear: bool = True):
        super().__init__(model)
        if jacobian not in ("full", "constant"):
            raise ValueError("jacobian must be 'full' or 'constant'")
        self.jacobian, self.shear = jacobian, shear
        # a fixed-point iteration converges linearly: allow it more iterations than Newton
        self.default_max_iterations = 400 if jacobian == "constant" else 40
        ne = self.n_elements
        self.n_dof = NS * ne
        secs = [model.sections[model.members[m].section] for m in self.elem_member]
        self.stiffness = np.array([s.stiffness for s in secs])
        self.stiffness = 0.5 * (self.stiffness + np.swapaxes(self.stiffness, -1, -2))
        ks = self.ds[:, None, None] * self.stiffness
        keep = np.ones((ne, NS), dtype=bool)
        if not shear:
            keep[:, 1:3] = False
        self.free_dofs = np.nonzero(keep.ravel())[0]
        self.fixed_dofs = np.nonzero(~keep.ravel())[0]
        self.K_s = sp.block_diag(list(ks), format="csc")
        self._ks_free = self.K_s[self.free_dofs][:, self.free_dofs].tocsc()
        # first mass moment of each node (local frame) from the lumped mass
        nm = self.node_mass
        self._s_loc = np.stack([nm[:, 5, 1], nm[:, 3, 2], nm[:, 4, 0]], axis=1)
        self._m_node = nm[:, 0, 0]

    # ------------------------------------------------------------------ loads
    def _nodal_loads(self, frames, lam):
        """Global force and moment at every node, (..., n_nodes, 3) each."""
        fl = self.follower_load
        f = lam * (self.dead_load[:, :3] + np.einsum("...nij,nj->...ni", frames, fl[:, :3]))
        m = lam * (self.dead_load[:, 3:] + np.einsum("...nij,nj->...ni", frames, fl[:, 3:]))
        if np.any(self.gravity):
            f = f + lam * self._m_node[:, None] * self.gravity
            s_glob = np.einsum("...nij,nj->...ni", frames, self._s_loc)
            m = m + lam * cross(s_glob, self.gravity)
        return f, m

    def generalized_loads(self, eps, lam=1.0):
        """Q(eps) of the module docstring, (..., ne, 6); ``eps`` (..., ne, 6), real or complex."""
        eps = np.asarray(eps)
        frames, pos = self.kinematics_from_strains(eps, *self._root_pose())
        f, m = self._nodal_loads(frames, lam)
        pn, pe = self._ancestor_pairs(tuple(self.free_nodes))
        batch = eps.shape[:-2]
        ne = self.n_elements
        fsub = np.zeros(batch + (ne, 3), dtype=f.dtype)
        mtot = np.zeros(batch + (ne, 3), dtype=f.dtype)
        np.add.at(fsub, (Ellipsis, pe, slice(None)), f[..., pn, :])
        np.add.at(mtot, (Ellipsis, pe, slice(None)), m[..., pn, :] + cross(pos[..., pn, :], f[..., pn, :]))
        rc = pos[..., self.elem_child, :]
        msub = mtot - cross(rc, fsub)
        sgn = self.elem_sign
        par = self.parent_node[self.elem_child]
        rot_par = np.where(sgn[:, None, None] > 0, self.rot_a, self.rot_b)
        a_frame = frames[..., par, :, :] @ rot_par
        af = np.einsum("...eji,...ej->...ei", a_frame, fsub)  # A^T F
        am = np.einsum("...eji,...ej->...ei", a_frame, msub)  # A^T M
        psi = (self.k0 + eps[..., 3:]) * self.ds[:, None]
        spsi = sgn[:, None] * psi
        tau = self.t0 + eps[..., :3]
        tmat = form_matrix(FORM_T, spsi)
        jt = form_jacobian(FORM_T, spsi, tau)
        ds = self.ds[:, None]
        q_gam = sgn[:, None] * ds * np.einsum("...eji,...ej->...ei", tmat, af)
        q_kap = ds**2 * np.einsum("...eji,...ej->...ei", jt, af) + sgn[:, None] * ds * np.einsum(
            "...eji,...ej->...ei", tmat, am)
        return np.concatenate([q_gam, q_kap], axis=-1)

    def _root_pose(self):
        _, rot, pos = self.root_velocity(0.0)
        return rot, pos

    def load_jacobian(self, eps, lam=1.0):
        """dQ/d eps on the free strains (dense), by complex step over all of them at once."""
        free = self.free_dofs
        nf = len(free)
        batch = np.repeat(eps.reshape(1, -1).astype(complex), nf, axis=0)
        batch[np.arange(nf), free] += 1j * _CSTEP
        q = self.generalized_loads(batch.reshape(nf, self.n_elements, NS), lam).reshape(nf, -1)
        return (q.imag / _CSTEP)[:, free].T

    # ------------------------------------------------------------------ analysis hooks
    def initial_state(self) -> np.ndarray:
        return np.zeros(self.n_dof)

    def static_residual(self, eps_flat, lam: float):
        """K_s eps - lam Q(eps) on the free strains; its Jacobian (full or constant), -Q and floor."""
        eps = eps_flat.reshape(self.n_elements, NS)
        q = self.generalized_loads(eps, 1.0).ravel()
        free = self.free_dofs
        r = (self.K_s @ eps_flat)[free] - lam * q[free]
        if self.jacobian == "constant":
            jac = self._ks_free
        else:
            jac = sp.csc_matrix(self._ks_free.toarray() - lam * self.load_jacobian(eps_flat, 1.0))
        floor = 1e3 * np.finfo(float).eps * max(np.abs(q).max(initial=0.0), 1e-300)
        return r, jac, -q[free], floor

    def point_positions(self, eps_flat) -> dict:
        _, pos = self.kinematics_from_strains(eps_flat.reshape(self.n_elements, NS), *self._root_pose())
        return {name: pos[i] for name, i in self.mesh.point_nodes.items()}

    def node_positions(self, eps_flat, t: float = 0.0) -> np.ndarray:
        return self.kinematics_from_strains(eps_flat.reshape(self.n_elements, NS), *self._root_pose())[1]

    def strains(self, eps_flat):
        return eps_flat.reshape(self.n_elements, NS)

    def kinematic_jacobian(self, eps_flat, *, local: bool = True):
        """d(displacement, rotation) of every node / d(free strains): (n_nodes, 6, n_free).

        In each node's local frame (``local``) or in global axes; by complex step.
        """
        free = self.free_dofs
        nf = len(free)
        batch = np.repeat(eps_flat.reshape(1, -1).astype(complex), nf, axis=0)
        batch[np.arange(nf), free] += 1j * _CSTEP
        frames, pos = self.kinematics_from_strains(batch.reshape(nf, self.n_elements, NS), *self._root_pose())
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
        kmat = self._ks_free.toarray() - self.load_jacobian(eps_flat, 1.0)
        jac = self.kinematic_jacobian(eps_flat, local=True)  # (n_nodes, 6, nf)
        mmat = np.einsum("nai,nab,nbj->ij", jac, self.node_mass, jac)
        return sp.csc_matrix(kmat), sp.csc_matrix(0.5 * (mmat + mmat.T))

    def expand_mode_shapes(self, vec, eigenvalues=None, q=None):
        shapes = np.zeros((self.n_dof, vec.shape[1]), dtype=vec.dtype)
        shapes[self.free_dofs] = vec
        self._modal_state = q
        return shapes

    def modal_translations(self, eps_flat, shapes) -> np.ndarray:
        """Global translations (n_nodes, 3, n_modes) of strain mode shapes."""
        jac = self.kinematic_jacobian(eps_flat, local=False)
        return np.einsum("nai,im->nam", jac[:, :3], shapes[self.free_dofs])

    def strain_energy(self, eps_flat) -> float:
        return 0.5 * float(eps_flat @ (self.K_s @ eps_flat))

