"""MPC formulations condensed into mpQPs (paper eq. 9-11, 17-18).

Both problems are written as: z_{k+1} = Az z_k + Bz v_k, cost
    sum_{k=1}^{N-1} z_k' Qz z_k + z_N' Pz z_N + sum_{k=0}^{N-1} v_k' R v_k,
input-side bounds  Cu_z z_k + Cu_v v_k in [u_lb, u_ub] for k = 0..N-1, state bounds
Cx z_k in [x_lb, x_ub] for k = 1..N, and (option) a terminal set T z_N <= t.
Substituting Z = Sz z_0 + Sv V gives the mpQP in theta = z_0:
    H = 2 (Sv' Qbar Sv + Rbar),  F = 2 Sz' Qbar Sv.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_discrete_are

from controllers.errors import InvalidInputError
from controllers.mpqp.problem import MPQP

TERMINAL_COSTS = ("lqr", "q")


@dataclass(frozen=True)
class MPCSpec:
    """A linear MPC problem (dimensions: z is the parameter theta, v the decision per stage)."""

    Az: np.ndarray
    Bz: np.ndarray
    Qz: np.ndarray
    Pz: np.ndarray
    R: np.ndarray
    N: int
    Cu_z: np.ndarray
    Cu_v: np.ndarray
    u_lb: np.ndarray
    u_ub: np.ndarray
    Cx: np.ndarray
    x_lb: np.ndarray
    x_ub: np.ndarray
    theta_lb: np.ndarray
    theta_ub: np.ndarray
    terminal: tuple[np.ndarray, np.ndarray] | None = None

    def condense(self) -> MPQP:
        nz, nv, N = self.Bz.shape[0], self.Bz.shape[1], self.N
        if N < 1:
            raise InvalidInputError(f"horizon N must be >= 1, got {N}")
        powers = [np.eye(nz)]
        for _ in range(N):
            powers.append(self.Az @ powers[-1])
        Sz = np.vstack(powers[1:])  # z_1..z_N
        Sv = np.zeros((N * nz, N * nv))
        for k in range(1, N + 1):
            for j in range(k):
                Sv[(k - 1) * nz:k * nz, j * nv:(j + 1) * nv] = powers[k - 1 - j] @ self.Bz
        Qbar = np.zeros((N * nz, N * nz))
        for k in range(N - 1):
            Qbar[k * nz:(k + 1) * nz, k * nz:(k + 1) * nz] = self.Qz
        Qbar[(N - 1) * nz:, (N - 1) * nz:] = self.Pz
        Rbar = np.kron(np.eye(N), self.R)
        H = 2.0 * (Sv.T @ Qbar @ Sv + Rbar)
        F = 2.0 * Sz.T @ Qbar @ Sv
        rows_G, rows_W, rows_E = [], [], []
        # z_k for k = 0..N-1 as functions of (z0, V): Z_prev = S0 z0 + V0 V
        S0 = np.vstack([powers[0]] + powers[1:N])
        V0 = np.vstack([np.zeros((nz, N * nv)), Sv[:(N - 1) * nz]]) if N > 1 else np.zeros((nz, N * nv))
        for k in range(N):
            zk_z, zk_v = S0[k * nz:(k + 1) * nz], V0[k * nz:(k + 1) * nz]
            sel = np.zeros((nv, N * nv))
            sel[:, k * nv:(k + 1) * nv] = np.eye(nv)
            g = self.Cu_z @ zk_v + self.Cu_v @ sel
            e = -self.Cu_z @ zk_z
            rows_G += [g, -g]
            rows_E += [e, -e]
            rows_W += [self.u_ub, -self.u_lb]
        for k in range(1, N + 1):
            zk_z, zk_v = Sz[(k - 1) * nz:k * nz], Sv[(k - 1) * nz:k * nz]
            g = self.Cx @ zk_v
            e = -self.Cx @ zk_z
            rows_G += [g, -g]
            rows_E += [e, -e]
            rows_W += [self.x_ub, -self.x_lb]
        if self.terminal is not None:
            T, t = self.terminal
            zN_z, zN_v = Sz[(N - 1) * nz:], Sv[(N - 1) * nz:]
            rows_G.append(T @ zN_v)
            rows_E.append(-T @ zN_z)
            rows_W.append(t)
        G = np.vstack(rows_G)
        E = np.vstack(rows_E)
        W = np.concatenate(rows_W)
        # drop rows that no (U, theta) can violate (infinite bounds) and exact duplicates
        finite = np.isfinite(W)
        G, E, W = G[finite], E[finite], W[finite]
        key = np.round(np.hstack([G, E, W[:, None]]), 12)
        _, first = np.unique(key, axis=0, return_index=True)
        first = np.sort(first)
        nonzero = np.abs(np.hstack([G, E])).max(axis=1) > 0
        keep = first[nonzero[first]]
        return MPQP(H, F, G[keep], W[keep], E[keep], self.theta_lb, self.theta_ub)


def dlqr(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Discrete LQR: (P, K) with u = -K x, P the Riccati solution."""
    P = solve_discrete_are(A, B, Q, R)
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    return P, K


