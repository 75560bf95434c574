"""HeliPlant: the MuJoCo twin, driven in volts relative to the quiescent voltage.

The paper's state order is used at this interface: x = [eps, p, lambda,
eps_dot, p_dot, lambda_dot] (rad, rad/s); u = [U_f, U_b] (V), the motor
voltages being V = V_op + u, saturated at +-v_max by the amplifier (MuJoCo's
ctrlrange).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import mujoco
import numpy as np

from controllers.errors import InvalidInputError, ShapeError, unknown_name
from heli_twin.model import PAPER_JOINTS, RigPose, compile_model, paper_state_index
from heli_twin.params import HeliParams
from heli_twin.plants import amplifier

ADS_POSITION_GAIN = 20.0  #: outer position loop of the ADS carriage [1/s]
CHUNK_STEPS = 20  #: physics steps between contact-gating decisions
CONTACT_SLACK_M = 0.005  #: extra clearance before table contacts are switched on [m]
_CONTACT_OFF = int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
_mj_step = mujoco.mj_step
_CONSTRAINT_OFF = int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)


def finite_vector(value, size: int, what: str) -> np.ndarray:
    """``value`` as a float vector of length ``size``; refuse wrong shapes, NaN and inf."""
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{what} must be {size} numbers, got {value!r}") from None
    if arr.size != size:
        raise ShapeError(f"{what} must have {size} entries, got shape {np.shape(value)}")
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"{what} must be finite, got {arr.tolist()}")
    return arr


class HeliPlant:
    """The twin: a MuJoCo model and data with the paper's state and input conventions."""

    def __init__(self, profile: str | HeliParams = "paper", **overrides) -> None:
        params = HeliParams.resolve(profile)
        self.params = params.replace(**overrides) if overrides else params
        self.model = compile_model(self.params)
        self.data = mujoco.MjData(self.model)
        self._qadr, self._vadr = paper_state_index(self.model)
        self._pose = RigPose(self.model)
        self._act_motor = np.array([self._actuator("motor_front"), self._actuator("motor_back")])
        self._act_f, self._act_b = int(self._act_motor[0]), int(self._act_motor[1])
        self.dt = float(self.model.opt.timestep)
        self._ads_joint: tuple[int, int] | None = None  #: the ADS joint's (qpos, dof) address
        self._ads_ref: Callable[[float], float] | None = None
        if self.params.ads_installed:
            jid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, "ads")
            self._ads_joint = (int(self.model.jnt_qposadr[jid]), int(self.model.jnt_dofadr[jid]))
            self._ads_act = self._actuator("ads_servo")
        self._push: tuple[int, np.ndarray, float] | None = None
        p = self.params
        self._pod_geoms = tuple(mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, g)
                                for g in ("front_collision", "back_collision"))
        self._pod_radius = p.pod_radius_m
        self._reach = (p.l_a + p.l_h, p.l_h)  # pod speed per unit elevation / pitch rate [m/rad]
        eps_acc = (2 * p.k_f * p.v_max * p.l_a + p.g * (p.m_t * p.l_a + p.m_w * p.l_w
                                                          + p.ads_mass_kg * p.l_a)) / p.j_elevation
        pitch_acc = 2 * p.k_f * p.v_max * p.l_h / p.j_pitch
        self._acc_e, self._acc_p = eps_acc * 1.5 + 1.0, pitch_acc * 1.5 + 1.0  # [rad/s^2], generous
        inf = float("inf")
        plim = p.pitch_limit_rad if p.pitch_limit_rad is not None else inf
        self._lower = (p.elevation_min_rad, -plim)
        self._upper = (p.elevation_max_rad, plim)
        self._ie = (int(self._qadr[0]), int(self._vadr[0]))  # elevation (qpos, qvel) index
        self._ip = (int(self._qadr[1]), int(self._vadr[1]))  # pitch
        self._it = (int(self._qadr[2]), int(self._vadr[2]))  # travel
        self._flat_index = (self._ie[0], self._ip[0], self._it[0], self._ie[1], self._ip[1], self._it[1])
        self._qpos, self._qvel, self._ctrl = self.data.qpos, self.data.qvel, self.data.ctrl  # views
        self._v_op = p.v_op
        self._steps_cache: dict[float, int] = {}
        self._sample_n = self.steps(p.sample_period_s)  #: physics steps per sensor sample
        self._sample_h = self._sample_n * self.dt - 1e-12  #: their duration, as _gate_contacts tests it
        self._gate_until = -1.0
        #: skip the constraint pipeline while no stop or table contact can engage (exact)
        self.gate_constraints = True
        self.reset()

    # --- helpers -----------------------------------------------------------------------
    def _actuator(self, name: str) -> int:
        return mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)

    def steps(self, duration: float) -> int:
        """Whole number of physics steps in ``duration`` seconds, else ValueError."""
        if not np.isfinite(duration) or duration < 0:
            raise InvalidInputError(f"duration must be a finite number of seconds >= 0, got {duration!r}")
        n = duration / self.dt
        if abs(n - round(n)) > 1e-6:
            raise InvalidInputError(
                f"duration {duration} s is not a whole number of physics steps of {self.dt} s; "
                f"use a multiple of {self.dt}")
        return int(round(n))

    @property
    def time(self) -> float:
        return float(self.data.time)

    @property
    def v_op(self) -> float:
        return self.params.v_op

    # --- state -------------------------------------------------------------------------
    def reset(self, state=None) -> None:
        """Rest pose on the table (default) or a paper-order 6-vector, motors at V_op."""
        m, d = self.model, self.data
        self._push = None
        self._ads_ref = None
        self._gate_until = -1.0
        if state is None:
            mujoco.mj_resetDataKeyframe(m, d, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "rest"))
        else:
            x = finite_vector(state, 6, "state [eps, p, lambda, rates]")
            mujoco.mj_resetDataKeyframe(m, d, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "hover"))
            d.qpos[self._qadr] = x[:3]
            d.qvel[self._vadr] = x[3:]
        mujoco.mj_forward(m, d)

    def state(self) -> np.ndarray:
        """True state [eps, p, lambda, eps_dot, p_dot, lambda_dot] (rad, rad/s)."""
        qp, qv, ie, ip, it = self.data.qpos, self.data.qvel, self._ie, self._ip, self._it
        return np.array([qp[ie[0]], qp[ip[0]], qp[it[0]], qv[ie[1]], qv[ip[1]], qv[it[1]]])

    def set_pose(self, angles, ads_m: float = 0.0) -> None:
        """Put the rig at joint angles [eps, p, lambda] (rad), at rest, with the ADS carriage at
        ``ads_m`` (m from the centre of its travel, when installed): positions for drawing or
        for inspecting the model (forward kinematics only, no dynamics)."""
        angles = finite_vector(angles, 3, "joint angles [eps, p, lambda] (rad)")
        self._pose.pose(self.data, angles, float(finite_vector(ads_m, 1, "ADS offset [m]")[0]))

    @property
    def qvel_index(self) -> np.ndarray:
        """Indices of [eps_dot, p_dot, lambda_dot] in ``data.qvel`` (and qacc, qfrc_*)."""
        return self._vadr.copy()

    def voltages(self) -> np.ndarray:
        """Motor voltages applied now, after the amplifier's saturation [V]."""
        v0, v1, _ = amplifier(0.0, self.data.ctrl[self._act_motor], self.params.v_max)
        return np.array([v0, v1])

    # --- ADS and pushes ------------------------------------------------------------------
    def ads_position(self) -> float:
        """ADS carriage offset from the centre of its travel [m]."""
        if self._ads_joint is None:
            raise InvalidInputError("the ADS is not installed: use HeliPlant(..., ads_installed=True)")
        return float(self.data.qpos[self._ads_joint[0]])

    def set_ads(self, reference: float | Callable[[float], float] | None) -> None:
        """Command the ADS carriage: an offset [m] from centre, a function of time t [s], or None.

        The carriage is moved by a velocity servo whose command is limited to the
        screw's speed limit; an outer position loop turns the reference into that command.
        """
        if self._ads_joint is None:
            raise InvalidInputError("the ADS is not installed: use HeliPlant(..., ads_installed=True)")
        if reference is None or callable(reference):
            self._ads_ref = reference
        else:
            value = float(finite_vector(reference, 1, "ADS position [m]")[0])
            self._ads_ref = lambda t, v=value: v

    def push(self, torque_nm, duration: float, body: str = "heli") -> None:
        """Apply a world-frame wrench [fx, fy, fz, tx, ty, tz] (N, N m) on ``body`` for ``duration`` s."""
        wrench = finite_vector(torque_nm, 6, "push wrench [fx, fy, fz, tx, ty, tz]")
        bid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, body)
        if bid < 0:
            names = [self.model.body(i).name for i in range(1, self.model.nbody)]
            raise unknown_name("body", body, names)
        self.steps(duration)
        self._push = (bid, wrench, self.time + duration)
        self._gate_until = -1.0
        self.data.xfrc_applied[bid] = wrench

    def mujoco_warnings(self) -> dict[str, int]:
        """MuJoCo's warnings since the last reset: name (``mjtWarning``, e.g. ``mjWARN_BADQACC``)
        -> how many times it was raised (only those raised)."""
        out = {}
        for name, warning in mujoco.mjtWarning.__members__.items():
            if name != "mjNWARNING" and self.data.warning[int(warning)].number:
                out[name] = int(self.data.warning[int(warning)].number)
        return out

    # --- stepping ------------------------------------------------------------------------
    def step(self, u, duration: float) -> None:
        """Apply V_op + u (V) held for ``duration`` seconds (a whole number of physics steps)."""
        try:
            u0, u1 = float(u[0]), float(u[1])
            ok = len(u) == 2 and math.isfinite(u0) and math.isfinite(u1)
        except (TypeError, ValueError, IndexError):
            ok = False
        if not ok:
            finite_vector(u, 2, "input u = [U_f, U_b] (V)")  # raises the precise error
        n = self._steps_cache.get(duration)
        if n is None:
            n = self._steps_cache[duration] = self.steps(duration)
        ctrl = self.data.ctrl
        ctrl[self._act_motor[0]] = self._v_op + u0
        ctrl[self._act_motor[1]] = self._v_op + u1
        self._advance(n)

    def sample_step(self, u0: float, u1: float) -> None:
        """One sensor sample (``params.sample_steps`` physics steps) with V_op + [u0, u1] (V, finite
        floats: the closed loop's fast path, which checks them; :meth:`step` is the checked API)."""
        ctrl = self._ctrl
        ctrl[self._act_f] = self._v_op + u0
        ctrl[self._act_b] = self._v_op + u1
        d = self.data
        if self._push is None and self._ads_ref is None and self._gate_until - d.time >= self._sample_h:
            # what _advance does here: the last gating decision covers this sample, nothing else acts
            _mj_step(self.model, d, nstep=self._sample_n)
        else:
            self._advance(self._sample_n)

    def hold_samples(self, states: np.ndarray, u=(0.0, 0.0), feedback=None) -> None:
        """``len(states)`` sensor samples in one call, the closed loop's hot path: ``states[0]``
        holds the current true state (the caller read it), and each later row gets the state
        at its sample.  The input is V_op + ``u`` (V, finite floats) all along, or, with
        ``feedback``, V_op + ``feedback(row)`` from each sample's own state row (a static map of
        the measured state).  :meth:`sample_step` and :meth:`state_into` per sample give the
        same states, bit for bit."""
        ctrl, act_f, act_b, v_op = self._ctrl, self._act_f, self._act_b, self._v_op
        u0, u1 = u
        model, d, n, h = self.model, self.data, self._sample_n, self._sample_h
        qp, qv = self._qpos, self._qvel
        e, p, t, de, dp, dt = self._flat_index
        step = _mj_step
        for j in range(states.shape[0]):
            row = states[j]
            if j:
                row[0], row[1], row[2], row[3], row[4], row[5] = qp[e], qp[p], qp[t], qv[de], qv[dp], qv[dt]
            if feedback is not None:
                u0, u1 = feedback(row)
            ctrl[act_f] = v_op + u0
            ctrl[act_b] = v_op + u1
            if self._push is None and self._ads_ref is None and self._gate_until - d.time >= h:
                step(model, d, nstep=n)
            else:
                self._advance(n)

    def state_into(self, out: np.ndarray) -> None:
        """Write the true state [eps, p, lambda, rates] into ``out`` (6 floats), allocating nothing."""
        qp, qv, (e, p, t, de, dp, dt) = self._qpos, self._qvel, self._flat_index
        out[0], out[1], out[2], out[3], out[4], out[5] = qp[e], qp[p], qp[t], qv[de], qv[dp], qv[dt]

    def _advance(self, n: int) -> None:
        """``n`` physics steps under the current controls: pushes end on time, the ADS servo is
        commanded every sample, constraints are gated."""
        while n > 0:
            k = min(n, CHUNK_STEPS)
            if self._push is not None:
                left = int(round((self._push[2] - self.time) / self.dt))
                if left <= 0:
                    self.data.xfrc_applied[self._push[0]] = 0.0
                    self._push = None
                else:
                    k = min(k, left)
            if self._ads_ref is not None:
                k = min(k, self.params.sample_steps)
                self._ads_command()
            self._gate_contacts(k)
            mujoco.mj_step(self.model, self.data, nstep=k)
            n -= k
        if self._push is not None and self._push[2] - self.time <= 0.5 * self.dt:
            self.data.xfrc_applied[self._push[0]] = 0.0
            self._push = None

    def _gate_contacts(self, k: int) -> None:
        """Switch constraints off while none can become active within ``k`` steps.

        Table contacts and joint stops have zero margin, so while the pods stay above
        the table and the joints away from their stops they exert no force: turning the
        constraint pipeline off then changes nothing but the cost (RK4 runs it four times
        a step).  The reach bounds use the current rates and worst-case accelerations
        (full thrust, gravity), doubled; while a push acts, constraints stay on.
        """
        d = self.data
        if self._gate_until - d.time >= k * self.dt - 1e-12:
            return  # the last decision (constraints off) still covers these k steps
        self._gate_until = -1.0
        k = max(k, CHUNK_STEPS)
        off = 0
        if self.gate_constraints and self._push is None:
            h = k * self.dt
            qv, qp, ie, ip = d.qvel, d.qpos, self._ie, self._ip
            # angle elevation / pitch can cover within the horizon, doubled [rad]
            sweep_e = 2.0 * (abs(qv[ie[1]]) * h + 0.5 * self._acc_e * h * h) + 1e-3
            sweep_p = 2.0 * (abs(qv[ip[1]]) * h + 0.5 * self._acc_p * h * h) + 1e-3
            drop = self._reach[0] * sweep_e + self._reach[1] * sweep_p + CONTACT_SLACK_M
            z = d.geom_xpos[:, 2]
            clearance = min(z[self._pod_geoms[0]], z[self._pod_geoms[1]]) - self._pod_radius
            if clearance > drop:
                off = _CONTACT_OFF
                e, p = qp[ie[0]], qp[ip[0]]
                lo, hi = self._lower, self._upper
                if (lo[0] < e - sweep_e and e + sweep_e < hi[0]
                        and lo[1] < p - sweep_p and p + sweep_p < hi[1]):
                    off = _CONTACT_OFF | _CONSTRAINT_OFF
                    self._gate_until = d.time + h  # valid for the whole horizon
        opt = self.model.opt
        opt.disableflags = (opt.disableflags & ~(_CONTACT_OFF | _CONSTRAINT_OFF)) | off

    def _ads_command(self) -> None:
        assert self._ads_joint is not None and self._ads_ref is not None  # called with the ADS moving
        qadr, vadr = self._ads_joint
        t = self.time
        ref = float(self._ads_ref(t))
        ff = (float(self._ads_ref(t + self.dt)) - ref) / self.dt
        v = ff + ADS_POSITION_GAIN * (ref - float(self.data.qpos[qadr]))
        lim = self.params.ads_speed_limit_mps
        self.data.ctrl[self._ads_act] = min(max(v, -lim), lim)

    # --- linearization ---------------------------------------------------------------------
    def linearize_continuous(self, eps: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
        """Continuous-time (A_c, B_c) about hover, recovered from ``mjd_transitionFD``.

        ``mjd_transitionFD`` does not support RK4, so one semi-implicit Euler step
        (implicit damping off) of length h is finite-differenced (centred) at hover with
        the motors at V_op.  Its Jacobian is exactly v' = v + h a(q, v, act, u),
        q' = q + h v', act' = act + h (u - act) / tau, from which the
        continuous Jacobian of a = qacc and of the thrust lag follows algebraically.
        States are in the paper's order; with motor lag the thrust states [V_f, V_b] follow.
        """
        model = self._euler_copy()
        d = mujoco.MjData(model)
        mujoco.mj_resetDataKeyframe(model, d, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "hover"))
        mujoco.mj_forward(model, d)
        nv, na, h = model.nv, model.na, float(model.opt.timestep)
        nx = 2 * nv + na
        a1 = np.zeros((nx, nx))
        b1 = np.zeros((nx, model.nu))
        mujoco.mjd_transitionFD(model, d, eps, True, a1, b1, None, None)
        dv = slice(nv, 2 * nv)
        jac_q = a1[dv, :nv] / h
        jac_v = (a1[dv, dv] - np.eye(nv)) / h
        jac_act = a1[dv, 2 * nv:] / h
        jac_u = b1[dv] / h
        sel = self._vadr
        n = 6 + na
        a_c = np.zeros((n, n))
        b_c = np.zeros((n, 2))
        a_c[:3, 3:6] = np.eye(3)
        a_c[3:6, :3] = jac_q[np.ix_(sel, sel)]
        a_c[3:6, 3:6] = jac_v[np.ix_(sel, sel)]
        b_c[3:6] = jac_u[np.ix_(sel, self._act_motor)]
        if na:
            a_c[3:6, 6:] = jac_act[sel]
            decay = np.diag(a1[2 * nv:, 2 * nv:])
            rate = (1.0 - decay) / h  # 1 / tau (Euler on the FILTER lag: act' = act + h (u - act) / tau)
            a_c[6:, 6:] = -np.diag(rate)
            b_c[6:] = np.diag(rate)[:, :2] if na == 2 else np.diag(rate)
        return a_c, b_c

    def linearize(self, ts: float, eps: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
        """Discrete (A, B) at sample time ``ts`` [s] about hover: ZOH of :meth:`linearize_continuous`."""
        from heli_twin.linear import zoh

        if not np.isfinite(ts) or ts <= 0:
            raise InvalidInputError(f"Ts must be a positive number of seconds, got {ts!r}")
        return zoh(*self.linearize_continuous(eps), ts)

    def _euler_copy(self) -> mujoco.MjModel:
        model = compile_model(self.params)
        model.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
        model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_EULERDAMP
        return model


__all__ = ["HeliPlant", "PAPER_JOINTS", "finite_vector"]
