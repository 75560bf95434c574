"""Numbers from a Trajectory, per axis (the figures the paper reports for its experiments).

* overshoot_deg: largest excursion beyond the reference, against the direction of each
  reference step (segments between reference changes; the first segment starts at x0),
  before any disturbance;
* settling_time_s: time from the last reference change until the error stays within 2 % of
  that step's size (0.02 * |step|, at least 0.1 deg); None if it never stays there;
* max_offset_deg: largest |y - ref| after the disturbance starts, or, without a disturbance,
  after the response first reaches the 2 % band of each segment;
* iae: integral of |y - ref| dt (rad s);
* rms_error_deg: the root mean square of y - ref over the run;
* steps: per reference step, ``settle_2deg_s`` (time until |y - ref| stays within 2 deg up to the
  next step; None if it never does) and ``overshoot_deg`` (excursion beyond that step);
* late_offset_deg: largest |y - ref| from 5 s after the disturbance starts to the end (None
  without a disturbance);
plus peak |u| (V, relative to V_op), amplifier clip count, constraint violations (samples
outside the MPC state bounds) and controller time per call (median, p99; us).

A law with a reference preview of P seconds (``meta["preview_s"]``) sees a reference change P
seconds before it comes and starts to move toward it on purpose: each segment's settling,
offset and overshoot are judged up to P seconds before its end (the moment the law learns of the
next change; without a preview, the end itself).
"""

from __future__ import annotations

import math

import numpy as np

from heli_twin.weights import X_BOUND

AXES = ("elevation", "pitch", "travel")
BAND = 0.02
MIN_BAND = math.radians(0.1)
STEP_BAND = math.radians(2.0)  #: the tracking band of ``steps`` [rad]
LATE_S = 5.0  #: ``late_offset_deg`` starts this long after the disturbance [s]


def _segments(ref: np.ndarray) -> list[tuple[int, int]]:
    change = np.nonzero(np.abs(np.diff(ref)) > 1e-12)[0] + 1
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change, [len(ref)]])
    return list(zip(starts, ends))


def _judged(r: np.ndarray, dt: float, preview_s: float) -> list[tuple[int, int]]:
    """The segments of ``r``, each cut ``preview_s`` before its end (at least one sample kept)."""
    cut = int(round(preview_s / dt)) if dt > 0 and preview_s > 0 else 0
    return [(s, max(s + 1, e - cut)) for s, e in _segments(r)]


def axis_metrics(t: np.ndarray, y: np.ndarray, r: np.ndarray, disturbance_start: float | None,
                 preview_s: float = 0.0) -> dict:
    """Overshoot, settling and offset of one axis: time ``t`` [s], output ``y`` and reference ``r``
    (rad), the disturbance start [s] or None, the controller's reference preview [s]."""
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.0
    err = y - r
    overshoot = 0.0
    settle: float | None = 0.0  # None: a step that never settles within the run
    offset = 0.0
    k_dist = len(t) if disturbance_start is None else int(np.searchsorted(t, disturbance_start))
    for s, e in _judged(r, dt, preview_s):
        step = r[s] - y[s]
        band = max(BAND * abs(step), MIN_BAND)
        e_os = min(e, k_dist)  # overshoot of the step response, before any disturbance
        if abs(step) > MIN_BAND and e_os > s:
            beyond = (y[s:e_os] - r[s]) * np.sign(step)
            overshoot = max(overshoot, float(beyond.max()))
        outside = np.nonzero(np.abs(err[s:e]) > band)[0]
        if outside.size:
            last = outside[-1]
            settle = float(t[min(s + last + 1, e - 1)] - t[s]) if s + last + 1 < e else None
        else:
            settle = 0.0
        if disturbance_start is None:
            inside = np.nonzero(np.abs(err[s:e]) <= band)[0]
            if inside.size:
                offset = max(offset, float(np.abs(err[s + inside[0]:e]).max()))
    late = None
    if disturbance_start is not None:
        k = int(np.searchsorted(t, disturbance_start))
        offset = float(np.abs(err[k:]).max()) if k < len(t) else 0.0
        k = int(np.searchsorted(t, disturbance_start + LATE_S))
        late = math.degrees(float(np.abs(err[k:]).max())) if k < len(t) else 0.0
    return {"overshoot_deg": math.degrees(max(overshoot, 0.0)),
            "settling_time_s": settle,
            "max_offset_deg": math.degrees(offset),
            "late_offset_deg": late,
            "iae": float(np.abs(err).sum() * dt),
            "rms_error_deg": math.degrees(float(np.sqrt(np.mean(err ** 2)))) if len(err) else 0.0,
            "steps": _steps(t, y, r, k_dist, _judged(r, dt, preview_s))}


