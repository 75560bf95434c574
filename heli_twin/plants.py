"""The plants the closed loop can drive, behind one :class:`Plant` protocol.

* ``linear``: :class:`LinearPlant`, the discrete linear model at the sample period
  ("numerical study"); disturbances enter as accelerations (ADS gravity torque, push
  torque over the inertias);
* ``twin``: :class:`heli_twin.twin.HeliPlant`, the MuJoCo twin ("hardware in the loop").

:func:`amplifier` is the one place where motor voltages are saturated.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from controllers.errors import InvalidInputError
from heli_twin.linear import continuous, zoh
from heli_twin.params import HeliParams
from heli_twin.registry import Registry


@runtime_checkable
class Plant(Protocol):
    """What the closed loop needs of a plant (states in the paper's order, rad and rad/s)."""

    params: HeliParams

    @property
    def v_op(self) -> float: ...  # quiescent voltage per motor that the inputs u are relative to [V]

    @property
    def time(self) -> float: ...  # simulated time [s]

    def reset(self, state=None) -> None: ...
    def state(self) -> np.ndarray: ...
    def step(self, u, duration: float) -> None: ...  # V_op + u [V] held for duration [s]
    def voltages(self) -> np.ndarray: ...  # applied motor voltages [V]
    def set_ads(self, reference) -> None: ...  # ADS carriage offset [m] or a function of t
    def ads_position(self) -> float: ...  # ADS carriage offset [m]
    def push(self, wrench, duration: float, body: str = "heli") -> None: ...


def amplifier(v_op: float, u, v_max: float) -> tuple[float, float, bool]:
    """Motor voltages (V_f, V_b) = V_op + u saturated at +-v_max [V], and whether it clipped."""
    v0 = v_op + u[0]
    v1 = v_op + u[1]
    if v0 > v_max or v0 < -v_max or v1 > v_max or v1 < -v_max:
        return min(max(v0, -v_max), v_max), min(max(v1, -v_max), v_max), True
    return v0, v1, False


class LinearPlant:
    """x(k+1) = A x(k) + B u(k) + B_d d(k) at the sample period; u saturated like the amplifier."""

    def __init__(self, params: HeliParams) -> None:
        self.params = params
        self.dt = params.sample_period_s
        a_c, b_c, _ = continuous(params)
        self._a, self._b = zoh(a_c, b_c, self.dt)
        bd = np.zeros((6, 3))
        bd[3:, :] = np.eye(3)
        _, self._bd = zoh(a_c, bd, self.dt)
        self.v_op = params.v_op
        self._v = np.full(2, params.v_op)
        self._x = np.zeros(6)
        self.time = 0.0
        self._ads: Callable[[float], float] | None = None
        self._push: tuple[np.ndarray, float] | None = None  #: (wrench, end time [s]) of a push

    def reset(self, state=None) -> None:
        self._x = np.array(state if state is not None else
                           [self.params.elevation_min_rad, 0, 0, 0, 0, 0], dtype=float)
        self.time = 0.0
        self._ads = None
        self._push = None

    def state(self) -> np.ndarray:
        return self._x.copy()

    def set_ads(self, reference) -> None:
        self._ads = reference if reference is None or callable(reference) else (lambda t, v=reference: v)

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
        v0, v1, _ = amplifier(self.v_op, u, self.params.v_max)
        self._v = np.array([v0, v1])
        u_eff = self._v - self.v_op
        for _ in range(n):
            self._x = self._a @ self._x + self._b @ u_eff + self._bd @ self._disturbance()
            self.time += self.dt
        self._x[0] = max(self._x[0], self.params.elevation_min_rad)  # the table

    def sample_step(self, u0: float, u1: float) -> None:
        """One sample with V_op + [u0, u1] (the closed loop's fast path)."""
        self.step((u0, u1), self.dt)

    def state_into(self, out: np.ndarray) -> None:
        out[:] = self._x

    def voltages(self) -> np.ndarray:
        """Motor voltages applied by the last step, after saturation [V]."""
        return self._v.copy()


@dataclass(frozen=True)
class PlantEntry:
    """A registered plant: how to build it from a HeliParams."""

    name: str
    description: str
    build: Callable[[HeliParams], Plant]


def _twin(params: HeliParams) -> Plant:
    from heli_twin.twin import HeliPlant  # imports mujoco only when a twin is asked for

    return HeliPlant(params)


PLANTS: Registry[PlantEntry] = Registry("plant")
PLANTS.add("linear", PlantEntry("linear", "the discrete linear model at the sample rate "
                                          "(the paper's numerical study)", LinearPlant))
PLANTS.add("twin", PlantEntry("twin", "the MuJoCo twin (the paper's hardware in the loop)", _twin))


def check_plant(plant: object) -> Plant:
    """``plant`` if it has the Plant interface, else InvalidInputError saying what is missing."""
    if not isinstance(plant, Plant):
        missing = sorted(n for n in Plant.__protocol_attrs__ if not hasattr(plant, n)) \
            if hasattr(Plant, "__protocol_attrs__") else []
        hint = f" (missing: {', '.join(missing)})" if missing else ""
        raise InvalidInputError(f"plant must be one of {', '.join(PLANTS)} or an object with the Plant "
                                f"interface (reset, state, step, voltages, set_ads, push, ...), got "
                                f"{type(plant).__name__}{hint}")
    return plant


def make_plant(plant: str | Plant, params: HeliParams) -> Plant:
    """A plant from a registered name (built for ``params``) or a Plant object (as it is)."""
    if isinstance(plant, str):
        return PLANTS.get(plant).build(params)
    return check_plant(plant)
