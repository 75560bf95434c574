import math
import warnings

import numpy as np
import pytest

from controllers.errors import InvalidInputError, UnknownNameError
from heli_twin import baselines, loop, scenarios
from heli_twin.baselines import CONTROLLERS
from heli_twin.metrics import axis_metrics
from heli_twin.params import HeliParams
from heli_twin.plants import PLANTS
from heli_twin.scenarios import SCENARIOS
from heli_twin.trajectory import Trajectory


def short(sc) -> float:
    """A shortened run: 12 s; half an ADS period (10 s) of the ADS; 15 s past a push."""
    start = sc.disturbance_start_s
    if start is None:
        return 12.0
    return start + (0.5 / sc.ads.freq_hz if sc.ads is not None else 15.0)


def _run(name, controller, plant, duration=None, **kw):
    sc = scenarios.get(name)
    ctrl = baselines.make(controller, sc)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return loop.run(sc, ctrl, plant=plant, controller_name=controller,
                        duration_s=duration or short(sc), **kw)


@pytest.mark.parametrize("plant", PLANTS.names())
@pytest.mark.parametrize("controller", CONTROLLERS.names())
@pytest.mark.parametrize("name", SCENARIOS.names())
def test_every_scenario_and_controller_converges(name, controller, plant):
    traj = _run(name, controller, plant)
    assert np.all(np.abs(traj.volts) <= 24.0 + 1e-12)
    assert np.all(np.isfinite(traj.x))
    err = np.degrees(np.abs(traj.x[:, :3] - traj.ref))
    tail = traj.t >= traj.t[-1] - 2.0
    if name == "ads":
        # a persistent disturbance: bounded, not removed (paper remark 17)
        assert err[tail, 0].max() < 10.0, err[tail, 0].max()
        assert np.abs(np.degrees(traj.x[:, 1])).max() < 30.0
    else:
        # elevation on its reference again (travel is judged in the README's claims table)
        assert err[tail, 0].max() < 3.0, err[tail, 0].max()
        assert np.abs(np.degrees(traj.x[tail, 1])).max() < 20.0  # pitch calm again
    assert traj.meta["outside_count"] == 0 or controller != "empc" or name != "regulation"


def test_empc_regulation_matches_the_paper_shape():
    traj = _run("regulation", "empc", "twin", duration=20.0)
    m = traj.metrics()
    assert m["axes"]["elevation"]["overshoot_deg"] < 2.0  # LQR terminal cost: < 1.5 deg linear
    assert m["axes"]["elevation"]["settling_time_s"] < 6.0
    assert m["constraint_violations"] == 0 and m["clip_count"] == 0


def test_same_seed_same_trajectory():
    a = _run("interference", "empc", "twin", duration=22.0)
    b = _run("interference", "empc", "twin", duration=22.0)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.volts, b.volts)


def test_law_every_sample_option_runs_at_500_hz():
    sc = scenarios.get("regulation")
    runs = [loop.run(sc, baselines.make("empc", sc, every_sample=every), plant="linear", duration_s=2.0)
            for every in (True, False)]
    assert runs[0].meta["ctrl_period_s"] == 0.002 and runs[1].meta["ctrl_period_s"] == 0.25
    assert len(runs[0].ctrl_time_ns) == 1000 and len(runs[1].ctrl_time_ns) == 8
    # the law's output is held (ZOH) between the 0.25 s instants: the differential input changes
    # only there; the collective also follows the thrust-projection map at every sample
    u = runs[1].u
    changes = np.nonzero(np.abs(np.diff(u[:, 0] - u[:, 1])) > 1e-12)[0] + 1
    instants = {0.25 * k for k in range(1, 8)}
    assert set(runs[1].t[changes].round(6)) <= instants
    plain = loop.run(sc, baselines.make("empc", sc, design=baselines.MPCDesign(compensate=False)),
                     plant="linear", duration_s=2.0)
    changes = np.nonzero(np.any(np.diff(plain.u, axis=0) != 0, axis=1))[0] + 1
    assert set(plain.t[changes].round(6)) <= instants
    # the map at the first sample: eps = -27.5 deg, p = 0 -> collective raised by 2 V_op (cos eps - 1)
    v_op = HeliParams.profile("paper").v_op
    collective = (u[0] - plain.u[0]).sum()
    assert collective == pytest.approx(2 * v_op * (math.cos(math.radians(-27.5)) - 1), abs=1e-12)


