"""heli-twin: a MuJoCo digital twin of the Quanser 3-DOF helicopter, run under explicit MPC."""

from heli_twin.gl import default_backend

default_backend()  # MUJOCO_GL must be set before any module imports mujoco

from heli_twin.params import HeliParams  # noqa: E402

__all__ = ["HeliParams"]
__version__ = "0.1.0"
