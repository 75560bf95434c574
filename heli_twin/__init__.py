"""heli-twin: a MuJoCo digital twin of the Quanser 3-DOF helicopter, run under explicit MPC."""

from heli_twin.params import HeliParams

__all__ = ["HeliParams"]
__version__ = "0.1.0"
