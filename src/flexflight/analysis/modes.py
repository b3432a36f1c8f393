"""Natural vibration modes about an equilibrium (undeformed, or preloaded by loads and gravity)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse  # noqa: F401


@dataclass(frozen=True, kw_only=True)
class ModesResult:
    """Frequencies (ascending, Hz), mode shapes over all dofs (columns) and the equilibrium used.

    ``eigenvalues`` are the omega^2 [rad^2/s^2] of the linearised problem; they are
    complex for a non-symmetric (follower-loaded) system past a flutter point, where
    ``frequencies_hz`` reports sqrt(max(Re omega^2, 0)) / 2 pi.
    """

    frequencies_hz: np.ndarray
    eigenvalues: np.ndarray
    shapes: np.ndarray
    equilibrium: np.ndarray
    preloaded: bool
    system: object = None


def modes(model, *, count: int = 10, preload: bool | None = None, system=None, static_tol: float = 1e-10) -> ModesResult:
    """Natural frequencies and modes of ``model`` linearised about an equilibrium.

    Parameters
    ----------
    count : int
        Number of lowest modes returned.
    preload : bool, optional
        Linearise about the static equilibrium under the model's loads and gravity
        (default: when the model has any, and a support). Otherwise about the
        undeformed reference state.

    The linearised problem is K phi = omega^2 M phi as the discretisation provides it
    (``system.modal_matrices``): for d-beams the tangent stiffness including
    geometric and load stiffness at the equilibrium and the consistent mass matrix;
    for i-beams the reduced form of the paper's Eq. (32). Follower loads make it non-symmetric; then a
    general eigensolver is used and complex pairs are reported by their real
    frequency (the imaginary parts are returned in ``shapes`` only).
    Free-free models give (near-)zero rigid-body frequencies. Mixed models
    (:mod:`flexflight.beams.coupled`) are linearised in first-order form, host and branches
    together, and solved as a dense generalised eigenproblem; their ``shapes`` are state
    vectors [host q, host v, branch states].
    """
    from flexflight.analysis.static import solve_static
    from flexflight.formulations import discretize

    system = discretize(model) if system is None else system
    has_load = bool(model.loads) or bool(np.any(model.gravity))
    if preload is None:
        preload = has_load and bool(model.supports)
    q = solve_static(model, system=system, tol=static_tol).state if preload else system.initial_state()
    if hasattr(system, "linear_modes"):  # mixed model: first-order linearisation of host + branches
        freqs, lam_iw, vec, _ = system.linear_modes(system.dynamic_state(q), count, lam=1.0 if preload else 0.0)
        return ModesResult(frequencies_hz=freqs, eigenvalues=np.real(-(lam_iw ** 2)), shapes=vec, equilibrium=q,
                           preloaded=bool(preload), system=system)
    kmat, mmat = system.modal_matrices(q)
    n = kmat.shape[0]
    count = min(count, n - 2) if n > 2 else n
    lam, vec = _lowest_modes(kmat, mmat, count)
    freqs = np.sqrt(np.clip(lam.real, 0.0, None)) / (2 * np.pi)
    if np.iscomplexobj(vec) and np.abs(vec.imag).max() <= 1e-12 * np.abs(vec).max():
        vec = vec.real
    shapes = system.expand_mode_shapes(vec, lam, q)
    return ModesResult(frequencies_hz=freqs, eigenvalues=lam, shapes=shapes, equilibrium=q, preloaded=bool(preload),
                       system=system)


def _lowest_modes(kmat, mmat, count: int, *, shift: float = -1.0, dense_limit: int = 3000):
    """Lowest ``count`` eigenpairs of K phi = lambda M phi by shift-and-invert about ``shift``.

    Shift-and-invert keeps the lowest eigenvalues accurate even when M has tiny
    entries (small rotary inertia), where a Cholesky reduction of M would lose
    them to round-off; the negative shift keeps K - shift M regular for
    free-free models. Non-symmetric K (follower preload) is handled by a general
    eigensolver; eigenvalues are then ordered by real part.
    """
    n = kmat.shape[0]
    sym = _is_symmetric(kmat)
    shifted = kmat - shift * mmat
    done = False
    if sym and n <= dense_limit:
        # symmetric-definite pencil (M, K - shift M): mu = 1 / (lambda - shift), largest mu first.
        # K - shift M is indefinite past a buckling load: then fall through to the general solver.
        k = min(count + 4, n)
        try:
            mu, vec = sla.eigh(mmat.toarray(), shifted.toarray(), subset_by_index=[n - k, n - 1])
            done = True
        except np.linalg.LinAlgError:
            pass
    if done:
        pass
    elif n <= 300:
        a = sla.solve(shifted.toarray(), mmat.toarray())
        mu, vec = sla.eig(a)
    else:
        import scipy.sparse.linalg as spla

        op = spla.splu(shifted.tocsc())
        lin = spla.LinearOperator((n, n), matvec=lambda x: op.solve(mmat @ x), dtype=float)
        mu, vec = spla.eigs(lin, k=min(count + 6, n - 2), which="LM")
    keep = np.abs(mu) > 0
    lam = shift + 1.0 / mu[keep]
    vec = vec[:, keep]
    if sym:
        lam = lam.real
    order = np.argsort(lam.real)[:count]
    lam, vec = lam[order], vec[:, order]
    if np.all(np.abs(lam.imag) <= 1e-9 * np.abs(lam)):
        lam = lam.real
    # mass-normalise
    norms = np.sqrt(np.abs(np.einsum("ij,ij->j", vec.conj(), mmat @ vec)))
    return lam, vec / norms


def _is_symmetric(kmat, rtol: float = 1e-9) -> bool:
    """Symmetry judged on the diagonally scaled matrix D^-1/2 K D^-1/2.

    A plain max-norm test would let stiff axial entries (1e8 and more) hide an asymmetry
    of the soft bending entries that changes the frequencies at the 1e-3 level.
    """
    kd = (kmat - kmat.T).tocoo()
    if not kd.nnz:
        return True
    diag = np.abs(kmat.diagonal())
    d = np.sqrt(np.where(diag > 0, diag, np.abs(kmat).max()))
    return bool(np.max(np.abs(kd.data) / (d[kd.row] * d[kd.col])) <= rtol)
