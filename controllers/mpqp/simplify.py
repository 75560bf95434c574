"""Complexity reduction of a first-move law; the law itself is unchanged by each step.

* :func:`clip` (clipping-based reduction, Kvasnica & Fikar 2012; ParametricDAQP clips too):
  a region whose first move is saturated (every entry equals one of its bounds, e.g. u = 24 V
  or u(k-1) + Delta u = 24 V) takes the law of a nearby unsaturated region instead, and the
  whole law is clamped into the first move's bounds.  The neighbour is accepted only when an
  exact LP proves that its law lies beyond the same bounds everywhere in the saturated region,
  so the clamp gives back the saturated value there.  Clamping never changes an unsaturated
  region's value: its first move is feasible, hence inside the bounds.
* :func:`merge`: adjacent regions with the same law whose union is convex become one region.
  Two polytopes with disjoint interiors have a convex union exactly when they share a facet and
  the union equals their envelope (Bemporad, Fukuda & Torrisi 2001): the rows of each that hold
  on the other.  The check is exact (LPs), as is the envelope's redundancy-free description.
"""

from __future__ import annotations

from dataclasses import replace
from typing import cast

import numpy as np

from controllers.mpqp import dense_lp
from controllers.mpqp.firstmove import FirstMoveLaw, same_entry, saturated
from controllers.mpqp.lp import Polytope
from controllers.mpqp.lp import chebyshev as highs_chebyshev

LP_TOL = 1e-10  #: slack allowed in the exact LP checks (unit rows)
N_NEIGHBOURS = 40  #: unsaturated regions (nearest centres first) tried for a saturated one
FACET_TOL = 1e-7  #: two unit rows are one facet (opposite sides) when they agree to this


def _box_rows(law: FirstMoveLaw) -> tuple[np.ndarray, np.ndarray]:
    eye = np.eye(law.p)
    return np.vstack([eye, -eye]), np.concatenate([law.theta_ub, -law.theta_lb])


def _minimum(rows, rhs, c, x0) -> float:
    """min c'x over {rows x <= rhs} from the interior point x0 (exact; HiGHS where needed)."""
    status, x = dense_lp.maximize(rows, rhs, -c, x0)
    if status == dense_lp.OPTIMAL:
        return float(c @ x)
    res = Polytope(rows, rhs, np.full(rows.shape[1], -1e30), np.full(rows.shape[1], 1e30)).maximize(-c)
    return -np.inf if res is None else -res[0]


def clip(law: FirstMoveLaw) -> FirstMoveLaw:
    """The clipped law: a region with a saturated first-move entry re-uses a nearby region's law
    when clamping that law gives the same first move on the whole region, and u is clamped."""
    if law.bounds.shape[0] == 0:
        return _with(law, {"clipped": 0})
    box_a, box_b = _box_rows(law)
    sat = [saturated(law, k) for k in range(law.laws.shape[0])]
    law_of = law.law_of.copy()
    clipped = 0
    for i in range(len(law)):
        own = int(law.law_of[i])
        if np.all(sat[own] < 0):
            continue
        a, b = law.region(i)
        rows, rhs = np.vstack([a, box_a]), np.concatenate([b, box_b])
        near = np.argsort(np.linalg.norm(law.center - law.center[i], axis=1))[1:N_NEIGHBOURS + 1]
        for k in near:
            cand = int(law_of[k])
            if cand != own and _clamps_to(law, own, cand, sat, rows, rhs, law.center[i]):
                law_of[i] = cand
                clipped += 1
                break
    return _drop_unused(_with(law, {"clipped": clipped}, clamp=True, law_of=law_of))


def _clamps_to(law: FirstMoveLaw, own: int, cand: int, sat, rows, rhs, x0) -> bool:
    """Whether clamp(law ``cand``) equals law ``own`` on the region {rows x <= rhs}: each entry is
    the same affine function, or ``own``'s entry is saturated at a bound that ``cand``'s entry lies
    beyond everywhere in the region (exact LP)."""
    if np.any(sat[cand] >= 0) and not np.array_equal(sat[cand], sat[own]):
        return False  # a candidate saturated elsewhere would need its own bound checks
    for j in range(law.m):
        k = sat[own][j]
        if k < 0 or sat[cand][j] == k:
            if not same_entry(law, own, cand, j):
                return False
            continue
        diff = law.laws[cand, j] - law.bounds[k]  # [F_j - d | g_j - c]: law minus bound
        sign = 1.0 if law.bound_upper[k] else -1.0  # upper: law - bound >= 0; lower: <= 0
        if sign * diff[-1] + _minimum(rows, rhs, sign * diff[:-1], x0) < -LP_TOL:
            return False
    return True


