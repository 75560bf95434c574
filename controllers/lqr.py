"""LQR with integral action on chosen outputs (continuous-time design, sampled use).

Augmented state [x - x_ref, xi] with xi_dot = C_i (x - x_ref); K from the
continuous algebraic Riccati equation; u = -K [x - x_ref, xi], the integrators
advanced by ``dt`` each call.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.linalg import solve_continuous_are

from controllers.errors import InvalidInputError


class LQRI:
    """LQR with integral action on the outputs ``integrate``, designed in continuous time and
    called every ``dt`` seconds: u = -K [x - x_ref; integral of the tracked errors] (V)."""

    def __init__(self, a_c: np.ndarray, b_c: np.ndarray, q: np.ndarray, r: np.ndarray, *,
                 integrate: tuple[int, ...], dt: float, reference: Callable[[float], np.ndarray],
                 ref_index: tuple[int, ...], integral_limit: float = 10.0) -> None:
        n, m = b_c.shape
        k = len(integrate)
        if q.shape != (n + k, n + k):
            raise InvalidInputError(f"Q must be ({n + k} x {n + k}) for {k} integrators, got {q.shape}")
        ci = np.zeros((k, n))
        ci[np.arange(k), list(integrate)] = 1.0
        aa = np.block([[a_c, np.zeros((n, k))], [ci, np.zeros((k, k))]])
        bb = np.vstack([b_c, np.zeros((k, m))])
        p = solve_continuous_are(aa, bb, q, r)
        self.K = np.linalg.solve(r, bb.T @ p)
        self.ci, self.dt, self.reference = ci, float(dt), reference
        self.period_s = float(dt)  #: the period it is called at [s] (the closed loop reads it)
        self.v_op: float | None = None  #: design-model quiescent voltage [V] (controllers.contract)
        self.input_map = None  #: no static map of the output
        self.ref_index = tuple(ref_index)
        self.n = n
        self.integral_limit = integral_limit
        self.reset()

    def reset(self) -> None:
        self._xi = np.zeros(self.ci.shape[0])

    def retune(self, k_new: np.ndarray, x, t: float = 0.0) -> None:
        """Take the gains ``k_new`` (m x (n + integrators)) without a bump: the integrators are set so
        that the output at state ``x`` and time ``t`` is the one the old gains give (a least-squares
        fit where the new integrator gains cannot reach it exactly)."""
        k_new = np.asarray(k_new, dtype=float)
        if k_new.shape != self.K.shape:
            raise InvalidInputError(f"new LQR gains must be {self.K.shape}, got {k_new.shape}")
        err = self._error(np.asarray(x, dtype=float), t)
        u_old = -self.K @ np.concatenate([err, self._xi])
        ki = k_new[:, self.n:]
        xi, *_ = np.linalg.lstsq(ki, -u_old - k_new[:, :self.n] @ err, rcond=None)
        self.K = k_new
        self._xi = np.clip(xi, -self.integral_limit, self.integral_limit)

    def _error(self, x: np.ndarray, t: float) -> np.ndarray:
        ref = np.asarray(self.reference(t), dtype=float)
        x_ref = np.zeros(self.n)
        x_ref[list(self.ref_index)] = ref[: len(self.ref_index)]
        return x - x_ref

    def __call__(self, x, t: float = 0.0) -> np.ndarray:
        err = self._error(np.asarray(x, dtype=float), t)
        u = -self.K @ np.concatenate([err, self._xi])
        self._xi = np.clip(self._xi + self.ci @ err * self.dt, -self.integral_limit, self.integral_limit)
        return u
