"""A small dense LP solver compiled with numba, for LPs that start from a strictly feasible point.

    max c'x  s.t.  A x <= b,   with x0 strictly feasible

The region explorer asks tens of thousands of such LPs (redundancy tests from a
region's Chebyshev centre, Chebyshev balls from a trivially feasible start) of
a dozen variables and a few dozen rows; HiGHS spends ~150 us each on set-up,
this active-set walk a few us.  Primal active-set method: move along the
projection of c onto the null space of the working set until a row blocks (it
joins the set, and is independent of it by construction); where the projection
vanishes, drop the row with the most negative multiplier, else stop: optimal.
The caller falls back to HiGHS on status != 0.
"""

from __future__ import annotations

import numpy as np
from numba import njit

OPTIMAL, UNBOUNDED, ITER_LIMIT = 0, 1, 2


@njit(cache=True)
def _add_row(basis, coef, k, row):  # pragma: no cover - compiled
    """Gram-Schmidt ``row`` (twice, for stability) against basis rows 0..k-1 into row k, with
    its coefficients in ``coef[k, :k+1]`` (row = sum_r coef[k, r] basis[r]); False when it is
    (numerically) in their span."""
    n = row.shape[0]
    v = basis[k]
    for i in range(n):
        v[i] = row[i]
    for r in range(k + 1):
        coef[k, r] = 0.0
    for _ in range(2):
        for r in range(k):
            dot = 0.0
            for i in range(n):
                dot += basis[r, i] * v[i]
            coef[k, r] += dot
            for i in range(n):
                v[i] -= dot * basis[r, i]
    vn = 0.0
    for i in range(n):
        vn += v[i] * v[i]
    vn = np.sqrt(vn)
    if vn <= 1e-12:
        return False
    for i in range(n):
        v[i] /= vn
    coef[k, k] = vn
    return True


@njit(cache=True)
def _projected_direction(basis, k, c, qc, d):  # pragma: no cover - compiled
    """d = c minus its projection on the first k basis rows (qc = Q c on the way); |d|^2."""
    n = c.shape[0]
    for r in range(k):
        dot = 0.0
        for i in range(n):
            dot += basis[r, i] * c[i]
        qc[r] = dot
    for i in range(n):
        d[i] = c[i]
    for r in range(k):
        for i in range(n):
            d[i] -= qc[r] * basis[r, i]
    for r in range(k):  # a second pass against round-off
        dot = 0.0
        for i in range(n):
            dot += basis[r, i] * d[i]
        for i in range(n):
            d[i] -= dot * basis[r, i]
    dn = 0.0
    for i in range(n):
        dn += d[i] * d[i]
    return dn


@njit(cache=True)
def columns(AT, m, d, out):  # pragma: no cover - compiled
    """out[:m] = A d for the first m columns of AT = A': each entry summed in the order of
    d's entries, as a row's own loop sums it, the same bits."""
    for j in range(m):
        out[j] = 0.0
    for i in range(AT.shape[0]):
        di = d[i]
        for j in range(m):
            out[j] += AT[i, j] * di


@njit(cache=True)
def _most_negative_multiplier(coef, qc, k, mu):  # pragma: no cover - compiled
    """Position of the smallest multiplier of c = A_W' mu = Q' R' mu (back substitution on
    R' mu = Q c)."""
    for r in range(k - 1, -1, -1):
        v = qc[r]
        for t in range(r + 1, k):
            v -= coef[t, r] * mu[t]
        mu[r] = v / coef[r, r]
    worst = 0
    for i in range(1, k):
        if mu[i] < mu[worst]:
            worst = i
    return worst


@njit(cache=True)
def min_ratio(num, den, k):  # pragma: no cover - compiled
    """(t, j): the smallest num[j] / den[j] over j < k with den[j] > 1e-14, and its index
    (inf, -1 when no den is positive)."""
    t_min = np.inf
    best = -1
    for j in range(k):
        if den[j] > 1e-14:
            t = num[j] / den[j]
            if t < t_min:
                t_min = t
                best = j
    return t_min, best


@njit(cache=True)
def chebyshev_ball(a, b, lb, ub, r_max):  # pragma: no cover - compiled
    """(status, centre, radius) of the largest ball in {a x <= b (unit rows), lb <= x <= ub}
    (status != OPTIMAL: ask HiGHS).  Starts from the box centre with the radius variable low
    enough to be strictly feasible, so no phase 1 is needed."""
    m, n = a.shape
    big_a = np.zeros((m + 2 * n + 2, n + 1))
    big_b = np.empty(m + 2 * n + 2)
    x0 = np.zeros(n + 1)
    for j in range(n):
        x0[j] = 0.5 * (lb[j] + ub[j])
    r0 = np.inf
    for i in range(m):
        big_a[i, :n] = a[i]
        big_b[i] = b[i]
        r0 = min(r0, b[i] - a[i] @ x0[:n])
    for j in range(n):
        big_a[m + j, j] = 1.0
        big_b[m + j] = ub[j]
        big_a[m + n + j, j] = -1.0
        big_b[m + n + j] = -lb[j]
        r0 = min(r0, ub[j] - x0[j], x0[j] - lb[j])
    for i in range(m + 2 * n):
        big_a[i, n] = 1.0
    r0 -= 1.0
    big_a[-2, n] = 1.0  # r <= r_max
    big_b[-2] = r_max
    big_a[-1, n] = -1.0  # r >= r0 - 1
    big_b[-1] = -(r0 - 1.0)
    x0[n] = r0
    c = np.zeros(n + 1)
    c[n] = 1.0
    status, x = lp_max(big_a, big_b, c, x0, 500, np.inf)
    return status, x[:n].copy(), x[n]



