"""Heavy degeneracy on the Ts 0.05 N 5 regulation problem (the 10^5-region law): nearly dependent
active sets whose regions were lost, and points where both of our exact QP methods stall."""

import numpy as np
import proxsuite
import pytest

from controllers.mpqp.qp import QPOracle, polish
from controllers.mpqp.region import RADIUS_TOL, build_region, ray_directions
from heli_twin.problems import regulation_spec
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
#: nearly dependent active sets (multiplier rows of 1e5 to 1e11 beside primal rows of order 1)
NEAR_DEPENDENT = [(3, 6, 10, 25, 68, 73), (0, 5, 24, 36, 48, 62, 69, 70, 74)]


@pytest.fixture(scope="module")
def core():
    return regulation_spec(ts=0.05, horizon=5).condense().core().row_scaled()


def test_nearly_dependent_active_sets_build_their_regions(core):
    """A row is constant only on its own scale: one scale for all rows called these regions'
    primal rows constant and the regions empty, which left holes in the partition."""
    dirs = ray_directions(core.p, np.random.default_rng(0))
    scale = max(1.0, float(np.abs(core.theta_ub).max()), float(np.abs(core.theta_lb).max()))
    for active in NEAR_DEPENDENT:
        region = build_region(core, active, dirs)
        assert region is not None, active
        assert region.radius > RADIUS_TOL * scale
        assert np.abs(region.lam_F).max() > 1e4  # the multiplier rows are the large ones
        # a real region: at its centre, its law is the QP's optimum
        u = exact(core, region.center)
        assert u is not None
        assert np.abs(region.law(region.center) - u).max() < 1e-6


def test_daqp_settles_points_where_the_polish_stalls(core):
    oracle = QPOracle(core)
    for theta in STALL_POINTS:
        theta = np.array(theta)
        rhs = core.W + core.E @ theta
        qp = oracle._qp
        qp.update(g=core.F.T @ theta, u=rhs, l=np.full(core.q, -1e20))
        qp.solve()
        assert qp.results.info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
        guess = np.array(qp.results.x)
        assert not polish(core, theta, oracle._tight(rhs, guess), guess).optimal  # the stall
        res = oracle.solve(theta)  # falls back on DAQP's guess, made exact
        assert res.optimal
        assert np.abs(res.u - exact(core, theta)).max() < 1e-7
        assert res.lam.min() >= -1e-9
