"""Online evaluation per call from Python on the paper's tracking partition (1471 regions).

Explicit law (search tree, sequential search) beside an online solve of the same
condensed QP by proxsuite (warm-started workspace, no polish) and by daqp.
"""

from __future__ import annotations

import time

import numpy as np

from benchmarks import EVAL_SEED
from controllers.explicit import ExplicitMPC
from controllers.mpqp import QPOracle
from heli_twin.cache import cache_dir
from heli_twin.mpc_problems import tracking_spec


def _time(fn, points) -> tuple[float, float]:
    ts = np.empty(len(points))
    for k, th in enumerate(points):
        t0 = time.perf_counter_ns()
        fn(th)
        ts[k] = time.perf_counter_ns() - t0
    return float(np.median(ts) / 1e3), float(np.percentile(ts, 99) / 1e3)


def main() -> None:
    ref = lambda t: np.zeros(3)  # noqa: E731
    empc = ExplicitMPC(tracking_spec(), ref, cache_dir=cache_dir())
    sol = empc.solution
    prob = sol.problem
    rng = np.random.default_rng(EVAL_SEED)  # not the tree builder's samples
    pts = rng.uniform(prob.theta_lb, prob.theta_ub, size=(20000, prob.p))
    pts = np.array([th for th in pts if sol.locate_sequential(th) >= 0][:3000])
    oracle = QPOracle(prob)
    try:
        import daqp  # noqa: F401
        from qpsolvers import solve_qp
    except ImportError:
        solve_qp = None
    rows = [("explicit, search tree (numba)", lambda th: empc.tree.evaluate(th))]
    rows.append(("explicit, sequential (paper)", lambda th: sol.locate_sequential(th)))
    rows.append(("online proxsuite (warm workspace)", lambda th: oracle.solve_raw(th)))
    if solve_qp is not None:
        rows.append(("online daqp (qpsolvers)", lambda th: solve_qp(prob.H, prob.F.T @ th, prob.G,
                                                                    prob.W + prob.E @ th, solver="daqp")))
    results = {}
    for name, fn in rows:
        fn(pts[0])
        results[name] = _time(fn, pts[:1000] if "sequential" in name else pts)
    tree_med = results[rows[0][0]][0]
    print(f"tracking partition: {len(sol)} regions, tree {empc.tree.stats}")
    for name, (med, p99) in results.items():
        print(f"  {name:36s} median {med:8.2f} us  p99 {p99:8.2f} us  = {med / tree_med:7.1f}x the tree")
    ratio = results[rows[2][0]][0] / tree_med
    print(f"  tree vs online proxsuite, same run: {ratio:.1f}x faster (target >= 20x: "
          f"{'met' if ratio >= 20 else 'NOT met'})")
