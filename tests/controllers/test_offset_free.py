"""Offset-free MPC: the target calculation, the Kalman observer, the augmented laws against daqp,
soft state bounds as an exact penalty, and the tracking law's LQR terminal cost."""

import dataclasses

import numpy as np
import pytest

from controllers.errors import InvalidInputError, ShapeError
from controllers.mpc import steady_state_map
from controllers.mpqp import solve
from controllers.observer import KalmanObserver
from heli_twin import mpc_problems as problems
from heli_twin.params import HeliParams

from .conftest import exact


@pytest.fixture(scope="module")
def reg_of():
    spec = problems.regulation_spec(offset_free=True)
    return spec, solve(spec.condense(), progress=False)


def _inside(sol, n, seed):
    prob = sol.problem
    rng = np.random.default_rng(seed)
    pts = rng.uniform(prob.theta_lb, prob.theta_ub, size=(n, prob.p))
    return [th for th in pts if sol.locate(th) >= 0]


def test_target_is_a_steady_state_on_the_set_points():
    a, b, bd = problems._discrete(HeliParams.profile("lab"), 0.5, lag=True)
    cr = np.zeros((2, 8))
    cr[0, 0] = cr[1, 2] = 1.0
    Mxr, Mxd, Mur, Mud = steady_state_map(a, b, bd, cr)
    rng = np.random.default_rng(0)
    for _ in range(20):
        r, d = rng.normal(size=2), rng.normal(size=3)
        xs, us = Mxr @ r + Mxd @ d, Mur @ r + Mud @ d
        np.testing.assert_allclose(a @ xs + b @ us + bd @ d, xs, atol=1e-12)
        np.testing.assert_allclose(cr @ xs, r, atol=1e-12)
    with pytest.raises(InvalidInputError, match="as many tracked outputs"):
        steady_state_map(a, b, bd, cr[:1])
    with pytest.raises(InvalidInputError, match="transmission zero"):  # pitch rate: no steady state
        steady_state_map(a, b, bd, np.eye(8)[[0, 4]])


def test_offset_free_regulation_law_is_exact(reg_of):
    """The explicit law of the augmented problem (theta = [x, d]) equals daqp to 1e-9."""
    spec, sol = reg_of
    prob = sol.problem
    assert dict(spec.layout) == {"x": 6, "d": 3} and len(sol) == 55
    pts = _inside(sol, 3000, 1)
    assert len(pts) > 300
    for th in pts[:600]:
        np.testing.assert_allclose(sol.evaluate(th)[:2], exact(prob, th)[:2], atol=1e-9)


def test_soft_state_bounds_are_an_exact_penalty(reg_of):
    """With the slack the law covers the whole box; where the hard problem is feasible the soft
    law gives the hard law's move (the penalty is exact)."""
    _, hard = reg_of
    soft = solve(problems.regulation_spec(offset_free=True, soft_states=True).condense(), progress=False)
    assert len(soft) > len(hard)
    rng = np.random.default_rng(2)
    pts = rng.uniform(soft.problem.theta_lb, soft.problem.theta_ub, size=(3000, soft.problem.p))
    located = [soft.locate(th) for th in pts]
    assert min(located) >= 0  # feasible everywhere: no nearest-region fallback
    both = [th for th in pts if hard.locate(th) >= 0]
    assert len(both) > 300
    for th in both:
        np.testing.assert_allclose(soft.evaluate(th)[:2], hard.evaluate(th)[:2], atol=1e-7)
    for th in pts[:300]:
        np.testing.assert_allclose(soft.evaluate(th)[:2], exact(soft.problem, th)[:2], atol=1e-8)


def test_tracking_terminal_cost_lqr_and_paper():
    lqr = problems.tracking_spec()
    q = problems.tracking_spec(terminal_cost="q")
    assert not np.allclose(lqr.Pz, q.Pz) and np.allclose(q.Pz, q.Qz)
    # the LQR terminal cost of the error system: a constant reference is invisible to it
    z = np.concatenate([np.radians([5.0, 0, 20.0, 0, 0, 0]), [0, 0], np.radians([5.0, 0, 20.0])])
    assert z @ lqr.Pz @ z == pytest.approx(0.0, abs=1e-9)
    assert np.min(np.linalg.eigvalsh(lqr.Pz)) > -1e-9


