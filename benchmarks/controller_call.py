"""The EMPC controller call inside the closed loop: the compiled call (one call into
:mod:`controllers.step_kernel`) against the numpy path it replaces (``ExplicitMPC.call_python``,
the same input to round-off), in the same process, runs alternating.

The loop steps the twin for a whole 0.5 s hold between two calls, so each call meets cold
caches; a call timed back to back (warm) is printed beside it.  The issue's target (#24): the
call in the ``regulation`` run at most 20 us median and 50 us p99 on both profiles, the first
call included.
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from heli_twin import baselines, loop
from heli_twin.params import rig_of
from heli_twin.scenarios import SCENARIOS

RUNS = 5  #: regulation runs per path and profile (60 calls each)


def _path(ctrl, compiled: bool):
    ctrl.compiled_call = compiled
    return ctrl


def _warm_us(ctrl, ys: np.ndarray) -> np.ndarray:
    ctrl.reset()
    out = np.empty(len(ys))
    for k, y in enumerate(ys):
        t0 = time.perf_counter_ns()
        ctrl(y, 0.5 * k)
        out[k] = time.perf_counter_ns() - t0
    return out / 1e3


def main() -> None:
    sc = SCENARIOS.get("regulation")
    print(f"{'profile':8s} {'path':9s} {'median us':>10s} {'p99 us':>8s} {'first us':>9s} {'warm med':>9s}")
    for profile in ("paper", "lab"):
        rig = rig_of(profile)
        ctrl = baselines.make("empc", sc, params=rig, every_sample=False)
        cold: dict[bool, list[np.ndarray]] = {True: [], False: []}
        first: dict[bool, list[float]] = {True: [], False: []}
        finals = {}
        for _ in range(RUNS):
            for compiled in (True, False):
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", RuntimeWarning)
                    traj = loop.run(sc, _path(ctrl, compiled), plant="twin", profile=rig,
                                    controller_name="empc")
                us = traj.ctrl_time_ns / 1e3
                cold[compiled].append(us)
                first[compiled].append(float(us[0]))
                finals[compiled] = traj.x[-1]
        ys = np.repeat(traj.x[::250][:60], 4, axis=0)
        for compiled in (True, False):
            us = np.concatenate(cold[compiled])
            warm = _warm_us(_path(ctrl, compiled), ys)
            print(f"{profile:8s} {'compiled' if compiled else 'numpy':9s} {np.median(us):10.1f} "
                  f"{np.percentile(us, 99):8.1f} {max(first[compiled]):9.1f} {np.median(warm):9.1f}")
        ratio = np.median(np.concatenate(cold[False])) / np.median(np.concatenate(cold[True]))
        gap = float(np.abs(finals[True] - finals[False]).max())
        print(f"{profile:8s} numpy / compiled median in the loop: {ratio:.2f}x; final states apart by "
              f"{gap:.2e} (rad, rad/s)")
    print("target (#24): compiled median <= 20 us, p99 <= 50 us in the regulation run, both profiles")
