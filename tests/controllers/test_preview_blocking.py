"""Reference preview and move blocking: the condensed problem against a direct simulation of the
cost and the constraints, the explicit laws against daqp, the law's parameter from the reference
of the coming stages, the closed loop of a blocked law stable, bad options refused."""

import numpy as np
import pytest

from controllers.errors import InvalidInputError
from controllers.explicit import ExplicitMPC
from controllers.mpc import check_blocks, delta_u_system, dlqr, ramp_weights, steady_state_map
from controllers.mpqp import solve
from heli_twin import mpc_problems as problems
from heli_twin.params import HeliParams

from .conftest import exact

LAB = HeliParams.profile("lab")


def _objective(prob, theta, v):
    """The mpQP's objective without its theta-only constant: 1/2 v'Hv + theta'F v (+ c'v)."""
    c = 0.0 if prob.c is None else float(prob.c @ v)
    return 0.5 * v @ prob.H @ v + theta @ prob.F @ v + c


def _simulated_cost(theta, du, horizon, form):
    """The tracking cost of the Delta-u sequence ``du`` (N x 2) from ``theta`` simulated on the
    lab design model (lag states, disturbance), each stage against its own set point: sum over
    k = 1..N-1 of |x_k - x_s(r_k, d)|_Q, the terminal |[x_N - x_s, u_{N-1} - u_s]|_P and |du|_R."""
    a, b, bd = problems._discrete(LAB, 0.5, lag=True)
    n = a.shape[0]
    cr = np.zeros((2, n))
    cr[0, 0] = cr[1, 2] = 1.0
    mxr, mxd, mur, mud = steady_state_map(a, b, bd, cr)
    q = np.zeros((n, n))
    q[:6, :6] = problems.Q
    p_e = dlqr(*delta_u_system(a, b, q), problems.R)[0]
    x, u, ref, d = theta[:n], theta[n:n + 2], theta[n + 2:-3], theta[-3:]
    if form == "window":
        steps = ref.reshape(-1, 2)
        r = [steps[min(k, len(steps)) - 1] for k in range(1, horizon + 1)]
    else:  # ramp: (r_0, slope)
        r = [ref[:2] + k * ref[2:] for k in range(1, horizon + 1)]
    cost = 0.0
    for k in range(horizon):
        u = u + du[k]
        x = a @ x + b @ u + bd @ d
        cost += du[k] @ problems.R @ du[k]
        xs, us = mxr @ r[k] + mxd @ d, mur @ r[k] + mud @ d
        if k < horizon - 1:
            cost += (x - xs) @ q @ (x - xs)
        else:
            e = np.concatenate([x - xs, u - us])
            cost += e @ p_e @ e
    return cost


@pytest.mark.parametrize("form, steps", [("window", None), ("window", 2), ("ramp", None)])
def test_each_stage_is_costed_against_its_own_set_point(form, steps):
    spec = problems.tracking_spec(LAB, horizon=3, offset_free=True, lag=True, preview=form,
                                  preview_steps=steps)
    prob = spec.condense()
    name = "preview" if form == "window" else "ramp"
    assert dict(spec.layout)[name] == (2 * (steps or 3) if form == "window" else 4)
    rng = np.random.default_rng(3)
    for _ in range(5):
        theta = rng.uniform(prob.theta_lb, prob.theta_ub)
        v1, v2 = rng.normal(size=(2, prob.n))
        # the mpQP's objective differs between two moves as the simulated cost does
        want = (_simulated_cost(theta, v1.reshape(3, 2), 3, form)
                - _simulated_cost(theta, v2.reshape(3, 2), 3, form))
        got = _objective(prob, theta, v1) - _objective(prob, theta, v2)
        assert got == pytest.approx(want, rel=1e-9, abs=1e-9)


def _rows(prob, theta, v):
    return prob.G @ v - prob.E @ theta - prob.W