def test_observer_block_fold_equals_sample_recursion():
    lab = HeliParams.profile("lab")
    folded, stepped = (problems.observer(lab, lag=True, block=250) for _ in range(2))
    rng = np.random.default_rng(3)
    y = np.cumsum(rng.normal(size=(1001, 3)) * 1e-3, axis=0)
    for k in range(1001):
        folded.observe(y[k])
        stepped.step(y[k])
        if k % 250 == 0 or k % 97 == 0:  # a fold at the block length and at odd counts
            np.testing.assert_allclose(np.concatenate(folded.estimate()), np.concatenate(stepped.estimate()),
                                       atol=1e-12)
            u = rng.normal(size=2)
            folded.set_input(u)
            stepped.set_input(u)


def test_observer_converges_to_a_constant_disturbance():
    """Fed the model's own outputs under a constant acceleration on elevation, the filter finds
    the disturbance and the state (paper profile, 500 Hz)."""
    params = HeliParams.profile("paper")
    obs = problems.observer(params, block=1)
    a, b, bd = problems._discrete(params, 1.0 / params.sample_rate_hz, lag=False)
    x, d = np.zeros(6), np.array([0.3, 0.0, 0.0])
    for _ in range(10_000):  # 20 s
        obs.observe(x[:3])
        x = a @ x + bd @ d
    xh, dh = obs.estimate()
    np.testing.assert_allclose(dh, d, atol=2e-3)
    np.testing.assert_allclose(xh[3:], x[3:], atol=2e-3)


def test_observer_rejects_bad_models():
    a, b = np.eye(2), np.ones((2, 1))
    with pytest.raises(InvalidInputError, match="not observable"):
        KalmanObserver(a, b, np.eye(2), np.array([[1.0, 0.0]]), np.eye(4), np.eye(1))
    with pytest.raises(ShapeError, match="Qw must be"):
        KalmanObserver(a, b, np.ones((2, 1)), np.eye(2), np.eye(2), np.eye(2))


def test_observe_many_equals_observe():
    from controllers.observer import KalmanObserver

    rng = np.random.default_rng(1)
    A = np.array([[1.0, 0.1], [0.0, 1.0]])
    B = np.array([[0.0], [0.1]])
    C = np.array([[1.0, 0.0]])
    Bd = B.copy()
    obs = [KalmanObserver(A, B, Bd, C, np.eye(3) * 1e-2, np.eye(1) * 1e-3, block=5) for _ in range(2)]
    ys = rng.normal(size=(23, 1))
    for o in obs:
        o.set_input([0.3])
    for y in ys[:3]:
        obs[0].observe(y)
    obs[1].observe_many(ys[:3])
    for y in ys[3:]:
        obs[0].observe(y)
    obs[1].observe_many(ys[3:])
    # observe_many folds its samples in as they arrive, observe by blocks: the same to round-off
    for a, b in zip(obs[0].estimate(), obs[1].estimate()):
        np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-14)


def test_ads_oscillator_follows_a_sinusoidal_disturbance_without_lag():
    """Fed the model's own outputs under the ADS's swing (0.26 rad/s^2 at 0.05 Hz on elevation,
    lab profile, 500 Hz), the filter that models it (periodic_hz) follows the swing with a
    fraction of the error of the constant-disturbance filter, which lags it; both read 3
    disturbances, the oscillator's two states are hidden."""
    lab = HeliParams.profile("lab")
    plain, swing = problems.observer(lab, block=1), problems.observer(lab, block=1, periodic_hz=0.05)
    assert (plain.nw, swing.nw, swing.nd, swing.na) == (0, 2, 3, plain.na + 2)
    a, _, bd = problems._discrete(lab, lab.sample_period_s, lag=False)
    x = np.zeros(6)
    errors: list[list[float]] = [[], []]  # the plain filter's, the oscillator's
    for k in range(60_000):  # 120 s: two periods to settle, then four measured
        d = np.array([0.1 + 0.26 * np.sin(2 * np.pi * 0.05 * k * lab.sample_period_s), 0.0, 0.0])
        for obs, err in zip((plain, swing), errors):
            obs.observe(x[:3])
            if k >= 20_000 and k % 50 == 0:
                err.append(obs.estimate()[1][0] - d[0])
        x = a @ x + bd @ d
    plain_err, swing_err = (np.abs(err).max() for err in errors)
    assert plain_err > 0.05 * 0.26  # the walk lags the swing (measured: 10 % of it)
    assert swing_err < 0.3 * plain_err  # measured: a fifth of the walk's error


