"""The helicopter's MPC problems (paper section 3.3) and their offset-free versions, as MPC specs.

Regulation (3.3.1): |u| <= 24 V, |x| <= [27.5 deg, 60 deg, 360 deg, 45 deg/s x 3],
Q = diag(100, 1, 10, 0, 0, 2) (the paper prints "diag([100110002])"), R = 0.05 I,
Ts = 0.5 s, N = 1, terminal cost the discrete LQR solution (P = Q as an option).
Tracking (3.3.2): Delta-u form, theta = [x, u(k-1), y_ref] (11 entries), the same Q
on the error and R on Delta u, the same bounds, Ts = 0.5 s, N = 2; terminal cost the
Riccati solution of the Delta-u error system (``"q"``: the paper's P = Q).

Offset-free versions (``offset_free=True``): the design model carries a constant
disturbance d = [d_eps, d_p, d_lambda], a generalized acceleration on each axis [rad/s^2]
(see :data:`DISTURBANCE_BOUND`), estimated with the state by the Kalman filter of
:func:`observer` from the three encoder angles.  Every mismatch that leaves an offset on
this rig is a constant torque about an axis (counterweight or ADS mass, thrust constant
near hover, cable drag on travel): three torques for three measured angles (as many
disturbances as outputs, the condition of Pannocchia and Rawlings 2003 for zero offset in
every output).  The targets hold eps and lambda at their set points; pitch settles where
the travel torque needs it.  With ``lag=True`` the model has the rig's first-order thrust
lag (states [x, V_f, V_b], the thrusts' voltages relative to V_op, discretized exactly).

The rig's own bounds (options of the offset-free laws, on in the default design):
``intersample=K`` keeps the elevation and pitch bounds at K instants inside every hold
(j Ts / (K + 1), j = 1..K, the zero-order-hold response of the design model), not only at the
samples; ``paper_state_bounds=False`` constrains only elevation and pitch, the rig's stops
(the paper's 360 deg on travel and 45 deg/s on the rates are design choices, not stops; the
theta box keeps them);
``motor_volts=True`` bounds the voltage the motor gets, V_op + u (+ the
thrust-projection map's correction when ``compensate``), within +-v_max, instead of the
input u relative to V_op (see :func:`input_bound`).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from controllers.errors import InvalidInputError
from controllers.mpc import (
    MPCSpec,
    check_blocks,
    check_constraint_horizon,
    offset_free,
    regulation,
    tracking,
)
from heli_twin.linear import LinearModel, continuous, continuous_with_lag, zoh
from heli_twin.params import HeliParams
from heli_twin.weights import TS, U_BOUND, X_BOUND, Q, R, input_weight

__all__ = ["TS", "U_BOUND", "X_BOUND", "Q", "R", "regulation_spec", "tracking_spec", "observer",
           "DISTURBANCE_BOUND"]

#: the box of the disturbance estimate in theta [rad/s^2] (eps, p, lambda): 2 rad/s^2 on
#: elevation is 2.5x the torque of a counterweight 10 % off (0.82 rad/s^2), the ADS swing
#: is 0.26 rad/s^2; estimates beyond the box are clipped to it
DISTURBANCE_BOUND = np.array([2.0, 2.0, 0.5])
TRACKED = (0, 2)  #: the outputs with set points: eps and lambda
LAG_BOUND = U_BOUND  #: |V_f|, |V_b| box of the lag states in theta [V]
#: the design's pitch bound inside the rig's stops [rad]: the bound holds at the samples, and
#: between them, under a 0.5 s hold, pitch swings further; 11 deg (the lab's 32 deg stops: 21 deg).
#: 9 deg kept pitch 0.5 deg inside the stops in the tracking runs of 16 rigs within the realistic
#: spreads (2 deg: 13 of 16 touched the stops); on 40 rigs of seed 12, 11 deg passed 113 of 120
#: regulation, tracking and interference runs against 110 with 9 (interference 38 against 35)
PITCH_MARGIN = math.radians(11.0)
#: the states kept within their bounds between the samples too: elevation and pitch
INTERSAMPLE_STATES = (1,)
#: ... over the hold of the move the law applies (the next samples re-plan the later holds)
INTERSAMPLE_STAGES = 1
#: the pitch up to which the motor-voltage bound holds with the thrust-projection map's
#: correction (see :func:`input_bound`) [rad]: the lab's design pitch bound
COMPENSATED_PITCH = math.radians(30.0)
#: soft state bounds (rho_lin, rho_quad) per unit of slack (a fraction of each bound): a 1 %
#: violation costs 100, the cost of a 58 deg elevation error under Q: an exact penalty
SOFT = (1.0e4, 1.0e3)


def _soft(spec: MPCSpec, soft_states: bool) -> MPCSpec:
    return dataclasses.replace(spec, soft=SOFT) if soft_states else spec


def _model(params: HeliParams, lag: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Continuous (A_c, B_c, B_d) of the design model; lag states when asked and present."""
    if lag and params.motor_tau_s > 0:
        a, b = continuous_with_lag(params)
    else:
        a, b, _ = continuous(params)
    bd = np.zeros((a.shape[0], 3))
    bd[3:6] = np.eye(3)  # accelerations on the three rates
    return a, b, bd


