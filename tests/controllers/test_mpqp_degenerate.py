"""Heavy degeneracy on the Ts 0.05 N 5 regulation problem (the 10^5-region law; one test on the
N 3 law): nearly dependent active sets whose regions were lost, and points where both of our
exact QP methods stall."""

import numpy as np
import pytest

from controllers.mpqp.dual_kernel import gi_solve
from controllers.mpqp.qp import QPOracle, QPStatus, dual_active_set, polish
from controllers.mpqp.region import RADIUS_TOL, build_region, ray_directions
from heli_twin.mpc_problems import regulation_spec
from tests.controllers.conftest import exact

# points near the old holes of that law's partition (found by sampling around its unresolved
# crossings), where the polish from proxsuite's point stalls
STALL_POINTS = [
    [-0.40810019160029176, 0.7755443856128392, 6.271304725052843, -0.5306615488849845,
      -0.6787911185483054, 0.10392168329657962],
    [0.43783818719904793, -0.0740811775919208, -2.974210851657115, 0.4451661052437677,
      0.23411710097659869, 0.7827481158228594],
    [-0.4475122706690711, 0.07589146976144538, 4.216762973663599, -0.3043403457865293,
      0.6789266664319388, -0.7802218973112233],
]
#: a crossing where the compiled dual method cycles (point, the region's active set it starts from)
CYCLE = ([-3.4788226970918832e-12, 0.8945636170745975, 6.269439799470273, -2.3442038301376182e-12,
          -0.3379528044645776, 0.12054461450735723], (36, 48, 69, 70, 72))
#: points where the polish, started off the working rows by proxsuite's tolerance, used to stop on
#: a nearly dependent set whose exact multipliers are negative (-0.10, -1.9e-4, -0.059)
NEGATIVE_MULTIPLIER_POINTS = [
    [-0.46099786661542214, 0.8842098575800308, 6.269465627534511, -0.3033362847647234,
     0.05014704451172001, 0.12024520856847785],
    [0.4486266093077917, -0.07671002077559001, -2.6390520656662186, 0.4146280302482547,
     0.5029820407505559, 0.7828953986175269],
    [0.43911165186700274, 0.006113012179978684, -4.586819386936823, 0.4559996254481851,
     -0.4244162875662533, 0.7853855258042974],
]
#: nearly dependent active sets (multiplier rows of 1e5 to 1e11 beside primal rows of order 1)
NEAR_DEPENDENT = [(3, 6, 10, 25, 68, 73), (0, 5, 24, 36, 48, 62, 69, 70, 74)]


@pytest.fixture(scope="module")
def core():
    return regulation_spec(ts=0.05, horizon=5).condense().core().row_scaled()


def test_nearly_dependent_active_sets_give_exact_regions_where_built(core):
    """A row is constant only on its own scale: one scale for all rows called these regions'
    primal rows constant and the regions empty.  Whether a set of cond ~1e14 survives the LICQ
    test is one machine's rounding, so the property asserted is the one that holds everywhere:
    where such a set builds a region, the region is real (its law is the exact optimum at its
    centre and at points inside it), and at points around it the oracle's answer is the exact
    optimum.  (That no region is lost for good is the coverage certificate's job.)"""
    dirs = ray_directions(core.p, np.random.default_rng(0))
    scale = max(1.0, float(np.abs(core.theta_ub).max()), float(np.abs(core.theta_lb).max()))
    oracle = QPOracle(core)
    rng = np.random.default_rng(1)
    for active in NEAR_DEPENDENT:
        region = build_region(core, active, dirs)
        if region is None:
            continue
        assert region.radius > RADIUS_TOL * scale
        for theta in region.center + 0.5 * region.radius * rng.uniform(-1, 1, (5, core.p)):
            if not region.contains(theta):
                continue
            u = exact(core, theta)
            assert u is not None
            assert np.abs(region.law(theta) - u).max() < 1e-6
            res = oracle.solve(theta)
            assert res.optimal and np.abs(res.u - u).max() < 1e-6


