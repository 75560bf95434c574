"""The multi-parametric QP (paper eq. 11):

    min_U  1/2 U'HU + theta'F U    s.t.  G U <= W + E theta,   theta_lb <= theta <= theta_ub

with H (n x n) symmetric positive definite, F (p x n), G (q x n), W (q), E (q x p)
and the parameter box (p).  Validated at construction; derived matrices used by
the solver are computed once, lazily.
"""

from __future__ import annotations

import hashlib
from functools import cached_property

import numpy as np

from controllers.errors import InvalidInputError, ShapeError


def _matrix(name: str, value, shape: tuple[int | None, ...]) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(f"MPQP: {name} must be a numeric array, got {type(value).__name__}") from None
    if arr.ndim == 1 and len(shape) == 2 and shape[1] == 1:
        arr = arr.reshape(-1, 1)
    if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
        want = " x ".join("?" if s is None else str(s) for s in shape)
        raise ShapeError(f"MPQP: {name} must have shape ({want}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"MPQP: {name} contains NaN or inf")
    return arr


class MPQP:
    """min 1/2 U'HU + theta'FU  s.t.  GU <= W + E theta, theta in [theta_lb, theta_ub]."""

    def __init__(self, H, F, G, W, E, theta_lb, theta_ub) -> None:
        self.H = _matrix("H", H, (None, None))
        n = self.H.shape[0]
        if self.H.shape != (n, n):
            raise ShapeError(f"MPQP: H must be square, got {self.H.shape}")
        if not np.allclose(self.H, self.H.T, rtol=1e-10, atol=1e-12 * max(1.0, np.abs(self.H).max())):
            raise InvalidInputError("MPQP: H must be symmetric (use (H + H.T) / 2)")
        self.H = 0.5 * (self.H + self.H.T)
        eig = np.linalg.eigvalsh(self.H)
        if eig[0] <= 1e-12 * max(1.0, eig[-1]):
            raise InvalidInputError("MPQP: H must be positive definite; its smallest eigenvalue is "
                                    f"{eig[0]:.3g} (add a positive input weight R)")
        self.F = _matrix("F", F, (None, n))
        p = self.F.shape[0]
        self.G = _matrix("G", G, (None, n))
        q = self.G.shape[0]
        self.W = _matrix("W", W, (q,))
        self.E = _matrix("E", np.zeros((q, p)) if (q and np.size(E) == 0) else E, (q, p))
        self.theta_lb = _matrix("theta_lb", theta_lb, (p,))
        self.theta_ub = _matrix("theta_ub", theta_ub, (p,))
        bad = np.nonzero(self.theta_lb > self.theta_ub)[0]
        if bad.size:
            raise InvalidInputError(f"MPQP: theta_lb > theta_ub at index {int(bad[0])} "
                                    f"({self.theta_lb[bad[0]]} > {self.theta_ub[bad[0]]})")
        if q == 0:
            raise InvalidInputError("MPQP: G has no rows; an unconstrained QP has the single law "
                                    "U = -H^-1 F' theta and needs no mpQP")
        self.n, self.p, self.q = n, p, q

    # --- derived quantities --------------------------------------------------------------
    @cached_property
    def H_inv(self) -> np.ndarray:
        return np.linalg.inv(self.H)

    @cached_property
    def HiF(self) -> np.ndarray:
        """H^-1 F' (n x p)."""
        return self.H_inv @ self.F.T

    @cached_property
    def GHi(self) -> np.ndarray:
        return self.G @ self.H_inv

    @cached_property
    def GHiG(self) -> np.ndarray:
        return self.GHi @ self.G.T

    @cached_property
    def GHiF(self) -> np.ndarray:
        return self.GHi @ self.F.T

    @cached_property
    def digest(self) -> str:
        """SHA-256 of the problem matrices (identifies a solution's problem on load)."""
        h = hashlib.sha256()
        for name in ("H", "F", "G", "W", "E", "theta_lb", "theta_ub"):
            arr = np.ascontiguousarray(getattr(self, name), dtype=np.float64)
            h.update(name.encode())
            h.update(str(arr.shape).encode())
            h.update(arr.tobytes())
        return h.hexdigest()

    def row_scaled(self) -> MPQP:
        """The same problem with each constraint row [G_i, E_i] of unit norm (same solution,
        same active sets; multipliers scale by the row norms).  Better conditioned when some
        rows are tiny (e.g. travel bounds one short step ahead)."""
        norms = np.linalg.norm(np.hstack([self.G, self.E]), axis=1)
        d = 1.0 / np.maximum(norms, 1e-300)
        return MPQP(self.H, self.F, self.G * d[:, None], self.W * d, self.E * d[:, None],
                    self.theta_lb, self.theta_ub)

    def objective(self, U: np.ndarray, theta: np.ndarray) -> float:
        return float(0.5 * U @ self.H @ U + theta @ self.F @ U)

    def __repr__(self) -> str:
        return f"MPQP(n={self.n}, p={self.p}, q={self.q})"
