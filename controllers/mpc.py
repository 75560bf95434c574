"""MPC formulations condensed into mpQPs (paper eq. 9-11, 17-18).

Both problems are written as: z_{k+1} = Az z_k + Bz v_k, cost
    sum_{k=1}^{N-1} z_k' Qz z_k + z_N' Pz z_N + sum_{k=0}^{N-1} v_k' R v_k,
input-side bounds  Cu_z z_k + Cu_v v_k in [u_lb, u_ub] for k = 0..N-1, state bounds
Cx z_k in [x_lb, x_ub] for k = 1..N, and (option) a terminal set T z_N <= t.  Intersample
bounds (option): between two samples, under the held v_k, the state at a sub-sample instant
is affine in (z_k, v_k), z(k + tau) = A_tau z_k + B_tau v_k (the zero-order-hold response
at tau), and the chosen rows of Cx hold there too, for k = 0..N-1.
Substituting Z = Sz z_0 + Sv V gives the mpQP in theta = z_0:
    H = 2 (Sv' Qbar Sv + Rbar),  F = 2 Sz' Qbar Sv.
Two options change the substitution.  Move blocking (``blocks``): the moves are held over
blocks of stages, V = T V_b, and the mpQP's decisions are V_b (in the Delta-u form a block
holds u: its Delta u acts at the block's first stage and is zero in the others).  A theta map
(``theta_map``): z_0 = M theta, for parameters that enter z_0 in more than one place (the
reference preview's window, see :func:`offset_free`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_discrete_are

from controllers.errors import InvalidInputError, ShapeError
from controllers.mpqp import MPQP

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
    #: the blocks of theta in order, (name, size): "x" the state, "u_prev" u(k-1) (Delta-u form),
    #: "ref" the reference, "d" the disturbance estimate; None: "x" alone, or the paper's
    #: tracking layout [x, u_prev, ref] when Cu_z is nonzero
    parts: tuple[tuple[str, int], ...] | None = None
    #: soft state bounds: (rho_lin, rho_quad), one slack s >= 0 (a fraction of each bound) on
    #: every state bound of every stage, costing rho_lin s + rho_quad s^2 (an exact penalty when
    #: rho_lin exceeds the bounds' multipliers); None: hard bounds
    soft: tuple[float, float] | None = None
    #: intersample bounds: (A_tau, B_tau) per sub-sample instant of a hold, z(k + tau) =
    #: A_tau z_k + B_tau v_k; the rows ``intersample_rows`` of Cx keep [x_lb, x_ub] there too
    #: (softened with the other state bounds when ``soft`` is set)
    intersample: tuple[tuple[np.ndarray, np.ndarray], ...] = ()
    intersample_rows: tuple[int, ...] = ()
    #: the holds that get intersample rows: the first ``intersample_stages`` of the horizon
    #: (1: the hold of the move the law applies; None: all N)
    intersample_stages: int | None = None
    #: the rows of Cx whose bounds the slack of ``soft`` relaxes (None: all); the others stay hard
    soft_rows: tuple[int, ...] | None = None
    #: move blocking: the number of stages each move is held over (their sum is N); None: every
    #: stage its own move
    blocks: tuple[int, ...] | None = None
    #: z_0 = theta_map @ theta (nz x p); None: theta is z_0
    theta_map: np.ndarray | None = None
    #: offset blocking (Cagienard et al. 2007): the blocks hold the offset c_j of each stage's move
    #: from the LQR feedback, v_k = -K z_k + c_j (K the Riccati gain of Pz; v_0 is the first block's
    #: own move, so the first block must be one stage), instead of the move itself; the
    #: unconstrained law is then the LQR law whatever the blocks, and blocking only narrows how
    #: the law deviates from it where bounds are active
    block_offsets: bool = False
    #: the constraint horizon N_c: the bounds hold over the first N_c stages of the prediction,
    #: the inputs u_0..u_{N_c - 1} and the states x_1..x_{N_c} (a terminal set, when given, at the
    #: horizon's end); None: all N.  The law applies its first move and plans again at the next
    #: sample, so the bounds of the late stages shape only the plan's tail; dropping them cuts the
    #: regions several-fold on long horizons, and with the LQR terminal cost the unbounded tail is
    #: the LQR's plan
    constraint_horizon: int | None = None

    @property
    def layout(self) -> tuple[tuple[str, int], ...]:
        """The blocks of theta, (name, size) in order (see ``parts``)."""
        if self.parts is not None:
            return self.parts
        nz, m = self.Az.shape[0], self.Bz.shape[1]
        if not np.any(self.Cu_z):
            return (("x", nz),)
        nx = int(np.count_nonzero(self.Cx.any(axis=0)))
        return (("x", nx), ("u_prev", m), ("ref", nz - nx - m))

    @property
    def delta_u(self) -> bool:
        """Whether the decisions are input increments (u(k-1) in theta), not inputs."""
        return "u_prev" in dict(self.layout)

    @property
    def Cu_theta(self) -> np.ndarray:
        """Cu_z in theta's coordinates: the applied input is Cu_theta theta + v_0."""
        return self.Cu_z if self.theta_map is None else self.Cu_z @ self.theta_map

    def block_map(self) -> np.ndarray:
        """T of V = T V_b (N nv x blocks nv): each block's move over its stages (the Delta-u form:
        at its first stage only); the identity without ``blocks``."""
        return _hold_map(check_blocks(self.blocks, self.N), self.Bz.shape[1], every_stage=not self.delta_u)

    def lqr_gain(self) -> np.ndarray:
        """K (nv x nz) of v = -K z, the first move of the one-stage problem with the terminal cost
        Pz: the LQR gain when Pz is the Riccati solution of (Az, Bz, Qz, R)."""
        Bz, Pz = self.Bz, self.Pz
        return np.linalg.solve(self.R + Bz.T @ Pz @ Bz, Bz.T @ Pz @ self.Az)

    def _offset_map(self, pred: _Prediction) -> tuple[np.ndarray, np.ndarray]:
        """(Mc, Mth) of V = Mc C_b + Mth theta under offset blocking: v_0 = c_0 and v_k = -K z_k + c_j
        for the stages k >= 1 of block j; z_k = S0 theta + V0 V, so (I + Kbar V0) V = T C_b -
        Kbar S0 theta (Kbar: K at every stage but the first)."""
        nv, N = pred.nv, pred.N
        blocks = check_blocks(self.blocks, N)
        if blocks[0] != 1:
            raise InvalidInputError(f"offset blocking needs a first block of one stage (the move the law "
                                    f"applies is its own decision), got blocks {blocks}")
        K = self.lqr_gain()
        Kbar = np.zeros((N * nv, N * pred.nz))
        for k in range(1, N):
            Kbar[k * nv:(k + 1) * nv, k * pred.nz:(k + 1) * pred.nz] = K
        L = np.linalg.inv(np.eye(N * nv) + Kbar @ pred.V0)
        return L @ _hold_map(blocks, nv, every_stage=True), -L @ Kbar @ pred.S0

    def condense(self) -> MPQP:
        if self.N < 1:
            raise InvalidInputError(f"horizon N must be >= 1, got {self.N}")
        pred = self._prediction()
        H, F = self._cost(pred)
        rows = _Rows()
        self._input_rows(rows, pred)
        self._state_rows(rows, pred)
        self._intersample_rows(rows, pred)
        if self.terminal is not None:
            T, t = self.terminal
            nz = self.Bz.shape[0]
            rows.one_sided(T @ pred.Sv[-nz:], -T @ pred.Sz[-nz:], t, np.zeros(len(t)))
        G, E, W, scale = rows.stacked()
        if self.blocks is not None and self.block_offsets:
            Mc, Mth = self._offset_map(pred)  # V = Mc C_b + Mth theta
            H, F, G, E = Mc.T @ H @ Mc, F @ Mc + Mth.T @ H @ Mc, G @ Mc, E - G @ Mth
        elif self.blocks is not None:
            Tb = self.block_map()
            H, F, G = Tb.T @ H @ Tb, F @ Tb, G @ Tb
        if self.soft is not None:
            H, F, G, W, E = self._soften(H, F, G, W, E, scale)
        G, E, W = _prune(G, E, W)
        return MPQP(H, F, G, W, E, self.theta_lb, self.theta_ub)

    def _prediction(self) -> _Prediction:
        """The stacked predictions z_1..z_N = Sz z0 + Sv V and z_0..z_{N-1} = S0 z0 + V0 V."""
        nz, nv, N = self.Bz.shape[0], self.Bz.shape[1], self.N
        powers = [np.eye(nz)]
        for _ in range(N):
            powers.append(self.Az @ powers[-1])
        Sz = np.vstack(powers[1:])
        Sv = np.zeros((N * nz, N * nv))
        for k in range(1, N + 1):
            for j in range(k):
                Sv[(k - 1) * nz:k * nz, j * nv:(j + 1) * nv] = powers[k - 1 - j] @ self.Bz
        S0 = np.vstack([powers[0]] + powers[1:N])
        V0 = np.vstack([np.zeros((nz, N * nv)), Sv[:(N - 1) * nz]]) if N > 1 else np.zeros((nz, N * nv))
        if self.theta_map is not None:  # z_0 = M theta: the parameter parts in theta's coordinates
            M = np.asarray(self.theta_map, dtype=float)
            if M.shape != (nz, len(self.theta_lb)):
                raise ShapeError(f"theta_map must be {nz} x {len(self.theta_lb)} (z_0 = M theta), got "
                                 f"{M.shape}")
            Sz, S0 = Sz @ M, S0 @ M
        return _Prediction(Sz, Sv, S0, V0, nz, nv, N)

    def _cost(self, pred: _Prediction) -> tuple[np.ndarray, np.ndarray]:
        """(H, F) of the condensed cost."""
        nz, N = pred.nz, pred.N
        Qbar = np.zeros((N * nz, N * nz))
        for k in range(N - 1):
            Qbar[k * nz:(k + 1) * nz, k * nz:(k + 1) * nz] = self.Qz
        Qbar[(N - 1) * nz:, (N - 1) * nz:] = self.Pz
        Rbar = np.kron(np.eye(N), self.R)
        return 2.0 * (pred.Sv.T @ Qbar @ pred.Sv + Rbar), 2.0 * pred.Sz.T @ Qbar @ pred.Sv

    def _input_rows(self, rows: _Rows, pred: _Prediction) -> None:
        """Cu_z z_k + Cu_v v_k in [u_lb, u_ub], k = 0..N_c-1 (``constraint_horizon``, default N;
        never softened)."""
        zero = np.zeros(len(self.u_ub))
        for k in range(check_constraint_horizon(self.constraint_horizon, pred.N)):
            zk_z, zk_v = pred.before(k)
            rows.two_sided(self.Cu_z @ zk_v + self.Cu_v @ pred.select(k), -self.Cu_z @ zk_z,
                           self.u_lb, self.u_ub, zero, zero)

    def _state_rows(self, rows: _Rows, pred: _Prediction) -> None:
        """Cx z_k in [x_lb, x_ub], k = 1..N_c (``constraint_horizon``, default N)."""
        nz = pred.nz
        for k in range(1, check_constraint_horizon(self.constraint_horizon, pred.N) + 1):
            zk_z, zk_v = pred.Sz[(k - 1) * nz:k * nz], pred.Sv[(k - 1) * nz:k * nz]
            rows.two_sided(self.Cx @ zk_v, -self.Cx @ zk_z, self.x_lb, self.x_ub,
                           self._soft_scale(self.x_lb), self._soft_scale(self.x_ub))

    def _intersample_rows(self, rows: _Rows, pred: _Prediction) -> None:
        """The rows ``intersample_rows`` of Cx at each sub-sample instant of the first
        ``intersample_stages`` holds."""
        pick = list(self.intersample_rows)
        if self.intersample and not pick:
            raise InvalidInputError("intersample instants need intersample_rows (the rows of Cx to bound)")
        cx = self.Cx[pick]
        stages = pred.N if self.intersample_stages is None else min(pred.N, int(self.intersample_stages))
        for a_tau, b_tau in self.intersample:
            a_tau, b_tau = np.asarray(a_tau, dtype=float), np.asarray(b_tau, dtype=float)
            if a_tau.shape != self.Az.shape or b_tau.shape != self.Bz.shape:
                raise InvalidInputError(f"an intersample model must have A_tau {self.Az.shape} and B_tau "
                                        f"{self.Bz.shape}, got {a_tau.shape} and {b_tau.shape}")
            for k in range(stages):
                zk_z, zk_v = pred.before(k)
                rows.two_sided(cx @ (a_tau @ zk_v + b_tau @ pred.select(k)), -cx @ a_tau @ zk_z,
                               self.x_lb[pick], self.x_ub[pick], self._soft_scale(self.x_lb)[pick],
                               self._soft_scale(self.x_ub)[pick])

    def _soft_scale(self, bound: np.ndarray) -> np.ndarray:
        """The slack's weight in each state bound row: |bound| on the softened rows, 0 elsewhere."""
        scale = np.abs(np.asarray(bound, dtype=float))
        if self.soft_rows is not None:
            keep = np.zeros(scale.shape, dtype=bool)
            keep[list(self.soft_rows)] = True
            scale = np.where(keep, scale, 0.0)
        return scale

    def _soften(self, H, F, G, W, E, scale):
        """Add the slack as the last decision, shifted by c = rho_lin / (2 rho_quad) so that the
        linear penalty becomes part of the quadratic one: rho_lin s + rho_quad s^2 =
        rho_quad (s + c)^2 - const; with s' = s + c >= c the rows read G U - scale s' <= W - scale c."""
        rho_lin, rho_quad = (float(v) for v in self.soft)
        if not (rho_lin >= 0 and rho_quad > 0 and np.isfinite(rho_lin + rho_quad)):
            raise InvalidInputError("soft=(rho_lin, rho_quad) needs rho_lin >= 0 and rho_quad > 0, "
                                    f"got {self.soft}")
        c = rho_lin / (2.0 * rho_quad)
        nu = H.shape[0]
        H2 = np.zeros((nu + 1, nu + 1))
        H2[:nu, :nu] = H
        H2[nu, nu] = 2.0 * rho_quad
        F2 = np.hstack([F, np.zeros((F.shape[0], 1))])
        scale = np.where(np.isfinite(scale), scale, 0.0)
        G2 = np.hstack([G, -scale[:, None]])
        W2 = W - scale * c
        row = np.zeros((1, nu + 1))
        row[0, nu] = -1.0  # s' >= c
        return (H2, F2, np.vstack([G2, row]), np.concatenate([W2, [-c]]),
                np.vstack([E, np.zeros((1, E.shape[1]))]))


