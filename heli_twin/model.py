"""The MJCF twin, with every physical number taken from a :class:`HeliParams`.

``models/heli3dof/scene.xml`` (which includes ``heli3dof.xml``) gives the structure:
names, classes, visuals, cameras.  :func:`load_spec` reads it and overwrites each
physical number (masses, lengths, gear, damping, stops, motor lag, time step,
keyframes) from the parameters, and adds the lead-screw ADS when it is installed.
"""

from __future__ import annotations

import copy
import logging
from pathlib import Path

import mujoco
import numpy as np

from controllers.errors import ArtifactError
from heli_twin.params import HeliParams

mujoco_log = logging.getLogger("heli_twin.mujoco")


def _to_logging(message: str) -> None:
    """MuJoCo's warnings (e.g. "Nan, Inf or huge value in QACC") go to ``logging``, not into a
    ``MUJOCO_LOG.TXT`` in the user's working folder; each run counts its own in the trajectory's
    ``meta["mujoco_warnings"]`` (:meth:`HeliPlant.mujoco_warnings`)."""
    mujoco_log.warning("MuJoCo: %s", message.strip())


def route_warnings() -> None:
    """Send MuJoCo's warnings to :func:`_to_logging` (called when a model is compiled, not at
    import: importing has no side effects); a handler the user installed stays."""
    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(_to_logging)


def _model_dir() -> Path:
    """The MJCF folder: package data in an installed wheel, the repository's models/ otherwise."""
    here = Path(__file__).resolve().parent
    for folder in (here / "_models" / "heli3dof", here.parent / "models" / "heli3dof"):
        if (folder / "scene.xml").is_file():
            return folder
    raise ArtifactError(f"the MJCF files of the rig (heli3dof/scene.xml) are neither in {here / '_models'} "
                        f"nor in {here.parent / 'models'}; reinstall heli-twin")


MODEL_DIR = _model_dir()
SCENE_XML = MODEL_DIR / "scene.xml"
RIG_XML = MODEL_DIR / "heli3dof.xml"

#: The paper's state order: [eps, p, lambda] and their rates.
PAPER_JOINTS = ("elevation", "pitch", "travel")
ADS_CARRIAGE_HALF_M = 0.02  #: half length of the ADS carriage along the screw [m]
ADS_SERVO_KV = 40.0  #: velocity-servo gain of the ADS carriage [N s/m]
#: the counterweight's visual cylinder (radius, half length) [m] for 1.87 kg; it scales with
#: the cube root of the mass so that a heavier weight is drawn bigger (visual only)
COUNTERWEIGHT_SIZE_M = (0.045, 0.04)
COUNTERWEIGHT_REF_KG = 1.87


def load_spec(params: HeliParams, path: Path | str = SCENE_XML) -> mujoco.MjSpec:
    """The scene as an ``MjSpec`` with every physical number set from ``params``."""
    spec = mujoco.MjSpec.from_file(str(path))
    _apply_rig(spec, params)
    if params.ads_installed:
        _add_ads(spec, params)
    _apply_keyframes(spec, params)
    return spec


def compile_model(params: HeliParams, path: Path | str = SCENE_XML) -> mujoco.MjModel:
    """The twin compiled for ``params``: a copy of this process's compiled model for the same
    parameters and file when there is one (a copy takes ~3 ms, a compile ~20 ms; every loop run
    builds its plant), else a fresh compile."""
    route_warnings()
    key = (params, str(path))
    model = _COMPILED.get(key)
    if model is None:
        model = load_spec(params, path).compile()
        if len(_COMPILED) >= _COMPILED_MAX:
            _COMPILED.pop(next(iter(_COMPILED)))
        _COMPILED[key] = model
    return copy.copy(model)


_COMPILED: dict = {}  #: (params, path) -> compiled model, the oldest dropped first
_COMPILED_MAX = 16


def _apply_rig(spec: mujoco.MjSpec, p: HeliParams) -> None:
    spec.option.timestep = p.physics_dt_s
    spec.option.gravity = [0.0, 0.0, -p.g]
    h = p.pivot_height_m
    spec.body("yoke").pos = [0.0, 0.0, h]
    spec.geom("post").size = [0.018, h / 2, 0]
    spec.geom("post").pos = [0.0, 0.0, h / 2]
    spec.geom("arm").fromto = [-p.l_w, 0, 0, p.l_a, 0, 0]
    spec.body("counterweight").pos = [-p.l_w, 0.0, 0.0]
    spec.body("counterweight").mass = p.m_w
    scale = (p.m_w / COUNTERWEIGHT_REF_KG) ** (1.0 / 3.0)
    spec.geom("counterweight").size = [COUNTERWEIGHT_SIZE_M[0] * scale, COUNTERWEIGHT_SIZE_M[1] * scale, 0]
    spec.body("heli").pos = [p.l_a, 0.0, 0.0]
    spec.geom("fuselage").size = [0.03, p.l_h, 0.012]
    for pod, side, mass in (("front_pod", 1.0, p.m_f), ("back_pod", -1.0, p.m_b)):
        spec.body(pod).pos = [0.0, side * p.l_h, 0.0]
        spec.body(pod).mass = mass
    for name in ("front", "back"):
        spec.geom(f"{name}_collision").size = [p.pod_radius_m, 0, 0]
        spec.geom(f"{name}_shroud").size = [p.pod_radius_m, 0.02, 0]
    for joint, damping in p.damping.items():
        spec.joint(joint).damping = [damping, 0.0, 0.0]
    elev = spec.joint("elevation")
    elev.range = [p.elevation_min_rad, p.elevation_max_rad]
    elev.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    pitch = spec.joint("pitch")
    if p.pitch_limit_rad is None:
        pitch.limited = mujoco.mjtLimited.mjLIMITED_FALSE
    else:
        pitch.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        pitch.range = [-p.pitch_limit_rad, p.pitch_limit_rad]
    for name in ("motor_front", "motor_back"):
        act = spec.actuator(name)
        act.gear = [0, 0, p.k_f, 0, 0, 0]
        act.ctrlrange = [-p.v_max, p.v_max]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        if modelled_lag(p):
            # first-order lag: d(act)/dt = (ctrl - act) / tau; force = K_f * act.  FILTER, not
            # FILTEREXACT: under RK4, MuJoCo applies the exact filter's gain to RK4's averaged
            # act_dot, which shrinks each step's update by a factor (1 - h/2tau ...), a lag 0.5 %
            # longer than tau (0.1005 s for 0.1 s); with FILTER, RK4 integrates the lag to 1e-10
            act.dyntype = mujoco.mjtDyn.mjDYN_FILTER
            act.dynprm[0] = p.motor_tau_s
            act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
            act.gainprm[0] = 1.0
            act.biastype = mujoco.mjtBias.mjBIAS_NONE


