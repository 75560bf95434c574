"""The compiled half of the coverage certificate: facets matched by their combinatorial neighbour.

A facet of the region of active set A lies on the hyperplane where its row's constraint c turns
tight (row of kind c >= 0) or where the multiplier of member k vanishes (kind -1 - k).  On that
hyperplane the KKT solution of A equals that of A + {c} (resp. A - {A_k}), so the two regions cut
the hyperplane in the *same* set: when the neighbour's set is a region of the partition with a row
on the same hyperplane, normal reversed, the neighbour covers the whole facet from the other side.
No LP is needed, which is what keeps the certificate cheap on partitions of 10^5 regions.

A facet where a constraint c joins a set whose rows span G_c (a set of n rows, most often) is an
*exchange*: c joins and a member j leaves, G_c = sum_i alpha_i G_i.  On the facet's hyperplane the
KKT solutions of A and of A + {c} - {j} coincide, and the second set's multipliers are
lambda_i - lambda_j alpha_i / alpha_j and lambda_j / alpha_j: its region holds the part of the facet
where j attains min over alpha_i > 0 of lambda_i / alpha_i (the ratio test).  Those parts cover the
facet; it is settled when each part is either a region of the partition (with a facet on the same
hyperplane, normal reversed) or has no relative interior (one dense Chebyshev LP on the
hyperplane).

Active sets are found by a commutative hash (a sum of mixed members, so a neighbour's hash is one
addition away) and confirmed member by member.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from controllers.mpqp.dense_lp import OPTIMAL, chebyshev_ball
from controllers.mpqp.region_kernel import _law
from controllers.mpqp.spd_kernel import gram_cholesky, span_coefficients

#: how :func:`match` settled a row (0: not settled); RAY: on the feasible set's boundary
MATCHED, EXCHANGED, RAY = 1, 2, 3


@njit(cache=True)
def _mix(m):  # pragma: no cover - compiled
    """splitmix64 of member ``m`` (uint64 arithmetic wraps)."""
    z = np.uint64(m + 1) * np.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@njit(cache=True)
def set_key(members):  # pragma: no cover - compiled
    """The order-free 64-bit hash of an active set: the sum of its members' splitmix64 (members
    < 0 are padding); the walk's key of a set, too."""
    h = np.uint64(0)
    for m in members:
        if m >= 0:
            h += _mix(m)
    return h


@njit(cache=True)
def set_hashes(active, active_len):  # pragma: no cover - compiled
    """One order-free hash per region's active set (:func:`set_key`)."""
    out = np.zeros(active.shape[0], dtype=np.uint64)
    for i in range(active.shape[0]):
        out[i] = set_key(active[i, :active_len[i]])
    return out


@njit(cache=True)
def _is_set(active, active_len, i, j, join, leave):  # pragma: no cover - compiled
    """Whether region j's set is region i's set with ``join`` added (when >= 0) and ``leave``
    taken out (when >= 0)."""
    n_j = active_len[j]
    if n_j != active_len[i] + (join >= 0) - (leave >= 0):
        return False
    has_join = join < 0
    for t in range(n_j):  # every member of j is join, or a member of i other than leave
        m = active[j, t]
        if m == leave:
            return False
        if m == join:
            has_join = True
            continue
        found = False
        for s in range(active_len[i]):
            if active[i, s] == m:
                found = True
                break
        if not found:
            return False
    return has_join


@njit(cache=True)
def _opposite_row(A, b, offsets, j, a_row, b_row, tol):  # pragma: no cover - compiled
    """Whether region j has a row on the hyperplane of (a_row, b_row) with the normal reversed."""
    p = A.shape[1]
    for r in range(offsets[j], offsets[j + 1]):
        if abs(b[r] + b_row) > tol * max(1.0, abs(b_row)):
            continue
        same = True
        for t in range(p):
            if abs(A[r, t] + a_row[t]) > tol:
                same = False
                break
        if same:
            return True
    return False


@njit(cache=True)
def _find(hashes_sorted, order, active, active_len, A, b, offsets, i, row, join, leave, h,
          tol):  # pragma: no cover - compiled
    """The region whose set is region i's with ``join`` in and ``leave`` out (hash ``h``), when it
    has a row on ``row``'s hyperplane with the normal reversed; else -1."""
    pos = np.searchsorted(hashes_sorted, h)
    while pos < hashes_sorted.shape[0] and hashes_sorted[pos] == h:
        j = order[pos]
        if _is_set(active, active_len, i, j, join, leave) and \
                _opposite_row(A, b, offsets, j, A[row], b[row], tol):
            return j
        pos += 1
    return -1


