"""The coverage certificate of a partition: every facet of every region settled.

A facet is settled in one of these ways, tried in this order (the cheap ones on every row, the
LPs only on what they leave):

1. **matched**: the region of its combinatorial neighbour (the active set with the facet's
   constraint joined, or its multiplier's member gone) is in the partition with a facet on the
   same hyperplane, normal reversed.  On that hyperplane the two sets' KKT solutions coincide,
   so that neighbour's facet *is* this facet (:mod:`controllers.mpqp.certificate_kernel`);
   **exchanged** is the same where a constraint joins a set whose rows span it (one member
   leaves as it joins: the ratio test splits the facet among those exchanges);
2. **boundary**: the facet's hyperplane supports the feasible parameter set K = {theta in the
   box : G U <= W + E theta for some U} (an LP in (U, theta): max a'theta over K is b), so nothing
   lies beyond it; facets on the box are not rows of a region and need no test;
3. **thin pieces**: where the other side is reached only through a region thinner than the
   solver builds (Chebyshev radius below ``sliver_tol``), that region is built anyway, with a
   tiny radius floor, and joins the matching as a *piece*; its own facets are settled like any
   other.  The pieces are the partition's lower-dimensional parts, counted and reported;
4. **covered**: the regions with a facet on the same hyperplane, normal reversed, cover it: the
   facet minus each of them in turn (polytope differences, each piece tested for a relative
   interior by a Chebyshev LP within the hyperplane) leaves nothing;
5. **layer**: where a part of the facet is left that no region meets on the hyperplane, the
   regions beyond it, in a layer a few ``sliver_tol`` high, leave nothing of K wider than
   ``sliver_tol`` (:mod:`controllers.mpqp.layer`: polytope differences in the full parameter
   space, cut by the dual rays of the points outside K).

What is left over is **unsettled**, with a point of its uncovered part.  Parts of a facet
thinner than ``sliver_tol`` are not holes a region could fill: they are counted as ``slivers``
(parts within a facet, or the feasible set extending that little beyond it: an LP within the
region's other rows) and reported, not hidden.  When every facet is settled the regions and the
pieces cover K up to those slivers: a point of K outside all of them would lie beyond some facet
whose other side is not covered.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from controllers.mpqp import certificate_kernel, layer, partition
from controllers.mpqp.lp import INF, Polytope

log = logging.getLogger(__name__)

MATCH_TOL = 1e-7  #: unit normals and offsets this close are the same hyperplane (matched facets)
#: unit normals (and offsets, relative) this close make a row a candidate for the same hyperplane in
#: the polytope differences; it is on the facet's hyperplane when the two part by at most the sliver
#: tolerance over the facet (an LP, :func:`_on_plane`): rows of one hyperplane computed from
#: different active sets near the feasible set's boundary differ by 1e-6 to 1e-5 in their normals
NEAR_TOL = 1e-4
PROBE_ROUNDS = 4  #: rounds of regions found by probing beyond an uncovered part of a facet
PROBE_POINTS = 4  #: the widest uncovered parts probed in a round
ROW_SLACK = 1e-9  #: a point holds a region's rows within this (unit rows)
#: a region's first rows that a probe tests side by side before the region's own rows (_Holders):
#: on random seed 9, 1 row left 11 997 regions of 28 578 a probe, 4 rows 844, 6 rows 134, 8 rows 49
#: (the probes 0.51, 0.17, 0.15 and 0.21 s against 0.87 s reading each region's rows where they lie)
HEAD_ROWS = 6
#: regions a matching call settles before the clock is looked at: 2 048 took 0.25-0.4 s on random
#: seed 63 (p 8, 18 facets a region), and a 10 s limit ended up to 0.7 s late
MATCH_REGIONS = 512
SUPPORT_TOL = 1e-8  #: max a'theta over K within this of b (relative, at least 1): on the boundary
LOOSE_TOL = 1e-7  #: HiGHS' default feasibility tolerance (the height LP's fallback)


@dataclass(frozen=True)
class Certificate:
    """How each facet of a partition was settled; ``complete`` when none is left unsettled."""

    facets: int  #: rows of all regions (box facets are not rows and need no test)
    matched: int  #: covered by the combinatorial neighbour (no LP)
    exchanged: int  #: covered by the exchange neighbours (an LP only for parts without a region)
    boundary: int  #: on the boundary of the feasible parameter set (support LP)
    covered: int  #: covered by the regions on the same hyperplane (polytope differences)
    slivers: int  #: facets whose only uncovered parts are thinner than ``sliver_tol``
    sliver_tol: float
    ray: int = 0  #: on the boundary of the feasible parameter set by a dual ray (no LP)
    thin: int = 0  #: thin pieces (regions thinner than ``sliver_tol``) the certificate took in
    thin_rows: int = 0  #: of ``facets``, the rows of those pieces
    #: covered, up to parts thinner than ``sliver_tol``, by the regions in a thin layer beyond the
    #: facet's uncovered parts (:mod:`controllers.mpqp.layer`)
    layer: int = 0
    #: (region, row) of each unsettled facet (row: index into the partition's stacked rows)
    unsettled: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=np.int64))
    #: a point of each unsettled facet's uncovered part, on the facet's hyperplane
    unsettled_at: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    #: stopped before the LP stages because regions wait for the walk (see ``Certifier.pending``):
    #: not a verdict, the solve certifies again once they are built
    deferred: bool = False

    @property
    def complete(self) -> bool:
        return len(self.unsettled) == 0

    def summary(self) -> dict:
        """The counts (JSON-ready)."""
        return {"facets": self.facets, "matched": self.matched, "exchanged": self.exchanged,
                "ray": self.ray, "boundary": self.boundary,
                "covered": self.covered, "layer": self.layer, "slivers": self.slivers, "thin": self.thin,
                "unsettled": len(self.unsettled), "sliver_tol": self.sliver_tol}


THIN_ROUNDS = 6  #: rounds of thin pieces added beyond the facets still unsettled
DROP_ROUNDS = 2  #: rounds of dropping the thin pieces whose own facets are left open

#: how a row was settled, kept across passes (regions are only ever added, so a settled row stays
#: settled): by :func:`certificate_kernel.match`, or by the LP stages
UNSETTLED, MATCHED, EXCHANGED, RAY = 0, certificate_kernel.MATCHED, certificate_kernel.EXCHANGED, \
    certificate_kernel.RAY
BOUNDARY, COVERED, SLIVER, LAYER = 4, 5, 6, 7
STAGES = {"matched": MATCHED, "exchanged": EXCHANGED, "ray": RAY, "boundary": BOUNDARY, "covered": COVERED,
          "slivers": SLIVER, "layer": LAYER}


class Certifier:
    """Certifies the partitions of one solve, pass after pass: what an LP settled once is not
    tested again (regions are only added, so a settled facet stays settled).

    ``thin(facets, known)``, when given, builds *thin pieces*: the regions, thinner than the
    solver builds, of the optimal active sets just beyond the facets left unsettled (``facets``:
    (active set, row kind, a point of the uncovered part, the unit normal) each; ``known``: the
    sets tried already), as a dict from each set tried to its region or None.  Pieces take part
    in the matching like regions, and their own facets are settled like any other, so a
    certificate with pieces says: the regions and the pieces (each of Chebyshev radius below
    ``sliver_tol``) cover K.

    ``local(theta)``, when given, answers the layer test's questions about a point no region holds
    (:func:`controllers.mpqp.layer.settle`); without it that test does not run."""

    def __init__(self, prob, sliver_tol: float, check=None, thin=None, pool=None, pending=None,
                 local: layer.Local | None = None) -> None:
        self.prob, self.sliver_tol, self.check, self.thin, self.local = prob, sliver_tol, check, thin, local
        #: ``pending()``: whether regions wait for the walk to build them (``thin`` queues the full
        #: regions it meets). While ``defer`` is True a certificate stops there, before the LP
        #: stages, and says so (``Certificate.deferred``): the solve walks on and certifies again.
        #: On random seed 63 the thin pieces of the first pass queued 29 regions, and the LP stages
        #: then spent 2.3 s on the 467 rows those regions settle by matching alone
        self.pending, self.defer = pending, False
        self.pool = pool  #: a :class:`controllers.mpqp.threads.Pool` the matching's ranges run on, or None
        self.support = _Support(prob)
        #: active set -> (its rows' stages, per row whether a thin piece took part in settling it:
        #: the rows a drop of pieces opens again, see certify)
        self._rows: dict[tuple[int, ...], tuple[np.ndarray, np.ndarray]] = {}
        self._first_piece = 0  #: the index of the first piece in the partition being settled
        #: (active set, row within region) -> (the sets on its hyperplane, a point, the sets that
        #: cut it) of the rows the LP stages left unsettled
        self._open: dict[tuple[tuple[int, ...], int], tuple[tuple, np.ndarray, set[tuple[int, ...]]]] = {}
        self._pieces: list = []
        self._tried: set[tuple[int, ...]] = set()
        self._region_sets: list[tuple[int, ...]] = []  #: the active sets of the partition being certified

    def pieces(self) -> dict[str, np.ndarray]:
        """The thin pieces of the last certificate, as partition arrays."""
        return partition.from_objects(self._pieces, self.prob.n, self.prob.p)

    def certify(self, arrays: dict[str, np.ndarray]) -> Certificate:
        """The certificate of the partition ``arrays`` (flat arrays with per-row ``kind``, see
        :mod:`controllers.mpqp.partition`) with the thin pieces it needs."""
        prob = self.prob
        n_regions = len(arrays["offsets"]) - 1
        self._region_sets = partition.active_sets(arrays)  # once a call: each pass adds only pieces
        own = set(self._region_sets)
        self._pieces = [r for r in self._pieces if r.active not in own]  # built by the walk since
        self._first_piece = n_regions  # the pieces follow the regions in every partition settled
        deep = False  # the polytope differences wait until thin pieces no longer settle anything
        for _ in range(THIN_ROUNDS + 2):
            full = partition.concat([arrays, self.pieces()], prob.n, prob.p) if self._pieces else arrays
            status, unsettled, points = self._settle(full, deep)
            log.debug("certificate: %d rows, %d unsettled, %d thin pieces", len(full["A"]), len(unsettled),
                      len(self._pieces))
            if not unsettled:
                break
            grew = self.thin is not None and self._grow(full, unsettled, points)
            if self.defer and self.pending is not None and self.pending():
                self.last, self.last_status = full, status
                return self._certificate(full, n_regions, status, unsettled, points, deferred=True)
            if grew:
                continue
            if deep:
                break
            deep = True
        if not deep:
            status, unsettled, points = self._settle(full, True)
        for _ in range(DROP_ROUNDS):  # an open piece may be one no facet needs: drop it, settle again
            on_pieces = [r for r, _ in unsettled if r >= n_regions]
            if not on_pieces:
                break
            sets = self._sets(full)  # once, not once per unsettled row
            open_pieces = {sets[r] for r in on_pieces}
            kept = (self._pieces, self._rows, self._open, full, status, unsettled, points)
            self._pieces = [r for r in self._pieces if r.active not in open_pieces]
            self._rows, self._open = self._without_pieces(), {}
            full = partition.concat([arrays, self.pieces()], prob.n, prob.p) if self._pieces else arrays
            status, unsettled, points = self._settle(full, True)
            if len(unsettled) >= len(kept[5]):  # the pieces were needed: keep them
                self._pieces, self._rows, self._open, full, status, unsettled, points = kept
                break
        self.last = full  #: the partition and its pieces: what the unsettled (region, row) index
        self.last_status = status  #: how each of their rows was settled (UNSETTLED, MATCHED, ...)
        return self._certificate(full, n_regions, status, unsettled, points)

    def _certificate(self, full, n_regions: int, status, unsettled, points,
                     deferred: bool = False) -> Certificate:
        """The Certificate of a pass (``points`` None before the LP stages: NaN points)."""
        p = self.prob.p
        points = points if points is not None else [np.full(p, np.nan)] * len(unsettled)
        return Certificate(facets=len(full["A"]), sliver_tol=self.sliver_tol, thin=len(self._pieces),
                           thin_rows=int(len(full["A"]) - full["offsets"][n_regions]),
                           unsettled=np.array(unsettled, dtype=np.int64).reshape(-1, 2),
                           unsettled_at=np.array(points).reshape(len(points), p), deferred=deferred,
                           **{name: int(np.sum(status == code)) for name, code in STAGES.items()})

    def _without_pieces(self) -> dict[tuple[int, ...], tuple[np.ndarray, np.ndarray]]:
        """The rows' stages once pieces are dropped: open again where a piece took part in the
        matching, and where the LP stages settled them (their cuts and probes may have used
        pieces); the matching's other rows and the dual rays stand (on seed 57 of the random
        class, 191 079 rows matched again took 1.9 s of a 13.5 s solve)."""
        out = {}
        for s, (stages, via) in self._rows.items():
            stages = stages.copy()
            stages[via | np.isin(stages, (BOUNDARY, COVERED, SLIVER, LAYER))] = UNSETTLED
            out[s] = (stages, via)
        return out

    def _grow(self, full, unsettled, points) -> bool:
        """Add the thin pieces beyond the ``unsettled`` facets (at ``points``, None before the LP
        stages have found them); whether any was new."""
        sets = self._sets(full)
        known = set(sets) | self._tried
        points = points if points is not None else [None] * len(unsettled)
        facets = [(sets[region], int(full["kind"][row]), point, full["A"][row])
                  for (region, row), point in zip(unsettled, points)]
        built = {s: r for s, r in self.thin(facets, known).items() if s not in known}
        self._tried |= set(built)
        new = [r for r in built.values() if r is not None]
        self._pieces.extend(new)
        return bool(new)

    def _settle(self, full, deep: bool):
        """(how each row is settled, the unsettled (region, row), a point of each): by the
        matching (and dual rays), then (``deep``) the support LP, the polytope differences and the
        height LP, which alone give the points (None otherwise).  Only the rows no earlier pass
        settled are tested."""
        sliver_tol = self.sliver_tol
        A, b, offsets = full["A"], full["b"], full["offsets"]
        sets = self._sets(full)
        lens = np.diff(offsets)
        status, via = self._known(sets, lens)
        region_of_row = np.repeat(np.arange(len(offsets) - 1), lens)
        todo = status == UNSETTLED
        if self.check is not None and todo.any():  # the sets and stages of 59 347 regions: 0.9 s
            self.check()
        how, how_via = self._match(full, todo)
        status[todo] = how[todo]
        via[todo] = how_via[todo]
        index = near_index = None
        holders = _Holders(A, b, offsets)
        unsettled, points = [], []
        kind = full["kind"]
        for row in np.nonzero(status == UNSETTLED)[0].tolist():
            if self.check is not None:
                self.check()
            region = int(region_of_row[row])
            if not deep:
                unsettled.append((region, row))
                continue
            if index is None:  # only the LP stages look for the regions on a row's hyperplane
                index = _HyperplaneIndex(A, b, sliver_tol)
                near_index = _HyperplaneIndex(A, b, NEAR_TOL)
            # beyond a multiplier's facet the region's own point stays feasible: K goes on there
            if kind[row] >= 0 and self.support.excess(A[row], b[row]) <= SUPPORT_TOL * max(1.0, abs(b[row])):
                status[row] = BOUNDARY
                continue
            others = index.opposite(row, region_of_row)
            # an unsettled row is tested again only once the regions on its hyperplane change
            key = (sets[region], row - int(offsets[region]))
            beyond = tuple(sets[j] for j in others)
            cached = self._open.get(key)
            if cached is not None and cached[0] == beyond:  # unless a region that did not cut it
                found = holders.beyond(cached[1], A[row], sliver_tol)  # holds the point
                if not {sets[j] for j in found} <= cached[2]:
                    cached = None
            elif cached is not None:
                cached = None
            if cached is not None:
                stage, point = UNSETTLED, cached[1]
            else:
                assert near_index is not None  # made with ``index``
                strict = set(others)
                near = [j for j in near_index.opposite(row, region_of_row) if j not in strict]
                stage, point, cut_by = self._lp_stages(holders, region, row, others, near)
                if stage == UNSETTLED and cut_by is not None:  # None: tested again on the next pass
                    self._open[key] = (beyond, point, {sets[j] for j in cut_by})
            if stage == UNSETTLED:
                unsettled.append((region, row))
                points.append(point)
            status[row] = stage
        self._rows = {s: (status[lo:hi], via[lo:hi]) for s, lo, hi in zip(sets, offsets[:-1], offsets[1:])}
        return status, unsettled, points if deep else None

    def _match(self, full: dict[str, np.ndarray], todo: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:func:`certificate_kernel.match` on the rows ``todo`` of ``full``, MATCH_REGIONS regions
        a call, with ``check()`` before each call that has rows to test (one call over every
        region ran for seconds); on the threads of ``pool`` where there is one (the ranges write
        disjoint rows, and ``check()`` runs after each range there)."""
        prob, active, offsets, n_rows = self.prob, full["active"], full["offsets"], len(full["A"])
        how, via = np.zeros(n_rows, dtype=np.int64), np.zeros(n_rows, dtype=bool)
        if not todo.any():
            return how, via
        hashes, order, sorted_h = certificate_kernel.match_index(active, full["active_len"])
        ranges = [(first, min(first + MATCH_REGIONS, len(active)))
                  for first in range(0, len(active), MATCH_REGIONS)]
        ranges = [(first, last) for first, last in ranges if todo[offsets[first]:offsets[last]].any()]

        def one(bounds: tuple[int, int]) -> None:
            certificate_kernel.match_regions(
                prob.GHi, prob.HiF, prob.GHiG, prob.GHiF, prob.W, prob.E, prob.theta_lb, prob.theta_ub,
                full["A"], full["b"], offsets, full["kind"], active, full["active_len"], MATCH_TOL,
                self.sliver_tol, todo, self._first_piece, hashes, order, sorted_h, bounds[0], bounds[1], how,
                via)

        def check(_=None) -> None:
            if self.check is not None:
                self.check()

        if self.pool is not None and len(ranges) > 1:
            check()
            self.pool.run(one, ranges, check)
            return how, via
        for bounds in ranges:
            check()
            one(bounds)
        return how, via

    def _sets(self, full: dict[str, np.ndarray]) -> list[tuple[int, ...]]:
        """The active sets of ``full``: the partition's (found once a call to :meth:`certify`),
        then those of the thin pieces that follow them, as :meth:`pieces` orders them."""
        extra = len(full["offsets"]) - 1 - len(self._region_sets)
        if extra == 0:
            return self._region_sets
        if extra == len(self._pieces):
            return self._region_sets + [tuple(r.active) for r in self._pieces]
        return partition.active_sets(full)

    def _known(self, sets: list[tuple[int, ...]], lens: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(the stages of every row, whether a thin piece took part in settling each) from the
        earlier passes, region by region (all unsettled, none through a piece, where a region is
        new)."""
        stages, via = [np.zeros(0, dtype=np.int64)], [np.zeros(0, dtype=bool)]
        rows = self._rows
        for s, k in zip(sets, lens.tolist()):
            known = rows.get(s)
            if known is not None and len(known[0]) == k:
                stages.append(known[0])
                via.append(known[1])
            else:
                stages.append(np.zeros(k, dtype=np.int64))
                via.append(np.zeros(k, dtype=bool))
        return np.concatenate(stages), np.concatenate(via)  # copies: the passes' arrays stay as they were

    def _lp_stages(self, holders: _Holders, region: int, row: int, others: list[int], near: list[int]):
        """(the stage that settles facet ``row``, None, []) or (UNSETTLED, a point of its uncovered
        part, every region that cut it: a later pass tests the row again only when a region not
        among them holds the point; None where the layer test queued a region: always again).
        The regions on the facet's hyperplane cut it first; where a part is left, those with a row
        nearly on it (``near``: normals within NEAR_TOL) and then, a few rounds, the regions that
        hold both a point of the part left and the point just beyond it (a region that crosses the
        hyperplane there, or holds a thin piece)."""
        A, b, offsets = holders.A, holders.b, holders.offsets
        tol = SUPPORT_TOL * max(1.0, abs(b[row]))
        cuts = list(others)
        for _ in range(PROBE_ROUNDS + 1):
            pieces = _uncovered(self.prob, A, b, offsets, region, row, cuts, self.sliver_tol)
            if not pieces:
                return COVERED, None, []
            if near:
                cuts += near
                near = []
                continue
            widest = [pc[0] for pc in sorted(pieces, key=lambda pc: -pc[1])[:PROBE_POINTS]]
            found = set(holders.beyond(np.array(widest), A[row], self.sliver_tol)) - set(cuts) - {region}
            if not found:
                break
            cuts += sorted(found)
        if max(pc[1] for pc in pieces) <= 2.0 * self.sliver_tol:
            return SLIVER, None, []  # what is left of the facet is thinner than any region built
        height = self.support.height(A, b, offsets, region, row)
        if height > tol:  # K goes on beyond the facet somewhere: beyond its uncovered parts?
            height = max(self.support.height(A, b, offsets, region, row, pc[2:]) for pc in pieces)
        if height <= tol:
            return BOUNDARY, None, []  # nothing feasible beyond the facet's uncovered parts
        if height <= 2.0 * self.sliver_tol:
            return SLIVER, None, []  # K goes on beyond them, but thinner than any region built
        point = max(pieces, key=lambda pc: pc[1])[0]
        if self.local is not None:
            verdict = layer.settle(self.prob, A[row], float(b[row]), pieces, self.sliver_tol, holders.at,
                                   holders.rows, self.local, self.check)
            if verdict == layer.SETTLED:
                return LAYER, None, []  # the regions just beyond the parts leave only slivers of K there
            if verdict == layer.QUEUED:  # a region the walk missed, within the layer: once it is built
                return UNSETTLED, point, None  # (it need not touch the hyperplane) the row is tested again
        return UNSETTLED, point, cuts


class _Holders:
    """The regions of a partition (rows ``A``, ``b``, ``offsets``) that hold probe points beyond a
    facet; each region's first HEAD_ROWS rows are copied side by side once, on the first probe
    (:func:`certificate_kernel.row_heads`, about 10 ms for 28 000 regions)."""

    def __init__(self, A: np.ndarray, b: np.ndarray, offsets: np.ndarray) -> None:
        self.A, self.b, self.offsets = A, b, offsets
        self._heads: tuple[np.ndarray, np.ndarray] | None = None

    def beyond(self, points: np.ndarray, normal: np.ndarray, tol: float) -> list[int]:
        """The regions within ``tol`` of one of ``points`` (k x p, on a facet's hyperplane) that
        hold the point ``2 tol`` beyond it along the facet's unit ``normal``: they reach beyond the
        hyperplane there, so each may cover its part of the hyperplane from the other side
        (candidates only: the polytope differences decide)."""
        points = np.ascontiguousarray(np.atleast_2d(points), dtype=float)
        if len(self.offsets) < 2 or len(points) == 0:
            return []
        heads_a, heads_b = self._head_rows()
        beyond = np.ascontiguousarray(points + 2.0 * tol * normal)
        flags = certificate_kernel.holding(self.A, self.b, self.offsets, heads_a, heads_b, points, beyond,
                                           tol, ROW_SLACK)
        return np.nonzero(flags)[0].tolist()

    def _head_rows(self) -> tuple[np.ndarray, np.ndarray]:
        if self._heads is None:
            self._heads = certificate_kernel.row_heads(self.A, self.b, self.offsets, HEAD_ROWS)
        return self._heads

    def at(self, point: np.ndarray) -> list[int]:
        """The regions that hold ``point`` (within ROW_SLACK)."""
        point = np.ascontiguousarray(np.atleast_2d(point), dtype=float)
        if len(self.offsets) < 2:
            return []
        heads_a, heads_b = self._head_rows()
        flags = certificate_kernel.holding(self.A, self.b, self.offsets, heads_a, heads_b, point, point,
                                           ROW_SLACK, ROW_SLACK)
        return np.nonzero(flags)[0].tolist()

    def rows(self, region: int) -> tuple[np.ndarray, np.ndarray]:
        """Region ``region``'s (rows, rhs)."""
        lo, hi = self.offsets[region], self.offsets[region + 1]
        return self.A[lo:hi], self.b[lo:hi]


def certify(prob, arrays: dict[str, np.ndarray], sliver_tol: float, check=None, thin=None) -> Certificate:
    """The certificate of the partition ``arrays`` of the core problem ``prob`` (one pass of a
    :class:`Certifier`); ``check()``, when given, is called between the LP tests (the solver's time
    limit raises there).  Without a QP at hand it runs no layer test (``local``) and, unless
    ``thin`` is given, builds no thin pieces: a facet that only those settle stays open here, so
    this pass can say "not complete" where :func:`controllers.mpqp.solve`'s certificate, which
    runs both, says complete (random seeds 7 and 372); never the other way round."""
    return Certifier(prob, sliver_tol, check, thin).certify(arrays)


def neighbour_sets(active: tuple[int, ...], kind: int) -> list[tuple[int, ...]]:
    """The active sets that may lie just beyond a facet of row ``kind`` of the region of
    ``active``: the combinatorial neighbour, and (a constraint joining) each exchange of it with
    a member; sorted sets."""
    if kind < 0:
        return [tuple(sorted(set(active) - {active[-1 - kind]}))]
    joined = tuple(sorted(active + (kind,)))
    return [joined] + [tuple(sorted(set(joined) - {m})) for m in active]


class _Support:
    """max a'theta over the feasible parameter set K, one HiGHS model reused; cached per
    hyperplane (many regions share a facet of K)."""

    def __init__(self, prob) -> None:
        self.n = prob.n
        lb = np.concatenate([np.full(prob.n, -INF), prob.theta_lb])
        ub = np.concatenate([np.full(prob.n, INF), prob.theta_ub])
        self._poly = Polytope(np.hstack([prob.G, -prob.E]), prob.W, lb, ub, tight=True)
        self._seen: dict[tuple, float] = {}

    def excess(self, a: np.ndarray, b: float) -> float:
        """max a'theta over K minus b (<= 0: K lies on this side of the hyperplane)."""
        key = tuple(np.round(np.append(a, b), 9).tolist())
        if key not in self._seen:
            res = self._poly.maximize(np.concatenate([np.zeros(self.n), a]))
            self._seen[key] = np.inf if res is None else res[0]
        return self._seen[key] - b


    def height(self, A, b, offsets, region: int, row: int, part=None) -> float:
        """How far K reaches beyond facet ``row`` of ``region``: max a'theta - b over the points of
        K that satisfy the region's other rows (the prism beyond the facet) and, given ``part``
        (rows, rhs: a cylinder over a part of the facet), lie over that part."""
        lo, hi = offsets[region], offsets[region + 1]
        others = np.delete(np.arange(lo, hi), row - lo)
        base = self._poly
        extra_rows, extra_rhs = A[others], b[others]
        if part is not None:
            extra_rows, extra_rhs = np.vstack([extra_rows, part[0]]), np.concatenate([extra_rhs, part[1]])
        rows = np.vstack([base.a, np.hstack([np.zeros((len(extra_rows), self.n)), extra_rows])])
        rhs = np.concatenate([base.b, extra_rhs])
        cost = np.concatenate([np.zeros(self.n), A[row]])
        poly = Polytope(rows, rhs, base.lb, base.ub, tight=True)
        res = poly.maximize(cost)
        if res is not None:
            return res[0] - b[row]
        if part is not None and poly.infeasible:
            return -np.inf  # no point of K over that part
        # tolerances of 1e-10 can leave HiGHS without an answer on nearly parallel rows: HiGHS' own
        # 1e-7, its answer raised by that tolerance (no longer a boundary, at most a sliver)
        loose = Polytope(rows, rhs, base.lb, base.ub)
        res = loose.maximize(cost)
        if res is None:
            return -np.inf if part is not None and loose.infeasible else np.inf
        return res[0] - b[row] + LOOSE_TOL * max(1.0, abs(b[row]))


class _HyperplaneIndex:
    """The partition's rows sorted by offset, to find the rows on a given hyperplane."""

    def __init__(self, A: np.ndarray, b: np.ndarray, tol: float) -> None:
        self.A, self.b, self.tol = A, b, tol
        self.order = np.argsort(b, kind="stable")
        self.sorted_b = b[self.order]

    def opposite(self, row: int, region_of_row: np.ndarray) -> list[int]:
        """The regions (other than the row's own) with a row on the row's hyperplane, normal
        reversed: what may cover its facet from the other side."""
        target = -self.b[row]
        lo = np.searchsorted(self.sorted_b, target - self.tol * max(1.0, abs(target)), side="left")
        hi = np.searchsorted(self.sorted_b, target + self.tol * max(1.0, abs(target)), side="right")
        cand = self.order[lo:hi]
        cand = cand[np.abs(self.A[cand] + self.A[row]).max(axis=1, initial=0.0) <= self.tol]
        own = region_of_row[row]
        return sorted({int(region_of_row[c]) for c in cand.tolist()} - {int(own)})


def _in_plane(rows: np.ndarray, rhs: np.ndarray, basis: np.ndarray, origin: np.ndarray):
    """``rows theta <= rhs`` restricted to theta = origin + basis z, as unit rows in z:
    (rows_z, rhs_z), or None when a constant row is violated (the set is empty)."""
    rz = rows @ basis
    sz = rhs - rows @ origin
    norms = np.linalg.norm(rz, axis=1)
    const = norms <= 1e-12
    if np.any(sz[const] < -1e-12):
        return None
    keep = ~const
    return rz[keep] / norms[keep, None], sz[keep] / norms[keep]


def _radius(rows: np.ndarray, rhs: np.ndarray, dim: int, reach: float) -> tuple[np.ndarray, float] | None:
    """(centre, radius) of the largest ball in {rows z <= rhs} (dimension ``dim``, within
    ``reach`` of the origin in every coordinate), by the compiled dense LP, HiGHS where it fails;
    a point set (dim 0) has radius inf when it is not empty."""
    if dim == 0:
        return (np.zeros(0), np.inf) if np.all(rhs >= -1e-12) else None
    return layer.ball(rows, rhs, np.full(dim, -reach), np.full(dim, reach))


def _uncovered(prob, A, b, offsets, region: int, row: int, others: list[int],
               tol: float) -> list[tuple[np.ndarray, float, np.ndarray, np.ndarray]]:
    """The parts of facet ``row`` of ``region`` that the regions ``others`` leave uncovered, as
    (a point on the hyperplane, radius within it, rows, rhs) for each piece of relative radius > tol:
    rows theta <= rhs is the piece's cylinder (theta whose projection on the hyperplane lies in
    it)."""
    p = prob.p
    a, off = A[row], b[row]
    origin = a * off  # unit normal: the point of the hyperplane nearest the origin
    basis = np.linalg.svd(a.reshape(1, -1))[2][1:].T  # p x (p-1), orthonormal, normal to a
    eye = np.eye(p)
    lo, hi = offsets[region], offsets[region + 1]
    own = np.vstack([np.delete(A[lo:hi], row - lo, axis=0), eye, -eye])
    own_rhs = np.concatenate([np.delete(b[lo:hi], row - lo), prob.theta_ub, -prob.theta_lb])
    first = _in_plane(own, own_rhs, basis, origin)
    if first is None:
        return []
    pieces = [first]
    dim = p - 1
    reach = float(np.linalg.norm(np.maximum(np.abs(prob.theta_lb), np.abs(prob.theta_ub)))) + abs(off)
    for j in others:
        rows_j, rhs_j = A[offsets[j]:offsets[j + 1]], b[offsets[j]:offsets[j + 1]]
        on_plane = (np.abs(rows_j + a).max(axis=1) <= tol) & (np.abs(rhs_j + off) <= tol * max(1.0, abs(off)))
        near = ~on_plane & (np.abs(rows_j + a).max(axis=1) <= NEAR_TOL)
        if near.any():  # on the plane where they part by at most tol over what region j can cover
            reach_j = _in_plane(rows_j[~on_plane & ~near], rhs_j[~on_plane & ~near], basis, origin)
            if reach_j is None:
                continue  # region j does not meet the hyperplane
            span = (np.vstack([first[0], reach_j[0]]), np.concatenate([first[1], reach_j[1]]))
            for i in np.nonzero(near)[0]:
                on_plane[i] = _on_plane(rows_j[i], rhs_j[i], span, basis, origin, tol * max(1.0, abs(off)),
                                        reach)
        cut = _in_plane(rows_j[~on_plane], rhs_j[~on_plane], basis, origin)
        if cut is None:
            continue
        pieces = [rest for piece in pieces for rest in _difference(piece, cut, dim, tol, reach)]
        if not pieces:
            return []
    out = []
    for rows_z, rhs_z in pieces:
        ball = _radius(rows_z, rhs_z, dim, reach)
        if ball is not None and ball[1] > tol:
            out.append((origin + basis @ ball[0], float(ball[1]), rows_z @ basis.T, rhs_z))
    return out


def _on_plane(row: np.ndarray, rhs: float, facet, basis: np.ndarray, origin: np.ndarray, tol: float,
              reach: float) -> bool:
    """Whether the hyperplane ``row theta = rhs`` (its normal nearly opposite the facet's) lies within
    ``tol`` of the facet's hyperplane over ``facet`` (rows in the plane's coordinates: the part of
    the facet that the row's region can cover): the largest |row theta - rhs| there, by two LPs
    (True where that part is empty: the row cuts nothing).  The wedge between two such
    hyperplanes is thinner than any region built."""
    rows_z, rhs_z = facet
    c = basis.T @ row
    shift = float(row @ origin - rhs)
    dim = basis.shape[1]
    if dim == 0:
        return abs(shift) <= tol
    if _radius(rows_z, rhs_z, dim, reach) is None:
        return True  # the part is empty (or has no interior): the row cuts nothing there
    poly = Polytope(rows_z, rhs_z, np.full(dim, -reach), np.full(dim, reach))
    for sign in (1.0, -1.0):
        res = poly.maximize(sign * c)
        if res is None or sign * shift + res[0] > tol:
            return False  # an LP that fails settles nothing
    return True


def _difference(piece, cut, dim: int, tol: float, reach: float):
    """``piece`` minus ``cut`` (both (rows, rhs) in the plane's coordinates) as pieces of radius
    > tol: the parts beyond the cut's first row, then within it and beyond the second, ..."""
    rows_p, rhs_p = piece
    rows_c, rhs_c = cut
    both = _radius(np.vstack([rows_p, rows_c]), np.concatenate([rhs_p, rhs_c]), dim, reach)
    if both is None or both[1] <= tol:
        return [piece]  # they do not overlap in a ball of radius tol: nothing is taken away
    return layer.difference(rows_p, rhs_p, rows_c, rhs_c, lambda rows, rhs: _radius(rows, rhs, dim, reach),
                            tol)
