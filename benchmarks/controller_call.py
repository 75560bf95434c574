"""The EMPC controller call inside the closed loop: the compiled call (one call into
:mod:`controllers.step_kernel`, through the compiled version's entry point) against the same
kernel through numba's dispatcher and the numpy path it replaces (``ExplicitMPC.call_python``,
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

from controllers.step_kernel import step
from heli_twin import baselines, loop
from heli_twin.params import rig_of
from heli_twin.scenarios import SCENARIOS

RUNS = 5  #: regulation runs per path and profile (60 calls each)


PATHS = ("compiled", "dispatch", "numpy")


def _path(ctrl, path: str, entry):
    ctrl.compiled_call = path != "numpy"
    ctrl._fast.call = step if path == "dispatch" else entry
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
        entry = ctrl._fast.call
        cold: dict[str, list[np.ndarray]] = {path: [] for path in PATHS}
        first: dict[str, list[float]] = {path: [] for path in PATHS}
        finals = {}
        for _ in range(RUNS):
            for path in PATHS:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", RuntimeWarning)
                    traj = loop.run(sc, _path(ctrl, path, entry), plant="twin", profile=rig,
                                    controller_name="empc")
                us = traj.ctrl_time_ns / 1e3
                cold[path].append(us)
                first[path].append(float(us[0]))
                finals[path] = traj.x[-1]
        ys = np.repeat(traj.x[::250][:60], 4, axis=0)
        for path in PATHS:
            us = np.concatenate(cold[path])
            warm = _warm_us(_path(ctrl, path, entry), ys)
            print(f"{profile:8s} {path:9s} {np.median(us):10.1f} "
                  f"{np.percentile(us, 99):8.1f} {max(first[path]):9.1f} {np.median(warm):9.1f}")
        _path(ctrl, "compiled", entry)
        med = {path: np.median(np.concatenate(cold[path])) for path in PATHS}
        gap = float(np.abs(finals["compiled"] - finals["numpy"]).max())
        print(f"{profile:8s} median in the loop: numpy / compiled {med['numpy'] / med['compiled']:.2f}x, "
              f"dispatch / compiled {med['dispatch'] / med['compiled']:.2f}x; final states apart by "
              f"{gap:.2e} (rad, rad/s)")
    print("target (#24): compiled median <= 20 us, p99 <= 50 us in the regulation run, both profiles")