@dataclass(frozen=True)
class _Prediction:
    """Stacked predictions of a horizon (see :meth:`MPCSpec._prediction`)."""

    Sz: np.ndarray
    Sv: np.ndarray
    S0: np.ndarray
    V0: np.ndarray
    nz: int
    nv: int
    N: int

    def before(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """(z0 part, V part) of z_k, k = 0..N-1."""
        return self.S0[k * self.nz:(k + 1) * self.nz], self.V0[k * self.nz:(k + 1) * self.nz]

    def select(self, k: int) -> np.ndarray:
        """The matrix picking v_k out of V."""
        sel = np.zeros((self.nv, self.N * self.nv))
        sel[:, k * self.nv:(k + 1) * self.nv] = np.eye(self.nv)
        return sel


class _Rows:
    """The inequality rows G V <= W + E z0 in the order they are added, with each row's slack
    weight (0: never softened)."""

    def __init__(self) -> None:
        self.G: list[np.ndarray] = []
        self.E: list[np.ndarray] = []
        self.W: list[np.ndarray] = []
        self.scale: list[np.ndarray] = []

    def one_sided(self, g, e, w, scale) -> None:
        self.G.append(g)
        self.E.append(e)
        self.W.append(w)
        self.scale.append(scale)

    def two_sided(self, g, e, lb, ub, scale_lb, scale_ub) -> None:
        """g V - e z0 in [lb, ub]: the upper rows, then the lower ones."""
        self.one_sided(g, e, ub, scale_ub)
        self.one_sided(-g, -e, -np.asarray(lb), scale_lb)

    def stacked(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        return np.vstack(self.G), np.vstack(self.E), np.concatenate(self.W), np.concatenate(self.scale)


def check_blocks(blocks, N: int | None) -> tuple[int, ...]:
    """``blocks`` (stages per held move, summing to the horizon ``N``; None: to any horizon) as a
    tuple; (1,) * N for None; InvalidInputError for anything else."""
    if blocks is None:
        return (1,) * int(N or 0)
    try:
        out = tuple(int(b) for b in blocks)
        ok = all(float(b) == int(b) for b in blocks)
    except (TypeError, ValueError):
        out, ok = (), False
    if not ok or not out or min(out) < 1:
        raise InvalidInputError(f"blocks must be whole numbers of stages >= 1, e.g. (1, 2, 3), got "
                                f"{blocks!r}")
    if N is not None and sum(out) != N:
        raise InvalidInputError(f"blocks {out} hold the moves over {sum(out)} stages, but the horizon is "
                                f"N = {N}: they must sum to N")
    return out


def _hold_map(blocks: tuple[int, ...], nv: int, every_stage: bool) -> np.ndarray:
    """(sum(blocks) nv x len(blocks) nv): block j's decision at every stage of the block, or at its
    first stage only (``every_stage`` False: the Delta-u form's held input)."""
    T = np.zeros((sum(blocks) * nv, len(blocks) * nv))
    start = 0
    for j, size in enumerate(blocks):
        for k in range(start, start + (size if every_stage else 1)):
            T[k * nv:(k + 1) * nv, j * nv:(j + 1) * nv] = np.eye(nv)
        start += size
    return T


def check_constraint_horizon(stages, N: int) -> int:
    """The constraint horizon ``stages`` (1..N; None: N) as an int; InvalidInputError otherwise."""
    if stages is None:
        return int(N)
    if isinstance(stages, bool) or not isinstance(stages, (int, np.integer)) or not 1 <= stages <= N:
        raise InvalidInputError(f"the constraint horizon must be a whole number of stages in "
                                f"1..N = 1..{N}, got {stages!r}")
    return int(stages)


def _prune(G, E, W):
    """The rows that some (V, z0) can violate (finite bounds), exact duplicates once."""
    finite = np.isfinite(W)
    G, E, W = G[finite], E[finite], W[finite]
    key = np.round(np.hstack([G, E, W[:, None]]), 12)
    _, first = np.unique(key, axis=0, return_index=True)
    first = np.sort(first)
    nonzero = np.abs(np.hstack([G, E])).max(axis=1) > 0
    keep = first[nonzero[first]]
    return G[keep], E[keep], W[keep]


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
    from controllers.mpqp import Polytope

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
    _check_terminal(terminal_cost)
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


def tracking(A, B, C, Q, R, N, x_lb, x_ub, u_lb, u_ub, y_lb, y_ub, terminal_cost: str = "lqr") -> MPCSpec:
    """Delta-u tracking (paper eq. 17-18): theta = [x(k), u(k-1), y_ref(k)].

    Cost on e_k = x_k - [y_ref; 0] with the regulation Q (positions follow the
    reference, rates go to zero) for k = 1..N, R on Delta u; bounds on x_1..x_N and
    on u_k = u(k-1) + sum Delta u for every stage.  Terminal cost: ``"lqr"`` the Riccati
    solution of the Delta-u error system (state [x - C' y_ref, u(k-1)], input Delta u, the
    same Q and R), ``"q"`` the stage cost (the paper's P = Q).
    """
    A, B, C, Q, R = (np.asarray(M, dtype=float) for M in (A, B, C, Q, R))
    _check_terminal(terminal_cost)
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
    Pz = Qz
    if terminal_cost == "lqr":
        Ae, Be, Qe = delta_u_system(A, B, Q)
        P, _ = dlqr(Ae, Be, Qe, R)
        Mae = np.vstack([Me, np.hstack([np.zeros((m, n)), np.eye(m), np.zeros((m, ny))])])
        Pz = Mae.T @ P @ Mae
    # u_k = u_prev(z_k) + dv_k
    Cu_z = np.hstack([np.zeros((m, n)), np.eye(m), np.zeros((m, ny))])
    Cx = np.hstack([np.eye(n), np.zeros((n, m + ny))])
    lb = np.concatenate([x_lb, u_lb, y_lb])
    ub = np.concatenate([x_ub, u_ub, y_ub])
    return MPCSpec(Az=Az, Bz=Bz, Qz=Qz, Pz=_sym(Pz), R=R, N=int(N), Cu_z=Cu_z, Cu_v=np.eye(m),
                   u_lb=np.asarray(u_lb, float), u_ub=np.asarray(u_ub, float), Cx=Cx,
                   x_lb=np.asarray(x_lb, float), x_ub=np.asarray(x_ub, float),
                   theta_lb=lb, theta_ub=ub, parts=(("x", n), ("u_prev", m), ("ref", ny)))


def _check_terminal(terminal_cost: str) -> None:
    if terminal_cost not in TERMINAL_COSTS:
        raise InvalidInputError(f"terminal_cost must be one of {TERMINAL_COSTS}, got {terminal_cost!r}")


def _sym(M: np.ndarray) -> np.ndarray:
    return 0.5 * (M + M.T)


def delta_u_system(A, B, Q) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A_e, B_e, Q_e) of the Delta-u error system: state [x, u(k-1)], input Delta u."""
    n, m = B.shape
    Ae = np.block([[A, B], [np.zeros((m, n)), np.eye(m)]])
    Be = np.vstack([B, np.eye(m)])
    Qe = np.zeros((n + m, n + m))
    Qe[:n, :n] = Q
    return Ae, Be, Qe


def steady_state_map(A, B, Bd, Cr) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The target calculation: (M_xr, M_xd, M_ur, M_ud) with x_s = M_xr r + M_xd d and
    u_s = M_ur r + M_ud d the steady state of x+ = A x + B u + B_d d with C_r x_s = r.

    Needs as many tracked outputs as inputs and no transmission zero of (A, B, C_r) at 1.
    """
    A, B, Bd, Cr = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, Bd, Cr))
    n, m = B.shape
    nr = Cr.shape[0]
    if nr != m or Cr.shape[1] != n or Bd.shape[0] != n:
        raise InvalidInputError(f"the target calculation needs as many tracked outputs as inputs ({m}) "
                                f"and C_r of {n} columns, B_d of {n} rows; got C_r {Cr.shape}, "
                                f"B_d {Bd.shape}")
    M = np.block([[A - np.eye(n), B], [Cr, np.zeros((nr, m))]])
    if np.linalg.cond(M) > 1e12:
        raise InvalidInputError("the target calculation has no unique steady state: (A, B, C_r) has a "
                                "transmission zero at 1 (choose other tracked outputs)")
    T = np.linalg.inv(M)
    return T[:n, n:], -T[:n, :n] @ Bd, T[n:, n:], -T[n:, :n] @ Bd


