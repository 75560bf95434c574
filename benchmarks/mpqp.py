"""Our mpQP solver beside PPOPT (graph and combinatorial) on the paper's problems.

Same run, same machine, same problem: times, region counts, the ratio against
PPOPT's faster algorithm, and the largest law difference at 10 000 random points
where both give a solution.  PPOPT runs in a subprocess with a time limit.
"""

from __future__ import annotations

import multiprocessing as mp
import time
import warnings

import numpy as np

from controllers.errors import IncompleteSolutionWarning, SolveLimitError
from controllers.mpqp import local_client, solve
from heli_twin.mpc_problems import regulation_spec, tracking_spec

N_POINTS = 10_000
REPEATS = 5  #: our solve is timed this many times (median); PPOPT's once


def problems():
    """(name, problem, PPOPT algorithms, PPOPT time limit [s]) of the default run."""
    both = ("graph", "combinatorial")
    yield "regulation Ts=0.5 N=1 (P=LQR)", regulation_spec().condense(), both, 180.0
    yield "regulation Ts=0.5 N=1 (P=Q)", regulation_spec(terminal_cost="q").condense(), both, 180.0
    yield "tracking Ts=0.5 N=2", tracking_spec().condense(), both, 180.0


def large_problems():
    """The two large laws (``make bench BENCH=mpqp_large``, about 9 minutes here): ours only, as
    time per region beside the N=2 law's (PPOPT found nothing within 180 s on either earlier),
    then the last one again on 2 Dask workers: on a LocalCluster started before (best of
    interleaved pairs), and once with ``workers=2``, the cluster's start and close included."""
    yield "tracking Ts=0.5 N=2", tracking_spec().condense()
    yield "tracking Ts=0.5 N=3", tracking_spec(horizon=3).condense()
    yield "regulation Ts=0.05 N=5", regulation_spec(ts=0.05, horizon=5).condense()


PARALLEL_PAIRS = 2  #: interleaved serial / parallel solves of the largest law (the machine drifts)


CERTIFIED_LIMIT_S = 900.0  #: the certified solve of a large law is given this long


def timed_solve(prob, limit_s: float, threads: int | None = None):
    """(solution or None past ``limit_s``, seconds): a certified solve (on ``threads``, default the
    solver's), its warnings (an incomplete certificate) kept out of the output (the caller prints
    ``info``)."""
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", IncompleteSolutionWarning)
            sol = solve(prob, progress=False, time_limit_s=limit_s, threads=threads)
    except SolveLimitError:
        sol = None
    return sol, time.perf_counter() - t0


def main_large() -> None:
    """The walk alone (``certify=False``: the growth per region and the 2-worker ratio, as these
    laws were always measured), then each law once with its certificate, its cost beside."""
    solve(regulation_spec().condense(), progress=False)  # load the compiled kernels first
    base = None
    walks = {}
    for name, prob in large_problems():
        times = []
        for _ in range(5 if base is None else 1):  # the N=2 law takes 0.5 s: its median of 5
            t0 = time.perf_counter()
            sol = solve(prob, progress=False, certify=False)
            times.append(time.perf_counter() - t0)
        elapsed = float(np.median(times))
        walks[name] = elapsed
        per = elapsed / len(sol) * 1e3
        base = base or per
        print(f"{name}: ours {len(sol)} regions in {elapsed:.1f} s = {per:.3f} ms per region "
              f"({per / base:.2f}x the N=2 law's, same run; walk only); stalled crossings "
              f"{sol.info['stalled']}, unresolved {sol.info['unresolved']}", flush=True)
    for name, prob in large_problems():
        cert, took = timed_solve(prob, CERTIFIED_LIMIT_S)
        if cert is None:
            print(f"{name} certified: no result within {CERTIFIED_LIMIT_S:.0f} s", flush=True)
            continue
        print(f"{name} certified: {len(cert)} regions in {took:.1f} s = {took / walks[name]:.2f}x the walk; "
              f"complete {cert.info['complete']}, certificate {cert.info['certificate']}", flush=True)
    serial, warm = [elapsed], []
    own, client = local_client(2)
    try:
        solve(regulation_spec().condense(), progress=False, client=client)  # load the workers' kernels
        for repeat in range(PARALLEL_PAIRS):  # interleaved: 2 workers, then (after the first) 1 again
            if repeat:
                t0 = time.perf_counter()
                solve(prob, progress=False, certify=False)
                serial.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            par = solve(prob, progress=False, client=client, certify=False)
            warm.append(time.perf_counter() - t0)
            print(f"{name} on 2 Dask workers (a LocalCluster started before): {warm[-1]:.1f} s = "
                  f"{serial[-1] / warm[-1]:.2f}x one process ({serial[-1]:.1f} s, just before); "
                  f"identical partition, same order: {_same(par, sol)}", flush=True)
    finally:
        client.close()
        own.close()
    t0 = time.perf_counter()
    par = solve(prob, progress=False, workers=2, certify=False)
    cold = time.perf_counter() - t0
    print(f"{name} with workers=2 (its own LocalCluster, started and closed inside the solve): "
          f"{cold:.1f} s = {serial[-1] / cold:.2f}x the last serial solve; identical partition: "
          f"{_same(par, sol)}", flush=True)
    print(f"  => best of {PARALLEL_PAIRS} interleaved: {min(serial):.1f} s / {min(warm):.1f} s = "
          f"{min(serial) / min(warm):.2f}x", flush=True)


