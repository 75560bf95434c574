"""The closed loop: plant at its physics step, sensors at the sample rate, the controller at
its own period with zero-order hold (or at every sample, as a Simulink block would).

Two plants behind one interface:
* :class:`LinearPlant`, the discrete linear model at the sample period ("numerical study");
  disturbances enter as accelerations (ADS gravity torque, push torque over the inertias);
* ``HeliPlant``, the MuJoCo twin ("hardware in the loop").
"""

from __future__ import annotations

import logging
import math
import time

import numpy as np

from controllers.errors import InvalidInputError, unknown_name
from heli_twin.linear import continuous, zoh
from heli_twin.params import HeliParams
from heli_twin.plant import HeliPlant, as_params
from heli_twin.scenarios import Scenario
from heli_twin.sensors import Sensors
from heli_twin.trajectory import Trajectory

log = logging.getLogger(__name__)
PLANTS = ("linear", "twin")


class LinearPlant:
    """x(k+1) = A x(k) + B u(k) + B_d d(k) at the sample period; u saturated like the amplifier."""

    def __init__(self, params: HeliParams) -> None:
        self.params = params
        self.dt = 1.0 / params.sample_rate_hz
        a_c, b_c, _ = continuous(params)
        self._a, self._b = zoh(a_c, b_c, self.dt)
        bd = np.zeros((6, 3))
        bd[3:, :] = np.eye(3)
        _, self._bd = zoh(a_c, bd, self.dt)
        self.v_op = params.v_op
        self._v = np.full(2, params.v_op)
        self._x = np.zeros(6)
        self.time = 0.0
        self._ads = None
        self._push = None

    def reset(self, state=None) -> None:
        self._x = np.array(state if state is not None else
                           [self.params.elevation_min_rad, 0, 0, 0, 0, 0], dtype=float)
        self.time = 0.0
        self._ads = None
        self._push = None

    def state(self) -> np.ndarray:
        return self._x.copy()

    def set_ads(self, reference) -> None:
        self._ads = reference

    def ads_position(self) -> float:
        return 0.0 if self._ads is None else float(self._ads(self.time))

    def push(self, wrench, duration: float, body: str = "heli") -> None:
        self._push = (np.asarray(wrench, dtype=float), self.time + duration)

    def _disturbance(self) -> np.ndarray:
        p = self.params
        acc = np.zeros(3)
        if self._ads is not None:
            # ADS mass off centre: gravity torque -m g dx cos(eps) on elevation
            dx = float(self._ads(self.time))
            acc[0] -= p.ads_mass_kg * p.g * dx * math.cos(self._x[0]) / p.j_elevation
        if self._push is not None and self.time < self._push[1] - 1e-12:
            tq = self._push[0][3:]
            acc[0] += -tq[1] / p.j_elevation  # elevation axis is -y
            acc[2] += tq[2] / p.j_travel
        return acc

    def step(self, u, duration: float) -> None:
        n = int(round(duration / self.dt))
        v = np.clip(self.v_op + np.asarray(u, dtype=float), -self.params.v_max, self.params.v_max)
        self._v = v
        u_eff = v - self.v_op
        for _ in range(n):
            self._x = self._a @ self._x + self._b @ u_eff + self._bd @ self._disturbance()
            self.time += self.dt
        self._x[0] = max(self._x[0], self.params.elevation_min_rad)  # the table

    def voltages(self) -> np.ndarray:
        """Motor voltages applied by the last step, after saturation [V]."""
        return self._v.copy()


def make_plant(kind: str, params: HeliParams):
    if kind == "linear":
        return LinearPlant(params)
    if kind == "twin":
        return HeliPlant(params)
    raise unknown_name("plant", kind, PLANTS)


def run(scenario: Scenario, controller, *, plant: str = "twin", profile: str | HeliParams = "paper",
        ctrl_period_s: float = 0.5, every_sample: bool = False, duration_s: float | None = None,
        controller_name: str = "") -> Trajectory:
    """Run ``scenario`` with ``controller`` in the loop; returns the recorded Trajectory."""
    params = as_params(profile)
    if scenario.ads is not None:
        params = params.replace(ads_installed=True)
    duration = scenario.duration_s if duration_s is None else float(duration_s)
    if not math.isfinite(duration) or duration <= 0:
        raise InvalidInputError(f"duration must be a positive number of seconds, got {duration_s!r}")
    ts = 1.0 / params.sample_rate_hz
    ratio = ctrl_period_s / ts
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise InvalidInputError(f"the controller period {ctrl_period_s} s must be a whole multiple of the "
                                f"sample period {ts} s")
    ctrl_every = 1 if every_sample else int(round(ratio))
    sim = make_plant(plant, params)
    sensors = Sensors(params)
    sim.reset(np.array(scenario.x0))
    controller.reset()
    sensors.reset(np.array(scenario.x0))
    n = int(round(duration / ts))
    t_arr = np.arange(n) * ts
    xs = np.empty((n, 6))
    refs = np.array([scenario.reference(t) for t in t_arr]).reshape(n, 3)
    volts = np.empty((n, 2))
    ads = np.zeros(n)
    times = []
    u = np.zeros(2)
    v_max, v_op = params.v_max, params.v_op
    clip = 0
    events = []
    ads_on = push_done = False
    t_wall = time.perf_counter()
    for k in range(n):
        t = k * ts
        if scenario.ads is not None and not ads_on and t >= scenario.ads.start_s - 1e-12:
            sim.set_ads(scenario.ads.position)
            ads_on = True
            events.append({"t": t, "event": "ads_start"})
        if scenario.push is not None and not push_done and t >= scenario.push.start_s - 1e-12:
            sim.push(scenario.push.wrench, scenario.push.duration_s)
            push_done = True
            events.append({"t": t, "event": "push", "duration_s": scenario.push.duration_s,
                           "torque_nm": list(scenario.push.torque_nm)})
        x_true = sim.state()
        y = sensors.measure(x_true)
        if k % ctrl_every == 0:
            t0 = time.perf_counter_ns()
            u = np.asarray(controller(y, t), dtype=float)
            times.append(time.perf_counter_ns() - t0)
        v0, v1 = v_op + u[0], v_op + u[1]
        if v0 > v_max or v0 < -v_max or v1 > v_max or v1 < -v_max:
            clip += 1
            v0, v1 = min(max(v0, -v_max), v_max), min(max(v1, -v_max), v_max)
        xs[k] = x_true
        volts[k, 0], volts[k, 1] = v0, v1
        if ads_on:
            ads[k] = sim.ads_position()
        sim.step((v0 - v_op, v1 - v_op), ts)
    wall = time.perf_counter() - t_wall
    us = volts - v_op
    meta = {"scenario": scenario.name, "controller": controller_name or type(controller).__name__,
            "plant": plant, "profile": profile if isinstance(profile, str) else "custom",
            "ctrl_period_s": ctrl_period_s, "every_sample": every_sample, "clip_count": clip,
            "sim_time_s": duration, "wall_time_s": wall, "events": events,
            "outside_count": int(getattr(controller, "outside_count", 0))}
    log.info("%s/%s on %s: %.1f s simulated in %.2f s", scenario.name, meta["controller"], plant,
             duration, wall)
    return Trajectory(t_arr, xs, refs, us, volts, ads, np.array(times, dtype=np.int64), meta)
