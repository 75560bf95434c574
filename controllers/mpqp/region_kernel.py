"""The per-region pipeline in one compiled call (numba): an active set's law, its region's
half-spaces, their normalization and pruning, the Chebyshev ball and the facet tests.

``build`` is the whole of :func:`controllers.mpqp.region.build_region` except the rare
fallbacks to HiGHS, which it reports instead of taking (``status`` and ``decided``).
``optimal_at`` is the exact KKT check of the explorer's guesses.  LICQ is decided by
:func:`controllers.mpqp.kkt.independent`'s test; the ray
directions are passed in, so a region is a pure function of its active set.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from controllers.mpqp.dense_lp import OPTIMAL, chebyshev_ball, columns, lp_max_in, min_ratio, workspace
from controllers.mpqp.spd_kernel import gram_cholesky, solve_cholesky, span_coefficients

BUILT, NOT_REGION, NEED_HIGHS = 0, 1, 2  #: ``build`` status: a region, none, ask HiGHS for the ball
FACET, REDUNDANT, UNDECIDED = 1, 0, -1  #: per row of ``build``'s rows
PRUNED = 2  #: inside ``facets`` only: redundant by the bounding-box test
GUESS_NONE, GUESS_OK, GUESS_RAY = 0, 1, 2  #: per facet of ``guesses``: solve the QP, the guess, boundary
REFINE_TOL = 1e-13  #: a KKT law's residual (relative) above which one step of refinement runs
REFINE_ABOVE = 1e4  #: ... tested only where the law's largest coefficient (of U or lambda) exceeds this
BOX_PRUNE_ROWS = 6  #: the bounding-box test runs when more than this many rows per parameter are left


@njit(cache=True)
def _law(GHi, HiF, GHiG, GHiF, W, E, active):  # pragma: no cover - compiled
    """(ok, F, g, lam_F, lam_g) of an active set: U = F theta + g, lambda = lam_F theta + lam_g."""
    k = active.shape[0]
    n, p = HiF.shape
    F = -HiF.copy()
    g = np.zeros(n)
    lam_F = np.zeros((k, p))
    lam_g = np.zeros(k)
    if k == 0:
        return True, F, g, lam_F, lam_g
    if k > n:
        return False, F, g, lam_F, lam_g
    L, ok = gram_cholesky(GHiG, active, np.bool_(True))  # np.bool_: one compiled version, not one per literal
    if not ok:
        return False, F, g, lam_F, lam_g
    rhs = np.empty((k, p + 1))
    for i in range(k):
        a = active[i]
        for j in range(p):
            rhs[i, j] = -(E[a, j] + GHiF[a, j])
        rhs[i, p] = -W[a]
    sol = solve_cholesky(L, rhs)
    for i in range(k):
        for j in range(p):
            lam_F[i, j] = sol[i, j]
        lam_g[i] = sol[i, p]
    for r in range(n):  # U = -HiF theta - (H^-1 G_A') lambda, with H^-1 G_A' = GHi[A]'
        for i in range(k):
            hg = GHi[active[i], r]
            for j in range(p):
                F[r, j] -= hg * lam_F[i, j]
            g[r] -= hg * lam_g[i]
    return True, F, g, lam_F, lam_g


@njit(cache=True)
def optimal_at(GHi, HiF, GHiG, GHiF, G, W, E, theta, active, tol):  # pragma: no cover - compiled
    """Whether ``active`` is independent and optimal at ``theta``: multipliers >= 0 (within
    ``tol`` times the largest of them, at least 1), the primal rows hold and the active ones are
    tight (each within ``tol`` times its own right-hand side, at least 1: a far-off row with
    |W_i| of 1e7 must not loosen the test of the others).  The multipliers and U are solved at
    ``theta`` alone (one right-hand side, not the law's p + 1): the walk checks some ten guesses
    a region, and the law of each was most of the guesses' time."""
    k = active.shape[0]
    q, n = G.shape
    p = theta.shape[0]
    if k > n:
        return False
    rhs = W.copy()  # W + E theta, every row
    for i in range(q):
        v = 0.0
        for j in range(p):
            v += E[i, j] * theta[j]
        rhs[i] += v
    u = np.zeros(n)  # U = -HiF theta - (H^-1 G_A') lambda
    for r in range(n):
        v = 0.0
        for j in range(p):
            v -= HiF[r, j] * theta[j]
        u[r] = v
    if k > 0:
        L, ok = gram_cholesky(GHiG, active, np.bool_(True))
        if not ok:
            return False
        b = np.empty((k, 1))  # (G_A H^-1 G_A') lambda = -(E_A + G_A H^-1 F') theta - W_A
        for i in range(k):
            a = active[i]
            v = 0.0
            for j in range(p):
                v += GHiF[a, j] * theta[j]
            b[i, 0] = -(rhs[a] + v)
        lam = solve_cholesky(L, b)[:, 0]
        lam_scale = 1.0
        for i in range(k):
            lam_scale = max(lam_scale, abs(lam[i]))
        for i in range(k):
            if lam[i] < -tol * lam_scale:
                return False
        for i in range(k):
            a = active[i]
            for r in range(n):
                u[r] -= GHi[a, r] * lam[i]
    gu = np.empty(q)
    for i in range(q):  # every row holds
        v = 0.0
        for r in range(n):
            v += G[i, r] * u[r]
        gu[i] = v
        if v > rhs[i] + tol * max(1.0, abs(rhs[i])):
            return False
    for i in range(k):  # the active rows tight: on a nearly dependent set the law's round-off can
        a = active[i]   # leave them slack (not a KKT point)
        if abs(gu[a] - rhs[a]) > tol * max(1.0, abs(rhs[a])):
            return False
    return True


@njit(cache=True)
def _exchange_guess(L, GHiG, active, lam, c, out_row):  # pragma: no cover - compiled
    """Where constraint c joins a set whose rows span it (G_c = sum alpha_i G_i over the set),
    the member that leaves with it: the ratio test's j = argmin over alpha_i > 0 of
    lambda_i / alpha_i at the point across (``lam``: the set's multipliers there; ``L``: the
    :func:`gram_cholesky` factor of the set, without the LICQ test, once a region).  Writes the
    sorted set A + {c} - {j} into ``out_row`` (padded with -1) and returns GUESS_OK; GUESS_RAY
    where c is spanned and no member can leave (every alpha_i <= 0: the facet lies on the
    feasible set's boundary, by the dual ray of :func:`certificate_kernel._exchange`);
    GUESS_NONE where c is not spanned."""
    k = active.shape[0]
    spanned, alpha, amax = span_coefficients(L, GHiG, active, c)
    if not spanned or amax == 0.0:
        return GUESS_NONE
    best, leave = np.inf, -1
    for s in range(k):
        if alpha[s] > 1e-12 * amax and lam[s] / alpha[s] < best:
            best, leave = lam[s] / alpha[s], s
    if leave < 0:
        return GUESS_RAY
    n_out = 0
    for s in range(k):
        if s != leave:
            out_row[n_out] = active[s]
            n_out += 1
    out_row[n_out] = c
    out_row[:n_out + 1] = np.sort(out_row[:n_out + 1])
    out_row[n_out + 1:] = -1
    return GUESS_OK


@njit(cache=True)
def guesses(GHi, HiF, GHiG, GHiF, G, W, E, active, kind, points, rows, tol):  # pragma: no cover
    """For each facet in ``rows``: the active set across it (its multiplier's constraint
    leaves, or its constraint joins; where the joining constraint is spanned by the set's rows,
    the exchange the ratio test picks), padded with -1, and a flag: GUESS_OK where that set is
    optimal at the facet's point across (:func:`optimal_at`), GUESS_RAY where the facet lies on
    the feasible set's boundary (a dual ray: the QP across is infeasible, no need to solve it;
    on random seed 63 of the field's class 23 659 of the walk's 32 647 QPs were such), else
    GUESS_NONE (the caller solves the QP there)."""
    k = active.shape[0]
    out = np.full((rows.shape[0], k + 1), -1, dtype=np.int64)
    ok = np.zeros(rows.shape[0], dtype=np.int8)
    have_law = False
    factored = False
    L = np.zeros((k, k))
    lam_F, lam_g = np.zeros((k, points.shape[1])), np.zeros(k)
    for r in range(rows.shape[0]):
        row = rows[r]
        c = kind[row]
        n_out = 0
        if c < 0:
            leave = active[-1 - c]
            for a in active:
                if a != leave:
                    out[r, n_out] = a
                    n_out += 1
        else:
            for a in active:
                out[r, n_out] = a
                n_out += 1
            out[r, n_out] = c
            n_out += 1
        out[r, :n_out] = np.sort(out[r, :n_out])
        if optimal_at(GHi, HiF, GHiG, GHiF, G, W, E, points[row], out[r, :n_out].copy(), tol):
            ok[r] = GUESS_OK
        if ok[r] == GUESS_OK or c < 0 or k == 0:
            continue
        if not have_law:  # the set's multipliers and its factor, once a facet needs them
            good, F, g, lam_F, lam_g = _law(GHi, HiF, GHiG, GHiF, W, E, active)
            if not good:
                continue
            L, factored = gram_cholesky(GHiG, active, np.bool_(False))
            have_law = True
        if not factored:
            continue
        lam = lam_F @ points[row] + lam_g
        how = _exchange_guess(L, GHiG, active, lam, c, out[r])
        if how == GUESS_RAY:
            ok[r] = GUESS_RAY
        elif how == GUESS_OK:
            m = 0
            while m < out.shape[1] and out[r, m] >= 0:
                m += 1
            if optimal_at(GHi, HiF, GHiG, GHiF, G, W, E, points[row], out[r, :m].copy(), tol):
                ok[r] = GUESS_OK
    return out, ok


@njit(cache=True)
def _raw_rows(G, W, E, F, g, lam_F, lam_g, active):  # pragma: no cover - compiled
    """The region's rows before any test: multiplier rows (lambda >= 0), then the primal rows
    of the inactive constraints, as (rows, rhs, kind, m) with the first m rows filled."""
    q = G.shape[0]
    p = F.shape[1]
    k = active.shape[0]
    in_active = np.zeros(q, dtype=np.bool_)
    for i in range(k):
        in_active[active[i]] = True
    rows = np.empty((q, p))
    rhs = np.empty(q)
    kind = np.empty(q, dtype=np.int64)
    for i in range(k):  # lambda >= 0  ->  -lam_F theta <= lam_g
        rows[i] = -lam_F[i]
        rhs[i] = lam_g[i]
        kind[i] = -1 - i
    m = k
    for c in range(q):  # primal: (G_c F - E_c) theta <= W_c - G_c g
        if in_active[c]:
            continue
        gc = G[c]
        rows[m] = gc @ F - E[c]
        rhs[m] = W[c] - gc @ g
        kind[m] = c
        m += 1
    return rows, rhs, kind, m


@njit(cache=True)
def _constant_tols(rows, kind, k, m, G, E, F):  # pragma: no cover - compiled
    """(norms, tiny) of the first m rows: a row is constant (its normal round-off) when its norm
    is at most tiny, 1e-10 of the size of the terms it was summed from: for a primal row
    |G_c| |F| + |E_c|, for multiplier rows the largest multiplier row (one solve gives them
    all).  Each kind on its own scale: a nearly dependent active set has multiplier rows of 1e12
    beside primal rows of 1, and one scale for all would call the primal rows constant and the
    region empty."""
    n, p = F.shape
    norms = np.empty(m)
    tiny = np.empty(m)
    lam_max = 0.0
    for i in range(m):
        norms[i] = np.sqrt(np.sum(rows[i] * rows[i]))
        if i < k:
            lam_max = max(lam_max, norms[i])
    for i in range(m):
        if i < k:
            tiny[i] = 1e-10 * max(1.0, lam_max)
            continue
        c = kind[i]
        size = 0.0
        for t in range(p):
            term = abs(E[c, t])
            for j in range(n):
                term += abs(G[c, j] * F[j, t])
            size += term * term
        tiny[i] = 1e-10 * max(1.0, np.sqrt(size))
    return norms, tiny


@njit(cache=True)
def _distinct(rows, rhs, kind, keep):  # pragma: no cover - compiled
    """Which of the rows marked ``keep`` stay once duplicates (same normal and offset within
    1e-9) are dropped: one of each, a primal row preferred."""
    m, p = keep.shape[0], rows.shape[1]
    kept = np.zeros(m, dtype=np.bool_)
    for primal_pass in (True, False):
        for i in range(m):
            if not keep[i] or (kind[i] >= 0) != primal_pass:
                continue
            dup = False
            for j in range(m):
                if not kept[j]:
                    continue
                if abs(rhs[i] - rhs[j]) > 1e-9:
                    continue
                same = True
                for t in range(p):
                    if abs(rows[i, t] - rows[j, t]) > 1e-9:
                        same = False
                        break
                if same:
                    dup = True
                    break
            if not dup:
                kept[i] = True
    return kept


@njit(cache=True)
def _rows(G, W, E, F, g, lam_F, lam_g, active, lb, ub, row_tol, scale):  # pragma: no cover - compiled
    """The region's unit rows (multiplier rows, then primal rows) after the constant-row, box and
    duplicate tests: (empty, rows, rhs, kind)."""
    p = F.shape[1]
    rows, rhs, kind, m = _raw_rows(G, W, E, F, g, lam_F, lam_g, active)
    norms, tiny = _constant_tols(rows, kind, active.shape[0], m, G, E, F)
    keep = np.zeros(m, dtype=np.bool_)
    for i in range(m):
        if norms[i] <= tiny[i]:
            if rhs[i] < -row_tol * scale:
                return True, rows[:0], rhs[:0], kind[:0]  # 0 <= negative: empty
            continue
        rows[i] /= norms[i]
        rhs[i] /= norms[i]
        box_max = 0.0  # rows that the parameter box alone satisfies are redundant
        for j in range(p):
            box_max += max(rows[i, j] * lb[j], rows[i, j] * ub[j])
        keep[i] = box_max > rhs[i] + row_tol
    idx = np.nonzero(_distinct(rows, rhs, kind, keep))[0]
    return False, rows[idx].copy(), rhs[idx].copy(), kind[idx].copy()


@njit(cache=True)
def _dot(a, b):  # pragma: no cover - compiled
    """a'b summed in order: the same bits on every machine (``@`` calls the BLAS, whose kernels
    sum in the order of the processor they run on, and spend longer on the call than on the
    sum for vectors of a dozen entries)."""
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * b[i]
    return s


@njit(cache=True)
def _first_hit(slack, rate, k):  # pragma: no cover - compiled
    """(t, j, hits): the smallest slack_j / rate_j over the rows j < k that rate > 1e-14, its
    row (-1: none) and how many rows reach it within a relative 1e-9 (a tie when not 1)."""
    t_min, first = min_ratio(slack, rate, k)
    hits = 0
    if first >= 0:
        lim = t_min * (1 + 1e-9) + 1e-15
        for j in range(k):
            if rate[j] > 1e-14 and slack[j] / rate[j] <= lim:
                hits += 1
    return t_min, first, hits


@njit(cache=True)
def facets(rows, rhs, lb, ub, center, dirs, row_tol):  # pragma: no cover - compiled
    """Per row: FACET, REDUNDANT or UNDECIDED (the dense LP failed: ask HiGHS), and a point
    on each facet.  Rays from the centre along each row normal and along ``dirs``: the first
    row a ray hits, when it is hit alone, is a facet; an LP decides the rows no ray hit.  The
    LPs (twenty a region on random problems of the class) share one workspace and one copy of
    the known facets, rebuilt only when a facet joins it."""
    m, p = rows.shape
    decided = np.full(m, REDUNDANT, dtype=np.int64)
    points = np.zeros((m, p))
    if m == 0:
        return decided, points
    mb = m + 2 * p
    all_rows = np.zeros((mb, p))
    all_rhs = np.empty(mb)
    all_rows[:m] = rows
    all_rhs[:m] = rhs
    for j in range(p):
        all_rows[m + j, j] = 1.0
        all_rhs[m + j] = ub[j]
        all_rows[m + p + j, j] = -1.0
        all_rhs[m + p + j] = -lb[j]
    all_t = all_rows.T.copy()
    slack = np.empty(mb)
    for j in range(mb):
        slack[j] = all_rhs[j] - _dot(all_rows[j], center)
    rate = np.empty(mb)
    counts = np.zeros(m)
    for r in range(m + dirs.shape[0]):
        d = rows[r] if r < m else dirs[r - m]
        columns(all_t, mb, d, rate)
        tmin, first, hits = _first_hit(slack, rate, mb)
        if first < 0 or first >= m or not np.isfinite(tmin) or hits != 1:
            continue
        for t in range(p):
            points[first, t] += center[t] + tmin * d[t]
        counts[first] += 1.0
    for i in range(m):
        if counts[i] > 0:
            points[i] /= counts[i]
            decided[i] = FACET
    ws = workspace(mb, p)
    x = ws[0]
    known = (np.empty((mb, p)), np.empty((p, mb)), np.empty(mb))  # the known facets' rows, A', b
    _box_prune(rows, rhs, all_rows, all_rhs, center, decided, row_tol, ws, known)
    step = np.empty(p)
    relaxed = np.empty(mb)
    for i in range(m):
        if decided[i] == FACET or decided[i] == PRUNED:
            decided[i] = decided[i] if decided[i] == FACET else REDUNDANT
            continue
        if _clarkson(i, rows, rhs, all_rows, all_t, all_rhs, center, decided, points, row_tol, ws, known,
                     slack, rate, step):
            continue
        relaxed[:] = all_rhs
        relaxed[i] += 1.0
        if lp_max_in(all_rows, all_t, relaxed, mb, rows[i], center, 500, rhs[i] + 1e-6, ws) != OPTIMAL:
            decided[i] = UNDECIDED
            continue
        top = _dot(rows[i], x)
        if top <= rhs[i] + row_tol:
            continue
        # the segment centre -> x crosses row i inside all other rows: a point on facet i
        rise = top - _dot(rows[i], center)
        s = (rhs[i] - _dot(rows[i], center)) / rise if rise > 1e-15 else 1.0
        s = min(max(s, 0.0), 1.0)
        for t in range(p):
            points[i, t] = center[t] + s * (x[t] - center[t])
        decided[i] = FACET
    return decided, points


@njit(cache=True)
def _known(rows, rhs, all_rows, all_rhs, decided, known):  # pragma: no cover - compiled
    """The polytope of the facets known so far and the parameter box (the last 2p rows of
    ``all_rows``), written into the first k rows of ``known`` (rows, their transpose, right-hand
    sides); returns k."""
    sub, sub_t, sub_rhs = known
    m, p = rows.shape
    k = 0
    for j in range(m + 2 * p):
        if j < m and decided[j] != FACET:
            continue
        for t in range(p):
            sub[k, t] = all_rows[j, t]
            sub_t[t, k] = all_rows[j, t]
        sub_rhs[k] = all_rhs[j]
        k += 1
    return k


@njit(cache=True)
def _box_prune(rows, rhs, all_rows, all_rhs, center, decided, row_tol, ws,
               known):  # pragma: no cover - compiled
    """Mark PRUNED the rows that the bounding box of the facets known so far (and the parameter
    box) keeps strictly satisfied: redundant, as that box holds the region.  2p LPs, run only
    when more than BOX_PRUNE_ROWS * p rows are left to decide.  Facet tests a region (a sample of
    each problem's regions, the same day, best of 5 or 7 runs), with the test from 4p rows left,
    from 6p, and never: the Ts 0.05 N 5 law (62 rows, 6 parameters) 156 / 147 / 178 us; random
    problems of 6 parameters and 34-39 rows (seeds 50 55 82 98) 118-139 / 99-119 / 99-120 us
    (with about 25 rows left the box of the known facets is too loose to prune); 2 parameters
    and 31-36 rows (seeds 28 84) 15-17 / 14-17 / 29-32 us; the tracking N 3 law (35 rows, 11
    parameters) never runs it."""
    m, p = rows.shape
    left = 0
    for i in range(m):
        left += decided[i] != FACET
    if left <= BOX_PRUNE_ROWS * p:
        return
    k = _known(rows, rhs, all_rows, all_rhs, decided, known)
    sub, sub_t, sub_rhs = known
    lo = np.empty(p)
    hi = np.empty(p)
    c = np.zeros(p)
    x = ws[0]
    for j in range(p):
        for sign in (1.0, -1.0):
            c[:] = 0.0
            c[j] = sign
            if lp_max_in(sub, sub_t, sub_rhs, k, c, center, 500, np.inf, ws) != OPTIMAL:
                return  # no box: Clarkson's LPs decide every row
            if sign > 0:
                hi[j] = x[j]
            else:
                lo[j] = x[j]
    for i in range(m):
        if decided[i] == FACET:
            continue
        top = 0.0
        for j in range(p):
            top += max(rows[i, j] * lo[j], rows[i, j] * hi[j])
        if top <= rhs[i] - row_tol:
            decided[i] = PRUNED


@njit(cache=True)
def _clarkson(i, rows, rhs, all_rows, all_t, all_rhs, center, decided, points, row_tol, ws, known,
              slack, rate, step):  # pragma: no cover - compiled
    """Decide row ``i`` with LPs over the facets known so far and the box only (Clarkson's
    method): a row redundant there is redundant; otherwise the segment from the centre to the
    LP's point first crosses a facet of the region (a new one joins the known set, with its
    point) or row i itself (a facet).  False when undecided (an LP failed, or the first
    crossing is a tie): the caller then asks the LP over every row.  ``slack`` holds the rows'
    slacks at the centre (its first m entries are read); ``all_t`` is all_rows'; ``rate`` and
    ``step`` are scratch."""
    m, p = rows.shape
    x = ws[0]
    sub, sub_t, sub_rhs = known
    k = _known(rows, rhs, all_rows, all_rhs, decided, known)
    for _ in range(m):
        if lp_max_in(sub, sub_t, sub_rhs, k, rows[i], center, 500, rhs[i] + 1e-6, ws) != OPTIMAL:
            return False
        if _dot(rows[i], x) <= rhs[i] + row_tol:
            decided[i] = REDUNDANT  # redundant in a polytope that holds the region
            return True
        for t in range(p):
            step[t] = x[t] - center[t]
        columns(all_t, m, step, rate)
        t_first, first, ties = _first_hit(slack, rate, m)
        if first < 0 or t_first > 1.0 or ties != 1 or decided[first] == FACET:
            return False
        decided[first] = FACET
        for t in range(p):
            points[first, t] = center[t] + t_first * step[t]
        if first == i:
            return True
        k = _known(rows, rhs, all_rows, all_rhs, decided, known)
    return False


@njit(cache=True)
def _kkt_law(H, Ft, G, W, E, active, F, g, lam_F, lam_g):  # pragma: no cover - compiled
    """The law of ``active`` from the whole KKT system [H G_A'; G_A 0] [U; lambda] =
    [-F' theta; W_A + E_A theta], solved by LU, into F, g, lam_F, lam_g.  The normal equations of
    :func:`_law` square the condition of G_A and write U as a difference of H^-1 F' theta and
    H^-1 G_A' lambda, which loses the digits of U where the multipliers are large (a nearly
    dependent set, big-M rows); the stored law is solved here instead.  LU leaves a residual of
    the order of eps |K| |X|, and where the multipliers' law is huge (|lam_F| of 1e7 to 2e11 on
    random seed 1) that residual reaches the active rows of U: the stored law broke its own
    active constraints by 1e-8, and by 1.9e-4 in one region, at its own centre. Where the
    residual shows it, one step of iterative refinement (the residual solved for and added:
    row by row backward stable, Skeel) brings it to 1e-13 (1.1e-10 in that region)."""
    n, p = Ft.shape
    k = active.shape[0]
    K = np.zeros((n + k, n + k))
    R = np.zeros((n + k, p + 1))
    K[:n, :n] = H
    for i in range(k):
        a = active[i]
        for r in range(n):
            K[r, n + i] = G[a, r]
            K[n + i, r] = G[a, r]
        for j in range(p):
            R[n + i, j] = E[a, j]
        R[n + i, p] = W[a]
    for r in range(n):
        for j in range(p):
            R[r, j] = -Ft[r, j]
    X = np.linalg.solve(K, R)
    if np.abs(X).max() > REFINE_ABOVE:  # else eps |K| |X| is round-off already: no residual needed
        res = R - K @ X
        if np.abs(res).max() > REFINE_TOL * (1.0 + np.abs(R).max()):
            X = X + np.linalg.solve(K, res)
    F[:, :] = X[:n, :p]
    g[:] = X[:n, p]
    lam_F[:, :] = X[n:, :p]
    lam_g[:] = X[n:, p]


@njit(cache=True)
def build(GHi, HiF, GHiG, GHiF, G, W, E, lb, ub, active, dirs, row_tol, radius_tol,
          scale, H, Ft, precise):  # pragma: no cover - compiled
    """The region of ``active``: (status, rows, rhs, kind, F, g, lam_F, lam_g, centre, radius,
    decided, points).  status NOT_REGION: LICQ fails, empty or thin; NEED_HIGHS: the dense LP
    could not find the Chebyshev ball (the caller asks HiGHS and calls :func:`facets`).  The law
    is solved from the whole KKT system (``H``, ``Ft`` = F', see :func:`_kkt_law`) when
    ``precise``; LU raises LinAlgError where that system is singular to working precision (a set
    that passed the LICQ test by a hair), and the caller builds it again without."""
    p = HiF.shape[1]
    ok, F, g, lam_F, lam_g = _law(GHi, HiF, GHiG, GHiF, W, E, active)
    if ok and precise and active.shape[0] > 0:
        _kkt_law(H, Ft, G, W, E, active, F, g, lam_F, lam_g)
    center = np.zeros(p)
    none_dec = np.zeros(0, dtype=np.int64)
    none_pts = np.zeros((0, p))
    if not ok:
        return NOT_REGION, np.zeros((0, p)), np.zeros(0), none_dec, F, g, lam_F, lam_g, center, 0.0, \
            none_dec, none_pts
    empty, rows, rhs, kind = _rows(G, W, E, F, g, lam_F, lam_g, active, lb, ub, row_tol, scale)
    if empty:
        return NOT_REGION, rows, rhs, kind, F, g, lam_F, lam_g, center, 0.0, none_dec, none_pts
    status, center, radius = chebyshev_ball(rows, rhs, lb, ub, 1e3)
    if status != OPTIMAL:
        return NEED_HIGHS, rows, rhs, kind, F, g, lam_F, lam_g, center, 0.0, none_dec, none_pts
    if radius < radius_tol * scale:
        return NOT_REGION, rows, rhs, kind, F, g, lam_F, lam_g, center, radius, none_dec, none_pts
    decided, points = facets(rows, rhs, lb, ub, center, dirs, row_tol)
    return BUILT, rows, rhs, kind, F, g, lam_F, lam_g, center, radius, decided, points
