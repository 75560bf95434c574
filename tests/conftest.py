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
