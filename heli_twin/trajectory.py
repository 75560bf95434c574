"""Trajectory: what a closed-loop run recorded, saved as npz + JSON manifest."""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from controllers.errors import ArtifactError

SCHEMA = "heli-twin.trajectory/1"
ARRAYS = ("t", "x", "ref", "u", "volts", "ads", "ctrl_time_ns")


@dataclass
class Trajectory:
    """Samples at the sensor rate: time t (s), true state x (rad, rad/s), reference ref (rad),
    control u = [U_f, U_b] relative to V_op and motor voltages volts (V), ADS offset (m),
    and the wall time of each controller call (ns)."""

    t: np.ndarray
    x: np.ndarray
    ref: np.ndarray
    u: np.ndarray
    volts: np.ndarray
    ads: np.ndarray
    ctrl_time_ns: np.ndarray
    meta: dict = field(default_factory=dict)  #: scenario, controller, plant, profile, counts, events

    def metrics(self, bounds=None) -> dict:
        from heli_twin.metrics import compute

        return compute(self, bounds)

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        manifest = {"schema": SCHEMA, "meta": self.meta}
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            np.savez_compressed(path, manifest=np.array(json.dumps(manifest, default=float)),
                                **{k: getattr(self, k) for k in ARRAYS})
        except OSError as exc:
            raise ArtifactError(f"cannot write the trajectory to {path}: {exc.strerror}") from None
        return path

    @classmethod
    def load(cls, path: str | Path) -> Trajectory:
        try:
            with np.load(path, allow_pickle=False) as z:
                manifest = json.loads(str(z["manifest"]))
                arrays = {k: z[k] for k in ARRAYS}
        except FileNotFoundError:
            raise ArtifactError(f"no trajectory at {path}") from None
        except (OSError, ValueError, KeyError, zipfile.BadZipFile, json.JSONDecodeError) as exc:
            raise ArtifactError(f"{path} is not a readable trajectory ({exc})") from None
        if manifest.get("schema") != SCHEMA:
            raise ArtifactError(f"{path} has schema {manifest.get('schema')!r}, expected {SCHEMA!r}")
        n = len(arrays["t"])
        if any(len(arrays[k]) != n for k in ("x", "ref", "u", "volts", "ads")):
            raise ArtifactError(f"{path} is corrupted: arrays of different lengths")
        return cls(**arrays, meta=manifest.get("meta", {}))
