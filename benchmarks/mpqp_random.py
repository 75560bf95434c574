"""Our mpQP solver on random problems of the field's benchmark class, beside PPOPT.

``random_mpqp(seed)`` for the seeds 0..K-1 (K = 100 by default, ``HELI_BENCH_RANDOM=K``): n <= 8,
p <= 8, q <= 64, theta in [-10, 10]^p, half dense Gaussian, half sparse integer with big-M
bounds.  Each problem: our solve with a 10 s limit, its certificate, 2000 sampled theta checked
against daqp (every feasible theta in a region, the law within 1e-8); PPOPT's graph and
combinatorial algorithms in a subprocess with the same limit.  Prints the distribution of solve
times (within 0.1 / 1 / 10 s), the holes, the certificates, and the total time of each solver on
the problems both solve, as a ratio measured in the same run.
"""

from __future__ import annotations

import os

import numpy as np

from benchmarks.mpqp import run_ppopt, timed_solve
from controllers.mpqp import MPQP, random_mpqp, solve

LIMIT_S = 10.0
SAMPLES = 2000


def _holes(prob: MPQP, sol, rng) -> tuple[int, int, float]:
    """(feasible theta outside every region, feasible theta sampled, largest law error)."""
    import daqp

    pts = rng.uniform(prob.theta_lb, prob.theta_ub, (SAMPLES, prob.p))
    if len(sol):
        centres = sol.center[rng.integers(len(sol), size=SAMPLES // 2)]
        spread = np.ptp(sol.center, axis=0) + sol.radius.max()
        pts[SAMPLES // 2:] = np.clip(centres + 0.2 * spread * rng.standard_normal(centres.shape),
                                     prob.theta_lb, prob.theta_ub)
    H, G = np.ascontiguousarray(prob.H), np.ascontiguousarray(prob.G)
    c = np.zeros(prob.n) if prob.c is None else prob.c
    holes = feasible = 0
    err = 0.0
    for theta in pts:
        x, _, flag, _ = daqp.solve(H, np.ascontiguousarray(prob.F.T @ theta + c), G, prob.W + prob.E @ theta,
                                   np.full(prob.q, -1e30), np.zeros(prob.q, dtype=np.int32),
                                   primal_tol=1e-12, dual_tol=1e-12)
        if flag not in (1, 2):
            continue
        feasible += 1
        i = sol.locate(theta)
        if i < 0:
            holes += 1
            continue
        x = np.asarray(x)
        err = max(err, float(np.abs(sol.F[i] @ theta + sol.g[i] - x).max() / max(1.0, np.abs(x).max())))
    return holes, feasible, err


def _ppopt_form(prob: MPQP) -> MPQP:
    """PPOPT's MPQP_Program takes no linear term: the same problem with c shifted out (U = y - H^-1 c)."""
    if prob.c is None:
        return prob
    shift = np.linalg.solve(prob.H, prob.c)
    return MPQP(prob.H, prob.F, prob.G, prob.W + prob.G @ shift, prob.E, prob.theta_lb, prob.theta_ub)


def main() -> None:
    count = int(os.environ.get("HELI_BENCH_RANDOM", "100"))
    try:
        import ppopt  # noqa: F401
        have_ppopt = True
    except ImportError:
        have_ppopt = False
        print("PPOPT is not installed (pip install -e '.[peers]'): our figures only")
    solve(random_mpqp(2), progress=False)  # load the compiled kernels first
    ours_t, solved, complete, holes_total = {}, 0, 0, 0
    peer_t: dict[int, float] = {}
    buckets = {0.1: 0, 1.0: 0, 10.0: 0}
    for seed in range(count):
        prob = random_mpqp(seed)
        sol, elapsed = timed_solve(prob, LIMIT_S)
        line = f"seed {seed:3d} n {prob.n} p {prob.p} q {prob.q:2d}: "
        if sol is None:
            line += f"ours no result within {LIMIT_S:.0f} s"
        else:
            solved += 1
            ours_t[seed] = elapsed
            for edge in buckets:
                buckets[edge] += elapsed <= edge
            holes, feasible, err = _holes(prob, sol, np.random.default_rng(seed))
            holes_total += holes
            complete += bool(sol.info["complete"])
            line += (f"ours {len(sol):6d} regions {elapsed:7.3f} s complete {sol.info['complete']!s:5} "
                     f"(unsettled {sol.info['unsettled']}) holes {holes}/{feasible} law err {err:.1e}")
        if have_ppopt:
            best = None
            for algorithm in ("combinatorial", "graph"):
                res = run_ppopt(_ppopt_form(prob), algorithm, np.zeros((0, prob.p)), LIMIT_S, grace=1.0)
                if res is not None and res[0] <= LIMIT_S:
                    best = res[0] if best is None else min(best, res[0])
                    line += f" | PPOPT {algorithm} {res[1]} regions {res[0]:.2f} s"
            if best is not None:
                peer_t[seed] = best
            else:
                line += " | PPOPT no result within the limit"
        print(line, flush=True)
    print(f"\nours: {solved} of {count} solved within {LIMIT_S:.0f} s; within 0.1 / 1 / 10 s: "
          f"{buckets[0.1]} / {buckets[1.0]} / {buckets[10.0]}; certified complete {complete} of {solved}; "
          f"sampled holes {holes_total}")
    if have_ppopt:
        both = sorted(set(ours_t) & set(peer_t))
        mine = sum(ours_t[s] for s in both)
        theirs = sum(peer_t[s] for s in both)
        print(f"PPOPT (best of graph and combinatorial per problem): {len(peer_t)} of {count} within "
              f"{LIMIT_S:.0f} s; on the {len(both)} both solve: ours {mine:.2f} s, PPOPT {theirs:.2f} s "
              f"=> ours {theirs / max(mine, 1e-9):.1f}x faster")
