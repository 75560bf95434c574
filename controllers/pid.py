"""A cascade PID for a two-input plant driven in collective / differential form.

Generic (no plant knowledge): the caller says which state entries are the
positions and rates of each loop.

* ``collective``: PID on state ``c_pos`` (rate ``c_rate``) -> the sum of the two inputs;
* ``outer``: PID on state ``o_pos`` -> a set-point for state ``i_pos`` (clipped);
* ``inner``: PD on ``i_pos`` (rate ``i_rate``) -> the difference of the two inputs;
u = [(sum + diff) / 2, (sum - diff) / 2].  Derivatives act on the measured rates
(no derivative kick); integrators are clamped (anti-windup).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from controllers.errors import InvalidInputError


@dataclass(frozen=True)
class Gains:
    """PID gains: proportional, integral, derivative (units of the loop they belong to)."""

    kp: float
    ki: float = 0.0
    kd: float = 0.0


class CascadePID:
    """Quanser-style cascade PID: elevation to collective voltage, travel to a pitch set-point,
    pitch to differential voltage (V), called every ``dt`` seconds."""

    def __init__(self, collective: Gains, outer: Gains, inner: Gains, *, dt: float,
                 reference: Callable[[float], np.ndarray], c_pos: int, c_rate: int, o_pos: int,
                 o_rate: int, i_pos: int, i_rate: int, ref_c: int = 0, ref_o: int = 2,
                 inner_limit: float = np.inf, integral_limit: float = 10.0) -> None:
        if not np.isfinite(dt) or dt <= 0:
            raise InvalidInputError(f"dt must be a positive number of seconds, got {dt!r}")
        self.g = (collective, outer, inner)
        self.dt = float(dt)
        self.period_s = float(dt)  #: the period it is called at [s] (the closed loop reads it)
        self.v_op: float | None = None  #: design-model quiescent voltage [V] (controllers.contract)
        self.input_map = None  #: no static map of the output
        self.reference = reference
        self.idx = (c_pos, c_rate, o_pos, o_rate, i_pos, i_rate, ref_c, ref_o)
        self.inner_limit = float(inner_limit)
        self.integral_limit = float(integral_limit)
        self.reset()

    def reset(self) -> None:
        self._int_c = 0.0
        self._int_o = 0.0

    def __call__(self, x, t: float = 0.0) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        c_pos, c_rate, o_pos, o_rate, i_pos, i_rate, ref_c, ref_o = self.idx
        gc, go, gi = self.g
        ref = np.asarray(self.reference(t), dtype=float)
        e_c = ref[ref_c] - x[c_pos]
        self._int_c = float(np.clip(self._int_c + e_c * self.dt, -self.integral_limit, self.integral_limit))
        collective = gc.kp * e_c + gc.ki * self._int_c - gc.kd * x[c_rate]
        e_o = ref[ref_o] - x[o_pos]
        self._int_o = float(np.clip(self._int_o + e_o * self.dt, -self.integral_limit, self.integral_limit))
        setpoint = go.kp * e_o + go.ki * self._int_o - go.kd * x[o_rate]
        setpoint = float(np.clip(setpoint, -self.inner_limit, self.inner_limit))
        diff = gi.kp * (setpoint - x[i_pos]) - gi.kd * x[i_rate]
        return np.array([0.5 * (collective + diff), 0.5 * (collective - diff)])
