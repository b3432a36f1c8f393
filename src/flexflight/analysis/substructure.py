r"""Linear substructure reduction: Guyan static condensation and Craig–Bampton.

Paper section III.B: the linear substructure (fuselage, tail) is condensed onto its
interface (boundary) degrees of freedom ``b`` by the static constraint modes (Guyan),
then enriched with ``n`` fixed-interface vibration modes of the interior ``i``
(Craig & Bampton 1968):

.. math::

    \begin{Bmatrix} u_b \\ u_i \end{Bmatrix} =
    \underbrace{\begin{bmatrix} I & 0 \\ -K_{ii}^{-1}K_{ib} & \Phi_i \end{bmatrix}}_{T}
    \begin{Bmatrix} u_b \\ \eta \end{Bmatrix},\qquad
    M_r = T^T M T,\quad K_r = T^T K T,

with :math:`K_{ii}\Phi_i = M_{ii}\Phi_i\Omega^2` mass-normalised. The constraint modes
make the reduction statically exact for loads on the boundary; with all interior modes
it reproduces the full substructure. Rayleigh–Ritz: every reduced frequency is an upper
bound of the corresponding full one and falls as modes are added.

The matrices may come from linear d-beams (:func:`substructure_matrices`) or from any
finite-element package (symmetric M, K with a list of boundary dofs).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla


@dataclass(frozen=True, kw_only=True)
class ReducedSubstructure:
    """A Craig–Bampton (or, with no modes, Guyan) reduced substructure.

    ``M``, ``K``: reduced matrices over (boundary dofs, modal coordinates);
    ``T``: full dofs = T @ reduced; ``boundary``, ``interior``: dof indices of the full
    matrices; ``interior_frequencies_hz``: the fixed-interface modes kept.
    """

    M: np.ndarray
    K: np.ndarray
    T: np.ndarray
    boundary: np.ndarray
    interior: np.ndarray
    interior_frequencies_hz: np.ndarray

    @property
    def n_modes(self) -> int:
        return len(self.interior_frequencies_hz)

    def recover(self, reduced: np.ndarray) -> np.ndarray:
        """Full displacement vector(s) from reduced coordinates (boundary dofs, then modal)."""
        return self.T @ reduced

    def frequencies_hz(self, count: int | None = None) -> np.ndarray:
        """Natural frequencies of the reduced substructure (boundary free), ascending."""
        lam = sla.eigh(self.K, self.M, eigvals_only=True)
        f = np.sqrt(np.clip(lam, 0.0, None)) / (2 * np.pi)
        return f if count is None else f[:count]


def craig_bampton(mass, stiffness, boundary, n_modes: int) -> ReducedSubstructure:
    """Reduce symmetric (M, K) onto the ``boundary`` dofs plus ``n_modes`` fixed-interface modes.

    Parameters
    ----------
    mass, stiffness : (n, n) arrays or sparse matrices, symmetric; K positive definite on
        the interior (the substructure is held by its boundary).
    boundary : sequence of int
        Interface dof indices (kept physical).
    n_modes : int
        Fixed-interface modes kept (0: Guyan).
    """
    m = _dense(mass)
    k = _dense(stiffness)
    n = m.shape[0]
    b = np.asarray(sorted(set(int(i) for i in boundary)), dtype=int)
    if len(b) == 0 or b.min() < 0 or b.max() >= n:
        raise ValueError("boundary dofs must be a non-empty set of valid indices")
    mask = np.ones(n, dtype=bool)
    mask[b] = False
    i = np.nonzero(mask)[0]
    if not 0 <= n_modes <= len(i):
        raise ValueError(f"n_modes must be between 0 and the {len(i)} interior dofs")
    kii, kib = k[np.ix_(i, i)], k[np.ix_(i, b)]
    mii = m[np.ix_(i, i)]
    cho = sla.cho_factor(kii)
    psi = -sla.cho_solve(cho, kib)  # static constraint modes
    if n_modes:
        lam, phi = sla.eigh(kii, mii, subset_by_index=[0, n_modes - 1])
    else:
        lam, phi = np.zeros(0), np.zeros((len(i), 0))
    t = np.zeros((n, len(b) + n_modes))
    t[b, np.arange(len(b))] = 1.0
    t[np.ix_(i, np.arange(len(b)))] = psi
    t[np.ix_(i, len(b) + np.arange(n_modes))] = phi
    m_r = t.T @ m @ t
    k_r = t.T @ k @ t
    return ReducedSubstructure(M=0.5 * (m_r + m_r.T), K=0.5 * (k_r + k_r.T), T=t, boundary=b, interior=i,
                               interior_frequencies_hz=np.sqrt(np.clip(lam, 0, None)) / (2 * np.pi))


def guyan(mass, stiffness, boundary) -> ReducedSubstructure:
    """Guyan static condensation onto ``boundary`` (Craig–Bampton with no modes)."""
    return craig_bampton(mass, stiffness, boundary, 0)


def substructure_matrices(model, interface_points):
    """Linear (M, K) of a d-beam model about its undeformed state, its supports applied, and
    the dof indices (into the returned matrices) of the named interface points.

    Returns (M, K, boundary_dofs, free_dofs) with M, K over the free dofs of the model.
    """
    from flexflight.beams.dbeam import DBeamSystem

    system = DBeamSystem(model.with_formulation("d"))
    mmat, kmat = system.linear_matrices()
    free = system.free_dofs
    pos = -np.ones(system.n_dof, dtype=int)
    pos[free] = np.arange(len(free))
    bdofs = []
    for name in interface_points:
        node = system.mesh.point_nodes[name]
        idx = pos[6 * node: 6 * node + 6]
        bdofs.extend(int(j) for j in idx if j >= 0)
    m = mmat.tocsc()[free][:, free].toarray()
    k = kmat.tocsc()[free][:, free].toarray()
    return m, 0.5 * (k + k.T), np.array(bdofs, dtype=int), free


def _dense(a):
    return a.toarray() if hasattr(a, "toarray") else np.asarray(a, dtype=float)
