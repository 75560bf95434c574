"""The paper's four experiments as data (its section on experiments).

Angles are radians inside; the paper's degrees are converted here.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from heli_twin.registry import Registry

DEG = math.pi / 180.0


def square_wave(amplitude: float, freq_hz: float, t: float) -> float:
    """+amplitude for the first half of each period, -amplitude for the second."""
    return amplitude if (t * freq_hz) % 1.0 < 0.5 else -amplitude


@dataclass(frozen=True)
class ADS:
    """The lead-screw mass driven as a sinusoid about the middle of its travel."""

    start_s: float
    amplitude_m: float = 0.10963
    freq_hz: float = 0.05

    kind = "ads"

    def position(self, t: float) -> float:
        """Carriage offset from the centre of its travel at time t [m]."""
        if t < self.start_s:
            return 0.0
        return self.amplitude_m * math.sin(2 * math.pi * self.freq_hz * (t - self.start_s))

    def apply(self, plant) -> dict:
        """Start the ADS on ``plant``; returns the event to record."""
        plant.set_ads(self.position)
        return {"t": self.start_s, "event": "ads_start"}


@dataclass(frozen=True)
class Push:
    """A manual knock: a world-frame torque on the helicopter body for a short time."""

    start_s: float
    duration_s: float
    torque_nm: tuple[float, float, float]  #: world frame; -y lifts elevation, +z turns travel

    kind = "push"

    @property
    def wrench(self) -> np.ndarray:
        """[fx, fy, fz, tx, ty, tz] (N, N m)."""
        return np.array([0.0, 0.0, 0.0, *self.torque_nm])

    def apply(self, plant) -> dict:
        """Start the push on ``plant``; returns the event to record."""
        plant.push(self.wrench, self.duration_s)
        return {"t": self.start_s, "event": "push", "duration_s": self.duration_s,
                "torque_nm": list(self.torque_nm)}


@dataclass(frozen=True)
class Scenario:
    """One experiment as data: duration [s], initial state, references, ADS and push disturbances."""

    name: str
    duration_s: float
    x0: tuple[float, ...]  #: initial state [eps, p, lambda, rates] (rad, rad/s)
    tracking: bool = False  #: needs the Delta-u tracking law
    eps_wave: tuple[float, float] | None = None  #: elevation square wave (amplitude rad, Hz)
    travel_wave: tuple[float, float] | None = None  #: travel square wave (amplitude rad, Hz)
    ads: ADS | None = None
    push: Push | None = None
    description: str = ""
    poster_time_s: float = 1.0  #: simulated time of the README poster frame [s]

    def reference(self, t: float) -> np.ndarray:
        """[eps_ref, p_ref, lambda_ref] at time t (rad)."""
        e = square_wave(*self.eps_wave, t) if self.eps_wave else 0.0
        lam = square_wave(*self.travel_wave, t) if self.travel_wave else 0.0
        return np.array([e, 0.0, lam])

    def references(self, t: np.ndarray) -> np.ndarray:
        """The references at every time of ``t`` (n x 3, rad): :meth:`reference` row by row,
        computed at once (the same IEEE operations, so equal bit for bit)."""
        t = np.asarray(t, dtype=float)
        out = np.zeros((t.size, 3))
        for col, wave in ((0, self.eps_wave), (2, self.travel_wave)):
            if wave:
                amp, freq = wave
                out[:, col] = np.where(np.mod(t * freq, 1.0) < 0.5, amp, -amp)
        return out

    @property
    def disturbances(self) -> tuple[ADS | Push, ...]:
        """The scenario's disturbances in the order they start."""
        return tuple(sorted((d for d in (self.ads, self.push) if d is not None), key=lambda d: d.start_s))

    @property
    def disturbance_start_s(self) -> float | None:
        """When the first disturbance starts [s], or None."""
        dist = self.disturbances
        return dist[0].start_s if dist else None

    def to_dict(self) -> dict:
        """Plain data (JSON), exact: :meth:`from_dict` rebuilds an equal Scenario."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> Scenario:
        d = dict(data)
        tup = lambda v: None if v is None else tuple(v)  # noqa: E731
        d["x0"] = tuple(d["x0"])
        d["eps_wave"], d["travel_wave"] = tup(d.get("eps_wave")), tup(d.get("travel_wave"))
        d["ads"] = None if d.get("ads") is None else ADS(**d["ads"])
        if d.get("push") is not None:
            d["push"] = Push(**{**d["push"], "torque_nm": tuple(d["push"]["torque_nm"])})
        return cls(**d)


REST = (-27.5 * DEG, 0.0, -13.0 * DEG, 0.0, 0.0, 0.0)  #: the paper's x0: on the table, travel -13 deg

#: The paper's four experiments; ``all`` runs them in this order.
SCENARIOS: Registry[Scenario] = Registry("scenario")
for _sc in (
    Scenario("regulation", 30.0, REST, poster_time_s=1.5,
             description="from the table (x0 of the paper) to hover (Fig. 4, 8)"),
    Scenario("tracking", 60.0, (0.0,) * 6, tracking=True, poster_time_s=14.0,
             eps_wave=(7.5 * DEG, 0.04), travel_wave=(30.0 * DEG, 0.03),
             description="elevation +-7.5 deg at 0.04 Hz, travel +-30 deg at 0.03 Hz (Fig. 5, 11)"),
    Scenario("ads", 60.0, REST, ads=ADS(start_s=20.0), poster_time_s=30.0,
             description="regulate, then the ADS mass moves 0.10963 m at 0.05 Hz (Fig. 9)"),
    Scenario("interference", 40.0, REST, poster_time_s=20.1,
             push=Push(start_s=20.0, duration_s=0.2, torque_nm=(0.0, -1.5, 1.0)),
             description="regulate, then a push knocks elevation and travel (Fig. 10)"),
):
    SCENARIOS.add(_sc.name, _sc)


def get(name: str) -> Scenario:
    """The registered scenario ``name`` (UnknownNameError listing the valid ones)."""
    return SCENARIOS.get(name)