def _discrete(params: HeliParams, ts: float, lag: bool):
    a, b, bd = _model(params, lag)
    ad, bdd = zoh(a, np.hstack([b, bd]), ts)
    return ad, bdd[:, :2], bdd[:, 2:]


def state_bound(params: HeliParams) -> np.ndarray:
    """|x| bounds of the design [rad, rad/s]: the paper's, with pitch kept PITCH_MARGIN inside
    the rig's pitch stops where it has them (the lab's at 32 deg: 21 deg)."""
    xb = X_BOUND.copy()
    if params.pitch_limit_rad is not None:
        xb[1] = min(xb[1], params.pitch_limit_rad - PITCH_MARGIN)
    return xb


def _bounds(params: HeliParams, n: int, paper_state_bounds: bool = True) -> tuple[np.ndarray, ...]:
    """(x bounds, theta box of x) for n states: :func:`state_bound` (without
    ``paper_state_bounds`` only elevation and pitch, the rig's stops, are constrained; travel and
    the rates keep the paper's bounds in the box only), lag states unbounded in the constraints
    and within +-LAG_BOUND in the box."""
    xb6 = state_bound(params)
    box = np.concatenate([np.maximum(xb6, X_BOUND), np.full(n - 6, LAG_BOUND)])
    if not paper_state_bounds:
        xb6 = xb6.copy()
        xb6[2:6] = np.inf
    xb = np.concatenate([xb6, np.full(n - 6, np.inf)])
    return -xb, xb, -box, box


def input_bound(params: HeliParams, motor_volts: bool, compensate: bool) -> tuple[np.ndarray, np.ndarray]:
    """(u_lb, u_ub) [V] of the input relative to V_op.

    Without ``motor_volts``: the paper's |u| <= 24 V.  With it, the voltage the motor gets
    stays within +-v_max: V_op + u in [-v_max, v_max]; with ``compensate`` the
    thrust-projection map adds e = ((V_op + u_f + V_op + u_b) cos(eps) / cos(p) - 2 V_op -
    u_f - u_b) / 2 to both motors, and V_op + u + e <= (V_op + u_max) / cos(p), so the bound
    (V_op + u) / cos(COMPENSATED_PITCH) in [-v_max, v_max] holds the motors within +-v_max for
    |p| <= COMPENSATED_PITCH (beyond it the amplifier clips, and the loop counts it).
    """
    if not motor_volts:
        u = np.full(2, U_BOUND)
        return -u, u
    head = params.v_max * (math.cos(COMPENSATED_PITCH) if compensate else 1.0)
    return np.full(2, -head - params.v_op), np.full(2, head - params.v_op)


def _intersample(params: HeliParams, ts: float, lag: bool, count: int) -> tuple:
    """The design model's (A_tau, B_tau, B_d,tau) at ``count`` instants inside a hold of ``ts``."""
    if isinstance(count, bool) or not isinstance(count, int) or count < 0:
        raise InvalidInputError(f"intersample must be a whole number of instants >= 0, got {count!r}")
    return tuple(_discrete(params, ts * j / (count + 1), lag) for j in range(1, count + 1))


def _offset_free(params, ts, horizon, terminal_cost, lag, delta_u: bool, intersample: int = 0,
                 motor_volts: bool = False, compensate: bool = False,
                 paper_state_bounds: bool = True, preview: str | None = None,
                 preview_steps: int | None = None, blocks=None, r_diff: float | None = None) -> MPCSpec:
    a, b, bd = _discrete(params, ts, lag)
    r = R if r_diff is None else input_weight(r_diff)
    n = a.shape[0]
    cr = np.zeros((len(TRACKED), n))
    for i, j in enumerate(TRACKED):
        cr[i, j] = 1.0
    q = np.zeros((n, n))
    q[:6, :6] = Q
    x_lb, x_ub, box_lb, box_ub = _bounds(params, n, paper_state_bounds)
    u_lb, u_ub = input_bound(params, motor_volts, compensate)
    ref = dict(r_lb=-X_BOUND[list(TRACKED)], r_ub=X_BOUND[list(TRACKED)]) if delta_u else {}
    subs = _intersample(params, ts, lag, intersample)
    d_box = DISTURBANCE_BOUND
    return offset_free(a, b, bd, cr, q, r, horizon, x_lb, x_ub, u_lb, u_ub, -d_box, d_box,
                       x_theta_lb=box_lb, x_theta_ub=box_ub, delta_u=delta_u, terminal_cost=terminal_cost,
                       intersample=subs, intersample_rows=INTERSAMPLE_STATES if subs else (),
                       intersample_stages=INTERSAMPLE_STAGES, preview=preview, preview_steps=preview_steps,
                       blocks=blocks, **ref)


