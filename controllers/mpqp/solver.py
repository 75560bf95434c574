"""Region exploration: a connected graph walk over optimal active sets.

From the active set optimal at an interior point of the feasible set, every
facet of every region found is crossed:

1. the neighbour's active set is guessed combinatorially (a multiplier that
   vanishes leaves the set, a constraint that becomes tight joins it); the guess
   is accepted when an exact KKT check says it is optimal at the point just across
   the facet;
2. otherwise (degeneracy: LICQ fails, weakly active constraints, thin or
   lower-dimensional neighbours) the QP at that point is solved exactly by a
   compiled dual active-set method warm-started from the region's active set
   (proxsuite + an exact polish when that stalls), and that region is taken.

Active sets are kept as frozensets in a hash map, so each is built once.
"""

from __future__ import annotations

import logging
import time
from collections import deque

import numpy as np

from controllers.errors import InfeasibleProblemError, SolverError
from controllers.mpqp.lp import chebyshev
from controllers.mpqp.problem import MPQP
from controllers.mpqp.qp import QPOracle, dual_active_set, optimal_at
from controllers.mpqp.region import CriticalRegion, build_region
from controllers.mpqp.solution import ExplicitSolution

log = logging.getLogger(__name__)

STEP_REL = 1e-8  #: step across a facet, relative to the parameter box size


def _progress(total_hint: int | None, enabled: bool | None):
    import sys

    if enabled is False or (enabled is None and not sys.stderr.isatty()):
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency
        return None
    return tqdm(total=total_hint, unit="region", desc="mpQP", leave=False)


def _start_point(prob: MPQP) -> np.ndarray:
    """An interior point of the feasible parameter set (Chebyshev centre in (U, theta) space)."""
    a = np.hstack([prob.G, -prob.E])
    norms = np.linalg.norm(a, axis=1)
    norms[norms == 0] = 1.0
    big = 1e6
    lb = np.concatenate([np.full(prob.n, -big), prob.theta_lb])
    ub = np.concatenate([np.full(prob.n, big), prob.theta_ub])
    ball = chebyshev(a / norms[:, None], prob.W / norms, lb, ub)
    if ball is None or ball[1] < -1e-12:  # empty, or only a "ball" of negative radius
        raise InfeasibleProblemError(
            "the mpQP is infeasible for every theta in the box: no (U, theta) satisfies "
            "G U <= W + E theta with theta_lb <= theta <= theta_ub; loosen the constraints or the box")
    center, radius = ball
    if radius <= 1e-9:
        raise InfeasibleProblemError(
            "the feasible parameter set of the mpQP has no interior (radius "
            f"{radius:.3g}); it cannot be partitioned into full-dimensional regions")
    return center[prob.n:]


def solve(prob: MPQP, *, seed: int = 0, max_regions: int = 1_000_000,
          progress: bool | None = None) -> ExplicitSolution:
    """Partition the feasible parameter set of ``prob`` into critical regions."""
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    original, prob = prob, prob.row_scaled()  # same partition and laws, better conditioned
    oracle = QPOracle(prob)
    theta0 = _start_point(prob)
    first = oracle.solve(theta0)
    if first is None:
        raise InfeasibleProblemError("the QP at the feasible set's centre is infeasible; "
                                     "the problem is badly scaled or degenerate")
    span = np.maximum(prob.theta_ub - prob.theta_lb, 1e-12)
    step = STEP_REL * float(np.linalg.norm(span))
    regions: list[CriticalRegion] = []
    known: dict[frozenset, int] = {}  # active set -> region index, or -1 when not a region
    stats = {"regions": 0, "guess_ok": 0, "qp_solves": 1, "thin": 0, "boundary": 0, "unresolved": 0}
    bar = _progress(None, progress)

    def add(active: tuple[int, ...]) -> int:
        key = frozenset(active)
        if key in known:
            return known[key]
        region = build_region(prob, active, rng)
        if region is None:
            known[key] = -1
            return -1
        known[key] = len(regions)
        regions.append(region)
        queue.append(len(regions) - 1)
        if bar is not None:
            bar.update(1)
        return known[key]

    queue: deque[int] = deque()
    if add(first[0]) < 0:
        # the centre lies on a degenerate face: nudge it
        for _ in range(20):
            res = oracle.solve(theta0 + step * rng.standard_normal(prob.p))
            if res is not None and add(res[0]) >= 0:
                break
        else:
            raise InfeasibleProblemError("no full-dimensional critical region found near the centre")
    while queue:
        if len(regions) > max_regions:
            raise InfeasibleProblemError(f"more than max_regions={max_regions} regions; raise the limit")
        idx = queue.popleft()
        reg = regions[idx]
        for row in range(reg.A.shape[0]):
            out = reg.facet_points[row] + step * reg.A[row]
            if np.any(out < prob.theta_lb) or np.any(out > prob.theta_ub):
                continue
            kind = int(reg.kind[row])
            active = set(reg.active)
            if kind < 0:
                active.discard(reg.active[-1 - kind])
            else:
                active.add(kind)
            guess = tuple(sorted(active))
            j = known.get(frozenset(guess))  # None: never built; -1: not a region
            if j is not None and j >= 0 and regions[j].contains(out, tol=1e-9):
                stats["guess_ok"] += 1
                continue
            if j is None and optimal_at(prob, out, guess):
                if add(guess) >= 0:
                    stats["guess_ok"] += 1
                    continue
            stats["qp_solves"] += 1
            res = dual_active_set(prob, out, reg.active)
            if isinstance(res, str):
                try:
                    res = oracle.solve(out)  # proxsuite guess + exact polish
                except SolverError as exc:
                    # both exact methods stalled here (heavy degeneracy): leave this crossing;
                    # the neighbour is usually reached across another facet
                    stats["unresolved"] += 1
                    log.warning("facet crossing unresolved: %s", exc)
                    continue
            if res is None:
                stats["boundary"] += 1
                continue
            if add(res[0]) < 0:
                stats["thin"] += 1
    if bar is not None:
        bar.close()
    elapsed = time.perf_counter() - t0
    stats["regions"] = len(regions)
    log.info("mpQP: %d regions in %.2f s (%s)", len(regions), elapsed, stats)
    return ExplicitSolution(original, regions, info={"solve_time_s": elapsed, **stats})
