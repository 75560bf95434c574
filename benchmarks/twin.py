"""Physics steps per second of the twin at a 1 ms step (target >= 100k steps/s)."""

from __future__ import annotations

import time

import mujoco
import numpy as np

from heli_twin.plant import HeliPlant


def _rate(plant: HeliPlant, chunk: int, total: int = 200_000) -> float:
    plant.reset(np.zeros(6))
    u = np.zeros(2)
    t0 = time.perf_counter()
    for _ in range(total // chunk):
        plant.step(u, chunk * plant.dt)
    return total / (time.perf_counter() - t0)


def main() -> None:
    for profile in ("paper", "lab"):
        plant = HeliPlant(profile)
        m, d = plant.model, plant.data
        mujoco.mj_resetDataKeyframe(m, d, 1)
        t0 = time.perf_counter()
        mujoco.mj_step(m, d, nstep=200_000)
        raw = 200_000 / (time.perf_counter() - t0)
        held = _rate(plant, 2)  # HeliPlant.step at the 500 Hz sample period
        zoh = _rate(plant, 500)  # HeliPlant.step at the 0.5 s controller period
        print(f"twin[{profile}] dt=1 ms RK4: bare mj_step {raw / 1e3:7.1f}k steps/s | HeliPlant.step every "
              f"2 ms {held / 1e3:6.1f}k steps/s | every 0.5 s {zoh / 1e3:6.1f}k steps/s "
              f"(target 100k on HeliPlant.step: {'met' if zoh >= 1e5 else 'NOT met'})")
