"""Fast point location: a binary search tree over region hyperplanes (Tondel, Johansen &
Bemporad 2003), stored as flat arrays and walked by a numba kernel.

Each internal node holds a hyperplane a'theta = b taken from the facets of its regions (or a
coordinate hyperplane); a region goes to the left child if its part in the node's cell (the box
and the turns on the way down) lies in a'theta <= b, to the right if in a'theta >= b, to both if
the hyperplane cuts that part (decided exactly by LPs over the region and the cell, from a point
inside both that each split carries down). A region that a hyperplane cuts only outside the cell
goes to one side: on the lab tracking law (p 17) this took the largest leaf from 533 regions to
215 and the regions a query's leaf holds from a median of 99 to 42. The hyperplane of a node is,
of the few candidates that split its regions' interior points most evenly, the one whose exact
split leaves the fewest regions on its larger side; where none of them leaves at most SPLIT_SHARE
on one side, the WIDE_EXACT best estimated of every facet of the node's regions are split exactly
too (on the lab tracking law, with SPLIT_SHARE 0.95 instead of 0.9, the largest leaf went from 215
regions to 67 and the most rows a query tests from 321 to 175, 10^6 uniform theta). The largest
node is split first, up to MAX_NODES nodes. A node becomes a leaf when its regions share one
first-move law or are few; at a leaf the point is checked against each region's half-spaces, so
``locate`` returns the same regions as the sequential search (and -1 outside them). A leaf tests
only the rows of a region that its cell (the box and the half-spaces on the way down) does not
imply (:mod:`controllers.mpqp.cells`): the same answers from fewer rows, which lets leaves hold
more regions (48) and the walk be shorter. A leaf of more regions that share one first move (the
builder does not split those) is not searched: the walk returns its first region, whose move every
region there gives. A leaf where no candidate hyperplane splits its regions better than
SPLIT_SHARE holds more than 48 of them (the worst case of an evaluation is its leaves':
:mod:`controllers.codegen.worst_case`). Seeded uniform samples, 1 000 a region up to 10^6
(:func:`_order_samples`), order each leaf's regions (most of its cell's samples first) and each
region's rows there (the rows that reject most of the leaf's other samples first, so a query
leaves a region that does not hold it after a row or two: :func:`reject_first`), and the regions
holding at least a tenth of the builder's own SAMPLES are tested before the walk, from a last
leaf that no node reaches; the tree is built over the others. Rows that span a subspace of at
most half of theta's dimensions are tested in its coordinates (:func:`row_basis`), and the axis
candidates are that span's directions (the others split nothing)."""

from __future__ import annotations

import heapq
import logging
import time

import numpy as np
from numba import njit

from controllers import artifact
from controllers.errors import ArtifactError
from controllers.mpqp import cells, dense_lp
from controllers.tolerances import ROW_TOL

log = logging.getLogger(__name__)

SCHEMA = "heli-twin.search-tree/8"  #: 8: leaves ordered by up to 10^6 points (7: axes in the rows' span)
NODE_ARRAYS = ("node_ab", "child", "leaf_range", "leaf_items", "item_start", "item_rows")
LEAF_SIZE = 48  #: regions a leaf may hold (its rows mostly implied by its cell, see cells)
N_CANDIDATES = 24  #: facet hyperplanes tried (estimated) per node
EXACT_FACETS, EXACT_AXES = 6, 4  #: of those and the coordinate hyperplanes, the best estimated split exactly
WIDE_EXACT = 24  #: facets split exactly, of all the node's regions' facets, where the usual candidates fail
SPLIT_SHARE = 0.95  #: a node splits when its best hyperplane leaves at most this share on one side (0.9:
#: the lab tracking law's static worst case 2 991 rows, with 0.95 1 231; p99 the same, 10^6 uniform theta)
FIRST_SHARE = 0.1  #: a region holding this share of the samples is tested before the walk
MAX_FIRST = 4
SAMPLES = 50_000  #: uniform parameters (seeded) the builder ranks the first regions and its nodes by
#: uniform parameters a region, drawn after the builder's (at most ORDER_SAMPLES, at least SAMPLES),
#: that order each leaf's regions and rows once the tree stands (:func:`_order_samples`)
ORDER_PER_REGION, ORDER_SAMPLES = 1_000, 1_000_000
MAX_DEPTH = 64
MAX_NODES = 2048  #: nodes a tree may have (see _Builder._grow)
TOL = ROW_TOL  #: region-row slack of the walk and the leaves (controllers.tolerances)


@njit(cache=True, inline="always")
def _slack(f, base, theta, even, odd):  # pragma: no cover
    """a'theta - b of the row [a | b] at f[base:], summed in pairs: the terms a_i theta_i
    (i < p) and -b, even and odd positions apart, each in a pairwise tree (adjacent pairs level
    by level, an odd last one carried up), then even + odd, then the last term when p + 1 is
    odd. The generated C code sums in the same order (its SSE2 lanes are the even and odd
    halves), so both round alike. A walk waits on each node's sum, and this chain is about
    log2 p additions long; with no partial sums to store and reload, a leaf's rows go faster
    too. ``even``, ``odd``: scratch of (p + 1) // 2 entries."""
    p = theta.shape[0]
    q = p + 1
    n = q // 2
    for k in range(n):
        i = 2 * k
        even[k] = f[base + i] * theta[i]
        odd[k] = f[base + i + 1] * theta[i + 1] if i + 1 < p else -f[base + p]
    while n > 1:
        h = n // 2
        for k in range(h):
            even[k] = even[2 * k] + even[2 * k + 1]
            odd[k] = odd[2 * k] + odd[2 * k + 1]
        if n % 2:
            even[h] = even[n - 1]
            odd[h] = odd[n - 1]
            n = h + 1
        else:
            n = h
    s = even[0] + odd[0]
    if q % 2:
        s = s - f[base + p]
    return s


# The tree travels to the kernels as two flat arrays (numba's per-argument dispatch cost dominates
# a call otherwise): reals = [node rows | region rows | laws | box | basis], ints = [header |
# child | leaf ranges | leaf items | region offsets | item starts | item rows], header = (p, m,
# nodes, leaves, items, regions, rows, item rows, q). The node and region rows are stored in the
# coordinates z = B theta of the rows' span (q of them, see :func:`row_basis`; [B_i | 0] rows of
# p + 1 in ``basis``); q = p stores them as they are, with no basis.
_HEADER = 9


