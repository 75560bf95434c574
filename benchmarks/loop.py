"""Wall time of a 60 s ``regulation`` on the twin with EMPC evaluated at 500 Hz (no video).

Reported as a real-time factor (simulated seconds per wall second); target >= 50x.
The same run with the law held over the paper's 0.5 s period is printed beside it.
"""

from __future__ import annotations

import time
import warnings

from heli_twin import baselines, loop, scenarios


def main() -> None:
    sc = scenarios.get("regulation")
    for every_sample in (True, False):
        ctrl = baselines.make("empc", sc, dt=0.5)
        ctrl(sc.x0, 0.0)  # compile / load outside the timing
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            traj = loop.run(sc, ctrl, plant="twin", every_sample=every_sample, duration_s=60.0)
        wall = time.perf_counter() - t0
        rate = "500 Hz" if every_sample else "0.5 s ZOH"
        factor = 60.0 / wall
        note = f"(target 50x: {'met' if factor >= 50 else 'NOT met'})" if every_sample else ""
        print(f"regulation 60 s, twin, EMPC at {rate:9s}: {wall:6.2f} s wall = {factor:6.1f}x real time "
              f"{note}; controller median {traj.metrics()['controller_time_us']['median']:.1f} us")