@njit(cache=True)
def workspace(m, n):  # pragma: no cover - compiled
    """The arrays of :func:`lp_max_in` for LPs of up to ``m`` rows in ``n`` variables; the
    solution is written into the first, ``x``."""
    return (np.empty(n), np.empty(n, dtype=np.int64), np.zeros((n, n)), np.zeros((n, n)),
            np.zeros(m, dtype=np.bool_), np.empty(m), np.empty(m), np.empty(m), np.empty(n),
            np.empty(n), np.empty(n))


@njit(cache=True)
def lp_max(A, b, c, x0, max_iter, stop_above):  # pragma: no cover - compiled
    """(status, x): :func:`lp_max_in` over every row of A, in arrays of its own."""
    m, n = A.shape
    ws = workspace(m, n)
    status = lp_max_in(A, A.T.copy(), b, m, c, x0, max_iter, stop_above, ws)
    return status, ws[0].copy()


@njit(cache=True)
def lp_max_in(A, AT, b, m, c, x0, max_iter, stop_above, ws):  # pragma: no cover - compiled
    """Active-set walk over the first ``m`` rows of A, b in the arrays ``ws``
    (:func:`workspace`); returns the status, x in ``ws[0]``; returns early (status 0) once
    c'x > stop_above.  ``AT`` holds A's first m rows as columns (A' or a wider buffer): the
    ratio test forms A d a column at a time, in loops the compiler vectorizes, summed in the
    same order as row by row.  A caller that asks many LPs (the facet tests: twenty a region)
    keeps one workspace and allocates nothing per LP.

    The working rows are kept as A_W = R Q (Q orthonormal rows, R lower triangular), so the
    direction is c minus its projection on Q and the multipliers solve R' mu = Q c."""
    x, work, basis, coef, in_work, norm, slack, rate, d, qc, mu = ws
    n = A.shape[1]
    for i in range(n):
        x[i] = x0[i]
    k = np.int64(0)  # not a literal 0: numba would compile the helpers a second time for Literal[int](0)
    scale = 1.0
    for i in range(n):
        scale = max(scale, abs(c[i]))
    eps = 1e-12 * scale
    for j in range(m):  # slack = b - A x, kept up to date along the walk
        in_work[j] = False
        s2 = 0.0
        s = b[j]
        for i in range(n):
            s2 += A[j, i] * A[j, i]
            s -= A[j, i] * x[i]
        norm[j] = np.sqrt(s2)
        slack[j] = s
    for _ in range(max_iter):
        dn = _projected_direction(basis, k, c, qc, d)
        if dn > eps * eps and k < n:
            dnorm = np.sqrt(dn)
            columns(AT, m, d, rate)  # rate = A d, a column of AT at a time
            best_t = np.inf
            best_j = -1
            for j in range(m):
                r = rate[j]
                if in_work[j]:
                    continue
                if r > 1e-9 * dnorm * norm[j]:
                    t = max(slack[j], 0.0) / r
                    if t < best_t:
                        best_t = t
                        best_j = j
            if best_j < 0:
                return UNBOUNDED
            obj = 0.0
            for i in range(n):
                x[i] += best_t * d[i]
                obj += c[i] * x[i]
            for j in range(m):
                slack[j] -= best_t * rate[j]
            work[k] = best_j
            in_work[best_j] = True
            if not _add_row(basis, coef, k, A[best_j]):
                return ITER_LIMIT
            k += 1
            if obj > stop_above:
                return OPTIMAL
            continue
        if k == 0:
            return OPTIMAL
        worst = _most_negative_multiplier(coef, qc, k, mu)
        if mu[worst] >= -1e-11 * scale:
            return OPTIMAL
        in_work[work[worst]] = False
        for i in range(worst, k - 1):
            work[i] = work[i + 1]
        k -= 1
        for r in range(worst, k):  # rebuild the factors from the first changed row on
            if not _add_row(basis, coef, r, A[work[r]]):
                return ITER_LIMIT
    return ITER_LIMIT


def maximize(A: np.ndarray, b: np.ndarray, c: np.ndarray, x0: np.ndarray,
             max_iter: int = 500, stop_above: float = np.inf) -> tuple[int, np.ndarray]:
    """(status, x) of max c'x s.t. A x <= b from the strictly feasible ``x0``.

    With ``stop_above`` the walk stops as soon as c'x exceeds it (x is then feasible
    but not optimal): enough to prove a row non-redundant.
    """
    return lp_max(np.ascontiguousarray(A, dtype=np.float64), np.ascontiguousarray(b, dtype=np.float64),
                  np.ascontiguousarray(c, dtype=np.float64), np.ascontiguousarray(x0, dtype=np.float64),
                  max_iter, float(stop_above))


def chebyshev(a: np.ndarray, b: np.ndarray, lb: np.ndarray, ub: np.ndarray,
              r_max: float = 1e3) -> tuple[np.ndarray, float] | None:
    """Largest ball in {a x <= b (unit rows), lb <= x <= ub}: (centre, radius); None if empty.

    An optimum radius <= 0 means empty (or thin).
    """
    a, b, lb, ub = (np.ascontiguousarray(v, dtype=np.float64) for v in (a, b, lb, ub))
    status, center, radius = chebyshev_ball(a, b, lb, ub, float(r_max))
    if status != OPTIMAL or radius <= 0:
        return None
    return center, float(radius)