@dataclass(frozen=True)
class _ThetaLayout:
    """Where the blocks of an offset-free law's theta = [x, (u(k-1)), (r), d] sit, and the
    target map's input part (u_s = M_ur r + M_ud d)."""

    n: int
    m: int
    nr: int
    nd: int
    delta_u: bool
    Mur: np.ndarray
    Mud: np.ndarray
    #: the reference block in z: "hold" r (the set point over the horizon), "window" [w_0..w_L]
    #: (w_0 the set point of the stage, shifted by one at each stage, the last one held), "ramp"
    #: [r_0, slope] (the set point moves by the slope at each stage)
    form: str = "hold"
    slots: int = 1  #: entries of nr in z's reference block

    @property
    def iu(self) -> int:  # u(k-1)
        return self.n

    @property
    def ir(self) -> int:  # r (its first slot: the set point of the stage)
        return self.n + (self.m if self.delta_u else 0)

    @property
    def ir1(self) -> int:  # the end of the first slot
        return self.ir + self.nr

    @property
    def id(self) -> int:  # d
        return self.ir + self.nr * self.slots

    def reference_dynamics(self) -> np.ndarray:
        """How z's reference block moves from one stage to the next."""
        nr, k = self.nr, self.slots
        a: np.ndarray = np.eye(nr * k)
        if self.form == "window":
            a = np.kron(np.eye(k, k, 1), np.eye(nr))
            a[-nr:, -nr:] = np.eye(nr)
        elif self.form == "ramp":
            a[:nr, nr:] = np.eye(nr)
        return a

    @property
    def nz(self) -> int:
        return self.id + self.nd

    def augmented(self, a, b, bd) -> tuple[np.ndarray, np.ndarray]:
        """(Az, Bz) of the plant (a, b, bd) in z = theta's coordinates."""
        n, m = self.n, self.m
        az = np.eye(self.nz)
        az[:n, :n] = a
        az[:n, self.id:] = bd
        az[self.ir:self.id, self.ir:self.id] = self.reference_dynamics()
        bz = np.zeros((self.nz, m))
        bz[:n] = b
        if self.delta_u:
            az[:n, self.iu:self.ir] = b
            bz[self.iu:self.ir] = np.eye(m)
        else:  # u = u_s(r, d) + v
            az[:n, self.ir:self.ir1] = b @ self.Mur
            az[:n, self.id:] += b @ self.Mud
        return az, bz