def _with(law: FirstMoveLaw, stats: dict, **changes) -> FirstMoveLaw:
    """A copy of ``law`` with ``changes`` and ``stats`` added to its figures."""
    return replace(law, stats={**law.stats, **stats}, **changes)


def _drop_unused(law: FirstMoveLaw) -> FirstMoveLaw:
    regions = [(*law.region(i), law.center[i], float(law.radius[i]), int(law.law_of[i]))
               for i in range(len(law))]
    out = law.with_regions(regions)
    out.stats = {**law.stats, "regions": len(out), "laws": int(out.laws.shape[0])}
    return out


# --- merging ---------------------------------------------------------------------------------------

def merge(law: FirstMoveLaw) -> FirstMoveLaw:
    """Merge adjacent regions with one law while their union is convex (greedy, to a fixed point)."""
    box_a, box_b = _box_rows(law)
    regions = [[*law.region(i), law.center[i], float(law.radius[i]), int(law.law_of[i])]
               for i in range(len(law))]
    merges = 0
    for k in np.unique(law.law_of):
        group = [r for r in regions if r[4] == k]
        changed = True
        while changed and len(group) > 1:
            changed = False
            for x in range(len(group)):
                for y in range(x + 1, len(group)):
                    union = _convex_union(group[x], group[y], box_a, box_b, law)
                    if union is not None:
                        group[x] = union
                        del group[y]
                        merges += 1
                        changed = True
                        break
                if changed:
                    break
        if len(group) < int(np.sum(law.law_of == k)):  # merged: the group replaces its members
            first = next(n for n, r in enumerate(regions) if r[4] == k)
            rest = [r for r in regions if r[4] != k]
            regions = rest[:first] + group + rest[first:]
    rows = cast("list[tuple[np.ndarray, np.ndarray, np.ndarray, float, int]]", [tuple(r) for r in regions])
    out = law.with_regions(rows)  # unmerged regions keep their order
    out.stats = {**law.stats, "merged": merges, "regions": len(out), "laws": int(out.laws.shape[0])}
    return out


def _share_facet(a1, b1, a2, b2) -> bool:
    """Whether some row of region 1 is the reverse of a row of region 2 (a common facet)."""
    close = np.abs(a1[:, None, :] + a2[None, :, :]).max(axis=2) <= FACET_TOL
    close &= np.abs(b1[:, None] + b2[None, :]) <= FACET_TOL * max(1.0, float(np.abs(b1).max(initial=0)))
    return bool(close.any())


def _valid_on(a, b, other_rows, other_rhs, x0) -> np.ndarray:
    """Which rows a x <= b hold everywhere on {other_rows x <= other_rhs} (exact LPs)."""
    ok = np.empty(a.shape[0], dtype=bool)
    for i in range(a.shape[0]):
        ok[i] = -_minimum(other_rows, other_rhs, -a[i], x0) <= b[i] + LP_TOL
    return ok


def _convex_union(r1, r2, box_a, box_b, law: FirstMoveLaw):
    """The region r1 u r2 when that union is convex (its envelope), else None."""
    a1, b1, c1 = r1[0], r1[1], r1[2]
    a2, b2, c2 = r2[0], r2[1], r2[2]
    if not _share_facet(a1, b1, a2, b2):
        return None
    full1 = (np.vstack([a1, box_a]), np.concatenate([b1, box_b]))
    full2 = (np.vstack([a2, box_a]), np.concatenate([b2, box_b]))
    keep1 = _valid_on(a1, b1, *full2, c2)
    keep2 = _valid_on(a2, b2, *full1, c1)
    env_a = np.vstack([a1[keep1], a2[keep2], box_a])
    env_b = np.concatenate([b1[keep1], b2[keep2], box_b])
    # the union is convex iff envelope \ r1 lies in r2: for each row of r1 dropped from the
    # envelope, {envelope, that row reversed} must satisfy every row of r2
    for i in np.nonzero(~keep1)[0]:
        piece = Polytope(np.vstack([env_a, -a1[i]]), np.concatenate([env_b, [-b1[i]]]), law.theta_lb,
                         law.theta_ub)
        for j in range(a2.shape[0]):
            res = piece.maximize(a2[j])
            if res is not None and res[0] > b2[j] + LP_TOL:
                return None
    a = np.vstack([a1[keep1], a2[keep2]])
    b = np.concatenate([b1[keep1], b2[keep2]])
    ball = dense_lp.chebyshev(a, b, law.theta_lb, law.theta_ub) or highs_chebyshev(a, b, law.theta_lb,
                                                                                       law.theta_ub)
    if ball is None:
        return None
    return [a, b, ball[0], float(ball[1]), r1[4]]
