import math

import pytest

from controllers.errors import ControlError, InvalidInputError, UnknownNameError
from heli_twin.params import HeliParams


def test_paper_derived_quantities_match_spec():
    p = HeliParams.profile("paper")
    assert p.j_elevation == pytest.approx(1.0343, abs=1e-4)  # 1.03425, rounded
    assert p.j_pitch == pytest.approx(0.04518, abs=5e-6)
    assert p.j_travel == pytest.approx(1.0795, abs=1e-4)  # 1.07943, rounded up
    assert p.t_g == pytest.approx(0.6108, abs=5e-5)  # the sign fix: helicopter side heavier
    assert p.v_op == pytest.approx(3.895, abs=5e-4)
    assert p.k_f * p.l_a / p.j_elevation == pytest.approx(0.07581, abs=5e-6)
    assert p.k_f * p.l_h / p.j_pitch == pytest.approx(0.46803, abs=5e-6)
    assert p.t_g / p.j_travel == pytest.approx(0.5658, abs=5e-5)


def test_ads_uninstalled_adds_nothing_installed_shifts_vop():
    p = HeliParams.profile("paper")
    assert p.ads_static_mass_kg == 0.0
    q = p.replace(ads_installed=True)
    extra = q.ads_mass_kg * q.g * q.ads_center_m
    assert q.t_g == pytest.approx(p.t_g + extra, rel=1e-12)
    assert q.v_op > p.v_op


def test_lab_profile_values():
    lab = HeliParams.profile("lab")
    assert lab.c_travel == 0.274 and lab.c_elevation == 0.053 and lab.c_pitch == 0.048
    assert lab.motor_tau_s == 0.1
    assert lab.encoder_counts == (4096, 4096, 8192)
    assert math.degrees(lab.pitch_limit_rad) == pytest.approx(32.0)
    assert lab.damping["travel"] == pytest.approx(0.274 * lab.j_travel)


def test_unknown_profile_lists_valid_ones():
    with pytest.raises(UnknownNameError, match="lab, paper"):
        HeliParams.profile("moon")


@pytest.mark.parametrize("field,value", [("m_w", -1.0), ("l_a", 0.0), ("k_f", float("nan")),
                                         ("c_travel", -0.1), ("physics_dt_s", float("inf"))])
def test_invalid_values_name_the_field(field, value):
    with pytest.raises(InvalidInputError, match=field):
        HeliParams.profile("paper", **{field: value})


def test_flipped_plant_is_refused_with_a_hint():
    with pytest.raises(InvalidInputError, match="heavier"):
        HeliParams(m_w=3.0)


def test_sample_period_must_be_multiple_of_physics_step():
    with pytest.raises(ValueError, match="whole multiple"):
        HeliParams(physics_dt_s=0.0015)


def test_errors_share_one_base():
    with pytest.raises(ControlError):
        HeliParams.profile("paper").replace(not_a_field=1)
