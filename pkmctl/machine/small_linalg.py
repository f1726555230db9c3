"""Compiled solves of small dense systems (6 x 6 and the like) for per-sample kernels, where a
LAPACK call per sample would cost more in its overhead than in its arithmetic."""
from __future__ import annotations

import numba as nb
import numpy as np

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


def condition_numbers(matrices: np.ndarray) -> np.ndarray:
    """2-norm condition numbers (...,) of square matrices (..., m, m), as np.linalg.cond gives them
    (to 1e-12 relative below 1e3), inf for a singular matrix and nan for one holding nan."""
    if matrices.ndim < 2 or matrices.shape[-1] != matrices.shape[-2]:
        raise ValueError(f"condition numbers of square matrices, not of shape {matrices.shape}")
    stacked = np.ascontiguousarray(matrices, dtype=np.float64).reshape(-1, *matrices.shape[-2:])
    out = np.empty(len(stacked))
    _condition_kernel(stacked, out)
    return out.reshape(matrices.shape[:-2])


@nb.njit(**_JIT)
def _condition_kernel(matrices, out):
    """2-norm condition numbers of square matrices (N, m, m) into out (N,): the singular values by
    one-sided Jacobi (columns rotated pairwise until orthogonal to round-off; their norms are the
    singular values, to high relative accuracy), inf for a singular matrix, nan for one with nan.
    Twice as fast as LAPACK's SVD per 6 x 6 matrix, whose call overhead outweighs its arithmetic."""
    m = matrices.shape[1]
    a = np.empty((m, m))
    for s in range(matrices.shape[0]):
        for i in range(m):
            for j in range(m):
                a[i, j] = matrices[s, i, j]
        for _sweep in range(60):
            rotated = False
            for p in range(m - 1):
                for q in range(p + 1, m):
                    alpha = beta = gamma = 0.0
                    for i in range(m):
                        alpha += a[i, p] * a[i, p]
                        beta += a[i, q] * a[i, q]
                        gamma += a[i, p] * a[i, q]
                    if not abs(gamma) > 1e-15 * np.sqrt(alpha) * np.sqrt(beta):
                        continue
                    rotated = True
                    zeta = (beta - alpha) / (2.0 * gamma)
                    if abs(zeta) > 1e150:
                        t = 0.5 / zeta
                    else:
                        t = np.sign(zeta) / (abs(zeta) + np.sqrt(1.0 + zeta * zeta))
                        if zeta == 0.0:
                            t = 1.0
                    c = 1.0 / np.sqrt(1.0 + t * t)
                    sn = c * t
                    for i in range(m):
                        ap, aq = a[i, p], a[i, q]
                        a[i, p] = c * ap - sn * aq
                        a[i, q] = sn * ap + c * aq
            if not rotated:
                break
        largest, smallest = 0.0, np.inf
        for j in range(m):
            norm = 0.0
            for i in range(m):
                norm += a[i, j] * a[i, j]
            norm = np.sqrt(norm)
            if norm != norm:
                largest = smallest = np.nan
                break
            largest = max(largest, norm)
            smallest = min(smallest, norm)
        out[s] = largest / smallest if smallest > 0 else (np.inf if smallest == 0 else np.nan)
