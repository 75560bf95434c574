"""Offscreen OpenGL backend for MuJoCo: OSMesa by default, EGL as the fallback.

MuJoCo reads ``MUJOCO_GL`` once, when it is first imported; :func:`default_backend`
runs from ``heli_twin/__init__`` before any module of the package imports mujoco,
and the command line may choose again before it does.  Imports nothing heavy.
"""

from __future__ import annotations

import ctypes.util
import os
import sys

from controllers.errors import RenderError, unknown_name

BACKENDS = ("osmesa", "egl")
_LIBS = {"osmesa": "OSMesa", "egl": "EGL"}
_INSTALL = {"osmesa": "apt-get install libosmesa6 (Debian/Ubuntu)",
            "egl": "apt-get install libegl1 libgl1-mesa-dri (Debian/Ubuntu)"}


def available(backend: str) -> bool:
    return ctypes.util.find_library(_LIBS[backend]) is not None


def default_backend() -> None:
    """Set MUJOCO_GL (unless the user did) to osmesa where its library exists, else egl."""
    if "MUJOCO_GL" not in os.environ:
        os.environ["MUJOCO_GL"] = "osmesa" if available("osmesa") or not available("egl") else "egl"
    if os.environ["MUJOCO_GL"] == "osmesa":
        os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")


def choose(backend: str | None) -> str:
    """Select ``backend`` (or keep the default) and return the backend in force.

    Raises RenderError when mujoco was already imported with another backend, or when
    the backend's library is missing (saying what to install).
    """
    if backend is not None and backend not in BACKENDS:
        raise unknown_name("OpenGL backend", backend, BACKENDS)
    current = os.environ.get("MUJOCO_GL", "")
    if backend is not None and backend != current:
        if "mujoco" in sys.modules:
            raise RenderError(f"MuJoCo was already imported with MUJOCO_GL={current!r} in this process; "
                              f"set MUJOCO_GL={backend} before starting Python")
        os.environ["MUJOCO_GL"] = backend
        os.environ["PYOPENGL_PLATFORM"] = backend
        current = backend
    if current not in BACKENDS:
        raise RenderError(f"MUJOCO_GL={current!r}: offscreen rendering needs one of {', '.join(BACKENDS)}")
    if not available(current):
        raise RenderError(f"the {current} library ({_LIBS[current]}) is not installed: {_INSTALL[current]}, "
                          f"or choose --gl {'egl' if current == 'osmesa' else 'osmesa'}")
    return current