@njit(cache=True)
def piece_radius(rows, rhs, a, off, lb, ub):  # pragma: no cover - compiled
    """The Chebyshev radius, within the hyperplane a'theta = off (a of unit norm), of
    {rows theta <= rhs} n box; -1 when empty (a constant row violated), -2 when the LP failed."""
    p = a.shape[0]
    m = rows.shape[0]
    if p == 1:  # the hyperplane is a point
        theta = a * off
        for r in range(m):
            if rows[r] @ theta > rhs[r] + 1e-12:
                return -1.0
        if theta[0] < lb[0] - 1e-12 or theta[0] > ub[0] + 1e-12:
            return -1.0
        return np.inf
    # The Householder reflection Q = I - 2 v v' / v'v maps a to -+e_0, and Q's columns 1..p-1 are
    # a basis of the hyperplane: row @ basis = (row - (2 row.v / v.v) v)[1:], O(p) a row without
    # forming Q (which, with a product per row, was 10 of the 23 us a call on random seed 63's
    # 194 171 pieces)
    v = a.copy()
    v[0] += 1.0 if a[0] >= 0 else -1.0
    w = 2.0 / (v @ v)
    big = np.empty((m + 2 * p, p - 1))
    big_rhs = np.empty(m + 2 * p)
    k = 0
    reach = 0.0
    for t in range(p):
        reach += max(abs(lb[t]), abs(ub[t])) ** 2
    reach = np.sqrt(reach) + abs(off)
    for r in range(m + 2 * p):  # the rows, then the box's (+e_t <= ub_t, -e_t <= -lb_t)
        nz2 = 0.0
        if r < m:
            dot = 0.0
            ra = 0.0
            for t in range(p):
                dot += rows[r, t] * v[t]
                ra += rows[r, t] * a[t]
            f = w * dot
            for t in range(1, p):
                z = rows[r, t] - f * v[t]
                big[k, t - 1] = z
                nz2 += z * z
            sz = rhs[r] - ra * off
        else:
            t0 = (r - m) % p
            sign = 1.0 if r - m < p else -1.0
            f = w * sign * v[t0]
            for t in range(1, p):
                z = (sign if t == t0 else 0.0) - f * v[t]
                big[k, t - 1] = z
                nz2 += z * z
            sz = (ub[t0] if sign > 0 else -lb[t0]) - sign * a[t0] * off
        nz = np.sqrt(nz2)
        if nz <= 1e-12:
            if sz < -1e-12:
                return -1.0
            continue
        for t in range(p - 1):
            big[k, t] /= nz
        big_rhs[k] = sz / nz
        k += 1
    box = np.full(p - 1, reach)
    status, centre, radius = chebyshev_ball(big[:k], big_rhs[:k], -box, box, 1e3)
    if status != OPTIMAL:
        return -2.0
    return radius


@njit(cache=True)
def _region_factors(GHi, HiF, GHiG, GHiF, W, E, active, active_len, i):  # pragma: no cover - compiled
    """(ok, the Cholesky factor of region i's G_A H^-1 G_A', its multipliers' law lam_F, lam_g)."""
    k = active_len[i]
    act = active[i, :k].copy()
    L, ok = gram_cholesky(GHiG, act, np.bool_(False))
    if not ok:
        return False, L, np.zeros((k, E.shape[1])), np.zeros(k)
    ok, F, g, lam_F, lam_g = _law(GHi, HiF, GHiG, GHiF, W, E, act)
    return ok, L, lam_F, lam_g