def regulation_spec(params: HeliParams | None = None, ts: float = TS, horizon: int = 1,
                    terminal_cost: str = "lqr", terminal_set: bool = False, *, offset_free: bool = False,
                    lag: bool = False, soft_states: bool = False, intersample: int = 0,
                    motor_volts: bool = False, compensate: bool = False,
                    paper_state_bounds: bool = True, blocks=None,
                    constraint_horizon: int | None = None, block_offsets: bool = False,
                    r_diff: float | None = None) -> MPCSpec:
    """The regulation problem; ``offset_free``: theta = [x, d] (with ``lag``, x has the lag states);
    ``soft_states``: the state bounds as an exact penalty (:data:`SOFT`); ``intersample``,
    ``motor_volts``, ``compensate``: the rig's own bounds (module docstring; offset-free laws);
    ``blocks``: move blocking, stages per held move summing to ``horizon`` (``block_offsets``: the
    blocks hold the moves' offsets from the LQR feedback, not the moves); ``constraint_horizon``:
    the bounds over the first that many stages only (None: all; see MPCSpec.constraint_horizon);
    ``r_diff``: the offset-free law's weight on the difference voltage (:func:`input_weight`; None:
    the paper's R)."""
    params = params or HeliParams.profile("paper")
    rig: dict[str, Any] = dict(intersample=intersample, motor_volts=motor_volts, compensate=compensate,
                               paper_state_bounds=paper_state_bounds, r_diff=r_diff)
    if offset_free or lag:
        spec = _offset_free(params, ts, horizon, terminal_cost, lag, delta_u=False, blocks=blocks, **rig)
        return _soft(_shaped(spec, constraint_horizon, block_offsets), soft_states)
    _paper_bounds_only(rig)
    lin = LinearModel.from_params(params, ts)
    u = np.full(2, U_BOUND)
    spec = regulation(lin.a, lin.b, Q, R, horizon, -X_BOUND, X_BOUND, -u, u,
                      terminal_cost=terminal_cost, terminal_set=terminal_set)
    return _soft(_shaped(_blocked(spec, blocks), constraint_horizon, block_offsets), soft_states)


def tracking_spec(params: HeliParams | None = None, ts: float = TS, horizon: int = 2,
                  terminal_cost: str = "lqr", *, offset_free: bool = False, lag: bool = False,
                  soft_states: bool = False, intersample: int = 0, motor_volts: bool = False,
                  compensate: bool = False, paper_state_bounds: bool = True, preview: str | None = None,
                  preview_steps: int | None = None, blocks=None,
                  constraint_horizon: int | None = None, block_offsets: bool = False) -> MPCSpec:
    """The tracking problem; ``offset_free``: theta = [x, u(k-1), (eps_ref, lambda_ref), d];
    ``preview``: "window" (the set points of the next ``preview_steps`` stages, default all)
    or "ramp" (their least-squares line) instead of the set point held (offset-free laws);
    ``blocks``, ``block_offsets``, ``constraint_horizon``: as for :func:`regulation_spec`."""
    params = params or HeliParams.profile("paper")
    rig: dict[str, Any] = dict(intersample=intersample, motor_volts=motor_volts, compensate=compensate,
                               paper_state_bounds=paper_state_bounds)
    if offset_free or lag:
        spec = _offset_free(params, ts, horizon, terminal_cost, lag, delta_u=True, preview=preview,
                            preview_steps=preview_steps, blocks=blocks, **rig)
        return _soft(_shaped(spec, constraint_horizon, block_offsets), soft_states)
    _paper_bounds_only(rig)
    if preview is not None:
        raise InvalidInputError("a reference preview is an option of the offset-free tracking laws "
                                "(offset_free=True); the paper's law holds the set point over the horizon")
    lin = LinearModel.from_params(params, ts)
    u = np.full(2, U_BOUND)
    spec = tracking(lin.a, lin.b, lin.c, Q, R, horizon, -X_BOUND, X_BOUND, -u, u,
                    -X_BOUND[:3], X_BOUND[:3], terminal_cost=terminal_cost)
    return _soft(_shaped(_blocked(spec, blocks), constraint_horizon, block_offsets), soft_states)