@pytest.mark.parametrize("tracking", [False, True])
def test_a_blocked_problem_is_the_full_one_with_the_moves_held(tracking):
    make = problems.tracking_spec if tracking else problems.regulation_spec
    full = make(LAB, horizon=5, offset_free=True, lag=True)
    blocked = make(LAB, horizon=5, offset_free=True, lag=True, blocks=(1, 2, 2))
    pf, pb = full.condense(), blocked.condense()
    assert pb.n == 3 * 2 and pf.n == 5 * 2 and pb.p == pf.p
    T = blocked.block_map()
    rng = np.random.default_rng(5)
    for _ in range(5):
        theta = rng.uniform(pf.theta_lb, pf.theta_ub)
        vb = rng.normal(size=pb.n)
        v = T @ vb
        if tracking:  # Delta u at each block's first stage only: u held over the block
            assert np.all(v.reshape(5, 2)[[2, 4]] == 0)
        else:
            np.testing.assert_array_equal(v.reshape(5, 2)[1], v.reshape(5, 2)[2])
        assert _objective(pb, theta, vb) == pytest.approx(_objective(pf, theta, v), rel=1e-12, abs=1e-9)
        # every constraint row of the blocked problem is one of the full problem's at V = T V_b
        rf, rb = _rows(pf, theta, v), _rows(pb, theta, vb)
        assert all(np.min(np.abs(rf - x)) <= 1e-9 * (1 + abs(x)) for x in rb)
        assert rb.max() == pytest.approx(rf.max(), abs=1e-9)


@pytest.mark.parametrize("kw", [dict(preview="ramp", horizon=2), dict(preview="window", horizon=2),
                                dict(blocks=(1, 3), horizon=4)])
def test_preview_and_blocked_laws_are_exact_against_daqp(kw):
    spec = problems.tracking_spec(LAB, offset_free=True, lag=True, soft_states=True, paper_state_bounds=False,
                                  motor_volts=True, compensate=True, **kw)
    sol = solve(spec.condense(), progress=False)
    assert sol.info["complete"] is True
    prob = sol.problem
    rng = np.random.default_rng(11)
    pts = rng.uniform(prob.theta_lb, prob.theta_ub, size=(400, prob.p))
    for th in pts:
        i = sol.locate(th)
        assert i >= 0  # soft: every theta of the box has a region
        np.testing.assert_allclose(sol.evaluate(th)[:2], exact(prob, th)[:2], atol=1e-7)


def test_the_law_reads_the_reference_of_the_coming_stages():
    spec = problems.tracking_spec(LAB, horizon=3, offset_free=True, lag=True, preview="window")
    from heli_twin.mpc_problems import observer

    def ref(t):
        return np.array([0.01 * t, -0.02 * t])

    obs = observer(LAB, lag=True, block=250)
    law = ExplicitMPC.__new__(ExplicitMPC)  # the parameter only: no solve
    from controllers.law import MPCLaw

    MPCLaw.__init__(law, spec, ref, observer=obs, period_s=0.5)
    theta = law.theta(np.zeros(3), t=2.0)
    sl = law._slices["preview"]
    np.testing.assert_allclose(theta[sl], np.concatenate([ref(2.5), ref(3.0), ref(3.5)]))
    ramp_spec = problems.tracking_spec(LAB, horizon=3, offset_free=True, lag=True, preview="ramp")
    MPCLaw.__init__(law, ramp_spec, ref, observer=obs, period_s=0.5)
    theta = law.theta(np.zeros(3), t=2.0)
    # a reference on a line: r_0 is the reference now, the slope its change per stage
    np.testing.assert_allclose(theta[law._slices["ramp"]], np.concatenate([ref(2.0), ref(0.5) - ref(0.0)]),
                               atol=1e-12)
    with pytest.raises(InvalidInputError, match="period_s"):
        MPCLaw.__init__(law, ramp_spec, ref, observer=obs)


