"""Region exploration: a connected graph walk over optimal active sets, in rounds.

From the active set optimal at an interior point of the feasible set, every facet of
every region found is crossed (:mod:`controllers.mpqp.expand`).  The walk goes breadth
first: each round expands every active set found in the round before, and its results
are merged in the round's order.  An expansion depends on its active set alone, so a
round can be split across the worker processes of a Dask cluster and give the same
partition, in the same order, as one process.  Active sets are keys of one hash map,
so each is built once.

Crossings where both exact QP methods stall (heavy degeneracy) are not left to chance:
once the walk ends, each such point must lie in a region found; where none holds it, the
QP is solved at points around it and the walk goes on from what they find.  What is
still uncovered then is reported in ``info["unresolved"]``.
"""

from __future__ import annotations

import gc
import logging
import time
import warnings
from contextlib import contextmanager

import numpy as np

from controllers.errors import (
    IncompleteSolutionError,
    IncompleteSolutionWarning,
    InfeasibleProblemError,
    RegionLimitError,
    SolveLimitError,
    SolverError,
)
from controllers.mpqp import layer, partition, region_kernel
from controllers.mpqp.certificate import Certifier, _Holders, neighbour_sets
from controllers.mpqp.dense_lp import chebyshev_ball
from controllers.mpqp.expand import Expander, Expansion, flatten
from controllers.mpqp.lp import chebyshev, least_violation
from controllers.mpqp.problem import MPQP
from controllers.mpqp.qp import QPStatus, dual_active_set
from controllers.mpqp.region import CriticalRegion, box_scale, build_region, ray_directions
from controllers.mpqp.solution import ExplicitSolution
from controllers.mpqp.threads import MIN_ITEMS, Pool, ThreadedRounds, resolve
from controllers.tolerances import INFEASIBLE_TOL, RADIUS_TOL, ROW_TOL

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


PROBES = 8  #: QPs solved around an uncovered stalled point


