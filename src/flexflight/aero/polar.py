r"""Aerofoil section polars on the strips: tabulated cl, cd, cm (:class:`flexflight.model.Polar`) looked up
in the strip kernel, and polars made from an aerofoil's shape by NeuralFoil (an optional dependency).

The lookup is multilinear: linear in the angle of attack and the flap deflection, linear in log Re; outside
a grid the end values hold (give tables over the angles the strips meet: -180..180 deg for a wing that may
stall). A strip's Reynolds number is :math:`\rho U c/\mu` at its current speed U (the ``[aero]``
viscosity). The interpolation weights are the inputs' own arithmetic, so the complex-step Jacobians are exact
within a cell.

A table packs into one float row (:func:`table_row`), appended to the strip's polar row:
``(n_a, n_re, n_fl, viscosity, alpha (n_a), log Re (n_re), flap (n_fl), cl, cd, cm (each n_fl n_re n_a))``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from flexflight.model import Polar

#: the packed row's header: n_a, n_re, n_fl, viscosity
HEADER = 4


def table_row(polar: Polar | None, viscosity: float) -> np.ndarray:
    """``polar`` packed for :func:`table_lookup` (a zero header for no table)."""
    if polar is None:
        return np.zeros(HEADER)
    na, nr, nf = len(polar.alpha), len(polar.reynolds), len(polar.flap)
    return np.concatenate([[na, nr, nf, viscosity], polar.alpha, np.log(polar.reynolds), polar.flap,
                           polar.cl.ravel(), polar.cd.ravel(), polar.cm.ravel()]).astype(float)


@njit(cache=True)
def _cell(row, start, n, x):
    """(index k, weight w) of ``x`` on the grid row[start:start+n]: x between grid k and k+1 at fraction w,
    held at the ends; (0, 0) for a grid of one point or none."""
    if n < 2:
        return 0, x * 0.0
    if x.real <= row[start]:
        return 0, x * 0.0
    if x.real >= row[start + n - 1]:
        return n - 2, x * 0.0 + 1.0
    lo, hi = 0, n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if x.real >= row[start + mid]:
            lo = mid
        else:
            hi = mid
    return lo, (x - row[start + lo]) / (row[start + lo + 1] - row[start + lo])


@njit(cache=True)
def table_lookup(row, alpha, speed, chord, rho, delta):
    """(cl, cd, cm) of the packed table ``row`` (:func:`table_row`) at angle ``alpha`` [rad], flap ``delta``
    [rad] and the Reynolds number rho speed chord / viscosity; real or complex."""
    na, nr, nf = int(row[0]), int(row[1]), int(row[2])
    o_a = HEADER
    o_r = o_a + na
    o_f = o_r + nr
    o_v = o_f + nf
    size = max(nf, 1) * max(nr, 1) * na
    ka, wa = _cell(row, o_a, na, alpha)
    if nr:
        re = rho * speed * chord / row[3]
        re_s = re if re.real > 1.0 else re * 0.0 + 1.0
        kr, wr = _cell(row, o_r, nr, np.log(re_s))
    else:
        kr, wr = 0, alpha * 0.0
    kf, wf = _cell(row, o_f, nf, delta + alpha * 0.0)
    out0, out1, out2 = alpha * 0.0, alpha * 0.0, alpha * 0.0
    for df in range(2 if nf > 1 else 1):
        f_w = (wf if df else 1.0 - wf) if nf > 1 else wf * 0.0 + 1.0
        for dr in range(2 if nr > 1 else 1):
            r_w = (wr if dr else 1.0 - wr) if nr > 1 else wr * 0.0 + 1.0
            base = ((kf + df) * max(nr, 1) + (kr + dr)) * na
            for da in range(2):
                a_w = wa if da else 1.0 - wa
                w = f_w * r_w * a_w
                j = base + ka + da
                out0 += w * row[o_v + j]
                out1 += w * row[o_v + size + j]
                out2 += w * row[o_v + 2 * size + j]
    return out0, out1, out2


def neuralfoil_polar(aerofoil, *, alpha_deg=None, reynolds=(1e5, 1e6, 1e7), n_crit: float = 9.0,
                     model_size: str = "xlarge", source: str = "") -> Polar:
    """A polar of ``aerofoil`` from NeuralFoil (Sharpe & Hansman, ``pip install neuralfoil``; the
    ``aerofoil`` extra): ``aerofoil`` a name AeroSandbox's ``Airfoil`` knows ("naca0012", "naca2412", a
    UIUC database name) or coordinates (n, 2) from the trailing edge over the upper surface; free transition
    at amplification ``n_crit``. Angles default to -180..180 deg (NeuralFoil's post-stall model beyond about
    +-25 deg); cm about the quarter chord."""
    try:
        import neuralfoil as nf
    except ImportError as exc:  # the optional dependency
        raise ImportError("neuralfoil_polar needs the optional dependency neuralfoil "
                          "(pip install 'flexflight[aerofoil]' or pip install neuralfoil)") from exc
    alpha = (np.r_[np.arange(-180.0, -30.0, 5.0), np.arange(-30.0, 30.5, 0.5), np.arange(35.0, 180.1, 5.0)]
             if alpha_deg is None else np.asarray(alpha_deg, float))
    reynolds = np.atleast_1d(np.asarray(reynolds, float))
    if isinstance(aerofoil, str):
        import aerosandbox as asb

        def get(re):
            return nf.get_aero_from_airfoil(asb.Airfoil(aerofoil), alpha=alpha, Re=re, n_crit=n_crit,
                                            model_size=model_size)
    else:
        def get(re):
            return nf.get_aero_from_coordinates(np.asarray(aerofoil, float), alpha=alpha, Re=re, n_crit=n_crit,
                                                model_size=model_size)
    cl, cd, cm = (np.empty((1, len(reynolds), len(alpha))) for _ in range(3))
    for j, re in enumerate(reynolds):
        aero = get(re)
        cl[0, j], cd[0, j], cm[0, j] = (np.asarray(aero[k], float) for k in ("CL", "CD", "CM"))
    name = aerofoil if isinstance(aerofoil, str) else "coordinates"
    return Polar(alpha=np.radians(alpha), reynolds=reynolds if len(reynolds) > 1 else np.zeros(0), cl=cl, cd=cd,
                 cm=cm, source=source or f"NeuralFoil {getattr(nf, '__version__', '')} ({name}, {model_size})")