@njit(cache=True, inline="always")
def _project(f, g, t, even, odd):  # pragma: no cover
    """z = B t in t[p:p + q] (summed as a row's slack, so the C code gets the same bits), or t
    itself (q = p: no basis); t holds p + q entries."""
    p, q = g[0], g[8]
    if q == p:
        return t[:p]
    n_nodes, n_regions, n_rows, m = g[2], g[5], g[6], g[1]
    basis = (n_nodes + n_rows) * (q + 1) + n_regions * m * (p + 1) + 2 * p
    th = t[:p]
    for i in range(q):
        t[p + i] = _slack(f, basis + i * (p + 1), th, even, odd)
    return t[p:p + q]


@njit(cache=True, inline="always")
def _leaf_hit(theta, f, g, tol, lf, leaf, items, starts, item_rows, rows, even, odd):  # pragma: no cover
    """The first region of leaf ``lf`` whose kept rows theta satisfies within tol, or -1."""
    p = theta.shape[0]
    for k in range(g[leaf + 2 * lf], g[leaf + 2 * lf + 1]):
        inside = True
        for j in range(g[starts + k], g[starts + k + 1]):  # the rows the leaf's cell does not imply
            if _slack(f, rows + g[item_rows + j] * (p + 1), theta, even, odd) > tol:
                inside = False
                break
        if inside:
            return g[items + k]
    return -1


@njit(cache=True)
def _walk_leaf(theta, f, g, tol, even, odd):  # pragma: no cover
    """(region holding theta or -1, the leaf searched last); theta in the rows' coordinates
    (:func:`_project`)."""
    p, n_nodes, n_leaves, n_items, n_regions = g[8], g[2], g[3], g[4], g[5]  # p: the rows' q
    child, leaf, items = _HEADER, _HEADER + 2 * n_nodes, _HEADER + 2 * n_nodes + 2 * n_leaves
    starts = items + n_items + n_regions + 1
    item_rows = starts + n_items + 1
    rows = n_nodes * (p + 1)
    # the last leaf holds the regions tested before the walk (those that hold most of the box)
    r = _leaf_hit(theta, f, g, tol, n_leaves - 1, leaf, items, starts, item_rows, rows, even, odd)
    if r >= 0:
        return r, n_leaves - 1
    node = 0
    while node >= 0:
        left = _slack(f, node * (p + 1), theta, even, odd) <= 0.0
        node = g[child + 2 * node] if left else g[child + 2 * node + 1]
    lf = -node - 1
    single = g[item_rows + g[7] + lf]
    if single >= 0:  # a leaf of one first move: its regions all give that move
        return single, lf
    return _leaf_hit(theta, f, g, tol, lf, leaf, items, starts, item_rows, rows, even, odd), lf


