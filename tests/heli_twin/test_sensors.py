import math

import numpy as np
import pytest

from heli_twin.params import HeliParams
from heli_twin.sensors import DerivativeFilter, Sensors, quantize


def test_quantization_resolution():
    res = 2 * math.pi / 4096
    q = quantize(np.array([0.4 * res, 0.6 * res, -1.4 * res]), np.array([4096] * 3))
    np.testing.assert_allclose(q, [0.0, res, -res])


def test_derivative_filter_tracks_a_ramp():
    ts = 0.002
    f = DerivativeFilter(20.0, 0.9, ts, n=1)
    f.reset(np.zeros(1))
    rate = None
    for k in range(1, 500):
        rate = f.update(np.array([0.3 * k * ts]))
    assert rate[0] == pytest.approx(0.3, rel=1e-2)  # ZOH of a staircase: a small sampled ripple


def test_lab_sensors_quantize_and_filter():
    s = Sensors(HeliParams.profile("lab"))
    assert not s.ideal
    x = np.array([0.1, 0.05, 1.0, 0.0, 0.0, 0.0])
    s.reset(x)
    y = s.measure(x)
    assert abs(y[0] - 0.1) <= math.pi / 4096
    assert abs(y[2] - 1.0) <= math.pi / 8192
    np.testing.assert_allclose(y[3:], 0.0, atol=1e-12)


def test_paper_sensors_are_ideal():
    s = Sensors(HeliParams.profile("paper"))
    x = np.arange(6.0)
    np.testing.assert_array_equal(s.measure(x), x)
