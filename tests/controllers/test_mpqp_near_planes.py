"""The certificate's polytope differences on facets whose neighbours' rows are the same hyperplane
only to round-off (normals 1e-6 to 1e-5 apart, as rows of one hyperplane computed from two active
sets near the feasible set's boundary are), and on facets crossed by a region."""

from types import SimpleNamespace

import numpy as np

from controllers.mpqp import certificate as cert

TOL = 1e-6  #: the sliver tolerance of a box of size 1


def _box_problem():
    return SimpleNamespace(p=2, theta_lb=np.array([-1.0, -1.0]), theta_ub=np.array([3.0, 2.0]))


def _unit(rows, rhs):
    rows, rhs = np.asarray(rows, dtype=float), np.asarray(rhs, dtype=float)
    norms = np.linalg.norm(rows, axis=1)
    return rows / norms[:, None], rhs / norms


def _two_squares(tilt: float, gap: float = 0.0):
    """Region 0 = [0, 1]^2; region 1 = [1, 2] x [0, 1] with its left facet x >= 1 + gap tilted by
    ``tilt`` about (1, 0.5): the second region's row is the first's right facet up to the tilt."""
    r0 = _unit([[1, 0], [-1, 0], [0, 1], [0, -1]], [1, 0, 1, 0])
    # -x + tilt (y - 0.5) <= -(1 + gap)
    r1 = _unit([[-1, tilt], [1, 0], [0, 1], [0, -1]], [-(1 + gap) + 0.5 * tilt, 2, 1, 0])
    A = np.vstack([r0[0], r1[0]])
    b = np.concatenate([r0[1], r1[1]])
    return A, b, np.array([0, 4, 8])


def test_a_neighbour_on_the_same_hyperplane_up_to_round_off_covers_the_facet():
    A, b, offsets = _two_squares(tilt=1.5e-6)  # apart by 7.5e-7 at the facet's ends: within TOL
    assert np.abs(A[4] + A[0]).max() > TOL  # the old test (normals within TOL) did not match them
    assert cert._uncovered(_box_problem(), A, b, offsets, 0, 0, [1], TOL) == []


def test_a_neighbour_tilted_by_more_than_the_tolerance_leaves_the_wedge_open():
    A, b, offsets = _two_squares(tilt=2e-5)  # apart by 1e-5 at the ends: a wedge wider than TOL
    pieces = cert._uncovered(_box_problem(), A, b, offsets, 0, 0, [1], TOL)
    assert pieces, "a wedge 1e-5 wide is a gap a region could fill"
    point = pieces[0][0]
    assert abs(point[0] - 1.0) < 1e-12  # on the facet's hyperplane
    # the uncovered part is where the tilted row lies beyond the facet (y < 0.5 for this tilt)
    assert A[4] @ (point + 1e-9 * A[0]) > b[4]


def test_a_neighbour_off_the_hyperplane_by_a_gap_does_not_cover():
    A, b, offsets = _two_squares(tilt=0.0, gap=1e-4)
    assert cert._uncovered(_box_problem(), A, b, offsets, 0, 0, [1], TOL)


def test_a_region_that_crosses_the_hyperplane_is_found_beyond_the_facet():
    """A thin piece [0.5, 0.5 + 1e-8] x [0, 1] inside the square [0, 1]^2: beyond the piece's right
    facet lies the square, which no row of it puts on that hyperplane; the probe finds it."""
    piece = _unit([[1, 0], [-1, 0], [0, 1], [0, -1]], [0.5 + 1e-8, -0.5, 1, 0])
    square = _unit([[1, 0], [-1, 0], [0, 1], [0, -1]], [1, 0, 1, 0])
    A, b = np.vstack([square[0], piece[0]]), np.concatenate([square[1], piece[1]])
    offsets = np.array([0, 4, 8])
    point = np.array([[0.5 + 1e-8, 0.3]])
    assert cert._Holders(A, b, offsets).beyond(point, A[4], TOL) == [0]
    assert cert._uncovered(_box_problem(), A, b, offsets, 1, 4, [], TOL)  # no region on the plane
    assert cert._uncovered(_box_problem(), A, b, offsets, 1, 4, [0], TOL) == []  # the square covers it
    # a point beyond the box's edge is held by nothing
    assert cert._Holders(A, b, offsets).beyond(np.array([[1.0, 0.3]]), A[0], TOL) == []


def test_probes_find_the_regions_a_full_scan_of_their_rows_finds():
    """The probe reads each region's first HEAD_ROWS rows side by side before its own rows: the
    regions it reports are those a plain test of every row reports, on a solved random problem
    (regions of 3 to 20 rows, so of fewer and of more rows than the heads), at points on facets,
    at region centres (held) and at points outside the box (held by none)."""
    import warnings

    from controllers.mpqp import random_mpqp, solve

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sol = solve(random_mpqp(5, n=4, p=3, q=16), progress=False)
    A, b, offsets = sol.A, sol.b, sol.offsets
    sizes = np.diff(offsets)
    assert sizes.min() < cert.HEAD_ROWS < sizes.max()
    rng = np.random.default_rng(3)
    holders = cert._Holders(A, b, offsets)
    checked = found = 0
    for row in rng.choice(len(A), size=60, replace=False):
        region = int(np.searchsorted(offsets, row, side="right") - 1)
        centre = sol.center[region]
        # points on the facet's hyperplane: the centre moved onto it, and shifted along it
        on_plane = centre - (A[row] @ centre - b[row]) * A[row]
        shift = rng.standard_normal((3, A.shape[1])) * 1e-3
        shift -= np.outer(shift @ A[row], A[row])
        points = np.vstack([on_plane, on_plane + shift, centre, sol.problem.theta_ub + 1.0])
        beyond = points + 2.0 * TOL * A[row]
        def holds(i, x, slack):
            lo, hi = offsets[i], offsets[i + 1]
            return bool(np.all(A[lo:hi] @ x - b[lo:hi] <= slack))

        want = [i for i in range(len(offsets) - 1)
                if any(holds(i, x, TOL) and holds(i, y, cert.ROW_SLACK) for x, y in zip(points, beyond))]
        got = holders.beyond(points, A[row], TOL)
        assert got == want
        checked += 1
        found += len(got)
    assert checked == 60 and found >= 60  # each probe holds at least the region of its own centre
