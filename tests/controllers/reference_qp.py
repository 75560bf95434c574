"""Pure-Python Goldfarb-Idnani dual active-set method: the tests' reference for the compiled one."""

from __future__ import annotations

import numpy as np

from controllers.mpqp.dual_kernel import RAY_REACH
from controllers.mpqp.kkt import independent, kkt
from controllers.mpqp.lp import least_violation
from controllers.mpqp.qp import QPResult, QPStatus
from controllers.tolerances import INFEASIBLE_TOL


def dual_active_set_py(prob, theta: np.ndarray, start: tuple[int, ...], max_iter: int = 200) -> QPResult:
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
            return QPResult(QPStatus.OPTIMAL, tuple(int(i) for i in work), x, lam)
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
            if not np.isfinite(t1) and not np.isfinite(t2):  # the ray must hold (dual_kernel's docstring)
                v = gj - prob.G[work].T @ r
                viol = float(gj @ x) - rhs[j]
                vn = float(np.linalg.norm(v))
                reach = np.inf if vn == 0 else (viol - float(v @ x)) / vn
                holds = viol > 0 and reach > RAY_REACH * (1 + np.linalg.norm(x))
                if not holds and len(start):  # from a cold start once, as the compiled one
                    return dual_active_set_py(prob, theta, (), max_iter)
                if not holds and least_violation(prob.G, rhs) <= INFEASIBLE_TOL:
                    return QPResult(QPStatus.STALLED)
                return QPResult(QPStatus.INFEASIBLE)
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
            return QPResult(QPStatus.STALLED)
        # refresh exactly on the new working set (removes drift)
        x, lam = kkt(prob, theta, work)
        lam = np.maximum(lam, 0.0) if lam.size and lam.min() > -1e-9 else lam
    return QPResult(QPStatus.STALLED)
