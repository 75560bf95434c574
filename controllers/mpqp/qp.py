"""One QP of the family at a fixed theta, solved by proxsuite and confirmed exactly.

proxsuite's answer is used only to guess the active set: that set is then polished
by an exact primal-dual active-set iteration on the KKT system, so the returned
active set, U and multipliers are exact to round-off.  Infeasibility claimed by
proxsuite is confirmed by an LP (HiGHS).
"""

from __future__ import annotations

import numpy as np
import proxsuite
from scipy.linalg import qr
from scipy.optimize import nnls

from controllers.errors import SolverError
from controllers.mpqp.dual_kernel import gi_solve
from controllers.mpqp.lp import feasible_point
from controllers.mpqp.problem import MPQP

ACTIVE_TOL = 1e-7  #: slack below which a constraint is taken as active (scaled by row norm)
POLISH_ITERS = 500


class QPOracle:
    """Solves the QP at given theta values, reusing one proxsuite workspace."""

    def __init__(self, prob: MPQP) -> None:
        self.prob = prob
        qp = proxsuite.proxqp.dense.QP(prob.n, 0, prob.q, False, proxsuite.proxqp.dense.HessianType.Dense,
                                       proxsuite.proxqp.dense.DenseBackend.PrimalDualLDLT)
        qp.settings.eps_abs = 1e-7  # a guess for the exact polish, no more
        qp.settings.eps_rel = 0.0
        qp.settings.eps_primal_inf = 1e-12
        qp.settings.eps_dual_inf = 1e-12
        qp.settings.max_iter = 300
        qp.settings.verbose = False
        qp.init(prob.H, np.zeros(prob.n), None, None, prob.G, np.full(prob.q, -1e20), prob.W.copy())
        self._qp = qp
        self._row_norm = np.maximum(np.linalg.norm(prob.G, axis=1), 1e-300)

    def solve_raw(self, theta: np.ndarray) -> np.ndarray:
        """proxsuite's own answer at ``theta`` (no polish): what a plain online MPC would apply."""
        prob = self.prob
        self._qp.update(g=prob.F.T @ theta, u=prob.W + prob.E @ theta, l=np.full(prob.q, -1e20))
        self._qp.solve()
        return np.array(self._qp.results.x)

    def solve(self, theta: np.ndarray) -> tuple[tuple[int, ...], np.ndarray, np.ndarray] | None:
        """(active set, U*, multipliers on the active set) at ``theta``, or None if infeasible."""
        prob = self.prob
        rhs = prob.W + prob.E @ theta
        qp = self._qp
        qp.update(g=prob.F.T @ theta, u=rhs, l=np.full(prob.q, -1e20))
        qp.solve()
        status = qp.results.info.status
        if status != proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED:
            point = feasible_point(prob.G, rhs)
            if point is None:
                return None
            guess = point
        else:
            guess = np.array(qp.results.x)
        slack = (rhs - prob.G @ guess) / self._row_norm
        active = np.nonzero(slack <= ACTIVE_TOL * max(1.0, np.abs(rhs).max()))[0]
        out = polish(prob, theta, active, guess)
        if out is None:
            raise SolverError(f"the active-set polish did not converge at theta={theta.tolist()}; "
                              "the problem may be badly scaled (scale theta and U to order 1)")
        return out


