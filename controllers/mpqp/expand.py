"""One step of the region-graph walk, as a pure function of an active set.

:meth:`Expander.expand` builds the region of an active set and crosses each of its facets:
the neighbour's active set is guessed combinatorially (a multiplier that vanishes leaves
the set, a constraint that becomes tight joins it: :func:`region_kernel.guesses`) and
accepted when an exact KKT check says it is optimal just across the facet; otherwise the
QP there is solved exactly: a compiled dual active-set method warm-started from the
region's set; where it cycles, DAQP's answer made exact; where DAQP finds no optimum,
proxsuite's with an exact polish (which also confirms infeasibility by an LP).  Its result
depends on the active set alone (the ray directions are fixed per solve), so the walk finds
the same partition in any order, on any number of processes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from controllers.mpqp import certificate_kernel, expand_kernel, region_kernel
from controllers.mpqp.problem import MPQP
from controllers.mpqp.qp import QPOracle, QPResult, QPStatus, dual_active_set
from controllers.mpqp.region import CriticalRegion, box_scale, build_region
from controllers.tolerances import RADIUS_TOL, ROW_TOL

GUESS_TOL = 1e-9  #: KKT tolerance of a guessed neighbour (relative to the constraint scale)


@dataclass
class Expansion:
    """What :meth:`Expander.expand` found for one active set."""

    region: CriticalRegion | None
    #: neighbours' active sets guessed and checked, with the points across their facets (rows
    #: of ``guess_points``; should a guess build no region, the QP is solved there instead)
    guesses: list[tuple[int, ...]] = field(default_factory=list)
    guess_points: np.ndarray | None = None
    exact: list[tuple[int, ...]] = field(default_factory=list)  #: optimal at a point (QP)
    stalled: list[np.ndarray] = field(default_factory=list)  #: points where both QP methods stalled
    stats: dict[str, int] = field(default_factory=dict)


def set_key(active: tuple[int, ...]) -> int:
    """The walk's key of an active set (:func:`certificate_kernel.set_key`), as a Python int."""
    return int(certificate_kernel.set_key(np.asarray(active, dtype=np.int64)))


def flatten(results: list[Expansion], p: int):
    """(guesses, guess_points, exact, stalled, stats) of ``results`` put end to end: every guess
    with its point (a guesses x p array), every QP's active set, the stalled points, and the
    counts summed."""
    guesses = [g for r in results for g in r.guesses]
    points = [r.guess_points for r in results if r.guesses and r.guess_points is not None]
    stats: dict[str, int] = {}
    for r in results:
        for name, value in r.stats.items():
            stats[name] = stats.get(name, 0) + value
    return (guesses, np.vstack(points) if points else np.zeros((0, p)), [e for r in results for e in r.exact],
            [s for r in results for s in r.stalled], stats)


