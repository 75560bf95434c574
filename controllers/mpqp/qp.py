"""One QP of the family at a fixed theta, solved by proxsuite and confirmed exactly.

proxsuite's answer is used only to guess the active set: that set is then polished
by an exact primal-dual active-set iteration on the KKT system, so the returned
active set, U and multipliers are exact to round-off.  Infeasibility claimed by
proxsuite is confirmed by an LP (HiGHS).  Where the polish from proxsuite's point stalls
(a heavily degenerate point, where the primal method cycles), DAQP's answer (at tolerances
of 1e-12) is the second guess, confirmed by an exact KKT check of its tight rows or polished
the same way: DAQP is a dual active-set method with anti-cycling safeguards, and it settles
the points where both of our exact methods stall.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import daqp
import numpy as np
import proxsuite

from controllers.mpqp.dual_kernel import gi_solve
from controllers.mpqp.kkt import independent, independent_support, kkt
from controllers.mpqp.lp import feasible_point, least_violation
from controllers.mpqp.problem import MPQP
from controllers.tolerances import INFEASIBLE_TOL


class QPStatus(enum.Enum):
    """Outcome of one exact QP solve."""

    OPTIMAL = "optimal"  #: exact optimum with an independent optimal active set
    INFEASIBLE = "infeasible"  #: no U satisfies the constraints at this theta
    STALLED = "stalled"  #: the method hit its iteration limit (degeneracy): no answer


@dataclass(frozen=True)
class QPResult:
    """The outcome of a QP solve at one theta; ``active``, ``u`` and ``lam`` (multipliers on the
    active set) are set when the status is OPTIMAL."""

    status: QPStatus
    active: tuple[int, ...] = ()
    u: np.ndarray | None = None
    lam: np.ndarray | None = None

    @property
    def optimal(self) -> bool:
        return self.status is QPStatus.OPTIMAL


INFEASIBLE = QPResult(QPStatus.INFEASIBLE)
STALLED = QPResult(QPStatus.STALLED)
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
        self._H = np.ascontiguousarray(prob.H, dtype=float)  # DAQP takes C-ordered doubles
        self._G = np.ascontiguousarray(prob.G, dtype=float)

    def solve_raw(self, theta: np.ndarray) -> np.ndarray:
        """proxsuite's own answer at ``theta`` (no polish): what a plain online MPC would apply."""
        prob = self.prob
        self._qp.update(g=prob.F.T @ theta, u=prob.W + prob.E @ theta, l=np.full(prob.q, -1e20))
        self._qp.solve()
        return np.array(self._qp.results.x)

    def solve(self, theta: np.ndarray, *, then_daqp: bool = True) -> QPResult:
        """The exact optimum at ``theta`` (OPTIMAL), INFEASIBLE, or STALLED when the polish did not
        converge (a badly scaled or heavily degenerate problem) and then (``then_daqp``, for a
        caller that has not asked DAQP already) neither did :meth:`solve_daqp`."""
        prob = self.prob
        rhs = prob.W + prob.E @ theta
        qp = self._qp
        qp.update(g=prob.F.T @ theta, u=rhs, l=np.full(prob.q, -1e20))
        qp.solve()
        status = qp.results.info.status
        if status != proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED:
            point = feasible_point(prob.G, rhs)
            if point is None:
                return INFEASIBLE
            guess = point
        else:
            guess = np.array(qp.results.x)
        res = polish(prob, theta, self._tight(rhs, guess), guess)
        if res.status is QPStatus.STALLED and then_daqp:
            return self.solve_daqp(theta)
        return res

    def _tight(self, rhs: np.ndarray, x: np.ndarray) -> np.ndarray:
        slack = (rhs - self.prob.G @ x) / self._row_norm
        return np.nonzero(slack <= ACTIVE_TOL * np.maximum(1.0, np.abs(rhs)))[0]

    def solve_daqp(self, theta: np.ndarray) -> QPResult:
        """DAQP's answer at ``theta`` as the guess, made exact: its tight rows' independent
        support when the exact KKT check says that set is optimal, else a polish from its point.
        STALLED when neither settles it (DAQP's word alone never decides)."""
        prob = self.prob
        rhs = prob.W + prob.E @ theta
        x, _, flag, _ = daqp.solve(self._H, np.ascontiguousarray(prob.F.T @ theta), self._G, rhs,
                                   np.full(prob.q, -1e30), np.zeros(prob.q, dtype=np.int32),
                                   primal_tol=1e-12, dual_tol=1e-12)
        if flag not in (1, 2):  # 1 optimal, 2 soft optimal; anything else is no usable guess
            return STALLED
        x = np.asarray(x, dtype=float)
        tight = self._tight(rhs, x)
        # DAQP's tight rows first: on a nearly dependent set, a polish can end on a set one row
        # short, whose KKT point violates that row by round-off and lies far from the optimum
        # (all of them when they are independent; the rank test of the support drops rows of a
        # nearly dependent set that the Cholesky test keeps)
        for work in (tight, independent_support(prob, theta, x, tight)):
            if independent(prob, work):
                u, lam = kkt(prob, theta, work)
                if _is_kkt_point(prob, rhs, work, u, lam, 1e-12):
                    return QPResult(QPStatus.OPTIMAL, tuple(int(i) for i in work), u, lam)
        return polish(prob, theta, tight, x)


def _is_kkt_point(prob: MPQP, rhs: np.ndarray, work: np.ndarray, u: np.ndarray, lam: np.ndarray,
                  tol: float) -> bool:
    """Whether (u, lam), stationary by construction, is a KKT point: multipliers >= 0 (within
    ``tol`` times the largest, at least 1), every row held and the working rows tight (within
    ``tol`` times each row's own right-hand side, at least 1)."""
    lam_lim = tol * max(1.0, float(np.abs(lam).max(initial=0.0)))
    return bool((lam.size == 0 or lam.min() >= -lam_lim) and _holds(prob.G @ u, rhs, work, tol))


