"""Physics steps per second of the twin at a 1 ms RK4 step, as a ratio to a bare ``mj_step``
of the same model measured in the same run (constraint pipeline always on)."""

from __future__ import annotations

import time

import mujoco
import numpy as np

from heli_twin.twin import HeliPlant

TOTAL = 200_000


def _rate(plant: HeliPlant, chunk: int) -> float:
    plant.reset(np.zeros(6))
    u = np.zeros(2)
    t0 = time.perf_counter()
    for _ in range(TOTAL // chunk):
        plant.step(u, chunk * plant.dt)
    return TOTAL / (time.perf_counter() - t0)


def bare_rate(plant: HeliPlant) -> float:
    """Bare ``mj_step`` of the plant's model from hover [steps/s]."""
    m, d = plant.model, plant.data
    mujoco.mj_resetDataKeyframe(m, d, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "hover"))
    t0 = time.perf_counter()
    mujoco.mj_step(m, d, nstep=TOTAL)
    return TOTAL / (time.perf_counter() - t0)


def main() -> None:
    for profile in ("paper", "lab"):
        plant = HeliPlant(profile)
        raw = bare_rate(plant)
        held = _rate(plant, 2)  # HeliPlant.step at the 500 Hz sample period
        zoh = _rate(plant, 500)  # HeliPlant.step at the 0.5 s controller period
        print(f"twin[{profile}] dt=1 ms RK4: HeliPlant.step every 0.5 s {zoh / 1e3:6.1f}k steps/s = "
              f"{zoh / raw:4.2f}x bare mj_step ({raw / 1e3:.1f}k/s, same run); every 2 ms {held / 1e3:6.1f}k "
              f"steps/s = {held / raw:4.2f}x", flush=True)