def _target_cost(lay: _ThetaLayout, A, B, Q, R, Mxr, Mxd, terminal_cost: str):
    """(Qz, Pz): Q on x - x_s and the terminal cost of the error system, in theta's coordinates."""
    n, m, nz = lay.n, lay.m, lay.nz
    Mx = np.zeros((n, nz))  # z -> x - x_s (the target of the stage's set point)
    Mx[:, :n] = np.eye(n)
    Mx[:, lay.ir:lay.ir1], Mx[:, lay.id:] = -Mxr, -Mxd
    Qz = Mx.T @ Q @ Mx
    if lay.delta_u:
        Mu = np.zeros((m, nz))  # z -> u(k-1) - u_s
        Mu[:, lay.iu:lay.ir] = np.eye(m)
        Mu[:, lay.ir:lay.ir1], Mu[:, lay.id:] = -lay.Mur, -lay.Mud
        Me = np.vstack([Mx, Mu])
        Ae, Be, Qe = delta_u_system(A, B, Q)
        P = dlqr(Ae, Be, Qe, R)[0] if terminal_cost == "lqr" else None
    else:
        Me = Mx
        P = dlqr(A, B, Q, R)[0] if terminal_cost == "lqr" else None
    return Qz, (Qz if P is None else Me.T @ P @ Me)