def test_ramp_weights_fit_a_line_and_bound_the_box():
    for n in (1, 2, 3, 6):
        alpha, beta = ramp_weights(n)
        k = np.arange(1, n + 1)
        r = 0.3 + 0.05 * k if n > 1 else np.array([0.35])
        assert alpha @ r == pytest.approx(0.3 if n > 1 else 0.35)
        assert beta @ r == pytest.approx(0.05 if n > 1 else 0)
    spec = problems.tracking_spec(LAB, horizon=6, offset_free=True, lag=True, preview="ramp")
    lo, hi = spec.theta_lb, spec.theta_ub
    sl = slice(10, 14)
    rng = np.random.default_rng(0)
    alpha, beta = ramp_weights(6)
    box = np.radians([27.5, 360.0])
    for _ in range(500):  # any set points within their box fit a line within the law's box
        r = rng.uniform(-box, box, size=(6, 2))
        fit = np.concatenate([alpha @ r, beta @ r])
        assert np.all(lo[sl] - 1e-12 <= fit) and np.all(fit <= hi[sl] + 1e-12)


@pytest.mark.parametrize("tracking", [False, True])
def test_the_unconstrained_blocked_law_is_stable(tracking):
    """The law around its set point (the region of the origin: no bound active) closes a stable
    loop on the design model, for a 3 s horizon in blocks (1, 5)."""
    make = problems.tracking_spec if tracking else problems.regulation_spec
    spec = make(LAB, horizon=6, offset_free=True, lag=True, blocks=(1, 5))
    prob = spec.condense()
    gain = -np.linalg.solve(prob.H, prob.F.T)[:2]  # first move of the unconstrained optimum
    n = 8 + (2 if tracking else 0)  # x (with the lag states) and u(k-1): the loop's dynamic part
    closed = spec.Az + spec.Bz @ gain
    radius = max(abs(np.linalg.eigvals(closed[:n, :n])))
    assert radius < 0.99


def test_bad_blocks_and_previews_are_refused():
    assert check_blocks(None, 3) == (1, 1, 1)
    with pytest.raises(InvalidInputError, match="sum to N"):
        check_blocks((1, 2), 4)
    with pytest.raises(InvalidInputError, match="whole numbers"):
        check_blocks((1, 0, 3), 4)
    with pytest.raises(InvalidInputError, match="not of regulation"):
        problems._offset_free(LAB, 0.5, 2, "lqr", True, delta_u=False, preview="ramp")
    with pytest.raises(InvalidInputError, match="1..N = 2"):
        problems.tracking_spec(LAB, offset_free=True, lag=True, preview="window", preview_steps=3)
    with pytest.raises(InvalidInputError, match="offset-free tracking"):
        problems.tracking_spec(LAB, preview="window")
    with pytest.raises(InvalidInputError, match="needs N >= 2"):  # a line through one set point
        problems.tracking_spec(LAB, horizon=1, offset_free=True, lag=True, preview="ramp")


def _plan_values(spec, theta, v):
    """(Cx z_k for k = 1..N, u_k for k = 0..N-1) of the plan ``v`` (the unblocked decisions) from
    ``theta``: two N x rows arrays."""
    z = spec.theta_map @ theta if spec.theta_map is not None else theta
    states, inputs = [], []
    for k in range(spec.N):
        vk = v[2 * k:2 * k + 2]
        inputs.append(spec.Cu_z @ z + spec.Cu_v @ vk)
        z = spec.Az @ z + spec.Bz @ vk
        states.append(spec.Cx @ z)
    return np.array(states), np.array(inputs)


