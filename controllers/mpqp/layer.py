"""The certificate's last test of a facet left open: the layer just beyond its uncovered parts.

The covering test (:func:`controllers.mpqp.certificate._uncovered`) works on the facet's
hyperplane: it takes away the regions with a facet there, or that cross it.  Near nearly parallel
facets it can be left with a part that no region meets on the hyperplane, while regions start a
micrometre beyond it (a wedge whose section on the hyperplane has no interior, regions whose
facets lie 1e-4 off the hyperplane's normal): random seeds 7 and 372 of the field's class ended
uncertified so, though sampling found no hole there.

This test works in the full parameter space instead.  Over each uncovered part P of the facet it
takes the prism of height ``LAYER_HEIGHT`` times ``sliver_tol`` beyond the hyperplane and takes
away, one polytope difference at a time, the region that holds the centre of the largest ball
left; where no region holds it, the QP there says why: infeasible (the centre is outside the
feasible parameter set K: the dual ray's half-space, valid on all of K, cuts it away), a region
thinner than the solver builds (taken away too), or a region as wide as those it builds, which the
walk missed (queued by the caller; the facet stays open).  The facet is settled when every part
left has a Chebyshev radius of at most ``sliver_tol``: beyond its uncovered parts, within that
layer, what the regions leave of K is thinner than any region the solver builds.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from controllers.mpqp.dense_lp import OPTIMAL, chebyshev_ball
from controllers.mpqp.lp import chebyshev, infeasibility_cut

LAYER_HEIGHT = 4.0  #: the prism's height beyond the facet, in units of ``sliver_tol``
MAX_PARTS = 256  #: polytopes a facet's layer may examine before it is left open
#: a point the QP calls infeasible is cut away by K's tightest half-space there even where that
#: half-space only touches it (a point on K's boundary within round-off): the next ball then lies
#: on one side of it.  (The 1 848 points of the regulation Ts 0.05 N 3 law that first broke no
#: half-space were the dual method's false verdicts, since fixed in dual_kernel.)
CUT_SLACK = 1e-9
NUDGES = 2  #: other points of a ball tried where the QP at its centre names no region

SETTLED, OPEN, QUEUED = "settled", "open", "queued"  #: what :func:`settle` finds
#: what ``local(theta)`` reports (see :func:`settle`)
OUTSIDE, REGION, MISSING, UNKNOWN = "outside", "region", "missing", "unknown"
HELD = "held"  #: (within :func:`settle`) a region of the partition holds the point

Local = Callable[[np.ndarray], tuple[str, np.ndarray | None, np.ndarray | None]]


def ball(rows: np.ndarray, rhs: np.ndarray, lb: np.ndarray,
         ub: np.ndarray) -> tuple[np.ndarray, float] | None:
    """(centre, radius) of the largest ball in {rows x <= rhs (unit rows), lb <= x <= ub}, None
    when it has no interior: the compiled dense LP, HiGHS where that fails (the certificate's
    tests within a hyperplane take their balls here too)."""
    rows, rhs = np.ascontiguousarray(rows), np.ascontiguousarray(rhs)
    status, centre, radius = chebyshev_ball(rows, rhs, lb, ub, 1e3)
    if status == OPTIMAL:
        return (centre, float(radius)) if radius > 0 else None
    return chebyshev(rows, rhs, lb, ub, r_max=1e3)


def difference(rows, rhs, cut_rows, cut_rhs, inradius, tol: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """{rows x <= rhs} minus {cut_rows x <= cut_rhs}, as the parts whose ``inradius(rows, rhs)``
    ((centre, radius) or None) has a radius above ``tol``: beyond the cut's first row, within it
    and beyond the second, and so on.  (The certificate's covering test takes the same differences
    within a facet's hyperplane.)"""
    out = []
    for r, s in zip(cut_rows, cut_rhs):
        part_rows, part_rhs = np.vstack([rows, -r]), np.append(rhs, -s)
        found = inradius(part_rows, part_rhs)
        if found is not None and found[1] > tol:
            out.append((part_rows, part_rhs))
        rows, rhs = np.vstack([rows, r]), np.append(rhs, s)
    return out


def settle(prob, a: np.ndarray, off: float, parts, sliver_tol: float, holding: Callable[[np.ndarray], list],
           rows_of: Callable[[int], tuple[np.ndarray, np.ndarray]], local: Local,
           check: Callable[[], None] | None = None) -> str:
    """SETTLED where the layer beyond the facet ``a theta <= off`` (unit row) over its uncovered
    ``parts`` ((a point, radius, rows, rhs) each: rows theta <= rhs is the cylinder over the part)
    holds nothing of K thicker than ``sliver_tol`` outside the regions; QUEUED where a region the
    walk missed lies there (``local`` queued it); else OPEN.  ``holding(theta)``: the regions
    that hold theta; ``rows_of(j)``: region j's (rows, rhs); ``local(theta)``: (OUTSIDE, None,
    None) where the QP at theta is infeasible, (REGION, rows, rhs) with the region of its optimal
    set where that is thinner than the solver builds or in the partition already, (MISSING, None,
    None) where it is as wide as those and not in the partition (the caller queues it for the
    walk), (UNKNOWN, None, None) where the QP names no region."""
    lb, ub = prob.theta_lb, prob.theta_ub
    rng = np.random.default_rng(0)  # the nudges: one sequence, so a facet's verdict is repeatable
    height = LAYER_HEIGHT * sliver_tol
    examined = 0

    def in_box(rows, rhs):
        return ball(rows, rhs, lb, ub)

    for _, _, cyl_rows, cyl_rhs in parts:
        work = [(np.vstack([cyl_rows, -a, a]), np.concatenate([cyl_rhs, [-off, off + height]]))]
        while work:
            examined += 1
            if examined > MAX_PARTS:
                return OPEN
            if check is not None:
                check()
            rows, rhs = work.pop()
            largest = in_box(rows, rhs)
            if largest is None or largest[1] <= sliver_tol:
                continue  # thinner than any region built
            verdict, cut_rows, cut_rhs, point = _ask(holding, rows_of, local, largest, rng)
            if verdict == OUTSIDE:
                cut = infeasibility_cut(prob.G, prob.W, prob.E, point)
                if cut is None or cut[0] @ point - cut[1] < -CUT_SLACK:
                    return OPEN  # no half-space of K's that the point breaks or touches: nothing cut
                work.append((np.vstack([rows, cut[0]]), np.append(rhs, cut[1])))
            elif verdict in (HELD, REGION):
                work.extend(difference(rows, rhs, cut_rows, cut_rhs, in_box, sliver_tol))
            else:  # a region the walk missed (queued), or no region to take away
                return QUEUED if verdict == MISSING else OPEN
    return SETTLED


def _ask(holding, rows_of, local: Local, largest, rng: np.random.Generator):
    """What lies at the ball's centre: (HELD, rows, rhs, point) where a region of the partition
    holds it, else ``local``'s answer there; where that names no region (a degenerate face through
    the centre), the same at up to NUDGES other points of the ball."""
    centre, radius = largest
    point = centre
    for k in range(NUDGES + 1):
        if k:
            step = rng.standard_normal(centre.shape[0])
            point = centre + 0.5 * radius * step / np.linalg.norm(step)
        held = holding(point)
        if held:
            rows, rhs = rows_of(held[0])
            return HELD, rows, rhs, point
        verdict, rows, rhs = local(point)
        if verdict != UNKNOWN:
            return verdict, rows, rhs, point
    return UNKNOWN, None, None, point
