"""The closed loop: plant at its physics step, sensors at the sample rate, the controller at
its own period with zero-order hold (or at every sample, as a Simulink block would).

The plant is any :class:`heli_twin.plants.Plant` (a registered name or an object);
the scenario's disturbances are scheduled here and nowhere else, and the motor
voltages pass through :func:`heli_twin.plants.amplifier`, the one place that clips.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable

import numpy as np

from controllers.contract import Controller, HeldInputMap, Observing, input_map_of, outside_count_of, v_op_of
from controllers.errors import InvalidInputError
from heli_twin.params import HeliParams
from heli_twin.plants import Plant, amplifier, check_plant, make_plant
from heli_twin.scenarios import Scenario
from heli_twin.sensors import Sensors
from heli_twin.trajectory import Trajectory

log = logging.getLogger(__name__)


def _params(plant, profile) -> HeliParams:
    if isinstance(plant, str):
        return HeliParams.resolve(profile)
    return check_plant(plant).params


def _rig_params(scenario: Scenario, plant, profile) -> HeliParams:
    """The plant's parameters, with the ADS installed when the scenario runs it."""
    params = _params(plant, profile)
    if scenario.ads is not None and not params.ads_installed:
        if not isinstance(plant, str):
            raise InvalidInputError(f"scenario {scenario.name!r} runs the ADS: give a plant with "
                                    "ads_installed=True")
        params = params.replace(ads_installed=True)
    return params


def _quiescent_voltage(controller, sim) -> tuple[float, str]:
    """(V_op added to the controller's output [V], where it came from: "controller" or "plant")."""
    v_op = v_op_of(controller)
    if v_op is None:
        return float(sim.v_op), "plant"
    return float(v_op), "controller"


def _held_map(input_map, u):
    """``y -> mapped u`` for the held ``u``: the map's own ``held(u)`` when it has one (its hot
    path), else ``input_map(u, y)``; None without a map."""
    if input_map is None:
        return None
    return input_map.held(u) if isinstance(input_map, HeldInputMap) else (lambda y: input_map(u, y))


def _period(controller, ctrl_period_s: float | None, params: HeliParams) -> int:
    """Samples per controller call: the controller's own period (or ``ctrl_period_s``)."""
    period = ctrl_period_s if ctrl_period_s is not None else controller.period_s
    if period is None:
        raise InvalidInputError("the controller states no period: give it a period_s attribute or pass "
                                "ctrl_period_s to loop.run")
    return params.samples_per_period(period, "the controller period")


