"""What the controller sees: encoder angles and derivative-filtered rates.

The ``lab`` profile measures angles with quadrature encoders (4096 counts/rev on
elevation and pitch, 8192 on travel) and estimates rates with Quanser's
second-order derivative filter ``H(s) = wc^2 s / (s^2 + 2 zeta wc s + wc^2)``
(20 Hz, zeta = 0.9), discretized exactly (ZOH) at the sample rate.  The
``paper`` profile has ideal sensors: the true state.  ``sensor_noise_rad`` adds white
Gaussian noise to the angles before quantization, drawn from ``noise_seed`` alone.

The closed loop reads a sample two ways: :meth:`Sensors.measure` (angles and rates, at a
controller call) and, between calls while the law is held, :meth:`Sensors.angles` (the
angles alone, as floats) with the rate filter brought up to date afterwards by
:meth:`Sensors.advance` over the held samples' angles; both give the same angles.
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
        self._powers: dict[int, tuple[np.ndarray, np.ndarray]] = {}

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

    def update_many(self, signals: np.ndarray) -> None:
        """Feed ``signals`` (k x n, oldest first) in one product: z <- A^k z + sum A^(k-1-j) b y_j
        (equal to k calls of :meth:`update` to round-off)."""
        k = signals.shape[0]
        if k == 0:
            return
        powers = self._powers.get(k)
        if powers is None:
            mats = [np.eye(2)]
            for _ in range(k):
                mats.append(self._a @ mats[-1])
            # column j: A^(k-1-j) b
            powers = self._powers[k] = (mats[k], np.stack([mats[k - 1 - j] @ self._b for j in range(k)], 1))
        a_k, m = powers
        self._z = a_k @ self._z + m @ signals


class Sensors:
    """Turns the true state into the measured one (paper order [eps, p, lambda, rates])."""

    def __init__(self, params: HeliParams) -> None:
        self.ideal = params.encoder_counts is None and params.sensor_noise_rad == 0.0
        counts = params.encoder_counts
        self._counts = None if counts is None else np.array(counts, dtype=float)
        #: radians a count of each encoder (None: ideal angles)
        self._res: tuple[float, ...] | None = (None if counts is None
                                               else tuple(2.0 * math.pi / float(c) for c in counts))
        self._noise = float(params.sensor_noise_rad)
        self._seed = int(params.noise_seed)
        self._filter = DerivativeFilter(params.deriv_cutoff_hz, params.deriv_zeta,
                                        params.sample_period_s)
        self.reset(np.zeros(6))

    def reset(self, state: np.ndarray) -> None:
        self._rng = np.random.default_rng(self._seed)
        self._draws = np.zeros((0, 3))
        self._next = 0
        if not self.ideal:
            angles = np.asarray(state[:3], dtype=float)
            self._filter.reset(angles if self._counts is None else quantize(angles, self._counts), state[3:])

    def _noisy(self, angles) -> np.ndarray:
        """The angles with this sample's noise (the next row of the seeded draws)."""
        return np.asarray(angles, dtype=float) + self._noisy_row()

    def _read(self, angles) -> np.ndarray:
        if self._noise:
            angles = self._noisy(angles)
        return np.asarray(angles, dtype=float) if self._counts is None else quantize(angles, self._counts)

    def measure(self, state: np.ndarray) -> np.ndarray:
        """One sample: quantized angles and filtered rates (or the true state if ideal)."""
        if self.ideal:
            return np.array(state, dtype=float)
        angles = self._read(state[:3])
        return np.concatenate([angles, self._filter.update(angles)])

    def angles(self, state: np.ndarray):
        """One sample's measured angles [eps, p, lambda] (rad) without the rate filter (see the
        module text): the state's own entries when ideal, else floats quantized as
        :func:`quantize` does."""
        if self.ideal:
            return state
        if self._noise:
            return self._read(state[:3])
        assert self._res is not None  # not ideal and no noise: the encoders' counts are set
        r0, r1, r2 = self._res
        return (math.floor(state[0] / r0 + 0.5) * r0, math.floor(state[1] / r1 + 0.5) * r1,
                math.floor(state[2] / r2 + 0.5) * r2)

    def angles_many(self, states: np.ndarray) -> np.ndarray:
        """:meth:`angles` of consecutive samples (k x 6, oldest first) at once, as a k x 3 array:
        the same numbers, the noise rows drawn in the same order."""
        ang = np.array(states[:, :3], dtype=float)
        if self.ideal or not len(ang):
            return ang
        if self._noise:
            for a in range(len(ang)):  # rows of the seeded draws, refilled as _noisy does
                ang[a] += self._noisy_row()
        return ang if self._counts is None else quantize(ang, self._counts)

    def _noisy_row(self) -> np.ndarray:
        if self._next == len(self._draws):
            self._draws, self._next = self._noise * self._rng.standard_normal((4096, 3)), 0
        row = self._draws[self._next]
        self._next += 1
        return row

    def advance(self, angles: np.ndarray) -> None:
        """Bring the rate filter past the samples whose ``angles`` (k x 3) were read with
        :meth:`angles`."""
        if not self.ideal and len(angles):
            self._filter.update_many(np.asarray(angles, dtype=float))
