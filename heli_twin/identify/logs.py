"""Logs of the rig: applied motor voltages and encoder angles at the sample rate.

A :class:`RigLog` is what :mod:`heli_twin.identify.fit` reads.  It comes from

* CSV: a header naming each column with its unit in brackets, ``t [s], V_f [V], V_b [V],
  eps [rad], p [rad], lambda [rad]`` (angles in ``rad`` or ``deg``; the names ``elevation``,
  ``pitch``, ``travel`` are accepted too, extra columns are ignored);
* NPZ: arrays ``t``, ``V_f``, ``V_b`` and the angles ``eps``, ``p``, ``lambda`` (rad) or
  ``eps_deg``, ``p_deg``, ``lambda_deg``;
* MATLAB v5 ``.mat`` as QUARC's "To File" block writes it: one matrix whose first row is time
  and whose other rows are the signals, in the order ``columns`` gives (default
  ``V_f,V_b,eps,p,lambda``), angles in ``angle_unit``.

:func:`check` refuses a log that cannot be identified from, with one :class:`DataError`
that says what is wrong: a missing channel, non-increasing time, a sample rate that is not
the rig's, NaN/inf rows (their count and times; never dropped silently), angles that look
like degrees where radians were declared, a log shorter than :data:`MIN_DURATION_S`.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from controllers.errors import DataError

CHANNELS = ("V_f", "V_b", "eps", "p", "lambda")  #: the signals a log must have
ANGLES = ("eps", "p", "lambda")
ALIASES = {"elevation": "eps", "epsilon": "eps", "pitch": "p", "travel": "lambda", "lam": "lambda",
           "time": "t", "vf": "V_f", "vb": "V_b", "v_f": "V_f", "v_b": "V_b"}
UNITS = {"t": ("s",), "V_f": ("V",), "V_b": ("V",), "eps": ("rad", "deg"), "p": ("rad", "deg"),
         "lambda": ("rad", "deg")}
MIN_DURATION_S = 20.0  #: the shortest log identified from [s]
RATE_TOLERANCE = 0.01  #: relative deviation of the median sample period from the rig's
#: |elevation| or |pitch| above this in a log declared in radians means degrees [rad] (the rig's
#: stops are within 90 deg)
DEGREES_HINT_RAD = math.pi / 2 + 0.2


@dataclass
class RigLog:
    """One log: times t [s] (n), applied voltages volts (n x 2) [V], angles (n x 3) [rad] in the
    order eps, p, lambda."""

    t: np.ndarray
    volts: np.ndarray
    angles: np.ndarray
    source: str = ""
    meta: dict = field(default_factory=dict)

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0]) if len(self.t) > 1 else 0.0

    def window(self, start: int, stop: int) -> RigLog:
        """Samples start .. stop-1 as a log of their own."""
        return RigLog(self.t[start:stop], self.volts[start:stop], self.angles[start:stop], self.source,
                      dict(self.meta))


def _canonical(name: str) -> str:
    key = name.strip()
    return ALIASES.get(key.lower(), key)


def _header(cells: list[str], path: Path) -> list[tuple[str, str | None]]:
    out = []
    for cell in cells:
        m = re.fullmatch(r"\s*([^\[\]]+?)\s*(?:\[\s*([^\]]*?)\s*\])?\s*", cell)
        if not m:
            raise DataError(f"{path}: header cell {cell!r} is not NAME [UNIT]")
        out.append((_canonical(m.group(1)), m.group(2)))
    return out


def read_csv(path: Path) -> RigLog:
    """A log from a CSV file with a NAME [UNIT] header."""
    try:
        with open(path, encoding="utf-8") as fh:
            first = fh.readline()
    except OSError as exc:
        raise DataError(f"cannot read the log {path}: {exc.strerror or exc}") from None
    head = _header(first.strip().split(","), path)
    try:
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except ValueError as exc:
        raise DataError(f"{path}: a row is not {len(head)} numbers ({exc})") from None
    if data.shape[1] != len(head):
        raise DataError(f"{path}: the header names {len(head)} columns, the rows have {data.shape[1]}")
    columns, units = {}, {}
    for j, (name, unit) in enumerate(head):
        columns[name] = data[:, j]
        units[name] = unit
    return _assemble(columns, units, str(path))


def read_npz(path: Path) -> RigLog:
    """A log from an NPZ file (arrays named as the module says)."""
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: np.asarray(z[k], dtype=float).reshape(-1) for k in z.files}
    except (OSError, ValueError) as exc:
        raise DataError(f"cannot read the log {path}: {exc}") from None
    columns, units = {}, {}
    for key, arr in arrays.items():
        base, unit = (key[:-4], "deg") if key.endswith("_deg") else (key, None)
        name = _canonical(base)
        columns[name] = arr
        units[name] = unit if unit else ("rad" if name in ANGLES else None)
    return _assemble(columns, units, str(path))


def read_mat(path: Path, columns: tuple[str, ...] = CHANNELS, angle_unit: str = "rad") -> RigLog:
    """A log from a MATLAB v5 file as QUARC's "To File" block writes it (time in the first row)."""
    from scipy.io import loadmat

    try:
        content = loadmat(str(path))
    except (OSError, ValueError, NotImplementedError) as exc:
        raise DataError(f"cannot read the log {path} as MATLAB v5: {exc}") from None
    mats = [(k, v) for k, v in content.items() if not k.startswith("__") and getattr(v, "ndim", 0) == 2]
    if not mats:
        raise DataError(f"{path}: no matrix in the file (QUARC's To File writes one, time in its first row)")
    key, mat = mats[0]
    mat = np.asarray(mat, dtype=float)
    names = [_canonical(c) for c in columns]
    if mat.shape[0] != len(names) + 1:
        raise DataError(f"{path}: matrix {key!r} has {mat.shape[0]} rows; --columns names {len(names)} "
                        f"signals after the time row ({','.join(columns)}): give the order of its rows")
    cols = {"t": mat[0]}
    units: dict[str, str | None] = {"t": "s"}
    for name, row in zip(names, mat[1:]):
        cols[name] = row
        units[name] = angle_unit if name in ANGLES else "V"
    return _assemble(cols, units, str(path))


