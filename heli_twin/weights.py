"""The paper's MPC numbers (section 3.3): its design period, bounds and weights, in one place.

Only numbers (numpy), so that metrics and the command line can read them without
loading the solver stack.  Angles in rad, rates in rad/s, voltages in V.
"""

from __future__ import annotations

import numpy as np

TS = 0.5  #: the paper's controller (design) period [s]
X_BOUND = np.radians([27.5, 60.0, 360.0, 45.0, 45.0, 45.0])  #: |x| bounds [rad, rad/s]
U_BOUND = 24.0  #: |u| bound [V]
Q = np.diag([100.0, 1.0, 10.0, 0.0, 0.0, 2.0])  #: the paper's "diag([100110002])"
#: the projectors of u = [U_f, U_b] on its sum (U_f + U_b lifts the arm) and its difference
#: (U_f - U_b pitches it): R = 0.05 (SUM + DIFF), and ``input_weight`` weighs the two apart
SUM = 0.5 * np.array([[1.0, 1.0], [1.0, 1.0]])
DIFF = 0.5 * np.array([[1.0, -1.0], [-1.0, 1.0]])


def input_weight(r_diff: float, r_sum: float = 0.05) -> np.ndarray:
    """The input weight [1/V^2] with ``r_sum`` on the sum voltage and ``r_diff`` on the difference
    (0.05 and 0.05: the paper's R)."""
    return r_sum * SUM + r_diff * DIFF


R = input_weight(0.05)  #: the paper's input (or Delta-u) weight [1/V^2]: 0.05 I
