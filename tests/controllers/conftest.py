import numpy as np
import pytest
from qpsolvers import solve_qp

from controllers.mpqp import MPQP, solve


def exact(prob: MPQP, theta: np.ndarray):
    """The reference: daqp (dual active-set, exact to round-off) through qpsolvers."""
    return solve_qp(prob.H, prob.F.T @ theta, prob.G, prob.W + prob.E @ theta, solver="daqp",
                    primal_tol=1e-12, dual_tol=1e-12)


def random_problem(seed: int, n: int = 3, p: int = 3, q: int = 10) -> MPQP:
    rng = np.random.default_rng(seed)
    M = rng.standard_normal((n, n))
    H = M @ M.T + 0.5 * np.eye(n)
    return MPQP(H, rng.standard_normal((p, n)), rng.standard_normal((q, n)), rng.uniform(0.5, 1.5, q),
                rng.standard_normal((q, p)), -np.ones(p), np.ones(p))


@pytest.fixture(scope="session")
def random_solutions():
    return [solve(random_problem(seed)) for seed in range(3)]
