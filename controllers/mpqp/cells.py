"""Which of a region's rows a search tree's leaf still has to test.

A point that reaches a leaf lies in the leaf's *cell*: the box and the half-spaces of the
nodes on the way down. A region row that no point of the cell can violate by more than the
tolerance is implied there, and the leaf need not test it. Dropping implied rows leaves every
answer unchanged: the leaf's test of region i accepts theta exactly when the full test does.

The test of row j of region i at a leaf is an LP: the largest a_j'theta over the cell. If it
is at most b_j + tol / 2 (``tol`` the tolerance the leaf tests rows with), every point that
reaches the leaf satisfies row j within tol, with tol / 2 to spare for round-off, so the row
is dropped. Before the LP, the row is checked at a few points of the cell (its centre and where
the last LPs stopped, beyond their rows): a row one of them violates by more than tol / 2 stays
without an LP, which an exact LP would decide alike. The cell alone decides (not the region's
other rows): each row stands or goes by itself, so two rows that imply each other are never
both dropped. (Taking the region's other rows into the LP, relaxed by tol, dropped fewer rows
on the tracking law: 352 792 kept against 343 047, at three times the cost.)
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from controllers.mpqp.dense_lp import OPTIMAL, chebyshev_ball, lp_max

#: points of a leaf's cell kept to settle rows without an LP: a row that one of them violates
#: is not implied by the cell (the cell's centre, then the points where the last LPs stopped)
WITNESSES = 16


def leaf_cells(node_ab: np.ndarray, child: np.ndarray, n_leaves: int) -> list[np.ndarray]:
    """Per leaf, its cell's node rows [a | b] in the form a'theta <= b (a right turn negated)."""
    cells: list[np.ndarray | None] = [None] * n_leaves
    p1 = node_ab.shape[1]
    stack = [(0, np.zeros((0, p1)))] if node_ab.shape[0] else []
    while stack:
        node, rows = stack.pop()
        for side, sign in ((0, 1.0), (1, -1.0)):
            nxt = int(child[node, side])
            path = np.vstack([rows, sign * node_ab[node]])
            if nxt < 0:
                cells[-nxt - 1] = path
            else:
                stack.append((nxt, path))
    return [np.zeros((0, p1)) if c is None else c for c in cells]


def leaf_rows(tree, tol: float) -> tuple[np.ndarray, np.ndarray, dict]:
    """(item_start, item_rows, stats): the rows leaf item k (``tree.leaf_items[k]``) tests are
    ``item_rows[item_start[k]:item_start[k + 1]]``, indices into ``tree.region_ab``, in the
    region's own order. ``tol`` is the tolerance of the leaf's row test. The leaves are shared
    among the cores (numba threads); the result does not depend on how."""
    box = np.asarray(tree.box, dtype=np.float64)
    n_leaves = tree.leaf_range.shape[0]
    cells = leaf_cells(tree.node_ab, tree.child, n_leaves)
    p1 = tree.region_ab.shape[1]
    cell_start = np.concatenate([[0], np.cumsum([c.shape[0] for c in cells])]).astype(np.int64)
    cell_rows = np.ascontiguousarray(np.vstack(cells) if cells else np.zeros((0, p1)))
    items = np.asarray(tree.leaf_items, dtype=np.int64)
    offsets = np.asarray(tree.offsets, dtype=np.int64)
    counts = offsets[items + 1] - offsets[items]
    row_start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)  # per item, in the mask
    leaf_range = np.asarray(tree.leaf_range, dtype=np.int64)
    keep, lps = _all_leaves(cell_rows, cell_start, box[0], box[1], np.ascontiguousarray(tree.region_ab),
                            offsets, items, leaf_range, row_start, float(tol))
    rows = (np.concatenate([np.arange(offsets[r], offsets[r + 1]) for r in items]) if items.size
            else np.zeros(0, dtype=np.int64))
    item_rows = rows[keep].astype(np.int64)
    kept_counts = np.array([keep[row_start[k]:row_start[k + 1]].sum() for k in range(items.size)],
                           dtype=np.int64)
    item_start = np.concatenate([[0], np.cumsum(kept_counts)]).astype(np.int64)
    stats = {"rows_full": int(counts.sum()), "rows_kept": int(item_rows.size), "lps": int(lps.sum())}
    return item_start, item_rows, stats


@njit(cache=True, parallel=True)
def _all_leaves(cell_rows, cell_start, lb, ub, region_ab, offsets, items, leaf_range, row_start,
                tol):  # pragma: no cover - compiled
    """The keep mask of every leaf item's rows (stacked by item) and the LPs asked per leaf."""
    n_leaves = leaf_range.shape[0]
    keep = np.ones(row_start[-1], dtype=np.bool_)
    lps = np.zeros(n_leaves, dtype=np.int64)
    for leaf in prange(n_leaves):
        lo, hi = leaf_range[leaf, 0], leaf_range[leaf, 1]
        kept, n = _leaf_kept(cell_rows[cell_start[leaf]:cell_start[leaf + 1]], lb, ub, region_ab, offsets,
                             items[lo:hi], tol)
        keep[row_start[lo]:row_start[hi]] = kept
        lps[leaf] = n
    return keep, lps


