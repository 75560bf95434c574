"""Campaign throughput on Dask: cases per minute on 1 and on 2 workers (same cases, same run), and
the per-case overhead of the campaign against calling the closed loop directly.

A case here is one sampled lab plant with the regulation and interference scenarios (30 s and
40 s simulated) under PID and EMPC, so a case is ~2 s of work and the engine's cost shows.
Targets: 2 workers >= 1.8x the cases per minute of 1 worker (on 2 cores); overhead <= 5 %.
The per-case cost is measured as the difference between a 32-case and a 16-case campaign, so the
fixed cost of a campaign (its figures, the Parquet file) is reported on its own.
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
CASES = 16  #: the per-case cost is the difference between a campaign of 2 x CASES and one of CASES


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


def _campaign(workers: int, cases: int, folder: Path) -> float:
    """Wall seconds of a campaign of ``cases`` cases on a started, warmed cluster of ``workers``."""
    camp = make("robustness", cases=cases, **OPTIONS)
    client, cluster = engine.connect(None, workers)
    try:
        client.run(_warm)
        t0 = time.perf_counter()
        engine.execute(camp, folder, client=client, progress=False)
        return time.perf_counter() - t0
    finally:
        client.close()
        cluster.close()


def main() -> None:
    camp = make("robustness", cases=2 * CASES, **OPTIONS)
    camp.prepare()  # the laws in the cache before any timing
    _warm()
    folder = Path(tempfile.mkdtemp(prefix="heli-campaign-"))
    one_small = _campaign(1, CASES, folder / "a")
    one = _campaign(1, 2 * CASES, folder / "b")
    two = _campaign(2, 2 * CASES, folder / "c")
    for label, wall in (("1 worker ", one), ("2 workers", two)):
        print(f"campaign robustness, {2 * CASES} cases x 4 runs, {label}: {wall:6.1f} s = "
              f"{2 * CASES / wall * 60:5.1f} cases/min", flush=True)
    ratio = one / two
    print(f"2 workers / 1 worker: {ratio:4.2f}x (target >= 1.8: {'met' if ratio >= 1.8 else 'NOT met'})")
    direct = _direct(camp, camp.cases()[CASES:])  # the cases the larger campaign added
    per_case = (one - one_small) / CASES
    overhead = per_case / (direct / CASES) - 1.0
    print(f"per case: campaign {per_case:.2f} s (1 worker, the {CASES} cases a {2 * CASES}-case campaign "
          f"adds to a {CASES}-case one) against the loop called directly {direct / CASES:.2f} s: "
          f"{100 * overhead:+5.1f} % (target <= 5 %: {'met' if overhead <= 0.05 else 'NOT met'}); fixed cost "
          f"of a campaign (cluster warm: store, scheduling, Parquet, summary, figures) "
          f"{one_small - CASES * per_case:.1f} s")
