"""Generated C against Python and online QP solvers, in the same run.

For both paper laws: ``PREFIX_evaluate`` timed call by call in a C driver (-O2) over 10^5
pre-generated parameters inside the partition (double and float; each figure the median of the
quietest of several passes), beside the Python search tree and an online solve of the same QP
(daqp through qpsolvers, proxsuite with a warm workspace); then the code and data size of each
object (``size``) and of the generated data, before and after each reduction. Targets: <= 100 ns
median on the tracking law (double), >= 100x faster than the online QP.
"""

from __future__ import annotations

import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks import EVAL_SEED
from controllers.codegen import generate, harness
from controllers.codegen.build import compile_c
from controllers.explicit import ExplicitMPC
from controllers.mpqp import FirstMoveLaw, QPOracle, SearchTree, clip_law, merge_law
from heli_twin.cache import cache_dir
from heli_twin.mpc_problems import regulation_spec, tracking_spec

N = 100_000


def _points(ctrl, n: int, seed: int = EVAL_SEED) -> np.ndarray:
    """``n`` uniform parameters of the box inside the partition, from a seed the tree's builder
    does not sample with (:data:`benchmarks.EVAL_SEED`)."""
    sol = ctrl.solution
    rng = np.random.default_rng(seed)
    out = []
    while sum(len(o) for o in out) < n:
        pts = rng.uniform(sol.problem.theta_lb, sol.problem.theta_ub, size=(20_000, sol.problem.p))
        out.append(pts[[ctrl.tree.locate(th) >= 0 for th in pts]])
    return np.vstack(out)[:n]


def _run_thetas(ctrl) -> np.ndarray:
    """The parameters the tracking law sees in a 60 s tracking run on the twin, law at 500 Hz."""
    import warnings

    from heli_twin import loop, scenarios

    sc = scenarios.get("tracking")
    seen = []
    law = ExplicitMPC(tracking_spec(), sc.reference, cache_dir=cache_dir(), period_s=0.002)
    first_move = law.first_move

    def record(theta):
        seen.append(np.array(theta))
        return first_move(theta)

    law.first_move = record
    law.compiled_call = False  # the compiled call locates theta in its kernel, past first_move
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        loop.run(sc, law, plant="twin")
    return np.array(seen)


PASSES = 3  #: every figure is the median of its quietest pass (the machine's load drifts)


def _per_call_us(fn, pts) -> float:
    best = np.inf
    for _ in range(PASSES):
        ts = np.empty(len(pts))
        for k, th in enumerate(pts):
            t0 = time.perf_counter_ns()
            fn(th)
            ts[k] = time.perf_counter_ns() - t0
        best = min(best, float(np.median(ts) / 1e3))
    return best


def _c_timing(exe, pts, m, folder) -> tuple[float, float]:
    """(median, p99) ns of the quietest of PASSES driver runs of 5 passes each."""
    runs = [harness.run(exe, pts, m, folder, repeat=5)[2] for _ in range(PASSES)]
    return min(r[:2] for r in runs)


def _size(obj: Path) -> tuple[int, int]:
    """(text, data) bytes of an object file, from ``size``."""
    out = subprocess.run(["size", str(obj)], capture_output=True, text=True, check=True).stdout.split("\n")[1]
    text, data, bss = (int(v) for v in out.split()[:3])
    return text, data + bss


def _online(prob):
    from qpsolvers import solve_qp

    oracle = QPOracle(prob)
    return {"daqp (qpsolvers)": lambda th: solve_qp(prob.H, prob.F.T @ th, prob.G, prob.W + prob.E @ th,
                                                    solver="daqp"),
            "proxsuite (warm)": oracle.solve_raw}


def main() -> None:
    folder = Path(tempfile.mkdtemp(prefix="heli-codegen-"))
    laws = (("regulation", ExplicitMPC(regulation_spec(), cache_dir=cache_dir())),
            ("tracking", ExplicitMPC(tracking_spec(), lambda t: np.zeros(3), cache_dir=cache_dir())))
    sizes = []
    for name, ctrl in laws:
        pts = _points(ctrl, N)
        law = FirstMoveLaw.from_solution(ctrl.solution, ctrl.m)
        tree_us = _per_call_us(ctrl.tree.evaluate, pts[:20_000])
        online = {k: _per_call_us(fn, pts[:1000]) for k, fn in _online(ctrl.problem).items()}
        slowest_qp = min(online.values())
        for real in ("double", "float"):
            prefix = f"{name}_{real}"
            _, src = generate(law, ctrl.tree, prefix=prefix, real=real).write(folder)
            exe = harness.build(prefix, src, folder)
            med, p99 = _c_timing(exe, pts, law.m, folder)
            target = f" (target <= 100 ns: {'met' if med <= 100 else 'NOT met'})" if (
                name == "tracking" and real == "double") else ""
            if name == "tracking" and real == "double":
                run = _run_thetas(ctrl)
                rmed, rp99 = _c_timing(exe, run, law.m, folder)
                target += (f"; over the {len(run)} parameters of a tracking run (law at 500 Hz, successive "
                           f"theta close): median {rmed:.1f} ns, p99 {rp99:.1f} ns")
            print(f"C {name:10s} {real:6s}: median {med:7.1f} ns  p99 {p99:7.1f} ns{target} | Python tree "
                  f"{tree_us * 1e3:7.0f} ns = {tree_us * 1e3 / med:5.1f}x | "
                  + " | ".join(f"{k} {v:6.1f} us = {v * 1e3 / med:6.0f}x" for k, v in online.items())
                  + f" (>= 100x the fastest QP: {'met' if slowest_qp * 1e3 / med >= 100 else 'NOT met'})",
                  flush=True)
        for label, reduced in (("none", law), ("clip", clip_law(law)), ("merge", merge_law(law)),
                               ("clip+merge", merge_law(clip_law(law)))):
            same = len(reduced) == len(law) and np.array_equal(reduced.A, law.A)
            tree = ctrl.tree if same else SearchTree.build(reduced, m=reduced.m)
            for real in ("double", "float"):
                code = generate(reduced, tree, prefix=f"{name}_{label.replace('+', '_')}_{real}", real=real)
                _, src = code.write(folder)
                obj = compile_c([src], src.with_suffix(".o"), shared=False, extra=("-c",))
                text, data = _size(obj)
                st = code.stats
                sizes.append((name, label, real, st["regions"], st["laws"], st["nodes"], st["depth"],
                              st["data_bytes"], text, data))
    print("\nlaw        reduction   real    regions  laws  nodes  depth  data bytes  object text  "
          "object data")
    for row in sizes:
        print(f"{row[0]:10s} {row[1]:11s} {row[2]:6s} {row[3]:8d} {row[4]:5d} {row[5]:6d} {row[6]:6d} "
              f"{row[7]:11,d} {row[8]:12,d} {row[9]:12,d}")
