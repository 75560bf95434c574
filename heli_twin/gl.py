"""Offscreen OpenGL backends for MuJoCo: OSMesa by default, EGL as the fallback.

Nothing happens at import.  The code that renders (the command line, ``render``) calls
:func:`choose` before it makes a ``mujoco.Renderer``: a ``MUJOCO_GL`` the user set wins;
otherwise OSMesa where its library exists, else EGL.  MuJoCo reads ``MUJOCO_GL`` when it is
first imported; when it was imported earlier without one (say by the twin), :func:`choose`
hands MuJoCo's renderer the chosen backend's context class instead, which works as long as
PyOpenGL has not been loaded for another platform.  Imports nothing heavy.
"""

from __future__ import annotations

import ctypes.util
import os
import sys
from dataclasses import dataclass

from controllers.errors import RenderError
from heli_twin.registry import Registry


@dataclass(frozen=True)
class Backend:
    """An offscreen OpenGL backend: the library it loads and how to install it."""

    name: str
    library: str
    install: str

    def available(self) -> bool:
        return ctypes.util.find_library(self.library) is not None


BACKENDS: Registry[Backend] = Registry("OpenGL backend")
BACKENDS.add("osmesa", Backend("osmesa", "OSMesa", "apt-get install libosmesa6 (Debian/Ubuntu)"))
BACKENDS.add("egl", Backend("egl", "EGL", "apt-get install libegl1 libgl1-mesa-dri (Debian/Ubuntu)"))


def available(backend: str) -> bool:
    """Whether the OpenGL library of ``backend`` can be loaded here."""
    return BACKENDS.get(backend).available()


def default() -> str:
    """The backend :func:`choose` picks when neither the caller nor MUJOCO_GL names one."""
    return "osmesa" if available("osmesa") or not available("egl") else "egl"


def _imported_backend() -> str | None:
    """The backend MuJoCo's renderer was set up with, when mujoco is already imported."""
    if "mujoco" not in sys.modules:
        return None
    from mujoco.rendering.classic import gl_context

    return getattr(gl_context, "_MUJOCO_GL", "") or ""


def _switch_imported(backend: str) -> None:
    """Give an already-imported MuJoCo the context class of ``backend``."""
    platform = os.environ.get("PYOPENGL_PLATFORM")
    if "OpenGL" in sys.modules and platform != backend:
        raise RenderError(f"PyOpenGL was already loaded for {platform or 'the default platform'!r} in this "
                          f"process; set MUJOCO_GL={backend} before starting Python")
    os.environ["PYOPENGL_PLATFORM"] = backend
    from mujoco.rendering.classic import gl_context

    if backend == "osmesa":
        from mujoco.osmesa import GLContext
    else:
        from mujoco.egl import GLContext
    gl_context.GLContext = GLContext
    gl_context._MUJOCO_GL = backend


def choose(backend: str | None = None) -> str:
    """Select ``backend`` (None: MUJOCO_GL if set, else the default) and return the one in force.

    Raises RenderError when the backend's library is missing (saying what to install), or when
    MuJoCo was already imported with another explicit backend.
    """
    if backend is not None:
        BACKENDS.get(backend)  # UnknownNameError listing the valid ones
    env = os.environ.get("MUJOCO_GL", "").lower().strip()
    wanted = backend or env or default()
    if wanted not in BACKENDS:
        raise RenderError(f"MUJOCO_GL={env!r}: offscreen rendering needs one of {', '.join(BACKENDS)}")
    if not available(wanted):
        other = "egl" if wanted == "osmesa" else "osmesa"
        raise RenderError(f"the {wanted} library ({BACKENDS.get(wanted).library}) is not installed: "
                          f"{BACKENDS.get(wanted).install}, or choose --gl {other}")
    imported = _imported_backend()
    if imported is None:
        os.environ["MUJOCO_GL"] = wanted
        os.environ["PYOPENGL_PLATFORM"] = wanted
    elif imported != wanted:
        if imported in BACKENDS:
            raise RenderError(f"MuJoCo was already imported with MUJOCO_GL={imported!r} in this process; "
                              f"set MUJOCO_GL={wanted} before starting Python")
        _switch_imported(wanted)
    return wanted
