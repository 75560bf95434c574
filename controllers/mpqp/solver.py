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

from controllers.errors import InfeasibleProblemError, RegionLimitError, SolveLimitError, SolverError
from controllers.mpqp.kkt import optimal_at
from controllers.mpqp.lp import chebyshev
from controllers.mpqp.problem import MPQP
from controllers.mpqp.qp import QPOracle, QPStatus, dual_active_set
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


class _Exploration:
    """The state of one graph walk: regions found, active sets seen, the frontier, counts."""

    def __init__(self, prob: MPQP, rng: np.random.Generator, bar) -> None:
        self.prob, self.rng, self.bar = prob, rng, bar
        self.oracle = QPOracle(prob)
        span = np.maximum(prob.theta_ub - prob.theta_lb, 1e-12)
        self.step = STEP_REL * float(np.linalg.norm(span))  #: step across a facet
        self.regions: list[CriticalRegion] = []
        self.known: dict[frozenset, int] = {}  # active set -> region index, or -1 when not a region
        self.queue: deque[int] = deque()
        self.stats = {"regions": 0, "guess_ok": 0, "qp_solves": 1, "thin": 0, "boundary": 0,
                      "unresolved": 0}

    def add(self, active: tuple[int, ...]) -> int:
        """The region of ``active`` (built once, queued for exploration), or -1 if it is none."""
        key = frozenset(active)
        if key in self.known:
            return self.known[key]
        region = build_region(self.prob, active, self.rng)
        if region is None:
            self.known[key] = -1
            return -1
        self.known[key] = len(self.regions)
        self.regions.append(region)
        self.queue.append(len(self.regions) - 1)
        if self.bar is not None:
            self.bar.update(1)
        return self.known[key]

    def seed(self, theta0: np.ndarray) -> None:
        """Start from the optimal active set at ``theta0`` (nudged off degenerate faces)."""
        first = self.oracle.solve(theta0)
        if first.status is QPStatus.STALLED:
            raise SolverError("the exact QP solve at the feasible set's centre did not converge; the "
                              "problem may be badly scaled (scale theta and U to order 1)")
        if not first.optimal:
            raise InfeasibleProblemError("the QP at the feasible set's centre is infeasible; "
                                         "the problem is badly scaled or degenerate")
        if self.add(first.active) >= 0:
            return
        for _ in range(20):  # the centre lies on a degenerate face: nudge it
            res = self.oracle.solve(theta0 + self.step * self.rng.standard_normal(self.prob.p))
            if res.optimal and self.add(res.active) >= 0:
                return
        raise InfeasibleProblemError("no full-dimensional critical region found near the centre")

    def cross(self, reg: CriticalRegion, row: int) -> None:
        """Cross facet ``row`` of ``reg``: find (and add) the region on its other side."""
        prob = self.prob
        out = reg.facet_points[row] + self.step * reg.A[row]
        if np.any(out < prob.theta_lb) or np.any(out > prob.theta_ub):
            return
        if self._guess_neighbour(reg, row, out):
            self.stats["guess_ok"] += 1
            return
        self.stats["qp_solves"] += 1
        res = dual_active_set(prob, out, reg.active)
        if res.status is QPStatus.STALLED:
            res = self.oracle.solve(out)  # proxsuite guess + exact polish
        if res.status is QPStatus.STALLED:
            # both exact methods stalled here (heavy degeneracy): leave this crossing;
            # the neighbour is usually reached across another facet
            self.stats["unresolved"] += 1
            log.warning("facet crossing unresolved at theta=%s", out.tolist())
        elif res.status is QPStatus.INFEASIBLE:
            self.stats["boundary"] += 1
        elif self.add(res.active) < 0:
            self.stats["thin"] += 1

    def _guess_neighbour(self, reg: CriticalRegion, row: int, out: np.ndarray) -> bool:
        """Whether the combinatorial guess (a multiplier leaves, a constraint joins) is the
        region at ``out``; adds it when it is new and optimal there."""
        kind = int(reg.kind[row])
        active = set(reg.active)
        if kind < 0:
            active.discard(reg.active[-1 - kind])
        else:
            active.add(kind)
        guess = tuple(sorted(active))
        j = self.known.get(frozenset(guess))  # None: never built; -1: not a region
        if j is not None and j >= 0 and self.regions[j].contains(out, tol=1e-9):
            return True
        return j is None and optimal_at(self.prob, out, guess) and self.add(guess) >= 0


def solve(prob: MPQP, *, seed: int = 0, max_regions: int = 1_000_000,
          progress: bool | None = None, time_limit_s: float | None = None) -> ExplicitSolution:
    """Partition the feasible parameter set of ``prob`` into critical regions.

    RegionLimitError when the partition has more than ``max_regions`` regions; SolveLimitError
    (a RegionLimitError) when it takes longer than ``time_limit_s`` seconds.
    """
    t0 = time.perf_counter()
    original, prob = prob, prob.row_scaled()  # same partition and laws, better conditioned
    bar = _progress(None, progress)
    walk = _Exploration(prob, np.random.default_rng(seed), bar)
    try:
        walk.seed(_start_point(prob))
        while walk.queue:
            if len(walk.regions) > max_regions:
                raise RegionLimitError(f"the partition has more than max_regions={max_regions} regions; "
                                       "raise the limit (or shorten the horizon)")
            if time_limit_s is not None and time.perf_counter() - t0 > time_limit_s:
                raise SolveLimitError(f"the solve ran past time_limit_s={time_limit_s:g} s with "
                                      f"{len(walk.regions)} regions found; raise the limit (or shorten "
                                      "the horizon)")
            reg = walk.regions[walk.queue.popleft()]
            for row in range(reg.A.shape[0]):
                walk.cross(reg, row)
    finally:
        if bar is not None:
            bar.close()
    elapsed = time.perf_counter() - t0
    walk.stats["regions"] = len(walk.regions)
    log.info("mpQP: %d regions in %.2f s (%s)", len(walk.regions), elapsed, walk.stats)
    return ExplicitSolution(original, walk.regions, info={"solve_time_s": elapsed, **walk.stats})