def run(scenario: Scenario, controller, *, plant: str | Plant = "twin", profile: str | HeliParams = "paper",
        ctrl_period_s: float | None = None, duration_s: float | None = None,
        controller_name: str = "") -> Trajectory:
    """Run ``scenario`` with ``controller`` in the loop; returns the recorded Trajectory.

    ``plant``: a registered plant name (built for ``profile``, with the ADS installed when the
    scenario runs it) or a Plant object (its own parameters).  The controller is called every
    ``controller.period_s`` seconds (or ``ctrl_period_s``), a whole multiple of the sample period;
    one with an ``observe`` method gets every sample's measurement through it (the held samples'
    angles through ``observe_many`` when it has one), one with an ``input_map(u, y)`` has its held
    output mapped at every sample from that sample's measured angles ``y[:3]`` (a static
    compensation).  Between controller calls the plant advances sample by sample through its
    ``sample_step``/``state_into`` fast path when it has one, and the sensors' rate filter and the
    observer take the held samples at once.  The motor
    voltages are the controller's ``v_op`` (the quiescent voltage of its design model, as on the
    rig) plus its output; a controller without ``v_op`` gets the plant's own (recorded in the
    trajectory's ``meta["v_op_source"]``), which hides any gravity mismatch.
    """
    if not isinstance(controller, Controller):
        raise InvalidInputError(f"{type(controller).__name__} is not a controller: the loop needs "
                                "controller(y, t) -> [U_f, U_b], reset() and period_s (controllers.contract)")
    params = _rig_params(scenario, plant, profile)
    duration = scenario.duration_s if duration_s is None else float(duration_s)
    if not math.isfinite(duration) or duration <= 0:
        raise InvalidInputError(f"duration must be a positive number of seconds, got {duration_s!r}")
    ts = params.sample_period_s
    ctrl_every = _period(controller, ctrl_period_s, params)
    sim = make_plant(plant, params)
    sensors = Sensors(params)
    sim.reset(np.array(scenario.x0))
    controller.reset()
    sensors.reset(np.array(scenario.x0))
    n = int(round(duration / ts))
    rec = _Record(n, sensors.ideal)
    v_op, v_op_source = _quiescent_voltage(controller, sim)
    hold = _Hold(sim, sensors, controller, rec, v_op, params.v_max, ts)
    observe = hold.observe
    u, mapped = (0.0, 0.0), _held_map(hold.input_map, (0.0, 0.0))
    times: list[int] = []  # each controller call's duration [ns]
    events = []
    pending = list(scenario.disturbances)  # sorted by start time
    t_wall, k = time.perf_counter(), 0
    while k < n:
        t = k * ts
        while pending and t >= pending[0].start_s - 1e-12:
            dist = pending.pop(0)
            events.append({**dist.apply(sim), "t": t})
            hold.ads_on = hold.ads_on or dist.kind == "ads"
        x_true = rec.xs[k]
        hold.read(x_true)
        y = sensors.measure(x_true)
        if observe is not None:
            observe(y)
        if k % ctrl_every == 0:
            u = _call(controller, y, t, times)
            mapped = _held_map(hold.input_map, u)
        # this sample, then the held ones up to the next controller call or disturbance
        stop = min(n, (k // ctrl_every + 1) * ctrl_every)
        if pending:
            stop = min(stop, max(k + 1, math.ceil((pending[0].start_s - 1e-12) / ts)))
        hold.samples(k, stop, y, u, mapped)
        hold.feed_held(k, stop)
        k = stop
    wall = time.perf_counter() - t_wall
    meta = {"scenario": scenario.name, "controller": controller_name or type(controller).__name__,
            "plant": plant if isinstance(plant, str) else type(plant).__name__,
            "profile": profile if isinstance(profile, str) and isinstance(plant, str) else "custom",
            "ctrl_period_s": ctrl_every * ts, "v_op": v_op, "v_op_source": v_op_source,
            "every_sample": ctrl_every == 1, "clip_count": hold.clip,
            "sim_time_s": duration, "wall_time_s": wall, "events": events,
            "outside_count": outside_count_of(controller),
            # how far ahead the law sees the reference [s] (the metrics judge each segment up to then)
            "preview_s": getattr(controller, "preview_steps", 0) * (getattr(controller, "period_s", None)
                                                                   or ctrl_every * ts),
            "mujoco_warnings": sim.mujoco_warnings() if hasattr(sim, "mujoco_warnings") else {}}
    log.info("%s/%s on %s: %.1f s simulated in %.2f s", scenario.name, meta["controller"], meta["plant"],
             duration, wall)
    t_arr = np.arange(n) * ts
    return Trajectory(t_arr, rec.xs, scenario.references(t_arr), rec.volts - v_op, rec.volts, rec.ads,
                      np.array(times, dtype=np.int64), meta, params=params, scenario=scenario)


def _call(controller, y, t: float, times: list) -> tuple[float, float]:
    """The controller's output at sample time ``t`` as two floats (its call time into ``times``)."""
    t0 = time.perf_counter_ns()
    out = controller(y, t)
    times.append(time.perf_counter_ns() - t0)
    u = (float(out[0]), float(out[1]))
    if not (math.isfinite(u[0]) and math.isfinite(u[1])):
        raise InvalidInputError(f"the controller returned a non-finite input {list(out)} at t={t} s")
    return u


class _Record:
    """What a run records per sample: true states, applied voltages, the ADS carriage and, with
    real sensors, the measured angles of the held samples."""

    def __init__(self, n: int, ideal_sensors: bool) -> None:
        self.xs = np.empty((n, 6))
        self.volts = np.empty((n, 2))
        self.ads = np.zeros(n)
        self.held = None if ideal_sensors else np.empty((n, 3))


class _Hold:
    """Steps the plant through the samples of one held controller output, and afterwards brings
    the rate filter and the observer past them."""

    def __init__(self, sim, sensors, controller, rec: _Record, v_op: float, v_max: float, ts: float) -> None:
        self.sim, self.sensors, self.rec = sim, sensors, rec
        self.v_op, self.v_max, self.v_plant = v_op, v_max, sim.v_op
        self.input_map = input_map_of(controller)
        observing = isinstance(controller, Observing)
        self.observe = controller.observe if observing else None
        self.observe_many = controller.observe_many if observing else None
        self.read = getattr(sim, "state_into", None) or (
            lambda out: out.__setitem__(slice(None), sim.state()))
        self.advance = getattr(sim, "sample_step", None) or (lambda a, b: sim.step((a, b), ts))
        #: the plant's stepping of a whole hold in one call (the twin's), or None
        self.hold_samples: Callable | None = getattr(sim, "hold_samples", None)
        self.ads_on = False
        self.clip = 0

    def samples(self, k: int, stop: int, y, u, mapped) -> None:
        """Samples k .. stop-1 under the held ``u``: sample k's state is read already (``y`` its
        measurement); the input map sees each sample's angles.  The hot path of every run."""
        xs, volts, ads, held = self.rec.xs, self.rec.volts, self.rec.ads, self.rec.held
        read, advance, angles, sim = self.read, self.advance, self.sensors.angles, self.sim
        v_op, v_max, v_plant, ads_on = self.v_op, self.v_max, self.v_plant, self.ads_on
        if not ads_on and self.hold_samples is not None and (mapped is None or held is None):
            self._held_block(k, stop, u, mapped)
            return
        clip = 0
        y_ang = y
        for j in range(k, stop):
            if j > k:
                x_true = xs[j]
                read(x_true)
                if held is not None:
                    y_ang = held[j] = angles(x_true)
                else:
                    y_ang = x_true  # ideal sensors: the angles are the state's
            um = u if mapped is None else mapped(y_ang)
            v0, v1, clipped = amplifier(v_op, um, v_max)
            clip += clipped
            volts[j, 0], volts[j, 1] = v0, v1
            if ads_on:
                ads[j] = sim.ads_position()
            advance(v0 - v_plant, v1 - v_plant)
        self.clip += clip

    def _held_block(self, k: int, stop: int, u, mapped) -> None:
        """:meth:`samples` when the plant steps them in one call: the voltages constant, or
        mapped from each sample's true state (ideal sensors: the measured angles are the
        state's).  The same numbers as sample by sample."""
        xs, volts, held = self.rec.xs, self.rec.volts, self.rec.held
        v_op, v_max, v_plant = self.v_op, self.v_max, self.v_plant
        assert self.hold_samples is not None  # samples() comes here only for such a plant
        if mapped is None:
            v0, v1, clipped = amplifier(v_op, u, v_max)
            volts[k:stop, 0], volts[k:stop, 1] = v0, v1
            self.clip += clipped * (stop - k)
            self.hold_samples(xs[k:stop], (v0 - v_plant, v1 - v_plant))
            if held is not None and stop > k + 1:
                held[k + 1:stop] = self.sensors.angles_many(xs[k + 1:stop])
            return
        at = [k, 0]  # the next sample, clipped samples so far

        def feedback(x):
            v0, v1, clipped = amplifier(v_op, mapped(x), v_max)
            at[1] += clipped
            j = at[0]
            volts[j, 0] = v0
            volts[j, 1] = v1
            at[0] = j + 1
            return v0 - v_plant, v1 - v_plant

        self.hold_samples(xs[k:stop], feedback=feedback)
        self.clip += at[1]

    def feed_held(self, k: int, stop: int) -> None:
        """The rate filter and the observer past the held samples k+1 .. stop-1, at once."""
        if stop <= k + 1:
            return
        held = self.rec.held
        block = self.rec.xs[k + 1:stop, :3] if held is None else held[k + 1:stop]
        self.sensors.advance(block)
        if self.observe_many is not None:
            self.observe_many(block)
        elif self.observe is not None:
            for row in block:
                self.observe(row)
