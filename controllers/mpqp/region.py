"""Critical regions: the polyhedron where one active set is optimal, and its affine law.

For an active set A with independent rows (LICQ), the KKT conditions give
    lambda(theta) = L_lam theta + l_lam,   U(theta) = F_A theta + g_A,
and the region is {lambda >= 0} n {G_I U(theta) <= W_I + E_I theta} n box.
Rows are normalized, trivial and duplicate rows dropped, and redundant rows
removed in stages: a box test, ray shooting from the Chebyshev centre (the first
row hit by a ray is a facet), and an LP only for rows still undecided.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from controllers.mpqp import dense_lp
from controllers.mpqp.kkt import affine_law
from controllers.mpqp.lp import Polytope, chebyshev
from controllers.mpqp.problem import MPQP

RADIUS_TOL = 1e-7  #: Chebyshev radius below which a region counts as lower-dimensional
ROW_TOL = 1e-9  #: slack tolerance of half-space tests on unit-norm rows
N_RAYS = 64


@dataclass
class CriticalRegion:
    """{theta : A theta <= b} (unit rows, box rows excluded) with law U = F theta + g."""

    active: tuple[int, ...]
    A: np.ndarray  #: half-space normals, unit norm (non-redundant, box rows not included)
    b: np.ndarray
    F: np.ndarray  #: U*(theta) = F theta + g on the region
    g: np.ndarray
    lam_F: np.ndarray  #: multipliers lambda(theta) = lam_F theta + lam_g on the active set
    lam_g: np.ndarray
    center: np.ndarray  #: Chebyshev centre (an interior point)
    radius: float
    kind: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    #: per row: >= 0 index of the primal constraint behind it, -1 - k for multiplier k of A
    facet_points: np.ndarray | None = None  #: a point on each facet (row), for exploration

    def contains(self, theta: np.ndarray, tol: float = ROW_TOL) -> bool:
        return bool(np.all(self.A @ theta <= self.b + tol))

    def law(self, theta: np.ndarray) -> np.ndarray:
        return self.F @ theta + self.g


def build_region(prob: MPQP, active: tuple[int, ...], rng: np.random.Generator) -> CriticalRegion | None:
    """The full-dimensional critical region of ``active``, or None (LICQ fails, empty, thin)."""
    law = affine_law(prob, active)
    if law is None:
        return None
    F, g, lam_F, lam_g = law
    a_idx = np.asarray(active, dtype=int)
    inactive = np.setdiff1d(np.arange(prob.q), a_idx)
    # lambda >= 0  ->  -lam_F theta <= lam_g ;  primal: (G_I F - E_I) theta <= W_I - G_I g
    rows = np.vstack([-lam_F, prob.G[inactive] @ F - prob.E[inactive]])
    rhs = np.concatenate([lam_g, prob.W[inactive] - prob.G[inactive] @ g])
    kind = np.concatenate([-1 - np.arange(a_idx.size), inactive])
    norms = np.linalg.norm(rows, axis=1)
    scale = max(1.0, float(np.abs(prob.theta_ub).max()), float(np.abs(prob.theta_lb).max()))
    tiny = norms <= 1e-10 * max(1.0, norms.max(initial=0.0))
    if np.any(rhs[tiny] < -ROW_TOL * scale):
        return None  # 0 <= negative: empty
    keep = ~tiny
    rows, rhs, kind = rows[keep] / norms[keep, None], rhs[keep] / norms[keep], kind[keep]
    # box test: rows that the parameter box alone satisfies are redundant
    lb, ub = prob.theta_lb, prob.theta_ub
    box_max = np.maximum(rows * lb, rows * ub).sum(axis=1)
    keep = box_max > rhs + ROW_TOL
    rows, rhs, kind = rows[keep], rhs[keep], kind[keep]
    # duplicates (same normal and offset): keep one, preferring a primal row
    if rows.shape[0] > 1:
        order = np.lexsort((kind < 0,))  # primal rows first
        key = np.round(np.hstack([rows, rhs[:, None]])[order] / 1e-9)
        _, first = np.unique(key, axis=0, return_index=True)
        sel = np.sort(order[first])
        rows, rhs, kind = rows[sel], rhs[sel], kind[sel]
    ball = dense_lp.chebyshev(rows, rhs, lb, ub)
    if ball is None:
        ball = chebyshev(rows, rhs, lb, ub)  # HiGHS decides what the fast walk could not
    if ball is None or ball[1] < RADIUS_TOL * scale:
        return None
    center, radius = ball
    facets, points = _facets(rows, rhs, lb, ub, center, rng)
    return CriticalRegion(active=tuple(int(i) for i in active), A=rows[facets], b=rhs[facets], F=F, g=g,
                          lam_F=lam_F, lam_g=lam_g, center=center, radius=float(radius),
                          kind=kind[facets], facet_points=points)


def _facets(rows, rhs, lb, ub, center, rng) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the non-redundant rows and one relative-interior-ish point on each."""
    m, p = rows.shape
    if m == 0:
        return np.zeros(0, dtype=int), np.zeros((0, p))
    # rays: along each row normal and random directions
    dirs = np.vstack([rows, rng.standard_normal((N_RAYS, p))])
    eye = np.eye(p)
    all_rows = np.vstack([rows, eye, -eye])
    all_rhs = np.concatenate([rhs, ub, -lb])
    slack = all_rhs - all_rows @ center  # > 0 at the centre
    rate = dirs @ all_rows.T  # (rays x rows)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(rate > 1e-14, slack[None, :] / rate, np.inf)
    first = np.argmin(t, axis=1)
    tmin = t[np.arange(len(dirs)), first]
    # a ray whose first hit is unique (not an edge) and is a region row, not the box
    unique = np.sum(t <= tmin[:, None] * (1 + 1e-9) + 1e-15, axis=1) == 1
    good = unique & (first < m) & np.isfinite(tmin)
    hits = center + tmin[good, None] * dirs[good]
    sums = np.zeros((m, p))
    counts = np.zeros(m)
    np.add.at(sums, first[good], hits)
    np.add.at(counts, first[good], 1.0)
    is_facet = counts > 0
    points = np.zeros((m, p))
    points[is_facet] = sums[is_facet] / counts[is_facet, None]
    undecided = np.nonzero(~is_facet)[0]
    poly = None
    for i in undecided:
        relaxed = all_rhs.copy()
        relaxed[i] += 1.0
        status, x = dense_lp.maximize(all_rows, relaxed, rows[i], center, stop_above=rhs[i] + 1e-6)
        if status != dense_lp.OPTIMAL:
            poly = poly or Polytope(rows, rhs, lb, ub)
            res = poly.maximize(rows[i], relax_row=int(i), relax_by=1.0)
            x = None if res is None else res[1]
        if x is None or rows[i] @ x <= rhs[i] + ROW_TOL:
            continue
        # the segment centre -> x crosses row i inside all other rows: a point on facet i
        rise = float(rows[i] @ (x - center))
        s = (rhs[i] - rows[i] @ center) / rise if rise > 1e-15 else 1.0
        points[i] = center + min(max(s, 0.0), 1.0) * (x - center)
        is_facet[i] = True
    idx = np.nonzero(is_facet)[0]
    return idx, points[idx]