def _same(a, b) -> bool:
    """The same partition, region for region and in the same order."""
    return len(a) == len(b) and all(np.array_equal(getattr(a, k), getattr(b, k))
                                    for k in ("A", "b", "offsets", "F", "g", "active"))


def _ppopt_worker(prob, algorithm, points, queue):
    from ppopt.mp_solvers.solve_mpqp import mpqp_algorithm, solve_mpqp
    from ppopt.mpqp_program import MPQP_Program

    p = prob.p
    program = MPQP_Program(prob.G, prob.W.reshape(-1, 1), np.zeros((prob.n, 1)), prob.F.T, prob.H,
                           np.vstack([np.eye(p), -np.eye(p)]),
                           np.concatenate([prob.theta_ub, -prob.theta_lb]).reshape(-1, 1), prob.E)
    t0 = time.perf_counter()
    sol = solve_mpqp(program, mpqp_algorithm(algorithm))
    elapsed = time.perf_counter() - t0
    laws = []
    for th in points:
        x = sol.evaluate(th.reshape(-1, 1))
        laws.append(None if x is None else np.asarray(x).ravel())
    queue.put((elapsed, len(sol.critical_regions), laws))


def run_ppopt(prob, algorithm, points, limit, grace: float = 20.0):
    ctx = mp.get_context("fork")
    queue = ctx.Queue()
    proc = ctx.Process(target=_ppopt_worker, args=(prob, algorithm, points, queue))
    proc.start()
    try:
        return queue.get(timeout=limit + grace)  # + the law evaluation at the points
    except Exception:
        return None
    finally:
        proc.terminate()
        proc.join()


def main() -> None:
    rng = np.random.default_rng(0)
    solve(regulation_spec().condense(), progress=False)  # load the compiled kernels first
    try:
        import ppopt  # noqa: F401
        have_ppopt = True
    except ImportError:
        have_ppopt = False
        print("PPOPT is not installed (pip install -e '.[peers]'): our figures only")
    for name, prob, algorithms, limit in problems():
        times = []
        for _ in range(REPEATS):
            t0 = time.perf_counter()
            sol = solve(prob, progress=False)
            times.append(time.perf_counter() - t0)
        ours = float(np.median(times))
        print(f"{name}: ours {len(sol)} regions in {ours:.3f} s (median of {REPEATS})", flush=True)
        if not have_ppopt:
            continue
        points = rng.uniform(prob.theta_lb, prob.theta_ub, size=(N_POINTS, prob.p))
        best = None
        for algorithm in algorithms:
            res = run_ppopt(prob, algorithm, points, limit)
            if res is None:
                print(f"  PPOPT {algorithm:13s}: no result within {limit:.0f} s "
                      f"(ratio > {limit / ours:.1f}x)", flush=True)
                continue
            elapsed, count, laws = res
            diffs, only_one = [], 0
            for th, law in zip(points, laws):
                mine = sol.evaluate(th)
                if (mine is None) != (law is None):
                    only_one += 1
                elif mine is not None:
                    diffs.append(float(np.abs(mine - law).max()))
            best = elapsed if best is None else min(best, elapsed)
            print(f"  PPOPT {algorithm:13s}: {count} regions in {elapsed:.2f} s  ratio {elapsed / ours:6.1f}x"
                  f"  max |U_ours - U_ppopt| {max(diffs, default=0.0):.2e} over {len(diffs)} points,"
                  f" {only_one} points where only one is defined", flush=True)
        if best is not None:
            print(f"  => ours is {best / ours:.1f}x faster than PPOPT's faster algorithm", flush=True)
