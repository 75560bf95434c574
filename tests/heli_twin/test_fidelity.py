"""Every physics-fidelity check, each a test that fails when the physics is wrong."""

import math

import mujoco
import numpy as np
import pytest

from heli_twin import fidelity
from heli_twin.linear import LinearModel
from heli_twin.params import HeliParams
from heli_twin.twin import HeliPlant

PAPER = HeliParams.profile("paper")
LAB = HeliParams.profile("lab")


def _assert_rows(rows):
    assert rows
    for r in rows:
        assert r.passed, f"{r.quantity}: analytic {r.analytic}, twin {r.twin}, error {r.error:.3g}"


def test_hover_holds_within_0p05_deg_for_10_s():
    _assert_rows(fidelity.hover(PAPER))


def test_hover_really_needs_vop():
    """Negative control: 5 % less voltage than V_op does not hover."""
    plant = HeliPlant(PAPER)
    plant.reset(np.zeros(6))
    plant.step([-0.05 * PAPER.v_op] * 2, 2.0)
    assert math.degrees(plant.state()[0]) < -1.0


@pytest.mark.parametrize("profile", [PAPER, LAB])
def test_linearization_matches_analytic_zoh(profile):
    rows = fidelity.linearization(profile)
    assert len(rows) == 6
    _assert_rows(rows)


def test_linearization_paper_entries():
    a, b = HeliPlant(PAPER).linearize(0.05)
    lin = LinearModel.from_params(PAPER, 0.05)
    np.testing.assert_allclose(a, lin.a, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(b, lin.b, rtol=1e-6, atol=1e-9)
    # the travel coupling has the twin's sign: positive pitch turns travel negatively
    assert b[2, 0] - b[2, 1] < 0


def test_step_accelerations():
    _assert_rows(fidelity.step_accelerations(PAPER))


def test_travel_acceleration_at_held_pitch_over_elevations():
    rows = fidelity.travel_at_held_pitch(PAPER)
    assert len(rows) == len(fidelity.TRAVEL_ELEVATIONS_DEG)
    _assert_rows(rows)


def test_energy_is_conserved_without_damping_and_thrust():
    _assert_rows(fidelity.energy_drift(PAPER))


def test_ads_torque_is_m_g_dx_cos_eps():
    _assert_rows(fidelity.ads_torque(PAPER))


def test_resting_pose_on_the_table():
    _assert_rows(fidelity.resting_pose(PAPER))
    _assert_rows(fidelity.resting_pose(LAB))


def test_determinism_same_seed_bit_identical():
    _assert_rows(fidelity.determinism(PAPER))
    _assert_rows(fidelity.determinism(LAB))


def test_table_contact_holds_when_limits_are_off():
    """The table itself (contact) stops the fall near the rest angle, not only the joint limit."""
    plant = HeliPlant(PAPER)
    plant.model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_LIMIT
    plant.reset(np.array([math.radians(-10), 0, 0, 0, 0, 0]))
    plant.step([-PAPER.v_op] * 2, 3.0)
    assert math.degrees(plant.state()[0]) == pytest.approx(-27.5, abs=0.5)
