import mujoco
import numpy as np
import pytest

from heli_twin.model import RIG_XML, SCENE_XML, compile_model
from heli_twin.params import HeliParams

PROFILES = [("paper", False), ("paper", True), ("lab", False), ("lab", True)]


def test_file_agrees_with_paper_profile():
    """The numbers written in the MJCF are the paper profile's (params overwrite nothing)."""
    raw = mujoco.MjModel.from_xml_path(str(SCENE_XML))
    built = compile_model(HeliParams.profile("paper"))
    for name in ("body_mass", "body_pos", "actuator_gear", "actuator_ctrlrange", "jnt_range",
                 "dof_damping", "key_qpos", "key_ctrl"):
        np.testing.assert_allclose(getattr(raw, name), getattr(built, name), rtol=1e-7, atol=1e-8,
                                   err_msg=name)


def test_rig_file_compiles_on_its_own():
    m = mujoco.MjModel.from_xml_path(str(RIG_XML))
    assert m.njnt == 3


@pytest.mark.parametrize("profile,ads", PROFILES)
def test_scene_compiles_and_steps_with_random_voltages(profile, ads):
    m = compile_model(HeliParams.profile(profile, ads_installed=ads))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 1)
    rng = np.random.default_rng(0)
    for _ in range(100):  # 2 s
        d.ctrl[:2] = rng.uniform(-24, 24, 2)
        mujoco.mj_step(m, d, nstep=20)
    assert all(w.number == 0 for w in d.warning), [w.number for w in d.warning]
    assert np.all(np.isfinite(d.qpos))


@pytest.mark.parametrize("profile,ads", PROFILES)
def test_everything_is_named(profile, ads):
    m = compile_model(HeliParams.profile(profile, ads_installed=ads))
    for kind, count in ((mujoco.mjtObj.mjOBJ_JOINT, m.njnt), (mujoco.mjtObj.mjOBJ_ACTUATOR, m.nu),
                        (mujoco.mjtObj.mjOBJ_SENSOR, m.nsensor), (mujoco.mjtObj.mjOBJ_SITE, m.nsite),
                        (mujoco.mjtObj.mjOBJ_CAMERA, m.ncam)):
        names = [mujoco.mj_id2name(m, kind, i) for i in range(count)]
        assert all(names), (kind, names)
    joints = {m.joint(i).name for i in range(m.njnt)}
    assert {"travel", "elevation", "pitch"} <= joints
    assert ("ads" in joints) == ads
    assert {m.camera(i).name for i in range(m.ncam)} >= {"fixed", "follow"}
    assert {m.key(i).name for i in range(m.nkey)} == {"rest", "hover"}


def test_visual_geoms_carry_no_mass_and_do_not_collide():
    m = compile_model(HeliParams.profile("paper", ads_installed=True))
    p = HeliParams.profile("paper", ads_installed=True)
    total = p.m_t + p.m_w + p.ads_mass_kg
    assert m.body_subtreemass[0] == pytest.approx(total, abs=1e-8)
    for i in range(m.ngeom):
        if m.geom_group[i] == 2:
            assert m.geom_contype[i] == 0 and m.geom_conaffinity[i] == 0


def test_lab_profile_adds_lag_damping_and_stops():
    m = compile_model(HeliParams.profile("lab"))
    assert m.na == 2
    assert m.actuator_dynprm[0, 0] == pytest.approx(0.1)
    assert np.all(m.dof_damping > 0)
    pitch = m.joint("pitch")
    assert m.jnt_limited[pitch.id] and np.degrees(m.jnt_range[pitch.id, 1]) == pytest.approx(32)
    assert np.degrees(m.jnt_range[m.joint("elevation").id, 1]) == pytest.approx(30)
