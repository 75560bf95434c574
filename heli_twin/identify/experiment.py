"""The identification experiment (``heli-twin excite``): what the rig runs, and its rehearsal.

A closed-loop experiment a real rig survives: the project's LQR with integral action
(:data:`heli_twin.baselines.LQR_Q`, at the 500 Hz sample rate, designed on the nominal rig)
lifts the arm off the table and holds it near hover, while designed perturbations excite
what the fit needs:

* multisines on the elevation and travel references (elevation's gravity torque and damping,
  travel's coupling and damping);
* random binary sequences on the collective and the differential voltage, added to the LQR's
  output (the thrust constant through both gains, the lag through their edges, pitch), each
  dropped while it would push the measured pitch or elevation past its guard (:func:`guard`).

The schedule is data (:meth:`Experiment.schedule`), written as a CSV at the sample rate
beside a standalone Python step that applies it (``excite_step.py``: the gains, the rate
filter and the schedule; no import of this package), and :func:`rehearse` runs it on the twin
with the rig's sensors and checks the safety bounds (:data:`SAFE`), writing the log in the
format of :mod:`heli_twin.identify.logs`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from controllers.errors import InvalidInputError
from heli_twin.identify.logs import RigLog
from heli_twin.params import HeliParams

DEG = math.pi / 180.0
#: the bounds a rehearsal must keep (|eps|, |p| [rad], |V| [V]); the table is the elevation stop
SAFE = {"eps_rad": 20 * DEG, "p_rad": 25 * DEG, "volts": 24.0}
GUARD_P_RAD = 12 * DEG  #: beyond this pitch the differential perturbation stops pushing further
GUARD_EPS_RAD = 12 * DEG  #: beyond this elevation the collective perturbation stops pushing further
#: the T_g ratios (rig over design) the experiment's gains are designed for, a third of an octave apart
TRIM_RATIOS = tuple(2.0 ** (k / 3.0) for k in range(-7, 6))
TRIM_WINDOW_S = 1.0  #: the lift-off's last stretch whose mean voltage gives the trim [s]


@dataclass(frozen=True)
class Experiment:
    """The perturbations of the identification experiment (times in s, angles in rad, volts in V)."""

    duration_s: float = 90.0  #: excitation after the lift-off [s]
    lift_s: float = 6.0  #: lift-off: the elevation reference ramps from rest to 0, then holds [s]
    eps_amp_rad: float = 10 * DEG  #: peak of the elevation reference multisine
    eps_band_hz: tuple[float, float] = (0.04, 0.6)
    travel_amp_rad: float = 15 * DEG  #: peak of the travel reference multisine
    travel_band_hz: tuple[float, float] = (0.02, 0.06)
    collective_V: float = 1.5  #: amplitude of the collective random binary sequence
    differential_V: float = 0.8  #: amplitude of the differential random binary sequence
    hold_s: tuple[float, float] = (0.05, 1.0)  #: shortest and longest hold of a binary level
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("duration_s", "lift_s", "eps_amp_rad", "travel_amp_rad", "collective_V",
                     "differential_V"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise InvalidInputError(f"Experiment.{name} must be a finite number >= 0, got {v!r}")
        if self.duration_s < 20:
            raise InvalidInputError(f"Experiment.duration_s must be at least 20 s, got {self.duration_s}")
        lo, hi = self.hold_s
        if not 0 < lo <= hi:
            raise InvalidInputError(f"Experiment.hold_s must be 0 < shortest <= longest, got {self.hold_s}")

    @property
    def total_s(self) -> float:
        return self.lift_s + self.duration_s

    def schedule(self, params: HeliParams) -> dict[str, np.ndarray]:
        """The references and voltage perturbations at every sample: t [s], eps_ref, lambda_ref [rad],
        dV_f, dV_b [V] (0 during the lift-off)."""
        ts = params.sample_period_s
        n = int(round(self.total_s / ts))
        t = np.arange(n) * ts
        rng = np.random.default_rng(self.seed)
        active = t >= self.lift_s
        tau = np.clip(t - self.lift_s, 0.0, None)
        ramp = np.clip(t / max(0.5 * self.lift_s, ts), 0.0, 1.0)
        lift = params.elevation_min_rad * (1.0 - (3 * ramp ** 2 - 2 * ramp ** 3))
        fade = np.clip(tau / 2.0, 0.0, 1.0)  # perturbations fade in over 2 s
        eps = lift + fade * _multisine(tau, self.eps_amp_rad, self.eps_band_hz, self.duration_s, rng)
        lam = fade * _multisine(tau, self.travel_amp_rad, self.travel_band_hz, self.duration_s, rng)
        coll = _binary(n, ts, self.hold_s, rng) * self.collective_V * fade * active
        diff = _binary(n, ts, self.hold_s, rng) * self.differential_V * fade * active
        return {"t": t, "eps_ref": eps, "lambda_ref": lam, "dV_f": coll + diff, "dV_b": coll - diff}


def _multisine(tau: np.ndarray, peak: float, band: tuple[float, float], period_s: float, rng) -> np.ndarray:
    """A sum of sines at the harmonics of 1/period_s inside ``band`` [Hz], random phases, scaled to
    ``peak``."""
    if peak == 0:
        return np.zeros_like(tau)
    f0 = 1.0 / period_s
    ks = np.arange(max(1, math.ceil(band[0] / f0)), math.floor(band[1] / f0) + 1)
    phases = rng.uniform(0, 2 * math.pi, len(ks))
    amps = 1.0 / np.sqrt(ks)  # more motion at the low frequencies, the rates bounded at the high
    sig = (amps[None, :] * np.sin(2 * math.pi * f0 * tau[:, None] * ks[None, :] + phases)).sum(axis=1)
    return peak * sig / np.max(np.abs(sig))


def _binary(n: int, ts: float, hold: tuple[float, float], rng) -> np.ndarray:
    """A random binary sequence of +-1 with holds drawn uniformly in ``hold`` [s]."""
    out = np.empty(n)
    k, level = 0, 1.0
    while k < n:
        steps = max(1, int(round(rng.uniform(*hold) / ts)))
        out[k:k + steps] = level
        level = -level if rng.random() < 0.7 else level
        k += steps
    return out


class ExcitationController:
    """The LQR with integral action of the rig's design model plus the schedule's voltages, its
    gains trimmed to the rig at the end of the lift-off (:func:`trim_ratio`)."""

    def __init__(self, experiment: Experiment, design: HeliParams) -> None:
        from controllers.lqr import LQRI
        from heli_twin.baselines import LQR_Q, LQR_R
        from heli_twin.linear import continuous

        self.plan = experiment.schedule(design)
        self.ts = design.sample_period_s
        ref = self.plan
        n = len(ref["t"])

        def reference(t: float) -> np.ndarray:
            k = min(int(round(t / self.ts)), n - 1)
            return np.array([ref["eps_ref"][k], 0.0, self.scale * ref["lambda_ref"][k]])

        def lqr(ratio: float) -> LQRI:  # the design's LQR on a rig of ratio x its T_g
            a_c, b_c, _ = continuous(design.with_gravity_torque(ratio * design.t_g))
            return LQRI(a_c, b_c, LQR_Q, LQR_R, integrate=(0, 2), dt=self.ts, reference=reference,
                        ref_index=(0, 1, 2))

        self.gains = [lqr(ratio).K for ratio in TRIM_RATIOS]  #: the LQR gains per ratio of TRIM_RATIOS
        self.lqr = lqr(1.0)
        self.trim_k = int(round(experiment.lift_s / self.ts))
        self.trim_from = max(self.trim_k - design.samples_per_period(TRIM_WINDOW_S, "TRIM_WINDOW_S"), 0)
        self.period_s = self.ts
        self.v_op = design.v_op
        self.input_map = None
        self.reset()

    def reset(self) -> None:
        self.lqr.reset()
        self.lqr.K = self.gains[TRIM_RATIOS.index(1.0)]
        self.scale = 1.0
        self.trim: float | None = None  #: the trim's T_g ratio, once taken
        self._collective: list[float] = []

    def __call__(self, y, t: float = 0.0):
        k = min(int(round(t / self.ts)), len(self.plan["t"]) - 1)
        if self.trim is None and k >= self.trim_k:
            self.trim = trim_ratio(float(np.mean(self._collective)) if self._collective else 0.0, self.v_op)
            self.lqr.retune(self.gains[TRIM_RATIOS.index(self.trim)], y, t)
            self.scale = min(1.0, self.trim)
        u = self.lqr(y, t)
        if self.trim is None and k >= self.trim_from:
            self._collective.append(0.5 * (u[0] + u[1]))
        d_f, d_b = guard(y[0], y[1], self.plan["dV_f"][k], self.plan["dV_b"][k])
        return (u[0] + self.scale * d_f, u[1] + self.scale * d_b)


def trim_ratio(collective_V: float, v_op: float) -> float:
    """The design's T_g ratio (one of :data:`TRIM_RATIOS`) nearest the rig's, from the LQR's mean
    collective correction [V] over the lift-off's last :data:`TRIM_WINDOW_S` at hover: the rig's
    hover voltage over the design's is its T_g over the design's (with the design's K_f).  The
    experiment's gains are the LQR of that T_g: the travel loop's gain is T_g / J_lambda, so a rig
    of 2.5x the design's T_g under the design's gains swings its pitch to the stops.  Below 1 the
    travel reference and the voltage perturbations are scaled by the ratio: the pitch a travel
    swing needs grows as 1 / T_g, and a light rig's loop, hovering at a few volts, swings its pitch
    and elevation against each other under the full perturbations (a rig of 0.4x to 25.5 deg)."""
    r = max((v_op + collective_V) / v_op, TRIM_RATIOS[0])
    return min(TRIM_RATIOS, key=lambda c: abs(math.log(c / r)))


def guard(eps_rad: float, p_rad: float, dv_f: float, dv_b: float) -> tuple[float, float]:
    """The schedule's perturbation at measured (eps, p), less what would push the rig past the
    guards: the differential part is dropped while it pushes |p| beyond :data:`GUARD_P_RAD`, the
    collective part while it pushes |eps| beyond :data:`GUARD_EPS_RAD` (the log records the voltages
    applied, so the fit sees what the rig got)."""
    coll, diff = 0.5 * (dv_f + dv_b), 0.5 * (dv_f - dv_b)
    if abs(p_rad) > GUARD_P_RAD and diff * p_rad > 0:
        diff = 0.0
    if abs(eps_rad) > GUARD_EPS_RAD and coll * eps_rad > 0:
        coll = 0.0
    return coll + diff, coll - diff


@dataclass
class Rehearsal:
    """A run of the experiment on a twin: the log the rig's sensors give, and the peaks it reached."""

    log: RigLog
    peaks: dict  #: |eps|, |p| [deg], max |V| [V], lowest elevation [deg], amplifier clips
    safe: bool
    states: np.ndarray  #: the true states (n x 6), for tests


def rehearse(experiment: Experiment, rig: HeliParams, design: HeliParams | None = None) -> Rehearsal:
    """Run ``experiment`` on the twin of ``rig`` with its sensors, the LQR designed on ``design``
    (default the rig itself), from rest on the table."""
    from heli_twin import loop
    from heli_twin.scenarios import Scenario
    from heli_twin.sensors import Sensors

    design = design or rig
    ctrl = ExcitationController(experiment, design)
    scenario = Scenario("excite", experiment.total_s, (rig.elevation_min_rad, 0.0, 0.0, 0.0, 0.0, 0.0),
                        description="identification experiment")
    traj = loop.run(scenario, ctrl, plant="twin", profile=rig, controller_name="lqr+excitation")
    angles = Sensors(rig).angles_many(traj.x)  # what the loop's sensors read, sample by sample
    air = traj.t >= experiment.lift_s
    x = traj.x[air]
    peaks = {"eps_deg": float(np.degrees(np.max(np.abs(x[:, 0])))),
             "p_deg": float(np.degrees(np.max(np.abs(x[:, 1])))),
             "volts": float(np.max(np.abs(traj.volts))),
             "eps_min_deg": float(np.degrees(np.min(x[:, 0]))),
             "clips": int(traj.meta["clip_count"])}
    safe = (peaks["eps_deg"] <= math.degrees(SAFE["eps_rad"])
            and peaks["p_deg"] <= math.degrees(SAFE["p_rad"])
            and peaks["volts"] <= SAFE["volts"] and peaks["clips"] == 0)
    log = RigLog(traj.t.copy(), traj.volts.copy(), angles, "simulated",
                 {"experiment": experiment.seed, "trim": ctrl.trim})
    return Rehearsal(log, peaks, safe, traj.x)


def write_schedule(experiment: Experiment, design: HeliParams, folder: Path) -> tuple[Path, Path]:
    """The schedule as ``schedule.csv`` and the step that applies it as ``excite_step.py``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    ctrl = ExcitationController(experiment, design)
    plan = ctrl.plan
    sched = folder / "schedule.csv"
    np.savetxt(sched, np.column_stack([plan[k] for k in ("t", "eps_ref", "lambda_ref", "dV_f", "dV_b")]),
               delimiter=",", header="t [s],eps_ref [rad],lambda_ref [rad],dV_f [V],dV_b [V]", comments="",
               fmt="%.10g")
    from heli_twin.sensors import DerivativeFilter

    a_f, b_f = DerivativeFilter(design.deriv_cutoff_hz, design.deriv_zeta, design.sample_period_s).matrices
    step = folder / "excite_step.py"
    step.write_text(_STEP.format(k=np.array2string(np.array(ctrl.gains), separator=", ", precision=17,
                                                   max_line_width=100),
                                 ratios=repr(TRIM_RATIOS), trim_k=ctrl.trim_k, trim_from=ctrl.trim_from,
                                 v_op=repr(design.v_op), ts=repr(design.sample_period_s),
                                 a_f=np.array2string(a_f, separator=", ", precision=17),
                                 b_f=np.array2string(b_f, separator=", ", precision=17),
                                 limit=repr(ctrl.lqr.integral_limit), v_max=repr(design.v_max),
                                 guard_p=repr(GUARD_P_RAD), guard_eps=repr(GUARD_EPS_RAD)))
    return sched, step


_STEP = '''"""The identification experiment's controller step, written by `heli-twin excite`.

Call step(k, angles_rad) at every 500 Hz sample k (0 at the start of the experiment) with the
encoder angles [eps, p, lambda] in rad; it returns the motor voltages (V_f, V_b) [V] to apply and
log.  The LQR with integral action, the rate filter and schedule.csv beside this file: nothing
else.  At the end of the lift-off the gains are trimmed to the rig: the mean collective voltage
of the last second of the lift-off over V_OP is the rig's gravity torque over the design's, and
the gains designed for the nearest ratio of RATIOS take over without a bump (the travel
reference and the voltage perturbations scaled by that ratio below 1).  Log t, V_f, V_b (the
voltages applied), eps, p, lambda for `heli-twin identify`.
"""
import csv
import math
import os

import numpy as np

K_TABLE = np.array({k})  # the gains per ratio of RATIOS
RATIOS = {ratios}  # T_g of the rig over the design's, one gain each
TRIM_K = {trim_k}  # the sample of the trim (end of the lift-off)
TRIM_FROM = {trim_from}  # the first sample of the collective averaged for it
V_OP = {v_op}  # quiescent voltage of the design model [V]
TS = {ts}  # sample period [s]
A_F = np.array({a_f})  # rate filter z <- A_F z + B_F y per angle
B_F = np.array({b_f})
INTEGRAL_LIMIT = {limit}
V_MAX = {v_max}
GUARD_P = {guard_p}  # [rad]
GUARD_EPS = {guard_eps}  # [rad]

with open(os.path.join(os.path.dirname(os.path.abspath(__file__)), "schedule.csv")) as fh:
    _rows = np.array([[float(v) for v in r] for r in list(csv.reader(fh))[1:]])
_z = None
_xi = np.zeros(2)
K = K_TABLE[RATIOS.index(1.0)]
TRIM = None  # the ratio taken at the trim
_scale = 1.0
_collective = []


def _retune(k_new, err):
    global K, _xi
    u_old = -K @ np.concatenate([err, _xi])
    _xi = np.clip(np.linalg.lstsq(k_new[:, 6:], -u_old - k_new[:, :6] @ err, rcond=None)[0],
                  -INTEGRAL_LIMIT, INTEGRAL_LIMIT)
    K = k_new


def step(k, angles_rad):
    global _z, _xi, TRIM, _scale
    y = np.asarray(angles_rad, dtype=float)
    if _z is None:
        _z = np.vstack([y, np.zeros(3)])
    _z = A_F @ _z + np.outer(B_F, y)
    row = _rows[min(k, len(_rows) - 1)]
    coll, diff = 0.5 * (row[3] + row[4]), 0.5 * (row[3] - row[4])
    if abs(y[1]) > GUARD_P and diff * y[1] > 0:  # the guards: no perturbation pushes past them
        diff = 0.0
    if abs(y[0]) > GUARD_EPS and coll * y[0] > 0:
        coll = 0.0
    ref = np.array([row[1], 0.0, _scale * row[2], 0.0, 0.0, 0.0])
    if TRIM is None and k >= TRIM_K:
        r = max((V_OP + (float(np.mean(_collective)) if _collective else 0.0)) / V_OP, RATIOS[0])
        TRIM = min(RATIOS, key=lambda c: abs(math.log(c / r)))
        _retune(K_TABLE[RATIOS.index(TRIM)], np.concatenate([y, _z[1]]) - ref)
        _scale = min(1.0, TRIM)
        ref[2] = _scale * row[2]
    err = np.concatenate([y, _z[1]]) - ref
    u = -K @ np.concatenate([err, _xi])
    _xi = np.clip(_xi + err[[0, 2]] * TS, -INTEGRAL_LIMIT, INTEGRAL_LIMIT)
    if TRIM is None and k >= TRIM_FROM:
        _collective.append(0.5 * (u[0] + u[1]))
    v = np.clip(V_OP + u + _scale * np.array([coll + diff, coll - diff]), -V_MAX, V_MAX)
    return float(v[0]), float(v[1])
'''
