"""LQR with integral action: a change of gains without a bump."""

import numpy as np
import pytest

from controllers.errors import InvalidInputError
from controllers.lqr import LQRI

A = np.array([[0.0, 1.0], [0.0, -0.2]])
B = np.array([[0.0], [1.5]])


def _lqr(q_scale: float) -> LQRI:
    return LQRI(A, B, np.diag([10.0, 1.0, 2.0]) * q_scale, np.eye(1), integrate=(0,), dt=0.01,
                reference=lambda t: np.array([0.3]), ref_index=(0,))


def test_retune_keeps_the_output_and_then_follows_the_new_gains():
    old, new = _lqr(1.0), _lqr(30.0)
    x = np.array([0.1, -0.4])
    for _ in range(50):
        old(x)
    probe = _lqr(1.0)
    probe._xi = old._xi.copy()
    u_old = probe(x)
    old.retune(new.K, x)
    assert not np.allclose(new.K, probe.K)
    assert old(x) == pytest.approx(u_old, abs=1e-12)  # the same output at the switch
    np.testing.assert_array_equal(old.K, new.K)


def test_retune_refuses_gains_of_another_shape():
    with pytest.raises(InvalidInputError, match="gains must be"):
        _lqr(1.0).retune(np.zeros((2, 3)), np.zeros(2))
