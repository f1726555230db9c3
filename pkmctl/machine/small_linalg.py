"""Compiled solves of small dense systems (6 x 6 and the like) for per-sample kernels, where a
LAPACK call per sample would cost more in its overhead than in its arithmetic."""
from __future__ import annotations

import numba as nb

_JIT = dict(cache=True, nogil=True, error_model="numpy")


@nb.njit(**_JIT)
def lu_factor(a, piv):
    """In-place LU with partial pivoting of square a (m, m); piv (m,) int receives the row swaps."""
    m = a.shape[0]
    for k in range(m):
        p = k
        for i in range(k + 1, m):
            if abs(a[i, k]) > abs(a[p, k]):
                p = i
        piv[k] = p
        if p != k:
            for j in range(m):
                a[k, j], a[p, j] = a[p, j], a[k, j]
        for i in range(k + 1, m):
            a[i, k] /= a[k, k]
            for j in range(k + 1, m):
                a[i, j] -= a[i, k] * a[k, j]


@nb.njit(**_JIT)
def lu_solve_columns(lu, piv, b):
    """Solve lu x = b in place for every column of b (m, P), with the factor of `lu_factor`."""
    m = lu.shape[0]
    for k in range(m):
        p = piv[k]
        if p != k:
            for c in range(b.shape[1]):
                b[k, c], b[p, c] = b[p, c], b[k, c]
    for c in range(b.shape[1]):
        for i in range(m):
            s = b[i, c]
            for k in range(i):
                s -= lu[i, k] * b[k, c]
            b[i, c] = s
        for i in range(m - 1, -1, -1):
            s = b[i, c]
            for k in range(i + 1, m):
                s -= lu[i, k] * b[k, c]
            b[i, c] = s / lu[i, i]