def kkt(prob: MPQP, theta: np.ndarray, active: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """U and multipliers of the equality-constrained QP with ``active`` (independent rows)."""
    if active.size == 0:
        return -prob.HiF @ theta, np.zeros(0)
    s = prob.GHiG[np.ix_(active, active)]
    lam = -np.linalg.solve(s, prob.W[active] + (prob.E[active] + prob.GHiF[active]) @ theta)
    u = -prob.HiF @ theta - prob.H_inv @ prob.G[active].T @ lam
    return u, lam


def independent(prob: MPQP, rows: np.ndarray) -> bool:
    """Whether constraint rows ``rows`` are linearly independent (LICQ), via the Cholesky
    factor of G_A H^-1 G_A' (positive definite exactly when they are)."""
    if rows.size == 0:
        return True
    if rows.size > prob.n:
        return False
    s = prob.GHiG[np.ix_(rows, rows)]
    try:
        chol = np.linalg.cholesky(s)
    except np.linalg.LinAlgError:
        return False
    # d_k^2 / s_kk = squared sine of the angle (H^-1 metric) between row k and the earlier rows;
    # a row whose own size is negligible against the others counts as dependent too
    piv = np.diag(chol) ** 2
    diag = np.diag(s)
    return bool((piv / np.maximum(diag, 1e-300)).min() > 1e-12 and piv.min() > 1e-14 * diag.max())


def optimal_at(prob: MPQP, theta: np.ndarray, active: tuple[int, ...], tol: float = 1e-9) -> bool:
    """Whether ``active`` (independent rows) is an optimal active set at ``theta`` (exact KKT)."""
    a = np.asarray(active, dtype=int)
    if a.size > prob.n or not independent(prob, a):
        return False
    try:
        u, lam = kkt(prob, theta, a)
    except np.linalg.LinAlgError:
        return False
    rhs = prob.W + prob.E @ theta
    scale = max(1.0, float(np.abs(rhs).max()))
    return bool((lam.size == 0 or lam.min() >= -tol * scale) and np.all(prob.G @ u <= rhs + tol * scale))


def independent_support(prob: MPQP, theta: np.ndarray, u: np.ndarray,
                        candidates: np.ndarray) -> np.ndarray:
    """Among active ``candidates`` at ``u``, a linearly independent subset carrying
    non-negative multipliers (NNLS on the stationarity condition gives a basic solution)."""
    if candidates.size == 0:
        return candidates
    r = -(prob.H @ u + prob.F.T @ theta)
    lam, _ = nnls(prob.G[candidates].T, r)
    support = candidates[lam > 1e-12 * max(1.0, lam.max(initial=0.0))]
    if support.size:
        gs = prob.G[support]
        rank = np.linalg.matrix_rank(gs, tol=1e-10 * max(1.0, np.abs(gs).max()))
        if rank < support.size:
            _, _, piv = qr(gs.T, pivoting=True, mode="economic")
            support = np.sort(support[piv[:rank]])
    return support


def polish(prob: MPQP, theta: np.ndarray, guess: np.ndarray, x0: np.ndarray) -> tuple[
        tuple[int, ...], np.ndarray, np.ndarray] | None:
    """Primal active-set method (Nocedal & Wright, Alg. 16.3) from a near-optimal point.

    ``x0`` is (nearly) feasible and ``guess`` the constraints tight there; the working
    set starts as an independent subset of them and the iteration ends at the exact
    optimum with an independent optimal active set and its multipliers.
    """
    rhs = prob.W + prob.E @ theta
    c = prob.F.T @ theta
    scale = max(1.0, np.abs(rhs).max())
    tol = 1e-10 * scale
    x = np.array(x0, dtype=float)
    work = independent_support(prob, theta, x, np.asarray(sorted(set(int(i) for i in guess)), dtype=int))
    for _ in range(POLISH_ITERS):
        grad = prob.H @ x + c
        if work.size:
            s = prob.GHiG[np.ix_(work, work)]
            mu = -np.linalg.solve(s, prob.GHi[work] @ grad)
            step = -prob.H_inv @ (grad + prob.G[work].T @ mu)
        else:
            mu = np.zeros(0)
            step = -prob.H_inv @ grad
        if np.linalg.norm(step) <= 1e-12 * max(1.0, np.linalg.norm(x)):
            if mu.size == 0 or mu.min() >= -1e-12 * max(1.0, np.abs(mu).max()):
                u, lam = kkt(prob, theta, work)  # exact re-solve on the final set
                if np.max(prob.G @ u - rhs, initial=-np.inf) > 1e3 * tol:
                    return None
                return tuple(int(i) for i in work), u, lam
            work = np.delete(work, int(np.argmin(mu)))
            continue
        rate = prob.G @ step
        rate[work] = 0.0
        slack = rhs - prob.G @ x
        blocking = np.nonzero(rate > 1e-14 * max(1.0, np.abs(rate).max()))[0]
        alpha, block = 1.0, -1
        if blocking.size:
            ratios = np.maximum(slack[blocking], 0.0) / rate[blocking]
            k = int(np.argmin(ratios))
            if ratios[k] < 1.0:
                alpha, block = float(ratios[k]), int(blocking[k])
        x = x + alpha * step
        if block >= 0:
            work = np.sort(np.append(work, block))
    return None


def dual_active_set(prob: MPQP, theta: np.ndarray, start: tuple[int, ...],
                    max_iter: int = 200) -> tuple[tuple[int, ...], np.ndarray, np.ndarray] | None | str:
    """Compiled Goldfarb-Idnani (see :func:`dual_active_set_py`); same contract."""
    status, work, x, lam = gi_solve(prob.H_inv, prob.G, prob.GHi, prob.GHiG, prob.GHiF, prob.HiF,
                                    prob.W, prob.E, np.ascontiguousarray(theta, dtype=float),
                                    np.asarray(start, dtype=np.int64), max_iter)
    if status == 1:
        return None
    if status == 2:
        return "fail"
    return tuple(int(i) for i in work), x, lam


def dual_active_set_py(prob: MPQP, theta: np.ndarray, start: tuple[int, ...],
                       max_iter: int = 200) -> tuple[tuple[int, ...], np.ndarray, np.ndarray] | None | str:
    """Goldfarb-Idnani dual active-set method, warm-started from ``start``.

    Exact (KKT solves on the working set).  ``start`` is first reduced until its
    multipliers at ``theta`` are non-negative (a dual-feasible start), then violated
    constraints are added one at a time, with partial steps dropping constraints
    whose multipliers reach zero.  Returns (active, U, multipliers), None when the QP
    is infeasible (a violated row that no multiplier change can fix), or "fail" on
    an iteration limit.
    """
    rhs = prob.W + prob.E @ theta
    tol = 1e-10 * max(1.0, float(np.abs(rhs).max()))
    work = np.array(sorted(start), dtype=int)
    if not independent(prob, work):
        work = np.zeros(0, dtype=int)
    for _ in range(work.size + 1):  # dual-feasible start
        x, lam = kkt(prob, theta, work)
        if lam.size == 0 or lam.min() >= 0.0:
            break
        work = np.delete(work, int(np.argmin(lam)))
    Hi = prob.H_inv
    for _ in range(max_iter):
        viol = prob.G @ x - rhs
        if work.size:
            viol[work] = -np.inf
        j = int(np.argmax(viol))
        if viol[j] <= tol:
            return tuple(int(i) for i in work), x, lam
        lam_j = 0.0
        for _inner in range(prob.n + prob.q + 1):
            gj = prob.G[j]
            if work.size:
                r = np.linalg.solve(prob.GHiG[np.ix_(work, work)], prob.GHi[work] @ gj)
                z = -(Hi @ gj - Hi @ prob.G[work].T @ r)
            else:
                r = np.zeros(0)
                z = -(Hi @ gj)
            gz = float(gj @ z)  # < 0 unless gj depends on the working rows
            t2 = (float(gj @ x) - rhs[j]) / -gz if gz < -1e-10 * max(1.0, float(gj @ gj)) else np.inf
            pos = np.nonzero(r > 1e-14)[0]
            if pos.size:
                ratios = lam[pos] / r[pos]
                kk = int(np.argmin(ratios))
                t1, drop = float(ratios[kk]), int(pos[kk])
            else:
                t1, drop = np.inf, -1
            if not np.isfinite(t1) and not np.isfinite(t2):
                return None  # infeasible
            t = min(t1, t2)
            if np.isfinite(t2):
                x = x + t * z
            lam = lam - t * r
            lam_j += t
            if t2 <= t1:
                work = np.append(work, j)
                lam = np.append(lam, lam_j)
                order = np.argsort(work)
                work, lam = work[order], lam[order]
                break
            work = np.delete(work, drop)
            lam = np.delete(lam, drop)
        else:
            return "fail"
        # refresh exactly on the new working set (removes drift)
        x, lam = kkt(prob, theta, work)
        lam = np.maximum(lam, 0.0) if lam.size and lam.min() > -1e-9 else lam
    return "fail"