@pytest.mark.parametrize("tracking", [False, True])
def test_a_constraint_horizon_bounds_its_first_stages_only(tracking):
    """With N_c = 2 of N = 5 (blocks 1+1+3) the rows are the full problem's less the state bounds
    of stages 3..5 and the input bounds of the third block: every row is one of the full
    problem's, as many fewer as those bounds; a plan that breaks a bound of the first stages
    (x_1, x_2, u_0, u_1) is infeasible, and some that break only later ones are feasible; N_c = N
    is the full problem row for row, and the cost does not change."""
    make = problems.tracking_spec if tracking else problems.regulation_spec
    kw = dict(horizon=5, offset_free=True, lag=True, blocks=(1, 1, 3))
    full, short = make(LAB, **kw), make(LAB, constraint_horizon=2, **kw)
    pf, ps = full.condense(), short.condense()
    same = make(LAB, constraint_horizon=5, **kw).condense()
    np.testing.assert_array_equal(same.G, pf.G)
    np.testing.assert_array_equal(same.W, pf.W)
    np.testing.assert_array_equal(pf.H, ps.H)
    rows_f = np.hstack([pf.G, pf.E, pf.W[:, None]])
    for row in np.hstack([ps.G, ps.E, ps.W[:, None]]):  # to round-off: BLAS may sum in another order
        assert np.min(np.abs(rows_f - row).max(axis=1)) <= 1e-12 * (1.0 + np.abs(row).max())
    finite = np.isfinite(full.x_ub)
    assert pf.G.shape[0] - ps.G.shape[0] == 2 * int(finite.sum()) * 3 + 2 * 2
    T = full.block_map()
    rng = np.random.default_rng(3)
    seen = {"late": 0, "early": 0}
    for _ in range(400):
        theta = 0.3 * rng.uniform(pf.theta_lb, pf.theta_ub)
        vb = rng.normal(scale=2.0, size=pf.n)
        x, u = _plan_values(full, theta, T @ vb)
        x_over = np.abs(x[:, finite]) > full.x_ub[finite] + 1e-9
        u_over = (u > full.u_ub + 1e-9) | (u < full.u_lb - 1e-9)
        short_ok = bool(np.all(_rows(ps, theta, vb) <= 1e-9))
        if x_over[:2].any() or u_over[:2].any():
            seen["early"] += 1
            assert not short_ok
        elif (x_over[2:].any() or u_over[2:].any()) and short_ok:
            seen["late"] += 1
            assert not np.all(_rows(pf, theta, vb) <= 1e-9)
    assert seen["late"] > 5 and seen["early"] > 5


def test_a_constraint_horizon_law_is_exact_and_covers_its_box():
    spec = problems.regulation_spec(LAB, horizon=6, offset_free=True, lag=True, soft_states=True,
                                    blocks=(1, 1, 4), constraint_horizon=1, motor_volts=True, compensate=True)
    sol = solve(spec.condense(), progress=False)
    assert sol.info["complete"] is True
    prob = sol.problem
    pts = np.random.default_rng(12).uniform(prob.theta_lb, prob.theta_ub, size=(300, prob.p))
    for th in pts:
        assert sol.locate(th) >= 0
        np.testing.assert_allclose(sol.evaluate(th)[:2], exact(prob, th)[:2], atol=1e-7)


def test_bad_constraint_horizons_are_refused():
    from controllers.mpc import check_constraint_horizon
    from heli_twin.baselines import MPCDesign

    assert check_constraint_horizon(None, 4) == 4 and check_constraint_horizon(2, 4) == 2
    for bad in (0, 5, 1.5, True):
        with pytest.raises(InvalidInputError, match="constraint horizon"):
            check_constraint_horizon(bad, 4)
    with pytest.raises(InvalidInputError, match="longer than the horizon N = 4"):
        MPCDesign(horizon=4, constraint_horizon=5)
    with pytest.raises(InvalidInputError, match="longer than the horizon N = 6"):
        MPCDesign(blocks=(1, 5), constraint_horizon=7)
    with pytest.raises(InvalidInputError, match="constraint_horizon must be"):
        MPCDesign(constraint_horizon=0)