def test_the_oracle_is_exact_where_the_polish_may_stall(core):
    """At these points the polish from proxsuite's guess stalled on one machine and converged on
    another: the property that holds everywhere is that the oracle's answer is exact, whichever
    of its methods settles it, and that a polish which claims an optimum has the exact one."""
    oracle = QPOracle(core)
    for theta in STALL_POINTS:
        theta = np.array(theta)
        u = exact(core, theta)
        rhs = core.W + core.E @ theta
        qp = oracle._qp
        qp.update(g=core.F.T @ theta, u=rhs, l=np.full(core.q, -1e20))
        qp.solve()
        guess = np.array(qp.results.x)
        polished = polish(core, theta, oracle._tight(rhs, guess), guess)
        if polished.optimal:
            assert np.abs(polished.u - u).max() < 1e-7
        res = oracle.solve(theta)
        assert res.optimal
        assert np.abs(res.u - u).max() < 1e-7
        assert res.lam.min() >= -1e-9
        daqp_res = oracle.solve_daqp(theta)
        assert daqp_res.status is not QPStatus.OPTIMAL or np.abs(daqp_res.u - u).max() < 1e-7


def test_the_dual_method_stops_at_a_cycle_and_daqp_settles_it(core):
    """A working set seen before is a cycle (the state after an outer iteration is the set
    alone): the method stops there, not at its iteration limit, and DAQP settles the point."""
    theta, start = np.array(CYCLE[0]), np.asarray(CYCLE[1], dtype=np.int64)
    args = (core.H_inv, core.G, core.GHi, core.GHiG, core.GHiF, core.HiF, core.W, core.E, theta, start)
    status, _, _, _, iterations = gi_solve(*args, 200)
    assert status == 2
    assert iterations < 20  # the limit was 200
    assert gi_solve(*args, 10_000)[0] == 2  # no longer limit settles it: a true cycle
    assert dual_active_set(core, theta, CYCLE[1]).status is QPStatus.STALLED
    res = QPOracle(core).solve_daqp(theta)
    assert res.optimal
    u = exact(core, theta)
    assert np.abs(res.u - u).max() < 1e-6
    assert res.lam.min() >= -1e-12


def test_the_polish_ends_only_on_nonnegative_exact_multipliers(core):
    oracle = QPOracle(core)
    for theta in NEGATIVE_MULTIPLIER_POINTS:
        theta = np.array(theta)
        res = oracle.solve(theta)
        assert res.optimal
        assert res.lam.min() >= -1e-12 * max(1.0, np.abs(res.lam).max())
        # the same optimum as DAQP's, made exact
        other = oracle.solve_daqp(theta)
        assert other.optimal
        assert np.abs(res.u - other.u).max() < 1e-9


def test_the_bounding_box_test_keeps_every_facet(core):
    """On this law a region has some 60 candidate rows, and the rows its facets' bounding box
    keeps strictly satisfied are dropped before Clarkson's LPs: the facets stay those HiGHS finds,
    row by row."""
    from controllers.mpqp import region_kernel
    from controllers.mpqp.lp import Polytope
    from controllers.mpqp.region import ROW_TOL

    rng = np.random.default_rng(3)
    oracle = QPOracle(core)
    dirs = ray_directions(core.p, np.random.default_rng(0))
    lb, ub = core.theta_lb, core.theta_ub
    scale = max(1.0, float(np.abs(ub).max()), float(np.abs(lb).max()))
    checked = 0
    while checked < 8:
        res = oracle.solve(rng.uniform(lb, ub))
        if not res.optimal:
            continue
        active = np.asarray(sorted(res.active), dtype=np.int64)
        _, F, g, lam_F, lam_g = region_kernel._law(core.GHi, core.HiF, core.GHiG, core.GHiF, core.W, core.E,
                                                   active)
        empty, rows, rhs, _ = region_kernel._rows(core.G, core.W, core.E, F, g, lam_F, lam_g, active, lb, ub,
                                                  ROW_TOL, scale)
        region = build_region(core, tuple(active), dirs)
        if empty or region is None or rows.shape[0] <= region_kernel.BOX_PRUNE_ROWS * core.p + 12:
            continue
        poly = Polytope(rows, rhs, lb, ub)
        facets = []
        for i in range(rows.shape[0]):
            top = poly.maximize(rows[i], relax_row=i, relax_by=1.0)
            if top is not None and rows[i] @ top[1] > rhs[i] + 1e-7:
                facets.append(i)
        assert len(facets) == region.A.shape[0]
        assert np.abs(rows[facets][:, None, :] - region.A[None]).max(axis=2).min(axis=1).max() < 1e-12
        checked += 1