def invariant_set(A: np.ndarray, B: np.ndarray, K: np.ndarray, x_lb, x_ub, u_lb, u_ub,
                  max_steps: int = 50) -> tuple[np.ndarray, np.ndarray, int]:
    """Maximal output-admissible set of x+ = (A - BK) x under the box constraints.

    Returns (T, t, steps) with the set {x : T x <= t}; rows are added step by step
    until the next step's rows are all redundant (checked by LP).
    """
    from controllers.mpqp.lp import Polytope

    Acl = A - B @ K
    n = A.shape[0]
    C = np.vstack([np.eye(n), -np.eye(n), -K, K])
    d = np.concatenate([x_ub, -np.asarray(x_lb), u_ub, -np.asarray(u_lb)])
    T, t = C.copy(), d.copy()
    M = np.eye(n)
    big = 1e6
    for step in range(1, max_steps + 1):
        M = Acl @ M
        new = C @ M
        poly = Polytope(T, t, np.full(n, -big), np.full(n, big))
        redundant = True
        for row, rhs in zip(new, d):
            res = poly.maximize(row)
            if res is None or res[0] > rhs + 1e-9:
                redundant = False
                break
        if redundant:
            return T, t, step
        T, t = np.vstack([T, new]), np.concatenate([t, d])
    raise InvalidInputError(f"the LQR invariant set did not converge in {max_steps} steps")


def regulation(A, B, Q, R, N, x_lb, x_ub, u_lb, u_ub, terminal_cost: str = "lqr",
               terminal_set: bool = False) -> MPCSpec:
    """Set-point regulation (paper 3.3.1): theta = x(k), decisions u_0..u_{N-1}."""
    A, B, Q, R = (np.asarray(M, dtype=float) for M in (A, B, Q, R))
    n, m = B.shape
    if terminal_cost not in TERMINAL_COSTS:
        raise InvalidInputError(f"terminal_cost must be one of {TERMINAL_COSTS}, got {terminal_cost!r}")
    P, K = dlqr(A, B, Q, R)
    if terminal_cost == "q":
        P = Q
    term = None
    if terminal_set:
        T, t, _ = invariant_set(A, B, K, x_lb, x_ub, u_lb, u_ub)
        term = (T, t)
    return MPCSpec(Az=A, Bz=B, Qz=Q, Pz=P, R=R, N=int(N), Cu_z=np.zeros((m, n)), Cu_v=np.eye(m),
                   u_lb=np.asarray(u_lb, float), u_ub=np.asarray(u_ub, float), Cx=np.eye(n),
                   x_lb=np.asarray(x_lb, float), x_ub=np.asarray(x_ub, float),
                   theta_lb=np.asarray(x_lb, float), theta_ub=np.asarray(x_ub, float),
                   terminal=term)


def tracking(A, B, C, Q, R, N, x_lb, x_ub, u_lb, u_ub, y_lb, y_ub) -> MPCSpec:
    """Delta-u tracking (paper eq. 17-18): theta = [x(k), u(k-1), y_ref(k)].

    Cost on e_k = x_k - [y_ref; 0] with the regulation Q (positions follow the
    reference, rates go to zero) for k = 1..N, R on Delta u; bounds on x_1..x_N and
    on u_k = u(k-1) + sum Delta u for every stage.
    """
    A, B, C, Q, R = (np.asarray(M, dtype=float) for M in (A, B, C, Q, R))
    n, m = B.shape
    ny = C.shape[0]
    nz = n + m + ny
    Az = np.zeros((nz, nz))
    Az[:n, :n], Az[:n, n:n + m] = A, B
    Az[n:n + m, n:n + m] = np.eye(m)
    Az[n + m:, n + m:] = np.eye(ny)
    Bz = np.vstack([B, np.eye(m), np.zeros((ny, m))])
    Me = np.hstack([np.eye(n), np.zeros((n, m)), -C.T])  # e = x - C' y_ref
    Qz = Me.T @ Q @ Me
    # u_k = u_prev(z_k) + dv_k
    Cu_z = np.hstack([np.zeros((m, n)), np.eye(m), np.zeros((m, ny))])
    Cx = np.hstack([np.eye(n), np.zeros((n, m + ny))])
    lb = np.concatenate([x_lb, u_lb, y_lb])
    ub = np.concatenate([x_ub, u_ub, y_ub])
    return MPCSpec(Az=Az, Bz=Bz, Qz=Qz, Pz=Qz, R=R, N=int(N), Cu_z=Cu_z, Cu_v=np.eye(m),
                   u_lb=np.asarray(u_lb, float), u_ub=np.asarray(u_ub, float), Cx=Cx,
                   x_lb=np.asarray(x_lb, float), x_ub=np.asarray(x_ub, float),
                   theta_lb=lb, theta_ub=ub)
