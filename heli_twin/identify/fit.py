"""``identify``: the rig's parameters from a log, by multiple shooting on the twin's own dynamics.

The model is :mod:`heli_twin.identify.rigid`, the twin's rigid-body equations with its thrust
lag, driven by the log's applied voltages; its outputs are the encoder angles.  The log's
airborne part is cut into windows of :attr:`FitOptions.window_s`; each window starts from a
state of its own (six unknowns, initialized from a smoothed derivative of the angles), and a
Levenberg-Marquardt fit of the rig's unknowns and every window's start to the angles, each residual
scaled by its encoder's quantization noise, eliminates the windows' blocks by their Schur
complement (``scipy.optimize.least_squares`` on the same residuals, sparse, stopped short of the
optimum after 60 evaluations on a 60 s log, a bias of 3 standard deviations; this converges in
about 7 iterations).  Its start is a first fit of the unknowns on windows of
:attr:`FitOptions.warm_window_s` (0.5 s, nearly linear in them): from the nominal start, the full
windows of a rig at 2.9x nominal T_g stopped in a local minimum at 2.5x the optimum's cost, with
the pitch damping at its bound.  Windows keep the travel and pitch
integrators from drifting (an open-loop run of a minute would), and the lag state at each window
start follows exactly from the voltages before it.

The unknowns (:data:`FREE`): the pod masses m_f and m_b (their difference is a pitch imbalance,
which acts as a voltage offset between the motors), K_f, the lag tau and the three viscous
dampings.  The lengths and the counterweight's mass are measured inputs: the motion is the
same when every mass and K_f are scaled together, so one weighed mass (m_w by default, from
``measured``) fixes the scale; without it, T_g and K_f carry the scale of the nominal m_w,
while every ratio that sets the dynamics (K_f L_a / J_eps, K_f L_h / J_p, T_g / J_eps, V_op) is
still the rig's.

Uncertainty: the covariance of the unknowns is the sandwich A^-1 S A^-1 of the Jacobian at the
optimum with the window starts projected out (Frisch-Waugh), S the windows' scores as clusters
(quantization noise is not white when an angle moves slowly: its correlations inside a window are
kept, whatever their lag);
95 % intervals are +-1.96 standard deviations; derived quantities by the delta method.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np

from controllers.errors import DataError, InvalidInputError
from heli_twin.identify import rigid
from heli_twin.identify.logs import RigLog, check
from heli_twin.params import HeliParams

FREE = ("m_f", "m_b", "k_f", "motor_tau_s", "c_elevation", "c_pitch", "c_travel")
#: the scale of each unknown when its nominal value is 0 (a rig without lag or damping)
FLOOR = {"motor_tau_s": 0.05, "c_elevation": 0.05, "c_pitch": 0.05, "c_travel": 0.1}
#: derived quantities reported (name, unit, function of a HeliParams)
DERIVED = {
    "T_g": ("N m", lambda p: p.t_g),
    "K_f L_a / J_eps": ("1/(V s^2)", lambda p: p.k_f * p.l_a / p.j_elevation),
    "K_f L_h / J_p": ("1/(V s^2)", lambda p: p.k_f * p.l_h / p.j_pitch),
    "T_g / J_eps": ("1/s^2", lambda p: p.t_g / p.j_elevation),
    "T_g / J_lambda": ("1/s^2", lambda p: p.t_g / p.j_travel),
    "V_op": ("V", lambda p: p.v_op),
    "J_eps": ("kg m^2", lambda p: p.j_elevation),
    "J_p": ("kg m^2", lambda p: p.j_pitch),
    "J_lambda": ("kg m^2", lambda p: p.j_travel),
    "motor offset": ("V", lambda p: p.g * (p.m_f - p.m_b) / p.k_f),
}
UNITS = {"m_f": "kg", "m_b": "kg", "k_f": "N/V", "motor_tau_s": "s", "c_elevation": "1/s", "c_pitch": "1/s",
         "c_travel": "1/s"}
Z95 = 1.959963984540054
WARM_EVERY = 3  #: the warm start fits every third of its short windows
#: a parameter whose 95 % interval is wider than this share of its value is not excited by the log
EXCITED_SHARE = 0.25


@dataclass(frozen=True)
class FitOptions:
    """How the log is cut and fitted."""

    window_s: float = 1.5  #: length of a shooting window [s]
    validation_share: float = 0.2  #: the log's last share, kept out of the fit for validation
    settle_s: float = 2.0  #: skipped after the lift-off (the lag and the table's contact) [s]
    smooth_samples: int = 41  #: Savitzky-Golay window of the initial states [samples]
    max_iter: int = 30  #: Levenberg-Marquardt iterations at most
    #: a first fit on windows this short [s] gives the start of the fit (0: none); it is nearly
    #: linear in the unknowns, where a start far from the rig led the full windows to a local minimum
    warm_window_s: float = 0.5


@dataclass
class Identification:
    """What ``identify`` found: the rig, per-parameter estimates with 95 % intervals, the validation fit."""

    params: HeliParams
    nominal: HeliParams
    estimates: dict  #: name -> {"value", "std", "low", "high", "nominal", "unit"} (unknowns and derived)
    correlations: list  #: (name, name, rho) of the unknowns' pairs with |rho| >= 0.9
    nrmse: dict  #: eps, p, lambda -> ||y - y_sim|| / ||y - mean y|| on the validation windows
    fit_nrmse: dict
    windows: dict  #: fit / validation windows, samples each
    wall_s: float
    cost: float
    measured: dict = field(default_factory=dict)
    validation: dict = field(default_factory=dict)  #: t, measured, simulated (for the plot)
    iterations: int = 0
    poorly_excited: list = field(default_factory=list)  #: unknowns with intervals wider than EXCITED_SHARE

    def interval(self, name: str) -> tuple[float, float]:
        e = self.estimates[name]
        return e["low"], e["high"]


def _sigma(params: HeliParams) -> np.ndarray:
    """Standard deviation of each angle's measurement noise [rad] (quantization and noise)."""
    counts = params.encoder_counts
    q = np.zeros(3) if counts is None else (2 * math.pi / np.asarray(counts, dtype=float)) ** 2 / 12.0
    return np.sqrt(np.maximum(q + params.sensor_noise_rad ** 2, 1e-10))


