"""heli-twin: a MuJoCo digital twin of the Quanser 3-DOF helicopter, run under explicit MPC.

Importing the package has no side effects: the OpenGL backend is chosen by the code that
renders (``heli_twin.gl.choose``), and nothing heavy is loaded until it is used.
"""

from controllers.errors import ControlError as HeliTwinError
from heli_twin.params import HeliParams

__all__ = ["HeliParams", "HeliTwinError"]
__version__ = "0.1.0"
