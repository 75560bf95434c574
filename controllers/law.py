"""What the explicit and the online MPC share: the parameter theta and the applied input.

Regulation: theta = x.  Delta-u tracking: theta = [x, u(k-1), y_ref(t)], and the
applied input is u(k) = u(k-1) + Delta u_0.  A controller is any object with
``reset()`` and ``__call__(x, t) -> u``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from controllers.errors import InvalidInputError, ShapeError
from controllers.mpc import MPCSpec


class MPCLaw:
    """Base of ExplicitMPC and OnlineMPC."""

    def __init__(self, spec: MPCSpec, reference: Callable[[float], np.ndarray] | None = None, *,
                 period_s: float | None = None) -> None:
        if period_s is not None and not (math.isfinite(period_s) and period_s > 0):
            raise InvalidInputError(f"period_s must be a positive number of seconds, got {period_s!r}")
        self.spec = spec
        #: the period the law is called at [s] (the closed loop reads it); None: not stated
        self.period_s = period_s
        self.m = int(spec.Bz.shape[1])
        self.tracking = bool(np.any(spec.Cu_z))
        self.nx = int(spec.Cx.shape[1]) if not self.tracking else int(np.count_nonzero(spec.Cx.any(axis=0)))
        self.ny = int(spec.Az.shape[0]) - self.nx - self.m if self.tracking else 0
        if self.tracking and reference is None:
            raise InvalidInputError("a tracking MPC needs reference=callable(t) -> y_ref")
        self.reference = reference
        self._u_prev = np.zeros(self.m)

    def reset(self) -> None:
        self._u_prev = np.zeros(self.m)

    def theta(self, x, t: float = 0.0) -> np.ndarray:
        x = np.asarray(x, dtype=float).reshape(-1)
        if x.size != self.nx:
            raise ShapeError(f"state must have {self.nx} entries, got {x.size}")
        if not math.isfinite(float(x.sum())):
            raise InvalidInputError(f"state must be finite, got {x.tolist()}")
        if not self.tracking:
            return x
        ref = np.asarray(self.reference(t), dtype=float).reshape(-1)
        if ref.size != self.ny:
            raise ShapeError(f"reference must have {self.ny} entries, got {ref.size}")
        return np.concatenate([x, self._u_prev, ref])

    def _apply(self, first_move: np.ndarray) -> np.ndarray:
        if self.tracking:
            u = self._u_prev + first_move
            self._u_prev = u
            return u.copy()
        return np.array(first_move, dtype=float)