def _airborne_start(log: RigLog, params: HeliParams, settle_s: float) -> int:
    """First sample after the arm left the table (elevation 5 deg above the stop for 1 s) and settled."""
    eps = log.angles[:, 0]
    up = eps > params.elevation_min_rad + math.radians(5.0)
    need = params.samples_per_period(1.0, "one second")
    run = 0
    for k, u in enumerate(up):
        run = run + 1 if u else 0
        if run >= need:
            return k - need + 1 + params.samples_per_period(settle_s, "FitOptions.settle_s")
    raise DataError(f"{log.source}: the arm never leaves the table (elevation stays within 5 deg of its "
                    f"stop at {math.degrees(params.elevation_min_rad):.1f} deg): nothing to identify")


def _windows(log: RigLog, params: HeliParams, opts: FitOptions) -> list[int]:
    """Start samples of the usable windows (off the table and the stops)."""
    length = params.samples_per_period(opts.window_s, "FitOptions.window_s")
    start = _airborne_start(log, params, opts.settle_s)
    eps, pitch = log.angles[:, 0], log.angles[:, 1]
    lo, hi = params.elevation_min_rad + math.radians(3.0), params.elevation_max_rad - math.radians(2.0)
    plim = (params.pitch_limit_rad - math.radians(2.0)) if params.pitch_limit_rad is not None else math.inf
    starts = []
    for s in range(start, len(log.t) - length + 1, length):
        e, p = eps[s:s + length], pitch[s:s + length]
        if e.min() > lo and e.max() < hi and np.abs(p).max() < plim:
            starts.append(s)
    return starts


