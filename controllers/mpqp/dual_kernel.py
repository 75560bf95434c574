"""Goldfarb-Idnani dual active-set method, compiled with numba (see qp.dual_active_set).

Crossing a facet of a region means solving the QP just beyond it, warm-started
from the region's own active set; the region explorer does this thousands of
times on problems of a few variables, where numpy's per-call overhead dominates.
Status: 0 optimal, 1 infeasible, 2 iteration limit or a cycle, 3 a ray that does not hold (below);
the outer iterations taken come with it.

On a degenerate point the method can cycle: zero-length steps add and drop the same rows
forever.  The state after each outer iteration is the working set alone (x and the
multipliers are re-solved on it), so a working set seen before is a cycle, and the method
stops there (status 2) instead of running to its iteration limit: on the Ts 0.05 N 5
regulation law about 1.7 % of the crossings cycle, each of them took 1.5 ms to reach the
limit of 200 iterations.

Infeasible is said only where the dual ray holds: the violated row j is (within round-off) a
combination of the working rows with multipliers r <= 0, so y = e_j - r is a Farkas ray, up to its
residual v = G_j - sum_a r_a G_a.  A feasible U would then satisfy v'U <= y'(W + E theta) =
-(violation) + v'x, so none lies within reach = (violation - v'x) / |v| of the origin.  The
verdict stands where that reach is above RAY_REACH (1 + |x|); below it the rows are dependent only
nearly and the status is 3: :func:`controllers.mpqp.qp.dual_active_set` asks an LP whether the
QP is feasible there (infeasible: said so; feasible: STALLED, and the caller falls back to DAQP,
then proxsuite; proxsuite took tens of ms on each of the infeasible ones).  On the regulation
Ts 0.05 N 3 law, 70 of 400 infeasible verdicts of the walk were at points with feasible U (least
violation down to -5.8) and had a reach of at most 0.62 (1 + |x|); the true ones a median of 1e11
(random seed 63: 3e6), 6 % of them below 1e3.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from controllers.mpqp.dense_lp import min_ratio
from controllers.mpqp.spd_kernel import cholesky, solve_cholesky

RAY_REACH = 1e3  #: a Farkas ray with a residual stands where no feasible U lies within this (1 + |x|)


@njit(cache=True)
def _sub(M, idx, k):  # pragma: no cover
    out = np.empty((k, k))
    for a in range(k):
        for b in range(k):
            out[a, b] = M[idx[a], idx[b]]
    return out


@njit(cache=True)
def _spd_solve(S, b):  # pragma: no cover
    """x with S x = b for the working set's S (positive definite): Cholesky in place of LAPACK's
    LU.  Raises on a pivot <= 0 (a numerically dependent working set), as LU does on a singular
    matrix."""
    L, ok = cholesky(S, np.bool_(False))
    if not ok:
        raise ValueError("dependent working set")
    return solve_cholesky(L, b.reshape(b.shape[0], 1))[:, 0]


@njit(cache=True)
def _kkt(Hi, G, GHiG, GHiF, HiF, W, E, theta, work, k):  # pragma: no cover
    n = Hi.shape[0]
    x = -(HiF @ theta)
    lam = np.zeros(k)
    if k == 0:
        return x, lam
    S = _sub(GHiG, work, k)
    rhs = np.empty(k)
    for a in range(k):
        r = work[a]
        rhs[a] = W[r] + (E[r] + GHiF[r]) @ theta
    lam = -_spd_solve(S, rhs)  # S is positive definite for independent rows
    gt = np.zeros(n)
    for a in range(k):
        gt += G[work[a]] * lam[a]
    x = x - Hi @ gt
    return x, lam


@njit(cache=True)
def gi_solve(Hi, G, GHi, GHiG, GHiF, HiF, W, E, theta, start, max_iter):  # pragma: no cover
    """Status 2 (let the caller fall back) if a working set turns out numerically dependent."""
    try:
        return _gi(Hi, G, GHi, GHiG, GHiF, HiF, W, E, theta, start, max_iter)
    except Exception:
        return 2, start.copy(), np.zeros(Hi.shape[0]), np.zeros(0), 0


@njit(cache=True)
def _dual_feasible_start(Hi, G, GHiG, GHiF, HiF, W, E, theta, start):  # pragma: no cover
    """(work, k, x, lam): ``start`` (at most n rows) reduced, dropping the most negative
    multiplier, until every multiplier is non-negative."""
    n = G.shape[1]
    work = np.empty(n + 1, dtype=np.int64)
    k = 0
    for i in range(start.shape[0]):
        if k < n:
            work[k] = start[i]
            k += 1
    x, lam = _kkt(Hi, G, GHiG, GHiF, HiF, W, E, theta, work, k)
    while k > 0:
        worst = 0
        for a in range(1, k):
            if lam[a] < lam[worst]:
                worst = a
        if lam[worst] >= 0.0:
            break
        for a in range(worst, k - 1):
            work[a] = work[a + 1]
        k -= 1
        x, lam = _kkt(Hi, G, GHiG, GHiF, HiF, W, E, theta, work, k)
    return work, k, x, lam


@njit(cache=True)
def _most_violated(G, x, rhs, in_work, tol):  # pragma: no cover
    """The constraint outside the working set violated most (beyond its own tol), or -1."""
    viol = G @ x - rhs
    j = -1
    best = 0.0
    for i in range(G.shape[0]):
        if not in_work[i] and viol[i] > tol[i] and viol[i] > best:
            best = viol[i]
            j = i
    return j


@njit(cache=True)
def _direction(Hi, G, GHi, GHiG, work, k, gj):  # pragma: no cover
    """(z, r): the primal step direction for adding row gj, and the multipliers' rates."""
    if k == 0:
        return -(Hi @ gj), np.zeros(0)
    S = _sub(GHiG, work, k)
    b = np.empty(k)
    for a in range(k):
        b[a] = GHi[work[a]] @ gj
    r = _spd_solve(S, b)
    v = gj.copy()
    for a in range(k):
        v -= G[work[a]] * r[a]
    return -(Hi @ v), r


