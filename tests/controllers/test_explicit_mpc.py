import warnings

import numpy as np
import pytest

from controllers.errors import InvalidInputError, ShapeError
from controllers.explicit import ExplicitMPC
from controllers.mpc import dlqr
from controllers.online import OnlineMPC
from heli_twin.mpc_problems import Q, R, regulation_spec, tracking_spec


def _feasible_states(empc, n, seed):
    sol = empc.solution
    rng = np.random.default_rng(seed)
    pts = rng.uniform(sol.problem.theta_lb, sol.problem.theta_ub, size=(n, sol.problem.p))
    return [th for th in pts if sol.locate(th) >= 0]


def test_explicit_equals_online_regulation(reg_empc):
    online = OnlineMPC(regulation_spec())
    pts = _feasible_states(reg_empc, 2000, 0)
    assert len(pts) > 500
    for x in pts:
        np.testing.assert_allclose(reg_empc(x), online(x), atol=1e-6)


def test_explicit_equals_online_tracking(track_empc):
    online = OnlineMPC(tracking_spec(terminal_cost="q"), track_empc.reference)
    pts = _feasible_states(track_empc, 2000, 1)
    assert len(pts) > 500
    m, nx = track_empc.m, track_empc.nx
    for th in pts:
        du_e, r = track_empc.first_move(th)
        du_o = online.first_move(th)
        assert r >= 0
        np.testing.assert_allclose(du_e, du_o, atol=1e-6)
    assert nx == 6 and m == 2


def test_tracking_theta_and_delta_u(track_empc):
    track_empc.reset()
    x = np.zeros(6)
    u1 = track_empc(x, 0.0)
    th = track_empc.theta(x, 0.0)
    np.testing.assert_allclose(th[6:8], u1)  # u(k-1) is remembered
    np.testing.assert_allclose(th[8:], np.radians([7.5, 0, 30]))
    track_empc.reset()


def test_unconstrained_region_is_the_lqr_law(reg_empc):
    """Near hover no constraint is active: the N=1 MPC with P = DARE is exactly LQR."""
    from heli_twin.linear import LinearModel
    from heli_twin.params import HeliParams

    lin = LinearModel.from_params(HeliParams(), 0.5)
    _, K = dlqr(lin.a, lin.b, Q, R)
    x = np.radians([0.5, -0.3, 1.0, 0.2, 0.1, -0.2])
    np.testing.assert_allclose(reg_empc(x), -K @ x, rtol=1e-8, atol=1e-10)


def test_beyond_the_box_is_clamped_and_outside_the_feasible_set_is_flagged(reg_empc):
    reg_empc.reset()
    lo, hi = reg_empc.theta_box
    x = np.radians([40.0, 0, 0, 0, 0, 0])  # beyond the 27.5 deg elevation bound: read at the box's face
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        u = reg_empc(x)
    np.testing.assert_allclose(u, reg_empc(np.clip(x, lo, hi)), atol=1e-12)
    assert reg_empc.outside_count == 0
    # a state inside the box that no region holds (the hard bounds cannot be kept from it)
    rng = np.random.default_rng(0)
    pts = rng.uniform(lo, hi, size=(20_000, lo.size))
    x = next(th for th in pts if reg_empc.tree.locate(th) < 0)
    with pytest.warns(RuntimeWarning, match="nearest region"):
        u = reg_empc(x)
    assert reg_empc.outside_count == 1 and np.all(np.isfinite(u))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # warned once per run, counted every time
        reg_empc(x)
    assert reg_empc.outside_count == 2
    reg_empc.reset()
    assert reg_empc.outside_count == 0


def test_sequential_search_gives_the_same_law(tmp_path):
    seq = ExplicitMPC(regulation_spec(), search="sequential", cache=tmp_path / "r.npz")
    tree = ExplicitMPC(regulation_spec(), cache=tmp_path / "r.npz")
    assert tree.from_cache
    for x in _feasible_states(tree, 500, 3):
        np.testing.assert_array_almost_equal(seq(x), tree(x), decimal=12)


def test_evaluate_batch(reg_empc):
    pts = np.array(_feasible_states(reg_empc, 300, 4))
    batch = reg_empc.evaluate_batch(pts)
    for x, u in zip(pts, batch):
        np.testing.assert_allclose(u, reg_empc.first_move(x)[0], atol=1e-12)
    out = reg_empc.evaluate_batch(np.full((1, 6), 10.0))
    assert np.all(np.isnan(out))


def test_bad_state_and_missing_reference(reg_empc):
    with pytest.raises(ShapeError):
        reg_empc(np.zeros(5))
    with pytest.raises(InvalidInputError):
        reg_empc(np.array([np.nan] * 6))
    with pytest.raises(InvalidInputError, match="reference"):
        OnlineMPC(tracking_spec())
    with pytest.raises(InvalidInputError, match="search"):
        ExplicitMPC(regulation_spec(), search="hash")


def test_terminal_options_change_the_partition():
    from controllers.mpqp import solve

    n_q = len(solve(regulation_spec(terminal_cost="q").condense()))
    assert n_q == 45  # PPOPT 1.6.12 finds 45
    with pytest.raises(InvalidInputError):
        regulation_spec(terminal_cost="zero")


def test_a_second_process_waits_for_the_law_being_solved_and_loads_it(tmp_path):
    """While one process holds a law's build lock (here: this test, solving it), another that
    asks for the same law waits (it says so on its log), then loads the solution and tree written
    meanwhile instead of solving and building them again."""
    import subprocess
    import sys

    from controllers import build_lock

    cache = tmp_path / "r.npz"
    script = ("import logging; logging.basicConfig(level=logging.INFO); "
              "from controllers.explicit import ExplicitMPC; "
              "from heli_twin.mpc_problems import regulation_spec; "
              f"c = ExplicitMPC(regulation_spec(), cache={str(cache)!r}); print(c.from_cache, c.n_regions)")
    with build_lock.building(cache):
        proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        assert proc.stderr is not None
        seen = []
        for line in proc.stderr:  # until it reports that it waits on the lock (or exits)
            seen.append(line)
            if "waiting for another process that builds r.npz" in line:
                break
        assert proc.poll() is None, seen
        own = ExplicitMPC(regulation_spec(), cache=None)
        own.solution.save(cache)
        own.tree.save(cache.with_suffix(".tree.npz"), own.solution)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err[-2000:]
    assert out.split() == ["True", str(own.n_regions)]
    assert not build_lock.lock_path(cache).read_text()  # a lock file holds nothing
