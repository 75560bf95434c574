import numpy as np

from controllers.mpqp import dense_lp, lp


def test_dense_lp_matches_highs_on_random_polytopes():
    rng = np.random.default_rng(1)
    n, m = 8, 30
    for _ in range(100):
        A = rng.standard_normal((m, n))
        A /= np.linalg.norm(A, axis=1)[:, None]
        b = rng.uniform(0.1, 1, m)
        lb, ub = -2 * np.ones(n), 2 * np.ones(n)
        ref = lp.chebyshev(A, b, lb, ub)
        got = dense_lp.chebyshev(A, b, lb, ub)
        assert abs(ref[1] - got[1]) <= 1e-8
        c = rng.standard_normal(n)
        rows, rhs = np.vstack([A, np.eye(n), -np.eye(n)]), np.concatenate([b, ub, -lb])
        status, x = dense_lp.maximize(rows, rhs, c, got[0])
        value, _ = lp.Polytope(A, b, lb, ub).maximize(c)
        assert status == dense_lp.OPTIMAL
        assert abs(c @ x - value) <= 1e-8 * max(1.0, abs(value))
        assert np.all(rows @ x <= rhs + 1e-9)


def test_empty_polytope_has_no_ball():
    A = np.array([[1.0], [-1.0]])
    assert dense_lp.chebyshev(A, np.array([-1.0, -1.0]), np.array([-5.0]), np.array([5.0])) is None
