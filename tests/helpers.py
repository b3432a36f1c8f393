"""Small utilities shared by the tests (no model data: tests load the shipped files)."""

from __future__ import annotations

import numpy as np

from flexflight.paths import load_validation as shipped  # noqa: F401  (the shipped cases, any mesh)


def fd_jacobian(fun, x, h=1e-6):
    """Central-difference Jacobian of the vector function fun at x (columns = d/dx_i)."""
    cols = []
    for i in range(len(x)):
        e = np.zeros_like(x)
        e[i] = h
        cols.append((fun(x + e) - fun(x - e)) / (2 * h))
    return np.column_stack(cols)