PREVIEWS = ("window", "ramp")


def ramp_weights(N: int) -> tuple[np.ndarray, np.ndarray]:
    """(alpha, beta): the least-squares line r_k ~ r_0 + k s through the set points r_1..r_N of a
    horizon has r_0 = alpha . r and s = beta . r (N = 1: s = 0, r_0 = r_1)."""
    k = np.arange(1, N + 1, dtype=float)
    if N == 1:
        return np.ones(1), np.zeros(1)
    w = (k - k.mean()) / np.sum((k - k.mean()) ** 2)
    return 1.0 / N - k.mean() * w, w


def _preview_box(form: str, steps: int, r_lb: np.ndarray, r_ub: np.ndarray):
    """(theta lb, theta ub) of the reference block: the set point's box, once per previewed
    sample (window), or the exact box of (r_0, slope) over set points within it (ramp)."""
    if form == "window":
        return np.tile(r_lb, steps), np.tile(r_ub, steps)
    if form == "ramp":
        lo, hi = [], []
        for w in ramp_weights(steps):
            lo.append(np.sum(np.where(w[:, None] > 0, w[:, None] * r_lb, w[:, None] * r_ub), axis=0))
            hi.append(np.sum(np.where(w[:, None] > 0, w[:, None] * r_ub, w[:, None] * r_lb), axis=0))
        return np.concatenate(lo), np.concatenate(hi)
    return r_lb, r_ub


