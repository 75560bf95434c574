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