@pytest.mark.parametrize("tracking", [False, True])
def test_offset_blocking_plans_are_full_plans_with_the_offsets_held(tracking):
    """Under offset blocking every plan is one of the full problem's, V = Mc C_b + Mth theta: each
    move after the first is -K z_k plus its block's offset, the objectives differ by a term of
    theta alone, and every row is one of the full problem's at V."""
    make = problems.tracking_spec if tracking else problems.regulation_spec
    kw = dict(horizon=6, offset_free=True, lag=True)
    full = make(LAB, **kw)
    blocked = make(LAB, blocks=(1, 2, 3), block_offsets=True, **kw)
    pf, pb = full.condense(), blocked.condense()
    assert pb.n == 3 * 2 and pb.p == pf.p
    Mc, Mth = blocked._offset_map(blocked._prediction())
    K = blocked.lqr_gain()
    rng = np.random.default_rng(8)
    theta = rng.uniform(pf.theta_lb, pf.theta_ub)
    gaps = []
    for _ in range(4):
        cb = rng.normal(size=pb.n)
        v = Mc @ cb + Mth @ theta
        z, offsets = theta.copy(), []
        for k in range(6):
            offsets.append(v[2 * k:2 * k + 2] + (K @ z if k else 0.0))
            z = full.Az @ z + full.Bz @ v[2 * k:2 * k + 2]
        np.testing.assert_allclose(offsets[0], cb[:2], atol=1e-9)
        for k, j in ((1, 1), (2, 1), (3, 2), (4, 2), (5, 2)):
            np.testing.assert_allclose(offsets[k], cb[2 * j:2 * j + 2], atol=1e-8)
        gaps.append(_objective(pf, theta, v) - _objective(pb, theta, cb))
        rf, rb = _rows(pf, theta, v), _rows(pb, theta, cb)
        assert all(np.min(np.abs(rf - x)) <= 1e-8 * (1 + abs(x)) for x in rb)
    assert np.ptp(gaps) <= 1e-8 * (1 + abs(gaps[0]))  # the same objective up to a term of theta


@pytest.mark.parametrize("tracking", [False, True])
def test_the_unconstrained_offset_blocked_law_is_the_lqr_law(tracking):
    """Where no bound is active an offset-blocked law moves as the full horizon's law (the LQR
    law), whatever its blocks; a move-blocked law does not."""
    make = problems.tracking_spec if tracking else problems.regulation_spec
    kw = dict(horizon=6, offset_free=True, lag=True)

    def first_gain(spec):
        prob = spec.condense()
        return -np.linalg.solve(prob.H, prob.F.T)[:2]

    full = first_gain(make(LAB, **kw))
    for blocks in ((1, 5), (1, 2, 3)):
        np.testing.assert_allclose(first_gain(make(LAB, blocks=blocks, block_offsets=True, **kw)), full,
                                   atol=1e-7 * np.abs(full).max())
    moved = first_gain(make(LAB, blocks=(1, 5), **kw))
    assert np.abs(moved - full).max() > 1e-3 * np.abs(full).max()


def test_an_offset_blocked_law_is_exact_and_covers_its_box():
    spec = problems.tracking_spec(LAB, horizon=6, offset_free=True, lag=True, soft_states=True,
                                  paper_state_bounds=False, motor_volts=True, compensate=True, preview="ramp",
                                  blocks=(1, 2, 3), block_offsets=True, constraint_horizon=2)
    sol = solve(spec.condense(), progress=False)
    assert sol.info["complete"] is True
    prob = sol.problem
    for th in np.random.default_rng(13).uniform(prob.theta_lb, prob.theta_ub, size=(300, prob.p)):
        assert sol.locate(th) >= 0
        np.testing.assert_allclose(sol.evaluate(th)[:2], exact(prob, th)[:2], atol=1e-7)


def test_bad_offset_blockings_are_refused():
    from heli_twin.baselines import MPCDesign

    with pytest.raises(InvalidInputError, match="first block of one stage"):
        spec = problems.regulation_spec(LAB, horizon=4, offset_free=True, blocks=(2, 2), block_offsets=True)
        spec.condense()
    with pytest.raises(InvalidInputError, match="give blocks too"):
        problems.regulation_spec(LAB, horizon=4, offset_free=True, block_offsets=True)
    with pytest.raises(InvalidInputError, match="first is one stage"):
        MPCDesign(blocks=(3, 3), block_offsets=True)
