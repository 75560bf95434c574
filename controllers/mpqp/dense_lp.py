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
def _project_out(basis, k, v):  # pragma: no cover - compiled
    """v minus its components along the orthonormal basis rows 0..k-1 (in place)."""
    n = v.shape[0]
    for r in range(k):
        dot = 0.0
        for i in range(n):
            dot += basis[r, i] * v[i]
        for i in range(n):
            v[i] -= dot * basis[r, i]


@njit(cache=True)
def _orthonormalize_into(basis, k, row):  # pragma: no cover - compiled
    """Gram-Schmidt ``row`` against basis rows 0..k-1 (twice, for stability) into row k;
    False when it is (numerically) in their span."""
    v = row.copy()
    _project_out(basis, k, v)
    _project_out(basis, k, v)
    vn = np.sqrt(np.sum(v * v))
    if vn <= 1e-12:
        return False
    basis[k] = v / vn
    return True


@njit(cache=True)
def lp_max(A, b, c, x0, max_iter, stop_above):  # pragma: no cover - compiled
    """Active-set walk; returns early (status 0) once c'x > stop_above."""
    m, n = A.shape
    x = x0.copy()
    work = np.empty(n, dtype=np.int64)
    basis = np.zeros((n, n))  # orthonormal basis of span(A_W), rows 0..k-1
    k = 0
    scale = 1.0
    for i in range(n):
        scale = max(scale, abs(c[i]))
    eps = 1e-12 * scale
    in_work = np.zeros(m, dtype=np.bool_)
    d = np.empty(n)
    for _ in range(max_iter):
        # d = projection of c onto null(A_W) via the orthonormal basis
        for i in range(n):
            d[i] = c[i]
        _project_out(basis, k, d)
        dn = 0.0
        for i in range(n):
            dn += d[i] * d[i]
        if dn > eps * eps and k < n:
            dnorm = np.sqrt(dn)
            best_t = np.inf
            best_j = -1
            for j in range(m):
                if in_work[j]:
                    continue
                rate = 0.0
                an = 0.0
                for i in range(n):
                    rate += A[j, i] * d[i]
                    an += A[j, i] * A[j, i]
                if rate > 1e-9 * dnorm * np.sqrt(an):
                    s = b[j]
                    for i in range(n):
                        s -= A[j, i] * x[i]
                    t = max(s, 0.0) / rate
                    if t < best_t:
                        best_t = t
                        best_j = j
            if best_j < 0:
                return UNBOUNDED, x
            obj = 0.0
            for i in range(n):
                x[i] += best_t * d[i]
                obj += c[i] * x[i]
            work[k] = best_j
            in_work[best_j] = True
            if not _orthonormalize_into(basis, k, A[best_j]):
                return ITER_LIMIT, x
            k += 1
            if obj > stop_above:
                return OPTIMAL, x
            continue
        if k == 0:
            return OPTIMAL, x
        # multipliers of c = A_W' mu (least squares on the working rows)
        aw = np.empty((k, n))
        for r in range(k):
            aw[r] = A[work[r]]
        gram = aw @ aw.T
        try:
            mu = np.linalg.solve(gram, aw @ c)
        except Exception:  # numerically dependent working set: let HiGHS decide
            return ITER_LIMIT, x
        worst = 0
        for i in range(1, k):
            if mu[i] < mu[worst]:
                worst = i
        if mu[worst] >= -1e-11 * scale:
            return OPTIMAL, x
        in_work[work[worst]] = False
        for i in range(worst, k - 1):
            work[i] = work[i + 1]
        k -= 1
        # rebuild the basis of the reduced working set
        for r in range(k):
            _orthonormalize_into(basis, r, A[work[r]])
    return ITER_LIMIT, x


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

    Starts from the box centre with the radius variable low enough to be strictly
    feasible, so no phase 1 is needed; an optimum radius <= 0 means empty (or thin).
    """
    n = a.shape[1]
    eye = np.eye(n)
    rows = np.vstack([a, eye, -eye])
    rhs = np.concatenate([b, ub, -lb])
    big_a = np.zeros((rows.shape[0] + 2, n + 1))
    big_a[:-2, :n] = rows
    big_a[:-2, n] = 1.0
    big_a[-2, n] = 1.0  # r <= r_max
    big_a[-1, n] = -1.0  # r >= -r_floor
    x0 = np.zeros(n + 1)
    x0[:n] = 0.5 * (lb + ub)
    slack = rhs - rows @ x0[:n]
    r0 = float(slack.min()) - 1.0
    big_b = np.concatenate([rhs, [r_max, -(r0 - 1.0)]])
    x0[n] = r0
    c = np.zeros(n + 1)
    c[n] = 1.0
    status, x = maximize(big_a, big_b, c, x0)
    if status != OPTIMAL:
        return None
    if x[n] <= 0:
        return None
    return x[:n], float(x[n])
