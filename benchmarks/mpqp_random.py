"""Our mpQP solver on random problems of the field's benchmark class, beside PPOPT.

``random_mpqp(seed)`` for the seeds 0..K-1 (K = 200 by default, ``HELI_BENCH_RANDOM=K``; the
summary is printed for the first 100, the target's set, and for all): n <= 8,
p <= 8, q <= 64, theta in [-10, 10]^p, half dense Gaussian, half sparse integer with big-M
bounds.  Each problem: our solve with a 10 s limit, its certificate, 2000 sampled theta checked
against daqp (every feasible theta in a region, the law within 1e-8); PPOPT's graph and
combinatorial algorithms in a subprocess with the same limit.  Prints the distribution of solve
times (within 0.1 / 1 / 10 s), the holes, the certificates, and the total time of each solver on
the problems both solve, as a ratio measured in the same run. Our solve uses the threads it
takes by default (the cores, at most 4); PPOPT's algorithms run in one process, so on the problems
PPOPT solves ours is timed on one thread as well, and both ratios are printed.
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


TARGET_SET = 100  #: the issue's target is on the first 100 seeds; the run goes on to ``count``


def main() -> None:
    count = int(os.environ.get("HELI_BENCH_RANDOM", "200"))
    try:
        import ppopt  # noqa: F401
        have_ppopt = True
    except ImportError:
        have_ppopt = False
        print("PPOPT is not installed (pip install -e '.[peers]'): our figures only")
    solve(random_mpqp(2), progress=False)  # load the compiled kernels first
    records = [_one(seed, have_ppopt) for seed in range(count)]
    for upto in sorted({min(TARGET_SET, count), count}):
        _summary(records[:upto], have_ppopt)


def _one(seed: int, have_ppopt: bool) -> dict:
    """Ours and PPOPT's best on ``random_mpqp(seed)``, printed as one line and returned."""
    prob = random_mpqp(seed)
    sol, elapsed = timed_solve(prob, LIMIT_S)
    rec = {"ours": None, "peer": None, "complete": False, "holes": 0, "err": 0.0, "one_thread": None}
    line = f"seed {seed:3d} n {prob.n} p {prob.p} q {prob.q:2d}: "
    if sol is None or elapsed > LIMIT_S:  # the limit is checked between steps: a solve may end past it
        line += f"ours no result within {LIMIT_S:.0f} s" + ("" if sol is None else f" ({elapsed:.2f} s)")
    else:
        holes, feasible, err = _holes(prob, sol, np.random.default_rng(seed))
        rec.update(ours=elapsed, complete=bool(sol.info["complete"]), holes=holes, err=err)
        line += (f"ours {len(sol):6d} regions {elapsed:7.3f} s complete {sol.info['complete']!s:5} "
                 f"(unsettled {sol.info['unsettled']}) holes {holes}/{feasible} law err {err:.1e}")
    if have_ppopt:
        for algorithm in ("combinatorial", "graph"):
            res = run_ppopt(_ppopt_form(prob), algorithm, np.zeros((0, prob.p)), LIMIT_S, grace=1.0)
            if res is not None and res[0] <= LIMIT_S:
                rec["peer"] = res[0] if rec["peer"] is None else min(rec["peer"], res[0])
                line += f" | PPOPT {algorithm} {res[1]} regions {res[0]:.2f} s"
        if rec["peer"] is None:
            line += " | PPOPT no result within the limit"
        elif rec["ours"] is not None:  # like for like: ours on one thread too
            again, rec["one_thread"] = timed_solve(prob, LIMIT_S, threads=1)
            line += f" | ours on 1 thread {rec['one_thread']:.3f} s" if again is not None else ""
    print(line, flush=True)
    return rec


def _summary(records: list[dict], have_ppopt: bool) -> None:
    """The distribution of our times, certificates, holes and law errors on ``records``, and the
    total time beside PPOPT's on the problems both solve."""
    solved = [r for r in records if r["ours"] is not None]
    within = {edge: sum(r["ours"] <= edge for r in solved) for edge in (0.1, 1.0, 10.0)}
    certified = sum(r["complete"] for r in solved)
    holes = sum(r["holes"] for r in solved)
    worst = max([r["err"] for r in solved], default=0.0)
    print(f"\nseeds 0..{len(records) - 1}: ours {len(solved)} of {len(records)} solved within "
          f"{LIMIT_S:.0f} s; within 0.1 / 1 / 10 s: {within[0.1]} / {within[1.0]} / {within[10.0]}; "
          f"certified complete {certified} of {len(solved)}; sampled holes {holes}; largest law error "
          f"{worst:.1e} ({sum(r['err'] > 1e-8 for r in solved)} above 1e-8)")
    if have_ppopt:
        both = [r for r in solved if r["peer"] is not None]
        mine, theirs = sum(r["ours"] for r in both), sum(r["peer"] for r in both)
        peers = sum(r["peer"] is not None for r in records)
        one = sum(r["one_thread"] if r["one_thread"] is not None else r["ours"] for r in both)
        print(f"PPOPT (best of graph and combinatorial per problem): {peers} of {len(records)} within "
              f"{LIMIT_S:.0f} s; on the {len(both)} both solve: ours {mine:.2f} s, PPOPT {theirs:.2f} s "
              f"=> ours {theirs / max(mine, 1e-9):.1f}x faster; ours on one thread {one:.2f} s => "
              f"{theirs / max(one, 1e-9):.1f}x")
