import logging
import math

import numpy as np
import pytest

from controllers.errors import InvalidInputError, ShapeError, UnknownNameError
from heli_twin.twin import HeliPlant


@pytest.fixture(scope="module")
def plant():
    return HeliPlant("paper")


def test_reset_rest_and_state(plant):
    plant.reset()
    x = plant.state()
    assert x.shape == (6,)
    assert math.degrees(x[0]) == pytest.approx(-27.5, abs=1e-6)
    plant.reset([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    np.testing.assert_allclose(plant.state(), [0.1, 0.2, 0.3, 0.4, 0.5, 0.6])


def test_step_applies_vop_plus_u(plant):
    plant.reset(np.zeros(6))
    plant.step([1.0, -0.5], 0.01)
    np.testing.assert_allclose(plant.voltages(), [plant.v_op + 1.0, plant.v_op - 0.5])
    assert plant.time == pytest.approx(0.01)


def test_amplifier_saturates(plant):
    plant.reset(np.zeros(6))
    plant.step([100.0, -100.0], 0.002)
    np.testing.assert_allclose(plant.voltages(), [24.0, -24.0])


@pytest.mark.parametrize("u", [[np.nan, 0], [0, np.inf], [1, 2, 3], "ab"])
def test_bad_inputs_are_refused(plant, u):
    with pytest.raises((InvalidInputError, ShapeError)):
        plant.step(u, 0.01)


def test_duration_must_be_whole_steps(plant):
    with pytest.raises(ValueError, match="whole number of physics steps"):
        plant.step([0, 0], 0.0015)
    with pytest.raises(InvalidInputError):
        plant.reset([0, 0, 0, 0, np.nan, 0])


def test_push_knocks_elevation_and_travel_then_ends(plant):
    plant.reset(np.zeros(6))
    plant.push([0, 0, 0, 0, -2.0, 1.5], 0.1)  # world torque: elevation up (-y axis), travel +z
    plant.step([0, 0], 0.2)
    x = plant.state()
    assert x[3] > 0.05 and x[5] > 0.05
    assert not plant.data.xfrc_applied.any()
    with pytest.raises(UnknownNameError):
        plant.push([0] * 6, 0.1, body="nope")


def test_ads_follows_command_at_limited_speed():
    plant = HeliPlant("paper", ads_installed=True)
    plant.reset(np.zeros(6))
    plant.set_ads(0.1)
    speeds = []
    for _ in range(100):
        before = plant.ads_position()
        plant.step([0, 0], 0.02)
        speeds.append((plant.ads_position() - before) / 0.02)
    assert max(speeds) <= plant.params.ads_speed_limit_mps * 1.05
    assert plant.ads_position() == pytest.approx(0.1, abs=2e-3)


def test_ads_not_installed_is_a_clear_error(plant):
    with pytest.raises(InvalidInputError, match="not installed"):
        plant.set_ads(0.1)


@pytest.mark.parametrize("profile", ["paper", "lab"])
def test_constraint_gating_changes_nothing(profile):
    """Skipping the constraint pipeline far from the stops and table is exact."""
    runs = []
    for gate in (True, False):
        p = HeliPlant(profile)
        p.gate_constraints = gate
        p.reset([-0.3, 0.2, 0, -0.2, -1.0, 0])
        rng = np.random.default_rng(3)
        traj = []
        for i in range(150):  # falls onto the table, bounces, is lifted again
            u = [-4.0, -3.0] if i < 50 else rng.uniform(-2, 8, 2)
            p.step(u, 0.02)
            traj.append(p.state())
        runs.append(np.array(traj))
    assert np.degrees(runs[1][:, 0]).min() < -27.0  # the table was reached
    np.testing.assert_allclose(runs[0], runs[1], atol=1e-9)


@pytest.mark.parametrize("profile", ["paper", "lab"])
def test_held_samples_in_one_call_equal_sample_by_sample(profile):
    """hold_samples (the loop's path for a held input, constant or fed back from each sample's
    state) gives the states of sample_step and state_into called per sample, bit for bit: onto
    the table, lifted, pushed."""
    def fed(row):
        return 1.0 + 3.0 * math.cos(row[0]), 2.0 - row[1]

    runs = []
    for block in (False, True):
        p = HeliPlant(profile)
        p.reset([-0.3, 0.2, 0, -0.2, -1.0, 0])
        rng = np.random.default_rng(3)
        states = np.empty((40 * 25, 6))
        for i in range(40):  # holds of 25 samples
            u = (-4.0, -3.0) if i < 20 else tuple(rng.uniform(-2, 8, 2))
            feedback = fed if i % 3 == 0 and i >= 20 else None
            if i == 30:
                p.push([0.0, 0.0, 0.0, 0.0, -1.5, 1.0], 0.07)
            rows = states[25 * i:25 * (i + 1)]
            p.state_into(rows[0])
            if block:
                p.hold_samples(rows, u, feedback)
            else:
                for j in range(25):
                    if j:
                        p.state_into(rows[j])
                    p.sample_step(*(u if feedback is None else feedback(rows[j])))
        runs.append(states)
    assert np.degrees(runs[0][:, 0]).min() < -27.0  # the table was reached
    np.testing.assert_array_equal(runs[0], runs[1])


def test_mujoco_warnings_go_to_logging_and_the_run_record_not_a_log_file(tmp_path, monkeypatch, caplog):
    """A diverged state makes MuJoCo warn: the warning reaches ``logging`` and the plant's count,
    and no MUJOCO_LOG.TXT appears in the working folder."""
    monkeypatch.chdir(tmp_path)
    plant = HeliPlant("paper")
    assert plant.mujoco_warnings() == {}
    plant.data.qvel[0] = 1e20  # beyond MuJoCo's largest valid value: it warns and resets
    with caplog.at_level(logging.WARNING, logger="heli_twin.mujoco"):
        plant.step((0.0, 0.0), plant.dt)
    assert plant.mujoco_warnings().get("mjWARN_BADQVEL", 0) >= 1
    assert any("MuJoCo:" in r.getMessage() for r in caplog.records)
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    plant.reset()
    assert plant.mujoco_warnings() == {}