def offset_free(A, B, Bd, Cr, Q, R, N, x_lb, x_ub, u_lb, u_ub, d_lb, d_ub, *, r_lb=None, r_ub=None,
                x_theta_lb=None, x_theta_ub=None, delta_u: bool = True,
                terminal_cost: str = "lqr", intersample=(), intersample_rows=(),
                intersample_stages: int | None = None, preview: str | None = None,
                preview_steps: int | None = None, blocks=None) -> MPCSpec:
    """Offset-free MPC on the model x+ = A x + B u + B_d d with a constant disturbance d.

    theta = [x, u(k-1) (Delta-u form), r (when r_lb/r_ub are given), d]: the state and the
    disturbance come from an observer, r are the set points of the tracked outputs C_r x.
    The cost penalizes the deviation from the target (x_s, u_s) of :func:`steady_state_map`:
    x_k - x_s with Q for k = 1..N and, in the Delta-u form, Delta u with R (terminal cost the
    Riccati solution of the Delta-u error system [x - x_s, u(k-1) - u_s]), or, in the u form,
    u_k - u_s with R (terminal cost the LQR of (A, B, Q, R)); ``terminal_cost="q"``: P = Q.
    The constraints bound the absolute x_k and u_k, so the law is exact for the original
    bounds whatever the target.  The decision of the u form is v = u - u_s (the applied input
    is u_s + v, i.e. Cu_z theta + v); of the Delta-u form, Delta u.  ``intersample``: the
    plant's (A_tau, B_tau, B_d,tau) at sub-sample instants of a hold, where the states
    ``intersample_rows`` keep their bounds too (see :class:`MPCSpec`).

    Reference preview (``preview``, tracking only): the set points of the coming stages are
    parameters, each stage's cost is measured against its own.  ``"window"``: theta's block
    ``preview`` is r_1..r_L (L = ``preview_steps``, default N; r_k the set point k stages
    ahead, the last one held beyond L); ``"ramp"``: the block ``ramp`` is (r_0, s), the
    least-squares line r_k ~ r_0 + k s through r_1..r_N (:func:`ramp_weights`): 2 nr parameters
    whatever the horizon.  ``blocks``: move blocking (:class:`MPCSpec`).
    """
    A, B, Bd, Cr, Q, R = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, Bd, Cr, Q, R))
    _check_terminal(terminal_cost)
    n, m = B.shape
    nd = Bd.shape[1]
    track = r_lb is not None or r_ub is not None
    if track and (r_lb is None or r_ub is None):
        raise InvalidInputError("give both r_lb and r_ub (the set points' box), or neither")
    Mxr, Mxd, Mur, Mud = steady_state_map(A, B, Bd, Cr)
    nr = Cr.shape[0] if track else 0
    if not track:
        Mxr, Mur = Mxr[:, :0], Mur[:, :0]
    form, steps = _preview_form(preview, preview_steps, int(N), track)
    x_lb, x_ub, u_lb, u_ub = (np.asarray(v, dtype=float) for v in (x_lb, x_ub, u_lb, u_ub))
    th_x_lb = x_lb if x_theta_lb is None else np.asarray(x_theta_lb, dtype=float)
    th_x_ub = x_ub if x_theta_ub is None else np.asarray(x_theta_ub, dtype=float)
    slots = {"hold": 1, "window": steps + 1, "ramp": 2}[form]
    lay = _ThetaLayout(n, m, nr, nd, delta_u, Mur, Mud, form, slots)
    nz = lay.nz
    Z = np.zeros
    Az, Bz = lay.augmented(A, B, Bd)
    subs = tuple(lay.augmented(*(np.atleast_2d(np.asarray(M, dtype=float)) for M in model))
                 for model in intersample)
    Qz, Pz = _target_cost(lay, A, B, Q, R, Mxr, Mxd, terminal_cost)
    Cu_z = Z((m, nz))
    if delta_u:
        Cu_z[:, lay.iu:lay.ir] = np.eye(m)
    else:
        Cu_z[:, lay.ir:lay.ir1], Cu_z[:, lay.id:] = Mur, Mud
    Cx = Z((n, nz))
    Cx[:, :n] = np.eye(n)
    ref_part: list = []
    r_box: tuple = ()
    if track:
        r_box = _preview_box(form, steps, np.asarray(r_lb, float), np.asarray(r_ub, float))
        ref_part = [({"hold": "ref", "window": "preview", "ramp": "ramp"}[form], len(r_box[0]))]
    parts = [("x", n)] + ([("u_prev", m)] if delta_u else []) + ref_part + [("d", nd)]
    lb = [th_x_lb] + ([u_lb] if delta_u else []) + list(r_box[:1]) + [np.asarray(d_lb, float)]
    ub = [th_x_ub] + ([u_ub] if delta_u else []) + list(r_box[1:]) + [np.asarray(d_ub, float)]
    theta_lb = np.concatenate(lb)
    theta_map = None
    if form == "window":  # z's window [w_0, w_1..w_L] from theta's r_1..r_L: w_0 = r_1 (the stage
        # cost reads w_k at stage k only, so w_0 is never read; a copy keeps theta free of it)
        theta_map = np.zeros((nz, len(theta_lb)))
        theta_map[:lay.ir, :lay.ir] = np.eye(lay.ir)
        theta_map[lay.ir:lay.ir1, lay.ir:lay.ir + nr] = np.eye(nr)
        theta_map[lay.ir1:, lay.ir:] = np.eye(nz - lay.ir1)
    return MPCSpec(Az=Az, Bz=Bz, Qz=_sym(Qz), Pz=_sym(Pz), R=R, N=int(N), Cu_z=Cu_z, Cu_v=np.eye(m),
                   u_lb=u_lb, u_ub=u_ub, Cx=Cx, x_lb=x_lb, x_ub=x_ub,
                   theta_lb=theta_lb, theta_ub=np.concatenate(ub), parts=tuple(parts),
                   intersample=subs, intersample_rows=tuple(int(i) for i in intersample_rows),
                   intersample_stages=intersample_stages, theta_map=theta_map,
                   blocks=None if blocks is None else check_blocks(blocks, int(N)))