def test_controller_period_must_be_a_multiple_of_the_sample_period():
    sc = scenarios.get("regulation")
    with pytest.raises(InvalidInputError, match="whole multiple"):
        loop.run(sc, baselines.make("empc", sc), ctrl_period_s=0.003)
    with pytest.raises(InvalidInputError, match="duration"):
        loop.run(sc, baselines.make("empc", sc), duration_s=-1)
    with pytest.raises(UnknownNameError, match="twin"):
        loop.run(sc, baselines.make("empc", sc), plant="hardware")
    with pytest.raises(UnknownNameError, match="empc"):
        baselines.make("fuzzy", sc)
    class Unperiodic:
        period_s = None

        def __call__(self, y, t=0.0):
            return np.zeros(2)

        def reset(self):
            pass

    with pytest.raises(InvalidInputError, match="states no period"):
        loop.run(sc, Unperiodic())
    with pytest.raises(UnknownNameError, match="regulation"):
        scenarios.get("loop-the-loop")


def test_trajectory_save_load(tmp_path):
    traj = _run("regulation", "pid", "linear", duration=2.0)
    path = traj.save(tmp_path / "t.npz")
    back = Trajectory.load(path)
    np.testing.assert_array_equal(back.x, traj.x)
    assert back.meta["controller"] == "pid"
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    from controllers.errors import ArtifactError

    with pytest.raises(ArtifactError):
        Trajectory.load(tmp_path / "bad.npz")


# --- metrics on hand-made trajectories -----------------------------------------------------------

def test_metrics_of_a_known_step_response():
    t = np.arange(0, 10, 0.01)
    r = np.full_like(t, 1.0)
    # first-order approach with a 10 % overshoot bump ending at t = 4 s, then exact
    y = 1.0 - np.exp(-t / 0.5)
    y = y + 0.1 * np.sin(np.pi * np.clip(t - 1, 0, 3) / 3) * (t >= 1) * (t <= 4)
    m = axis_metrics(t, y, r, None)
    assert m["overshoot_deg"] == pytest.approx(math.degrees(float((y - 1).max())), rel=1e-9)
    assert 3.7 < m["settling_time_s"] < 4.05  # the bump leaves the 2 % band at ~3.81 s
    assert m["iae"] == pytest.approx(float(np.abs(y - r).sum() * 0.01), rel=1e-12)


def test_metrics_of_a_disturbance():
    t = np.arange(0, 10, 0.01)
    r = np.zeros_like(t)
    y = np.where((t > 5) & (t < 6), 0.2, 0.0)
    m = axis_metrics(t, y, r, 5.0)
    assert m["max_offset_deg"] == pytest.approx(math.degrees(0.2))
    assert m["overshoot_deg"] == 0.0


def test_a_previewing_law_is_judged_up_to_when_it_sees_the_next_step():
    """A response that settles, then leaves on purpose 1 s before the next step (as a law with a
    1 s preview does): judged up to the step it never settles; up to 1 s before it, it does."""
    t = np.arange(0, 20, 0.01)
    r = np.where(t < 10, 0.5, -0.5)
    y = np.where(t < 10, 0.5 * (1 - np.exp(-t / 0.5)), -0.5 + np.exp(-(t - 10) / 0.5))
    y = np.where((t >= 9) & (t < 10), 0.5 - 0.3 * (t - 9), y)  # moves toward -0.5 from t = 9 s
    held, seen = axis_metrics(t, y, r, None), axis_metrics(t, y, r, None, preview_s=1.0)
    assert held["steps"][0]["settle_2deg_s"] is None
    assert 1.0 < seen["steps"][0]["settle_2deg_s"] < 2.5
    assert seen["rms_error_deg"] == held["rms_error_deg"] > 0  # the RMS error is of the whole run


def test_metrics_no_motion_is_zero():
    t = np.arange(0, 1, 0.01)
    m = axis_metrics(t, np.zeros_like(t), np.zeros_like(t), None)
    assert m == {"overshoot_deg": 0.0, "settling_time_s": 0.0, "max_offset_deg": 0.0, "iae": 0.0,
                 "late_offset_deg": None, "rms_error_deg": 0.0, "steps": []}


def test_the_loop_takes_controllers_by_their_contract():
    """Every registered controller is a contract.Controller with its optional attributes
    declared; an object that is not a controller is refused with a clear error."""
    from controllers import contract

    sc = scenarios.get("regulation")
    for name in baselines.CONTROLLERS.names():
        ctrl = baselines.make(name, sc)
        assert isinstance(ctrl, contract.Controller) and isinstance(ctrl, contract.Equipped)
        assert contract.v_op_of(ctrl) == pytest.approx(HeliParams.profile("paper").v_op)
    assert contract.outside_count_of(object()) == 0 and contract.input_map_of(object()) is None
    with pytest.raises(InvalidInputError, match="is not a controller"):
        loop.run(sc, lambda y, t: (0.0, 0.0), ctrl_period_s=0.5)