class _Walk:
    """The state of one walk: regions in the order found, the state of every active set seen,
    the next round's active sets (with the points of the guesses that named them)."""

    def __init__(self, expander: Expander, bar) -> None:
        self.expander, self.bar = expander, bar
        #: the regions in the order found; on a cluster, ``batches`` instead (flat arrays of
        #: :mod:`controllers.mpqp.partition`, in any order, once the walk is over)
        self.regions: list[CriticalRegion] = []
        self.batches: list[dict[str, np.ndarray]] = []
        self._flat: list[dict[str, np.ndarray]] = []  #: ``regions[:_flattened]`` as flat arrays
        self._flattened = 0
        self.count = 0  #: regions built
        #: sorted active set -> its region's number (the order built); -1 no region; -2 queued or
        #: being expanded
        self.known: dict[tuple[int, ...], int] = {}
        #: the keys (expand.set_key) of the sets that built a region on the client, added by
        #: Expander.expand as each is built: the expansions after it leave out the guesses that
        #: name one, which the merge would pass over (a key shared by two sets would make the walk
        #: pass over a region; the certificate would find its facets open and the repair build it)
        self.built_keys: set[int] = set()
        self.next: dict[tuple[int, ...], tuple[tuple[int, ...], list[np.ndarray]]] = {}
        self.stalled: list[np.ndarray] = []
        self.stats = {"regions": 0, "guess_ok": 0, "qp_solves": 1, "thin": 0, "boundary": 0,
                      "unresolved": 0, "stalled": 0, "rounds": 0}

    def queue(self, active: tuple[int, ...], point: np.ndarray | None = None) -> None:
        """Put ``active`` (sorted: the key of its set) in the next round unless it is known; a
        guess's ``point`` rides along (the QP is solved there should the guess build no region)."""
        key = active
        state = self.known.get(key)
        if state is not None and state >= 0:
            return
        if key in self.next:
            if point is not None:
                self.next[key][1].append(point)
            return
        if state == -2:  # being expanded now (a pipelined walk, whose workers keep the points)
            return
        if state is None or point is not None:  # new, or a known non-region named by a guess again
            self.known.setdefault(key, -2)
            self.next[key] = (active, [] if point is None else [point])

    def take_round(self) -> list[tuple[tuple[int, ...], list[np.ndarray]]]:
        items, self.next = list(self.next.values()), {}
        self.stats["rounds"] += 1
        return items

    def merge(self, items, results: list[Expansion]) -> None:
        """Record a round's expansions (in their order), then queue their neighbours."""
        guesses, guess_points, exact, stalled, stats = flatten(results, self.expander.prob.p)
        self.merge_parts(items, [res.region is not None for res in results], guesses, guess_points, exact,
                         stalled, stats, regions=[res.region for res in results if res.region is not None])

    def merge_parts(self, items, built, guesses, guess_points, exact, stalled, stats,
                    regions: list[CriticalRegion] | None = None) -> None:
        """Record which of ``items`` built a region (``built``: one flag per item; ``regions``:
        those regions, in order, or None where they stay on the workers), then queue the
        neighbours: ``guesses`` with their ``guess_points``, ``exact`` sets from QPs."""
        for name, value in stats.items():
            self.stats[name] += value
        found = iter(regions) if regions is not None else None
        for (active, _), ok in zip(items, built):
            if not ok:
                self.known[active] = -1
                self.stats["thin"] += 1
                continue
            region = next(found) if found is not None else None
            if self.known.get(active, -2) < 0:
                self.known[active] = self.count
                self.count += 1
                if region is not None:
                    self.regions.append(region)
                if self.bar is not None:
                    self.bar.update(1)
        known, queue = self.known, self.queue
        for active, point in zip(guesses, guess_points):
            if known.get(active, -1) < 0:  # most name a region known already: no call for those
                queue(active, point)
        for active in exact:
            if known.get(active, -1) < 0:
                queue(active)
        self.stalled.extend(stalled)

    def forget_regions(self) -> None:
        """Drop every region found (a walk on a cluster that lost a worker walks again)."""
        self.batches, self.regions, self._flat, self._flattened = [], [], [], 0

    def arrays(self) -> dict[str, np.ndarray]:
        """Every region found, as the flat arrays of :mod:`controllers.mpqp.partition`.  The
        regions flattened by an earlier call are kept as they were (a solve asks once a
        certificate pass, up to five times, and regions are only added)."""
        prob = self.expander.prob
        if len(self.regions) > self._flattened:
            self._flat.append(partition.from_objects(self.regions[self._flattened:], prob.n, prob.p))
            self._flattened = len(self.regions)
        return partition.concat(self._flat + self.batches, prob.n, prob.p)

    def uncovered(self, tol: float = ROW_TOL, found: dict[str, np.ndarray] | None = None) -> list[np.ndarray]:
        """The stalled points that are feasible (an LP says so) and that no region found holds:
        the holes the partition may have.  A stalled point outside the feasible set is an edge
        of it, as an infeasible QP is.  ``found``: :meth:`arrays`, when the caller has them."""
        if not self.stalled:
            return []
        prob = self.expander.prob
        found = self.arrays() if found is None else found
        A, b, ends = found["A"], found["b"], found["offsets"][1:]
        out = []
        for point in self.stalled:
            worst = np.maximum.reduceat(A @ point - b, np.concatenate([[0], ends[:-1]]))
            if worst.min() > tol and least_violation(prob.G, prob.W + prob.E @ point) <= INFEASIBLE_TOL:
                out.append(point)
        return out


class _Rounds:
    """Expands the walk's active sets: in rounds on the client, or pipelined on a Dask cluster
    (:mod:`controllers.mpqp.cluster`)."""

    def __init__(self, expander: Expander, workers: int | None, client, pool: Pool | None = None) -> None:
        self.expander = expander
        self.remote = None
        self.threaded = None  # the rounds' threads in this process; a cluster's walk has none
        if client is not None or (workers is not None and workers > 1):
            from controllers.mpqp.cluster import Cluster

            self.remote = Cluster(expander, workers, client)
        elif pool is not None:
            self.threaded = ThreadedRounds(expander, pool)

    def expand(self, items, check, skip: set[int] | None = None) -> list[Expansion]:
        """A round's expansions on the client (on its threads where the round is long enough);
        ``check(k)`` raises when k more regions break a limit; ``skip``: see Expander.expand."""
        if self.threaded is not None and len(items) >= MIN_ITEMS:
            return self.threaded.expand(items, check, skip)
        out = []
        built = 0
        for active, points in items:
            out.append(self.expander.expand(active, points, skip))
            built += out[-1].region is not None
            check(built)
        return out

    def close(self) -> None:
        if self.remote is not None:
            self.remote.close()


