"""The rig's rigid-body equations of motion in closed form, and their integration (numba).

The twin is a chain of point masses (counterweight, the two pods, the ADS carriage at its
centre) on three hinges: travel about z, elevation about -y, pitch about the arm.  With
q = [eps, p, lambda] (rad) its Lagrange equations read

    M(q) q_ddot + h(q, q_dot) = Q(q, F_f, F_b) - D q_dot

with M the 3 x 3 mass matrix, h the Coriolis, centrifugal and gravity terms, Q the
generalized forces of the two thrusts F = K_f * a (N) along the pods' normal, and D the
joint dampings (N m s/rad).  The expressions below were derived once from the kinematics
with a computer-algebra system and checked against MuJoCo's own dynamics of the twin
(tests/heli_twin/test_identify_model.py): they are the twin's dynamics, not a linearization.

The thrust lag is the twin's: a_dot = (V - a) / tau per motor (none when tau is under
:data:`heli_twin.model.MIN_LAG_STEPS` physics steps); the voltages are held over each
sample, so a(t) is exact inside a step and only the rigid body is integrated (RK4, one
step per sample).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: layout of the constants vector of the kernels
CONSTANTS = ("l_a", "l_w", "l_h", "m_t", "dm", "m_w", "m_ads", "c_ads", "g", "d_eps", "d_p", "d_lam", "k_f")


@njit(cache=True, fastmath=False)
def _accel(x, f_f, f_b, c, out):  # pragma: no cover - compiled
    """q_ddot at state x = [eps, p, lambda, rates] under thrusts (F_f, F_b) [N], into ``out``."""
    la, lw, lh, mt, dm, mw, ma, ca, g = c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8]
    sE, cE, sP, cP = math.sin(x[0]), math.cos(x[0]), math.sin(x[1]), math.cos(x[1])
    Ed, Pd, Ld = x[3], x[4], x[5]
    x0 = la * la * mt
    x1 = lw * lw * mw
    x2 = ca * ca * ma
    x3 = lh * lh
    x4 = mt * x3
    x5 = la * dm
    x6 = lh * cP
    x7 = x5 * x6
    x8 = sE * x5
    x9 = cE * sP
    x10 = lh * mt
    x11 = cE * cE
    x12 = lh * x8
    x13 = x11 * x4
    x14 = cP * cP
    x15 = cE * g
    x16 = lh * sE
    x17 = Ld * Ld
    x18 = sP * x17
    x19 = lh * x5
    x20 = x18 * x19
    x21 = Pd * Pd
    x22 = sP * x19
    x23 = 2.0 * Ld
    x24 = cE * x23
    x25 = Pd * x4
    x26 = x24 * x25
    x27 = Pd * sP * x23
    x28 = cE * x17
    x29 = sE * x28
    x30 = Ed * sP
    x31 = x29 * x4
    x32 = Ed * x24
    x33 = x10 * x32
    x34 = mt * x6
    x35 = Ed * Ed
    x36 = sP * x35
    x37 = sE * x32
    x38 = sE * x4
    x39 = la * x9
    m00 = sP * sP * x4 + x0 + x1 + x2
    m01 = x7
    m02 = x6 * (x10 * x9 + x8)
    m11 = x4
    m12 = lh * (lh * mt * sE - x5 * x9)
    m22 = x0 * x11 + x1 * x11 + x11 * x2 - 2.0 * x12 * x9 + x13 * x14 - x13 + x4
    h0 = (la * mt * x15 - lw * mw * x15 + 2.0 * cP * x25 * x30 + ca * ma * x15 - dm * g * sP * x16
          + x0 * x29 + x1 * x29 + 2.0 * x11 * x20 - x12 * x27 + x14 * x26 + x14 * x31 + x2 * x29 - x20
          - x21 * x22 - x26 - x31)
    h1 = lh * (cP * dm * x15 + cP * x28 * x8 + x11 * x18 * x34 - x14 * x33 + x23 * x30 * x8 + x33
               - x34 * x36)
    h2 = (2.0 * Ed * la * Ld * lh * dm * sP + 2.0 * Ed * Ld * cE * mt * sE * x3 - 4.0 * Ed * Ld * x11 * x22
          + 2.0 * Ed * Pd * cE * mt * x14 * x3 + la * lh * cE * cP * dm * x35 - Pd * x24 * x6 * x8
          - cE * x21 * x7 - cP * x13 * x27 - cP * x36 * x38 - x0 * x37 - x1 * x37 - x14 * x32 * x38
          - x2 * x37)
    q0 = la * cP * (f_b + f_f) - c[9] * Ed - h0
    q1 = lh * (f_f - f_b) - c[10] * Pd - h1
    q2 = -f_b * x16 - f_b * x39 + f_f * lh * sE - f_f * x39 - c[11] * Ld - h2
    # solve the symmetric 3 x 3 system by cofactors
    a00 = m11 * m22 - m12 * m12
    a01 = m02 * m12 - m01 * m22
    a02 = m01 * m12 - m02 * m11
    a11 = m00 * m22 - m02 * m02
    a12 = m01 * m02 - m00 * m12
    a22 = m00 * m11 - m01 * m01
    det = m00 * a00 + m01 * a01 + m02 * a02
    out[0] = (a00 * q0 + a01 * q1 + a02 * q2) / det
    out[1] = (a01 * q0 + a11 * q1 + a12 * q2) / det
    out[2] = (a02 * q0 + a12 * q1 + a22 * q2) / det


@njit(cache=True, fastmath=False)
def _step(x, a_f, a_b, v_f, v_b, decay_half, decay, k_f, h, c, k1, k2, k3, k4, tmp):  # pragma: no cover
    """One RK4 step of length h [s] from x, the lags from (a_f, a_b) towards (v_f, v_b) [V]."""
    # thrust at the stage times 0, h/2, h (exact first-order lag under a held voltage)
    f0f, f0b = k_f * a_f, k_f * a_b
    fmf, fmb = k_f * (v_f + (a_f - v_f) * decay_half), k_f * (v_b + (a_b - v_b) * decay_half)
    f1f, f1b = k_f * (v_f + (a_f - v_f) * decay), k_f * (v_b + (a_b - v_b) * decay)
    _accel(x, f0f, f0b, c, k1)
    for i in range(3):
        tmp[i] = x[i] + 0.5 * h * x[3 + i]
        tmp[3 + i] = x[3 + i] + 0.5 * h * k1[i]
    _accel(tmp, fmf, fmb, c, k2)
    for i in range(3):
        tmp[i] = x[i] + 0.5 * h * (x[3 + i] + 0.5 * h * k1[i])
        tmp[3 + i] = x[3 + i] + 0.5 * h * k2[i]
    _accel(tmp, fmf, fmb, c, k3)
    for i in range(3):
        tmp[i] = x[i] + h * (x[3 + i] + 0.5 * h * k2[i])
        tmp[3 + i] = x[3 + i] + h * k3[i]
    _accel(tmp, f1f, f1b, c, k4)
    for i in range(3):
        v1 = x[3 + i] + 0.5 * h * k1[i]
        v2 = x[3 + i] + 0.5 * h * k2[i]
        v3 = x[3 + i] + h * k3[i]
        x[i] += h / 6.0 * (x[3 + i] + 2.0 * v1 + 2.0 * v2 + v3)
        x[3 + i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(cache=True, fastmath=False)
def simulate_segments(c, tau_s, h, volts, lags, starts, lengths, x0, out):  # pragma: no cover
    """Angles of each segment from its initial state.

    c: constants (:data:`CONSTANTS`); tau_s: thrust lag [s] (0: none); h: sample period [s];
    volts: (n x 2) applied voltages [V], held from sample k to k+1; lags: (n x 2) the lag
    states at every sample [V]; segment s starts at sample starts[s], runs lengths[s] samples from
    x0[s] (6); out: (n x 3) angles, written at each segment's samples."""
    k_f = c[12]
    if tau_s > 0.0:
        decay, decay_half = math.exp(-h / tau_s), math.exp(-0.5 * h / tau_s)
    else:
        decay, decay_half = 0.0, 0.0
    x = np.empty(6)
    k1, k2, k3, k4, tmp = np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(6)
    for s in range(starts.shape[0]):
        for i in range(6):
            x[i] = x0[s, i]
        k = starts[s]
        for j in range(lengths[s]):
            out[k + j, 0], out[k + j, 1], out[k + j, 2] = x[0], x[1], x[2]
            if j + 1 < lengths[s]:
                v_f, v_b = volts[k + j, 0], volts[k + j, 1]
                a_f, a_b = (lags[k + j, 0], lags[k + j, 1]) if tau_s > 0.0 else (v_f, v_b)
                _step(x, a_f, a_b, v_f, v_b, decay_half, decay, k_f, h, c,
                      k1, k2, k3, k4, tmp)


