"""Trajectory: what a closed-loop run recorded, with the rig and the scenario it ran with.

Saved as an npz archive with a verified JSON manifest (``controllers.artifact``):
the arrays, the run's meta data, the full :class:`HeliParams` and the scenario (its
references and disturbances), so that a saved run is re-drawn and re-measured from
what it was, not from a profile name.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from controllers import artifact
from controllers.errors import ArtifactError
from heli_twin.params import HeliParams
from heli_twin.scenarios import Scenario

SCHEMA = "heli-twin.trajectory/2"
ARRAYS = ("t", "x", "ref", "u", "volts", "ads", "ctrl_time_ns")


@dataclass
class Trajectory:
    """Samples at the sensor rate: time t (s), true state x (rad, rad/s), reference ref (rad),
    control u = [U_f, U_b] relative to V_op and motor voltages volts (V), ADS offset (m),
    and the wall time of each controller call (ns); ``params`` the rig it ran on and
    ``scenario`` what it ran."""

    t: np.ndarray
    x: np.ndarray
    ref: np.ndarray
    u: np.ndarray
    volts: np.ndarray
    ads: np.ndarray
    ctrl_time_ns: np.ndarray
    meta: dict = field(default_factory=dict)  #: scenario, controller, plant, profile, counts, events
    params: HeliParams | None = None
    scenario: Scenario | None = None

    @property
    def duration_s(self) -> float:
        """Simulated time covered [s] (samples times the sample period)."""
        return float(self.t[-1] + (self.t[1] - self.t[0] if len(self.t) > 1 else 0.0)) if len(self.t) else 0.0

    @property
    def disturbance_start_s(self) -> float | None:
        """When the scenario's first disturbance started [s]; None if none started in this run."""
        start = self.scenario.disturbance_start_s if self.scenario is not None else None
        return start if start is not None and start < self.duration_s else None

    def metrics(self, bounds=None) -> dict:
        from heli_twin.metrics import compute

        return compute(self, bounds)

    def save(self, path: str | Path) -> Path:
        extra = {"params": None if self.params is None else self.params.to_dict(),
                 "scenario": None if self.scenario is None else self.scenario.to_dict()}
        try:
            return artifact.write(Path(path), SCHEMA, {k: getattr(self, k) for k in ARRAYS}, "trajectory",
                                  meta=self.meta, **extra)
        except (TypeError, ValueError) as exc:
            raise ArtifactError(f"cannot save the trajectory's meta data as JSON: {exc}") from None

    @classmethod
    def load(cls, path: str | Path) -> Trajectory:
        manifest, arrays = artifact.read(path, SCHEMA, "trajectory", ARRAYS)
        n = len(arrays["t"])
        if any(len(arrays[k]) != n for k in ("x", "ref", "u", "volts", "ads")):
            raise ArtifactError(f"{path} is corrupted: arrays of different lengths")
        try:
            params = None if manifest.get("params") is None else HeliParams.from_dict(manifest["params"])
            scenario = None if manifest.get("scenario") is None else Scenario.from_dict(manifest["scenario"])
        except (TypeError, ValueError, KeyError) as exc:
            raise ArtifactError(f"{path} holds a rig or scenario this version cannot read: {exc}") from None
        return cls(**arrays, meta=manifest.get("meta", {}), params=params, scenario=scenario)
