"""The walk's compiled step (controllers.mpqp.expand_kernel) gives what the step-by-step path
gives: the same regions, guesses, points and QP answers per active set, and the same partition."""

import warnings

import numpy as np

from controllers.mpqp import random_mpqp, solve
from controllers.mpqp.expand import Expander


def _same(a, b) -> None:
    assert (a.region is None) == (b.region is None)
    if a.region is not None:
        for name in ("A", "b", "kind", "F", "g", "lam_F", "lam_g", "center", "facet_points"):
            np.testing.assert_array_equal(getattr(a.region, name), getattr(b.region, name), err_msg=name)
        assert a.region.active == b.region.active and a.region.radius == b.region.radius
    assert a.guesses == b.guesses and a.exact == b.exact and a.stats == b.stats
    if a.guesses:
        np.testing.assert_array_equal(a.guess_points, b.guess_points)


def test_compiled_step_equals_stepwise(monkeypatch):
    prob = random_mpqp(12)  # n 3, p 8, q 25: about 700 regions
    sol = solve(prob, progress=False)
    assert sol.info["complete"]
    core = prob.core().row_scaled()
    rng = np.random.default_rng(0)
    from controllers.mpqp.region import ray_directions

    exp = Expander(core, ray_directions(core.p, rng), 1e-7)
    sets = [tuple(int(i) for i in row[:k]) for row, k in zip(sol.active, sol.active_len)]
    for s in sets[:300]:
        _same(exp.expand(s), exp.expand_stepwise(s))
    # sets that build no region (a member dropped) give the same QP answers at the given points
    for s in sets[:40]:
        if s:
            sub, point = s[1:], sol.center[sets.index(s)]
            _same(exp.expand(sub, [point]), exp.expand_stepwise(sub, [point]))
    monkeypatch.setattr(Expander, "expand", Expander.expand_stepwise)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        stepwise = solve(prob, progress=False)
    assert stepwise.digest == sol.digest and len(stepwise) == len(sol)


def test_a_facet_on_the_feasible_sets_boundary_is_told_by_its_dual_ray_without_a_qp():
    """U >= 1 and U <= theta: K is theta >= 1.  The region of {U >= 1} has the facet theta = 1,
    where U <= theta joins a set whose row spans it with alpha = -1: no member can leave, the
    QP beyond is infeasible (its dual ray), so the walk counts a boundary and solves no QP."""
    from controllers.mpqp import MPQP
    from controllers.mpqp.region import ray_directions

    prob = MPQP(np.eye(1), np.zeros((1, 1)), np.array([[1.0], [-1.0]]), np.array([0.0, -1.0]),
                np.array([[1.0], [0.0]]), np.array([-5.0]), np.array([5.0]))
    core = prob.core().row_scaled()
    exp = Expander(core, ray_directions(1, np.random.default_rng(0)), 1e-7)
    res = exp.expand((1,))
    assert res.region is not None and res.region.kind.tolist() == [0]
    assert res.stats == {"guess_ok": 0, "qp_solves": 0, "boundary": 1}
    sol = solve(prob, progress=False)
    assert len(sol) == 1 and sol.info["complete"] and sol.info["qp_solves"] == 1  # the start point's


def test_every_facet_the_walk_calls_a_boundary_by_a_dual_ray_has_an_infeasible_qp_beyond():
    """On problems of the field's class the flag is checked against an LP: at every crossing
    point of a GUESS_RAY facet, no U satisfies the constraints."""
    from controllers.mpqp import expand_kernel, region_kernel
    from controllers.mpqp.lp import least_violation
    from controllers.mpqp.region import box_scale, ray_directions
    from controllers.tolerances import RADIUS_TOL, ROW_TOL

    rays = 0
    for seed in (12, 19, 20):
        prob = random_mpqp(seed)
        sol = solve(prob, progress=False)
        core = prob.core().row_scaled()
        dirs = ray_directions(core.p, np.random.default_rng(0))
        head = (core.GHi, core.HiF, core.GHiG, core.GHiF, core.G, core.W, core.E, core.theta_lb,
                core.theta_ub)
        for row, k in zip(sol.active[:200], sol.active_len[:200]):
            res = expand_kernel.expand(*head, row[:k].astype(np.int64), dirs, ROW_TOL, RADIUS_TOL,
                                       box_scale(core), core.H, core.Ft, 1e-7, 1e-9)
            across, in_box, flags = res[11], res[12], res[14]
            for r in in_box[flags == region_kernel.GUESS_RAY]:
                rays += 1
                assert least_violation(core.G, core.W + core.E @ across[r]) > 1e-12
    assert rays >= 20, rays


def test_guesses_of_built_regions_are_left_out_and_the_partition_stays(monkeypatch):
    """``skip`` leaves out exactly the guesses whose set's key is in it (the key is the
    certificate's hash of the set), with their points, and nothing else; the walk, which skips
    the sets that built a region, finds the partition it finds with nothing skipped."""
    from controllers.mpqp import certificate_kernel
    from controllers.mpqp import solver as solver_module
    from controllers.mpqp.region import ray_directions

    prob = random_mpqp(12)
    sol = solve(prob, progress=False)
    keys = certificate_kernel.set_hashes(sol.active, sol.active_len)
    for row, k, key in zip(sol.active[:50], sol.active_len[:50], keys[:50]):
        assert int(certificate_kernel.set_key(row[:k].copy())) == int(key)
    core = prob.core().row_scaled()
    exp = Expander(core, ray_directions(core.p, np.random.default_rng(0)), 1e-7)
    first = tuple(int(i) for i in sol.active[0, :sol.active_len[0]])
    whole = exp.expand(first)
    assert len(whole.guesses) >= 4
    drop = {int(certificate_kernel.set_key(np.asarray(g, dtype=np.int64))) for g in whole.guesses[::2]}
    part = exp.expand(first, skip=drop)
    assert part.guesses == whole.guesses[1::2] and part.stats == whole.stats
    np.testing.assert_array_equal(part.guess_points, whole.guess_points[1::2])
    sizes = []
    expand_round = solver_module._Rounds.expand

    def counted(self, items, check, skip=None):
        sizes.append(len(skip))
        return expand_round(self, items, check, skip)

    monkeypatch.setattr(solver_module._Rounds, "expand", counted)
    assert solve(prob, progress=False, threads=1).digest == sol.digest
    assert sizes[0] == 0 and sizes == sorted(sizes) and sizes[-1] > 600  # every built set's key

    def nothing_skipped(self, items, check, skip=None):
        return expand_round(self, items, check, None)

    monkeypatch.setattr(solver_module._Rounds, "expand", nothing_skipped)
    assert solve(prob, progress=False, threads=1).digest == sol.digest
