"""Fixtures shared by both test folders: the paper's two explicit laws as printed (solved once a
session; the tracking law with P = Q, the law PPOPT's figures were measured on)."""

import numpy as np
import pytest

from controllers.explicit import ExplicitMPC
from heli_twin.mpc_problems import regulation_spec, tracking_spec


@pytest.fixture(scope="session")
def reg_empc(tmp_path_factory):
    return ExplicitMPC(regulation_spec(), cache=tmp_path_factory.mktemp("cache") / "reg.npz")


@pytest.fixture(scope="session")
def track_empc(tmp_path_factory):
    ref = lambda t: np.radians([7.5, 0.0, 30.0])  # noqa: E731
    cache = tmp_path_factory.mktemp("cache") / "track.npz"
    return ExplicitMPC(tracking_spec(terminal_cost="q"), ref, cache=cache)


# The files of the default run that take longest, longest first (seconds of a fresh clone's run on
# 2 cores, 2026-12-21, the first compile of the numba kernels included: 119, 112, 108, 107, 49,
# 48, 37, 31, 28). The Makefile runs pytest-xdist with --no-loadscope-reorder, which hands files to
# the workers in this order: the long ones start first and the short ones fill in at the end (on
# xdist's own order, by test count, the 108 s packaging test started last and ran alone for 100 s).
#
# With an empty law cache the paper's tracking law (6 147 regions, about 4.5 minutes to solve and
# to build its tree) is the suite's longest single piece of work, and the page, deploy and claims
# tests wait for it (controllers.build_lock): test_loop.py, which needs it within its first
# minute, goes first, so that the law is built beside the other worker's tests from the start.
LONGEST_FIRST = ("tests/heli_twin/test_loop.py",
                 "tests/controllers/test_preview_blocking.py", "tests/controllers/test_mpqp_solution.py",
                 "tests/heli_twin/test_packaging.py", "tests/heli_twin/test_identify_fit.py",
                 "tests/heli_twin/test_deploy.py", "tests/heli_twin/test_campaigns.py",
                 "tests/controllers/test_codegen.py", "tests/heli_twin/test_pages.py")


def pytest_collection_modifyitems(config, items):
    """The long files first (:data:`LONGEST_FIRST`), every file's tests in their own order."""
    rank = {name: k for k, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.nodeid.split("::", 1)[0], len(rank)))
