"""Compile generated C with the system compiler and call it from Python through ctypes."""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np

from controllers.errors import CompilerError, InvalidInputError

STRICT = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic")
SANITIZE = ("-fsanitize=address,undefined", "-fno-omit-frame-pointer", "-fno-sanitize-recover=all")


def compiler() -> str:
    """The C compiler: $CC, else ``cc``, ``gcc`` or ``clang`` on the PATH."""
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        found = shutil.which(name) if name else None
        if found:
            return found
    raise CompilerError("no C compiler found: install one (apt-get install gcc) or set CC")


def compile_c(sources: list[str | Path], output: str | Path, *, shared: bool = True,
              flags: tuple[str, ...] = STRICT, extra: tuple[str, ...] = ()) -> Path:
    """Compile ``sources`` into ``output`` (a shared object, or an executable with shared=False)."""
    output = Path(output)
    cmd = [compiler(), *flags, *extra, *(("-shared", "-fPIC") if shared else ()),
           *map(str, sources), "-o", str(output), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise CompilerError(f"{' '.join(cmd)} failed:\n{proc.stderr[-4000:]}")
    return output


class CLaw:
    """A compiled ``PREFIX_evaluate`` called from Python: ``law(theta) -> (region, u)``."""

    def __init__(self, library: str | Path, prefix: str, n_theta: int, n_u: int,
                 real: str = "double") -> None:
        self._lib = ctypes.CDLL(str(library))
        self.dtype = np.float64 if real == "double" else np.float32
        ptr = ctypes.POINTER(ctypes.c_double if real == "double" else ctypes.c_float)
        self._fn = getattr(self._lib, f"{prefix}_evaluate")
        self._fn.argtypes = [ptr, ptr]
        self._fn.restype = ctypes.c_int
        self._ptr = ptr
        self.n_theta, self.n_u = n_theta, n_u
        self._u = np.zeros(n_u, dtype=self.dtype)

    def __call__(self, theta) -> tuple[int, np.ndarray]:
        th = np.ascontiguousarray(theta, dtype=self.dtype)
        if th.size != self.n_theta:
            raise InvalidInputError(f"theta must have {self.n_theta} entries, got {th.size}")
        r = self._fn(th.ctypes.data_as(self._ptr), self._u.ctypes.data_as(self._ptr))
        return int(r), self._u.astype(float)

    def function(self, name: str, restype, *argtypes):
        """Another function of the same library (e.g. a controller step around the law)."""
        fn = getattr(self._lib, name)
        fn.restype, fn.argtypes = restype, list(argtypes)
        return fn