def test_the_ads_filter_reads_the_swing_one_hold_ahead(monkeypatch):
    """The ADS filter's d^ is the oscillator's prediction one controller period (a block of
    samples) ahead of the filter without a lead, at every estimate, and its x^ is the same: the
    filter runs in the predicted coordinates, so the compiled call and the C export read it
    unchanged."""
    lab = HeliParams.profile("lab")
    block = 250  # 0.5 s at 500 Hz
    ahead = problems.observer(lab, block=block, periodic_hz=0.05)
    monkeypatch.setattr(problems, "ADS_LEAD", False)
    now = problems.observer(lab, block=block, periodic_hz=0.05)
    assert (ahead.lead, now.lead) == (block, 0)
    ad = problems.periodic_elevation(0.05, lab.sample_period_s, np.zeros(3), problems.ADS_MODEL_WALK)[0]
    step = np.linalg.matrix_power(ad, block)
    rng = np.random.default_rng(4)
    checked = 0
    for k in range(1500):
        y, u = rng.normal(0.0, 0.02, 3), rng.normal(0.0, 1.0, 2)  # rad, V
        for obs in (now, ahead):
            obs.observe(y)
            if k % 250 == 0:
                obs.set_input(u)
        if k % 97 == 0:
            (x_now, d_now), (x_ahead, d_ahead) = now.estimate(), ahead.estimate()
            np.testing.assert_allclose(x_ahead, x_now, rtol=0, atol=1e-9)
            np.testing.assert_allclose(d_ahead, (step @ now._a[now.n:])[:3], rtol=0, atol=1e-9)
            checked += np.abs(d_ahead - d_now).max() > 1e-6  # the prediction is not the estimate
    assert checked >= 10


def test_a_random_walk_predicts_itself_and_bad_leads_raise():
    a, b, c = np.array([[1.0, 0.1], [0.0, 1.0]]), np.array([[0.0], [0.1]]), np.eye(2)[:1]
    args = (a, b, np.array([[0.0], [0.1]]), c, np.eye(3), np.eye(1))  # a double integrator, d on its rate
    plain, led = KalmanObserver(*args), KalmanObserver(*args, lead=7)
    assert led.lead == 7 and np.array_equal(led.Phi, plain.Phi) and np.array_equal(led.L, plain.L)
    for bad in (-1, 1.5, True, "2"):
        with pytest.raises(InvalidInputError, match="lead"):
            KalmanObserver(*args, lead=bad)


def test_ads_model_checks_its_inputs():
    lab = HeliParams.profile("lab")
    with pytest.raises(InvalidInputError, match="ADS frequency"):
        problems.observer(lab, block=1, periodic_hz=300.0)
    with pytest.raises(InvalidInputError, match="ADS frequency"):
        problems.observer(lab, block=1, periodic_hz=float("nan"))
    a, b = np.eye(2), np.ones((2, 1))
    with pytest.raises(ShapeError, match="disturbance_dynamics"):
        KalmanObserver(a, b, np.ones((2, 1)), np.eye(2)[:1], np.eye(3), np.eye(1),
                       disturbance_dynamics=np.eye(2)[:1])


def test_only_the_ads_scenario_law_models_the_ads():
    """The offset-free law of the ads scenario carries the oscillator (hidden states in the
    estimate, none in theta); the other scenarios and --no-ads-model do not."""
    from heli_twin import baselines, scenarios

    lab = HeliParams.profile("lab")
    period = baselines.DEFAULT_DESIGN.period_of(tracking=False)  # these scenarios hold a set point
    hidden = {name: baselines.law_parts(scenarios.get(name), lab, period, baselines.DEFAULT_DESIGN)[2].nw
              for name in ("ads", "regulation", "interference")}
    assert hidden == {"ads": 2, "regulation": 0, "interference": 0}
    off = dataclasses.replace(baselines.DEFAULT_DESIGN, ads_model=False)
    assert baselines.law_parts(scenarios.get("ads"), lab, period, off)[2].nw == 0
    spec, _, obs = baselines.law_parts(scenarios.get("ads"), lab, period, baselines.DEFAULT_DESIGN)
    assert dict(spec.layout)["d"] == obs.nd == 3
