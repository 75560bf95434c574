"""``docs/benchmarks.md`` written by the run itself: each subject's output, as printed, into its
own block, with the machine and the versions that produced it (no hand-typed figures)."""

from __future__ import annotations

import contextlib
import io
import os
import platform
import sys
import time
from importlib import metadata
from pathlib import Path

from heli_twin import docblocks

DOC = Path(__file__).resolve().parents[1] / "docs" / "benchmarks.md"
PACKAGES = ("numpy", "scipy", "numba", "mujoco", "proxsuite", "daqp", "highspy", "dask", "ppopt")


class _Tee(io.TextIOBase):
    def __init__(self, *streams) -> None:
        self.streams = streams

    def write(self, text: str) -> int:
        for stream in self.streams:
            stream.write(text)
        return len(text)

    def flush(self) -> None:
        for stream in self.streams:
            stream.flush()


def machine() -> str:
    """One line: CPU model, cores, the CPU flags that change the arithmetic, Python and versions."""
    model = platform.processor() or platform.machine()
    flags = set()
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name") and model in ("", platform.machine()):
                model = line.split(":", 1)[1].strip()
            if line.startswith("flags"):
                flags = set(line.split(":", 1)[1].split())
    simd = "/".join(f for f in ("avx2", "avx512f", "fma") if f in flags) or "none of avx2/avx512f/fma"
    versions = []
    for name in PACKAGES:
        with contextlib.suppress(metadata.PackageNotFoundError):
            versions.append(f"{name} {metadata.version(name)}")
    return (f"{model}, {os.cpu_count()} cores ({simd}); Python {platform.python_version()}; "
            + ", ".join(versions))


@contextlib.contextmanager
def recorded(name: str, doc: Path = DOC):
    """Run the body with its output printed and kept; then write it into block ``bench-NAME`` of
    ``doc`` (when the file has that block) with the date, the machine and the run time."""
    kept = io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(_Tee(sys.stdout, kept)):
        yield
    text = (f"Run {time.strftime('%Y-%m-%d')} in {time.perf_counter() - t0:.0f} s on {machine()}.\n\n"
            f"```\n{kept.getvalue().strip()}\n```")
    try:
        docblocks.write(doc, f"bench-{name}", text)
    except (OSError, ValueError) as exc:
        print(f"(not written to {doc}: {exc})", file=sys.stderr)