def _shaped(spec: MPCSpec, stages: int | None, block_offsets: bool) -> MPCSpec:
    """``spec`` with its bounds over the first ``stages`` stages only (None: all) and, with
    ``block_offsets``, its blocks holding the moves' offsets from the LQR feedback."""
    if block_offsets and spec.blocks is None:
        raise InvalidInputError("block_offsets is an option of blocked laws: give blocks too")
    if stages is not None:
        spec = dataclasses.replace(spec, constraint_horizon=check_constraint_horizon(stages, spec.N))
    return dataclasses.replace(spec, block_offsets=True) if block_offsets else spec


def _blocked(spec: MPCSpec, blocks) -> MPCSpec:
    return spec if blocks is None else dataclasses.replace(spec, blocks=check_blocks(blocks, spec.N))


def _paper_bounds_only(rig: dict) -> None:
    if rig["intersample"] or rig["motor_volts"] or not rig["paper_state_bounds"]:
        raise InvalidInputError("intersample, motor_volts and paper_state_bounds=False are options of the "
                                "offset-free laws (offset_free=True or lag=True); the paper's laws keep its "
                                "bounds")
    if rig.get("r_diff") is not None:
        raise InvalidInputError("r_diff is an option of the offset-free laws (offset_free=True or lag=True); "
                                "the paper's laws keep its R = 0.05 I")


#: encoders assumed by the observer's measurement noise when the profile has ideal sensors
#: (the lab rig's counts/rev)
DESIGN_ENCODERS = (4096, 4096, 8192)


class ObserverTuning:
    """Process noise of the Kalman filter: accelerations [rad/s^2], the disturbances' random
    walk (eps, p, lambda) [rad/s^2 per sqrt(s)], the lag states per sample [V]."""

    def __init__(self, accel: float, drift, lag: float) -> None:
        self.accel, self.drift, self.lag = float(accel), np.asarray(drift, dtype=float), float(lag)


#: Ideal sensors: a fast filter (36 Hz on the rates; the elevation disturbance in ~1 s).
#: Encoders: a quantized angle is no white noise (at rest it stays on one count, and the
#: innovation is a constant offset that a fast disturbance estimate integrates into a limit
#: cycle of +-1 deg and more at Ts = 0.5 s); measured on the lab twin, a filter 20x slower in
#: the rates and 300x in the disturbances holds regulation at rest within 0.3 deg and the ADS
#: within 2.1 deg.  An elevation walk 10x faster (0.03) follows the ADS swing to 0.9-1.7 deg on
#: rigs within the realistic spreads (0.003: 1.9-2.3), but brings back the limit cycle: 26 of
#: 100 regulation runs ended 2.2-3.8 deg off (measured, robustness campaign, seed 11); 0.01 too
#: (22 of 25 regulation runs passed, 24 with 0.003).  Twice as fast (0.006) is the walk kept: on
#: 50 realistic rigs of seed 11, EMPC passed 184 of 200 runs against 179 with 0.003 (ADS 46
#: against 42), and on 50 of seed 12, drawn after the choice, 179 against 168 (ADS 43 against
#: 37; every scenario as well or better); the lab ADS claim 1.89 deg against 1.99.
#: The lag states' walk (encoders): 2e-3 V per sample, 20x the first tuning's, lets the filter
#: correct the thrusts from the measured motion on a rig whose lag is not the design's 0.1 s.  On
#: 100 realistic rigs of seed 11 (lag 0.05-0.15 s), set point held and no ADS model, 1e-3 passed
#: 99 interference runs against 96 (3e-4: 96, 3e-3: 99, 1e-2: 100 but ADS 54); the rigs it had
#: failed on have lags of 0.13-0.15 s.  With the preview and the ADS model, 2e-3 against 1e-3
#: passed 394 / 394 of 400 runs (seed 11: regulation 100 against 98), 388 / 384 (seed 12) and, on
#: seed 13, drawn after the choice, 390 / 385 (every scenario as well or better).
TUNING = {"ideal": ObserverTuning(2.0, [1.0, 0.03, 0.01], 1e-4),
          "encoders": ObserverTuning(0.01, [0.006, 0.003, 0.003], 2e-3)}