@njit(cache=True)
def lag_states(volts, tau_s, h, a0f, a0b):  # pragma: no cover - compiled
    """The thrust-lag states (n x 2) [V] at every sample under the held ``volts``, from (a0f, a0b)."""
    n = volts.shape[0]
    out = np.empty((n, 2))
    decay = math.exp(-h / tau_s) if tau_s > 0.0 else 0.0
    af, ab = a0f, a0b
    for k in range(n):
        out[k, 0], out[k, 1] = af, ab
        af = volts[k, 0] + (af - volts[k, 0]) * decay
        ab = volts[k, 1] + (ab - volts[k, 1]) * decay
    return out


def constants(params) -> np.ndarray:
    """The kernels' constants (:data:`CONSTANTS`) of a :class:`heli_twin.params.HeliParams`."""
    p = params
    d = p.damping
    return np.array([p.l_a, p.l_w, p.l_h, p.m_t, p.m_f - p.m_b, p.m_w, p.ads_static_mass_kg, p.ads_center_m,
                     p.g, d["elevation"], d["pitch"], d["travel"], p.k_f], dtype=float)


def lag_of(params) -> float:
    """The thrust lag the twin models for ``params`` [s] (0 when it models none)."""
    from heli_twin.model import modelled_lag

    return float(params.motor_tau_s) if modelled_lag(params) else 0.0


def simulate(params, x0, volts, sample_period_s: float | None = None) -> np.ndarray:
    """Angles (n x 3, rad) of the rig ``params`` from state ``x0`` (paper order, rad and rad/s)
    under the applied voltages ``volts`` (n x 2) [V], the lag starting at volts[0]."""
    volts = np.ascontiguousarray(volts, dtype=float)
    h = float(sample_period_s or params.sample_period_s)
    tau = lag_of(params)
    lags = lag_states(volts, tau, h, volts[0, 0], volts[0, 1])
    out = np.empty((len(volts), 3))
    simulate_segments(constants(params), tau, h, volts, lags, np.array([0]), np.array([len(volts)]),
                      np.asarray(x0, dtype=float).reshape(1, 6), out)
    return out