_COMPILED = False  #: compile_kernels has run in this process


def compile_kernels() -> None:
    """Compile (or load from numba's cache) the solver's kernels, once a process, by solving a
    small problem of the random class and calling what it leaves out (the paths of degenerate
    problems): a solve with ``time_limit_s`` calls it before its clock starts.  A fresh install
    compiles them in one to three minutes on two cores (numba caches them beside the sources);
    a limit of 60 s on the first solve of a process met that time instead of the solve's own and
    raised with 0 regions found."""
    global _COMPILED
    if _COMPILED:
        return
    _COMPILED = True
    from controllers.mpqp.random_problems import random_mpqp

    small = random_mpqp(3, n=2, p=2, q=6)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sol = solve(small, progress=False)
    # what that solve did not call from Python: the walk's QP (every guess checked there), the
    # step-by-step region and its facets (the HiGHS path), a certificate probe and its balls
    core = small.core().row_scaled()
    dual_active_set(core, np.zeros(small.p), ())
    dirs = ray_directions(core.p, np.random.default_rng(0))
    first = sol.region(0)
    Expander(core, dirs, 1e-6).expand_stepwise(first["active"])
    region_kernel.facets(first["A"].copy(), first["b"].copy(), core.theta_lb, core.theta_ub,
                         first["center"].copy(), dirs, ROW_TOL)
    _Holders(sol.A, sol.b, sol.offsets).beyond(sol.center[:1], sol.A[0], 1e-6)
    box = np.vstack([np.eye(small.p), -np.eye(small.p)])
    chebyshev_ball(box, np.ones(2 * small.p), small.theta_lb, small.theta_ub, 1e3)


def solve(prob: MPQP, *, seed: int = 0, max_regions: int = 1_000_000,
          progress: bool | None = None, time_limit_s: float | None = None,
          workers: int | None = None, client=None, strict: bool = False,
          certify: bool = True, threads: int | None = None) -> ExplicitSolution:
    """Partition the feasible parameter set of ``prob`` into critical regions.

    ``workers=N`` explores on a Dask ``LocalCluster`` of N single-threaded processes; ``client``
    (a ``dask.distributed.Client``) on an existing cluster.  Either gives the partition of the
    serial walk, region for region and in the same order.  Without a cluster, the walk's long
    rounds are expanded on ``threads`` threads of this process (:mod:`controllers.mpqp.threads`;
    default None: the cores this process may use, at most 4), with the same partition as one.

    Every solve ends with a coverage certificate (:mod:`controllers.mpqp.certificate`): each
    facet of each region matched by the regions beyond it or proven to lie on the boundary of
    the feasible parameter set.  Where facets are left unsettled, the walk goes on from points
    beyond them; what is still unsettled then is in ``info`` (``complete`` False, the count and
    points in ``unsettled`` and ``unsettled_at``) with an IncompleteSolutionWarning, or an
    IncompleteSolutionError with ``strict=True``.  ``certify=False`` skips the certificate (and
    its repair): ``info["complete"]`` is then None, "not checked"; on partitions of 10^5 regions
    full of slivers the certificate costs more than the walk.

    RegionLimitError when the partition has more than ``max_regions`` regions; SolveLimitError
    (a RegionLimitError) when it takes longer than ``time_limit_s`` seconds: counted once the
    kernels are compiled (:func:`compile_kernels`, here and on every worker) and, with
    ``workers=N``, the cluster is started, so that the limit is on the solve alone.
    """
    threads = resolve(threads)
    own = None  # a LocalCluster this solve starts for itself
    if time_limit_s is not None:  # a limit is on the solve, not on compiling its kernels or starting workers
        compile_kernels()
        if client is None and workers is not None and workers > 1:
            from controllers.mpqp.cluster import local_client

            own, client = local_client(workers)
        if client is not None:
            client.run(compile_kernels)  # a worker of another machine may compile for minutes
    try:
        with _cyclic_gc_paused():
            return _solve(prob, seed, max_regions, progress, time_limit_s, workers, client, strict,
                          certify, threads)
    finally:
        if own is not None:
            client.close()
            own.close()


