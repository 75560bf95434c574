"""The search tree's leaves test only the region rows their cells do not imply: the same answers."""

import numpy as np

from controllers.mpqp import cells
from controllers.mpqp.tree import TOL, SearchTree


def _leaf_of(tree, theta):
    p = tree.node_ab.shape[1] - 1
    node = 0
    while node >= 0:
        a = tree.node_ab[node]
        node = tree.child[node, 0] if a[:p] @ theta - a[p] <= 0 else tree.child[node, 1]
    return -node - 1


def _points(sol, n, seed):
    """Uniform points of the box and points 1e-9 either side of every facet."""
    rng = np.random.default_rng(seed)
    pts = [rng.uniform(sol.problem.theta_lb, sol.problem.theta_ub, size=(n, sol.problem.p))]
    for i in range(len(sol)):
        reg = sol.region(i)
        for a, b in zip(reg["A"], reg["b"]):
            c = reg["center"] + (b - a @ reg["center"]) * a
            pts.append(np.array([c + 1e-9 * a, c - 1e-9 * a]))
    return np.clip(np.vstack(pts), sol.problem.theta_lb, sol.problem.theta_ub)


def test_reduced_leaf_test_equals_the_full_test(track_empc):
    """At every leaf item a point reaches, the kept rows accept it exactly when all rows do."""
    tree, sol = track_empc.tree.with_leaf_rows(), track_empc.solution
    p = sol.problem.p
    ab = tree.region_ab
    checked = differ = 0
    for th in _points(sol, 20_000, 5)[::3]:
        lf = _leaf_of(tree, th)
        slack = ab[:, :p] @ th - ab[:, p]  # once, so that both tests see the same bits
        for k in range(*tree.leaf_range[lf]):
            r = tree.leaf_items[k]
            full = np.all(slack[tree.offsets[r]:tree.offsets[r + 1]] <= TOL)
            kept = np.all(slack[tree.item_rows[tree.item_start[k]:tree.item_start[k + 1]]] <= TOL)
            checked += 1
            differ += int(full != kept)
    assert checked > 50_000 and differ == 0


def test_leaves_drop_a_large_share_of_rows(track_empc):
    tree = track_empc.tree.with_leaf_rows()
    st = tree.stats
    assert st["leaf_rows"] <= 0.7 * st["leaf_rows_full"]
    assert track_empc.tree.with_leaf_rows() is tree and tree.with_leaf_rows() is tree  # computed once
    # every item keeps only rows of its own region (ordered to reject early: see below)
    owner = np.repeat(tree.leaf_items, np.diff(tree.item_start))
    assert np.all((tree.item_rows >= tree.offsets[owner]) & (tree.item_rows < tree.offsets[owner + 1]))


def test_cells_are_the_half_spaces_on_the_way_down(track_empc):
    """A point that reaches a leaf satisfies every row of that leaf's cell."""
    tree, sol = track_empc.tree, track_empc.solution
    p = sol.problem.p
    leaf_cells = cells.leaf_cells(tree.node_ab, tree.child, tree.leaf_range.shape[0])
    rng = np.random.default_rng(2)
    for th in rng.uniform(sol.problem.theta_lb, sol.problem.theta_ub, size=(2000, p)):
        cell = leaf_cells[_leaf_of(tree, th)]
        assert np.all(cell[:, :p] @ th - cell[:, p] <= 1e-12)


def test_every_region_a_leaf_holds_meets_its_cell(track_empc):
    """The builder splits a node's regions by their parts in the node's cell: a region that a
    hyperplane cuts only outside the cell goes to one side. So each region a leaf holds has
    room in the leaf's cell (a ball of radius > -TOL: a hyperplane within TOL of a region still
    keeps it), and the leaves hold fewer regions than whole-region splits gave."""
    from controllers.mpqp.dense_lp import OPTIMAL, chebyshev_ball

    tree, sol = track_empc.tree, track_empc.solution
    p = sol.problem.p
    lo, hi = sol.problem.theta_lb, sol.problem.theta_ub
    leaf_cells = cells.leaf_cells(tree.node_ab, tree.child, tree.leaf_range.shape[0])
    radii = []
    for lf in range(tree.leaf_range.shape[0] - 1):  # the last leaf is tested before the walk
        cell = leaf_cells[lf]
        for r in tree.leaf_items[tree.leaf_range[lf, 0]:tree.leaf_range[lf, 1]]:
            ab = np.vstack([tree.region_ab[tree.offsets[r]:tree.offsets[r + 1]], cell])
            ab = ab / np.linalg.norm(ab[:, :p], axis=1, keepdims=True)
            a, b = np.ascontiguousarray(ab[:, :p]), np.ascontiguousarray(ab[:, p])
            status, _, radius = chebyshev_ball(a, b, lo, hi, 1e3)
            assert status == OPTIMAL
            radii.append(radius)
    radii = np.array(radii)
    assert radii.size > 200 and radii.min() > -TOL, (radii.size, radii.min())


