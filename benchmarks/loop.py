"""The closed loop against the plant alone: a 60 s ``regulation`` on the twin with the EMPC law
(held 0.5 s, and evaluated at 500 Hz), as physics steps per second and as a ratio to
``HeliPlant.step`` driven at the same sample period with no controller, in the same run.
Target (law held 0.5 s): >= 0.9x.

The plant alone replays the loop's own motor voltages open loop (the same motion, bit for
bit, so the same contacts and the same constraint gating): what the physics of that run
costs, so the ratio is the loop's own overhead.  A hover at constant input (the reference of
earlier runs) is printed beside it; it costs less than the regulation's take-off from the
table, where the contact pipeline runs."""

from __future__ import annotations

import time
import warnings

import numpy as np

from heli_twin import baselines, loop, scenarios
from heli_twin.twin import HeliPlant

SECONDS = 60.0


def _plant_alone(sample_s: float, traj=None, check: bool = False) -> float:
    """HeliPlant.step at the sample period [physics steps/s]: the voltages of ``traj`` replayed
    from its start, or a constant input from rest in the air.  ``check``: record the replay's
    states too and raise unless they are the loop's (the timing then includes the recording)."""
    plant = HeliPlant("paper")
    n = int(round(SECONDS / sample_s))
    if traj is None:
        plant.reset(np.zeros(6))
        inputs = np.zeros((n, 2))
    else:
        plant.reset(traj.x[0])
        inputs = traj.volts - plant.v_op
    xs = np.empty((n, 6)) if check else None
    t0 = time.process_time()
    for k in range(n):
        if check:
            xs[k] = plant.state()
        plant.step(inputs[k], sample_s)
    elapsed = time.process_time() - t0
    if check and not np.array_equal(xs, traj.x):
        raise RuntimeError("the replay left the loop's trajectory: the plant alone is not the same run")
    return SECONDS / plant.dt / elapsed


def _loop_rate(sc, ctrl) -> tuple[float, object]:
    """(physics steps/s of a SECONDS-long loop run, its trajectory)."""
    t0 = time.process_time()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        traj = loop.run(sc, ctrl, plant="twin", duration_s=SECONDS)
    return SECONDS / 0.001 / (time.process_time() - t0), traj


REPEATS = 7


def main() -> None:
    """Each figure comes from REPEATS runs interleaved with as many runs of the plant alone, in CPU
    time of this process. This virtual machine's speed drifts by up to 1.4x between runs a few
    seconds apart (time stolen by its host is not the code's), so the ratio is that of the best
    run of each (the code's own speed; timeit's advice), with the median runs' ratio beside it."""
    sc = scenarios.get("regulation")
    for every_sample in (False, True):
        ctrl = baselines.make("empc", sc, every_sample=every_sample)
        ctrl(np.array(sc.x0), 0.0)  # load the law outside the timing
        alone, hover, rates = [], [], []
        _, traj = _loop_rate(sc, ctrl)
        _plant_alone(0.002, traj, check=True)  # the replay is the loop's motion, bit for bit
        for _ in range(REPEATS):
            alone.append(_plant_alone(0.002, traj))
            hover.append(_plant_alone(0.002))
            rate, traj = _loop_rate(sc, ctrl)
            rates.append(rate)
        best = max(rates) / max(alone)
        median = float(np.median(rates)) / float(np.median(alone))
        label = "law at 500 Hz   " if every_sample else "law held 0.5 s  "
        target = "" if every_sample else f" (target >= 0.9: {'met' if best >= 0.9 else 'NOT met'})"
        median_us = traj.metrics()["controller_time_us"]["median"]
        print(f"loop regulation {SECONDS:.0f} s, twin, EMPC {label}: {max(rates) / 1e3:6.1f}k physics "
              f"steps/s = {best:4.2f}x HeliPlant.step alone at 2 ms replaying its voltages "
              f"({max(alone) / 1e3:.1f}k/s; best of {REPEATS} interleaved runs each; medians "
              f"{median:.2f}x){target}; {max(rates) / max(hover):4.2f}x a hover at constant input "
              f"({max(hover) / 1e3:.1f}k/s); "
              f"{max(rates) * 0.001:5.1f}x real time; controller median {median_us:.1f} us", flush=True)
