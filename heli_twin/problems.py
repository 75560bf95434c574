"""The paper's two MPC problems on the helicopter model (section 3.3), as MPC specs.

Regulation (3.3.1): |u| <= 24 V, |x| <= [27.5 deg, 60 deg, 360 deg, 45 deg/s x 3],
Q = diag(100, 1, 10, 0, 0, 2) (the paper prints "diag([100110002])"), R = 0.05 I,
Ts = 0.5 s, N = 1, terminal cost the discrete LQR solution (P = Q as an option).
Tracking (3.3.2): Delta-u form, theta = [x, u(k-1), y_ref] (11 entries), the same Q
on the error and R on Delta u, the same bounds, Ts = 0.5 s, N = 2.
"""

from __future__ import annotations

import numpy as np

from controllers.mpc import MPCSpec, regulation, tracking
from heli_twin.design import TS, U_BOUND, X_BOUND, Q, R
from heli_twin.linear import LinearModel
from heli_twin.params import HeliParams

__all__ = ["TS", "U_BOUND", "X_BOUND", "Q", "R", "regulation_spec", "tracking_spec"]


def regulation_spec(params: HeliParams | None = None, ts: float = TS, horizon: int = 1,
                    terminal_cost: str = "lqr", terminal_set: bool = False) -> MPCSpec:
    lin = LinearModel.from_params(params or HeliParams.profile("paper"), ts)
    u = np.full(2, U_BOUND)
    return regulation(lin.a, lin.b, Q, R, horizon, -X_BOUND, X_BOUND, -u, u,
                      terminal_cost=terminal_cost, terminal_set=terminal_set)


def tracking_spec(params: HeliParams | None = None, ts: float = TS, horizon: int = 2) -> MPCSpec:
    lin = LinearModel.from_params(params or HeliParams.profile("paper"), ts)
    u = np.full(2, U_BOUND)
    return tracking(lin.a, lin.b, lin.c, Q, R, horizon, -X_BOUND, X_BOUND, -u, u,
                    -X_BOUND[:3], X_BOUND[:3])
