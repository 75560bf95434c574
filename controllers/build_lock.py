"""One builder per cached artifact across processes: an exclusive advisory lock on a file beside it.

Two processes that need the same law (two test workers, a campaign's workers, a user's two
shells) would otherwise both solve it, or both build its search tree, each minutes of CPU on a
machine with an empty cache, and the second would gain nothing.  With the lock the second waits
for the first, then loads what it wrote.  ``fcntl.flock`` is released by the kernel when its
holder exits, so a killed builder leaves no stale lock.  Where ``fcntl`` is missing (Windows), the
folder is read-only or its file system takes no locks, nothing is locked: each process builds for
itself, as before.
"""

from __future__ import annotations

import contextlib
import logging
import os
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TypeVar

log = logging.getLogger(__name__)
T = TypeVar("T")

try:
    import fcntl
except ImportError:  # pragma: no cover - not on POSIX
    fcntl = None  # type: ignore[assignment]


def lock_path(artifact: Path) -> Path:
    """The lock file of ``artifact``: its name with ``.lock`` appended, in its folder."""
    return artifact.with_name(artifact.name + ".lock")


@contextlib.contextmanager
def building(artifact: Path) -> Iterator[None]:
    """Hold the build lock of ``artifact`` (waiting for another process that holds it); the
    caller checks for the artifact again inside, since the other process may have written it."""
    if fcntl is None:
        yield
        return
    artifact = Path(artifact)
    path = lock_path(artifact)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o600)
    except OSError as exc:  # a read-only cache: build without the lock
        log.debug("no build lock at %s: %s", path, exc)
        yield
        return
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            t0 = time.perf_counter()
            log.info("waiting for another process that builds %s", artifact.name)
            fcntl.flock(fd, fcntl.LOCK_EX)
            log.info("waited %.1f s for %s", time.perf_counter() - t0, artifact.name)
        except OSError as exc:  # a file system without locks (some network mounts): build unlocked
            log.debug("no build lock at %s: %s", path, exc)
        yield
    finally:
        os.close(fd)  # closing the descriptor releases the lock


def load_or_build(artifact: Path, load: Callable[[Path], T | None],
                  build: Callable[[Path], T]) -> tuple[T, bool]:
    """(the artifact, whether it was loaded): ``load(path)`` (None where it is missing or refused),
    else, holding the lock, ``load`` again (another process may have written it meanwhile), else
    ``build(path)``, which writes it there."""
    found = load(artifact)
    if found is not None:
        return found, True
    with building(artifact):
        found = load(artifact)
        if found is not None:
            return found, True
        return build(artifact), False
