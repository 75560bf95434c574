"""OnlineMPC: the same condensed QP solved by proxsuite at every call (the reference).

Warm-started from the previous solution; the answer is polished to the exact
optimum on proxsuite's active set (see controllers.mpqp.qp), so it agrees with
the explicit law to round-off.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from controllers.errors import SolverError
from controllers.law import MPCLaw
from controllers.mpc import MPCSpec
from controllers.mpqp import QPOracle, QPStatus


class OnlineMPC(MPCLaw):
    """The same MPC solved online at every call (proxsuite, made exact by an active-set polish)."""

    def __init__(self, spec: MPCSpec, reference: Callable[[float], np.ndarray] | None = None, *,
                 exact: bool = True, period_s: float | None = None, observer=None) -> None:
        super().__init__(spec, reference, observer=observer, period_s=period_s)
        self.problem = spec.condense()
        self._oracle = QPOracle(self.problem)
        self.exact = exact
        self.infeasible_count = 0

    def reset(self) -> None:
        super().reset()
        self.infeasible_count = 0

    def first_move(self, theta: np.ndarray) -> np.ndarray | None:
        """The first move at theta, or None where the QP is infeasible."""
        if not self.exact:
            return self._oracle.solve_raw(theta)[:self.m]
        res = self._oracle.solve(theta)
        if res.status is QPStatus.STALLED:
            raise SolverError(f"the exact QP solve did not converge at theta={theta.tolist()}; the problem "
                              "may be badly scaled (scale theta and U to order 1)")
        return res.u[:self.m] if res.optimal and res.u is not None else None

    def __call__(self, x, t: float = 0.0) -> np.ndarray:
        theta = self.theta(x, t)
        du = self.first_move(theta)
        if du is None:
            self.infeasible_count += 1
            du = np.zeros(self.m)  # infeasible QP: hold (Delta u = 0) / zero input
        return self._apply(du, theta)
