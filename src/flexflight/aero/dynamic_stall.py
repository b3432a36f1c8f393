r"""Leishman-Beddoes dynamic stall on a strip, in continuous time (incompressible).

Leishman & Beddoes (1989), "A semi-empirical model for dynamic stall", J. American Helicopter Society
34(3), 3-17, written as state equations so that its states join the monolithic aeroelastic system like
the strips' Wagner and Küssner states. Rates are per second; :math:`\dot s = u_t/b` converts the model's
time constants (semichords travelled) to seconds.

* **Attached flow** (the indicial response): the strip's effective angle :math:`\alpha_e`
  (:mod:`flexflight.aero.strip`: Wagner's function on the three-quarter-chord wash, or Peters' inflow, or
  quasi-steady) with the strip's apparent mass as the impulsive part -- incompressible Leishman-Beddoes.
* **Leading-edge pressure lag**: :math:`\dot\alpha' = \dot s\,(\alpha_e - \alpha')/T_p`, the lagged normal
  force :math:`c_n' = c_{n\alpha}(\alpha' - \alpha_0)`.
* **Trailing-edge separation** (Kirchhoff): the static separation point :math:`f(\alpha)` (below), the
  boundary-layer lag :math:`\dot f'' = \dot s\,(f(\alpha') - f'')/T_f`, and
  :math:`c_n^f = c_{n\alpha}(\alpha_e - \alpha_0)\,K_N`, :math:`K_N = \big((1 + \sqrt{f''})/2\big)^2`,
  chord force :math:`c_c = \eta\,c_{n\alpha}(\alpha_e - \alpha_0)^2\sqrt{f''}`, moment about the
  aerodynamic centre :math:`c_m^f = c_{m0} + c_n^f\,(K_0 + K_1(1 - f'') + K_2\sin(\pi f''^2))`.
* **Leading-edge vortex**: the lift the separation removes, :math:`C_v = c_{n\alpha}(\alpha_e - \alpha_0)
  (1 - K_N)`, feeds the vortex lift :math:`\dot c_{nv} = g\,\dot C_v - \dot s\,c_{nv}/T_v'` while the
  leading edge is separated (:math:`|c_n'| > C_{N1}`) and the vortex is on the chord (vortex time
  :math:`\tau_v < T_{vl}`, :math:`\dot\tau_v = \dot s` while separated, relaxing to 0 over one semichord
  after, with a slow leak :data:`TAU_LEAK`); past the trailing edge it decays twice as fast
  (:math:`T_v' = T_v/2`). Its centre of pressure travels aft:
  :math:`c_{mv} = -0.2\,(1 - \cos(\pi\min(\tau_v, T_{vl})/T_{vl}))\,c_{nv}`.
  Written for the state :math:`y = c_{nv} - g\,C_v`, :math:`\dot y = -\dot s\,c_{nv}/T_v' - \dot g\,C_v`:
  the rate of :math:`C_v` (which would need the section's acceleration through :math:`\dot\alpha_e`)
  never appears, and :math:`\dot g` follows from the state equations.
  The switches are logistic blends (widths :data:`CN_BLEND`, :data:`TAU_BLEND`) so the Newton iteration
  and the complex-step Jacobians see smooth functions.

Steady (every rate zero): :math:`\alpha' = \alpha_e`, :math:`f'' = f(\alpha_e)`, :math:`c_{nv} = 0`, so the
static curve is Kirchhoff's with the static f (:meth:`flexflight.aero.section.RigidSection.steady`). Lift
and drag along the effective angle: :math:`c_l = c_n\cos\alpha_e + c_c\sin\alpha_e`,
:math:`c_d = c_{d0} + c_n\sin\alpha_e - c_c\cos\alpha_e`.

States per strip, in order: :math:`\alpha'`, :math:`f''`, :math:`y = c_{nv} - g\,C_v` (the vortex lift
less its feed, :math:`g` the feeding gate), :math:`\tau_v` (:data:`N_STATES`); their steady values at an angle:
:func:`rest_states`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: states per strip
N_STATES = 4
#: logistic width of the leading-edge separation switch (normal-force coefficient)
CN_BLEND = 0.02
#: logistic width of the vortex-on-chord switch [semichords]
TAU_BLEND = 0.2
#: the vortex time's slow leak [1/semichord]: keeps its steady value finite past leading-edge separation
#: (1/TAU_LEAK) at the cost of a relative 0.35 % on the vortex's passage time T_vl = 7 (tau = s (1 - TAU_LEAK s/2))
TAU_LEAK = 1e-3
#: the constants' order in :func:`parameter_row` (after the surface's lift slope and zero-lift angle)
PARAMETERS = ("alpha1", "s1", "s2", "k0", "k1", "k2", "t_p", "t_f", "t_v", "t_vl", "cn1", "eta")


def parameter_row(lb, cl_alpha: float, cl0: float) -> np.ndarray:
    """(cn_alpha, alpha_0, the :data:`PARAMETERS`) of one section, as :func:`lb_kernel` takes them."""
    return np.array([cl_alpha, -cl0 / cl_alpha] + [getattr(lb, p) for p in PARAMETERS], float)


@njit(cache=True)
def separation_point(alpha, a0, alpha1, s1, s2):
    """Static separation point f(alpha) (Leishman & Beddoes' exponential fit), even in alpha - alpha_0;
    real or complex (complex step: the branch follows the real part)."""
    x = alpha - a0
    mag = x if x.real >= 0 else -x
    if mag.real <= alpha1:
        return 1.0 - 0.3 * np.exp((mag - alpha1) / s1)
    return 0.04 + 0.66 * np.exp((alpha1 - mag) / s2)


@njit(cache=True)
def logistic(x):
    """1 / (1 + exp(-x)) without overflow on either side (real or complex; the branch by the real part)."""
    if x.real >= 0:
        return 1.0 / (1.0 + np.exp(-x))
    e = np.exp(x)
    return e / (1.0 + e)


@njit(cache=True)
def lb_kernel(alpha, ub, z, zdot, row, cd0, cm0):
    """The section's (cl, cd, cm) at effective angle ``alpha`` and the state equations ``zdot`` (rates per
    second) of the states ``z`` (:data:`N_STATES`); ``ub`` = u_t / b [1/s]; ``row``: :func:`parameter_row`."""
    cna, a0 = row[0], row[1]
    alpha1, s1, s2, k0, k1, k2 = row[2], row[3], row[4], row[5], row[6], row[7]
    t_p, t_f, t_v, t_vl, cn1, eta = row[8], row[9], row[10], row[11], row[12], row[13]
    ap, ff, yv, tau = z[0], z[1], z[2], z[3]
    ff_s = ff if ff.real > 1e-6 else ff * 0.0 + 1e-6
    sq = np.sqrt(ff_s)
    kn = 0.25 * (1.0 + sq) ** 2
    # lags: pressure (alpha'), boundary layer (f'')
    dap = ub * (alpha - ap) / t_p
    dff = ub * (separation_point(ap, a0, alpha1, s1, s2) - ff) / t_f
    # leading-edge vortex: the lift the separation removes, C_v = cn_alpha (alpha_e - alpha_0)(1 - K_N), fed
    # while the leading edge is separated and the vortex on the chord (gate g); c_nv = y + g C_v with
    # y' = -(u_t/b) c_nv / T_v' - g' C_v, so that c_nv' = g C_v' - (u_t/b) c_nv / T_v'
    x = alpha - a0
    cnp = cna * (ap - a0)
    sgn = 1.0 if cnp.real >= 0 else -1.0
    sep = logistic((sgn * cnp - cn1) / CN_BLEND)
    on_chord = logistic((t_vl - tau) / TAU_BLEND)
    dtau = ub * (sep - (1.0 - sep + TAU_LEAK) * tau)
    gate = sep * on_chord
    dgate = (sep * (1.0 - sep) / CN_BLEND * sgn * cna * dap * on_chord
             - sep * on_chord * (1.0 - on_chord) / TAU_BLEND * dtau)
    cv = cna * x * (1.0 - kn)
    cnv = yv + gate * cv
    t_dec = t_v * (0.5 + 0.5 * on_chord)
    zdot[0] = dap
    zdot[1] = dff
    zdot[2] = -ub * cnv / t_dec - dgate * cv
    zdot[3] = dtau
    # loads: Kirchhoff normal and chord force, moment, plus the vortex
    cnf = cna * x * kn
    cc = eta * cna * x * x * sq
    tau_c = tau if tau.real < t_vl else tau * 0.0 + t_vl
    cm = cm0 + cnf * (k0 + k1 * (1.0 - ff_s) + k2 * np.sin(np.pi * ff_s * ff_s)) \
        - 0.2 * (1.0 - np.cos(np.pi * tau_c / t_vl)) * cnv
    cn = cnf + cnv
    ca, sa = np.cos(alpha), np.sin(alpha)
    return cn * ca + cc * sa, cd0 + cn * sa - cc * ca, cm


def rest_states(alpha, row, *, tol=1e-13) -> np.ndarray:
    """The states (:data:`N_STATES`) of a section held at effective angle ``alpha`` for ever: the steady
    solution of :func:`lb_kernel`'s state equations, by Newton (complex-step Jacobian) from
    (alpha, f(alpha), 0, 0)."""
    row = np.asarray(row, float)
    z = np.array([alpha, separation_point(float(alpha), row[1], row[2], row[3], row[4]), 0.0, 0.0])
    h = 1e-30
    zd = np.zeros(N_STATES)
    zc = np.zeros(N_STATES, complex)
    for _ in range(60):
        lb_kernel(alpha, 1.0, z, zd, row, 0.0, 0.0)
        jac = np.empty((N_STATES, N_STATES))
        for j in range(N_STATES):
            zp = z.astype(complex)
            zp[j] += 1j * h
            lb_kernel(complex(alpha), 1.0 + 0j, zp, zc, row, 0.0, 0.0)
            jac[:, j] = zc.imag / h
        step = np.linalg.solve(jac, zd)
        z = z - step
        if np.all(np.abs(step) <= tol * (1.0 + np.abs(z))):
            return z
    raise RuntimeError(f"dynamic stall: no steady state at alpha = {alpha}")
