"""The first-move law of an explicit solution, as deployed: regions, shared laws, clamp bounds.

An MPC applies only the first ``m`` entries of U*(theta).  :class:`FirstMoveLaw` keeps
what evaluating them needs, and nothing else:

* the regions' half-spaces (unit rows, box rows excluded) and Chebyshev balls;
* the distinct affine laws u = F theta + g: regions whose first moves are equal share one
  (:meth:`FirstMoveLaw.from_solution` groups laws whose values differ by at most
  ``SHARE_TOL`` anywhere in the parameter box);
* the first move's own bounds as affine functions of theta (the mpQP rows that bound one
  first-move entry alone, e.g. |u| <= 24 V, or u(k-1) + Delta u <= 24 V), used by
  :meth:`clip` (:mod:`controllers.mpqp.simplify`) to clamp.

It duck-types the parts of :class:`ExplicitSolution` that :class:`SearchTree` reads, so a
tree can be built over a reduced law.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property
from types import SimpleNamespace

import numpy as np

from controllers.errors import InvalidInputError
from controllers.mpqp.partition import region_violations

SHARE_TOL = 2e-14  #: laws whose scaled coefficients differ by less share one stored law
SAT_TOL = 1e-9  #: a first-move entry within this (relative) of one of its bounds is saturated


@dataclass
class FirstMoveLaw:
    """u(theta) = clamp(F_k theta + g_k) on region i with k = law_of[i] (clamp when ``clamp``)."""

    theta_lb: np.ndarray
    theta_ub: np.ndarray
    A: np.ndarray  #: region rows, unit norm (stacked; region i is rows offsets[i]:offsets[i+1])
    b: np.ndarray
    offsets: np.ndarray
    center: np.ndarray  #: an interior point of each region (Chebyshev centre)
    radius: np.ndarray
    law_of: np.ndarray  #: law index of each region
    laws: np.ndarray  #: distinct laws [F | g] (laws x m x p+1)
    bounds: np.ndarray  #: first-move bounds [d | c]: u_j <= or >= c + d theta (rows x p+1)
    bound_comp: np.ndarray  #: the entry j each bound applies to
    bound_upper: np.ndarray  #: True for an upper bound
    clamp: bool = False  #: clamp u into its bounds (set by clipping)
    stats: dict = field(default_factory=dict)

    # --- construction ----------------------------------------------------------------------
    @classmethod
    def from_solution(cls, sol, m: int) -> FirstMoveLaw:
        """The first ``m`` entries of ``sol``'s law, equal laws shared."""
        prob = sol.problem
        if not 1 <= m <= prob.n:
            raise InvalidInputError(f"m must be between 1 and {prob.n}, got {m}")
        full = np.concatenate([sol.F[:, :m, :], sol.g[:, :m, None]], axis=2)
        laws, law_of = share_laws(full, prob.theta_lb, prob.theta_ub)
        bounds, comp, upper = first_move_bounds(prob, m)
        return cls(prob.theta_lb.copy(), prob.theta_ub.copy(), sol.A, sol.b, sol.offsets.astype(np.int64),
                   sol.center, sol.radius, law_of, laws, bounds, comp, upper,
                   stats={"regions": len(sol), "laws": int(laws.shape[0])})

    def with_regions(self, regions: list[tuple[np.ndarray, np.ndarray, np.ndarray, float, int]],
                     **changes) -> FirstMoveLaw:
        """A copy with other regions [(A, b, center, radius, law)], unused laws dropped."""
        used = sorted({r[4] for r in regions})
        remap = {k: i for i, k in enumerate(used)}
        counts = [r[0].shape[0] for r in regions]
        p = self.p
        return replace(self, A=np.vstack([r[0] for r in regions]) if regions else np.zeros((0, p)),
                       b=np.concatenate([r[1] for r in regions]) if regions else np.zeros(0),
                       offsets=np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
                       center=np.array([r[2] for r in regions]).reshape(-1, p),
                       radius=np.array([r[3] for r in regions], dtype=float),
                       law_of=np.array([remap[r[4]] for r in regions], dtype=np.int64),
                       laws=self.laws[used], **changes)

    # --- what SearchTree reads ----------------------------------------------------------------
    @property
    def p(self) -> int:
        return int(self.theta_lb.size)

    @property
    def m(self) -> int:
        return int(self.laws.shape[1])

    @property
    def problem(self) -> SimpleNamespace:
        return SimpleNamespace(p=self.p, n=self.m, theta_lb=self.theta_lb, theta_ub=self.theta_ub)

    @property
    def F(self) -> np.ndarray:
        return self.laws[self.law_of, :, :-1]

    @property
    def g(self) -> np.ndarray:
        return self.laws[self.law_of, :, -1]

    def __len__(self) -> int:
        return len(self.offsets) - 1

    def region(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = self.offsets[i], self.offsets[i + 1]
        return self.A[lo:hi], self.b[lo:hi]

    # --- evaluation (the reference for generated code) -------------------------------------------
    def locate(self, theta: np.ndarray, tol: float = 1e-9) -> int:
        """The first region holding theta (sequential search), or -1 (also outside the box)."""
        if np.any(theta < self.theta_lb - 1e-12) or np.any(theta > self.theta_ub + 1e-12):
            return -1
        worst = region_violations(self.A, self.b, self._region_of_row, len(self), theta)
        inside = np.nonzero(worst <= tol)[0]
        return int(inside[0]) if inside.size else -1

    @cached_property
    def _region_of_row(self) -> np.ndarray:
        return np.repeat(np.arange(len(self)), np.diff(self.offsets))

    def law_at(self, region: int, theta: np.ndarray) -> np.ndarray:
        """The first move of ``region``'s law at theta (clamped when the law is clipped)."""
        law = self.laws[self.law_of[region]]
        u = law[:, :-1] @ theta + law[:, -1]
        return self.clamp_to_bounds(u, theta) if self.clamp else u

    def clamp_to_bounds(self, u: np.ndarray, theta: np.ndarray) -> np.ndarray:
        u = np.array(u, dtype=float)
        values = self.bounds[:, :-1] @ theta + self.bounds[:, -1]
        for v, j, upper in zip(values, self.bound_comp, self.bound_upper):
            u[j] = min(u[j], v) if upper else max(u[j], v)
        return u


def box_scale(lb: np.ndarray, ub: np.ndarray) -> np.ndarray:
    """Per coefficient of an affine law [F | g], the largest |theta_i| in the box (1 for g): a
    coefficient difference times it bounds the law's difference anywhere in the box."""
    return np.concatenate([np.maximum(np.abs(lb), np.abs(ub)), [1.0]])


def share_laws(full: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(distinct laws, law index per region) of laws [F | g] (regions x m x p+1).

    Coefficients are scaled by the largest |theta_i| of the box (the constant by 1), so two
    laws with one key differ by at most SHARE_TOL (p + 1) anywhere in the box.
    """
    scale = box_scale(lb, ub)
    key = np.round(full * scale / SHARE_TOL).reshape(full.shape[0], -1)
    _, first, law_of = np.unique(key, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first)  # laws in the order their first region appears
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    return np.ascontiguousarray(full[first[order]]), rank[law_of.reshape(-1)].astype(np.int64)


def first_move_bounds(prob, m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The mpQP rows that bound one first-move entry alone: G_i = alpha e_j (j < m), so
    u_j <= (W_i + E_i theta) / alpha for alpha > 0 (>= for alpha < 0)."""
    G = prob.G
    nonzero = np.abs(G) > 0
    rows = np.nonzero((nonzero.sum(axis=1) == 1) & nonzero[:, :m].any(axis=1))[0]
    comp = np.argmax(nonzero[rows], axis=1)
    alpha = G[rows, comp]
    bounds = np.hstack([prob.E[rows] / alpha[:, None], (prob.W[rows] / alpha)[:, None]])
    return bounds.reshape(-1, prob.p + 1), comp.astype(np.int64), alpha > 0


def saturated(law: FirstMoveLaw, k: int) -> np.ndarray:
    """For law k: per entry j, the index of the bound that entry equals everywhere (its first move
    is saturated), or -1 where the entry is not saturated."""
    out = np.full(law.m, -1, dtype=np.int64)
    scale = box_scale(law.theta_lb, law.theta_ub)
    for j in range(law.m):
        cand = np.nonzero(law.bound_comp == j)[0]
        if cand.size == 0:
            continue
        diff = np.abs((law.bounds[cand] - law.laws[k, j]) * scale).sum(axis=1)
        size = np.abs(law.bounds[cand] * scale).sum(axis=1)
        hit = np.nonzero(diff <= SAT_TOL * np.maximum(1.0, size))[0]
        if hit.size:
            out[j] = cand[hit[0]]
    return out


def same_entry(law: FirstMoveLaw, k1: int, k2: int, j: int) -> bool:
    """Whether entry j of laws k1 and k2 is the same affine function (to SHARE_TOL)."""
    scale = box_scale(law.theta_lb, law.theta_ub)
    return bool(np.abs((law.laws[k1, j] - law.laws[k2, j]) * scale).sum() <= SHARE_TOL * (law.p + 1) * 10)