#: the walk of the ADS oscillator's states [rad/s^2 per sqrt(s)] (:func:`periodic_elevation`).
#: A constant offset (a gravity torque the design model does not know) looks like a slow
#: sinusoid to the filter until a period has passed, and a fast oscillator takes it up and swings
#: it: on 100 realistic rigs of seed 11, EMPC passed 99 of 100 ADS runs with 0.001, 98 with
#: 0.002, 96 with 0.003 and 0.005, 84 with 0.01 (without the oscillator: 90)
ADS_MODEL_WALK = 0.001
#: the ADS law reads the elevation disturbance predicted one controller period ahead (by the
#: oscillator), not the one estimated now: on the ADS runs of 100 realistic rigs of seed 12, the
#: 7 that ended 2.0-2.6 deg off (the verdict allows 2) and 3 that passed, all 10 passed with a
#: lead of 0.5 s (final errors 0.17-1.46 deg), 7 with 1 s, 9 with 0.75 s, none with 2 s
ADS_LEAD = True


def observer(params: HeliParams, *, block: int, lag: bool = False, periodic_hz: float | None = None):
    """The steady-state Kalman filter of the offset-free laws, at the sensors' sample rate.

    Measures the three encoder angles (the first three entries of the loop's measurement);
    noise: quantization of the profile's encoders (uniform, variance res^2 / 12) or of
    DESIGN_ENCODERS when the profile is ideal.  ``block``: samples per controller period
    (``params.samples_per_period`` of the law's period).  ``periodic_hz``: the frequency of a
    sinusoidal elevation disturbance the filter models (the ADS's, :func:`periodic_elevation`),
    or None for the constant disturbances alone.  With it the law reads the disturbance
    predicted one controller period ahead (``lead=block``): the input it computes is held that
    long (:data:`ADS_LEAD`).
    """
    from controllers.observer import KalmanObserver

    ts = params.sample_period_s
    a, b, bd = _discrete(params, ts, lag)
    n = a.shape[0]
    c = np.zeros((3, n))
    c[:, :3] = np.eye(3)
    counts = np.array(params.encoder_counts or DESIGN_ENCODERS, dtype=float)
    res = 2.0 * math.pi / counts
    rv = np.diag(res ** 2 / 12.0)
    tune = TUNING["ideal" if params.encoder_counts is None else "encoders"]
    q = np.zeros(n + 3)
    q[3:6] = (tune.accel * ts) ** 2  # rate increments
    q[6:n] = tune.lag ** 2
    q[n:] = tune.drift ** 2 * ts
    if periodic_hz is None:
        return KalmanObserver(a, b, bd, c, np.diag(q), rv, outputs=(0, 1, 2), block=block)
    ad, qd = periodic_elevation(periodic_hz, ts, q[n:], ADS_MODEL_WALK)
    qa = np.zeros((n + ad.shape[0], n + ad.shape[0]))
    qa[:n, :n] = np.diag(q[:n])
    qa[n:, n:] = qd
    return KalmanObserver(a, b, bd, c, qa, rv, outputs=(0, 1, 2), block=block, disturbance_dynamics=ad,
                          lead=block if ADS_LEAD else 0)


def periodic_elevation(freq_hz: float, ts: float, walk: np.ndarray, walk_s: float) -> tuple[np.ndarray, ...]:
    """(A_d, Q_d) of the disturbance [d_eps, d_p, d_lambda, s1, s2] at the sample period ``ts`` [s]:
    d_eps = c + s1, with c a random walk (``walk[0]``, the variance per sample of the plain
    model's, as ``walk[1:]`` of d_p and d_lambda) and (s1, s2) an oscillator at ``freq_hz`` whose
    states walk by ``walk_s`` [rad/s^2 per sqrt(s)].  The law reads d_eps, d_p, d_lambda; s1 and
    s2 are the hidden states h of :class:`controllers.observer.KalmanObserver`."""
    if not (math.isfinite(freq_hz) and 0 < freq_hz < 0.5 / ts):
        raise InvalidInputError(f"the ADS frequency must lie in (0, {0.5 / ts:g}) Hz (below the sample "
                                f"rate's Nyquist), got {freq_hz!r}")
    w = 2 * math.pi * freq_hz * ts
    co, si = math.cos(w), math.sin(w)
    ad = np.eye(5)
    ad[0, 3:] = [co - 1.0, -si]  # d_eps+ = c + s1+ = d_eps - s1 + (co s1 - si s2)
    ad[3:, 3:] = [[co, -si], [si, co]]
    qd = np.diag(np.concatenate([walk, [0.0, 0.0]]))
    qs = walk_s ** 2 * ts
    kick = np.zeros(5)
    kick[[0, 3]] = 1.0  # a kick of s1 moves d_eps with it
    qd += qs * np.outer(kick, kick)
    qd[4, 4] += qs
    return ad, qd