def _preview_form(preview, steps, N: int, track: bool) -> tuple[str, int]:
    """("hold" | "window" | "ramp", the previewed stages), checked."""
    if preview is None:
        if steps is not None:
            raise InvalidInputError("preview_steps needs a preview (preview='window')")
        return "hold", 0
    if preview not in PREVIEWS:
        raise InvalidInputError(f"preview must be one of {PREVIEWS} or None, got {preview!r}")
    if not track:
        raise InvalidInputError("a reference preview needs set points: it is an option of the tracking "
                                "laws (r_lb and r_ub given), not of regulation")
    if preview == "ramp":
        if steps is not None:
            raise InvalidInputError("preview_steps is for preview='window'; the ramp is fitted over the "
                                    "horizon")
        if N < 2:  # a line through one set point has no slope: its box would have no interior
            raise InvalidInputError("the ramp preview fits a line through the set points of the horizon's "
                                    "stages: it needs N >= 2 (at N = 1 use preview='window')")
        return "ramp", N
    steps = N if steps is None else steps
    if isinstance(steps, bool) or not isinstance(steps, int) or not 1 <= steps <= N:
        raise InvalidInputError(f"preview_steps must be a whole number of stages in 1..N = {N}, got "
                                f"{steps!r}")
    return "window", steps
