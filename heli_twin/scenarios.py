"""The paper's four experiments as data (SPEC section 3).

Angles are radians inside; the paper's degrees are converted here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from controllers.errors import unknown_name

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

    def position(self, t: float) -> float:
        if t < self.start_s:
            return 0.0
        return self.amplitude_m * math.sin(2 * math.pi * self.freq_hz * (t - self.start_s))


@dataclass(frozen=True)
class Push:
    """A manual knock: a world-frame torque on the helicopter body for a short time."""

    start_s: float
    duration_s: float
    torque_nm: tuple[float, float, float]  #: world frame; -y lifts elevation, +z turns travel

    @property
    def wrench(self) -> np.ndarray:
        return np.array([0.0, 0.0, 0.0, *self.torque_nm])


@dataclass(frozen=True)
class Scenario:
    name: str
    duration_s: float
    x0: tuple[float, ...]  #: initial state [eps, p, lambda, rates] (rad, rad/s)
    tracking: bool = False  #: needs the Delta-u tracking law
    eps_wave: tuple[float, float] | None = None  #: elevation square wave (amplitude rad, Hz)
    travel_wave: tuple[float, float] | None = None  #: travel square wave (amplitude rad, Hz)
    ads: ADS | None = None
    push: Push | None = None
    description: str = ""
    extra: dict = field(default_factory=dict)

    def reference(self, t: float) -> np.ndarray:
        """[eps_ref, p_ref, lambda_ref] at time t (rad)."""
        e = square_wave(*self.eps_wave, t) if self.eps_wave else 0.0
        lam = square_wave(*self.travel_wave, t) if self.travel_wave else 0.0
        return np.array([e, 0.0, lam])

    @property
    def disturbance_start_s(self) -> float | None:
        if self.ads is not None:
            return self.ads.start_s
        if self.push is not None:
            return self.push.start_s
        return None


REST = (-27.5 * DEG, 0.0, -13.0 * DEG, 0.0, 0.0, 0.0)  #: the paper's x0: on the table, travel -13 deg

SCENARIOS: dict[str, Scenario] = {
    "regulation": Scenario("regulation", 30.0, REST,
                           description="from the table (x0 of the paper) to hover (Fig. 4, 8)"),
    "tracking": Scenario("tracking", 60.0, (0.0,) * 6, tracking=True,
                         eps_wave=(7.5 * DEG, 0.04), travel_wave=(30.0 * DEG, 0.03),
                         description="elevation +-7.5 deg at 0.04 Hz, travel +-30 deg at 0.03 Hz "
                         "(Fig. 5, 11)"),
    "ads": Scenario("ads", 60.0, REST, ads=ADS(start_s=20.0),
                    description="regulate, then the ADS mass moves 0.10963 m at 0.05 Hz (Fig. 9)"),
    "interference": Scenario("interference", 40.0, REST,
                             push=Push(start_s=20.0, duration_s=0.2, torque_nm=(0.0, -1.5, 1.0)),
                             description="regulate, then a push knocks elevation and travel (Fig. 10)"),
}


def get(name: str) -> Scenario:
    try:
        return SCENARIOS[name]
    except KeyError:
        raise unknown_name("scenario", name, SCENARIOS) from None