@njit(cache=True)
def _exchange(L, lam_F, lam_g, GHiG, lb, ub, A, b, offsets, active, active_len, hashes, sorted_h,
              order, i, row, c, tol, sliver, first_piece):  # pragma: no cover - compiled
    """(EXCHANGED when the facet ``row`` (constraint c joins region i's set) is settled as an
    exchange, RAY when it lies on the feasible set's boundary, else 0; whether an exchange
    partner it found is a region at or past ``first_piece``) (``L``, ``lam_F``, ``lam_g``:
    :func:`_region_factors` of region i).

    RAY: G_c = sum alpha_i G_i over the set with every alpha_i <= 0.  Any feasible U then has
    G_c U >= sum alpha_i (W_i + E_i theta), so feasibility needs
    sum alpha_i (W_i + E_i theta) <= W_c + E_c theta: a valid inequality of K whose hyperplane is
    the facet's (on the region both sides agree, the set's rows being tight).  Beyond the facet
    it is violated: the QP is infeasible there (the multipliers (-alpha, 1) are its dual ray)."""
    k = active_len[i]
    act = active[i, :k].copy()
    spanned, alpha, amax = span_coefficients(L, GHiG, act, c)
    if not spanned:
        return 0, False  # G_c is not in the span of the set's rows: no exchange
    lo, hi = offsets[i], offsets[i + 1]
    m_own = hi - lo - 1
    n_pos = 0
    for s in range(k):
        n_pos += alpha[s] > 1e-12 * amax
    if n_pos == 0:
        return RAY, False  # nothing can leave: beyond lies the feasible set's boundary
    rows = np.empty((m_own + n_pos, A.shape[1]))
    rrhs = np.empty(m_own + n_pos)
    via_piece = False
    for t in range(k):
        if not alpha[t] > 1e-12 * amax:
            continue
        j = act[t]
        partner = _find(sorted_h, order, active, active_len, A, b, offsets, i, row, c, j,
                        hashes[i] + _mix(c) - _mix(j), tol)
        if partner >= 0:
            via_piece = via_piece or partner >= first_piece
            continue
        # no region for this part: it must have no relative interior
        m = 0
        for r in range(lo, hi):
            if r != row:
                rows[m] = A[r]
                rrhs[m] = b[r]
                m += 1
        for s in range(k):  # lambda_t / alpha_t <= lambda_s / alpha_s for every other s with alpha_s > 0
            if s == t or not alpha[s] > 1e-12 * amax:
                continue
            rows[m] = lam_F[t] / alpha[t] - lam_F[s] / alpha[s]
            rrhs[m] = lam_g[s] / alpha[s] - lam_g[t] / alpha[t]
            norm = np.sqrt(rows[m] @ rows[m])
            if norm <= 1e-12:
                if rrhs[m] < -1e-12:
                    return 0, False
                continue
            rows[m] /= norm
            rrhs[m] /= norm
            m += 1
        radius = piece_radius(rows[:m], rrhs[:m], A[row], b[row], lb, ub)
        if radius == -2.0 or radius > sliver:
            return 0, False
    return EXCHANGED, via_piece


@njit(cache=True)
def match(GHi, HiF, GHiG, GHiF, W, E, lb, ub, A, b, offsets, kind, active, active_len, tol,
          sliver, todo, first_piece):  # pragma: no cover - compiled
    """(per row of the partition: MATCHED (the combinatorial neighbour's region covers its facet),
    EXCHANGED (the exchange neighbours' regions cover it, the parts without one being thinner
    than ``sliver``), RAY (on the feasible set's boundary, by a dual ray), or 0; per row, whether
    a region that settled it is a thin piece, one at or past ``first_piece``): rows where
    ``todo`` is False are skipped (0, False).  All regions in one call: :func:`match_regions`
    does a range of them."""
    out = np.zeros(A.shape[0], dtype=np.int64)
    via = np.zeros(A.shape[0], dtype=np.bool_)
    hashes, order, sorted_h = match_index(active, active_len)
    match_regions(GHi, HiF, GHiG, GHiF, W, E, lb, ub, A, b, offsets, kind, active, active_len, tol, sliver,
                  todo, first_piece, hashes, order, sorted_h, 0, active.shape[0], out, via)
    return out, via


@njit(cache=True)
def match_index(active, active_len):  # pragma: no cover - compiled
    """(hashes, order, sorted hashes) of the regions' active sets: the index
    :func:`match_regions` finds a neighbour's set in."""
    hashes = set_hashes(active, active_len)
    order = np.argsort(hashes)
    return hashes, order, hashes[order]


