"""The certificate's layer test (controllers.mpqp.layer) and the dual method's checked rays: facets
left open between nearly parallel regions are settled in the full parameter space, a missing
region is never covered, and a QP is called infeasible only where it is."""

import numpy as np

from controllers.mpqp import partition, solve
from controllers.mpqp import solver as solver_module
from controllers.mpqp.certificate import Certifier
from controllers.mpqp.expand import Expander
from controllers.mpqp.lp import infeasibility_cut, least_violation
from controllers.mpqp.qp import QPStatus, dual_active_set
from controllers.mpqp.random_problems import random_mpqp
from controllers.mpqp.region import ray_directions
from heli_twin.mpc_problems import regulation_spec

#: on the regulation Ts 0.05 N 3 law, crossings of the walk (point, the region's set it starts
#: from) where the dual method said "infeasible" though an LP finds U with a least violation of
#: -5.8 and -2.1 (the rows it stopped on were dependent only nearly)
FALSE_RAYS = [
    ([0.02258756610194514, 1.0470536544160192, 6.282161774723871, -0.7852542667047401, -0.6877730160446415,
      0.035147416243705855], (8, 37, 40)),
    ([-0.02258756610194353, 1.0470536544160192, 6.282161774723871, 0.7852542667047401, -0.6877730160446389,
      0.03514741624370563], (11, 37, 40)),
    ([-0.4798456220046767, 0.5549302890719017, 6.281677970598457, 0.14070381292190132, -0.7852782411113661,
      0.030466755898145882], (0, 40)),
]


def _expander(core) -> Expander:
    step = solver_module.STEP_REL * float(np.linalg.norm(core.theta_ub - core.theta_lb))
    return Expander(core, ray_directions(core.p, np.random.default_rng(0)), step)


def test_the_layer_settles_facets_the_covering_test_leaves_open():
    """Random seed 372: three facets whose uncovered parts no region meets on the hyperplane (a
    wedge opens beyond it, other regions start 2-3 um beyond); the layer beyond them is covered
    by regions up to parts thinner than sliver_tol.  Without the layer test they stay open."""
    prob = random_mpqp(372)
    sol = solve(prob, strict=True)
    assert sol.info["complete"] and sol.info["certificate"]["layer"] >= 1
    core = prob.core().row_scaled()
    expander = _expander(core)
    walk = solver_module._Walk(expander, None)
    arrays = {name: getattr(sol, name) for name in sol.ARRAYS}
    without = Certifier(core, solver_module._sliver_tol(core), None,
                        solver_module._thin_pieces(expander, walk)).certify(arrays)
    assert not without.complete and without.layer == 0


def test_the_layer_never_covers_a_missing_region():
    """Take regions out of a complete partition (seed 12: n 3, p 8, 708 regions): the facets around
    each hole stay unsettled, and the layer test finds the dropped region's set at a point beyond
    them, queues it for the walk and leaves those rows to be tested again."""
    prob = random_mpqp(12)
    sol = solve(prob, strict=True)
    core = prob.core().row_scaled()
    arrays = {name: getattr(sol, name) for name in sol.ARRAYS}
    sets = partition.active_sets(arrays)
    rng = np.random.default_rng(3)
    for drop in rng.choice(len(sol), size=3, replace=False).tolist():
        walk = solver_module._Walk(_expander(core), None)
        certifier = Certifier(core, solver_module._sliver_tol(core), None, None,
                              local=solver_module._layer_questions(walk.expander, walk))
        keep = np.array([i for i in range(len(sol)) if i != drop])
        cert = certifier.certify(partition.take(arrays, keep))
        assert not cert.complete and cert.layer == 0
        assert sets[drop] in walk.next  # the QP beyond an open facet named it
        # the rows whose layer queued it are tested again on the next pass, not kept as open
        assert len(certifier._open) < len(cert.unsettled)


def test_the_infeasibility_cut_holds_on_the_feasible_set_and_cuts_the_point():
    prob = random_mpqp(9).core().row_scaled()
    rng = np.random.default_rng(0)
    thetas = rng.uniform(prob.theta_lb, prob.theta_ub, (300, prob.p))
    viol = np.array([least_violation(prob.G, prob.W + prob.E @ t) for t in thetas])
    inside, outside = thetas[viol <= 0], thetas[viol > 1e-6]
    assert len(inside) >= 20 and len(outside) >= 5
    for theta in outside[:5]:
        row, off = infeasibility_cut(prob.G, prob.W, prob.E, theta)
        assert abs(np.linalg.norm(row) - 1) < 1e-12 and row @ theta - off > 1e-9
        assert (inside @ row - off).max() <= 1e-9


def test_the_dual_method_calls_infeasible_only_where_no_u_is_feasible():
    """Where the rows it stopped on are dependent only nearly, its ray does not hold: the solver's
    QP chain then finds the exact optimum (daqp as the reference)."""
    core = regulation_spec(ts=0.05, horizon=3).condense().core().row_scaled()
    expander = _expander(core)
    for theta, start in FALSE_RAYS:
        theta = np.array(theta)
        assert least_violation(core.G, core.W + core.E @ theta) < -1.0  # U feasible by a margin
        assert dual_active_set(core, theta, start).status is not QPStatus.INFEASIBLE
        res = expander.optimum(theta, start)
        assert res.optimal
        rhs = core.W + core.E @ theta  # the KKT conditions, checked here (daqp finds no answer there)
        active = list(res.active)
        pull = core.G[active].T @ res.lam
        assert (core.G @ res.u - rhs).max() <= 1e-8 * (1 + np.abs(rhs).max())
        assert np.abs(core.G[active] @ res.u - rhs[active]).max() <= 1e-8 * (1 + np.abs(rhs).max())
        assert res.lam.min() >= -1e-9 * max(1.0, np.abs(res.lam).max())
        assert np.abs(core.H @ res.u + core.F.T @ theta + pull).max() <= 1e-8 * (1 + np.abs(pull).max())
