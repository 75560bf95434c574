"""Where offline artifacts (explicit solutions, search trees) are cached.

``HELI_TWIN_CACHE`` when set, else the user cache folder of the platform
(``platformdirs.user_cache_dir("heli-twin")``, e.g. ``~/.cache/heli-twin`` on Linux);
never inside the installed package.  Files are named by the problem's digest, so one
law is solved once per design and shared by every process that asks for it.
"""

from __future__ import annotations

import os
from pathlib import Path

ENV = "HELI_TWIN_CACHE"


def cache_dir() -> Path:
    """The cache folder (not created here; writers create it)."""
    env = os.environ.get(ENV)
    if env:
        return Path(env).expanduser()
    from platformdirs import user_cache_dir

    return Path(user_cache_dir("heli-twin", appauthor=False))
