r"""Aeroelastic analyses of a clamped wing: static equilibrium, stability (flutter, divergence), gusts.

* :func:`equilibrium` -- the nonlinear static aeroelastic state at a speed, density and
  root angle, with gravity and the model's loads: Newton on the element forces and the
  aerodynamic states (velocities zero), exact Jacobian, speed continuation on failure.
* :func:`stability` -- eigenvalues of the linearisation :math:`E\,\delta\dot y = J\,\delta y`
  about that equilibrium (dense generalised eigenproblem).
* :func:`flutter_sweep` -- eigenvalues over a speed range with mode tracking (V-g / V-f data),
  the flutter speed and frequency (an oscillatory mode's real part crossing zero) and the
  divergence speed (a real eigenvalue crossing zero), both refined by bisection on the
  speed. About deformed equilibria (gravity, root angle, loads) this is nonlinear flutter.
* :func:`nonlinear_flutter` -- flutter speed against tip deflection, the deflection set by a
  tip force (``load_scale`` of the model's loads).
* :func:`gust_response` -- the time response from equilibrium through a gust, implicit
  mid-point on structure and aerodynamics together.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sl
import scipy.sparse.linalg as spla
from scipy.optimize import linear_sum_assignment

from flexflight.aero.system import AeroelasticSystem
from flexflight.errors import NotConvergedError
from flexflight.numerics import SimplifiedNewton, factorise, norm, on_unknowns

#: eigenvalues with |Im| below this [rad/s] are treated as real (divergence, aerodynamic lags)
REAL_TOL = 1e-6
#: oscillatory modes considered for flutter: frequency range [rad/s] (the upper bound drops the
#: numerically stiff extension and shear branches)
FREQ_RANGE = (1e-3, 1e3)
#: a mode is unstable when Re(lambda) > NEUTRAL |lambda|: modes the air does not damp at all (in-plane
#: bending without drag) sit at round-off level on either side of zero
NEUTRAL = 1e-8


@dataclass(frozen=True)
class Equilibrium:
    y: np.ndarray
    iterations: int
    load_steps: int
    system: AeroelasticSystem
    #: passes of the vortex lattice's correction (0: strip theory)
    lattice_passes: int = 0

#: the lattice's correction has converged when its induced velocity changes by less than this x the speed
LATTICE_TOL = 1e-9
#: at most this many lattice passes
LATTICE_PASSES = 60


def equilibrium(system: AeroelasticSystem, *, y0=None, load_scale: float = 1.0, tol: float = 1e-10,
                max_iterations: int = 30, max_halvings: int = 8) -> Equilibrium:
    """Static aeroelastic equilibrium of ``system`` (raises NotConvergedError if none is found).

    ``system``: an intrinsic-beam :class:`AeroelasticSystem` or a strain-based
    :class:`~flexflight.aero.sbeam_system.SBeamAeroelasticSystem` (both state their static rows and
    unknowns, ``static_rows`` and ``free_dofs``, and their ``velocity_dofs``, zero at rest)."""
    newton = SimplifiedNewton(tol=tol, max_iterations=max_iterations, contraction=None)
    target_wind = np.array(system.wind, float)
    target_speed = float(np.linalg.norm(target_wind))
    y = system.initial_state() if y0 is None else np.array(y0, float)
    y[system.velocity_dofs] = 0.0
    total_it, steps, halvings = 0, 0, 0
    done, dlam = 0.0, 1.0  # fraction of the speed and loads reached, and the next increment
    try:
        while done < 1.0:
            lam = min(1.0, done + dlam)
            system.set_air(wind=lam * target_wind)
            res = newton.solve(EquilibriumProblem(system, lam * load_scale), y, raise_on_failure=False)
            total_it += res.iterations
            if res.converged:
                y, done, steps = res.x, lam, steps + 1
                dlam = min(1.0 - done, 2 * dlam) if done < 1.0 else dlam
            else:
                halvings += 1
                if halvings > max_halvings:
                    raise NotConvergedError(
                        f"static aeroelastic equilibrium at {target_speed:.6g} m/s not found "
                        f"(stalled at {done * 100:.3g} % of the speed and loads)", iterations=total_it)
                dlam *= 0.5
    finally:
        system.set_air(wind=target_wind)
    passes = 0
    if getattr(system, "lattice", None) is not None:
        y, passes, total_it = _lattice_fixed_point(system, newton, y, load_scale, target_speed, total_it)
    return Equilibrium(y=y, iterations=total_it, load_steps=steps, system=system, lattice_passes=passes)


def _lattice_fixed_point(system, newton, y, load_scale, speed, total_it):
    """The equilibrium with the vortex lattice's induced velocity of its own deformed shape: the lattice on the
    equilibrium's shape, its induced velocity set as the strips' air, the equilibrium again (Newton from the
    last), until the induced velocity changes by less than :data:`LATTICE_TOL` x the speed (a fixed point: the
    correction is a small part of the load, so it contracts fast). Returns (y, passes, Newton iterations)."""
    system.set_air(induced=None)
    previous = np.zeros((system.strip.na, 3))
    for passes in range(1, LATTICE_PASSES + 1):
        induced = system.induced_velocity(y)
        change = np.abs(induced - previous).max()
        system.set_air(induced=induced)
        if change <= LATTICE_TOL * max(speed, 1e-12):
            return y, passes, total_it
        res = newton.solve(EquilibriumProblem(system, load_scale), y, raise_on_failure=False)
        total_it += res.iterations
        if not res.converged:
            raise NotConvergedError(f"static aeroelastic equilibrium at {speed:.6g} m/s with the vortex lattice "
                                    f"not found (pass {passes})", iterations=total_it)
        y, previous = res.x, induced
    raise NotConvergedError(f"the vortex lattice's correction at {speed:.6g} m/s did not settle in "
                            f"{LATTICE_PASSES} passes (last change {change:.3g} m/s)", iterations=total_it)


class EquilibriumProblem:
    """The static aeroelastic equations of ``system`` (its ``static_rows`` of r(y) at rest, on its
    ``free_dofs``) as a problem of :class:`~flexflight.numerics.SimplifiedNewton` (full Newton).

    The relative residual is ||r|| over the larger of ||r_0|| (where the solve starts) and the
    force level of :func:`_force_scale`. Each Newton update is backtracked on the residual norm:
    halved (at most five times, to 1/32) until the norm falls."""

    def __init__(self, system, load_scale):
        self.system, self.load_scale = system, load_scale
        self.rows, self.unknowns = system.static_rows, system.free_dofs
        self.scale = None

    def _rows(self, y, jacobian):
        r, jac = self.system.rhs(y, 0.0, jacobian=jacobian, load_scale=self.load_scale, include_inertia=False)
        return r[self.rows], jac

    def residual(self, y):
        res, self.jac = self._rows(y, True)
        self.norm = norm(res)
        if self.scale is None:
            self.scale = max(self.norm, _force_scale(self.system, y, self.load_scale))
        return res, self.norm / self.scale

    def factorise(self, y, res):
        try:
            lu = factorise(self.jac[self.rows][:, self.unknowns].tocsc())
        except RuntimeError:  # exactly singular: no update (the solve ends unconverged)
            return lambda y, r: np.full(len(y), np.nan)
        return on_unknowns(lu, self.unknowns)

    def limit(self, y, dy):
        if not np.all(np.isfinite(dy)):
            return dy
        step = 1.0
        for _ in range(6):
            trial = step * dy
            if norm(self._rows(y - trial, False)[0]) < self.norm or step < 0.05:
                return trial
            step *= 0.5
        return trial


def _force_scale(system, y, load_scale):
    """A force level for relative convergence: weight, applied loads and q c per strip (N)."""
    beam, st = system.beam, system.strip
    w = np.abs(beam.node_mass[:, 0, 0]).sum() * np.linalg.norm(beam.gravity)
    applied = load_scale * (np.abs(beam.follower_load).sum() + np.abs(beam.dead_load).sum())
    q = 0.5 * st.rho * np.linalg.norm(system.wind) ** 2 * np.sum(st.chord * st.width)
    return max(w + applied + q, 1e-12)


@dataclass(frozen=True)
class Stability:
    speed: float
    eigenvalues: np.ndarray  # all eigenvalues
    oscillatory: np.ndarray  # Im > 0 within FREQ_RANGE, by frequency
    real: np.ndarray  # real eigenvalues
    equilibrium: Equilibrium


def stability(system: AeroelasticSystem, *, eq: Equilibrium | None = None, load_scale: float = 1.0) -> Stability:
    """Eigenvalues of the aeroelastic system linearised about its static equilibrium."""
    eq = equilibrium(system, load_scale=load_scale) if eq is None else eq
    _, jac = system.rhs(eq.y, 0.0, load_scale=load_scale)
    lam = sl.eigvals(spla.splu(system.E.tocsc()).solve(jac.toarray()))  # E is regular: a standard eigenproblem
    lam = lam[np.isfinite(lam)]
    osc = lam[(lam.imag > REAL_TOL) & (np.abs(lam) > FREQ_RANGE[0]) & (lam.imag < FREQ_RANGE[1])]
    osc = osc[np.argsort(osc.imag)]
    real = np.sort(lam[np.abs(lam.imag) <= REAL_TOL].real)
    return Stability(speed=system.speed, eigenvalues=lam, oscillatory=osc, real=real, equilibrium=eq)


@dataclass
class FlutterResult:
    speeds: np.ndarray
    frequencies: np.ndarray  # (n_speeds, n_modes) rad/s, tracked
    dampings: np.ndarray  # (n_speeds, n_modes) real parts [1/s]
    damping_ratios: np.ndarray
    flutter_speed: float | None
    flutter_frequency: float | None
    flutter_mode: int | None
    divergence_speed: float | None
    tip_displacement: np.ndarray  # (n_speeds, 3) at the equilibria
    wall_s: float
    equilibria_iterations: int

    def as_dict(self) -> dict:
        f = lambda v: None if v is None else float(v)  # noqa: E731
        return {
            "flutter_speed_m_s": f(self.flutter_speed),
            "flutter_frequency_rad_s": f(self.flutter_frequency),
            "flutter_mode": self.flutter_mode,
            "divergence_speed_m_s": f(self.divergence_speed),
            "speeds_m_s": [float(u) for u in self.speeds],
            "frequencies_rad_s": self.frequencies.tolist(),
            "real_parts_1_s": self.dampings.tolist(),
            "damping_ratios": self.damping_ratios.tolist(),
            "tip_displacement_m": self.tip_displacement.tolist(),
            "wall_s": self.wall_s,
        }


def _make(model, speed, kw):
    return AeroelasticSystem(model, speed=speed, gust=None, **kw)


class ModeCountError(ValueError):
    """The wing has fewer oscillatory modes than a flutter sweep was asked to track (``available`` of them)."""

    def __init__(self, wanted: int, available: int, speed: float):
        self.wanted, self.available, self.speed = wanted, available, speed
        super().__init__(f"fewer than {wanted} oscillatory modes at {speed} m/s ({available})")


def flutter_sweep(model, speeds=None, *, n_modes: int = 6, load_scale: float = 1.0, refine: bool = True,
                  tip: str | None = None, xtol: float = 1e-4, on_speed=None, **system_kw) -> FlutterResult:
    """Flutter and divergence of the clamped wing over ``speeds`` (default: the model's ``flutter_speeds``).

    ``on_speed(k, n, speed)``, if given, is called before each of the ``n`` sweep speeds (progress).

    The ``n_modes`` lowest oscillatory modes at the first speed are tracked from speed to
    speed (assignment on the eigenvalue distance). The flutter speed is the lowest speed at
    which a tracked mode's real part turns positive, found by bisection between the sweep
    speeds to a relative ``xtol``; likewise divergence, for the largest real eigenvalue.
    """
    t0 = time.perf_counter()
    if speeds is None:
        if model.aero is None or model.aero.flutter_speeds is None:
            raise ValueError("no speeds given and the model has no aero.flutter_speeds")
        a, b, n = model.aero.flutter_speeds
        speeds = np.linspace(a, b, n)
    speeds = np.asarray(speeds, float)
    tip = tip or tip_point(model)
    y_prev = None
    tracked, reals, tips = [], [], []
    its = 0
    for k, u in enumerate(speeds):
        if on_speed is not None:
            on_speed(k, len(speeds), float(u))
        sysu = _make(model, u, system_kw)
        eq = equilibrium(sysu, y0=y_prev, load_scale=load_scale)
        its += eq.iterations
        y_prev = eq.y
        st = stability(sysu, eq=eq, load_scale=load_scale)
        osc = st.oscillatory
        if not tracked:
            # start from the structural modes: the eigenvalues nearest the in-vacuo ones (this
            # keeps aerodynamic-state eigenvalues, e.g. Peters' inflow, out of the tracked set)
            vac = _in_vacuo(sysu, eq.y, load_scale)[:n_modes]
            if len(vac) < n_modes or len(osc) < n_modes:
                raise ModeCountError(n_modes, min(len(vac), len(osc)), float(u))
            ri, ci = linear_sum_assignment(np.abs(vac[:, None] - osc[None, :]))
            cur = np.empty(n_modes, dtype=complex)
            cur[ri] = osc[ci]
        else:
            prev = tracked[-1]
            cost = np.abs(prev[:, None] - osc[None, :])
            ri, ci = linear_sum_assignment(cost)
            cur = np.empty(n_modes, dtype=complex)
            cur[ri] = osc[ci]
        tracked.append(cur)
        reals.append(st.real.max() if len(st.real) else -np.inf)
        tips.append(sysu.point_positions(eq.y)[tip] - model.points[tip])
    lam = np.array(tracked)
    reals = np.array(reals)
    freq, damp = lam.imag, lam.real
    ratio = -damp / np.abs(lam)
    flutter = fmode = ffreq = None
    unstable = damp > NEUTRAL * np.abs(lam)
    for k in range(1, len(speeds)):
        crossing = np.nonzero(~unstable[k - 1] & unstable[k])[0]
        if len(crossing):
            j = int(crossing[np.argmin(np.abs(damp[k - 1, crossing]))]) if len(crossing) > 1 else int(crossing[0])
            fmode = j
            if refine:
                flutter, ffreq = _bisect_flutter(model, speeds[k - 1], speeds[k], lam[k - 1, j], load_scale,
                                                 system_kw, xtol)
            else:
                s = damp[k - 1, j] / (damp[k - 1, j] - damp[k, j])
                flutter = speeds[k - 1] + s * (speeds[k] - speeds[k - 1])
                ffreq = freq[k - 1, j] + s * (freq[k, j] - freq[k - 1, j])
            break
    divergence = None
    for k in range(1, len(speeds)):
        if reals[k - 1] <= 0 < reals[k]:
            divergence = (_bisect(lambda u: _max_real(model, u, load_scale, system_kw), speeds[k - 1], speeds[k],
                                  xtol) if refine else
                          speeds[k - 1] + reals[k - 1] / (reals[k - 1] - reals[k]) * (speeds[k] - speeds[k - 1]))
            break
    return FlutterResult(speeds=speeds, frequencies=freq, dampings=damp, damping_ratios=ratio,
                         flutter_speed=flutter, flutter_frequency=ffreq, flutter_mode=fmode,
                         divergence_speed=divergence, tip_displacement=np.array(tips),
                         wall_s=time.perf_counter() - t0, equilibria_iterations=its)


def _in_vacuo(system, y, load_scale):
    """Oscillatory eigenvalues of the beam alone about the structural part of ``y``, by frequency."""
    beam = system.beam
    _, jac = beam.rhs(y[: system.n_s], 0.0, load_scale=load_scale)
    lam = sl.eigvals(spla.splu(beam.E.tocsc()).solve(jac.toarray()))
    lam = lam[np.isfinite(lam) & (lam.imag > REAL_TOL) & (lam.imag < FREQ_RANGE[1])]
    return lam[np.argsort(lam.imag)]


def tip_point(model) -> str:
    """The named point farthest from the support (the wing tip)."""
    root = model.points[model.supports[0].point]
    return max(model.points, key=lambda k: np.linalg.norm(model.points[k] - root))


def _max_real(model, u, load_scale, kw):
    st = stability(_make(model, u, kw), load_scale=load_scale)
    return st.real.max() if len(st.real) else -np.inf


def _bisect(fun, a, b, xtol):
    fa = fun(a)
    while (b - a) > xtol * max(abs(b), 1.0):
        m = 0.5 * (a + b)
        fm = fun(m)
        if (fm > 0) == (fa > 0):
            a, fa = m, fm
        else:
            b = m
    return 0.5 * (a + b)


def _bisect_flutter(model, a, b, lam_a, load_scale, kw, xtol):
    """Bisection on the real part of the mode continued from ``lam_a`` at speed ``a``."""
    ref = lam_a
    freq = lam_a.imag
    while (b - a) > xtol * max(abs(b), 1.0):
        m = 0.5 * (a + b)
        osc = stability(_make(model, m, kw), load_scale=load_scale).oscillatory
        lm = osc[np.argmin(np.abs(osc - ref))]
        if lm.real > 0:
            b = m
        else:
            a, ref = m, lm
        freq = lm.imag
    return 0.5 * (a + b), freq


def nonlinear_flutter(model, load_scales, speeds=None, **kw) -> list[dict]:
    """Flutter speed against tip deflection: one sweep per ``load_scale`` of the model's loads."""
    out = []
    for ls in load_scales:
        res = flutter_sweep(model, speeds, load_scale=ls, **kw)
        tip = None
        if res.flutter_speed is not None:
            sysu = _make(model, res.flutter_speed, {k: v for k, v in kw.items() if k not in ("n_modes", "tip",
                                                                                          "refine", "xtol")})
            eq = equilibrium(sysu, load_scale=ls)
            name = kw.get("tip") or tip_point(model)
            tip = (sysu.point_positions(eq.y)[name] - model.points[name]).tolist()
        out.append({"load_scale": float(ls), "flutter_speed_m_s": res.flutter_speed,
                    "flutter_frequency_rad_s": res.flutter_frequency, "tip_displacement_m": tip})
    return out


@dataclass
class GustResponse:
    t: np.ndarray
    tip_displacement: np.ndarray  # (n, 3) relative to the undeformed tip
    root_load: np.ndarray  # (n, 6) global force and moment on the root
    iterations: np.ndarray
    wall_s: float
    y: np.ndarray


def gust_response(system: AeroelasticSystem, *, t_end: float, dt: float, tol: float = 1e-8,
                  max_iterations: int = 30, output_every: int = 1, on_step=None) -> GustResponse:
    """Time response of the wing from its static equilibrium (without the gust) through ``system.gust``.

    ``on_step(t, y)`` is called at every output time (results written as they come). With the vortex lattice
    (``system.lattice``) its induced velocity is recomputed after every step from the state just reached and
    held through the next: the steady lattice's correction one step behind (every step is an output step).
    """
    from flexflight.analysis.dynamics import implicit_midpoint

    lattice = getattr(system, "lattice", None) is not None
    if lattice and output_every != 1:
        raise ValueError("a gust response with the vortex lattice updates it at every step: output_every = 1")
    user_step = on_step

    def on_step(t, y):
        if lattice:
            system.set_air(induced=system.induced_velocity(y, t))
        if user_step is not None:
            user_step(t, y)

    t0 = time.perf_counter()
    gust = system.gust
    system.set_air(gust=None)
    try:  # the undisturbed steady state: a field already over the wing at t = 0 acts from then on
        eq = equilibrium(system)
    finally:
        system.set_air(gust=gust)
    if lattice:
        system.set_air(induced=system.induced_velocity(eq.y, 0.0))  # the gust at t = 0 included
    hist = implicit_midpoint(system.model, system, t_end=t_end, dt=dt, x0=eq.y, tol=tol,
                              max_iterations=max_iterations, load_factor=None, output_every=output_every,
                              t_start=t0, on_step=on_step)
    tip = tip_point(system.model)
    x0 = system.model.points[tip]
    disp = np.array([system.point_positions(y)[tip] - x0 for y in hist.q])
    roots = np.array([system.root_load(y, t) for y, t in zip(hist.q, hist.t)])
    return GustResponse(t=hist.t, tip_displacement=disp, root_load=roots, iterations=hist.iterations,
                        wall_s=time.perf_counter() - t0, y=hist.q)
