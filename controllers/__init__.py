"""Control and optimization: a multi-parametric QP solver, MPC formulations, baselines.

Knows nothing of MuJoCo or of helicopters; ``heli_twin`` imports this package,
never the reverse.
"""

from controllers.errors import ControlError

__all__ = ["ControlError"]
