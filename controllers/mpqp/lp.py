"""Small dense LPs with HiGHS (highspy): Chebyshev balls and redundancy tests.

One :class:`Polytope` holds {x : A x <= b, lb <= x <= ub} in a HiGHS model that
is reused (warm-started) for the many LPs asked of the same polyhedron.
"""

from __future__ import annotations

import os
import sys

import numpy as np
from highspy import HighsLp, HighsModelStatus, MatrixFormat
from highspy._core import _Highs  # the bare binding: highspy.Highs adds callback set-up per instance

INF = 1e30  # HiGHS' infinity (kHighsInf)


_BANNER_SILENCED = False


def _silent_first_instance() -> None:
    """HiGHS prints a banner when its first instance is made; send it to /dev/null (once, on
    first use, not at import)."""
    global _BANNER_SILENCED
    if _BANNER_SILENCED:
        return
    _BANNER_SILENCED = True
    sys.stdout.flush()
    saved = os.dup(1)
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        _Highs().setOptionValue("output_flag", False)
    finally:
        os.dup2(saved, 1)
        os.close(null)
        os.close(saved)


def _highs() -> _Highs:
    _silent_first_instance()
    h = _Highs()
    h.setOptionValue("output_flag", False)
    h.setOptionValue("presolve", "off")
    return h


def _lp(cost, col_lb, col_ub, a, row_ub, row_lb=None) -> HighsLp:
    """The LP min cost'x, row_lb <= a x <= row_ub (row_lb -inf unless given), col_lb <= x <= col_ub."""
    m, n = a.shape
    lp = HighsLp()
    lp.num_col_ = n
    lp.num_row_ = m
    lp.col_cost_ = np.asarray(cost, dtype=float)
    lp.col_lower_ = np.asarray(col_lb, dtype=float)
    lp.col_upper_ = np.asarray(col_ub, dtype=float)
    lp.row_lower_ = np.full(m, -INF) if row_lb is None else np.asarray(row_lb, dtype=float)
    lp.row_upper_ = np.asarray(row_ub, dtype=float)
    mat = lp.a_matrix_
    mat.format_ = MatrixFormat.kRowwise
    mat.num_col_ = n
    mat.num_row_ = m
    mat.start_ = np.arange(0, m * n + 1, n, dtype=np.int32)
    mat.index_ = np.tile(np.arange(n, dtype=np.int32), m)
    mat.value_ = np.ascontiguousarray(a, dtype=float).ravel()
    return lp


def chebyshev(a: np.ndarray, b: np.ndarray, lb: np.ndarray, ub: np.ndarray,
              r_max: float = 1e3) -> tuple[np.ndarray, float] | None:
    """Largest ball in {A x <= b, lb <= x <= ub} (rows of A of unit norm): (centre, radius).

    None when the polyhedron is empty.  The box enters as rows so the ball stays inside it.
    """
    n = a.shape[1]
    eye = np.eye(n)
    rows = np.vstack([a, eye, -eye])
    rhs = np.concatenate([b, ub, -lb])
    big = np.hstack([rows, np.ones((rows.shape[0], 1))])
    h = _highs()
    cost = np.zeros(n + 1)
    cost[-1] = -1.0
    h.passModel(_lp(cost, np.concatenate([np.full(n, -INF), [-INF]]),
                    np.concatenate([np.full(n, INF), [r_max]]), big, rhs))
    h.run()
    if h.getModelStatus() != HighsModelStatus.kOptimal:
        return None
    x = np.array(h.getSolution().col_value)
    return x[:n], float(x[n])


