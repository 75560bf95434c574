"""The multi-parametric QP (paper eq. 11, and the general form the field's tools accept):

    min_U  1/2 U'HU + theta'F U + c'U
    s.t.   G U <= W + E theta,   G_eq U = W_eq + E_eq theta,
           theta in Theta = {theta_lb <= theta <= theta_ub} n {A_theta theta <= b_theta}

H (n x n) symmetric positive semi-definite and positive definite on the null space of
G_eq; F (p x n), G (q x n), W (q), E (q x p); c, the equalities and the polytope are
optional, and so is the box when the polytope is bounded.  Validated at construction.
The solver works on the *core* form (c, equalities and polytope folded away, see
:mod:`controllers.mpqp.reduction`): H positive definite, inequalities and a box only.
"""

from __future__ import annotations

import hashlib
from functools import cached_property

import numpy as np

from controllers.errors import InvalidInputError, NotStrictlyConvexError, ShapeError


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


#: the optional parts of the general form, in digest and storage order
OPTIONAL = ("c", "G_eq", "W_eq", "E_eq", "A_theta", "b_theta")


class MPQP:
    """min 1/2 U'HU + theta'FU (+ c'U)  s.t.  GU <= W + E theta (, G_eq U = W_eq + E_eq theta),
    theta in [theta_lb, theta_ub] (n {A_theta theta <= b_theta})."""

    def __init__(self, H, F, G, W, E, theta_lb=None, theta_ub=None, *, c=None, G_eq=None, W_eq=None,
                 E_eq=None, A_theta=None, b_theta=None) -> None:
        self.H = _matrix("H", H, (None, None))
        n = self.H.shape[0]
        if self.H.shape != (n, n):
            raise ShapeError(f"MPQP: H must be square, got {self.H.shape}")
        if not np.allclose(self.H, self.H.T, rtol=1e-10, atol=1e-12 * max(1.0, np.abs(self.H).max())):
            raise InvalidInputError("MPQP: H must be symmetric (use (H + H.T) / 2)")
        self.H = 0.5 * (self.H + self.H.T)
        self.F = _matrix("F", F, (None, n))
        p = self.F.shape[0]
        self.G = _matrix("G", G, (None, n))
        q = self.G.shape[0]
        self.W = _matrix("W", W, (q,))
        self.E = _matrix("E", np.zeros((q, p)) if (q and np.size(E) == 0) else E, (q, p))
        self.c = None if c is None else _matrix("c", c, (n,))
        self._equalities(G_eq, W_eq, E_eq, n, p)
        self._parameter_set(theta_lb, theta_ub, A_theta, b_theta, p)
        self.n, self.p, self.q = n, p, q
        eig = np.linalg.eigvalsh(self.H)
        if eig[0] < -1e-10 * max(1.0, eig[-1]):
            raise InvalidInputError(f"MPQP: H must be positive semi-definite; its smallest eigenvalue is "
                                    f"{eig[0]:.3g}")
        if self.general:
            if q == 0 and self.A_theta is None:
                raise InvalidInputError("MPQP: G has no rows; with equalities alone the law is one affine "
                                        "map and needs no mpQP")
            from controllers.mpqp.reduction import Reduction

            # checks rank, strict convexity, the parameter set
            self.reduction: Reduction | None = Reduction(self)
            return
        self.reduction = None
        if eig[0] <= 1e-12 * max(1.0, eig[-1]):
            raise NotStrictlyConvexError(
                "MPQP: H is singular (smallest eigenvalue "
                f"{eig[0]:.3g}) and there are no equalities to make the optimizer unique; add a positive "
                "input weight R (mpLPs, H = 0, are out of scope)")
        if q == 0:
            raise InvalidInputError("MPQP: G has no rows; an unconstrained QP has the single law "
                                    "U = -H^-1 F' theta and needs no mpQP")

    def _equalities(self, G_eq, W_eq, E_eq, n: int, p: int) -> None:
        if G_eq is None:
            if W_eq is not None or E_eq is not None:
                raise InvalidInputError("MPQP: W_eq/E_eq given without G_eq")
            self.G_eq = self.W_eq = self.E_eq = None
            return
        self.G_eq = _matrix("G_eq", G_eq, (None, n))
        m = self.G_eq.shape[0]
        self.W_eq = _matrix("W_eq", np.zeros(m) if W_eq is None else W_eq, (m,))
        self.E_eq = _matrix("E_eq", np.zeros((m, p)) if E_eq is None else E_eq, (m, p))

    def _parameter_set(self, theta_lb, theta_ub, A_theta, b_theta, p: int) -> None:
        if (A_theta is None) != (b_theta is None):
            raise InvalidInputError("MPQP: give A_theta and b_theta together "
                                    "(the polytope A_theta theta <= b_theta)")
        self.A_theta = None if A_theta is None else _matrix("A_theta", A_theta, (None, p))
        self.b_theta = None if self.A_theta is None else _matrix("b_theta", b_theta, (self.A_theta.shape[0],))
        if (theta_lb is None) != (theta_ub is None):
            raise InvalidInputError("MPQP: give theta_lb and theta_ub together (or neither, with a polytope)")
        if theta_lb is None:
            if self.A_theta is None:
                raise InvalidInputError("MPQP: the parameter set is missing: give theta_lb/theta_ub, "
                                        "A_theta/b_theta, or both")
            from controllers.mpqp.reduction import bounding_box

            assert self.b_theta is not None  # given with A_theta
            theta_lb, theta_ub = bounding_box(self.A_theta, self.b_theta)
        self.theta_lb = _matrix("theta_lb", theta_lb, (p,))
        self.theta_ub = _matrix("theta_ub", theta_ub, (p,))
        bad = np.nonzero(self.theta_lb > self.theta_ub)[0]
        if bad.size:
            raise InvalidInputError(f"MPQP: theta_lb > theta_ub at index {int(bad[0])} "
                                    f"({self.theta_lb[bad[0]]} > {self.theta_ub[bad[0]]})")

    @property
    def general(self) -> bool:
        """Whether the problem uses a part of the general form (c, equalities, a polytope)."""
        return any(getattr(self, name) is not None for name in OPTIONAL)

    def core(self) -> MPQP:
        """The problem the solver partitions: this one, or its reduction's core."""
        return self if self.reduction is None else self.reduction.core

    # --- derived quantities --------------------------------------------------------------
    @cached_property
    def H_inv(self) -> np.ndarray:
        return np.linalg.inv(self.H)

    @cached_property
    def Ft(self) -> np.ndarray:
        """F' (n x p), contiguous (the compiled kernels' layout)."""
        return np.ascontiguousarray(self.F.T)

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
        for name in ("H", "F", "G", "W", "E", "theta_lb", "theta_ub") + OPTIONAL:
            value = getattr(self, name)
            if value is None:  # absent parts leave the digest of the plain form unchanged
                continue
            arr = np.ascontiguousarray(value, dtype=np.float64)
            h.update(name.encode())
            h.update(str(arr.shape).encode())
            h.update(arr.tobytes())
        return h.hexdigest()

    def row_scaled(self) -> MPQP:
        """The same problem with each constraint row [G_i, E_i] of unit norm (same solution,
        same active sets; multipliers scale by the row norms).  Better conditioned when some
        rows are tiny (e.g. travel bounds one short step ahead)."""
        if self.general:
            raise InvalidInputError("MPQP.row_scaled: scale the core() of a general problem")
        norms = np.linalg.norm(np.hstack([self.G, self.E]), axis=1)
        d = 1.0 / np.maximum(norms, 1e-300)
        return MPQP(self.H, self.F, self.G * d[:, None], self.W * d, self.E * d[:, None],
                    self.theta_lb, self.theta_ub)

    def objective(self, U: np.ndarray, theta: np.ndarray) -> float:
        lin = 0.0 if self.c is None else float(self.c @ U)
        return float(0.5 * U @ self.H @ U + theta @ self.F @ U) + lin

    def __repr__(self) -> str:
        return f"MPQP(n={self.n}, p={self.p}, q={self.q})"