class Expander:
    """Builds regions and crosses their facets for one (row-scaled) problem."""

    def __init__(self, prob: MPQP, dirs: np.ndarray, step: float) -> None:
        self.prob, self.dirs, self.step = prob, dirs, step
        self._oracle: QPOracle | None = None
        self._set_args()

    def _set_args(self) -> None:
        """The arguments of the compiled step (expand_kernel.expand) around the active set."""
        prob, lb, ub = self.prob, self.prob.theta_lb, self.prob.theta_ub
        self._head = (prob.GHi, prob.HiF, prob.GHiG, prob.GHiF, prob.G, prob.W, prob.E, lb, ub)
        self._tail = (self.dirs, ROW_TOL, RADIUS_TOL, box_scale(prob), prob.H, prob.Ft, float(self.step),
                      GUESS_TOL)

    @property
    def oracle(self) -> QPOracle:
        if self._oracle is None:
            self._oracle = QPOracle(self.prob)
        return self._oracle

    def fork(self) -> Expander:
        """A copy for another thread: the same problem and directions, its own QP oracle."""
        return Expander(self.prob, self.dirs, self.step)

    def __getstate__(self):  # the proxsuite workspace stays behind; it is rebuilt on use
        return {"prob": self.prob, "dirs": self.dirs, "step": self.step, "_oracle": None}

    def __setstate__(self, state) -> None:
        self.__dict__.update(state)
        self._set_args()

    def expand(self, active: tuple[int, ...], retry_at: list[np.ndarray] | tuple = (),
               skip: set[int] | None = None) -> Expansion:
        """The region of ``active`` and its neighbours' active sets.  When ``active`` builds no
        region, the QPs at ``retry_at`` (the points whose guess it was) are solved instead.
        ``skip``: the keys (:func:`set_key`) of sets known to build a region, whose guesses are
        left out (the walk would pass them over); this set's key joins it when it builds one.
        One compiled call (:mod:`controllers.mpqp.expand_kernel`) on the common path."""
        out = self._expand(active, retry_at, skip)
        if skip is not None and out.region is not None:
            skip.add(set_key(active))
        return out

    def _expand(self, active, retry_at, skip) -> Expansion:
        members = np.asarray(active, dtype=np.int64)
        try:
            res = expand_kernel.expand(*self._head, members, *self._tail)
        except np.linalg.LinAlgError:  # the whole KKT system singular: build_region's own retry
            return self.expand_stepwise(active, retry_at, skip)
        status = res[0]
        if status == region_kernel.NEED_HIGHS:
            return self.expand_stepwise(active, retry_at, skip)
        if status != region_kernel.BUILT:
            return self._no_region(active, retry_at)
        _, A, b, kind, F, g, lam_F, lam_g, center, radius, on_facet, across, rows, sets, ok = res
        region = CriticalRegion(active=tuple(int(i) for i in active), A=A, b=b, F=F, g=g, lam_F=lam_F,
                                lam_g=lam_g, center=center, radius=float(radius), kind=kind,
                                facet_points=on_facet)
        return self._crossings(region, members, across, rows, sets, ok, skip)

    def _no_region(self, active, retry_at) -> Expansion:
        """No region: the QPs at the points whose guess ``active`` was, warm-started from it."""
        out = Expansion(None, stats={"guess_ok": 0, "qp_solves": 0, "boundary": 0})
        for point in retry_at:
            self.solve_at(point, active, out)
        return out

    def expand_stepwise(self, active: tuple[int, ...], retry_at: list[np.ndarray] | tuple = (),
                        skip: set[int] | None = None) -> Expansion:
        """:meth:`expand` by ``build_region`` (HiGHS where the dense LP fails), then the guesses."""
        region = build_region(self.prob, active, self.dirs)
        if region is None:
            return self._no_region(active, retry_at)
        prob = self.prob
        assert region.facet_points is not None  # build_region gives every facet a point
        points = region.facet_points + self.step * region.A
        rows = np.nonzero(np.all((points >= prob.theta_lb) & (points <= prob.theta_ub), axis=1))[0]
        members = np.asarray(region.active, dtype=np.int64)
        sets, ok = region_kernel.guesses(prob.GHi, prob.HiF, prob.GHiG, prob.GHiF, prob.G, prob.W, prob.E,
                                         members, region.kind, points, rows, GUESS_TOL)
        return self._crossings(region, members, points, rows, sets, ok, skip)

    def _crossings(self, region, members, points, rows, sets, ok, skip) -> Expansion:
        """The Expansion of ``region``: the guessed sets that check (``ok`` GUESS_OK) with their
        points, but those whose key is in ``skip``; the facets on the feasible set's boundary
        counted (GUESS_RAY); the QP's answer at the crossing points of the others.  (Most guesses
        name a region built already: on random seed 63 a region's tuples of them took 32 us.)"""
        retry, n_ray, hit, hit_len, hit_points, keys = expand_kernel.split(points, rows, sets, ok)
        out = Expansion(region, stats={"guess_ok": len(hit_len), "qp_solves": 0, "boundary": n_ray})
        for point in retry:
            self.solve_at(point, members, out)
        # Python lists from here, and one fancy index only where a guess is kept (three arrays
        # were indexed by a list per region): this tail, timed alone on 3 000 of random seed 7's
        # regions, 12.1 -> 7.5 us, time the walk's threads spend holding the GIL in turn
        keys_l = keys.tolist()
        keep = range(len(keys_l)) if skip is None else [i for i, key in enumerate(keys_l) if key not in skip]
        if keep:
            sets_l, lens = hit.tolist(), hit_len.tolist()
            out.guesses = [tuple(sets_l[i][:lens[i]]) for i in keep]
            out.guess_points = hit_points if len(keep) == len(keys_l) else hit_points[list(keep)]
        return out

    def optimum(self, point: np.ndarray, start=()) -> QPResult:
        """The exact QP answer at ``point``: the dual active-set method warm-started from
        ``start``; where it stalls, DAQP's guess made exact; then proxsuite's with a polish.
        Every QP of the solve goes through here (the start point, the walk's retries, the
        repairs): proxsuite first stalled at the start point of random seed 349, where DAQP's
        right set failed the exact KKT check by round-off, and the dual method solves it in a
        few steps."""
        res = dual_active_set(self.prob, point, start)
        if res.status is QPStatus.STALLED:  # a cycle: DAQP's guess, made exact
            res = self.oracle.solve_daqp(point)
        if res.status is QPStatus.STALLED:  # DAQP found no optimum: proxsuite's guess + a polish
            res = self.oracle.solve(point, then_daqp=False)  # (not DAQP's again)
        return res

    def solve_at(self, point: np.ndarray, start, out: Expansion) -> None:
        """The optimal active set at ``point`` by an exact QP solve, into ``out``."""
        out.stats["qp_solves"] += 1
        res = self.optimum(point, start)
        if res.status is QPStatus.STALLED:
            out.stalled.append(point)
        elif res.status is QPStatus.INFEASIBLE:
            out.stats["boundary"] += 1
        else:
            out.exact.append(tuple(sorted(res.active)))  # sorted: the walk's key of the set

