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


def test_held_sample_path_equals_measure():
    """angles() + advance() (the loop's path between controller calls) give what measure() gives."""
    rng = np.random.default_rng(3)
    xs = np.cumsum(rng.normal(0, 0.01, size=(300, 6)), axis=0)
    lab = HeliParams.profile("lab")
    for params in (lab, lab.replace(sensor_noise_rad=0.002, noise_seed=5)):
        a, b = Sensors(params), Sensors(params)
        a.reset(xs[0])
        b.reset(xs[0])
        ya = [a.measure(x) for x in xs[:250]]
        held = np.array([b.angles(x) for x in xs[:250]], dtype=float)
        np.testing.assert_array_equal(held, np.array(ya)[:, :3])  # the same angles, bit for bit
        b.advance(held)
        np.testing.assert_allclose(b.measure(xs[250]), a.measure(xs[250]), rtol=0, atol=1e-12)


def test_block_of_held_angles_equals_one_at_a_time():
    """angles_many (the loop's path when the plant steps a held input in one call) gives what
    angles gives sample by sample, noise rows included, across a refill of the draws."""
    rng = np.random.default_rng(4)
    xs = np.cumsum(rng.normal(0, 0.01, size=(5000, 6)), axis=0)
    lab = HeliParams.profile("lab")
    for params in (lab, lab.replace(sensor_noise_rad=0.002, noise_seed=5), HeliParams.profile("paper")):
        a, b = Sensors(params), Sensors(params)
        a.reset(xs[0])
        b.reset(xs[0])
        one = np.array([a.angles(x) for x in xs], dtype=float)[:, :3]
        block = np.vstack([b.angles_many(xs[:1]), b.angles_many(xs[1:4500]), b.angles_many(xs[4500:])])
        np.testing.assert_array_equal(block, one)


def test_noise_is_seeded_and_sized():
    x = np.zeros(6)
    p = HeliParams.profile("paper", sensor_noise_rad=0.01, noise_seed=7)
    s1, s2, s3 = Sensors(p), Sensors(p), Sensors(p.replace(noise_seed=8))
    for s in (s1, s2, s3):
        s.reset(x)
    y1 = np.array([s1.measure(x)[:3] for _ in range(5000)])
    y2 = np.array([s2.measure(x)[:3] for _ in range(5000)])
    y3 = np.array([s3.measure(x)[:3] for _ in range(5000)])
    np.testing.assert_array_equal(y1, y2)  # the seed alone decides the noise
    assert not np.array_equal(y1, y3)
    assert np.std(y1) == pytest.approx(0.01, rel=0.05)
    with pytest.raises(ValueError, match="sensor_noise_rad"):
        HeliParams(sensor_noise_rad=-1.0)
