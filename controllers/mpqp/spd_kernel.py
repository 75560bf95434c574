"""Cholesky factors of the small symmetric positive definite matrices of an active set
(G_A H^-1 G_A', a few rows), compiled with numba: no LAPACK call, no pivoting, no workspace.

One factorization serves both compiled users: the region kernel, which asks LICQ of an active
set (the factor fails on :func:`controllers.mpqp.kkt.independent`'s relative test), and the
dual active-set kernel, whose working sets are independent by construction (the factor fails
only on a pivot <= 0, where LU would call the matrix singular).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def cholesky(S, licq):  # pragma: no cover - compiled
    """(L, ok): the lower factor of S, and False where a pivot fails the test (``licq``: the
    LICQ test of :func:`controllers.mpqp.kkt.independent`; else a pivot <= 0)."""
    k = S.shape[0]
    L = np.zeros((k, k))
    dmax = 0.0
    for j in range(k):
        dmax = max(dmax, S[j, j])
    for j in range(k):
        s = S[j, j]
        for t in range(j):
            s -= L[j, t] * L[j, t]
        if licq:
            if s <= 1e-14 * dmax or s / max(S[j, j], 1e-300) <= 1e-12:
                return L, False
        elif not s > 0.0:
            return L, False
        L[j, j] = np.sqrt(s)
        for i in range(j + 1, k):
            v = S[i, j]
            for t in range(j):
                v -= L[i, t] * L[j, t]
            L[i, j] = v / L[j, j]
    return L, True


@njit(cache=True)
def solve_cholesky(L, B):  # pragma: no cover - compiled
    """X with L L' X = B (B: k x c), by two triangular sweeps."""
    k, c = B.shape
    X = B.copy()
    for col in range(c):
        for i in range(k):
            v = X[i, col]
            for t in range(i):
                v -= L[i, t] * X[t, col]
            X[i, col] = v / L[i, i]
        for i in range(k - 1, -1, -1):
            v = X[i, col]
            for t in range(i + 1, k):
                v -= L[t, i] * X[t, col]
            X[i, col] = v / L[i, i]
    return X


@njit(cache=True)
def gram_cholesky(GHiG, active, licq):  # pragma: no cover - compiled
    """(L, ok): the factor of G_A H^-1 G_A' for the rows ``active`` of ``GHiG`` (see
    :func:`cholesky` for ``licq``)."""
    k = active.shape[0]
    S = np.empty((k, k))
    for i in range(k):
        for j in range(k):
            S[i, j] = GHiG[active[i], active[j]]
    return cholesky(S, licq)


@njit(cache=True)
def span_coefficients(L, GHiG, active, c):  # pragma: no cover - compiled
    """(spanned, alpha, max |alpha|): G_c = sum alpha_i G_i over the rows ``active`` (``L`` the
    :func:`gram_cholesky` factor of their G H^-1 G'), in the H^-1 metric; ``spanned`` False where
    the residual of that projection is more than 1e-9 of G_c's own size."""
    k = active.shape[0]
    rhs = np.empty((k, 1))
    for s in range(k):
        rhs[s, 0] = GHiG[active[s], c]
    alpha = solve_cholesky(L, rhs)[:, 0]
    resid = GHiG[c, c]
    amax = 0.0
    for s in range(k):
        resid -= GHiG[c, active[s]] * alpha[s]
        amax = max(amax, abs(alpha[s]))
    return resid <= 1e-9 * GHiG[c, c], alpha, amax
