"""Dense LU factorisation with partial pivoting, compiled and single-threaded.

For the small dense iteration matrices of the implicit steppers (a few hundred unknowns): LAPACK's
``getrf`` through OpenBLAS starts its worker threads for them, and on a loaded machine with two cores
a factorisation that takes 1.5 ms back to back was measured at 8 ms typical and up to 100 ms when
called between stretches of Python work (``benchmarks/bench_sbeam_flight.py``, docs/performance.md).
This kernel is the textbook right-looking elimination (Golub & Van Loan, *Matrix Computations*,
4th ed., Alg. 3.4.1), row swaps as LAPACK's ``ipiv``, skipping zero multipliers (the block-diagonal
aerodynamic states); it never threads, so its cost is its flops.
"""

from __future__ import annotations

import numpy as np
from numba import njit


class DenseLU:
    """The factors of a square dense matrix; ``solve(b)`` for one right-hand side (n,)."""

    def __init__(self, a):
        a = np.array(a, dtype=float, order="C")
        if a.ndim != 2 or a.shape[0] != a.shape[1]:
            raise ValueError("DenseLU needs a square matrix")
        self.lu = a
        self.piv = np.empty(a.shape[0], dtype=np.int64)
        _lu_factor_kernel(self.lu, self.piv)

    def solve(self, b):
        x = np.array(b, dtype=float)
        _lu_solve_kernel(self.lu, self.piv, x)
        return x

    __call__ = solve


@njit(cache=True)
def _lu_factor_kernel(a, piv):
    """In place: P A = L U, L unit lower (below the diagonal), U upper; ``piv[k]`` the row swapped with k."""
    n = a.shape[0]
    for k in range(n):
        p, big = k, abs(a[k, k])
        for i in range(k + 1, n):
            if abs(a[i, k]) > big:
                p, big = i, abs(a[i, k])
        piv[k] = p
        if p != k:
            for j in range(n):
                tmp = a[k, j]
                a[k, j] = a[p, j]
                a[p, j] = tmp
        d = a[k, k]
        if d == 0.0:
            continue  # singular: the solve gives inf / nan, which the steppers reject
        for i in range(k + 1, n):
            lik = a[i, k] / d
            a[i, k] = lik
            if lik != 0.0:
                for j in range(k + 1, n):
                    a[i, j] -= lik * a[k, j]


@njit(cache=True)
def _lu_solve_kernel(lu, piv, x):
    """In place: x <- A^-1 x from :func:`_lu_factor_kernel`'s factors."""
    n = lu.shape[0]
    for k in range(n):
        p = piv[k]
        if p != k:
            tmp = x[k]
            x[k] = x[p]
            x[p] = tmp
    for i in range(n):
        acc = x[i]
        for j in range(i):
            acc -= lu[i, j] * x[j]
        x[i] = acc
    for i in range(n - 1, -1, -1):
        acc = x[i]
        for j in range(i + 1, n):
            acc -= lu[i, j] * x[j]
        x[i] = acc / lu[i, i]
