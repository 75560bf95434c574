"""Campaign throughput on Dask: cases per minute on 1 and on 2 workers (same cases, same run), and
the per-case overhead of the campaign against calling the closed loop directly.

A case here is one sampled lab plant with the regulation and interference scenarios (30 s and
40 s simulated) under PID and EMPC, so a case is ~2 s of work and the engine's cost shows.
Targets: 2 workers >= 1.8x the cases per minute of 1 worker (on 2 cores); overhead <= 5 %.
Each worker is started and warmed (imports, compiled kernels) before the timing: that is a cost
per worker, not per case.
"""

from __future__ import annotations

import tempfile
import time
import warnings
from pathlib import Path

from heli_twin import baselines, loop, scenarios
from heli_twin.campaigns import engine, make
from heli_twin.campaigns.robustness import plant_params, scenario_for

OPTIONS = dict(scenarios=["regulation", "interference"], controllers=["pid", "empc"], seed=1)
CASES = 24


def _direct(camp, cases) -> float:
    """Wall seconds of the same runs called in this process, no campaign around them."""
    t0 = time.perf_counter()
    for case in cases:
        try:
            rig = plant_params(camp.nominal, case)
        except ValueError:
            continue
        for s in OPTIONS["scenarios"]:
            for c in OPTIONS["controllers"]:
                sc = scenarios.get(s)
                ctrl = baselines.make(c, sc, params=camp.nominal)
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    traj = loop.run(scenario_for(sc, case, rig.elevation_min_rad), ctrl, plant="twin",
                                    profile=rig, controller_name=c)
                traj.metrics()
    return time.perf_counter() - t0


def _warm() -> None:
    """A worker's one-off start: the imports and the EMPC's compiled kernels (not a per-case cost)."""
    sc = scenarios.get("regulation")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        loop.run(sc, baselines.make("empc", sc, params=make("robustness", cases=1).nominal), plant="twin",
                 profile="lab", duration_s=1.0)


def main() -> None:
    camp = make("robustness", cases=CASES, **OPTIONS)
    camp.prepare()  # the laws in the cache before any timing
    folder = Path(tempfile.mkdtemp(prefix="heli-campaign-"))
    rates = {}
    for workers in (1, 2):
        client, cluster = engine.connect(None, workers)
        try:
            client.run(_warm)  # imports and compiled kernels loaded once per worker, outside the timing
            t0 = time.perf_counter()
            engine.execute(camp, folder / f"w{workers}", client=client, progress=False)
            wall = time.perf_counter() - t0
        finally:
            client.close()
            cluster.close()
        rates[workers] = CASES / wall * 60.0
        print(f"campaign robustness, {CASES} cases x 4 runs, {workers} worker(s): {wall:6.1f} s = "
              f"{rates[workers]:5.1f} cases/min", flush=True)
    ratio = rates[2] / rates[1]
    print(f"2 workers / 1 worker: {ratio:4.2f}x (target >= 1.8: {'met' if ratio >= 1.8 else 'NOT met'})")
    cases = camp.cases()
    direct = _direct(camp, cases)
    one = CASES / rates[1] * 60.0
    overhead = one / direct - 1.0
    print(f"per-case overhead of the campaign (1 worker, results to disk, plots) against the loop called "
          f"directly ({direct:.1f} s): {100 * overhead:+5.1f} % (target <= 5 %: "
          f"{'met' if overhead <= 0.05 else 'NOT met'})")
