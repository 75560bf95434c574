"""Random mpQPs of the class the field benchmarks explicit-MPC solvers on.

n <= 8 decision variables, p <= 8 parameters, q <= 64 inequality rows, theta in [-10, 10]^p,
H positive definite, a linear term c.  Two styles, drawn per problem:

* ``dense``: H = M'M + alpha I (M Gaussian n x n, alpha log-uniform in [1e-3, 1]), G, E, F and c
  Gaussian, W uniform in [0, 1] (> 0: theta = 0 is feasible) or Gaussian ("W > 0 or not", the
  problem then re-drawn until some theta of the box is feasible);
* ``sparse``: the style of the integer test sets of parametric-programming toolboxes: a diagonal
  H (log-uniform in [1e-3, 30]), sparse integer G, E, F, c, positive integer W, and big-M bounds
  |U_j| <= 1e7 (2n of the q rows), which a solver must not let loosen its other rows.

``random_mpqp(seed)`` is a pure function of its seed, so a benchmark of seeds 0..99 is the same
set of problems on every machine.
"""

from __future__ import annotations

import numpy as np

from controllers.errors import InvalidInputError
from controllers.mpqp.problem import MPQP

BOX = 10.0  #: theta in [-BOX, BOX]^p
BIG_M = 1e7  #: the sparse style's bounds on U


def random_mpqp(seed: int, *, n: int | None = None, p: int | None = None, q: int | None = None,
                style: str | None = None) -> MPQP:
    """The random mpQP of ``seed`` (sizes and style drawn from it unless given)."""
    rng = np.random.default_rng(seed)
    style = style or ("dense", "sparse")[int(rng.integers(2))]
    if style not in ("dense", "sparse"):
        raise InvalidInputError(f"random_mpqp: style must be 'dense' or 'sparse', got {style!r}")
    n = int(rng.integers(1, 9)) if n is None else n
    p = int(rng.integers(1, 9)) if p is None else p
    base = 2 * n if style == "sparse" else 0
    if q is None:
        q = int(rng.integers(n + 1, min(64 - base, 5 * n + 4) + 1)) + base
    if not (1 <= n <= 64 and 1 <= p <= 64 and base < q <= 256):
        raise InvalidInputError(f"random_mpqp: sizes n={n}, p={p}, q={q} are out of range")
    lb, ub = np.full(p, -BOX), np.full(p, BOX)
    for _ in range(100):
        parts = _dense(rng, n, p, q) if style == "dense" else _sparse(rng, n, p, q - base)
        H, F, G, W, E, c = parts
        prob = MPQP(H, F, G, W, E, lb, ub, c=c)
        if _feasible_somewhere(prob, rng):
            return prob
    raise InvalidInputError(f"random_mpqp: seed {seed} drew no feasible problem in 100 tries")


def _dense(rng, n, p, q):
    M = rng.standard_normal((n, n))
    H = M.T @ M + 10 ** rng.uniform(-3, 0) * np.eye(n)
    G = rng.standard_normal((q, n))
    W = rng.uniform(0, 1, q) if rng.random() < 0.5 else rng.standard_normal(q)
    return H, rng.standard_normal((p, n)), G, W, rng.standard_normal((q, p)), rng.standard_normal(n)


def _sparse(rng, n, p, m):
    def sparse_int(shape, high, density):
        return rng.integers(-high, high + 1, shape) * (rng.random(shape) < density)

    H = np.diag(10 ** rng.uniform(-3, np.log10(30), n))
    G = sparse_int((m, n), 10, 0.6).astype(float)
    G[np.all(G == 0, axis=1), rng.integers(n)] = 1.0
    E = sparse_int((m, p), 5, 0.3).astype(float)
    W = rng.integers(1, 15, m).astype(float)
    big = np.vstack([np.eye(n), -np.eye(n)])
    G = np.vstack([G, big])
    E = np.vstack([E, np.zeros((2 * n, p))])
    W = np.concatenate([W, np.full(2 * n, BIG_M)])
    c = sparse_int(n, 2, 0.5).astype(float)
    return H, sparse_int((p, n), 5, 0.6).astype(float), G, W, E, c


def _feasible_somewhere(prob: MPQP, rng) -> bool:
    from controllers.mpqp.lp import least_violation

    for theta in (np.zeros(prob.p), *rng.uniform(prob.theta_lb, prob.theta_ub, (20, prob.p))):
        if least_violation(prob.G, prob.W + prob.E @ theta) < -1e-6:
            return True
    return False