class _Problem:
    """The residuals of the multiple-shooting fit and their Jacobian's sparsity."""

    def __init__(self, log: RigLog, nominal: HeliParams, starts: list[int], length: int,
                 opts: FitOptions) -> None:
        from scipy.signal import savgol_filter

        self.nominal = nominal
        self.h = nominal.sample_period_s
        self.volts = np.ascontiguousarray(log.volts, dtype=float)
        self.meas = log.angles
        self.starts = np.asarray(starts, dtype=np.int64)
        self.length = length
        self.sigma = _sigma(nominal)
        self.scale = np.array([getattr(nominal, n) or FLOOR[n] for n in FREE])
        win = min(opts.smooth_samples | 1, (len(log.t) // 2) * 2 - 1)
        smooth = savgol_filter(log.angles, win, 3, axis=0)
        rates = savgol_filter(log.angles, win, 3, deriv=1, delta=self.h, axis=0)
        self.x0 = np.hstack([smooth[self.starts], rates[self.starts]])
        idx = (self.starts[:, None] + np.arange(length)[None, :]).reshape(-1)
        self.rows = idx
        self.y = self.meas[idx]
        self.out = np.empty_like(self.meas)
        self.n_free = len(FREE)

    def values(self, z: np.ndarray) -> dict:
        return {n: float(v) for n, v in zip(FREE, z[:self.n_free] * self.scale)}

    def simulate(self, z: np.ndarray, starts=None, x0=None) -> np.ndarray:
        """The angles of every window from its start; InvalidInputError when ``z`` is no rig."""
        values = self.values(z)
        c, tau = rigid.constants(self.nominal.replace(**values)), max(values["motor_tau_s"], 0.0)
        lags = rigid.lag_states(self.volts, tau, self.h, self.volts[0, 0], self.volts[0, 1])
        starts = self.starts if starts is None else starts
        if x0 is None:
            x0 = z[self.n_free:].reshape(-1, 6)
        rigid.simulate_segments(c, tau, self.h, self.volts, lags, starts,
                                np.full(len(starts), self.length, dtype=np.int64), np.ascontiguousarray(x0),
                                self.out)
        return self.out

    def residuals(self, z: np.ndarray) -> np.ndarray:
        """Scaled residuals of every window's angles (inf where ``z`` is no rig, T_g <= 0: a step
        there is refused)."""
        try:
            sim = self.simulate(z)
        except InvalidInputError:
            return np.full(self.y.size, np.inf)
        return ((sim[self.rows] - self.y) / self.sigma).reshape(-1)

    def jacobian(self, z: np.ndarray, r0: np.ndarray, free: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Forward-difference Jacobian: (J_g, N x free) of the unknowns (zero unless ``free``) and
        (J_n, windows x rows x 6) of each window's start (one run per start component: the windows
        are independent)."""
        n_w, per = len(self.starts), self.length * 3
        jg = np.zeros((len(r0), self.n_free))
        for i in range(self.n_free if free else 0):
            dz = z.copy()
            step = 1e-6 * max(abs(z[i]), 1e-2)
            dz[i] += step
            jg[:, i] = (self.residuals(dz) - r0) / step
        jn = np.empty((n_w, per, 6))
        x0 = z[self.n_free:].reshape(n_w, 6)
        r0w = r0.reshape(n_w, per)
        for j in range(6):
            dz = z.copy()
            steps = 1e-6 * np.maximum(np.abs(x0[:, j]), 1e-2)
            dz[self.n_free:].reshape(n_w, 6)[:, j] += steps
            jn[:, :, j] = (self.residuals(dz).reshape(n_w, per) - r0w) / steps[:, None]
        return jg, jn


def _solve(prob: _Problem, z0: np.ndarray, max_iter: int, free: bool = True) -> tuple[np.ndarray, np.ndarray,
                                                                                    tuple, int]:
    """Levenberg-Marquardt on the block structure (the unknowns shared, each window's start its own):
    the window blocks are eliminated by their Schur complement; ``free=False`` fits the starts only.
    Returns (z, residuals, (J_g, J_n), iterations)."""
    n_f, n_w, per = prob.n_free, len(prob.starts), prob.length * 3
    z = z0.copy()
    r = prob.residuals(z)
    cost = float(r @ r)
    lam = 1e-3
    jac = prob.jacobian(z, r, free)
    it = 0
    while it < max_iter:
        it += 1
        jg, jn = jac
        rw = r.reshape(n_w, per)
        jgw = jg.reshape(n_w, per, n_f)
        a = jg.T @ jg
        gg = jg.T @ r
        b = np.einsum("wri,wrj->wij", jgw, jn)  # n_w x n_f x 6
        d = np.einsum("wri,wrj->wij", jn, jn)  # n_w x 6 x 6
        gn = np.einsum("wri,wr->wi", jn, rw)  # n_w x 6
        improved = False
        for _ in range(12):
            da = a + lam * np.diag(np.diag(a))
            dd = d + lam * np.einsum("wii->wi", d)[:, :, None] * np.eye(6)[None]
            try:
                dinv = np.linalg.inv(dd)
                bd = np.einsum("wij,wjk->wik", b, dinv)  # B D^-1
                schur = da - np.einsum("wik,wjk->ij", bd, b)
                rhs = -gg + np.einsum("wik,wk->i", bd, gn)
                dth = np.linalg.solve(schur, rhs) if free else np.zeros(n_f)
            except np.linalg.LinAlgError:  # a direction the log does not see: damp harder
                lam *= 4.0
                continue
            dn = -np.einsum("wij,wj->wi", dinv, gn + np.einsum("wij,i->wj", b, dth))
            trial = z + np.concatenate([dth, dn.reshape(-1)])
            trial[:n_f] = np.clip(trial[:n_f], 1e-3, 1e3)
            with np.errstate(all="ignore"):
                rt = prob.residuals(trial)
                ct = float(rt @ rt)
            if math.isfinite(ct) and ct < cost:
                improved = True
                break
            lam *= 4.0
        if not improved:
            break
        gain = (cost - ct) / cost
        step = float(np.max(np.abs(dth)))
        z, r, cost = trial, rt, ct
        lam = max(lam / 3.0, 1e-9)
        jac = prob.jacobian(z, r, free)
        if gain < 1e-9 or step < 1e-9:
            break
    return z, r, jac, it


def _covariance(jac: tuple, resid: np.ndarray, n_free: int, n_w: int, length: int) -> np.ndarray:
    """Sandwich covariance of the unknowns, the window starts projected out, HAC-weighted scores."""
    g, jn_all = jac
    per = length * 3
    gs = np.empty_like(g)
    for w in range(n_w):
        rows = slice(w * per, (w + 1) * per)
        jn = jn_all[w]
        coef, *_ = np.linalg.lstsq(jn, g[rows], rcond=None)
        gs[rows] = g[rows] - jn @ coef
    a = gs.T @ gs
    # the windows as clusters: each window's score (its residuals' pull on the unknowns) sums every
    # correlation inside it, whatever its lag; the windows are independent stretches of the log
    scores = (gs * resid[:, None]).reshape(n_w, per, n_free).sum(axis=1)
    s = scores.T @ scores * (n_w / (n_w - 1.0))
    a_inv = np.linalg.pinv(a)  # a direction the log does not see gets no information, not an error
    return a_inv @ s @ a_inv


def _rig(nominal: HeliParams, values: dict) -> HeliParams:
    try:
        return nominal.replace(**values)
    except InvalidInputError as exc:
        raise DataError(f"the fit reached parameters that are no rig ({exc}): the log does not determine "
                        "them; run the excitation experiment (heli-twin excite)") from None


def _derived(nominal: HeliParams, names: tuple[str, ...], z: np.ndarray, scale: np.ndarray,
             cov_z: np.ndarray, reference: HeliParams) -> dict:
    """Value and delta-method standard deviation of every derived quantity."""
    base = _rig(nominal, dict(zip(names, z * scale)))
    out = {}
    for name, (unit, fn) in DERIVED.items():
        v0 = fn(base)
        grad = np.empty(len(z))
        for i in range(len(z)):
            dz = z.copy()
            step = 1e-6 * max(abs(z[i]), 1.0)
            dz[i] += step
            grad[i] = (fn(nominal.replace(**dict(zip(names, dz * scale)))) - v0) / step
        std = float(math.sqrt(max(grad @ cov_z @ grad, 0.0)))
        out[name] = {"value": v0, "std": std, "low": v0 - Z95 * std, "high": v0 + Z95 * std,
                     "nominal": fn(reference), "unit": unit}
    return out


def identify(log: RigLog, nominal: HeliParams, *, measured: dict | None = None,
             options: FitOptions | None = None, strict: bool = True) -> Identification:
    """The rig of ``log``: ``nominal`` (its lengths, sensors and everything not identified) with the
    unknowns :data:`FREE` fitted; ``measured`` overrides measured inputs first (e.g. ``{"m_w": 1.92}``,
    the weighed counterweight).  ``strict``: a DataError when an unknown's 95 % interval is wider
    than +-:data:`EXCITED_SHARE` of its value (else the result's ``poorly_excited`` names them)."""
    t0 = time.perf_counter()
    opts = options or FitOptions()
    if measured:
        bad = set(measured) - {"m_w", "l_a", "l_w", "l_h", "ads_mass_kg"}
        if bad:
            raise InvalidInputError(f"measured inputs are m_w, l_a, l_w, l_h, ads_mass_kg; got {sorted(bad)}")
    reference = nominal  # what the report compares with: the rig the user named
    if measured:
        nominal = _with_measured(nominal, measured)
    check(log, nominal.sample_period_s)
    length = nominal.samples_per_period(opts.window_s, "FitOptions.window_s")
    starts = _windows(log, nominal, opts)
    n_val = int(round(len(starts) * opts.validation_share))
    fit_starts, val_starts = starts[:len(starts) - n_val], starts[len(starts) - n_val:]
    if len(fit_starts) < 10:
        raise DataError(f"{log.source}: only {len(fit_starts)} windows of {opts.window_s:g} s off the table "
                        "and the stops to fit (10 are needed): the log is too short or leaves the safe range")
    prob = _Problem(log, nominal, fit_starts, length, opts)
    start = _first_guess(nominal, log, fit_starts, length) / prob.scale
    start = np.maximum(start, 0.2)  # a rig without lag or damping: start inside
    if opts.warm_window_s > 0:
        start = _warm_start(log, nominal, opts, start, fit_starts[-1] + length)
    z0 = np.concatenate([start, prob.x0.reshape(-1)])
    z, resid, jac, iterations = _solve(prob, z0, opts.max_iter)
    zf = z[:prob.n_free]
    cov = _covariance(jac, resid, prob.n_free, len(fit_starts), length)
    values = prob.values(z)
    rig = _rig(nominal, values)
    estimates = {}
    for i, name in enumerate(FREE):
        std = float(math.sqrt(max(cov[i, i], 0.0))) * prob.scale[i]
        v = values[name]
        estimates[name] = {"value": v, "std": std, "low": v - Z95 * std, "high": v + Z95 * std,
                           "nominal": getattr(reference, name), "unit": UNITS[name]}
    estimates.update(_derived(nominal, FREE, zf, prob.scale, cov, reference))
    poor = _excited(estimates, log.source, strict)
    sd = np.sqrt(np.diag(cov))
    corr = cov / np.outer(sd, sd)
    pairs = [(FREE[i], FREE[j], float(corr[i, j])) for i in range(len(FREE))
             for j in range(i + 1, len(FREE)) if abs(corr[i, j]) >= 0.9]
    fit_sim = prob.simulate(z)[prob.rows]
    fit_nrmse = _nrmse(prob.y, fit_sim)
    validation, nrmse = _validate(prob, z, val_starts, log, opts)
    return Identification(rig, reference, estimates, pairs, nrmse, fit_nrmse,
                          {"fit": len(fit_starts), "validation": len(val_starts), "samples": length},
                          time.perf_counter() - t0, 0.5 * float(resid @ resid), dict(measured or {}),
                          validation, iterations, poor)


def _warm_start(log: RigLog, nominal: HeliParams, opts: FitOptions, start: np.ndarray,
                end: int) -> np.ndarray:
    """The unknowns (scaled) fitted on every :data:`WARM_EVERY`-th window of ``opts.warm_window_s`` of
    the log's fit part (before sample ``end``), from ``start`` (``start`` itself where the log has too
    few such windows): a start, so a third of the log is enough."""
    short = dataclasses.replace(opts, window_s=opts.warm_window_s, validation_share=0.0, warm_window_s=0.0)
    length = nominal.samples_per_period(short.window_s, "FitOptions.warm_window_s")
    starts = [s for s in _windows(log, nominal, short) if s + length <= end][::WARM_EVERY]
    if len(starts) < 10:
        return start
    prob = _Problem(log, nominal, starts, length, short)
    z, _, _, _ = _solve(prob, np.concatenate([start, prob.x0.reshape(-1)]), short.max_iter)
    return z[:prob.n_free]


def _with_measured(nominal: HeliParams, measured: dict) -> HeliParams:
    """``nominal`` with the measured inputs, the pods' masses (unknowns, only the fit's start) moved
    so that T_g stays the nominal's: a weighed counterweight heavier than nominal would otherwise
    make the start no rig at all (T_g <= 0)."""
    return nominal.with_gravity_torque(nominal.t_g, **measured)


def _first_guess(nominal: HeliParams, log: RigLog, starts: list[int], length: int) -> np.ndarray:
    """The unknowns the fit starts from: the nominal rig's, with the pods' mass set so that its T_g
    is the one the log's mean voltage holds up (T_g = 2 K_f L_a mean(V) cos eps on average; a rig
    far heavier or lighter than nominal would otherwise start the fit far from its optimum)."""
    p = nominal
    idx = (np.asarray(starts)[:, None] + np.arange(length)[None, :]).reshape(-1)
    hold = float(np.mean(log.volts[idx].sum(axis=1) * np.cos(log.angles[idx, 1])))  # 2 mean(V) cos p
    t_g = p.k_f * p.l_a * hold / max(float(np.mean(np.cos(log.angles[idx, 0]))), 0.5)
    m_t = (t_g / p.g + p.m_w * p.l_w - p.ads_static_mass_kg * p.ads_center_m) / p.l_a
    guess = {n: getattr(p, n) for n in FREE}
    if m_t > 0:
        share = p.m_f / p.m_t
        guess["m_f"], guess["m_b"] = m_t * share, m_t * (1 - share)
    return np.array([guess[n] for n in FREE])


def _excited(estimates: dict, source: str, strict: bool = True) -> list[str]:
    """The unknowns whose intervals are too wide for the log to say much (a DataError naming them
    when ``strict``)."""
    poor = [n for n in FREE if estimates[n]["high"] - estimates[n]["low"]
            > 2 * EXCITED_SHARE * max(abs(estimates[n]["value"]), FLOOR.get(n, 0.0))]
    if poor and strict:
        raise DataError(f"{source}: the log does not excite {', '.join(poor)} (their 95 % intervals are "
                        "wider "
                        f"than +-{EXCITED_SHARE:.0%} of the values): run the excitation experiment "
                        "(heli-twin excite) or a longer, livelier log")
    return poor


def _nrmse(y: np.ndarray, sim: np.ndarray) -> dict:
    out = {}
    for j, name in enumerate(("eps", "p", "lambda")):
        spread = float(np.linalg.norm(y[:, j] - y[:, j].mean()))
        out[name] = float(np.linalg.norm(y[:, j] - sim[:, j])) / spread if spread > 0 else math.nan
    return out


def _validate(prob: _Problem, z: np.ndarray, starts: list[int], log: RigLog,
              opts: FitOptions) -> tuple[dict, dict]:
    """The fitted rig on the validation windows: each window's start fitted to its angles (six numbers
    per window, the rig's parameters frozen), then the NRMSE of the runs from those starts."""
    if not starts:
        return {}, {n: math.nan for n in ("eps", "p", "lambda")}
    val = _Problem(log, prob.nominal, starts, prob.length, opts)
    zv = np.concatenate([z[:prob.n_free], val.x0.reshape(-1)])
    zv, _, _, _ = _solve(val, zv, opts.max_iter, free=False)
    sim = val.simulate(zv)[val.rows]
    return ({"t": log.t[val.rows], "measured": val.y, "simulated": sim.copy(), "window": prob.length},
            _nrmse(val.y, sim))