@contextmanager
def _cyclic_gc_paused():
    """Python's cycle collector off for the block (as it was before, after it). A walk keeps every
    region's arrays, tuples and guesses alive, and the collector's full passes traverse all of
    them each time the heap grows by a quarter: on random seeds 7, 63 and 9 (2 threads) 1.2,
    0.87 and 0.81 s of 12.7, 9.0 and 5.7 s, with the GIL held, so the walk's threads stood still
    meanwhile. What the solve frees goes by reference counts; the few cycles it makes (the
    thread pool's, a closure's) are collected by the first pass after it. The switch is the
    process's: other threads of the caller run without the collector while a solve runs."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def _solve(prob: MPQP, seed: int, max_regions: int, progress: bool | None, time_limit_s: float | None,
           workers: int | None, client, strict: bool, certify: bool, threads: int) -> ExplicitSolution:
    t0 = time.perf_counter()
    original, prob = prob, prob.core().row_scaled()  # same partition and laws, better conditioned
    rng = np.random.default_rng(seed)
    span = np.maximum(prob.theta_ub - prob.theta_lb, 1e-12)
    expander = Expander(prob, ray_directions(prob.p, rng), STEP_REL * float(np.linalg.norm(span)))
    bar = _progress(None, progress)
    walk = _Walk(expander, bar)
    rounds = None
    pool = Pool(threads) if threads > 1 else None  # the walk's rounds and the certificate's matching
    certifier = Certifier(prob, _sliver_tol(prob), lambda: _check_time(t0, time_limit_s, walk.count),
                          _thin_pieces(expander, walk), pool, lambda: bool(walk.next),
                          _layer_questions(expander, walk)) if certify else None
    try:
        _seed(walk, _start_point(prob), rng)
        rounds = _Rounds(expander, workers, client, pool)
        arrays, cert = _explore(walk, rounds, certifier, rng, lambda: _walk_rounds(
            walk, rounds, t0, max_regions, time_limit_s))
    finally:
        if bar is not None:
            bar.close()
        if rounds is not None:
            rounds.close()
        if pool is not None:
            pool.close()
    elapsed = time.perf_counter() - t0
    walk.stats["regions"] = len(arrays["radius"])
    walk.stats["stalled"] = len(walk.stalled)
    holes = walk.uncovered(found=arrays)
    walk.stats["unresolved"] = len(holes)
    log.info("mpQP: %d regions in %.2f s (%s; certificate %s)", walk.stats["regions"], elapsed, walk.stats,
             cert.summary() if cert is not None else "not asked for")
    if cert is not None:
        _report(cert, strict)
    if original.reduction is not None:  # laws in the core's variables -> laws in U
        arrays["F"], arrays["g"] = original.reduction.law(arrays["F"], arrays["g"])
    info = {"solve_time_s": elapsed, **walk.stats, "threads": threads,
            "unresolved_at": [h.tolist() for h in holes],
            **_certificate_info(cert, certifier)}
    return ExplicitSolution(original, arrays=arrays, info=info)


def _explore(walk: _Walk, rounds: _Rounds, certifier: Certifier | None, rng, walk_on):
    """Walk until no active set is queued, certify, and go on from what the certificate finds
    open (thin pieces that are full regions, points beyond unsettled facets) until it is
    complete or a repair finds nothing new: (the canonical arrays, the certificate or None)."""
    found, cert = -1, None
    for repair in range(REPAIR_ROUNDS + 1):
        while walk.next:
            walk_on()
            _probe_uncovered(walk, rng)
        # one canonical order (by active set): serial and parallel walks give the same arrays
        arrays = partition.canonical(walk.arrays())
        if certifier is None:
            break
        if certifier.check is not None:  # the arrays of 59 347 regions (seed 77) took 1.6 s
            certifier.check()
        certifier.defer = repair < REPAIR_ROUNDS  # the last certificate is a verdict, never deferred
        cert = certifier.certify(arrays)  # later passes test only what no earlier one settled
        if walk.next:  # a "thin piece" that is a full region: the walk builds it
            continue
        if cert.complete or len(arrays["radius"]) == found or not _repair(walk, certifier.last, cert):
            break  # certified, or the last repair found no region: what is left is reported
        found = len(arrays["radius"])
    return arrays, cert


def _certificate_info(cert, certifier) -> dict:
    """The solution's ``info`` entries of the certificate (None where none was asked for)."""
    if cert is None:
        return {"complete": None, "certificate": None, "thin": None, "thin_at": [], "unsettled": None,
                "unsettled_at": []}
    return {"complete": cert.complete, "certificate": cert.summary(), "thin": cert.thin,
            "thin_at": certifier.pieces()["center"].tolist(), "unsettled": len(cert.unsettled),
            "unsettled_at": cert.unsettled_at.tolist()}