def _holds(gu: np.ndarray, rhs: np.ndarray, work: np.ndarray, tol: float) -> bool:
    """Whether G u = ``gu`` holds every row and keeps the working rows tight, each within ``tol``
    times its own right-hand side (at least 1; a nearly dependent set's round-off can leave them
    slack: then it is no KKT point).  Per row: one far-off row (|W_i| of 1e7, as a linear term
    shifted out of a nearly singular H gives) must not loosen the test of the others."""
    lim = tol * np.maximum(1.0, np.abs(rhs))
    tight = work.size == 0 or np.all(np.abs(gu[work] - rhs[work]) <= lim[work])
    return bool(np.all(gu - rhs <= lim) and tight)


def polish(prob: MPQP, theta: np.ndarray, guess: np.ndarray, x0: np.ndarray) -> QPResult:
    """Primal active-set method (Nocedal & Wright, Alg. 16.3) from a near-optimal point.

    ``x0`` is (nearly) feasible and ``guess`` the constraints tight there; the working
    set starts as an independent subset of them and the iteration ends at the exact
    optimum with an independent optimal active set and its multipliers.

    A full step (no row blocks it) ends at the working set's own minimum, so the next
    iteration goes to the multipliers whatever its step's size: on nearly dependent working
    rows that step is round-off of 1e-10 and more, and the walk took it again and again (on the
    Ts 0.05 N 5 law 920 polishes ran their 500 iterations so, 15.3 s of a 30 s walk; now 119 stop
    early, 0.06 s, and the walk builds 24 507 regions in those 30 s instead of 13 497). A
    working set met again with x not moved since is a cycle: STALLED at once.
    """
    rhs = prob.W + prob.E @ theta
    c = prob.F.T @ theta
    tol = 1e-10
    x = np.array(x0, dtype=float)
    work = independent_support(prob, theta, x, np.asarray(sorted(set(int(i) for i in guess)), dtype=int))
    full_step = False  # the last step was a full one: x is the working set's own minimum
    still: set[tuple[int, ...]] = set()  # the working sets met since x last moved
    for _ in range(POLISH_ITERS):
        key = tuple(work.tolist())
        if key in still:
            return STALLED  # the same set at the same point: the iteration cycles
        still.add(key)
        grad = prob.H @ x + c
        if work.size:
            s = prob.GHiG[np.ix_(work, work)]
            try:
                mu = -np.linalg.solve(s, prob.GHi[work] @ grad)
            except np.linalg.LinAlgError:  # a blocking row joined a (numerically) dependent set
                return STALLED
            step = -prob.H_inv @ (grad + prob.G[work].T @ mu)
        else:
            mu = np.zeros(0)
            step = -prob.H_inv @ grad
        if full_step or np.linalg.norm(step) <= 1e-12 * max(1.0, float(np.linalg.norm(x))):
            full_step = False
            if mu.size == 0 or mu.min() >= -1e-12 * max(1.0, np.abs(mu).max()):
                u, lam = kkt(prob, theta, work)  # exact re-solve on the final set
                if not _holds(prob.G @ u, rhs, work, 1e3 * tol):
                    return STALLED
                if lam.size == 0 or lam.min() >= -1e-12 * max(1.0, np.abs(lam).max()):
                    return QPResult(QPStatus.OPTIMAL, tuple(int(i) for i in work), u, lam)
                # x was off the working rows by the guess's tolerance, and on a nearly dependent
                # set that error moved the multipliers by far more: go on from the exact point
                x = u
                still.clear()
                continue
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
        if alpha > 0.0:
            still.clear()
        full_step = block < 0
        x = x + alpha * step
        if block >= 0:
            work = np.sort(np.append(work, block))
    return STALLED


def dual_active_set(prob: MPQP, theta: np.ndarray, start: tuple[int, ...], max_iter: int = 200) -> QPResult:
    """Goldfarb-Idnani dual active-set method (compiled), warm-started from ``start``.

    Exact (KKT solves on the working set).  ``start`` is first reduced until its
    multipliers at ``theta`` are non-negative (a dual-feasible start), then violated
    constraints are added one at a time, with partial steps dropping constraints whose
    multipliers reach zero.  INFEASIBLE when a violated row no multiplier change can fix and
    its dual ray holds (where the ray's residual leaves that open: once more from a cold start,
    then an LP that finds no feasible U; see :mod:`controllers.mpqp.dual_kernel`), STALLED on the
    iteration limit.  (tests/controllers/reference_qp.py holds the same method in plain Python,
    the tests' reference.)
    """
    theta = np.ascontiguousarray(theta, dtype=float)
    args = (prob.H_inv, prob.G, prob.GHi, prob.GHiG, prob.GHiF, prob.HiF, prob.W, prob.E, theta)
    status, work, x, lam, _ = gi_solve(*args, np.asarray(start, dtype=np.int64), max_iter)
    if status == 3 and len(start):  # the warm start led to nearly dependent rows: from cold once
        status, work, x, lam, _ = gi_solve(*args, np.zeros(0, dtype=np.int64), max_iter)
    if status == 1:
        return INFEASIBLE
    if status == 3:  # a dual ray that does not hold by itself (dual_kernel): an LP decides
        rhs = prob.W + prob.E @ theta
        return INFEASIBLE if least_violation(prob.G, rhs) > INFEASIBLE_TOL else STALLED
    if status == 2:
        return STALLED
    return QPResult(QPStatus.OPTIMAL, tuple(int(i) for i in work), x, lam)


