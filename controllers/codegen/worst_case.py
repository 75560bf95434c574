"""The static worst case of one evaluation of a generated law: what the longest path through
``PREFIX_evaluate`` tests, computes and reads, from the tree's arrays alone.

One evaluation clamps theta into the box (2 p comparisons), projects it on the rows' span when
they span fewer than p dimensions (q rows of p + 1; every half-space row below then has q + 1
entries, see ``controllers.mpqp.tree.row_basis``), tests the regions of the last
leaf (the ones tested before the walk; each region until a row fails), walks down to a leaf
(one row per node), tests that leaf's regions, and, where none holds theta, takes the nearest
of that leaf's regions (their kept rows again), then evaluates one law (m rows of p + 1).  A leaf
of more than LEAF_SIZE regions that share one first move is not searched (its move is theirs).  The
bound of a leaf is the sum of those counts with every region failing at its last row; the
law's worst case is the largest over its leaves.  ``rows`` is what the instrumented build
counts (``PREFIX_COUNT_ROW``), so a test can check the bound against the code.
"""

from __future__ import annotations

import numpy as np


def leaf_depths(child: np.ndarray, n_leaves: int) -> np.ndarray:
    """Nodes tested on the way to each leaf (-1 for a leaf no node reaches: the last one)."""
    depth = np.full(n_leaves, -1, dtype=np.int64)
    child = np.asarray(child, dtype=np.int64).reshape(-1, 2)
    if child.shape[0] == 0:
        return depth
    stack = [(0, 1)]
    while stack:
        node, d = stack.pop()
        for c in child[node]:
            if c >= 0:
                stack.append((int(c), d + 1))
            else:
                depth[-c - 1] = d
    return depth


def worst_case(tree, law, real: str = "double") -> dict:
    """The static worst case of ``PREFIX_evaluate`` for ``law`` located by ``tree`` (the reduced
    tree the generator writes): rows tested, flops, bytes of table data read, and the path."""
    tree = tree.with_leaf_rows()
    p, m = law.p, law.m
    n_leaves = tree.leaf_range.shape[0]
    item_start, _ = tree.leaf_rows()
    kept = np.diff(np.asarray(item_start, dtype=np.int64))  # rows tested per leaf item
    lr = np.asarray(tree.leaf_range, dtype=np.int64)
    kept_leaf = np.array([kept[a:b].sum() for a, b in lr], dtype=np.int64)
    items_leaf = lr[:, 1] - lr[:, 0]
    depth = leaf_depths(tree.child, n_leaves)
    last = n_leaves - 1
    # the last leaf's regions, the walk, the leaf's regions, then their nearest (its kept rows again)
    rows = kept_leaf[last] + np.maximum(depth, 0) + 2 * kept_leaf
    rows = rows + np.where(items_leaf == 0, kept_leaf[last], 0)  # an empty leaf: the last leaf's nearest
    single = np.asarray(tree.leaf_single) >= 0  # a leaf of one first move is not searched
    rows = np.where(single, kept_leaf[last] + np.maximum(depth, 0), rows)
    worst = int(np.argmax(rows))
    n_rows = int(rows[worst])
    real_size = 8 if real == "double" else 4
    n_items = int(items_leaf[last] + items_leaf[worst] * 2)
    index_reads = n_rows + 3 * n_items + 2 * max(int(depth[worst]), 0)
    q = tree.q  # rows are tested in the q coordinates of their span, theta projected once (q < p)
    proj = q if q < p else 0
    flops = 2 * (q + 1) * n_rows + 2 * (p + 1) * (m + proj)
    if getattr(law, "clamp", False):  # a clipped law's move is clamped into its affine bounds
        flops += 2 * (p + 1) * int(law.bounds.shape[0])
    return {"rows": n_rows, "depth": int(max(depth.max(initial=0), 0)), "worst_leaf": worst,
            "worst_leaf_depth": int(max(depth[worst], 0)),
            "flops": int(flops),
            "bytes": int(real_size * ((q + 1) * n_rows + (p + 1) * (m + proj) + 2 * p) + 4 * index_reads),
            "clamp_comparisons": 2 * p}


def header_comment(bound: dict) -> str:
    """The bound as a C comment for the generated header."""
    return (f" * Worst case of one evaluation (static, controllers.codegen.worst_case): {bound['rows']} "
            f"half-space rows\n * tested (tree depth {bound['depth']}), {bound['flops']} flops, about "
            f"{bound['bytes']} bytes of tables read; no scan of every region.\n")
