"""Physics-fidelity checks: the twin against the analytic model (its equations of motion).

Each check returns :class:`Check` rows (quantity, analytic value, twin value,
error, tolerance); ``python -m heli_twin.run fidelity`` prints them and the tests
assert them.  Angles in the rows are in degrees, everything else SI.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from heli_twin.linear import continuous_with_lag, zoh
from heli_twin.model import load_spec
from heli_twin.params import HeliParams
from heli_twin.twin import HeliPlant

LINEARIZATION_TS = (0.002, 0.05, 0.5)
TRAVEL_ELEVATIONS_DEG = (-20.0, 0.0, 20.0)
HELD_PITCH_DEG = 10.0


@dataclass(frozen=True)
class Check:
    """One row of the fidelity table."""

    quantity: str
    analytic: float
    twin: float
    tol: float
    relative: bool = True  #: error relative to |analytic| (else absolute)

    @property
    def error(self) -> float:
        diff = abs(self.twin - self.analytic)
        return diff / abs(self.analytic) if self.relative else diff

    @property
    def passed(self) -> bool:
        return bool(np.isfinite(self.error) and self.error <= self.tol)


def hover(params: HeliParams, seconds: float = 10.0) -> list[Check]:
    """Hold hover at V_op: the largest |eps| over ``seconds`` (deg)."""
    plant = HeliPlant(params)
    plant.reset(np.zeros(6))
    worst = 0.0
    for _ in range(int(round(seconds / 0.1))):
        plant.step([0.0, 0.0], 0.1)
        worst = max(worst, abs(plant.state()[0]))
    return [Check(f"hover: max |eps| over {seconds:g} s [deg]", 0.0, math.degrees(worst), 0.05, False)]


def linearization(params: HeliParams) -> list[Check]:
    """mjd_transitionFD-based (A, B) against the analytic ZOH model (with damping and thrust lag
    where the profile has them), relative Frobenius error."""
    plant = HeliPlant(params)
    rows = []
    for ts in LINEARIZATION_TS:
        a, b = plant.linearize(ts)
        a_ref, b_ref = zoh(*continuous_with_lag(params), ts)
        rows.append(Check(f"linearization A at Ts={ts:g} s [rel. Frobenius]", 0.0,
                          float(np.linalg.norm(a - a_ref) / np.linalg.norm(a_ref)), 1e-3, False))
        rows.append(Check(f"linearization B at Ts={ts:g} s [rel. Frobenius]", 0.0,
                          float(np.linalg.norm(b - b_ref) / np.linalg.norm(b_ref)), 1e-3, False))
    return rows


def _qacc_at_hover(params: HeliParams, volts: np.ndarray) -> np.ndarray:
    """Accelerations [eps, p, lambda] the instant V_op + volts is applied at hover."""
    plant = HeliPlant(params.replace(motor_tau_s=0.0))
    plant.reset(np.zeros(6))
    d = plant.data
    d.ctrl[:2] = params.v_op + volts
    mujoco.mj_forward(plant.model, d)
    return d.qacc[plant.qvel_index].copy()


def step_accelerations(params: HeliParams, volts: float = 1.0) -> list[Check]:
    """Elevation and pitch accelerations for collective / differential voltage steps."""
    coll = _qacc_at_hover(params, np.array([volts, volts]))[0]
    diff = _qacc_at_hover(params, np.array([volts, -volts]))[1]
    p = params
    return [
        Check(f"eps_ddot for U_f=U_b={volts:g} V [rad/s^2]",
              2 * volts * p.k_f * p.l_a / p.j_elevation, float(coll), 0.01),
        Check(f"p_ddot for U_f=-U_b={volts:g} V [rad/s^2]",
              2 * volts * p.k_f * p.l_h / p.j_pitch, float(diff), 0.01),
    ]


def travel_at_held_pitch(params: HeliParams) -> list[Check]:
    """Travel acceleration with elevation and pitch held (joints removed) at V_op on both motors."""
    rows = []
    p0 = math.radians(HELD_PITCH_DEG)
    for eps_deg in TRAVEL_ELEVATIONS_DEG:
        eps = math.radians(eps_deg)
        spec = load_spec(params.replace(motor_tau_s=0.0))
        for element in list(spec.keys) + list(spec.sensors):
            spec.delete(element)
        spec.delete(spec.joint("elevation"))
        spec.delete(spec.joint("pitch"))
        # rotations about the removed joint axes: elevation about -y, pitch about +x
        spec.body("arm").quat = [math.cos(eps / 2), 0.0, -math.sin(eps / 2), 0.0]
        spec.body("heli").quat = [math.cos(p0 / 2), math.sin(p0 / 2), 0.0, 0.0]
        model = spec.compile()
        data = mujoco.MjData(model)
        data.ctrl[:2] = params.v_op
        mujoco.mj_forward(model, data)
        analytic = (-2 * params.k_f * params.v_op * params.l_a * math.cos(eps) * math.sin(p0)
                    / params.travel_inertia(eps, p0))
        rows.append(Check(f"lambda_ddot at p={HELD_PITCH_DEG:g} deg, eps={eps_deg:g} deg [rad/s^2]",
                          analytic, float(data.qacc[0]), 0.01))
    return rows


def energy_drift(params: HeliParams, seconds: float = 10.0) -> list[Check]:
    """Damping, thrust, limits and contacts off: drift of total energy over ``seconds``.

    Relative to the largest kinetic energy of the run, so the reference level of
    the potential energy does not matter.
    """
    plant = HeliPlant(params.replace(c_travel=0.0, c_elevation=0.0, c_pitch=0.0, motor_tau_s=0.0))
    m, d = plant.model, plant.data
    m.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    m.opt.disableflags |= (mujoco.mjtDisableBit.mjDSBL_ACTUATION | mujoco.mjtDisableBit.mjDSBL_LIMIT
                           | mujoco.mjtDisableBit.mjDSBL_CONTACT)
    plant.reset(np.array([0.0, 0.0, 0.0, 1.0, 2.0, 1.0]))
    mujoco.mj_forward(m, d)
    e0 = float(d.energy.sum())
    worst, ke_max = 0.0, float(d.energy[1])
    for _ in range(int(round(seconds / 0.05))):
        mujoco.mj_step(m, d, nstep=50)
        mujoco.mj_energyPos(m, d)
        mujoco.mj_energyVel(m, d)
        worst = max(worst, abs(float(d.energy.sum()) - e0))
        ke_max = max(ke_max, float(d.energy[1]))
    return [Check(f"energy drift over {seconds:g} s, no damping/thrust [rel.]", 0.0, worst / ke_max,
                  1e-4, False)]


def ads_torque(params: HeliParams, offset_m: float = 0.1) -> list[Check]:
    """Gravity torque of the ADS mass moved by ``offset_m`` from centre, at several eps."""
    plant = HeliPlant(params.replace(ads_installed=True))
    m, d = plant.model, plant.data
    elev = plant.qvel_index[0]
    rows = []
    for eps_deg in TRAVEL_ELEVATIONS_DEG:
        eps = math.radians(eps_deg)
        torques = []
        for dx in (0.0, offset_m):
            plant.set_pose([eps, 0.0, 0.0], ads_m=dx)
            mujoco.mj_forward(m, d)
            torques.append(float(d.qfrc_bias[elev]))
        analytic = params.ads_mass_kg * params.g * offset_m * math.cos(eps)
        rows.append(Check(f"ADS torque, dx={offset_m:g} m, eps={eps_deg:g} deg [N m]",
                          analytic, torques[1] - torques[0], 1e-6))
    return rows


def resting_pose(params: HeliParams, seconds: float = 5.0) -> list[Check]:
    """Drop from eps = -10 deg with thrust off: where the body comes to rest [deg]."""
    plant = HeliPlant(params)
    plant.reset(np.array([math.radians(-10.0), 0, 0, 0, 0, 0]))
    plant.step([-params.v_op, -params.v_op], seconds)
    return [Check("resting elevation on the table [deg]", math.degrees(params.elevation_min_rad),
                  math.degrees(plant.state()[0]), 0.05, False)]


def random_voltages(seed: int, n: int, v_max: float) -> np.ndarray:
    """A reproducible sequence of ``n`` input pairs uniform in +-v_max/4 [V]."""
    return np.random.default_rng(seed).uniform(-v_max / 4, v_max / 4, size=(n, 2))


def determinism(params: HeliParams, seed: int = 7) -> list[Check]:
    """The same seed gives bit-identical trajectories (max |difference| must be 0)."""
    runs = []
    for _ in range(2):
        plant = HeliPlant(params)
        plant.reset(np.zeros(6))
        traj = []
        for u in random_voltages(seed, 200, params.v_max):
            plant.step(u, 0.01)
            traj.append(plant.state())
        runs.append(np.array(traj))
    return [Check("determinism: max |x_run1 - x_run2| (same seed)", 0.0,
                  float(np.max(np.abs(runs[0] - runs[1]))), 0.0, False)]


ALL_CHECKS = (hover, linearization, step_accelerations, travel_at_held_pitch, energy_drift,
              ads_torque, resting_pose, determinism)


def run_all(profile: str | HeliParams = "paper") -> list[Check]:
    """Every check for a profile, in table order."""
    params = HeliParams.resolve(profile)
    return [row for check in ALL_CHECKS for row in check(params)]


def format_table(rows: list[Check]) -> str:
    """The rows as a fixed-width text table."""
    head = f"{'quantity':58s} {'analytic':>13s} {'twin':>13s} {'error':>10s} {'tol':>8s}  result"
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(f"{r.quantity:58s} {r.analytic:13.6g} {r.twin:13.6g} {r.error:10.2e} "
                     f"{r.tol:8.1e}  {'pass' if r.passed else 'FAIL'}")
    return "\n".join(lines)
