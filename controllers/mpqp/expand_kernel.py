"""One step of the walk's common path in one compiled call: the region of an active set
(:func:`region_kernel.build`), its facets, the points just across them and the neighbours'
active sets guessed and checked there (:func:`region_kernel.guesses`).

:meth:`controllers.mpqp.expand.Expander.expand` took about 100 us of Python per region around
those two kernels (the region's arrays cut to its facets, the crossing points, the box test,
two dispatches); this call returns what it needs at once.  Where the region needs HiGHS (the
dense LP found no ball, or a row stayed undecided) or its KKT system is singular, the caller
takes the step-by-step path, which gives the same answer.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from controllers.mpqp.certificate_kernel import set_key
from controllers.mpqp.region_kernel import (
    BUILT,
    FACET,
    GUESS_NONE,
    GUESS_OK,
    GUESS_RAY,
    NEED_HIGHS,
    UNDECIDED,
    build,
    guesses,
)

EMPTY = -1  #: status: the arrays are placeholders (the region was not built, or needs HiGHS)


@njit(cache=True, nogil=True)  # the GIL released: threads expand side by side (threads.py)
def expand(GHi, HiF, GHiG, GHiF, G, W, E, lb, ub, active, dirs, row_tol, radius_tol, scale, H, Ft,
           step, guess_tol):  # pragma: no cover - compiled
    """(status, A, b, kind, F, g, lam_F, lam_g, centre, radius, facet points, the points just
    across them, the rows whose point is in the box, guessed sets, their flags) of ``active``
    (the law from the whole KKT system, as ``build_region`` asks); status NEED_HIGHS also where
    a row stayed undecided."""
    status, rows, rhs, kind, F, g, lam_F, lam_g, center, radius, decided, points = build(
        GHi, HiF, GHiG, GHiF, G, W, E, lb, ub, active, dirs, row_tol, radius_tol, scale, H, Ft,
        np.bool_(True))  # np.bool_, not a literal True: numba would compile build again for Literal[bool]
    p = lb.shape[0]
    none_i = np.zeros(0, dtype=np.int64)
    none_s = np.zeros((0, active.shape[0] + 1), dtype=np.int64)
    none_b = np.zeros(0, dtype=np.int8)  # the flags of region_kernel.guesses
    if status == BUILT:
        for i in range(decided.shape[0]):
            if decided[i] == UNDECIDED:
                status = NEED_HIGHS
    if status != BUILT:
        empty = np.zeros((0, p))
        return status, empty, np.zeros(0), none_i, F, g, lam_F, lam_g, center, radius, empty, empty, \
            none_i, none_s, none_b
    facets = np.nonzero(decided == FACET)[0]
    A, b, kind_f, fp = rows[facets], rhs[facets], kind[facets], points[facets]
    cross = fp + step * A
    inside = np.zeros(facets.shape[0], dtype=np.bool_)
    for r in range(facets.shape[0]):
        ok = True
        for j in range(p):
            if cross[r, j] < lb[j] or cross[r, j] > ub[j]:
                ok = False
                break
        inside[r] = ok
    in_box = np.nonzero(inside)[0]
    sets, flags = guesses(GHi, HiF, GHiG, GHiF, G, W, E, active, kind_f, cross, in_box, guess_tol)
    return status, A, b, kind_f, F, g, lam_F, lam_g, center, radius, fp, cross, in_box, sets, flags


@njit(cache=True)
def split(points, rows, sets, flags):  # pragma: no cover - compiled
    """What the walk takes from :func:`region_kernel.guesses`: (the crossing points whose QP must
    be solved (GUESS_NONE), how many facets lie on the feasible set's boundary (GUESS_RAY), the
    guessed sets that checked (GUESS_OK: padded with -1), their lengths, their points, their
    keys (:func:`set_key`))."""
    n_none = n_ray = n_ok = 0
    for r in range(flags.shape[0]):
        n_none += flags[r] == GUESS_NONE
        n_ray += flags[r] == GUESS_RAY
        n_ok += flags[r] == GUESS_OK
    p = points.shape[1]
    retry = np.empty((n_none, p))
    hit = np.empty((n_ok, sets.shape[1]), dtype=np.int64)
    hit_len = np.empty(n_ok, dtype=np.int64)
    hit_points = np.empty((n_ok, p))
    keys = np.empty(n_ok, dtype=np.uint64)
    a = c = 0
    for r in range(flags.shape[0]):
        if flags[r] == GUESS_NONE:
            retry[a] = points[rows[r]]
            a += 1
        elif flags[r] == GUESS_OK:
            hit[c] = sets[r]
            m = 0
            while m < sets.shape[1] and sets[r, m] >= 0:
                m += 1
            hit_len[c] = m
            hit_points[c] = points[rows[r]]
            keys[c] = set_key(sets[r])
            c += 1
    return retry, n_ray, hit, hit_len, hit_points, keys
