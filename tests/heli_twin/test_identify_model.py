"""The closed-form rigid-body model of identify is the twin's own dynamics (MuJoCo's), not an
approximation: open-loop runs agree to round-off."""

import numpy as np
import pytest

from heli_twin.identify.rigid import simulate
from heli_twin.params import HeliParams
from heli_twin.twin import HeliPlant


@pytest.mark.parametrize("overrides", [
    {},  # the paper: no lag, no damping
    {"motor_tau_s": 0.07, "c_travel": 0.3, "c_elevation": 0.06, "c_pitch": 0.04},
    {"m_f": 0.76, "m_b": 0.66, "m_w": 1.95, "k_f": 0.125, "motor_tau_s": 0.12},  # unequal pods
])
def test_open_loop_runs_agree_with_mujoco(overrides):
    params = HeliParams.profile("paper").replace(**overrides)
    plant = HeliPlant(params)
    x0 = np.array([0.1, 0.05, 0.2, 0.3, -0.2, 0.4])
    plant.reset(x0)
    rng = np.random.default_rng(3)
    n = 1000  # 2 s at 500 Hz, voltages changing at every sample
    volts = params.v_op + np.cumsum(rng.normal(0, 0.05, (n, 2)), axis=0)
    volts[0] = params.v_op  # the twin's lag starts at V_op
    states = np.empty((n, 6))
    for k in range(n):
        states[k] = plant.state()
        plant.step(volts[k] - params.v_op, params.sample_period_s)
    angles = simulate(params, x0, volts)
    assert np.ptp(states[:, :3], axis=0).min() > 0.2  # the run moves every axis
    np.testing.assert_allclose(angles, states[:, :3], atol=1e-6)
