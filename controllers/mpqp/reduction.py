"""The general mpQP folded into the core form the solver partitions, and the way back.

1. Equalities ``G_eq U = W_eq + E_eq theta`` (independent rows) are eliminated:
   ``U = u0 + V theta + Z z`` with Z an orthonormal basis of null(G_eq), u0 = G_eq^+ W_eq and
   V = G_eq^+ E_eq.  The Hessian becomes Z'HZ, which must be positive definite (a semi-definite
   H is fine where the equalities pin down its null directions, as in the sparse MPC form).
2. The linear term c'z is absorbed by the shift z = y - H_z^-1 c_z, which leaves the
   optimizer's law affine in theta and moves the constraints' offsets only.
3. The parameter polytope ``A_theta theta <= b_theta`` joins the inequalities as rows with no
   decision variable (0 <= b_theta - A_theta theta): every region is clipped to it, and a
   crossing out of it meets an infeasible QP, as at any other edge of the feasible set.

The core's active sets index the same inequality rows as the general problem (its extra
rows, the polytope's, are never active: they have no decision variable).  A region's law
in z maps back to U = T y + V theta + t0.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import null_space

from controllers.errors import (
    EmptyParameterSetError,
    InvalidInputError,
    NotStrictlyConvexError,
    RankDeficientError,
    UnboundedParameterSetError,
)


class Reduction:
    """The core problem of a general :class:`~controllers.mpqp.problem.MPQP` and the affine map
    U = T y + V theta + t0 from the core's variables back to U."""

    def __init__(self, prob) -> None:
        MPQP = type(prob)  # the core is a problem of the same class (no import back: no cycle)
        n, p = prob.n, prob.p
        H, F, G, W, E = prob.H, prob.F, prob.G, prob.W, prob.E
        c = np.zeros(n) if prob.c is None else prob.c
        if prob.G_eq is not None:
            Z, u0, V = _eliminate(prob.G_eq, prob.W_eq, prob.E_eq)
        else:
            Z, u0, V = np.eye(n), np.zeros(n), np.zeros((n, p))
        Hz = Z.T @ H @ Z
        Hz = 0.5 * (Hz + Hz.T)
        eig = np.linalg.eigvalsh(Hz)
        if eig[0] <= 1e-10 * max(1.0, np.abs(eig).max(initial=0.0)):
            where = " on the null space of the equalities" if prob.G_eq is not None else ""
            raise NotStrictlyConvexError(
                f"MPQP: H is not positive definite{where} (smallest eigenvalue {eig[0]:.3g}), so the "
                "optimizer is not unique; add a positive weight on the free directions (mpLPs, H = 0, "
                "are out of scope)")
        Fz = F @ Z + V.T @ H @ Z  # theta' F_z z, from theta'F U and the cross term of U'HU
        cz = Z.T @ (c + H @ u0)
        shift = np.linalg.solve(Hz, cz)  # z = y - shift
        Gz = G @ Z
        Wz = W - G @ u0 + Gz @ shift
        Ez = E - G @ V
        if prob.A_theta is not None:
            m = prob.A_theta.shape[0]
            Gz = np.vstack([Gz, np.zeros((m, Z.shape[1]))])
            Wz = np.concatenate([Wz, prob.b_theta])
            Ez = np.vstack([Ez, -prob.A_theta])
        _check_parameter_set(prob)
        self.core = MPQP(Hz, Fz, Gz, Wz, Ez, prob.theta_lb, prob.theta_ub)
        self.T, self.V, self.t0 = Z, V, u0 - Z @ shift
        self.n_rows = prob.q  #: inequality rows of the general problem (the core's first rows)

    def law(self, F_core: np.ndarray, g_core: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Laws in U from laws in the core's variables: one region's (F n_core x p, g n_core) or
        a stack of them (F regions x n_core x p, g regions x n_core)."""
        return self.T @ F_core + self.V, g_core @ self.T.T + self.t0


def _eliminate(G_eq: np.ndarray, W_eq: np.ndarray, E_eq: np.ndarray):
    """(Z, u0, V): U = u0 + V theta + Z z solves the equalities for every z."""
    m, n = G_eq.shape
    s = np.linalg.svd(G_eq, compute_uv=False)
    rank = int(np.sum(s > 1e-10 * max(1.0, s.max(initial=0.0))))
    if rank < m:
        raise RankDeficientError(f"MPQP: the {m} equality rows G_eq have rank {rank}: they are linearly "
                                 "dependent; drop the redundant rows (or fix inconsistent ones)")
    if m >= n:
        raise RankDeficientError(f"MPQP: {m} independent equalities fix all {n} decision variables; "
                                 "nothing is left to optimize")
    pinv = np.linalg.pinv(G_eq)
    return null_space(G_eq), pinv @ W_eq, pinv @ E_eq


def bounding_box(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The smallest box holding {A theta <= b} (2p LPs); specific errors when it is empty or
    unbounded."""
    from controllers.mpqp.lp import Polytope

    p = A.shape[1]
    big = 1e12
    poly = Polytope(A, b, np.full(p, -big), np.full(p, big))
    lb, ub = np.empty(p), np.empty(p)
    for i in range(p):
        e = np.zeros(p)
        e[i] = 1.0
        hi, lo = poly.maximize(e), poly.maximize(-e)
        if hi is None or lo is None:
            raise EmptyParameterSetError("MPQP: the parameter polytope A_theta theta <= b_theta is empty; "
                                         "check the signs of its rows and offsets")
        ub[i], lb[i] = hi[0], -lo[0]
        if ub[i] >= 0.5 * big or lb[i] <= -0.5 * big:
            raise UnboundedParameterSetError(
                f"MPQP: the parameter polytope is unbounded along theta[{i}]; add rows that bound it or "
                "give theta_lb/theta_ub")
    return lb, ub


def _check_parameter_set(prob) -> None:
    """An empty parameter set (box n polytope) gets its own error, before any solve."""
    if prob.A_theta is None:
        return
    from controllers.mpqp.lp import chebyshev

    norms = np.linalg.norm(prob.A_theta, axis=1)
    if np.any(norms == 0):
        bad = int(np.argmax(norms == 0))
        if prob.b_theta[bad] < 0:
            raise EmptyParameterSetError(f"MPQP: row {bad} of the parameter polytope reads 0 <= "
                                         f"{prob.b_theta[bad]:g}: the set is empty")
        raise InvalidInputError(f"MPQP: row {bad} of A_theta is zero; drop it")
    ball = chebyshev(prob.A_theta / norms[:, None], prob.b_theta / norms, prob.theta_lb, prob.theta_ub)
    if ball is None or ball[1] <= 1e-9:
        raise EmptyParameterSetError("MPQP: the parameter set (the box and A_theta theta <= b_theta) has "
                                     "no interior point; check the polytope against theta_lb/theta_ub")