@njit(cache=True)
def _ray_holds(G, work, k, r, gj, x, viol):  # pragma: no cover
    """Whether y = e_j - r (r: the working rows' rates, none positive) proves the QP infeasible:
    no feasible U within RAY_REACH (1 + |x|) of the origin (see the module's docstring)."""
    v = gj.copy()
    for a in range(k):
        v -= G[work[a]] * r[a]
    vn = np.sqrt(v @ v)
    if vn == 0.0:
        return viol > 0.0
    return (viol - v @ x) / vn > RAY_REACH * (1.0 + np.sqrt(x @ x))


@njit(cache=True)
def _dual_ratio(lam, r, k):  # pragma: no cover
    """(t1, drop): the longest step before a working multiplier reaches zero, and which one."""
    return min_ratio(lam, r, k)


@njit(cache=True)
def _insert_sorted(work, k, j):  # pragma: no cover
    pos = k
    while pos > 0 and work[pos - 1] > j:
        work[pos] = work[pos - 1]
        pos -= 1
    work[pos] = j


@njit(cache=True)
def _seen(history, sizes, count, work, k):  # pragma: no cover
    """Whether ``work[:k]`` (sorted) is one of the ``count`` working sets in ``history``."""
    for h in range(count):
        if sizes[h] != k:
            continue
        same = True
        for a in range(k):
            if history[h, a] != work[a]:
                same = False
                break
        if same:
            return True
    return False


@njit(cache=True)
def _gi(Hi, G, GHi, GHiG, GHiF, HiF, W, E, theta, start, max_iter):  # pragma: no cover
    q, n = G.shape
    rhs = W + E @ theta
    tol = np.empty(q)  # per row: one far-off row (|W_i| of 1e7) must not loosen the others
    for i in range(q):
        tol[i] = 1e-10 * max(1.0, abs(rhs[i]))
    work, k, x, lam = _dual_feasible_start(Hi, G, GHiG, GHiF, HiF, W, E, theta, start)
    in_work = np.zeros(q, dtype=np.bool_)
    for a in range(k):
        in_work[work[a]] = True
    history = np.empty((max_iter, n + 1), dtype=np.int64)  # the working sets after each iteration
    sizes = np.empty(max_iter, dtype=np.int64)
    for it in range(max_iter):
        j = _most_violated(G, x, rhs, in_work, tol)
        if j < 0:
            return 0, work[:k].copy(), x, lam, it
        gj = G[j]
        added = False
        for _inner in range(n + q + 1):
            z, r = _direction(Hi, G, GHi, GHiG, work, k, gj)
            gz = gj @ z
            t2 = np.inf
            if gz < -1e-10 * max(1.0, gj @ gj):
                t2 = (gj @ x - rhs[j]) / -gz
            t1, drop = _dual_ratio(lam, r, k)
            if t1 == np.inf and t2 == np.inf:  # infeasible, where the ray holds; else let the caller try
                holds = _ray_holds(G, work, k, r, gj, x, gj @ x - rhs[j])
                return 1 if holds else 3, work[:k].copy(), x, lam, it
            t = min(t1, t2)
            if t2 < np.inf:
                x = x + t * z
            for a in range(k):
                lam[a] -= t * r[a]
            if t2 <= t1:  # j joins the working set
                _insert_sorted(work, k, j)
                k += 1
                in_work[j] = True
                added = True
                break
            in_work[work[drop]] = False  # a multiplier reached zero: its row leaves
            for a in range(drop, k - 1):
                work[a] = work[a + 1]
                lam[a] = lam[a + 1]
            k -= 1
            lam = lam[:k].copy()
        if not added or _seen(history, sizes, it, work, k):
            return 2, work[:k].copy(), x, lam, it + 1
        history[it, :k] = work[:k]
        sizes[it] = k
        x, lam = _kkt(Hi, G, GHiG, GHiF, HiF, W, E, theta, work, k)
        for a in range(k):
            if lam[a] < 0.0 and lam[a] > -1e-9:
                lam[a] = 0.0
    return 2, work[:k].copy(), x, lam, max_iter
