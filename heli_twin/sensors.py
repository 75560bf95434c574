"""What the controller sees: encoder angles and derivative-filtered rates.

The ``lab`` profile measures angles with quadrature encoders (4096 counts/rev on
elevation and pitch, 8192 on travel) and estimates rates with Quanser's
second-order derivative filter ``H(s) = wc^2 s / (s^2 + 2 zeta wc s + wc^2)``
(20 Hz, zeta = 0.9), discretized exactly (ZOH) at the sample rate.  The
``paper`` profile has ideal sensors: the true state.
"""

from __future__ import annotations

import math

import numpy as np

from heli_twin.linear import zoh
from heli_twin.params import HeliParams


def quantize(angles_rad: np.ndarray, counts_per_rev: np.ndarray) -> np.ndarray:
    """Encoder reading of ``angles_rad``: the nearest count below, in rad."""
    res = 2.0 * math.pi / np.asarray(counts_per_rev, dtype=float)
    return np.floor(np.asarray(angles_rad) / res + 0.5) * res


class DerivativeFilter:
    """Filtered derivative of three signals, one filter each, at sample period ``ts`` [s]."""

    def __init__(self, cutoff_hz: float, zeta: float, ts: float, n: int = 3) -> None:
        wc = 2.0 * math.pi * cutoff_hz
        # state z = [y, y_dot] of the low-pass  wc^2 / (s^2 + 2 zeta wc s + wc^2) driven by the
        # signal; the derivative estimate is y_dot
        a_c = np.array([[0.0, 1.0], [-wc * wc, -2.0 * zeta * wc]])
        b_c = np.array([[0.0], [wc * wc]])
        self._a, b = zoh(a_c, b_c, ts)
        self._b = b[:, 0]
        self._z = np.zeros((2, n))

    @property
    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """(A, b) of the discrete filter z <- A z + b y, per signal (z = [filtered y, rate])."""
        return self._a.copy(), self._b.copy()

    def reset(self, signal: np.ndarray, rate: np.ndarray | None = None) -> None:
        """Start in steady state at ``signal`` moving at ``rate`` (default 0)."""
        self._z[0] = signal
        self._z[1] = 0.0 if rate is None else rate

    def update(self, signal: np.ndarray) -> np.ndarray:
        """Feed one sample; return the rate estimates (after the update)."""
        self._z = self._a @ self._z + np.outer(self._b, signal)
        return self._z[1].copy()


class Sensors:
    """Turns the true state into the measured one (paper order [eps, p, lambda, rates])."""

    def __init__(self, params: HeliParams) -> None:
        self.ideal = params.encoder_counts is None
        self._counts = None if self.ideal else np.array(params.encoder_counts, dtype=float)
        self._filter = DerivativeFilter(params.deriv_cutoff_hz, params.deriv_zeta,
                                        1.0 / params.sample_rate_hz)

    def reset(self, state: np.ndarray) -> None:
        if not self.ideal:
            self._filter.reset(quantize(state[:3], self._counts), state[3:])

    def measure(self, state: np.ndarray) -> np.ndarray:
        """One sample: quantized angles and filtered rates (or the true state if ideal)."""
        if self.ideal:
            return np.array(state, dtype=float)
        angles = quantize(state[:3], self._counts)
        return np.concatenate([angles, self._filter.update(angles)])