@njit(cache=True)
def _walk(theta, f, g, tol):  # pragma: no cover
    p = g[0]
    even = np.empty((p + 1) // 2)
    odd = np.empty((p + 1) // 2)
    t = np.empty(p + g[8])
    t[:p] = theta
    return _walk_leaf(_project(f, g, t, even, odd), f, g, tol, even, odd)[0]


@njit(cache=True)
def _leaf_nearest(theta, f, g, lf, even, odd):  # pragma: no cover
    """The region of leaf ``lf`` whose kept rows theta violates least (the first of equal ones;
    -1 for a leaf without regions): the bounded fallback where theta lies in no region.  theta
    lies in the leaf's cell, which implies the other rows, so this is the region it violates
    least."""
    p, n_nodes, n_leaves, n_items, n_regions = g[8], g[2], g[3], g[4], g[5]  # p: the rows' q
    leaf, items = _HEADER + 2 * n_nodes, _HEADER + 2 * n_nodes + 2 * n_leaves
    starts = items + n_items + n_regions + 1
    item_rows = starts + n_items + 1
    rows = n_nodes * (p + 1)
    best, least = -1, np.inf
    for k in range(g[leaf + 2 * lf], g[leaf + 2 * lf + 1]):
        worst = -np.inf
        for j in range(g[starts + k], g[starts + k + 1]):
            v = _slack(f, rows + g[item_rows + j] * (p + 1), theta, even, odd)
            if v > worst:
                worst = v
        if best < 0 or worst < least:
            best, least = g[items + k], worst
    return best


@njit(cache=True)
def _first_move(theta, law, r):  # pragma: no cover
    m, p1 = law.shape[1], law.shape[2]
    p = p1 - 1
    u = np.empty(m)
    for j in range(m):
        s = law[r, j, p]
        for i in range(p):
            s += law[r, j, i] * theta[i]
        u[j] = s
    return u


@njit(cache=True)
def _evaluate(theta, f, g, tol, out):  # pragma: no cover
    """:func:`evaluate_into` with its scratch allocated here."""
    p = g[0]
    half = (p + 1) // 2
    return evaluate_into(theta, f, g, tol, out, np.empty(p + g[8]), np.empty(half), np.empty(half))


@njit(cache=True)
def evaluate_into(theta, f, g, tol, out, t, even, odd):  # pragma: no cover
    """The region holding theta clamped into the box (>= 0) and its first move in ``out``; where
    no region holds it, -2 - r with ``out`` the law of r, the nearest region of the leaf the walk
    reached; -1 with ``out`` = 0 for NaN or inf.  ``f``, ``g``: a tree's flat arrays
    (``SearchTree.flat``); ``t`` (p + q entries, q = ``g[8]``, :attr:`SearchTree.q`) gets the
    clamped theta and its coordinates in the rows' span; ``even``, ``odd``: scratch of (p + 1) // 2
    entries.  Allocates nothing, so a caller in a loop can run it from buffers."""
    p, m, n_nodes, n_regions, n_rows = g[0], g[1], g[2], g[5], g[6]
    law = (n_nodes + n_rows) * (g[8] + 1)
    box = law + n_regions * m * (p + 1)
    for i in range(p):
        v = theta[i]
        if not (v - v == 0.0):  # NaN or inf
            for j in range(m):
                out[j] = 0.0
            return -1
        lo, hi = f[box + i], f[box + p + i]
        t[i] = lo if v < lo else (hi if v > hi else v)
    z = _project(f, g, t, even, odd)
    r, lf = _walk_leaf(z, f, g, tol, even, odd)
    code = r
    if r < 0:
        r = _leaf_nearest(z, f, g, lf, even, odd)
        if r < 0:  # an empty leaf: the regions tested before the walk
            r = max(_leaf_nearest(z, f, g, g[3] - 1, even, odd), 0)
        code = -2 - r
    for j in range(m):
        base = law + (r * m + j) * (p + 1)
        s = f[base + p]
        for i in range(p):
            s += f[base + i] * t[i]
        out[j] = s
    return code


BASIS_TOL = 1e-10  #: singular values below this share of the largest leave the rows' span
BASIS_FIT = 1e-12  #: the largest part of a unit row outside the span that the basis may leave


def row_basis(a: np.ndarray) -> np.ndarray | None:
    """An orthonormal basis B (q x p, q <= p / 2) of the span of the rows ``a`` (p columns), or
    None where they span more (or some row keeps more than BASIS_FIT of its norm outside).

    A law whose regions depend on theta through fewer than p combinations (the lab tracking law's
    9 750 rows span 8 of its 17 dimensions: its set-point and preview entries enter the regions
    in fixed sums) is located in z = B theta: each node and region row [a | b] becomes
    [a B' | b], of q + 1 entries instead of p + 1, and a'theta = (a B')(B theta) to round-off.
    Projecting theta costs q (p + 1) products once a call and saves p - q a row tested: on that
    law (q 8, p 17) the median call took the same time within the noise (210-250 ns against 210,
    10^6 uniform theta, C), with 27 % less data and half the worst case's flops and bytes. A
    larger q would cost more than a median call's two dozen rows save: none is taken."""
    a = np.asarray(a, dtype=float)
    p = a.shape[1]
    if a.shape[0] == 0 or p < 2:
        return None
    norms = np.linalg.norm(a, axis=1, keepdims=True)
    unit = a[norms[:, 0] > 0] / norms[norms[:, 0] > 0]
    if unit.shape[0] == 0:
        return None
    _, sv, vt = np.linalg.svd(unit, full_matrices=False)
    q = int(np.sum(sv > BASIS_TOL * sv[0]))
    if q > p // 2:  # the projection's q (p + 1) products pay for themselves only from about here
        return None
    basis = np.ascontiguousarray(vt[:q])
    residual = unit - (unit @ basis.T) @ basis
    if np.abs(residual).max(initial=0.0) > BASIS_FIT:
        return None
    return basis


def _same_first_move(first_move: np.ndarray, items: np.ndarray) -> bool:
    """Whether the regions ``items`` share one first move (rows of ``first_move``, within 1e-9
    relative): the builder's reason to stop, and the walk's to skip a leaf."""
    ref = first_move[items[0]]
    return bool(np.all(np.abs(first_move[items] - ref) <= 1e-9 * (1 + np.abs(ref))))


def _single_law_leaves(leaf_range: np.ndarray, leaf_items: np.ndarray, law: np.ndarray) -> np.ndarray:
    """Per leaf: its first region where it holds more than LEAF_SIZE regions that share one first
    move, else -1."""
    out = np.full(leaf_range.shape[0], -1, dtype=np.int64)
    flat = law.reshape(law.shape[0], -1)
    for lf, (a, b) in enumerate(np.asarray(leaf_range, dtype=np.int64)[:-1]):  # not the last leaf
        items = np.asarray(leaf_items[a:b], dtype=np.int64)
        if b - a > LEAF_SIZE and _same_first_move(flat, items):
            out[lf] = items[0]
    return out


class SearchTree:
    """Flat-array binary search tree over the regions of an ExplicitSolution."""

    def __init__(self, node_ab, child, leaf_range, leaf_items, region_ab, offsets, law, stats,
                 box: np.ndarray | None = None, item_start: np.ndarray | None = None,
                 item_rows: np.ndarray | None = None, reduced: bool = False) -> None:
        self.node_ab, self.child = node_ab, child
        self.leaf_range, self.leaf_items = leaf_range, leaf_items
        self.region_ab, self.offsets, self.law = region_ab, offsets, law
        self.stats = stats
        self._out = np.empty(law.shape[1])
        self.fallback = -1  #: the region whose law the last evaluation outside every region gave
        p = node_ab.shape[1] - 1
        self.box = np.array([[-np.inf] * p, [np.inf] * p]) if box is None else np.ascontiguousarray(box)
        if item_start is None:  # every row of every leaf item (see cells.leaf_rows for fewer)
            counts = offsets[leaf_items + 1] - offsets[leaf_items]
            item_start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
            item_rows = (np.concatenate([np.arange(offsets[r], offsets[r + 1]) for r in leaf_items])
                         if leaf_items.size else np.zeros(0)).astype(np.int64)
        if item_rows is None:
            raise ArtifactError("a search tree's leaf rows come with their starts (item_start, item_rows)")
        self.item_start: np.ndarray = item_start
        self.item_rows: np.ndarray = item_rows
        self._reduced: SearchTree | None = self if reduced else None  #: see with_leaf_rows
        #: the rows' span (q x p, :func:`row_basis`) when the node and region rows span fewer than p
        #: dimensions, else None: the kernels and the C code locate theta in z = basis theta
        self.basis = row_basis(np.vstack([node_ab[:, :p], region_ab[:, :p]]))
        q = p if self.basis is None else self.basis.shape[0]
        header = [p, law.shape[1], node_ab.shape[0], leaf_range.shape[0], leaf_items.size,
                  law.shape[0], region_ab.shape[0], item_rows.size, q]
        #: per leaf, the region that stands for all of it when the leaf holds more than LEAF_SIZE
        #: regions of one first move (the builder stops there; every region gives the same move,
        #: so the leaf is not searched), else -1
        self.leaf_single = _single_law_leaves(leaf_range, leaf_items, law)
        self._ints = np.ascontiguousarray(np.concatenate(
            [header, child.ravel(), leaf_range.ravel(), leaf_items, offsets, item_start, item_rows,
             self.leaf_single]), dtype=np.int64)
        basis_rows = (np.zeros(0) if self.basis is None
                      else np.hstack([self.basis, np.zeros((q, 1))]).ravel())
        self._reals = np.ascontiguousarray(np.concatenate(
            [self.rows_z(node_ab).ravel(), self.rows_z(region_ab).ravel(), law.ravel(), self.box.ravel(),
             basis_rows]), dtype=np.float64)

    def rows_z(self, ab: np.ndarray) -> np.ndarray:
        """Rows [a | b] (p + 1 columns) in the coordinates the kernels locate theta in:
        [a basis' | b] (q + 1 columns), or ``ab`` itself without a basis."""
        ab = np.asarray(ab, dtype=float).reshape(-1, self.box.shape[1] + 1)
        if self.basis is None:
            return ab
        p = self.box.shape[1]
        return np.hstack([ab[:, :p] @ self.basis.T, ab[:, p:]])

    @property
    def q(self) -> int:
        """The coordinates the rows are tested in (p without a basis)."""
        return self.box.shape[1] if self.basis is None else int(self.basis.shape[0])

    # --- online ------------------------------------------------------------------------
    @property
    def flat(self) -> tuple[np.ndarray, np.ndarray]:
        """(reals, ints): the flat arrays :func:`evaluate_into` walks."""
        return self._reals, self._ints

    def locate(self, theta: np.ndarray) -> int:
        return int(_walk(theta, self._reals, self._ints, TOL))

    def law_at(self, theta: np.ndarray, region: int) -> np.ndarray:
        """The first move of ``region``'s law at theta (the compiled kernel the walk uses)."""
        return _first_move(np.ascontiguousarray(theta, dtype=float), self.law, int(region))

    def evaluate(self, theta: np.ndarray) -> tuple[int, np.ndarray]:
        """(region, first m entries of U*) at theta clamped into the box (O(p)).  Where no region
        holds it: region -1 and the law of the nearest region of the leaf the walk reached
        (:attr:`fallback` says which), a bounded search (see :meth:`worst_case`); -1 with u = 0
        for NaN or inf (``fallback`` -1)."""
        r = _evaluate(theta, self._reals, self._ints, TOL, self._out)
        if r >= 0:
            return r, self._out
        self.fallback = -2 - r if r <= -2 else -1
        return -1, self._out

    # --- construction and storage -------------------------------------------------------
    def leaf_rows(self) -> tuple[np.ndarray, np.ndarray]:
        """(item_start, item_rows): leaf item k tests the region rows
        ``item_rows[item_start[k]:item_start[k + 1]]``."""
        return self.item_start, self.item_rows

    def with_leaf_rows(self) -> SearchTree:
        """This tree with each leaf testing only the region rows its cell does not imply
        (:func:`controllers.mpqp.cells.leaf_rows`): the same answers from fewer rows. Computed
        once per tree (an LP per row and leaf); ``build`` and ``load`` give reduced trees."""
        if self._reduced is None:
            self._reduced = self._with_rows(*cells.leaf_rows(self, TOL))
        return self._reduced

    def _with_rows(self, item_start: np.ndarray, item_rows: np.ndarray, row_stats: dict) -> SearchTree:
        """This tree with the reduced leaf rows ``item_start``/``item_rows`` of
        :func:`controllers.mpqp.cells.leaf_rows` (``row_stats`` its figures)."""
        stats = {**self.stats, "leaf_rows": row_stats["rows_kept"], "leaf_rows_full": row_stats["rows_full"],
                 "leaf_row_lps": row_stats["lps"]}
        return SearchTree(self.node_ab, self.child, self.leaf_range, self.leaf_items, self.region_ab,
                          self.offsets, self.law, stats, box=self.box, item_start=item_start,
                          item_rows=item_rows, reduced=True)

    @classmethod
    def from_solution(cls, sol, m: int, node_ab, child, leaf_range, leaf_items,
                      stats: dict, item_start=None, item_rows=None, reduced: bool = False) -> SearchTree:
        """A tree over ``sol`` from its node arrays; the region rows, first-move laws
        (first ``m`` entries of U*) and parameter box come from the solution."""
        law, region_ab = _flat(sol, m)
        box = np.vstack([sol.problem.theta_lb, sol.problem.theta_ub])
        return cls(node_ab, child, leaf_range, leaf_items, region_ab, sol.offsets.astype(np.int64), law,
                   stats, box=box, item_start=item_start, item_rows=item_rows, reduced=reduced)

    def save(self, path, sol) -> None:
        """The node arrays (atomically) with a verified manifest: schema, the digests of the
        problem and of the solution ``sol`` it indexes, and m (the region rows and laws are the
        solution's)."""
        artifact.write(path, SCHEMA, {k: getattr(self, k) for k in NODE_ARRAYS}, "search tree",
                       problem_sha256=sol.problem.digest, solution_sha256=sol.digest,
                       m=int(self.law.shape[1]),
                       stats={k: v for k, v in self.stats.items() if isinstance(v, (int, float))})

    @classmethod
    def load(cls, path, sol, m: int) -> SearchTree:
        """The tree saved at ``path`` for ``sol``; ArtifactError when it is unreadable, tampered
        with, or belongs to another problem or m."""
        manifest, arrays = artifact.read(path, SCHEMA, "search tree", NODE_ARRAYS)
        if manifest.get("problem_sha256") != sol.problem.digest or manifest.get("m") != m:
            raise ArtifactError(f"{path} is the search tree of another problem or first-move size")
        if manifest.get("solution_sha256") != sol.digest:  # same problem, regions in another order
            raise ArtifactError(f"{path} is the search tree of another solution of this problem")
        node_ab, child, leaf_range, leaf_items, item_start, item_rows = (arrays[k] for k in NODE_ARRAYS)
        n_nodes, p = node_ab.shape[0], sol.problem.p
        ok = (node_ab.ndim == 2 and node_ab.shape[1] == p + 1 and child.shape == (n_nodes, 2)
              and leaf_range.ndim == 2 and leaf_range.shape[1] == 2
              and np.all(child < n_nodes) and np.all(child >= -leaf_range.shape[0])
              and not np.any(child == -leaf_range.shape[0])  # the last leaf is tested before the walk
              and np.all((leaf_range >= 0) & (leaf_range <= leaf_items.size))
              and np.all((leaf_items >= 0) & (leaf_items < len(sol)))
              and _item_rows_ok(item_start, item_rows, leaf_items, sol.offsets))
        if not ok:
            raise ArtifactError(f"{path} is not a consistent search tree for this solution")
        return cls.from_solution(sol, m, node_ab, child, leaf_range, leaf_items,
                                 {**manifest.get("stats", {}), "from_cache": True},
                                 item_start=item_start, item_rows=item_rows, reduced=True)  # saved reduced

    @classmethod
    def build(cls, sol, m: int | None = None, leaf_size: int = LEAF_SIZE, seed: int = 0) -> SearchTree:
        """Build the tree for ``sol``; ``m`` first-move entries define "same law" (default all)."""
        t0 = time.perf_counter()
        m = sol.problem.n if m is None else int(m)
        builder = _Builder(sol, m, leaf_size, np.random.default_rng(seed))
        node_ab, child, leaf_range, leaf_items = builder.run()
        sizes = leaf_range[:, 1] - leaf_range[:, 0]
        stats = {"nodes": int(node_ab.shape[0]), "leaves": int(leaf_range.shape[0]),
                 "depth": _max_depth(child), "max_leaf": int(sizes.max(initial=0)), "lps": builder.lps,
                 "build_time_s": time.perf_counter() - t0}
        full = cls.from_solution(sol, m, node_ab, child, leaf_range, leaf_items, stats)
        pts, regs, leaf_of = _order_samples(full, builder)
        full = cls.from_solution(sol, m, node_ab, child, leaf_range,
                                 _by_local_hits(full, regs, leaf_of, builder.rank), stats)
        item_start, item_rows, row_stats = cells.leaf_rows(full, TOL)
        item_rows = reject_first(full, item_start, item_rows, pts, regs, leaf_of)
        stats["order_samples"] = int(pts.shape[0])
        tree = full._with_rows(item_start, item_rows, row_stats)
        tree.stats["first_regions"] = int(leaf_range[-1, 1] - leaf_range[-1, 0])
        tree.stats["build_time_s"] = time.perf_counter() - t0
        log.info("search tree: %s", tree.stats)
        return tree


class _Builder:
    """Grows the tree top-down: at each node, of the candidate hyperplanes ranked by their
    estimated split (Chebyshev balls), the one whose exact split (LPs) is the most even."""

    def __init__(self, sol, m: int, leaf_size: int, rng: np.random.Generator) -> None:
        prob = sol.problem
        self.sol, self.p, self.leaf_size, self.rng = sol, prob.p, leaf_size, rng
        law, self.region_ab = _flat(sol, m)
        self.first_move = law.reshape(len(sol), -1)
        #: the regions' span (row_basis): axis candidates lie in it, so every node row does too
        self.basis = row_basis(self.region_ab[:, :prob.p])
        eye = np.eye(prob.p)
        box_a, box_b = np.vstack([eye, -eye]), np.concatenate([prob.theta_ub, -prob.theta_lb])
        # every region's rows with the box rows after them, stacked (poly_off[i]: region i's first)
        polys = [(np.vstack([sol.A[lo:hi], box_a]), np.concatenate([sol.b[lo:hi], box_b]))
                 for lo, hi in zip(sol.offsets[:-1], sol.offsets[1:])]
        stacked = np.vstack([a for a, _ in polys]) if polys else np.zeros((0, prob.p))
        self.poly_a = np.ascontiguousarray(stacked)
        self.poly_b = np.concatenate([b for _, b in polys]) if polys else np.zeros(0)
        self.poly_off = np.concatenate([[0], np.cumsum([b.size for _, b in polys])]).astype(np.int64)
        #: uniform samples of the box and their regions (-1: in none), for the leaf rows' order;
        #: those in a region order the regions and the leaves
        self.box_samples, self.box_regions = _partition_samples(sol, rng)
        inside = self.box_regions >= 0
        self.samples, self.sample_region = self.box_samples[inside], self.box_regions[inside]
        self.hits = np.bincount(self.sample_region, minlength=len(sol)).astype(float)
        # the global order that breaks a leaf's ties (see _leaf): most samples first, then the
        # largest ball, then the index
        self.rank = np.empty(len(sol), dtype=np.int64)
        self.rank[np.lexsort((np.arange(len(sol)), -sol.radius, -self.hits))] = np.arange(len(sol))
        self.lps = 0
        self.nodes: list[np.ndarray] = []
        self.children: list[list[int]] = []
        self.leaves: list[np.ndarray] = []

    def run(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(node_ab, child, leaf_range, leaf_items) of the whole tree."""
        p = self.p
        first = self._first_regions()
        rest = np.setdiff1d(np.arange(len(self.sol)), first)
        outside = ~np.isin(self.sample_region, first)  # the samples the walk still sees
        root = self._grow(rest, np.nonzero(outside)[0])
        if root < 0:  # the whole partition is one leaf: a node that always goes left
            self.nodes.append(np.concatenate([np.zeros(p), [1.0]]))
            self.children.append([root, root])
        self.leaves.append(first)  # the last leaf: tested before the walk, reached by no node
        node_ab = np.array(self.nodes, dtype=float).reshape(-1, p + 1)
        child = np.array(self.children, dtype=np.int64).reshape(-1, 2)
        leaf_items = np.concatenate(self.leaves).astype(np.int64) if self.leaves else np.zeros(0, np.int64)
        sizes = np.array([len(x) for x in self.leaves], dtype=np.int64)
        ends = np.cumsum(sizes)
        leaf_range = np.stack([ends - sizes, ends], axis=1).astype(np.int64).reshape(-1, 2)
        return node_ab, child, leaf_range, leaf_items

    def _first_regions(self) -> np.ndarray:
        """The regions a query tests before the walk, in order: each that holds at least
        FIRST_SHARE of the samples (the tracking law has two with 29 % each). A query in one
        of them is answered after its rows alone; any other leaves it after one or two (its
        rows are ordered by how many samples they reject, see :func:`reject_first`), and the tree
        is built over the remaining regions. Only for partitions larger than a leaf."""
        if len(self.sol) <= self.leaf_size or self.sample_region.size == 0:
            return np.zeros(0, dtype=np.int64)
        share = self.hits / self.sample_region.size
        order = np.argsort(-share, kind="stable")
        return order[share[order] >= FIRST_SHARE][:MAX_FIRST].astype(np.int64)

    def _leaf(self, items: np.ndarray, sidx: np.ndarray) -> int:
        """A leaf testing ``items`` in the order a query in its cell most likely needs: the
        regions that hold most of the cell's samples ``sidx`` first, then by the global order
        (the C code and Python walk the same tree, so any fixed order gives both one answer)."""
        local = np.bincount(self.sample_region[sidx], minlength=len(self.sol))[items]
        self.leaves.append(items[np.lexsort((self.rank[items], -local))])
        return -len(self.leaves)

    def _same_law(self, items: np.ndarray) -> bool:
        return _same_first_move(self.first_move, items)

    def _sides(self, items: np.ndarray, cell: np.ndarray, points: np.ndarray, a: np.ndarray,
               b: float, limit: int) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """(sides, left points, right points): per region of ``items``, -1 it lies in a'x <= b
        within the node's ``cell`` (rows [a | b] of a'x <= b), +1 in a'x >= b, 0 the hyperplane
        cuts it there (exact LPs from ``points``, see :func:`_sides`); None once ``limit``
        regions lie on one side (the LPs of the others are not solved)."""
        p = self.p
        sides, left, right, lps, complete = _sides(
            self.poly_a, self.poly_b, self.poly_off, np.ascontiguousarray(cell[:, :p]),
            np.ascontiguousarray(cell[:, p]), np.ascontiguousarray(points), items.astype(np.int64),
            np.ascontiguousarray(a, dtype=np.float64), float(b), int(limit))
        self.lps += int(lps)
        return (sides, left, right) if complete else None

    def _ranked_candidates(self, items: np.ndarray, points: np.ndarray) -> list[np.ndarray]:
        """EXACT_FACETS facet hyperplanes of sampled regions, best estimated balance first, then
        EXACT_AXES coordinate hyperplanes through the median of the regions' points in the cell:
        any hyperplane is correct (the regions it cuts go to both sides), and these split
        clusters of thin regions that every facet cuts."""
        sol, p = self.sol, self.p
        picks = self.rng.choice(items, size=min(items.size, 8), replace=False)
        cand = np.vstack([self.region_ab[sol.offsets[i]:sol.offsets[i + 1]] for i in picks])
        if cand.shape[0] > N_CANDIDATES:
            cand = cand[self.rng.choice(cand.shape[0], N_CANDIDATES, replace=False)]
        dirs = np.eye(p) if self.basis is None else self.basis  # the rows' span: the others split nothing
        axes = np.hstack([dirs, np.median(points @ dirs.T, axis=0)[:, None]])
        return ([cand[k] for k in self._by_balance(items, points, cand)[:EXACT_FACETS]]
                + [axes[k] for k in self._by_balance(items, points, axes)[:EXACT_AXES]])

    def _by_balance(self, items: np.ndarray, points: np.ndarray, cand: np.ndarray) -> np.ndarray:
        """Candidates ordered by their estimated split: the signed distance to each candidate of a
        ball of the region's Chebyshev radius around its point in the cell (a ball the hyperplane
        crosses is counted on both sides)."""
        p = self.p
        score = points @ cand[:, :p].T - cand[:, p]  # (regions x candidates)
        rad = self.sol.radius[items][:, None]
        cut = (np.abs(score) <= rad).sum(axis=0)
        left = (score < -rad).sum(axis=0)
        balance = np.maximum(left, items.size - left - cut) + cut
        return np.argsort(balance, kind="stable")

    def _grow(self, items: np.ndarray, sidx: np.ndarray) -> int:
        """The tree over ``items`` (``sidx``: the samples that reach it): the root's index, or a
        leaf's code (< 0) where it is one leaf. Grown largest node first (ties: the one more
        samples reach), each node split by :meth:`_split`, until the nodes number MAX_NODES: the
        pending ones become leaves then. Without the cap a law whose regions no hyperplane
        separates well grows a tree as large as its build is slow (the paper's tracking law, 6 147
        regions: over 14 000 nodes after 340 s and still growing; 7 171 nodes took 372 s)."""
        p = self.p
        root = 0
        # (priority..., sequence, items, samples, depth, cell, points, parent node, side)
        heap = [(-items.size, -sidx.size, 0, items, sidx, 0, np.zeros((0, p + 1)), self.sol.center[items],
                 -1, 0)]
        seq = 1
        while heap:
            _, _, _, items, sidx, depth, cell, points, parent, side = heapq.heappop(heap)
            split = None
            if (items.size > self.leaf_size and depth < MAX_DEPTH and len(self.nodes) < MAX_NODES
                    and not self._same_law(items)):
                split = self._split(items, cell, points)
            if split is None:
                ref = self._leaf(items, sidx)
            else:
                a_b, sides, lp, rp = split
                ref = len(self.nodes)
                self.nodes.append(a_b)
                self.children.append([0, 0])
                left = self.samples[sidx] @ a_b[:p] - a_b[p] <= 0  # the walk's turn, near enough
                for k, (mask, pts, turn, row) in enumerate(((sides <= 0, lp, left, a_b),
                                                            (sides >= 0, rp, ~left, -a_b))):
                    heapq.heappush(heap, (-int(mask.sum()), -int(turn.sum()), seq, items[mask], sidx[turn],
                                          depth + 1, np.vstack([cell, row]), pts[mask], ref, k))
                    seq += 1
            if parent < 0:
                root = ref
            else:
                self.children[parent][side] = ref
        return root

    def _split(self, items: np.ndarray, cell: np.ndarray, points: np.ndarray):
        """(hyperplane, sides, left points, right points) of the best candidate split of
        ``items`` in ``cell`` (rows [a | b] of a'x <= b; ``points[k]`` strictly inside region
        ``items[k]`` and the cell), or None where none leaves at most SPLIT_SHARE on one side."""
        best = self._best_of(items, cell, points, self._ranked_candidates(items, points), None)
        if best is None or best[0] > SPLIT_SHARE * items.size:
            # a cluster the usual candidates do not split: the best estimated of all its regions' facets
            cand = np.vstack([self.region_ab[self.sol.offsets[i]:self.sol.offsets[i + 1]] for i in items])
            wide = [cand[k] for k in self._by_balance(items, points, cand)[:WIDE_EXACT]]
            best = self._best_of(items, cell, points, wide, best)
        if best is None or best[0] > SPLIT_SHARE * items.size:
            return None
        return best[1:]

    def _best_of(self, items: np.ndarray, cell: np.ndarray, points: np.ndarray, candidates, best):
        """``best`` or the first of ``candidates`` whose exact split leaves fewer regions on its
        larger side: (regions on the larger side, hyperplane, sides, left points, right points)."""
        p = self.p
        for a_b in candidates:
            # a split with as many regions on one side as the best's larger side cannot win: its
            # LPs stop there (the same tree; on the lab tracking law 1.89 M LPs instead of 2.06 M)
            exact = self._sides(items, cell, points, a_b[:p], float(a_b[p]),
                                items.size + 1 if best is None else best[0])
            if exact is None:
                continue
            sides, lp, rp = exact
            size = max(int((sides <= 0).sum()), int((sides >= 0).sum()))
            if best is None or size < best[0]:
                best = (size, a_b, sides, lp, rp)
        return best


def reject_first(tree, item_start: np.ndarray, item_rows: np.ndarray, samples: np.ndarray,
                 sample_region: np.ndarray, sample_leaf: np.ndarray | None = None) -> np.ndarray:
    """``item_rows`` (leaf rows of ``tree``'s items) with each leaf item's rows ordered by how
    many of the samples that reach its leaf, outside its region, they reject, most first (ties in
    the region's order), so a query in another region of the leaf leaves it after a row or two.
    ``samples``: uniform in the box, ``sample_region`` their regions (-1: in none; a query there
    tests every region of its leaf, so those samples count too).
    The samples that reach the last leaf (tested before the walk) are all of them; those that
    reach any other leaf are the ones outside the last leaf's regions, walked down the nodes. A
    region holds theta only when every row passes: the order changes no answer. ``sample_leaf``:
    the leaf each sample's walk reaches, where the caller has it."""
    rows = np.asarray(item_rows, dtype=np.int64)
    p = tree.region_ab.shape[1] - 1
    lr = np.asarray(tree.leaf_range, dtype=np.int64)
    items = np.asarray(tree.leaf_items, dtype=np.int64)
    starts = np.asarray(item_start, dtype=np.int64)
    n_leaves = lr.shape[0]
    first = items[lr[-1, 0]:lr[-1, 1]]
    walked = np.nonzero(~np.isin(sample_region, first))[0]
    leaf_of = (_walk_leaves(tree, samples[walked]) if sample_leaf is None
               else np.asarray(sample_leaf, dtype=np.int64)[walked])
    order = np.argsort(leaf_of, kind="stable")
    bounds = np.searchsorted(leaf_of[order], np.arange(n_leaves + 1))
    rejects = np.zeros(rows.size, dtype=np.int64)
    for lf in range(n_leaves):
        sidx = np.arange(len(samples)) if lf == n_leaves - 1 else walked[order[bounds[lf]:bounds[lf + 1]]]
        a, b = starts[lr[lf, 0]], starts[lr[lf, 1]]
        if sidx.size == 0 or b == a:
            continue
        # a sample in a region satisfies that region's rows: counting every sample of the leaf
        # counts, for each item, the samples outside its region
        ab = tree.region_ab[rows[a:b]]
        step = max(1, 4_000_000 // (b - a))  # samples a block (the last leaf sees all of them)
        for c in range(0, sidx.size, step):
            pts = samples[sidx[c:c + step]]
            rejects[a:b] += (pts @ ab[:, :p].T - ab[:, p] > TOL).sum(axis=0)
    owner = np.repeat(np.arange(starts.size - 1), np.diff(starts))
    return rows[np.lexsort((np.arange(rows.size), -rejects, owner))]


def _order_samples(tree, builder) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(points, their regions, their walks' leaves) that order the leaves of ``tree``: uniform in
    the box, from the builder's stream after its own SAMPLES, ORDER_PER_REGION a region (at most
    ORDER_SAMPLES, at least SAMPLES), each located by the tree (the regions tested before the walk,
    then its leaf's; -1 in none). The builder's 50 000 left a leaf of the lab tracking law about 18
    points to order its ~57 regions by; with 1 000 000 (the same tree) the rows a query tests fell
    from 60 to 48 at the p99, 92 to 79 at the p99.9 and 181 to 157 at most (10^6 other uniform
    points), for about 17 s more of its build."""
    sol = builder.sol
    prob = sol.problem
    n = max(SAMPLES, min(ORDER_SAMPLES, ORDER_PER_REGION * len(sol)))
    if builder.box_samples.shape[0] == 0 or n <= SAMPLES:
        pts, regs = builder.box_samples, builder.box_regions
        return pts, regs, _walk_leaves(tree, pts)
    pts = np.ascontiguousarray(builder.rng.uniform(prob.theta_lb, prob.theta_ub, size=(n, prob.p)))
    lr = np.ascontiguousarray(tree.leaf_range, dtype=np.int64)
    items = np.ascontiguousarray(tree.leaf_items, dtype=np.int64)
    leaf_of = _walk_leaves(tree, pts)
    ab = np.ascontiguousarray(np.hstack([sol.A, sol.b[:, None]]))
    return pts, _leaf_hits(pts, leaf_of, lr, items, ab, sol.offsets.astype(np.int64), TOL), leaf_of


def _walk_leaves(tree, pts: np.ndarray) -> np.ndarray:
    """The leaf each of ``pts`` reaches down ``tree``'s nodes (:func:`_sample_leaves`)."""
    return _sample_leaves(np.ascontiguousarray(pts), np.ascontiguousarray(tree.node_ab),
                          np.ascontiguousarray(tree.child, dtype=np.int64))


def _by_local_hits(tree, regs: np.ndarray, leaf_of: np.ndarray, rank: np.ndarray) -> np.ndarray:
    """``tree.leaf_items`` with each walked leaf's regions ordered by how many of the samples that
    reach it (``leaf_of``, their walks' leaves) they hold (``regs``), most first, ties in the global
    ``rank``; the last leaf (the regions tested before the walk) keeps its order."""
    lr = np.asarray(tree.leaf_range, dtype=np.int64)
    items = np.array(tree.leaf_items, dtype=np.int64, copy=True)
    first = items[lr[-1, 0]:lr[-1, 1]]
    walked = ~np.isin(regs, first)
    n_regions = int(rank.size) + 1  # a sample in no region counts as region -1
    # (leaf, region) pairs as one key; a sentinel past every key keeps the lookups in range
    keys, counts = np.unique(leaf_of[walked] * n_regions + regs[walked] + 1, return_counts=True)
    keys, counts = np.append(keys, np.iinfo(np.int64).max), np.append(counts, 0)
    for lf in range(lr.shape[0] - 1):
        own = items[lr[lf, 0]:lr[lf, 1]]
        want = lf * n_regions + own + 1
        at = np.searchsorted(keys, want)
        local = np.where(keys[at] == want, counts[at], 0)
        items[lr[lf, 0]:lr[lf, 1]] = own[np.lexsort((rank[own], -local))]
    return items


@njit(cache=True)
def _leaf_hits(pts, leaf_of, leaf_range, leaf_items, ab, offsets, tol):  # pragma: no cover - compiled
    """Per point, the first region of the last leaf (tested before the walk), else of the leaf
    ``leaf_of`` its walk reaches, whose rows it satisfies within tol; -1 in none."""
    n = pts.shape[0]
    out = np.full(n, -1, dtype=np.int64)
    last = leaf_range.shape[0] - 1
    for k in range(n):
        for lf in (last, leaf_of[k]):
            for it in range(leaf_range[lf, 0], leaf_range[lf, 1]):
                if _holds(ab, offsets, leaf_items[it], pts[k], tol):
                    out[k] = leaf_items[it]
                    break
            if out[k] >= 0:
                break
    return out


@njit(cache=True)
def _sample_leaves(pts, node_ab, child):  # pragma: no cover - compiled
    """The leaf each point's walk down the nodes reaches (the walk's own test, :func:`_slack`)."""
    n, p = pts.shape
    flat = node_ab.ravel()
    even = np.empty((p + 1) // 2)
    odd = np.empty((p + 1) // 2)
    out = np.empty(n, dtype=np.int64)
    for k in range(n):
        node = 0
        while node >= 0:
            left = _slack(flat, node * (p + 1), pts[k], even, odd) <= 0.0
            node = child[node, 0] if left else child[node, 1]
        out[k] = -node - 1
    return out


def _partition_samples(sol, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(points, their regions): SAMPLES points drawn uniformly from the box and the region of
    each (the first one, as the sequential search finds it; -1 outside every region)."""
    prob = sol.problem
    if len(sol) == 0 or not np.all(np.isfinite(prob.theta_lb) & np.isfinite(prob.theta_ub)):
        return np.zeros((0, prob.p)), np.zeros(0, dtype=np.int64)
    pts = rng.uniform(prob.theta_lb, prob.theta_ub, size=(SAMPLES, prob.p))
    ab = np.ascontiguousarray(np.hstack([sol.A, sol.b[:, None]]))
    hits = _sequential_hits(pts, ab, sol.offsets.astype(np.int64), TOL)
    return np.ascontiguousarray(pts), hits


@njit(cache=True)
def _sequential_hits(pts, ab, offsets, tol):  # pragma: no cover - compiled
    """Per point, the first region whose rows it satisfies within tol, or -1."""
    n = pts.shape[0]
    out = np.full(n, -1, dtype=np.int64)
    for k in range(n):
        for r in range(offsets.shape[0] - 1):
            if _holds(ab, offsets, r, pts[k], tol):
                out[k] = r
                break
    return out


@njit(cache=True, inline="always")
def _holds(ab, offsets, r, x, tol):  # pragma: no cover - compiled
    """Whether x satisfies every row [a | b] of region r within tol (-b + a'x summed in order)."""
    p = x.shape[0]
    for row in range(offsets[r], offsets[r + 1]):
        s = -ab[row, p]
        for i in range(p):
            s += ab[row, i] * x[i]
        if s > tol:
            return False
    return True


@njit(cache=True)
def _interior_toward(x, y, a, target):  # pragma: no cover - compiled
    """The point of the segment from x (strictly inside a convex set) to y (in its closure) where
    a'z reaches ``target`` (x itself where a'x is at the target or beyond it, seen from y):
    strictly inside too."""
    ax, ay = a @ x, a @ y
    s = 0.0 if ay == ax else (target - ax) / (ay - ax)
    if s <= 0.0:
        return x.copy()
    return x + min(s, 1.0) * (y - x)


@njit(cache=True)
def _sides(poly_a, poly_b, poly_off, cell_a, cell_b, points, items, a, b, limit):  # pragma: no cover
    """(sides, left points, right points, LPs solved, complete): per region of ``items``, -1 when max a'x
    over the region *within the node's cell* (the box and ``cell_a x <= cell_b``, the turns on the
    way down) is <= b + TOL, +1 when the min is >= b - TOL, else 0 (cut). ``points[k]`` lies
    strictly inside region ``items[k]`` and the cell; the LPs start there. A region cut outside
    the cell only goes to one side, so a deep node carries fewer regions than when the whole
    region decided. For each side a region goes to, a point strictly inside it and that side's
    cell: the region's point where it lies there, else the point of the segment to the LP's
    extreme point halfway past the hyperplane. Where the start point decides one side by more
    than TOL (the LP from it would stop at its first step), a cut costs one LP, not two. Stops
    (complete False) once ``limit`` regions lie on one side: the split can no longer beat the
    best one found, which has fewer on its larger side."""
    n, p = items.size, a.size
    nc = cell_a.shape[0]
    sides = np.zeros(n, dtype=np.int64)
    left_pts = points.copy()
    right_pts = points.copy()
    neg = -a
    lps = 0
    n_left = n_right = 0
    for k in range(n):
        if k > 0:  # the regions before k are decided
            n_left += sides[k - 1] <= 0
            n_right += sides[k - 1] >= 0
            if n_left >= limit or n_right >= limit:
                return sides, left_pts, right_pts, lps, False
        i = items[k]
        nr = poly_off[i + 1] - poly_off[i]
        rows = np.empty((nr + nc, p))
        rhs = np.empty(nr + nc)
        rows[:nr] = poly_a[poly_off[i]:poly_off[i + 1]]
        rhs[:nr] = poly_b[poly_off[i]:poly_off[i + 1]]
        rows[nr:] = cell_a
        rhs[nr:] = cell_b
        x = points[k]
        at = a @ x
        if at <= b + TOL:  # may lie below: max a'x
            lps += 1
            st, y = dense_lp.lp_max(rows, rhs, a, x, 500, b + TOL)
            if st == dense_lp.OPTIMAL and a @ y <= b + TOL:
                sides[k] = -1
                if at >= b:  # the point is on the hyperplane's far side within TOL: one inside
                    lps += 1
                    st2, y2 = dense_lp.lp_max(rows, rhs, neg, x, 500, -b + TOL)
                    if st2 == dense_lp.OPTIMAL and a @ y2 < b:
                        left_pts[k] = _interior_toward(x, y2, a, 0.5 * (b + a @ y2))
                continue
            if st == dense_lp.OPTIMAL:
                right_pts[k] = _interior_toward(x, y, a, 0.5 * (b + a @ y))
        if at >= b - TOL:  # may lie above: min a'x
            lps += 1
            st, y = dense_lp.lp_max(rows, rhs, neg, x, 500, -b + TOL)
            if st == dense_lp.OPTIMAL and a @ y >= b - TOL:
                sides[k] = 1  # its point stays (within TOL of the hyperplane where no LP moved it)
                continue
            if st == dense_lp.OPTIMAL:
                left_pts[k] = _interior_toward(x, y, a, 0.5 * (b + a @ y))
    return sides, left_pts, right_pts, lps, True


def _flat(sol, m: int) -> tuple[np.ndarray, np.ndarray]:
    """(first-move laws [F_i | g_i] (regions x m x p+1), region rows [A | b]) as contiguous arrays."""
    law = np.ascontiguousarray(np.concatenate([sol.F[:, :m, :], sol.g[:, :m, None]], axis=2))
    return law, np.ascontiguousarray(np.hstack([sol.A, sol.b[:, None]]))


def _item_rows_ok(item_start, item_rows, leaf_items, offsets) -> bool:
    """Leaf item k's rows are rows of its own region."""
    if item_start.shape != (leaf_items.size + 1,) or item_start[0] != 0 or item_start[-1] != item_rows.size:
        return False
    if np.any(np.diff(item_start) < 0):
        return False
    owner = np.repeat(leaf_items, np.diff(item_start))
    return bool(np.all((item_rows >= offsets[owner]) & (item_rows < offsets[owner + 1])))


def _max_depth(child: np.ndarray) -> int:
    best, stack = 0, [(0, 1)]
    while stack:
        node, d = stack.pop()
        best = max(best, d)
        for c in child[node]:
            if c >= 0:
                stack.append((int(c), d + 1))
    return best
