"""Static equilibrium by Newton's method, with load stepping only when a full step fails."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse.linalg as spla

from flexflight.errors import NotConvergedError


@dataclass(frozen=True, kw_only=True)
class StaticResult:
    """Outcome of :func:`solve_static`.

    ``iterations`` counts Newton iterations over all load steps; ``load_steps`` is 1
    when the full load converged at once. ``residual_history`` holds, for every
    load step, the relative residual norm before each iteration (and after the last).
    """

    converged: bool
    iterations: int
    load_steps: int
    wall_s: float
    state: np.ndarray
    points: dict
    residual_history: list = field(default_factory=list)
    system: object = None


def _tangent_predictor(system, q, lam, dlam):
    """Euler predictor q + dlam dq/dlam, from J dq/dlam = -dr/dlam at the converged q."""
    free = system.free_dofs
    _, jac, dr_dlam, _ = system.static_residual(q, lam)
    dq = spla.spsolve(jac, -dr_dlam)
    out = q.copy()
    if np.all(np.isfinite(dq)):
        out[free] += dlam * dq
    return out


def _newton(system, q, lam, *, tol, max_iterations, max_rotation_increment):
    """Newton iterations on the static residual r(q, lam) over the free unknowns.

    ``system.static_residual(q, lam)`` returns (r, J, dr/dlam, floor) on the free
    unknowns, ``floor`` being the round-off level of r. Returns (q, converged,
    iterations, history). Convergence: ||r|| <= tol * max(||dr/dlam|| lam, ||r_0||),
    r_0 the residual at the start of the step; or a Newton update below 1e-10 ||q|| (the
    solution is then known to ten digits) with ||r|| <= 1e-2 scale: the residual has
    reached the floor set by the conditioning of the discrete equations, which for stiff
    axial terms (EA L_e^2 / EI ~ 1e7) lies far above 1e-10 of the load; or ||r|| below
    ``floor`` (an unloaded structure moved rigidly has no force scale). The residual
    history records where each solve stopped.
    An update whose largest nodal rotation increment exceeds
    ``max_rotation_increment`` [rad] is scaled down to it (d-beams; early
    iterations only, in practice).
    """
    free = system.free_dofs
    rot_free = getattr(system, "rotation_dofs", None)
    history = []
    scale = None
    small_update = False
    for it in range(max_iterations + 1):
        r, jac, dr_dlam, floor = system.static_residual(q, lam)
        if scale is None:
            scale = max(np.linalg.norm(lam * dr_dlam), np.linalg.norm(r), 1e-300)
        rnorm = np.linalg.norm(r)
        rel = rnorm / scale
        history.append(rel)
        if not np.isfinite(rel):
            return q, False, it, history
        if rel <= tol or (small_update and rel <= 1e-2) or rnorm <= floor:
            return q, True, it, history
        if it == max_iterations or rel > 1e12 or (it >= 12 and rel > 0.9 * history[it - 4]):
            # out of iterations, diverging, or stagnating (< 10 % reduction over 4 iterations)
            return q, False, it, history
        try:
            dq = spla.spsolve(jac, -r)
        except RuntimeError:
            return q, False, it, history
        if not np.all(np.isfinite(dq)):
            return q, False, it, history
        if rot_free is not None and max_rotation_increment:
            step = np.zeros(len(q))
            step[free] = dq
            big = np.max(np.linalg.norm(step[rot_free].reshape(-1, 3), axis=1), initial=0.0)
            if big > max_rotation_increment:
                dq = dq * (max_rotation_increment / big)
        small_update = np.linalg.norm(dq) <= 1e-10 * max(np.linalg.norm(q), 1e-300)
        q = q.copy()
        q[free] += dq
    return q, False, max_iterations, history


def solve_static(model, *, system=None, tol: float = 1e-10, max_iterations: int | None = None,
                 max_rotation_increment: float = 1.0,
                 min_step: float = 1.0 / 1024, raise_on_failure: bool = True) -> StaticResult:
    """Static equilibrium of ``model`` under all its loads and gravity.

    Full Newton with the consistent tangent on the whole load first; only if that
    fails is the load applied in steps (halved on failure, doubled after a step
    that converged in at most 8 iterations), each started from the tangent
    (Euler) predictor of the last converged state.

    Parameters
    ----------
    model : Model
    system : discretisation, optional
        Re-use an existing discretisation of ``model``.
    tol : float
        Relative residual tolerance.
    max_iterations : int, optional
        Iterations allowed per load step (default: the discretisation's
        ``default_max_iterations``, 40 for Newton, more for fixed-point iterations).
    max_rotation_increment : float
        Cap on the largest nodal rotation change of one Newton update [rad].
    min_step : float
        Smallest load-factor increment before giving up.

    Raises
    ------
    NotConvergedError
        If no load path converges (unless ``raise_on_failure`` is False).
    """
    from flexflight.formulations import discretize

    t0 = time.perf_counter()
    system = discretize(model) if system is None else system
    if max_iterations is None:
        max_iterations = getattr(system, "default_max_iterations", 40)
    if not model.supports:
        from flexflight.errors import InputError

        raise InputError(model.source, "supports", "at least one support for a static analysis")
    q = system.initial_state()
    lam, step = 0.0, 1.0
    iterations, steps, history = 0, 0, []
    while lam < 1.0:
        target = min(1.0, lam + step)
        start = q if lam == 0.0 else _tangent_predictor(system, q, lam, target - lam)
        q_new, ok, its, hist = _newton(system, start, target, tol=tol, max_iterations=max_iterations,
                                        max_rotation_increment=max_rotation_increment)
        iterations += its
        history.append(hist)
        if ok:
            q, lam = q_new, target
            steps += 1
            if its <= 8:  # grow the step only after a quick convergence
                step = min(2 * step, 1.0)
        else:
            step /= 2
            if step < min_step:
                wall = time.perf_counter() - t0
                if raise_on_failure:
                    raise NotConvergedError(
                        f"static solution did not converge: load factor {lam:.4g} reached, "
                        f"step below {min_step:g} after {iterations} iterations",
                        iterations=iterations, residual=hist[-1])
                return StaticResult(converged=False, iterations=iterations, load_steps=steps, wall_s=wall,
                                    state=q, points=system.point_positions(q), residual_history=history,
                                    system=system)
    wall = time.perf_counter() - t0
    return StaticResult(converged=True, iterations=iterations, load_steps=steps, wall_s=wall, state=q,
                        points=system.point_positions(q), residual_history=history, system=system)
