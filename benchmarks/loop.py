"""The closed loop against the plant alone: a 60 s ``regulation`` on the twin with the EMPC law
(held 0.5 s, and evaluated at 500 Hz), as physics steps per second and as a ratio to
``HeliPlant.step`` driven at the same sample period with no controller, in the same run."""

from __future__ import annotations

import time
import warnings

import numpy as np

from heli_twin import baselines, loop, scenarios
from heli_twin.plant import HeliPlant

SECONDS = 60.0


def _plant_alone(sample_s: float) -> float:
    """HeliPlant.step at the sample period with a constant input [physics steps/s]."""
    plant = HeliPlant("paper")
    plant.reset(np.zeros(6))
    n = int(round(SECONDS / sample_s))
    u = np.zeros(2)
    t0 = time.perf_counter()
    for _ in range(n):
        plant.step(u, sample_s)
    return SECONDS / plant.dt / (time.perf_counter() - t0)


def main() -> None:
    sc = scenarios.get("regulation")
    alone = _plant_alone(0.002)
    for every_sample in (False, True):
        ctrl = baselines.make("empc", sc, every_sample=every_sample)
        ctrl(np.array(sc.x0), 0.0)  # load the law outside the timing
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            traj = loop.run(sc, ctrl, plant="twin", duration_s=SECONDS)
        wall = time.perf_counter() - t0
        rate = SECONDS / 0.001 / wall
        label = "law at 500 Hz   " if every_sample else "law held 0.5 s  "
        print(f"loop regulation {SECONDS:.0f} s, twin, EMPC {label}: {rate / 1e3:6.1f}k physics steps/s = "
              f"{rate / alone:4.2f}x HeliPlant.step alone at 2 ms ({alone / 1e3:.1f}k/s, same run); "
              f"{SECONDS / wall:5.1f}x real time; controller median "
              f"{traj.metrics()['controller_time_us']['median']:.1f} us", flush=True)