def test_a_point_every_method_stalls_at_asks_daqp_once(core, monkeypatch):
    """The walk's QP: the dual method, then DAQP, then proxsuite with a polish. Where the dual
    method and DAQP stall, proxsuite's path settles the point without asking DAQP again, and
    where its polish stalls too the point is reported STALLED after one DAQP solve (two before)."""
    from controllers.mpqp import expand, qp
    from controllers.mpqp.expand import Expander

    stalled = qp.QPResult(QPStatus.STALLED, ())
    calls = []

    def daqp_stalls(self, theta):
        calls.append(theta)
        return stalled

    monkeypatch.setattr(expand, "dual_active_set", lambda *args: stalled)
    monkeypatch.setattr(QPOracle, "solve_daqp", daqp_stalls)
    exp = Expander(core, ray_directions(core.p, np.random.default_rng(0)), 1e-7)
    theta = np.array(STALL_POINTS[0]) * 0.1  # an interior point the polish settles
    res = exp.optimum(theta)
    assert res.optimal and len(calls) == 1
    assert np.abs(res.u - exact(core, theta)).max() < 1e-6
    monkeypatch.setattr(qp, "polish", lambda *args: stalled)
    assert exp.optimum(theta).status is QPStatus.STALLED
    assert len(calls) == 2  # one more: this point's


#: points of the Ts 0.05 N 3 law where the polish took full steps of round-off (nearly dependent
#: working rows) until its 500 iterations ran out, 24 ms each (found by the walk, 2026-12-25)
ROUND_OFF_STEP_POINTS = [
    [0.4724486556398441, 0.9669620488741957, 6.278833610546535, 0.2371017730028743,
     0.7853979520654297, 0.07160581303072695],
    [-0.4641927172009777, -1.0067037308536302, -6.278817916669183, -0.19112394652690187,
     0.4534039386971076, -0.07221655279643284],
    [0.472448655639826, -0.9669620488857853, -6.278833610546492, 0.23710177300916147,
     -0.7853979520654297, -0.07160581303146725],
]


def test_the_polish_goes_to_the_multipliers_after_a_full_step(monkeypatch):
    """After a full step x is the working set's own minimum: the polish checks the multipliers
    instead of stepping again on round-off, so it ends within a few dozen KKT solves (it ran
    its 500 at these points), and an optimum it reports is the exact one."""
    core = regulation_spec(ts=0.05, horizon=3).condense().core().row_scaled()
    oracle = QPOracle(core)
    solves = [0]
    solve = np.linalg.solve

    def counting(a, b):
        solves[0] += 1
        return solve(a, b)

    for theta in map(np.array, ROUND_OFF_STEP_POINTS):
        u = exact(core, theta)
        for method in (oracle.solve_daqp, oracle.solve):
            solves[0] = 0
            monkeypatch.setattr(np.linalg, "solve", counting)
            res = method(theta)
            monkeypatch.setattr(np.linalg, "solve", solve)
            assert solves[0] < 100
            assert res.status is not QPStatus.INFEASIBLE
            if res.optimal:
                assert np.abs(res.u - u).max() < 1e-7
