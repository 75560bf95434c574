"""Analytic linear model of the 3-DOF helicopter about hover (paper eq. 3, 5, 8).

State x = [eps, p, lambda, eps_dot, p_dot, lambda_dot] (rad, rad/s), input
u = [U_f, U_b] (V, relative to V_op), output y = [eps, p, lambda] (rad).

    eps_ddot    = (K_f L_a / J_eps) (U_f + U_b)
    p_ddot      = (K_f L_h / J_p)   (U_f - U_b)
    lambda_ddot = -(T_g / J_lambda) p

The travel sign follows the twin's axes (travel about +z, pitch about the arm
towards the body): a positive pitch tilts the thrust towards -y at +x, which
turns the arm the negative way.  Viscous damping of the ``lab`` profile enters
as -c * rate on each axis (zero in ``paper``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers.errors import InvalidInputError
from heli_twin.params import HeliParams


def continuous(params: HeliParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Continuous-time (A_c, B_c, C) of the linearized rig."""
    p = params
    a = np.zeros((6, 6))
    a[0, 3] = a[1, 4] = a[2, 5] = 1.0
    a[5, 1] = -p.t_g / p.j_travel
    a[3, 3], a[4, 4], a[5, 5] = -p.c_elevation, -p.c_pitch, -p.c_travel
    b = np.zeros((6, 2))
    b[3, :] = p.k_f * p.l_a / p.j_elevation
    b[4, :] = np.array([1.0, -1.0]) * p.k_f * p.l_h / p.j_pitch
    c = np.hstack([np.eye(3), np.zeros((3, 3))])
    return a, b, c


def continuous_with_lag(params: HeliParams) -> tuple[np.ndarray, np.ndarray]:
    """(A_c, B_c) with the first-order thrust lag: states [x, V_f, V_b], inputs the commands.

    Equals :func:`continuous` when the profile has no lag (``motor_tau_s = 0``).
    """
    a, b, _ = continuous(params)
    if params.motor_tau_s <= 0:
        return a, b
    rate = 1.0 / params.motor_tau_s
    a_l = np.zeros((8, 8))
    a_l[:6, :6] = a
    a_l[:6, 6:] = b
    a_l[6:, 6:] = -rate * np.eye(2)
    b_l = np.zeros((8, 2))
    b_l[6:] = rate * np.eye(2)
    return a_l, b_l


def zoh(a_c: np.ndarray, b_c: np.ndarray, ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretization of (A_c, B_c) at sample time ``ts`` [s]."""
    if not np.isfinite(ts) or ts <= 0:
        raise InvalidInputError(f"sample time Ts must be a positive number of seconds, got {ts!r}")
    n, m = b_c.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:] = a_c, b_c
    from scipy.linalg import expm  # here, not at import: the command line reads the registries first

    e = expm(big * ts)
    return e[:n, :n], e[:n, n:]


@dataclass(frozen=True)
class LinearModel:
    """The discrete linear model at sample time ``ts`` [s]."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    ts: float

    @classmethod
    def from_params(cls, params: HeliParams, ts: float) -> LinearModel:
        a_c, b_c, c = continuous(params)
        a, b = zoh(a_c, b_c, ts)
        return cls(a, b, c, float(ts))
