r"""Stability of the free-flying aircraft about its level-flight trim: a linear state space, its modes and names.

:func:`linearise` trims the aircraft (:meth:`FlightSimulation.trim`) and linearises its flight dynamics there:

    ẋ = A x + B u,   x = (u, v, w, p, q, r, φ, θ, ψ, h),   u = (elevator, aileron, rudder, throttle)

body axes (JSBSim's: x forward, y right, z down), SI (m/s, rad/s, rad, m), about the trimmed state. Each column
of A and B is a central difference of JSBSim's own state derivatives (u̇ … ṗ … from ``accelerations/*``, the
Euler rates and ḣ from ``velocities/*``) at an initial condition (``run_ic``: JSBSim's forces and derivatives at
that state, time not advancing), as JSBSim's ``FGLinearization`` does; the step is :data:`FD_STEP` of each
state's scale (:data:`SCALES`), where the central difference's truncation (the aerodynamic tables are piecewise
linear in α: one table interval is 1°) and round-off are both below 1e-7 of the derivative.

- **Propellers**: at their steady state at every perturbed state (:meth:`JSBSimModel.settle_propellers`): the
  shaft's time constant (0.2–0.4 s on the Patil HALE) is well apart from the flight modes, so the propeller speed
  is residualised (JSBSim's ``FGLinearization`` keeps it as a state; its shaft eigenvalues are not reported).
- **Rigid** (``rigid=True``): JSBSim's model of the rigid aircraft alone.
- **Flexible** (default): the wings at their static aeroelastic equilibrium at every perturbed state (the
  flexible trim's :meth:`FlightSimulation.settle_static`: their deformed masses and their loads, flexible less
  the undeformed wing's which JSBSim's tables hold, handed to JSBSim): the quasi-static aeroelastic aircraft,
  its structural modes residualised (mean axes). The wings' rate and apparent-mass terms are JSBSim's tables'
  of the undeformed wing.

:func:`modes` names every eigenvalue from its eigenvector (``phugoid``, ``short_period`` or, overdamped,
``short_period_fast`` and ``short_period_slow``, ``dutch_roll``, ``roll``, ``spiral``, ``heading``, ``altitude``).
No structural or aerodynamic-lag states are in this model: the wings' dynamic modes (``flexflight flutter`` for
the clamped wing) and their coupling with the body are not linearised here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexflight.flight import units
from flexflight.flight.simulation import FlightSimulation

STATE_NAMES = ("u", "v", "w", "p", "q", "r", "phi", "theta", "psi", "h")
STATE_UNITS = ("m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s", "rad", "rad", "rad", "m")
INPUT_NAMES = ("elevator", "aileron", "rudder", "throttle")
#: JSBSim's initial-condition property of each state and its factor from SI
_IC = (("ic/u-fps", 1 / units.FT), ("ic/v-fps", 1 / units.FT), ("ic/w-fps", 1 / units.FT),
       ("ic/p-rad_sec", 1.0), ("ic/q-rad_sec", 1.0), ("ic/r-rad_sec", 1.0), ("ic/phi-rad", 1.0),
       ("ic/theta-rad", 1.0), ("ic/psi-true-rad", 1.0), ("ic/h-sl-ft", 1 / units.FT))
#: JSBSim's derivative of each state and its factor to SI
_DERIV = (("accelerations/udot-ft_sec2", units.FT), ("accelerations/vdot-ft_sec2", units.FT),
          ("accelerations/wdot-ft_sec2", units.FT), ("accelerations/pdot-rad_sec2", 1.0),
          ("accelerations/qdot-rad_sec2", 1.0), ("accelerations/rdot-rad_sec2", 1.0),
          ("velocities/phidot-rad_sec", 1.0), ("velocities/thetadot-rad_sec", 1.0),
          ("velocities/psidot-rad_sec", 1.0), ("velocities/h-dot-fps", units.FT))
#: the scale of each state (velocities: the speed; rates [rad/s], angles [rad], altitude [m]) and of each input
SCALES = (None, None, None, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 100.0)
INPUT_SCALES = (0.1, 0.1, 0.1, 0.1)
#: the central differences' step, a fraction of each state's scale
FD_STEP = 1e-5
_LONGITUDINAL = (0, 2, 4, 7)
#: [1/s] the heading's and altitude's roots are below this (the slowest flight mode of the HALE is 0.05)
NEUTRAL = 1e-3
_LATERAL = (1, 3, 5, 6)


@dataclass(frozen=True, kw_only=True)
class StabilityModel:
    """dx/dt = A x + B u about the trim (module docstring); ``trim``: :class:`~flexflight.flight.simulation.Trim`."""

    A: np.ndarray
    B: np.ndarray
    state_names: tuple
    input_names: tuple
    trim: object
    rigid: bool

    def state_space(self):
        """The python-control ``StateSpace`` with named states and inputs, every state an output (needs the
        ``stability`` extra: ``pip install flexflight[stability]``)."""
        import control

        return control.ss(self.A, self.B, np.eye(len(self.state_names)), np.zeros((len(self.state_names),
                          len(self.input_names))), states=list(self.state_names), inputs=list(self.input_names),
                          outputs=list(self.state_names))

    def save_npz(self, path):
        np.savez(path, A=self.A, B=self.B, state_names=np.array(self.state_names),
                 input_names=np.array(self.input_names))


def _state(fdm) -> np.ndarray:
    return np.array([fdm[p] / f for p, f in _IC])


def _set_state(fdm, x):
    for (p, f), v in zip(_IC, x):
        fdm[p] = v * f


def linearise(sim: FlightSimulation, speed: float, *, rigid: bool = False) -> StabilityModel:
    """The aircraft of ``sim`` (a :class:`FlightSimulation`, flexible or not; ``rigid``: JSBSim's rigid aircraft)
    trimmed in level flight at ``speed`` [m/s] and linearised there (module docstring)."""
    trim = sim.trim(speed, flexible=not rigid)
    jsb, fdm = sim.jsb, sim.jsb.fdm
    x0 = _state(fdm)
    controls0 = dict(sim.controls)
    throttle0 = sim.throttle
    flexible = not rigid and sim.step is not None
    scales = np.array([speed if s is None else s for s in SCALES])

    def derivative(x, controls, throttle):
        _set_state(fdm, x)
        jsb.set_controls(controls, throttle)
        fdm.run_ic()
        if jsb.n_engines:
            jsb.settle_propellers()
        if flexible:
            # the wings' static equilibrium in the state without its rates (settle_static's increment is the
            # deformed wings' loads at rest in the body less the undeformed ones' in JSBSim's motion: with rates
            # it would take the undeformed wings' rate damping back out of JSBSim's tables), then the rates back
            rates = np.array(x, float)
            rates[3:6] = 0.0
            _set_state(fdm, rates)
            fdm.run_ic()
            sim.settle_static(controls)
            _set_state(fdm, x)
            fdm.run_ic()
        return np.array([fdm[p] * f for p, f in _DERIV])

    n = len(STATE_NAMES)
    a = np.zeros((n, n))
    for j in range(n):
        e = np.zeros(n)
        e[j] = FD_STEP * scales[j]
        a[:, j] = (derivative(x0 + e, controls0, throttle0) - derivative(x0 - e, controls0, throttle0)) / (2 * e[j])
    b = np.zeros((n, len(INPUT_NAMES)))
    for j, name in enumerate(INPUT_NAMES):
        d = FD_STEP * INPUT_SCALES[j]
        out = []
        for sign in (1.0, -1.0):
            c, t = dict(controls0), throttle0
            if name == "throttle":
                t = throttle0 + sign * d
            else:
                c[name] = c.get(name, 0.0) + sign * d
            out.append(derivative(x0, c, t))
        b[:, j] = (out[0] - out[1]) / (2 * d)
    derivative(x0, controls0, throttle0)  # JSBSim and the wings back at the trim
    return StabilityModel(A=a, B=b, state_names=STATE_NAMES, input_names=INPUT_NAMES, trim=trim, rigid=rigid)


def modes(a: np.ndarray, speed: float) -> list[dict]:
    """Every eigenvalue of ``a`` (one of each complex pair, Im > 0) with its natural frequency, damping ratio and
    name from its eigenvector, slowest first. The eigenvector's states are weighed dimensionless (velocities and
    the altitude over the ``speed``, angles and rates as they are): its largest is its dominant state.

    - ``heading``: a root of magnitude under :data:`NEUTRAL` dominated by ψ (zero: nothing depends on it);
      ``altitude``: one dominated by h (the density gradient).
    - longitudinal (u, w, q, θ outweigh v, p, r, φ): a pair dominated by u or θ is the ``phugoid``, one dominated
      by w or q the ``short_period``; real roots dominated by w or q are an overdamped short period
      (``short_period_fast``, ``short_period_slow``), others ``longitudinal_real_k``.
    - lateral: the pair is the ``dutch_roll``; real roots ``roll`` (the faster) and ``spiral``.
    Names that would repeat get a number."""
    lam, vec = np.linalg.eig(a)
    w = np.array([1 / speed] * 3 + [1.0] * 6 + [1 / speed])
    named = []
    lon_real, lat_real = [], []
    for k, ev in enumerate(lam):
        if ev.imag < -1e-12:
            continue
        mag = np.abs(vec[:, k]) * w
        dominant = STATE_NAMES[int(np.argmax(mag))]
        longitudinal = mag[list(_LONGITUDINAL)].sum() >= mag[list(_LATERAL)].sum()
        oscillatory = abs(ev.imag) > 1e-9
        if dominant == "psi" and abs(ev) < NEUTRAL:
            named.append(("heading", ev))
        elif dominant == "h" and abs(ev) < NEUTRAL:
            named.append(("altitude", ev))
        elif longitudinal and oscillatory:
            named.append(("phugoid" if dominant in ("u", "theta", "h") else "short_period", ev))
        elif longitudinal:
            (lon_real if dominant in ("w", "q") else named).append(
                ev if dominant in ("w", "q") else ("longitudinal_real", ev))
        elif oscillatory:
            named.append(("dutch_roll", ev))
        else:
            lat_real.append(ev)
    lon_real.sort(key=lambda e: -abs(e))
    for k, ev in enumerate(lon_real):
        named.append((["short_period_fast", "short_period_slow"][k] if len(lon_real) == 2 and k < 2
                      else "short_period_real", ev))
    lat_real.sort(key=lambda e: -abs(e))
    for k, ev in enumerate(lat_real):
        named.append((["roll", "spiral"][k] if k < 2 else "lateral_real", ev))
    counts = {}
    for name, _ in named:
        counts[name] = counts.get(name, 0) + 1
    seen, out = {}, []
    for name, ev in sorted(named, key=lambda m: abs(m[1])):
        if counts[name] > 1:
            seen[name] = seen.get(name, 0) + 1
            name = f"{name}_{seen[name]}"
        wn = float(abs(ev))
        out.append({"name": name, "eigenvalue": [float(ev.real), float(ev.imag)],
                    "frequency_hz": float(abs(ev.imag)) / (2 * np.pi),
                    "natural_frequency_rad_s": wn, "damping_ratio": float(-ev.real / wn) if wn > 0 else 0.0,
                    "period_s": float(2 * np.pi / abs(ev.imag)) if abs(ev.imag) > 1e-9 else None})
    return out


def trim_summary(trim, tip=None) -> dict:
    """The trim as ``flexflight run`` reports it."""
    return {"speed_m_s": trim.speed, "altitude_m": trim.altitude, "alpha_deg": float(np.degrees(trim.alpha)),
            "elevator_deg": float(np.degrees(trim.elevator)), "throttle": trim.throttle, "flexible": trim.flexible,
            "tip_displacement_m": trim.tip_displacement, "propeller_rpm": list(trim.propeller_rpm)}


def stability_report(path, *, speeds=None, altitude=None, rigid: bool = False, stiffness_scale: float | None = None,
                     npz=None) -> dict:
    """``flexflight stability``: the scenario (a ``.toml`` with an ``aircraft`` key) or aircraft (its folder or
    ``aircraft.toml``) at ``speeds`` [m/s] (default: the scenario's speed, or 25 m/s) and ``altitude`` [m]
    (default: the scenario's, or 20 km), rigid or flexible (module docstring). One speed: {``trim``, ``modes``,
    ``state_names``, ``input_names``}; several: {``speeds``: one such entry per speed, ``instabilities``: per
    mode name, the first speed of the sweep at which its real part is positive}. ``npz``: A, B and the names of
    the (first) linearisation written there."""
    from pathlib import Path

    from flexflight.errors import InputError
    from flexflight.flight.aircraft import load_aircraft
    from flexflight.flight.scenario import load_scenario
    from flexflight.tables import read_toml

    p = Path(path)
    scenario = None
    if p.is_file() and "aircraft" in read_toml(p):
        scenario = load_scenario(p)
        aircraft_file = scenario.aircraft_path
    else:
        aircraft_file = p / "aircraft.toml" if p.is_dir() else p
        if not aircraft_file.is_file():
            raise InputError(str(path), "<file>", "a scenario file or an aircraft folder (or its aircraft.toml)")
    aircraft = load_aircraft(aircraft_file)
    if altitude is None:
        altitude = scenario.altitude if scenario is not None else 20000.0
    if speeds is None:
        speeds = [scenario.speed if scenario is not None else 25.0]
    if stiffness_scale is None:
        stiffness_scale = scenario.stiffness_scale if scenario is not None else 1.0
    entries = []
    for k, v in enumerate(speeds):
        sim = FlightSimulation(aircraft, altitude=float(altitude), flexible=not rigid,
                               inertial_coupling=None if rigid else False, stiffness_scale=stiffness_scale)
        model = linearise(sim, float(v), rigid=rigid)
        if k == 0 and npz is not None:
            model.save_npz(npz)
        entries.append({"speed_m_s": float(v), "trim": trim_summary(model.trim), "modes": modes(model.A, float(v)),
                        "state_names": list(STATE_NAMES), "input_names": list(INPUT_NAMES)})
    if len(entries) == 1:
        return {"rigid": rigid, **entries[0]}
    first = {}
    for e in entries:
        for m in e["modes"]:
            if m["eigenvalue"][0] > 0 and m["name"] not in first and m["name"] != "heading":
                first[m["name"]] = e["speed_m_s"]
    return {"rigid": rigid, "speeds": entries,
            "instabilities": [{"mode": n, "speed_m_s": s} for n, s in first.items()]}


def fit_oscillation(t, y, guess) -> complex:
    """The eigenvalue σ + iω of the damped oscillation in the history ``y(t)``: a least-squares fit of
    c₀ + c₁ e^{r t} + e^{σ t} (a cos ωt + b sin ωt) (variable projection: the c, a, b linear, σ, ω, r by
    ``scipy.optimize.least_squares``), the real exponential taking up a slower or faster aperiodic mode.
    ``guess``: a first σ + iω (e.g. the linearised one). Recovers the linear model's own phugoid from its
    simulated history within 1e-9 (tests/test_stability.py)."""
    from scipy.optimize import least_squares

    t = np.asarray(t, float) - float(t[0])
    y = np.asarray(y, float)

    def basis(p):
        s, w, r = p
        return np.array([np.ones_like(t), np.exp(r * t), np.exp(s * t) * np.cos(w * t),
                         np.exp(s * t) * np.sin(w * t)]).T

    def residual(p):
        m = basis(p)
        c, *_ = np.linalg.lstsq(m, y, rcond=None)
        return m @ c - y

    g = complex(guess)
    s, w, _ = least_squares(residual, [g.real, abs(g.imag), -0.02]).x
    return complex(s, abs(w))