def _add_ads(spec: mujoco.MjSpec, p: HeliParams) -> None:
    """Lead screw along the arm with a carriage on a slide joint and a velocity servo."""
    arm = spec.body("arm")
    half = p.ads_screw_length_m / 2
    stroke = half - ADS_CARRIAGE_HALF_M
    arm.add_geom(name="ads_screw", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.004, 0, 0],
                 fromto=[p.ads_center_m - half, 0, 0.02, p.ads_center_m + half, 0, 0.02],
                 contype=0, conaffinity=0, group=2, rgba=[0.8, 0.8, 0.3, 1])
    body = arm.add_body(name="ads_carriage", pos=[p.ads_center_m, 0, 0], mass=p.ads_mass_kg, ipos=[0, 0, 0],
                        inertia=[1e-12, 1e-12, 1e-12], explicitinertial=True)
    body.add_joint(name="ads", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0],
                   range=[-stroke, stroke], limited=mujoco.mjtLimited.mjLIMITED_TRUE)
    body.add_geom(name="ads_mass", type=mujoco.mjtGeom.mjGEOM_BOX,
                  size=[ADS_CARRIAGE_HALF_M, 0.025, 0.025], pos=[0, 0, 0.02],
                  contype=0, conaffinity=0, group=2, rgba=[0.9, 0.85, 0.2, 1])
    spec.add_actuator(name="ads_servo", target="ads", trntype=mujoco.mjtTrn.mjTRN_JOINT,
                      gaintype=mujoco.mjtGain.mjGAIN_FIXED, gainprm=[ADS_SERVO_KV] + [0] * 9,
                      biastype=mujoco.mjtBias.mjBIAS_AFFINE, biasprm=[0, 0, -ADS_SERVO_KV] + [0] * 7,
                      ctrlrange=[-p.ads_speed_limit_mps, p.ads_speed_limit_mps],
                      ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE)
    spec.add_sensor(name="ads_pos", type=mujoco.mjtSensor.mjSENS_JOINTPOS, objname="ads",
                    objtype=mujoco.mjtObj.mjOBJ_JOINT)


def _apply_keyframes(spec: mujoco.MjSpec, p: HeliParams) -> None:
    extra = [0.0] if p.ads_installed else []
    rest = spec.key("rest")
    rest.qpos = [0.0, p.elevation_min_rad, 0.0] + extra
    rest.qvel = [0.0] * (3 + len(extra))
    hover = spec.key("hover")
    hover.qpos = [0.0, 0.0, 0.0] + extra
    hover.qvel = [0.0] * (3 + len(extra))
    ctrl = [p.v_op, p.v_op] + extra
    hover.ctrl = ctrl
    rest.ctrl = [0.0] * len(ctrl)
    act = [p.v_op, p.v_op] if modelled_lag(p) else []
    hover.act = act
    rest.act = [0.0] * len(act)


def paper_state_index(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """Indices (qpos, qvel) of the paper's [eps, p, lambda] in MuJoCo's arrays."""
    jid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in PAPER_JOINTS]
    return (np.array([model.jnt_qposadr[j] for j in jid]),
            np.array([model.jnt_dofadr[j] for j in jid]))


#: thrust lags shorter than this many physics steps are modelled as none: RK4 integrates the
#: actuator state explicitly and is unstable for tau < dt / 2.8 (a lag far below the step is
#: not resolved anyway)
MIN_LAG_STEPS = 2.0


def modelled_lag(p: HeliParams) -> bool:
    """Whether the twin models the thrust lag of ``p`` (tau >= MIN_LAG_STEPS physics steps)."""
    return p.motor_tau_s >= MIN_LAG_STEPS * p.physics_dt_s


class RigPose:
    """Sets the joint angles (and the ADS carriage) of a compiled twin for drawing.

    ``pose(data, angles, ads_m)`` writes [eps, p, lambda] (rad) and the ADS offset (m) into
    ``data.qpos``, zeroes the velocities and runs forward kinematics and the camera and light
    poses (``mj_camlight``: without it every camera sits at the world origin).
    """

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self.qadr, self.vadr = paper_state_index(model)
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "ads")
        self.ads_qadr = int(model.jnt_qposadr[jid]) if jid >= 0 else None

    def pose(self, data: mujoco.MjData, angles, ads_m: float = 0.0) -> None:
        data.qpos[self.qadr] = np.asarray(angles, dtype=float)[:3]
        data.qvel[:] = 0.0
        if self.ads_qadr is not None:
            data.qpos[self.ads_qadr] = ads_m
        mujoco.mj_kinematics(self.model, data)
        mujoco.mj_camlight(self.model, data)
