"""The offset-free EMPC in the loop: no offset under a plant/model mismatch, travel tracking,
the explicit tracking law against the online QP of the same augmented problem."""

import math
import warnings

import numpy as np
import pytest

from heli_twin import baselines, loop, scenarios
from heli_twin.params import HeliParams
from heli_twin.twin import HeliPlant


def _final_offsets_deg(traj, last_s=5.0):
    k = traj.t >= traj.t[-1] - last_s
    err = traj.x[k][:, [0, 2]] - traj.ref[k][:, [0, 2]]
    return np.degrees(np.abs(err).max(axis=0))


def test_no_offset_under_model_mismatch():
    """The twin has a 2 % lighter counterweight and a 5 % stronger thrust constant than the design
    model (its gravity moment T_g is 28 % larger; V_op comes from the design model): after 35 s
    the offset-free law holds eps and lambda within 0.05 deg, the plain law leaves 3.3 deg on eps."""
    sc = scenarios.get("regulation")
    rig = HeliParams.profile("paper")
    rig = rig.replace(m_w=rig.m_w * 0.98, k_f=rig.k_f * 1.05)
    runs = {}
    for label, design in (("offset-free", baselines.MPCDesign()),
                          ("plain", baselines.MPCDesign(offset_free=False))):
        ctrl = baselines.make("empc", sc, design=design)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            runs[label] = loop.run(sc, ctrl, plant=HeliPlant(rig), duration_s=40.0)
        assert runs[label].meta["v_op_source"] == "controller"
        assert runs[label].meta["v_op"] == pytest.approx(HeliParams.profile("paper").v_op)
    eps_off, lam_off = _final_offsets_deg(runs["offset-free"])
    assert eps_off <= 0.05 and lam_off <= 0.05
    assert _final_offsets_deg(runs["plain"])[0] > 1.0  # the mismatch reaches the loop


def test_tracking_follows_both_axes_on_the_twin():
    """33 s of the tracking experiment: the first two travel steps settle within 2 deg in at most
    8 s, every elevation step overshoots at most 2 deg."""
    sc = scenarios.get("tracking")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        traj = loop.run(sc, baselines.make("empc", sc), plant="twin", duration_s=33.0)
    axes = traj.metrics()["axes"]
    travel = axes["travel"]["steps"]
    assert len(travel) == 2 and all(s["settle_2deg_s"] is not None and s["settle_2deg_s"] <= 8.0
                                    for s in travel)
    assert max(s["overshoot_deg"] for s in axes["elevation"]["steps"]) <= 2.0
    assert abs(travel[1]["size_deg"]) == pytest.approx(60.0, abs=1.0)


def test_explicit_offset_free_tracking_equals_online():
    sc = scenarios.get("tracking")
    empc, mpc = baselines.make("empc", sc), baselines.make("mpc", sc)
    assert dict(empc.layout) == {"x": 6, "u_prev": 2, "preview": 4, "d": 3}  # the coming set points
    prob = empc.problem
    rng = np.random.default_rng(4)
    pts = [th for th in rng.uniform(prob.theta_lb, prob.theta_ub, size=(20_000, prob.p))
           if empc.solution.locate(th) >= 0][:300]
    assert len(pts) >= 100
    for th in pts:
        v, region = empc.first_move(th)
        assert region >= 0
        np.testing.assert_allclose(v, mpc.first_move(th), atol=1e-6)


def test_thrust_map_keeps_the_lift_of_the_linear_model():
    from heli_twin.compensation import ThrustCompensation

    v_op = HeliParams.profile("paper").v_op
    mapped = ThrustCompensation(v_op)((1.0, -0.5), (math.radians(10.0), math.radians(30.0), 0.0))
    lift = (2 * v_op + sum(mapped)) * math.cos(math.radians(30.0))
    assert lift == pytest.approx(2 * v_op * math.cos(math.radians(10.0)) + 0.5, abs=1e-12)
    assert mapped[0] - mapped[1] == pytest.approx(1.5, abs=1e-12)


def test_held_thrust_map_is_the_map_bit_for_bit():
    """The loop's hot path (ThrustCompensation.held) gives exactly what the map gives."""
    import numpy as np

    from heli_twin.compensation import ThrustCompensation

    comp = ThrustCompensation(3.9)
    rng = np.random.default_rng(2)
    for u in rng.uniform(-5, 5, size=(20, 2)):
        mapped = comp.held(u)
        for y in rng.uniform(-1.6, 1.6, size=(50, 3)):
            assert mapped(y) == comp(u, y)
