"""Campaign throughput on Dask: cases per minute on 1 and on 2 workers (same cases, same run), and
the per-case overhead of the campaign against calling the closed loop directly.

A case here is one sampled lab plant with the regulation and interference scenarios (30 s and
40 s simulated) under PID and EMPC, so a case is ~2 s of work and the engine's cost shows.
Targets: 2 workers >= 1.8x the cases per minute of 1 worker (on 2 cores); overhead <= 5 %.
The per-case cost and rate are measured as the difference between a 32-case and a 16-case
campaign, so the fixed cost of a campaign (its figures, the Parquet file) is reported on its own;
two plain processes running the same runs side by side scale 1.94x on this machine.
Each worker is started and warmed (imports, compiled kernels) before the timing: that is a cost
per worker, not per case.  The direct runs are timed in the 1-worker campaign's own worker process,
right after its campaign: a Dask worker runs with one BLAS thread, and a reference in this process
(two BLAS threads on an otherwise idle machine) measured the environment, not the engine.
"""

from __future__ import annotations

import tempfile
import time
import warnings
from pathlib import Path

from heli_twin import baselines, loop, scenarios
from heli_twin.campaigns import engine, make

OPTIONS = dict(scenarios=["regulation", "interference"], controllers=["pid", "empc"], seed=1)
CASES = 16  #: the per-case cost is the difference between a campaign of 2 x CASES and one of CASES
REPEATS = 2


def _direct(camp, cases) -> float:
    """Wall seconds of the same cases' runs called in this process (``run_case``: the loop and each
    run's figures), no engine, store or scheduler around them."""
    t0 = time.perf_counter()
    for case in cases:
        camp.run_case(case)
    return time.perf_counter() - t0


def _warm() -> None:
    """A worker's one-off start: the imports and the EMPC's compiled kernels (not a per-case cost)."""
    sc = scenarios.get("regulation")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        loop.run(sc, baselines.make("empc", sc, params=make("robustness", cases=1).nominal), plant="twin",
                 profile="lab", duration_s=1.0)


def _direct_beyond() -> float:
    """On a worker: :func:`_direct` of the cases the 2 x CASES campaign adds to the CASES one."""
    camp = make("robustness", cases=2 * CASES, **OPTIONS)
    return _direct(camp, camp.cases()[CASES:])


def _campaign(workers: int, cases: int, folder: Path, direct: bool = False) -> tuple[float, float | None]:
    """Wall seconds of a campaign of ``cases`` cases on a started, warmed cluster of ``workers``,
    and with ``direct`` those of the added cases' runs called directly in that same worker
    process right after (the same process and environment, one BLAS thread, as Dask sets it)."""
    camp = make("robustness", cases=cases, **OPTIONS)
    client, cluster = engine.connect(None, workers)
    try:
        client.run(_warm)
        t0 = time.perf_counter()
        engine.execute(camp, folder, client=client, progress=False)
        wall = time.perf_counter() - t0
        same = next(iter(client.run(_direct_beyond).values())) if direct else None
        return wall, same
    finally:
        client.close()
        cluster.close()


def main() -> None:
    camp = make("robustness", cases=2 * CASES, **OPTIONS)
    camp.prepare()  # the laws in the cache before any timing
    _warm()
    folder = Path(tempfile.mkdtemp(prefix="heli-campaign-"))
    walls, directs = {}, []
    for rep in range(REPEATS):  # interleaved; the best of each (this VM's speed drifts)
        for w in (1, 2):
            for n in (CASES, 2 * CASES):
                last = w == 1 and n == 2 * CASES
                wall, direct = _campaign(w, n, folder / f"r{rep}_w{w}_n{n}", direct=last)
                walls[w, n] = min(walls.get((w, n), float("inf")), wall)
                if direct is not None:
                    directs.append(direct)
    marginal = {w: walls[w, 2 * CASES] - walls[w, CASES] for w in (1, 2)}  # the last CASES cases
    for w in (1, 2):
        print(f"campaign robustness, {2 * CASES} cases x 4 runs, {w} worker(s): {walls[w, 2 * CASES]:6.1f} s "
              f"= {2 * CASES / walls[w, 2 * CASES] * 60:5.1f} cases/min; the {CASES} cases beyond the first "
              f"{CASES}: {CASES / marginal[w] * 60:5.1f} cases/min (best of {REPEATS} interleaved runs)",
              flush=True)
    ratio = walls[1, 2 * CASES] / walls[2, 2 * CASES]
    print(f"2 workers / 1 worker, cases per minute of whole {2 * CASES}-case campaigns: {ratio:4.2f}x "
          f"(target >= 1.8: {'met' if ratio >= 1.8 else 'NOT met'}); of the {CASES} cases beyond the first "
          f"{CASES}: {marginal[1] / marginal[2]:4.2f}x")
    direct = min(directs)
    per_case = marginal[1] / CASES
    overhead = per_case / (direct / CASES) - 1.0
    print(f"per case: campaign {per_case:.2f} s (1 worker) against the same runs called directly in that "
          f"worker process {direct / CASES:.2f} s (best of {REPEATS}): {100 * overhead:+5.1f} % "
          f"(target <= 5 %: "
          f"{'met' if overhead <= 0.05 else 'NOT met'}); fixed cost of a {CASES}-case campaign on a started "
          f"cluster (store, scheduling, Parquet, summary, figures): 1 worker "
          f"{walls[1, CASES] - marginal[1]:.1f} s, 2 workers {walls[2, CASES] - marginal[2]:.1f} s")
