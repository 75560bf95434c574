"""A multi-parametric quadratic programming solver (proxsuite QPs, HiGHS LPs).

    from controllers.mpqp import MPQP, ExplicitSolution, solve
    sol = solve(MPQP(H, F, G, W, E, theta_lb, theta_ub))

Knows nothing of helicopters or MPC; imports only ``controllers.errors``.
"""

from controllers.mpqp.problem import MPQP
from controllers.mpqp.solution import ExplicitSolution
from controllers.mpqp.solver import solve

__all__ = ["MPQP", "ExplicitSolution", "solve"]
