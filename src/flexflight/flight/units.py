r"""Units and frames of the JSBSim coupling: every conversion in one place.

Frames
------
* **structural** (JSBSim's and our aircraft models'): x aft, y right, z up, origin at
  the aircraft's reference point; JSBSim takes locations in inches in it.
* **body** (JSBSim's): x forward, y right, z down, about the same origin. A vector
  turns from structural to body axes by a half turn about y: (x, y, z) -> (-x, y, -z)
  (a proper rotation: forces, moments, velocities and angular velocities alike).
* **earth** (NED): x north, y east, z down, origin at the start position; gust fields
  are given in it. ``body_to_earth(phi, theta, psi)`` is the usual 3-2-1 Euler rotation.

JSBSim's units are ft, lbf, slug and lbf ft; ours are SI.
"""

from __future__ import annotations

import math

import numpy as np

FT = 0.3048  # m
INCH = 0.0254  # m
LBF = 4.4482216152605  # N
SLUG = 14.593902937206364  # kg
LBM = 0.45359237  # kg
G0 = 9.80665  # m/s^2
EARTH_RATE = 7.292115e-5  # rad/s, the Earth's rotation rate as JSBSim takes it (FGInertial)
JSBSIM_WATTS_PER_HP = 745.7  # W: JSBSim's horsepower in watts (FGJSBBase::hptowatts), against 550 ft lbf/s

#: structural <-> body axes (its own inverse)
STRUCT_TO_BODY = np.diag([-1.0, 1.0, -1.0])
_HALF_TURN_Y = np.array([-1.0, 1.0, -1.0])  # its diagonal


def m_to_ft(x):
    return np.asarray(x) / FT


def ft_to_m(x):
    return np.asarray(x) * FT


def m_to_in(x):
    return np.asarray(x) / INCH


def n_to_lbf(x):
    return np.asarray(x) / LBF


def nm_to_lbfft(x):
    return np.asarray(x) / (LBF * FT)


def kg_to_lbm(x):
    return np.asarray(x) / LBM


def kgm2_to_slugft2(x):
    return np.asarray(x) / (SLUG * FT * FT)


def w_to_jsbsim_watts(x):
    """The wattage to write in a JSBSim engine file for a shaft power of ``x`` W. JSBSim turns watts into
    horsepower with 745.7 W and horsepower into 550 ft lbf/s, 1.7e-7 less than the watt: this undoes it,
    so that its shaft power is exactly ``x``."""
    return np.asarray(x) * JSBSIM_WATTS_PER_HP / (550.0 * LBF * FT)


def slugft3_to_kgm3(x):
    return np.asarray(x) * SLUG / FT ** 3


def struct_to_body(v):
    """Vectors (..., 3) from structural (x aft, y right, z up) to body (x fwd, y right, z down) axes."""
    return np.asarray(v) * _HALF_TURN_Y


body_to_struct = struct_to_body  # the same half turn


def body_to_earth(phi: float, theta: float, psi: float) -> np.ndarray:
    """Rotation matrix taking body-axis components to NED earth components (3-2-1 Euler angles [rad])."""
    return np.array(_body_to_earth_entries(phi, theta, psi)).reshape(3, 3)


def struct_to_earth(phi: float, theta: float, psi: float) -> np.ndarray:
    """Rotation matrix taking structural-axis components to NED earth components: body_to_earth @ STRUCT_TO_BODY,
    its first and last columns negated."""
    a, b, c, d, e, f, g, h, i = _body_to_earth_entries(phi, theta, psi)
    return np.array([-a, b, -c, -d, e, -f, -g, h, -i]).reshape(3, 3)


def _body_to_earth_entries(phi, theta, psi):
    """:func:`body_to_earth`'s entries, row by row."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return (ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp,
            ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp,
            -st, sf * ct, cf * ct)
