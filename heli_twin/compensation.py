"""The static part of the rig that the linear design model leaves out: the thrust's projection.

The linear model (paper eq. 3) lifts the arm with K_f L_a (U_f + U_b) and holds it with
2 V_op at eps = 0.  On the rig the thrust turns with the pitch (its elevation moment is
K_f L_a (2 V_op + c) cos p) and the gravity moment is T_g cos eps.  This map chooses the
collective c' = U_f + U_b so that the rig's elevation moment is the linear model's:

    (2 V_op + c') cos p = 2 V_op cos eps + c

at every sample, from the measured eps and p; the differential U_f - U_b is unchanged.
The MPC laws stay exact for their linear problem; the map makes the rig look like it
(travel steps of 60 deg tilt the pitch to 30-45 deg, 13-29 % of the lift).
"""

from __future__ import annotations

import math

_cos = math.cos

#: the map is held at this pitch [rad] beyond it (cos p >= 0.17): past the rig's stops
MAX_PITCH_RAD = math.radians(80.0)


class ThrustCompensation:
    """``(u, y) -> u'``: the inputs [U_f, U_b] (V, relative to ``v_op``) for measured y."""

    def __init__(self, v_op: float) -> None:
        self.v_op = float(v_op)

    def held(self, u):
        """``y -> u'`` for an input ``u`` held over many samples, ``u`` bound once (the loop's hot
        path; :meth:`__call__` is this map applied once)."""
        u0, u1 = float(u[0]), float(u[1])
        c = u0 + u1
        lift = 2.0 * self.v_op

        def mapped(y):
            p = float(y[1])
            if p > MAX_PITCH_RAD:
                p = MAX_PITCH_RAD
            elif p < -MAX_PITCH_RAD:
                p = -MAX_PITCH_RAD
            extra = 0.5 * ((lift * _cos(float(y[0])) + c) / _cos(p) - lift - c)
            return (u0 + extra, u1 + extra)

        return mapped

    def __call__(self, u, y):
        return self.held(u)(y)