class Polytope:
    """{x : A x <= b, lb <= x <= ub} kept in one HiGHS model for repeated LPs."""

    def __init__(self, a: np.ndarray, b: np.ndarray, lb: np.ndarray, ub: np.ndarray,
                 tight: bool = False) -> None:
        """``tight``: feasibility and optimality tolerances of 1e-10 instead of HiGHS' 1e-7, for
        LPs whose optimum is a certificate (a maximum compared with a bound)."""
        self.a, self.b, self.lb, self.ub = a, b, lb, ub
        self.infeasible = False
        self._h = _highs()
        if tight:
            for name in ("primal_feasibility_tolerance", "dual_feasibility_tolerance"):
                self._h.setOptionValue(name, 1e-10)
        self._h.passModel(_lp(np.zeros(a.shape[1]), lb, ub, a, b))

    def maximize(self, c: np.ndarray, relax_row: int | None = None,
                 relax_by: float = 1.0) -> tuple[float, np.ndarray] | None:
        """max c'x over the polytope, with row ``relax_row`` loosened by ``relax_by``."""
        h = self._h
        n = self.a.shape[1]
        h.changeColsCost(n, np.arange(n, dtype=np.int32), -np.asarray(c, dtype=float))
        if relax_row is not None:
            h.changeRowBounds(int(relax_row), -INF, float(self.b[relax_row] + relax_by))
        h.run()
        status = h.getModelStatus()
        self.infeasible = status == HighsModelStatus.kInfeasible  #: the last LP's polytope is empty
        out = None
        if status == HighsModelStatus.kOptimal:
            x = np.array(h.getSolution().col_value)
            out = (float(c @ x), x)
        if relax_row is not None:
            h.changeRowBounds(int(relax_row), -INF, float(self.b[relax_row]))
        return out


def feasible_point(G: np.ndarray, rhs: np.ndarray) -> np.ndarray | None:
    """A point of {U : G U <= rhs}, or None when it is empty (exact LP)."""
    n = G.shape[1]
    h = _highs()
    h.passModel(_lp(np.zeros(n), np.full(n, -INF), np.full(n, INF), G, rhs))
    h.run()
    if h.getModelStatus() != HighsModelStatus.kOptimal:
        return None
    return np.array(h.getSolution().col_value)


def least_violation(G: np.ndarray, rhs: np.ndarray) -> float:
    """min over U of max_i (G_i U - rhs_i) / |G_i| (an LP): <= 0 where {G U <= rhs} is non-empty,
    and how far from feasible it is otherwise, free of the LP's feasibility tolerance."""
    m, n = G.shape
    norms = np.maximum(np.linalg.norm(G, axis=1), 1e-300)
    a = np.hstack([G / norms[:, None], -np.ones((m, 1))])  # G_i U / |G_i| - t <= rhs_i / |G_i|
    cost = np.zeros(n + 1)
    cost[n] = 1.0
    h = _highs()
    h.passModel(_lp(cost, np.full(n + 1, -INF), np.full(n + 1, INF), a, rhs / norms))
    h.run()
    if h.getModelStatus() != HighsModelStatus.kOptimal:
        return float("inf")
    return float(h.getSolution().col_value[n])


def infeasibility_cut(G: np.ndarray, W: np.ndarray, E: np.ndarray,
                      theta: np.ndarray) -> tuple[np.ndarray, float] | None:
    """A half-space (row, rhs; unit row) that holds on all of K = {theta' : G U <= W + E theta' for
    some U} and is the tightest such at ``theta``: broken there by as much as any, when theta is
    outside K (the dual ray of the infeasible QP there); None where the LP fails.  Farkas: y >= 0
    with sum_i y_i G_i / |G_i| = 0 and sum_i y_i = 1 gives, for every theta' in K,
    0 <= sum_i y_i (W_i + E_i theta') / |G_i|; the LP finds the y that makes that sum least at
    ``theta``."""
    q, n = G.shape
    norms = np.linalg.norm(G, axis=1)
    norms[norms == 0] = 1.0
    rhs = (W + E @ theta) / norms
    a = np.vstack([(G / norms[:, None]).T, np.ones((1, q))])
    bound = np.concatenate([np.zeros(n), [1.0]])
    h = _highs()
    h.passModel(_lp(rhs, np.zeros(q), np.full(q, INF), a, bound, bound))
    h.run()
    if h.getModelStatus() != HighsModelStatus.kOptimal:
        return None
    y = np.maximum(np.array(h.getSolution().col_value), 0.0) / norms
    row, off = -(y @ E), float(y @ W)  # row theta' <= off on K
    size = float(np.linalg.norm(row))
    if size <= 1e-12:
        return None  # a constant row: K is empty or the whole box, nothing to cut with
    return row / size, off / size
