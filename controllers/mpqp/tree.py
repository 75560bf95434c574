"""Fast point location: a binary search tree over region hyperplanes (Tondel, Johansen &
Bemporad 2003), stored as flat arrays and walked by a numba kernel.

Each internal node holds a hyperplane a'theta = b taken from the facets of its
regions; a region goes to the left child if it lies in a'theta <= b, to the right
if in a'theta >= b, to both if the hyperplane cuts it (decided exactly by LPs
from the region's interior point).  The hyperplane of a node is the candidate
that splits its regions' interior points most evenly.  A node becomes a leaf when
its regions share one first-move law or are few; at a leaf the point is checked
against each region's half-spaces, so ``locate`` returns the same regions as
the sequential search (and -1 outside them).
"""

from __future__ import annotations

import logging
import time

import numpy as np
from numba import njit

from controllers.mpqp import dense_lp

log = logging.getLogger(__name__)

LEAF_SIZE = 12
N_CANDIDATES = 24
MAX_DEPTH = 64
TOL = 1e-9


@njit(cache=True)
def _walk(theta, node_ab, child, leaf_range, leaf_items, region_ab, offsets, tol):  # pragma: no cover
    p = theta.shape[0]
    node = 0
    while node >= 0:
        s = -node_ab[node, p]
        for i in range(p):
            s += node_ab[node, i] * theta[i]
        node = child[node, 0] if s <= 0.0 else child[node, 1]
    leaf = -node - 1
    for k in range(leaf_range[leaf, 0], leaf_range[leaf, 1]):
        r = leaf_items[k]
        inside = True
        for row in range(offsets[r], offsets[r + 1]):
            s = -region_ab[row, p]
            for i in range(p):
                s += region_ab[row, i] * theta[i]
            if s > tol:
                inside = False
                break
        if inside:
            return r
    return -1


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
def _evaluate(theta, node_ab, child, leaf_range, leaf_items, region_ab, offsets, tol, law,
              out, box):  # pragma: no cover
    for i in range(theta.shape[0]):
        if not (box[0, i] - 1e-12 <= theta[i] <= box[1, i] + 1e-12):  # also False for NaN
            return -2
    r = _walk(theta, node_ab, child, leaf_range, leaf_items, region_ab, offsets, tol)
    if r >= 0:
        u = _first_move(theta, law, r)
        for j in range(u.shape[0]):
            out[j] = u[j]
    return r