REPAIR_ROUNDS = 4  #: times the walk goes on from the points beyond unsettled facets
REPAIR_STEPS = 8  #: steps beyond an unsettled facet, each 10x the last, from the walk's own step


def _sliver_tol(prob: MPQP) -> float:
    """The Chebyshev radius below which the solver builds no region (build_region's test)."""
    return RADIUS_TOL * box_scale(prob)


def _repair(walk: _Walk, arrays: dict[str, np.ndarray], cert) -> bool:
    """Queue the optimal active sets just beyond each unsettled facet (steps growing tenfold
    until the QP there names another set); whether anything new was queued."""
    exp = walk.expander
    prob = exp.prob
    own = partition.active_sets(arrays)
    rng = np.random.default_rng(len(cert.unsettled))
    for (region, row), point in zip(cert.unsettled.tolist(), cert.unsettled_at):
        normal = arrays["A"][row]
        for k in range(REPAIR_STEPS):
            length = exp.step * 10.0 ** k
            found = None
            for jitter in range(PROBES // 2):  # where the QP stalls (a degenerate point), nudge it
                probe = point + length * normal
                if jitter:
                    probe = probe + 0.5 * length * rng.standard_normal(prob.p)
                probe = np.clip(probe, prob.theta_lb, prob.theta_ub)
                walk.stats["qp_solves"] += 1
                res = exp.optimum(probe)
                if res.status is not QPStatus.STALLED:
                    found = res
                    break
            if found is not None and found.optimal and tuple(sorted(found.active)) != own[region]:
                walk.queue(tuple(sorted(found.active)), probe)
                break
    return bool(walk.next)


THIN_STEPS = (-1, 0, 1, 2)  #: QPs beyond an unsettled facet at these powers of ten of the step
THIN_RADIUS_REL = 1e-12  #: thin pieces as thin as this (relative to the box scale) are built


def _thin_or_queued(exp: Expander, walk: _Walk, active: tuple[int, ...]):
    """(the region of ``active`` down to the thin pieces' radius floor or None, whether it was
    queued for the walk instead: as wide as the regions the solver builds, and not built)."""
    scale = box_scale(exp.prob)
    region = build_region(exp.prob, active, exp.dirs, radius_tol=THIN_RADIUS_REL * scale)
    if region is not None and region.radius >= RADIUS_TOL * scale:
        walk.queue(active)  # not thin: a region the walk missed (unless it built none)
        if active in walk.next:
            return None, True
    return region, False


def _layer_questions(exp: Expander, walk: _Walk) -> layer.Local:
    """The layer test's answers about a point that no region holds (``local`` of
    :func:`controllers.mpqp.layer.settle`): the QP there, and the region of its optimal set; one
    as wide as the regions the solver builds and not built yet is queued for the walk."""

    def local(theta: np.ndarray):
        res = exp.optimum(theta)
        walk.stats["qp_solves"] += 1
        if res.status is QPStatus.INFEASIBLE:
            return layer.OUTSIDE, None, None
        if not res.optimal:
            return layer.UNKNOWN, None, None
        region, queued = _thin_or_queued(exp, walk, tuple(sorted(res.active)))
        if queued:
            return layer.MISSING, None, None
        if region is None:
            return layer.UNKNOWN, None, None
        return layer.REGION, region.A, region.b

    return local


def _thin_pieces(exp: Expander, walk: _Walk):
    """The certificate's builder of thin pieces (:class:`Certifier`): the regions, of any radius,
    of the neighbour sets of each unsettled facet, and where none of those is new, of the QP's
    optimal sets just beyond it.  One as wide as the regions the solver builds is queued for the
    walk instead."""
    prob = exp.prob

    def thin(facets, known) -> dict:
        out: dict[tuple[int, ...], CriticalRegion | None] = {}

        def build(sets) -> bool:
            new = False
            for s in sets:
                if s in known or s in out:
                    continue
                new = True
                out[s] = _thin_or_queued(exp, walk, s)[0]
            return new

        for active, kind, point, normal in facets:
            if build(neighbour_sets(active, kind)) or point is None:
                continue  # the QPs beyond, only once the neighbours are known and a point found
            for k in THIN_STEPS:
                probe = np.clip(point + exp.step * 10.0 ** k * normal, prob.theta_lb, prob.theta_ub)
                found = Expansion(None, stats={"qp_solves": 0, "boundary": 0})
                exp.solve_at(probe, active, found)
                walk.stats["qp_solves"] += found.stats["qp_solves"]
                for optimal in found.exact:
                    if build([optimal]) and out[optimal] is None:  # weakly active members: a subset's
                        build([tuple(m for m in optimal if m != drop) for drop in optimal])
        return out

    return thin


def _report(cert, strict: bool) -> None:
    """Warn (or raise, ``strict``) when facets are left unsettled."""
    if cert.complete:
        return
    where = "; ".join(np.array2string(p, precision=4) for p in cert.unsettled_at[:5])
    more = f" (first 5 of {len(cert.unsettled)})" if len(cert.unsettled) > 5 else ""
    msg = (f"the mpQP partition is not certified complete: {len(cert.unsettled)} facets are neither "
           f"matched by regions beyond them nor on the feasible set's boundary, near theta = {where}"
           f"{more}; regions may be missing there (solution.info['unsettled_at'] lists them all)")
    if strict:
        raise IncompleteSolutionError(msg)
    warnings.warn(msg, IncompleteSolutionWarning, stacklevel=3)


def _walk_rounds(walk: _Walk, rounds: _Rounds, t0: float, max_regions: int,
                 time_limit_s: float | None) -> None:
    def check(new: int) -> None:
        found = walk.count + new
        if found > max_regions:
            raise RegionLimitError(f"the partition has more than max_regions={max_regions} regions; "
                                   "raise the limit (or shorten the horizon)")
        _check_time(t0, time_limit_s, found)

    if rounds.remote is not None:
        rounds.remote.pipeline(walk, check)
        rounds.remote.gather(walk)
        return
    while walk.next:
        check(0)
        items = walk.take_round()
        walk.merge(items, rounds.expand(items, check, walk.built_keys))


def _check_time(t0: float, time_limit_s: float | None, found: int) -> None:
    if time_limit_s is not None and time.perf_counter() - t0 > time_limit_s:
        raise SolveLimitError(f"the solve ran past time_limit_s={time_limit_s:g} s with "
                              f"{found} regions found; raise the limit (or shorten the horizon)")


def _seed(walk: _Walk, theta0: np.ndarray, rng: np.random.Generator) -> None:
    """Queue the optimal active set at ``theta0`` (nudged off degenerate faces)."""
    exp = walk.expander
    first = exp.optimum(theta0)
    if first.status is QPStatus.STALLED:
        raise SolverError("the exact QP solve at the feasible set's centre did not converge; the "
                          "problem may be badly scaled (scale theta and U to order 1)")
    if not first.optimal:
        raise InfeasibleProblemError("the QP at the feasible set's centre is infeasible; "
                                     "the problem is badly scaled or degenerate")
    if build_region(exp.prob, first.active, exp.dirs) is not None:
        walk.queue(tuple(sorted(first.active)))
        return
    for _ in range(20):  # the centre lies on a degenerate face: nudge it
        res = exp.optimum(theta0 + exp.step * rng.standard_normal(exp.prob.p))
        if res.optimal and build_region(exp.prob, res.active, exp.dirs) is not None:
            walk.queue(tuple(sorted(res.active)))
            return
    raise InfeasibleProblemError("no full-dimensional critical region found near the centre")


def _probe_uncovered(walk: _Walk, rng: np.random.Generator) -> None:
    """Queue the optimal active sets around each stalled point that no region holds."""
    exp = walk.expander
    prob = exp.prob
    for point in walk.uncovered():
        for _ in range(PROBES):
            probe = np.clip(point + 10 * exp.step * rng.standard_normal(prob.p), prob.theta_lb, prob.theta_ub)
            res = exp.optimum(probe)
            if res.optimal:
                walk.queue(tuple(sorted(res.active)))
