"""identify on rigs whose truth we know: rigs drawn at random around ``lab`` (none of them the rig
the code was written on), the excitation rehearsed on each rig's twin with the lab's encoders,
then the fit."""

import math

import numpy as np
import pytest

from controllers.errors import DataError, InvalidInputError
from heli_twin.identify.experiment import SAFE, Experiment, rehearse
from heli_twin.identify.fit import DERIVED, FREE, identify
from heli_twin.params import HeliParams

LAB = HeliParams.profile("lab")
RIGS = 10
WITHIN_1PCT = ("T_g", "K_f L_a / J_eps", "K_f L_h / J_p")
WITHIN_5PCT = ("motor_tau_s", "c_elevation", "c_pitch", "c_travel")


def _rig(seed: int) -> HeliParams:
    """Masses and K_f +-10 %, lag 0.03-0.15 s, dampings +-50 % (redrawn while T_g < 30 % of nominal)."""
    rng = np.random.default_rng(seed)

    def u(a):
        return 1 + rng.uniform(-a, a)

    while True:
        masses = {"m_f": LAB.m_f * u(0.1), "m_b": LAB.m_b * u(0.1), "m_w": LAB.m_w * u(0.1)}
        if LAB.g * ((masses["m_f"] + masses["m_b"]) * LAB.l_a - masses["m_w"] * LAB.l_w) > 0.3 * LAB.t_g:
            break
    return LAB.replace(**masses, k_f=LAB.k_f * u(0.1), motor_tau_s=rng.uniform(0.03, 0.15),
                       c_elevation=LAB.c_elevation * u(0.5), c_pitch=LAB.c_pitch * u(0.5),
                       c_travel=LAB.c_travel * u(0.5))


def _truth(rig: HeliParams, name: str) -> float:
    return getattr(rig, name) if name in FREE else DERIVED[name][1](rig)


@pytest.fixture(scope="module")
def fits():
    out = []
    for k in range(RIGS):
        rig = _rig(7000 + k)
        reh = rehearse(Experiment(seed=k), rig, design=LAB)  # the LQR designed on nominal, as on a real rig
        out.append((rig, reh, identify(reh.log, LAB, measured={"m_w": rig.m_w})))
    return out


def test_identified_values_are_within_the_targets(fits):
    for rig, reh, ident in fits:
        assert reh.safe, reh.peaks
        for name in WITHIN_1PCT:
            assert ident.estimates[name]["value"] == pytest.approx(_truth(rig, name), rel=0.01), name
        for name in WITHIN_5PCT:
            assert ident.estimates[name]["value"] == pytest.approx(_truth(rig, name), rel=0.05), name
        assert ident.params.m_w == rig.m_w  # the weighed input, as given
        assert max(ident.nrmse.values()) < 0.05  # validation windows the fit did not see


def test_true_values_fall_in_the_intervals_for_90_percent_of_the_rigs(fits):
    for name in (*FREE, *DERIVED):
        inside = sum(ident.estimates[name]["low"] <= _truth(rig, name) <= ident.estimates[name]["high"]
                     for rig, _, ident in fits)
        assert inside >= math.ceil(0.9 * RIGS), f"{name}: {inside} of {RIGS}"


def test_the_rehearsal_keeps_the_safe_bounds_and_the_fit_is_fast(fits):
    for _, reh, ident in fits:
        assert reh.peaks["eps_deg"] <= math.degrees(SAFE["eps_rad"])
        assert reh.peaks["p_deg"] <= math.degrees(SAFE["p_rad"])
        assert reh.peaks["volts"] <= SAFE["volts"] and reh.peaks["clips"] == 0
        assert ident.iterations < 30  # converged before the iteration limit


def test_a_quiet_log_names_what_it_does_not_excite():
    quiet = Experiment(eps_amp_rad=0.0, travel_amp_rad=0.0, collective_V=0.0, differential_V=0.0,
                       duration_s=30)
    reh = rehearse(quiet, LAB)
    with pytest.raises(DataError, match="does not excite") as err:
        identify(reh.log, LAB)
    assert "motor_tau_s" in str(err.value)


def test_a_log_that_never_leaves_the_table_is_refused():
    reh = rehearse(Experiment(duration_s=20), LAB)
    log = reh.log.window(0, len(reh.log.t))
    log.angles = np.tile([LAB.elevation_min_rad, 0.0, 0.0], (len(log.t), 1))
    with pytest.raises(DataError, match="never leaves the table"):
        identify(log, LAB)


def test_a_weighed_counterweight_heavier_than_the_nominal_pods_hold_still_starts_a_fit():
    """m_w = 2.1 kg with lab's pods is no rig (T_g < 0); the fit's start moves the pods instead."""
    from heli_twin.identify.fit import _with_measured

    with pytest.raises(Exception, match="heavier one"):
        LAB.replace(m_w=2.1)
    start = _with_measured(LAB, {"m_w": 2.1, "l_a": 0.65})
    assert start.m_w == 2.1 and start.l_a == 0.65
    assert start.t_g == pytest.approx(LAB.t_g, rel=1e-12)
    assert start.m_f / start.m_b == pytest.approx(LAB.m_f / LAB.m_b)


@pytest.mark.parametrize("ratio", [0.32, 2.55])
def test_a_rig_far_from_the_design_is_trimmed_and_survives(ratio):
    """T_g at 0.32x and 2.55x the design's (pods +-5 %, counterweight as nominal): the trim at the
    end of the lift-off picks the gains of the nearest ratio; under the design's gains a 2.5x rig
    swings its pitch past the safe 25 deg (26 deg in 90 s; a 3x rig to the stop at 32 deg)."""
    from heli_twin.identify.experiment import TRIM_RATIOS

    rig = LAB.with_gravity_torque(ratio * LAB.t_g)
    assert rig.t_g == pytest.approx(ratio * LAB.t_g, rel=1e-12) and rig.m_w == LAB.m_w
    reh = rehearse(Experiment(seed=1, duration_s=40), rig, design=LAB)
    assert reh.log.meta["trim"] == min(TRIM_RATIOS, key=lambda c: abs(math.log(c / ratio)))
    assert reh.safe, reh.peaks


def test_with_gravity_torque_refuses_to_be_given_the_pods_it_sets():
    with pytest.raises(InvalidInputError, match="sets m_f and m_b itself"):
        LAB.with_gravity_torque(LAB.t_g, m_f=0.7)
