"""Critical regions: the polyhedron where one active set is optimal, and its affine law.

For an active set A with independent rows (LICQ), the KKT conditions give
    lambda(theta) = L_lam theta + l_lam,   U(theta) = F_A theta + g_A,
and the region is {lambda >= 0} n {G_I U(theta) <= W_I + E_I theta} n box.
Rows are normalized, trivial and duplicate rows dropped, and redundant rows
removed in stages: a box test, ray shooting from the Chebyshev centre (the first
row hit by a ray is a facet), and an LP only for rows still undecided; all of it
in one compiled call (:mod:`controllers.mpqp.region_kernel`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from controllers.mpqp import region_kernel
from controllers.mpqp.lp import Polytope, chebyshev
from controllers.mpqp.problem import MPQP
from controllers.tolerances import RADIUS_TOL, ROW_TOL

N_RAYS = 8  #: random ray directions beside the row normals (docs/mpqp.md: 64 cost more than they saved)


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


def ray_directions(p: int, rng: np.random.Generator) -> np.ndarray:
    """The random ray directions of one exploration (fixed, so a region depends on its active
    set alone, not on the order regions are found in)."""
    return rng.standard_normal((N_RAYS, p))


def box_scale(prob: MPQP) -> float:
    """The size of the parameter box (at least 1) that the row and radius tolerances scale with."""
    return max(1.0, float(np.abs(prob.theta_ub).max()), float(np.abs(prob.theta_lb).max()))


def build_region(prob: MPQP, active: tuple[int, ...], dirs: np.ndarray,
                 radius_tol: float = RADIUS_TOL) -> CriticalRegion | None:
    """The full-dimensional critical region of ``active``, or None (LICQ fails, empty, thin).

    One compiled call (:func:`region_kernel.build`); HiGHS only where the dense LP fails."""
    lb, ub = prob.theta_lb, prob.theta_ub
    scale = box_scale(prob)
    args = (prob.GHi, prob.HiF, prob.GHiG, prob.GHiF, prob.G, prob.W, prob.E, lb, ub,
            np.asarray(active, dtype=np.int64), dirs, ROW_TOL, radius_tol, scale, prob.H, prob.Ft)
    try:
        built = region_kernel.build(*args, True)
    except np.linalg.LinAlgError:  # the whole KKT system singular to working precision
        built = region_kernel.build(*args, False)
    status, rows, rhs, kind, F, g, lam_F, lam_g, center, radius, decided, points = built
    if status == region_kernel.NOT_REGION:
        return None
    if status == region_kernel.NEED_HIGHS:
        ball = chebyshev(rows, rhs, lb, ub)  # HiGHS decides what the fast walk could not
        if ball is None or ball[1] < radius_tol * scale:
            return None
        center, radius = ball
        decided, points = region_kernel.facets(rows, rhs, lb, ub, center, dirs, ROW_TOL)
    for i in np.nonzero(decided == region_kernel.UNDECIDED)[0]:
        decided[i], points[i] = _highs_facet(rows, rhs, lb, ub, center, int(i))
    facets = np.nonzero(decided == region_kernel.FACET)[0]
    return CriticalRegion(active=tuple(int(i) for i in active), A=rows[facets], b=rhs[facets], F=F, g=g,
                          lam_F=lam_F, lam_g=lam_g, center=center, radius=float(radius),
                          kind=kind[facets], facet_points=points[facets])


def _highs_facet(rows, rhs, lb, ub, center, i: int) -> tuple[int, np.ndarray]:
    """Whether row ``i`` is a facet (HiGHS: max rows[i] x with row i relaxed), and a point on it."""
    res = Polytope(rows, rhs, lb, ub).maximize(rows[i], relax_row=i, relax_by=1.0)
    point = np.zeros(rows.shape[1])
    if res is None or rows[i] @ res[1] <= rhs[i] + ROW_TOL:
        return region_kernel.REDUNDANT, point
    x = res[1]
    rise = float(rows[i] @ (x - center))
    s = (rhs[i] - rows[i] @ center) / rise if rise > 1e-15 else 1.0
    return region_kernel.FACET, center + min(max(s, 0.0), 1.0) * (x - center)