@njit(cache=True)
def _leaf_kept(cell, lb, ub, region_ab, offsets, items, tol):  # pragma: no cover - compiled
    """Per row of the leaf's items (stacked in item order), whether the leaf must test it;
    and the number of LPs asked."""
    p = region_ab.shape[1] - 1
    n_cell = cell.shape[0]
    total = 0
    for r in items:
        total += offsets[r + 1] - offsets[r]
    keep = np.ones(total, dtype=np.bool_)
    a = np.empty((n_cell + 2 * p, p))
    b = np.empty(n_cell + 2 * p)
    for i in range(n_cell):
        nrm = np.sqrt(np.sum(cell[i, :p] ** 2))
        if nrm == 0.0:  # the always-left node of a one-leaf tree: 0 <= 1
            a[i] = 0.0
            b[i] = 1.0
            continue
        a[i] = cell[i, :p] / nrm
        b[i] = cell[i, p] / nrm
    for i in range(p):
        a[n_cell + i] = 0.0
        a[n_cell + i, i] = 1.0
        b[n_cell + i] = ub[i]
        a[n_cell + p + i] = 0.0
        a[n_cell + p + i, i] = -1.0
        b[n_cell + p + i] = -lb[i]
    status, x0, radius = chebyshev_ball(a[:n_cell], b[:n_cell], lb, ub, 1e3)
    if status != OPTIMAL or radius <= 1e-12:
        return keep, 0  # a thin cell: test every row
    lps = 0
    pos = 0
    wit = np.empty((WITNESSES, p))  # points of the cell: its centre, then the LPs' last points
    wit[0] = x0
    n_wit, nxt = 1, 1
    for r in items:
        for row in range(offsets[r], offsets[r + 1]):
            c = region_ab[row, :p].copy()
            bound = region_ab[row, p] + 0.5 * tol
            top = 0.0  # over the box alone first: the sum of max(c_i lb_i, c_i ub_i)
            for i in range(p):
                top += max(c[i] * lb[i], c[i] * ub[i])
            if top <= bound:
                keep[pos] = False
                pos += 1
                continue
            seen = False  # a point of the cell beyond the row: it stays, no LP needed
            for w in range(n_wit):
                if c @ wit[w] > bound:
                    seen = True
                    break
            if not seen:
                lps += 1
                st, x = lp_max(a, b, c, x0, 500, bound)
                if st == OPTIMAL and c @ x <= bound:
                    keep[pos] = False
                elif st == OPTIMAL:  # the walk stopped beyond the row, at a point of the cell
                    wit[nxt] = x
                    nxt = 1 + nxt % (WITNESSES - 1)
                    n_wit = min(n_wit + 1, WITNESSES)
            pos += 1
    return keep, lps