def read_log(path, *, columns: tuple[str, ...] | None = None, angle_unit: str = "rad") -> RigLog:
    """The log at ``path`` (CSV, NPZ or MAT by its suffix); ``columns`` and ``angle_unit`` are for
    MAT files (whose rows carry no names)."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"no log at {path}")
    suffix = path.suffix.lower()
    if suffix == ".csv":
        return read_csv(path)
    if suffix == ".npz":
        return read_npz(path)
    if suffix == ".mat":
        if angle_unit not in ("rad", "deg"):
            raise DataError(f"the angle unit must be rad or deg, got {angle_unit!r}")
        return read_mat(path, tuple(columns or CHANNELS), angle_unit)
    raise DataError(f"{path}: a log must be .csv, .npz or .mat, got {suffix or 'no suffix'!r}")


def _assemble(columns: dict, units: dict, source: str) -> RigLog:
    missing = [c for c in ("t", *CHANNELS) if c not in columns]
    if missing:
        raise DataError(f"{source}: the log has no {', '.join(missing)} channel (it has "
                        f"{', '.join(columns) or 'none'}); name them t, V_f, V_b, eps, p, lambda")
    for name in ("t", *CHANNELS):
        unit = units.get(name)
        if unit is not None and unit not in UNITS[name]:
            raise DataError(f"{source}: channel {name} is in {unit!r}; it must be in "
                            f"{' or '.join(UNITS[name])}")
    n = len(columns["t"])
    if any(len(columns[c]) != n for c in CHANNELS):
        raise DataError(f"{source}: the channels have different lengths")
    angles = np.column_stack([columns[a] for a in ANGLES]).astype(float)
    declared = {a: (units.get(a) or "rad") for a in ANGLES}
    for j, a in enumerate(ANGLES):
        if declared[a] == "deg":
            angles[:, j] = np.radians(angles[:, j])
    log = RigLog(np.asarray(columns["t"], dtype=float), np.column_stack([columns["V_f"], columns["V_b"]]),
                 angles, source, {"angle_units": declared})
    _finite(log)
    _radians(log, declared)
    return log


def _finite(log: RigLog) -> None:
    bad = ~np.isfinite(np.column_stack([log.t, log.volts, log.angles])).all(axis=1)
    if bad.any():
        rows = np.flatnonzero(bad)
        times = ", ".join(f"{log.t[r]:.3f}" if np.isfinite(log.t[r]) else f"row {r + 2}"
                          for r in rows[:5])
        more = f" and {len(rows) - 5} more" if len(rows) > 5 else ""
        raise DataError(f"{log.source}: {len(rows)} rows hold NaN or inf (at t = {times}{more} s); "
                        "repair or cut them out of the log (they are never dropped silently)")


def _radians(log: RigLog, declared: dict) -> None:
    for j, a in enumerate(ANGLES[:2]):
        if declared[a] == "rad":
            peak = float(np.max(np.abs(log.angles[:, j]))) if len(log.t) else 0.0
            if peak > DEGREES_HINT_RAD:
                raise DataError(f"{log.source}: {a} reaches {peak:.1f} rad, beyond the rig's stops: it looks "
                                "like degrees declared as radians; write [deg] in its header (or "
                                "--angle-unit deg)")


def check(log: RigLog, sample_period_s: float) -> None:
    """Refuse a log that cannot be identified from on a rig sampled every ``sample_period_s`` [s]."""
    t = log.t
    if len(t) < 2:
        raise DataError(f"{log.source}: the log has {len(t)} samples")
    steps = np.diff(t)
    if not np.all(steps > 0):
        k = int(np.flatnonzero(steps <= 0)[0])
        raise DataError(f"{log.source}: time does not increase at row {k + 3} (t = {t[k]:.6g} then "
                        f"{t[k + 1]:.6g} s)")
    period = float(sample_period_s)
    median = float(np.median(steps))
    if abs(median - period) > RATE_TOLERANCE * period:
        raise DataError(f"{log.source}: samples every {median * 1e3:.4g} ms ({1 / median:.4g} Hz); "
                        f"the rig samples at {1 / period:g} Hz: resample the log or give the rig's "
                        "own rate")
    gaps = np.flatnonzero(np.abs(steps - period) > 0.5 * period)
    if len(gaps):
        raise DataError(f"{log.source}: {len(gaps)} gaps or jumps in time (the first after "
                        f"t = {t[gaps[0]]:.4f} s, "
                        f"{steps[gaps[0]] * 1e3:.3g} ms): the log must be sampled evenly")
    if log.duration_s < MIN_DURATION_S - 1e-9:
        raise DataError(f"{log.source}: the log lasts {log.duration_s:.1f} s; identification needs at least "
                        f"{MIN_DURATION_S:g} s")


def write_csv(log: RigLog, path, *, degrees: bool = False) -> Path:
    """Write ``log`` as the CSV :func:`read_csv` reads (angles in rad, or deg)."""
    path = Path(path)
    unit = "deg" if degrees else "rad"
    ang = np.degrees(log.angles) if degrees else log.angles
    head = f"t [s],V_f [V],V_b [V],eps [{unit}],p [{unit}],lambda [{unit}]"
    np.savetxt(path, np.column_stack([log.t, log.volts, ang]), delimiter=",", header=head, comments="",
               fmt="%.10g")
    return path