def _steps(t: np.ndarray, y: np.ndarray, r: np.ndarray, k_dist: int, segments) -> list[dict]:
    """Per reference change (the first segment from x0 counts when it starts off the reference):
    the 2-degree settling time and the overshoot beyond the step, before any disturbance."""
    out = []
    for s, e in segments:
        step = r[s] - y[s]
        if abs(step) <= STEP_BAND or s >= k_dist:
            continue
        e = min(e, k_dist)
        outside = np.nonzero(np.abs(y[s:e] - r[s]) > STEP_BAND)[0]
        settle = 0.0 if not outside.size else (None if s + outside[-1] + 1 >= e else
                                               float(t[s + outside[-1] + 1] - t[s]))
        beyond = float(((y[s:e] - r[s]) * np.sign(step)).max())
        out.append({"t_s": float(t[s]), "size_deg": math.degrees(float(step)), "settle_2deg_s": settle,
                    "overshoot_deg": math.degrees(max(beyond, 0.0))})
    return out


def _disturbance_start(traj) -> float | None:
    """The scenario's disturbance start (``Trajectory.disturbance_start_s``); for a trajectory
    made by hand without a scenario, the first disturbance event it records."""
    if getattr(traj, "scenario", None) is not None:
        return traj.disturbance_start_s
    starts = [ev["t"] for ev in traj.meta.get("events", []) if ev["event"] in ("ads_start", "push")]
    return min(starts) if starts else None


def compute(traj, bounds=None) -> dict:
    """The metrics of a Trajectory; ``bounds`` the |x| bounds counted as constraint violations
    (default the MPC problems' bounds, heli_twin.weights.X_BOUND) [rad, rad/s]."""
    bounds = X_BOUND if bounds is None else np.asarray(bounds)
    dist = _disturbance_start(traj)
    axes = {}
    for i, name in enumerate(AXES):
        axes[name] = axis_metrics(traj.t, traj.x[:, i], traj.ref[:, i], dist,
                                  float(traj.meta.get("preview_s", 0.0)))
    ct = traj.ctrl_time_ns / 1e3
    viol = int(np.sum(np.any(np.abs(traj.x) > bounds[None, :] + 1e-9, axis=1)))
    meta = traj.meta
    return {
        "scenario": meta.get("scenario"), "controller": meta.get("controller"),
        "plant": meta.get("plant"), "profile": meta.get("profile"),
        "axes": axes,
        "u_peak_abs_V": float(np.abs(traj.u).max()) if len(traj.u) else 0.0,
        "clip_count": int(meta.get("clip_count", 0)),
        "constraint_violations": viol,
        "controller_time_us": {"median": float(np.median(ct)) if ct.size else 0.0,
                               "p99": float(np.percentile(ct, 99)) if ct.size else 0.0,
                               "max": float(ct.max()) if ct.size else 0.0,
                               "first": float(ct[0]) if ct.size else 0.0},
        "sim_time_s": float(meta.get("sim_time_s", 0.0)),
        "wall_time_s": float(meta.get("wall_time_s", 0.0)),
        "outside_count": int(meta.get("outside_count", 0)),
    }