def test_rows_the_cell_implies_go_and_the_others_stay():
    """In the box [-1, 1]^2 split by a node y <= 0.25, a region stated by x <= 0.5 (twice),
    x <= 0.8, x <= 2, -x <= 0.5, y <= 0.5, -y <= 0.5: the box implies x <= 2 at both leaves, the
    node implies y <= 0.5 on its left and -y <= 0.5 on its right; the rest, duplicated rows
    included, stay (a row goes on the cell's word alone, never on another row's)."""
    A = np.array([[1.0, 0.0], [1.0, 0.0], [1.0, 0.0], [1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    b = np.array([0.5, 0.5, 0.8, 2.0, 0.5, 0.5, 0.5])
    tree = SearchTree(np.array([[0.0, 1.0, 0.25]]), np.array([[-1, -2]]), np.array([[0, 1], [1, 2]]),
                      np.array([0, 0]), np.hstack([A, b[:, None]]), np.array([0, 7]), np.zeros((1, 1, 3)), {},
                      box=np.array([[-1.0, -1.0], [1.0, 1.0]]))
    start, rows, stats = cells.leaf_rows(tree, TOL)
    assert rows[start[0]:start[1]].tolist() == [0, 1, 2, 4, 6]
    assert rows[start[1]:start[2]].tolist() == [0, 1, 2, 4, 5]
    assert stats["rows_full"] == 14 and stats["rows_kept"] == 10


def test_reduced_tree_locates_as_the_full_tree(track_empc):
    """The compiled walk over the kept rows returns the full tree's region everywhere."""
    full, sol = track_empc.tree, track_empc.solution
    reduced = full.with_leaf_rows()
    pts = _points(sol, 20_000, 6)
    a = np.array([full.locate(th) for th in pts])
    b = np.array([reduced.locate(th) for th in pts])
    assert np.array_equal(a, b) and (a >= 0).mean() > 0.3


def test_regions_holding_most_of_the_box_are_tested_before_the_walk(track_empc, tmp_path):
    """The last leaf holds the regions with >= 10 % of the samples; no node leads to it, and the
    walk's tree holds the other regions only."""
    import pytest

    from controllers.errors import ArtifactError

    tree, sol = track_empc.tree, track_empc.solution
    lo, hi = tree.leaf_range[-1]
    first = tree.leaf_items[lo:hi]
    assert 1 <= first.size <= 4 and tree.stats["first_regions"] == first.size
    assert not np.any(tree.child == -tree.leaf_range.shape[0])
    assert not np.isin(tree.leaf_items[:lo], first).any()
    rng = np.random.default_rng(8)
    pts = rng.uniform(sol.problem.theta_lb, sol.problem.theta_ub, size=(20_000, sol.problem.p))
    found = np.array([tree.locate(th) for th in pts])
    assert np.isin(found, first).mean() >= 0.1 * first.size  # they hold that much of the box
    # a saved tree whose nodes reach the last leaf is not one this code walks
    bad = SearchTree(tree.node_ab, np.where(tree.child == -1, -tree.leaf_range.shape[0], tree.child),
                     tree.leaf_range, tree.leaf_items, tree.region_ab, tree.offsets, tree.law, {},
                     box=tree.box, item_start=tree.item_start, item_rows=tree.item_rows)
    bad.save(tmp_path / "t.npz", sol)
    with pytest.raises(ArtifactError, match="consistent"):
        SearchTree.load(tmp_path / "t.npz", sol, track_empc.m)


def _rows_tested(tree, pts) -> np.ndarray:
    """Region rows each query tests in the leaves (the last leaf's, then the walk's leaf), in the
    walk's order: the count the generated code's COUNT_ROW hook makes, less the nodes."""
    p = tree.node_ab.shape[1] - 1
    ab = tree.region_ab
    last = tree.leaf_range.shape[0] - 1
    out = np.zeros(len(pts), dtype=np.int64)
    for q, th in enumerate(pts):
        slack = ab[:, :p] @ th - ab[:, p]
        for lf in (last, _leaf_of(tree, th)):
            hit = False
            for k in range(*tree.leaf_range[lf]):
                rows = slack[tree.item_rows[tree.item_start[k]:tree.item_start[k + 1]]]
                bad = np.nonzero(rows > TOL)[0]
                out[q] += bad[0] + 1 if bad.size else rows.size
                if not bad.size:
                    hit = True
                    break
            if hit or tree.leaf_single[lf] >= 0:
                break
    return out


def test_leaf_rows_are_ordered_to_reject_early(track_empc):
    """Each leaf item's rows come ordered by how many of its leaf's ordering samples they reject: on
    uniform points the build never saw, the same regions from fewer row tests than in the
    regions' own order. This law (hard bounds, 14 % of its box outside every region): 31.9 rows a
    query against 37.3, and 35.0 when only the regions tested before the walk were ordered (the
    order before); the lab's default tracking law, 50 000 points: 25.9 against 29.0, p99 88
    against 112 (these figures from the builder's 50 000 samples, before the leaves were ordered
    by 1 000 a region)."""
    tree, sol = track_empc.tree.with_leaf_rows(), track_empc.solution
    start = tree.item_start
    plain = np.concatenate([np.sort(tree.item_rows[a:b]) for a, b in zip(start[:-1], start[1:])])
    region_order = tree._with_rows(start, plain, {"rows_kept": plain.size, "rows_full": 0, "lps": 0})
    rng = np.random.default_rng(21)
    pts = rng.uniform(sol.problem.theta_lb, sol.problem.theta_ub, size=(3000, sol.problem.p))
    assert [tree.locate(th) for th in pts] == [region_order.locate(th) for th in pts]
    ordered, plain_count = _rows_tested(tree, pts), _rows_tested(region_order, pts)
    assert ordered.mean() <= 0.9 * plain_count.mean(), (ordered.mean(), plain_count.mean())


def test_leaves_are_ordered_by_a_thousand_points_a_region(track_empc):
    """Once the tree stands, ORDER_PER_REGION uniform points a region (at most ORDER_SAMPLES), each
    located by the tree, order every walked leaf's regions: most of the points that reach the leaf
    first, the leaf's regions only permuted, the regions tested before the walk left as they were."""
    from controllers.mpqp import tree as tree_mod

    tree, sol = track_empc.tree, track_empc.solution
    n = max(tree_mod.SAMPLES, min(tree_mod.ORDER_SAMPLES, tree_mod.ORDER_PER_REGION * len(sol)))
    assert tree.stats["order_samples"] == n > tree_mod.SAMPLES
    rng = np.random.default_rng(3)
    # enough points that most leaves see some (20 000 left 200 of 403 leaves seen with numpy 2.4.6,
    # scipy 1.17.1 and highspy 1.16.1, whose tree differs from the one this test was written on)
    pts = rng.uniform(sol.problem.theta_lb, sol.problem.theta_ub, size=(60_000, sol.problem.p))
    leaf_of = tree_mod._walk_leaves(tree, pts)
    regs = np.array([tree.locate(th) for th in pts])
    rank = np.arange(len(sol))
    items = tree_mod._by_local_hits(tree, regs, leaf_of, rank)
    lr = tree.leaf_range
    last = lr.shape[0] - 1
    assert np.array_equal(items[lr[last, 0]:lr[last, 1]], tree.leaf_items[lr[last, 0]:lr[last, 1]])
    first = tree.leaf_items[lr[last, 0]:lr[last, 1]]
    walked = ~np.isin(regs, first)
    ordered = 0
    for lf in range(last):
        own, new = tree.leaf_items[lr[lf, 0]:lr[lf, 1]], items[lr[lf, 0]:lr[lf, 1]]
        assert np.array_equal(np.sort(own), np.sort(new))
        here = regs[walked & (leaf_of == lf)]
        counts = np.array([(here == r).sum() for r in new])
        assert np.all(np.diff(counts) <= 0), lf
        ordered += int(counts.sum() > 0)
    assert ordered >= last // 2  # most leaves saw points to order by


def test_leaf_order_without_points_keeps_the_global_rank():
    """With no ordering points (a box without bounds draws none) every walked leaf keeps the
    global rank's order, and points in another leaf leave a leaf's order alone."""
    from types import SimpleNamespace

    from controllers.mpqp import tree as tree_mod

    t = SimpleNamespace(leaf_range=np.array([[0, 3], [3, 4], [4, 5]]), leaf_items=np.array([2, 0, 1, 3, 4]))
    rank = np.array([2, 0, 1, 3, 4])  # region 1 first, then 2, then 0
    none = np.zeros(0, dtype=np.int64)
    assert tree_mod._by_local_hits(t, none, none, rank).tolist() == [1, 2, 0, 3, 4]
    regs, leaf_of = np.array([0, 0, 3, 4]), np.array([0, 0, 0, 1])  # region 4 is the pre-walk leaf's
    assert tree_mod._by_local_hits(t, regs, leaf_of, rank).tolist() == [0, 1, 2, 3, 4]
