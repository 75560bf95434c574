"""The controllers of the experiments, bound to the helicopter (state order, gains, models).

* ``empc``: explicit MPC (regulation or Delta-u tracking law, as the scenario needs);
* ``mpc``: the same MPC solved online by proxsuite;
* ``pid``: Quanser-style cascade, elevation PID -> collective, travel PD -> pitch set-point,
  pitch PD -> differential;
* ``lqr``: Quanser's LQR with integral action on elevation and travel.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from controllers.errors import unknown_name
from controllers.explicit import ExplicitMPC
from controllers.lqr import LQRI
from controllers.online import OnlineMPC
from controllers.pid import CascadePID, Gains
from heli_twin.linear import continuous
from heli_twin.params import HeliParams
from heli_twin.problems import regulation_spec, tracking_spec
from heli_twin.scenarios import Scenario

CONTROLLERS = ("empc", "pid", "lqr", "mpc")
CACHE_DIR = Path(__file__).resolve().parent.parent / ".cache"

#: Cascade gains [Kp, Ki, Kd] (collective and differential in V per rad and V s per rad, the
#: travel loop in rad of pitch per rad).  SPEC 2.4 quotes elevation [10, 0, 5], travel->pitch
#: [2, 0, 2], pitch [20, 0, 2]: on this model those give an elevation loop with damping ratio
#: 0.2 and a pitch loop (0.15) too slow for its travel loop, which oscillates and grows.  Tuned
#: on the linear model: elevation [20, 2, 15] (zeta 0.6, integral for the ADS), travel [1, 0, 2]
#: with the rig's negative sign (positive pitch turns travel negatively), pitch [20, 0, 6]
#: (zeta 0.46, 4x faster than travel), pitch set-point limited to 15 deg.
PID_GAINS = {"elevation": Gains(20.0, 2.0, 15.0), "travel": Gains(-1.0, 0.0, -2.0),
             "pitch": Gains(20.0, 0.0, 6.0)}
PITCH_SETPOINT_LIMIT = math.radians(15.0)
LQR_Q = np.diag([100.0, 1.0, 10.0, 0.0, 0.0, 2.0, 10.0, 0.1])
LQR_R = 0.05 * np.eye(2)


def make(name: str, scenario: Scenario, *, dt: float, params: HeliParams | None = None):
    """A controller for ``scenario`` (``dt``: the period it is called at, s)."""
    params = params or HeliParams.profile("paper")  # the design model is the paper's
    if scenario.ads is not None:
        # the rig as installed: the ADS mass at mid-travel raises T_g (and V_op, the travel
        # coupling) by ~2.2x; a law designed without it is unstable in travel at Ts = 0.5 s
        params = params.replace(ads_installed=True)
    tag = "_ads" if params.ads_installed else ""
    ref = scenario.reference
    if name == "empc":
        if scenario.tracking:
            return ExplicitMPC(tracking_spec(params), ref, cache=CACHE_DIR / f"tracking_N2{tag}.npz")
        return ExplicitMPC(regulation_spec(params), cache=CACHE_DIR / f"regulation_N1{tag}.npz")
    if name == "mpc":
        if scenario.tracking:
            return OnlineMPC(tracking_spec(params), ref)
        return OnlineMPC(regulation_spec(params))
    if name == "pid":
        g = PID_GAINS
        return CascadePID(g["elevation"], g["travel"], g["pitch"], dt=dt, reference=ref,
                          c_pos=0, c_rate=3, o_pos=2, o_rate=5, i_pos=1, i_rate=4, ref_c=0, ref_o=2,
                          inner_limit=PITCH_SETPOINT_LIMIT)
    if name == "lqr":
        a_c, b_c, _ = continuous(params)
        return LQRI(a_c, b_c, LQR_Q, LQR_R, integrate=(0, 2), dt=dt, reference=ref, ref_index=(0, 1, 2))
    raise unknown_name("controller", name, CONTROLLERS)
