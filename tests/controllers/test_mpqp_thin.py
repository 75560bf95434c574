"""Thin pieces in the coverage certificate: regions thinner than the solver builds, which the
certificate takes in (as lower-dimensional pieces of the partition) where a facet's other side
is covered only through them."""

import numpy as np

from controllers.mpqp import partition, solve
from controllers.mpqp import solver as solver_module
from controllers.mpqp.certificate import Certifier
from controllers.mpqp.expand import Expander
from controllers.mpqp.random_problems import random_mpqp
from controllers.mpqp.region import ray_directions

from .test_mpqp_random import _exact_with_c

#: a problem (n 5, p 5) whose partition reaches some regions only through thinner ones
SEED = 6


def _certifier(core, thin: bool) -> Certifier:
    rng = np.random.default_rng(0)
    step = solver_module.STEP_REL * float(np.linalg.norm(core.theta_ub - core.theta_lb))
    expander = Expander(core, ray_directions(core.p, rng), step)
    walk = solver_module._Walk(expander, None)
    builder = solver_module._thin_pieces(expander, walk) if thin else None
    return Certifier(core, solver_module._sliver_tol(core), None, builder)


def test_thin_pieces_settle_the_facets_beyond_slivers_and_are_critical_regions():
    prob = random_mpqp(SEED)
    sol = solve(prob, strict=True)
    assert sol.info["complete"] and sol.info["thin"] >= 1
    core = prob.core().row_scaled()
    arrays = {name: getattr(sol, name) for name in sol.ARRAYS}

    without = _certifier(core, thin=False).certify(arrays)
    assert not without.complete  # the facets beyond the slivers are open without them

    certifier = _certifier(core, thin=True)
    cert = certifier.certify(arrays)
    assert cert.complete and cert.thin == sol.info["thin"]
    pieces = certifier.pieces()
    assert np.all(pieces["radius"] < cert.sliver_tol)
    own = set(partition.active_sets(arrays))
    assert not own & set(partition.active_sets(pieces))
    # every unsettled point of the certificate without pieces is within reach of a piece
    offsets = pieces["offsets"]
    for point in without.unsettled_at:
        worst = np.maximum.reduceat(pieces["A"] @ point - pieces["b"], offsets[:-1])
        assert worst.min() <= 1e-6, point.tolist()
    # each piece is a critical region: the QP's optimum at its centre is its law
    c = np.zeros(core.n) if core.c is None else core.c
    for i, centre in enumerate(pieces["center"]):
        u = _exact_with_c(core, centre, c)
        law = pieces["F"][i] @ centre + pieces["g"][i]
        assert u is not None and np.abs(law - u).max() <= 1e-7 * max(1.0, np.abs(u).max())


def test_later_passes_test_only_what_is_new():
    """A second certificate of the same partition settles every row from what the first found:
    no LP, no QP (the check callback, called before each LP test, is never called)."""
    prob = random_mpqp(SEED)
    sol = solve(prob)
    core = prob.core().row_scaled()
    arrays = {name: getattr(sol, name) for name in sol.ARRAYS}
    certifier = _certifier(core, thin=True)
    first = certifier.certify(arrays)
    calls = []
    certifier.check = lambda: calls.append(1)
    again = certifier.certify(arrays)
    assert again.summary() == first.summary() and calls == []


def test_a_dual_ray_puts_a_facet_on_the_feasible_sets_boundary_as_the_support_lp_does():
    """The facets the matching settles by a dual ray (no LP) are facets of K: the support LP
    (max a'theta over K) agrees on every one, on problems of both styles."""
    from controllers.mpqp.certificate import RAY, SUPPORT_TOL, _Support

    rays = 0
    for seed in (6, 8, 11):
        prob = random_mpqp(seed)
        sol = solve(prob)
        core = prob.core().row_scaled()
        certifier = _certifier(core, thin=True)
        certifier.certify({name: getattr(sol, name) for name in sol.ARRAYS})
        full, status = certifier.last, certifier.last_status
        support = _Support(core)
        for row in np.nonzero(status == RAY)[0].tolist():
            rays += 1
            a, b = full["A"][row], full["b"][row]
            assert support.excess(a, b) <= SUPPORT_TOL * max(1.0, abs(b))
    assert rays >= 50


def test_a_solve_without_the_certificate_says_it_was_not_checked():
    prob = random_mpqp(SEED)
    sol = solve(prob, certify=False)
    assert sol.info["complete"] is None and sol.info["certificate"] is None
    certified = solve(prob)
    assert certified.info["complete"] is True and len(certified) >= len(sol)