@njit(cache=True, nogil=True)  # the GIL released: ranges run side by side (Certifier._match)
def match_regions(GHi, HiF, GHiG, GHiF, W, E, lb, ub, A, b, offsets, kind, active, active_len, tol,
                  sliver, todo, first_piece, hashes, order, sorted_h, first, last, out,
                  via):  # pragma: no cover - compiled
    """:func:`match` for the rows of regions ``first``..``last - 1``, into ``out`` and ``via``
    (``hashes``, ``order``, ``sorted_h``: :func:`match_index`). A caller with a clock calls it
    on ranges of regions and looks at the clock between them: on random seed 63 of the field's
    class one call over all 29 251 regions held a solve past its time limit by up to 3.6 s."""
    # "no member" as an int64, not a literal -1: numba compiles _find and _is_set again for each
    # argument that is a literal (three versions of each in a fresh install's first solve)
    no_member = np.int64(-1)
    for i in range(first, last):
        factored = False  # the region's factors, once a row needs them
        ok, L, lam_F, lam_g = False, np.zeros((0, 0)), np.zeros((0, 0)), np.zeros(0)
        for r in range(offsets[i], offsets[i + 1]):
            if not todo[r]:
                continue
            k = kind[r]
            if k >= 0:
                j = _find(sorted_h, order, active, active_len, A, b, offsets, i, r, k, no_member,
                          hashes[i] + _mix(k), tol)
                if j >= 0:
                    out[r] = MATCHED
                    via[r] = j >= first_piece
                    continue
                if active_len[i] == 0:
                    continue
                if not factored:
                    ok, L, lam_F, lam_g = _region_factors(GHi, HiF, GHiG, GHiF, W, E, active, active_len, i)
                    factored = True
                if ok:
                    out[r], via[r] = _exchange(L, lam_F, lam_g, GHiG, lb, ub, A, b, offsets, active,
                                               active_len, hashes, sorted_h, order, i, r, k, tol, sliver,
                                               first_piece)
            else:
                leave = active[i, -1 - k]
                j = _find(sorted_h, order, active, active_len, A, b, offsets, i, r, no_member, leave,
                          hashes[i] - _mix(leave), tol)
                if j >= 0:
                    out[r] = MATCHED
                    via[r] = j >= first_piece


@njit(cache=True)
def _holds(A, b, lo, hi, x, slack):  # pragma: no cover - compiled
    """Whether rows lo..hi-1 hold ``x`` within ``slack`` (the first row broken ends the test)."""
    p = x.shape[0]
    for r in range(lo, hi):
        s = -b[r]
        for j in range(p):
            s += A[r, j] * x[j]
        if s > slack:
            return False
    return True


@njit(cache=True)
def row_heads(A, b, offsets, k):  # pragma: no cover - compiled
    """(heads_a, heads_b): each region's first ``k`` rows side by side (n_regions x k x p and
    n_regions x k; a region of fewer rows is padded with rows no point breaks, b = inf)."""
    n_regions, p = offsets.shape[0] - 1, A.shape[1]
    heads_a = np.zeros((n_regions, k, p))
    heads_b = np.full((n_regions, k), np.inf)
    for i in range(n_regions):
        for j in range(min(k, offsets[i + 1] - offsets[i])):
            heads_a[i, j] = A[offsets[i] + j]
            heads_b[i, j] = b[offsets[i] + j]
    return heads_a, heads_b


@njit(cache=True)
def _heads_hold(heads_a, heads_b, i, x, slack):  # pragma: no cover - compiled
    """Whether x satisfies region i's head rows within ``slack``, summed as :func:`_holds` sums
    (so a point they reject is one the region's full test rejects too)."""
    p = x.shape[0]
    for r in range(heads_a.shape[1]):
        s = -heads_b[i, r]
        for j in range(p):
            s += heads_a[i, r, j] * x[j]
        if s > slack:
            return False
    return True


@njit(cache=True)
def holding(A, b, offsets, heads_a, heads_b, near, beyond, near_slack, beyond_slack):  # pragma: no cover
    """Per region: whether it holds some point of ``near`` (k x p) within ``near_slack`` and the
    point of ``beyond`` of the same row within ``beyond_slack``.  The regions' first rows are read
    from ``heads_a``/``heads_b`` (:func:`row_heads`), side by side: on random seed 9 of the field's
    class six of them leave 134 regions of 28 578 a call for the full test, which reads each
    region's rows where they lie in ``A`` (one cache miss a region made this scan 10 % of that
    solve)."""
    n_regions = offsets.shape[0] - 1
    out = np.zeros(n_regions, dtype=np.bool_)
    for i in range(n_regions):
        lo, hi = offsets[i], offsets[i + 1]
        if hi == lo:
            continue
        rest = lo + min(heads_a.shape[1], hi - lo)  # the rows after the heads
        for k in range(near.shape[0]):
            if (_heads_hold(heads_a, heads_b, i, near[k], near_slack)
                    and _holds(A, b, rest, hi, near[k], near_slack)
                    and _holds(A, b, lo, hi, beyond[k], beyond_slack)):
                out[i] = True
                break
    return out