class SearchTree:
    """Flat-array binary search tree over the regions of an ExplicitSolution."""

    def __init__(self, node_ab, child, leaf_range, leaf_items, region_ab, offsets, law, stats,
                 box: np.ndarray | None = None) -> None:
        self.node_ab, self.child = node_ab, child
        self.leaf_range, self.leaf_items = leaf_range, leaf_items
        self.region_ab, self.offsets, self.law = region_ab, offsets, law
        self.stats = stats
        self._out = np.empty(law.shape[1])
        p = node_ab.shape[1] - 1
        self.box = np.array([[-np.inf] * p, [np.inf] * p]) if box is None else np.ascontiguousarray(box)

    # --- online ------------------------------------------------------------------------
    def locate(self, theta: np.ndarray) -> int:
        return int(_walk(theta, self.node_ab, self.child, self.leaf_range, self.leaf_items,
                         self.region_ab, self.offsets, TOL))

    def evaluate(self, theta: np.ndarray) -> tuple[int, np.ndarray]:
        """(region, first m entries of U*) at theta; region -1 in no region, -2 outside the box
        (u is then stale)."""
        r = _evaluate(theta, self.node_ab, self.child, self.leaf_range, self.leaf_items,
                      self.region_ab, self.offsets, TOL, self.law, self._out, self.box)
        return r, self._out

    # --- construction and storage -------------------------------------------------------
    @classmethod
    def from_solution(cls, sol, m: int, node_ab, child, leaf_range, leaf_items,
                      stats: dict) -> SearchTree:
        """A tree over ``sol`` from its node arrays; the region rows, first-move laws
        (first ``m`` entries of U*) and parameter box come from the solution."""
        law, region_ab = _flat(sol, m)
        box = np.vstack([sol.problem.theta_lb, sol.problem.theta_ub])
        return cls(node_ab, child, leaf_range, leaf_items, region_ab, sol.offsets.astype(np.int64), law,
                   stats, box=box)

    def save(self, path, problem_sha256: str) -> None:
        """The node arrays, tagged with the problem's digest and m (the rest is the solution's)."""
        np.savez_compressed(path, problem_sha256=np.array(problem_sha256), m=np.array(self.law.shape[1]),
                            node_ab=self.node_ab, child=self.child, leaf_range=self.leaf_range,
                            leaf_items=self.leaf_items)

    @classmethod
    def load(cls, path, sol, m: int) -> SearchTree | None:
        """The tree saved at ``path`` for ``sol``, or None when it belongs to another problem or m."""
        with np.load(path, allow_pickle=False) as z:
            if str(z["problem_sha256"]) != sol.problem.digest or int(z["m"]) != m:
                return None
            return cls.from_solution(sol, m, z["node_ab"], z["child"], z["leaf_range"], z["leaf_items"],
                                     {"from_cache": True})

    @classmethod
    def build(cls, sol, m: int | None = None, leaf_size: int = LEAF_SIZE, seed: int = 0) -> SearchTree:
        """Build the tree for ``sol``; ``m`` first-move entries define "same law" (default all)."""
        t0 = time.perf_counter()
        prob = sol.problem
        p = prob.p
        m = prob.n if m is None else int(m)
        law, region_ab = _flat(sol, m)
        rng = np.random.default_rng(seed)
        eye = np.eye(p)
        box_a = np.vstack([eye, -eye])
        box_b = np.concatenate([prob.theta_ub, -prob.theta_lb])
        polys = []
        for i in range(len(sol)):
            lo, hi = sol.offsets[i], sol.offsets[i + 1]
            polys.append((np.vstack([sol.A[lo:hi], box_a]), np.concatenate([sol.b[lo:hi], box_b])))
        centers = sol.center
        radii = sol.radius
        lp_count = [0]

        def side(i: int, a: np.ndarray, b: float) -> int:
            """-1: region i in a'x <= b; +1: in a'x >= b; 0: cut."""
            rows, rhs = polys[i]
            lp_count[0] += 1
            st, x = dense_lp.maximize(rows, rhs, a, centers[i], stop_above=b + TOL)
            above = st != dense_lp.OPTIMAL or a @ x > b + TOL
            if not above:
                return -1
            lp_count[0] += 1
            st, x = dense_lp.maximize(rows, rhs, -a, centers[i], stop_above=-b + TOL)
            below = st != dense_lp.OPTIMAL or a @ x < b - TOL
            if not below:
                return 1
            return 0

        first_move = law.reshape(len(sol), -1)
        nodes_ab: list[np.ndarray] = []
        children: list[list[int]] = []
        leaves: list[np.ndarray] = []

        def make_leaf(items: np.ndarray) -> int:
            leaves.append(items)
            return -len(leaves)

        def same_law(items: np.ndarray) -> bool:
            ref = first_move[items[0]]
            return bool(np.all(np.abs(first_move[items] - ref) <= 1e-9 * (1 + np.abs(ref))))

        def grow(items: np.ndarray, depth: int) -> int:
            if items.size <= leaf_size or depth >= MAX_DEPTH or same_law(items):
                return make_leaf(items)
            picks = rng.choice(items, size=min(items.size, 8), replace=False)
            cand = np.vstack([region_ab[sol.offsets[i]:sol.offsets[i + 1]] for i in picks])
            if cand.shape[0] > N_CANDIDATES:
                cand = cand[rng.choice(cand.shape[0], N_CANDIDATES, replace=False)]
            # signed distance of each region's Chebyshev ball to each candidate: a ball that
            # crosses the hyperplane proves a cut, so the estimate counts it on both sides
            score = centers[items] @ cand[:, :p].T - cand[:, p]  # (regions x candidates)
            rad = radii[items][:, None]
            cut = (np.abs(score) <= rad).sum(axis=0)
            left = (score < -rad).sum(axis=0)
            right = items.size - left - cut
            balance = np.maximum(left, right) + cut
            for k in np.argsort(balance, kind="stable")[:3]:
                a_b = cand[int(k)]
                sides = np.array([side(int(i), a_b[:p], float(a_b[p])) for i in items])
                li, ri = items[sides <= 0], items[sides >= 0]
                if max(li.size, ri.size) <= 0.9 * items.size:
                    break
            else:
                return make_leaf(items)  # no hyperplane tried splits well enough
            idx = len(nodes_ab)
            nodes_ab.append(a_b)
            children.append([0, 0])
            children[idx][0] = grow(li, depth + 1)
            children[idx][1] = grow(ri, depth + 1)
            return idx

        root_items = np.arange(len(sol))
        if len(sol) == 0:
            root = make_leaf(root_items)
        else:
            root = grow(root_items, 0)
        if root < 0:  # the whole partition is one leaf: a node that always goes left
            nodes_ab.append(np.concatenate([np.zeros(p), [1.0]]))
            children.append([root, root])
        node_ab = np.array(nodes_ab, dtype=float).reshape(-1, p + 1)
        child = np.array(children, dtype=np.int64).reshape(-1, 2)
        leaf_items = np.concatenate(leaves).astype(np.int64) if leaves else np.zeros(0, np.int64)
        sizes = np.array([len(x) for x in leaves], dtype=np.int64)
        ends = np.cumsum(sizes)
        leaf_range = np.stack([ends - sizes, ends], axis=1).astype(np.int64)
        depth = _max_depth(child)
        stats = {"nodes": int(node_ab.shape[0]), "leaves": len(leaves), "depth": depth,
                 "max_leaf": int(sizes.max(initial=0)), "lps": lp_count[0],
                 "build_time_s": time.perf_counter() - t0}
        log.info("search tree: %s", stats)
        return cls.from_solution(sol, m, node_ab, child, leaf_range, leaf_items, stats)


def _flat(sol, m: int) -> tuple[np.ndarray, np.ndarray]:
    """(first-move laws [F_i | g_i] (regions x m x p+1), region rows [A | b]) as contiguous arrays."""
    law = np.ascontiguousarray(np.concatenate([sol.F[:, :m, :], sol.g[:, :m, None]], axis=2))
    return law, np.ascontiguousarray(np.hstack([sol.A, sol.b[:, None]]))


def _max_depth(child: np.ndarray) -> int:
    best, stack = 0, [(0, 1)]
    while stack:
        node, d = stack.pop()
        best = max(best, d)
        for c in child[node]:
            if c >= 0:
                stack.append((int(c), d + 1))
    return best
