"""What every campaign shares: the row skeleton, the closed-loop figures of one run, the verdict."""

from __future__ import annotations

import math
import time
import traceback

import numpy as np

from controllers.errors import InvalidInputError

#: columns every campaign's rows start with
KEY_COLUMNS = ["case", "row", "rows_in_case", "seed", "scenario", "controller", "status", "error"]
#: the closed-loop figures of one run (degrees, seconds, volts; ``_us``/``_wall_s``: timings)
RUN_COLUMNS = ["passed", "settled", "in_bounds", "volts_ok",
               "eps_overshoot_deg", "eps_settling_s", "eps_late_offset_deg", "eps_iae_deg_s",
               "eps_final_err_deg", "lam_overshoot_deg", "lam_settling_s", "lam_iae_deg_s",
               "lam_final_err_deg", "p_max_abs_deg", "u_peak_V", "clip_count", "constraint_violations",
               "outside_count", "ctrl_median_us", "loop_wall_s"]
FINAL_WINDOW_S = 2.0  #: the verdict's "settled" looks at the last 2 s of a run
SETTLED_EPS_DEG, SETTLED_LAM_DEG = 2.0, 3.0  #: ... where |eps - ref| and |lambda - ref| stay within
EPS_BOUND_DEG = 27.75  #: |eps| bound of the verdict (the MPC's 27.5 deg, the table's contact slack)
PITCH_BOUND_DEG = 60.0  #: |p| bound of the verdict (the MPC's), and 0.5 deg inside the rig's stops


def checked_rig(rig: dict | None) -> dict | None:
    """A campaign's nominal rig as plain data (``HeliParams.to_dict``), checked now; None: the profile's."""
    if rig is None:
        return None
    from heli_twin.params import HeliParams

    return HeliParams.from_dict(dict(rig)).to_dict()


def nominal_rig(options: dict):
    """The nominal HeliParams of a campaign: its ``rig`` (from ``--params``) or its profile."""
    from heli_twin.params import HeliParams

    if options.get("rig") is not None:
        return HeliParams.from_dict(options["rig"])
    return HeliParams.profile(options["profile"])


def positive_int(value, what: str) -> int:
    """``value`` as an int, or InvalidInputError naming ``what`` unless it is a whole number > 0."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
        raise InvalidInputError(f"{what} must be a whole number > 0, got {value!r}")
    return int(value)


def run_figures(traj, params) -> dict:
    """The RUN_COLUMNS of one trajectory on a rig with ``params``; the verdict: it settles (last
    2 s within 2 deg in eps and 3 deg in lambda of the reference), stays in the bounds (|eps| and
    |p| within the MPC's angle bounds and 0.5 deg inside the pitch stops) and never asks the
    amplifier for more than +-24 V (no clipping)."""
    m = traj.metrics()
    e, lam = m["axes"]["elevation"], m["axes"]["travel"]
    final = traj.t >= traj.t[-1] - FINAL_WINDOW_S + 1e-9
    err = np.degrees(np.abs(traj.x[:, :3] - traj.ref[:, :3]))
    eps_final, lam_final = float(err[final, 0].max()), float(err[final, 2].max())
    p_max = float(np.degrees(np.abs(traj.x[:, 1]).max()))
    e_max = float(np.degrees(np.abs(traj.x[:, 0]).max()))
    p_bound = PITCH_BOUND_DEG
    if params.pitch_limit_rad is not None:
        p_bound = min(p_bound, math.degrees(params.pitch_limit_rad) - 0.5)
    settled = eps_final <= SETTLED_EPS_DEG and lam_final <= SETTLED_LAM_DEG
    in_bounds = e_max <= EPS_BOUND_DEG and p_max <= p_bound
    volts_ok = m["clip_count"] == 0
    return {"passed": bool(settled and in_bounds and volts_ok), "settled": bool(settled),
            "in_bounds": bool(in_bounds), "volts_ok": bool(volts_ok),
            "eps_overshoot_deg": e["overshoot_deg"], "eps_settling_s": e["settling_time_s"],
            "eps_late_offset_deg": e["late_offset_deg"], "eps_iae_deg_s": math.degrees(e["iae"]),
            "eps_final_err_deg": eps_final, "lam_overshoot_deg": lam["overshoot_deg"],
            "lam_settling_s": lam["settling_time_s"], "lam_iae_deg_s": math.degrees(lam["iae"]),
            "lam_final_err_deg": lam_final, "p_max_abs_deg": p_max, "u_peak_V": m["u_peak_abs_V"],
            "clip_count": m["clip_count"], "constraint_violations": m["constraint_violations"],
            "outside_count": m["outside_count"], "ctrl_median_us": m["controller_time_us"]["median"],
            "loop_wall_s": m["wall_time_s"]}


def error_text(exc: BaseException) -> str:
    """One line: the exception and where it was raised (the last frame)."""
    tb = traceback.extract_tb(exc.__traceback__)
    where = f" at {tb[-1].filename.rsplit('/', 1)[-1]}:{tb[-1].lineno}" if tb else ""
    return f"{type(exc).__name__}: {exc}{where}".replace("\n", " ")[:500]


def timed(fn, *args, **kwargs):
    """(result, wall seconds) of ``fn(*args, **kwargs)``."""
    t0 = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - t0


def pass_rates(rows: list[dict], by: str = "controller") -> dict:
    """{value of ``by``: {"runs", "passed", "errors", "pass_rate"}} over ``rows`` (rows of an
    invalid plant, one no rig could be, are left out)."""
    out: dict = {}
    for r in rows:
        if r.get("status") == "invalid_plant":
            continue
        d = out.setdefault(r[by], {"runs": 0, "passed": 0, "errors": 0, "settled": 0, "in_bounds": 0,
                                   "volts_ok": 0})
        d["runs"] += 1
        d["errors"] += r.get("status") != "ok"
        for k in ("passed", "settled", "in_bounds", "volts_ok"):
            d[k] += bool(r.get(k))
    for d in out.values():
        d["pass_rate"] = d["passed"] / d["runs"] if d["runs"] else 0.0
    return out
