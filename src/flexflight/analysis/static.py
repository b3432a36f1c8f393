"""Static equilibrium by Newton's method, with load stepping only when a full step fails."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from flexflight.errors import NotConvergedError
from flexflight.numerics import SimplifiedNewton, factorise, norm, on_unknowns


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
    try:
        dq = factorise(jac)(-dr_dlam)
    except RuntimeError:  # exactly singular: no predictor
        return q.copy()
    out = q.copy()
    if np.all(np.isfinite(dq)):
        out[free] += dlam * dq
    return out


class StaticProblem:
    r"""The static equilibrium r(q, lam) = 0 at a fixed load factor, as a problem of
    :class:`~flexflight.numerics.SimplifiedNewton` (full Newton: ``contraction=None``).

    ``system.static_residual(q, lam)`` gives (r, J, dr/dlam, floor) on the free unknowns,
    ``floor`` being the round-off level of r. The relative residual is
    :math:`\|r\| / \max(\|\lambda\, dr/d\lambda\|, \|r_0\|)`, r_0 the residual where the
    solve starts. Besides that relative residual at or below the tolerance, an iterate is
    accepted when the last update was below 1e-10 ||q|| (the solution is then known to ten
    digits) with the relative residual at most 1e-2: the residual has reached the floor set by
    the conditioning of the discrete equations, which for stiff axial terms
    (EA L_e^2 / EI ~ 1e7) lies far above 1e-10 of the load; or when ||r|| is at or below
    ``floor`` (an unloaded structure moved rigidly has no force scale). An update whose largest
    nodal rotation change (``system.rotation_increment(q, dq)``) exceeds ``max_rotation_increment``
    [rad] is scaled down to it (early iterations only, in practice; None: no cap). The Jacobian is sparse or
    dense (the s-beams' consistent tangent); one that is the matrix object of the last iteration (the
    constant K_s of ``SBeam(solver="fixed_point")``) is factorised once.
    """

    def __init__(self, system, lam, max_rotation_increment=None):
        self.system, self.lam = system, lam
        self.free = system.free_dofs
        self.rotation_increment = getattr(system, "rotation_increment", None) if max_rotation_increment else None
        self.max_rotation_increment = max_rotation_increment
        self.scale = None
        self.small_update = False
        self.factored = self.lu = None

    def residual(self, q):
        r, self.jac, dr_dlam, self.floor = self.system.static_residual(q, self.lam)
        self.rnorm = norm(r)
        if self.scale is None:
            self.scale = max(np.linalg.norm(self.lam * dr_dlam), self.rnorm, 1e-300)
        return r, self.rnorm / self.scale

    def converged(self, q, r, rel):
        return (self.small_update and rel <= 1e-2) or self.rnorm <= self.floor

    def factorise(self, q, r):
        if self.jac is not self.factored:  # the same matrix object (a constant Jacobian) keeps its factors
            try:
                self.lu = factorise(self.jac)
            except RuntimeError:  # exactly singular: no update (the solve ends unconverged)
                return lambda q, r: np.full(len(q), np.nan)
            self.factored = self.jac
        return on_unknowns(self.lu, self.free)

    def limit(self, q, dq):
        if self.rotation_increment is not None:
            big = self.rotation_increment(q, dq)
            if big > self.max_rotation_increment:
                dq = dq * (self.max_rotation_increment / big)
        self.small_update = norm(dq[self.free]) <= 1e-10 * max(norm(q), 1e-300)
        return dq


def newton_static(system, q, lam, *, tol, max_iterations, max_rotation_increment):
    """Full Newton on the static residual at load factor ``lam`` from ``q`` (:class:`StaticProblem`):
    diverging (relative residual above 1e12) and stagnating (from iteration 12 on, less than 10 %
    reduction over 4 iterations) solves end unconverged. A :class:`~flexflight.numerics.NewtonResult`."""
    newton = SimplifiedNewton(tol=tol, max_iterations=max_iterations, contraction=None, divergence=1e12,
                              stall=(12, 4, 0.9))
    return newton.solve(StaticProblem(system, lam, max_rotation_increment), q, raise_on_failure=False)


def solve_static(model, *, system=None, tol: float = 1e-10, max_iterations: int | None = None,
                 max_rotation_increment: float | None = None,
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
    max_rotation_increment : float, optional
        Cap on the largest nodal rotation change of one Newton update [rad] (default: the discretisation's
        ``default_max_rotation_increment``: 1 rad for a d-beam's rotation vector, 2 rad for an s-beam
        node's rotation; none for i-beams and the s-beams' fixed point).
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
    if max_rotation_increment is None:
        max_rotation_increment = getattr(system, "default_max_rotation_increment", None)
    if not model.supports:
        from flexflight.errors import InputError

        raise InputError(model.source, "supports", "at least one support for a static analysis")
    q = system.initial_state()
    lam, step = 0.0, 1.0
    iterations, steps, history = 0, 0, []
    while lam < 1.0:
        target = min(1.0, lam + step)
        start = q if lam == 0.0 else _tangent_predictor(system, q, lam, target - lam)
        res = newton_static(system, start, target, tol=tol, max_iterations=max_iterations,
                            max_rotation_increment=max_rotation_increment)
        its, hist = res.iterations, list(res.history)
        iterations += its
        history.append(hist)
        if res.converged:
            q, lam = res.x, target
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
