"""The controllers of the experiments, bound to the helicopter (state order, gains, models).

One registry, :data:`CONTROLLERS`: each entry knows its name, the period it runs at and
how to build itself for a scenario and a design model (:class:`HeliParams`).  The
command line, ``all``, the tests that sweep every combination and the README table
are derived from it.

* ``empc``: explicit MPC (regulation or Delta-u tracking law, as the scenario needs);
* ``mpc``: the same MPC solved online by proxsuite;
* ``pid``: Quanser-style cascade, elevation PID -> collective, travel PD -> pitch set-point,
  pitch PD -> differential;
* ``lqr``: Quanser's LQR with integral action on elevation and travel.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from controllers.errors import InvalidInputError
from heli_twin import weights
from heli_twin.cache import cache_dir
from heli_twin.params import HeliParams
from heli_twin.registry import Registry
from heli_twin.scenarios import Scenario

#: Cascade gains [Kp, Ki, Kd] (collective and differential in V per rad and V s per rad, the
#: travel loop in rad of pitch per rad).  The lab's reference design quotes elevation [10, 0, 5],
#: travel->pitch [2, 0, 2], pitch [20, 0, 2]: on this model those give an elevation loop with damping ratio
#: 0.2 and a pitch loop (0.15) too slow for its travel loop, which oscillates and grows.  Tuned
#: on the linear model: elevation [20, 2, 15] (zeta 0.6, integral for the ADS), travel [1, 0, 2]
#: with the rig's negative sign (positive pitch turns travel negatively), pitch [20, 0, 6]
#: (zeta 0.46, 4x faster than travel), pitch set-point limited to 15 deg.
PID_GAINS = {"elevation": (20.0, 2.0, 15.0), "travel": (-1.0, 0.0, -2.0), "pitch": (20.0, 0.0, 6.0)}
PITCH_SETPOINT_LIMIT = math.radians(15.0)
LQR_Q = np.diag([100.0, 1.0, 10.0, 0.0, 0.0, 2.0, 10.0, 0.1])
LQR_R = 0.05 * np.eye(2)


@dataclass(frozen=True)
class ControllerEntry:
    """A registered controller: ``build(scenario, params, period_s, design)`` makes one."""

    name: str
    description: str
    build: Callable[[Scenario, HeliParams, float, MPCDesign], object]
    at_sample_rate: bool = False  #: runs at the sensor rate (else at the design period)
    in_all: bool = False  #: part of ``python -m heli_twin.run all``
    mpc: bool = False  #: an MPC law (takes the MPCDesign)

    def period_s(self, params: HeliParams, every_sample: bool = False,
                 mpc_design: MPCDesign | None = None, tracking: bool = True) -> float:
        """The period it is called at [s]: the sample period, or the MPC design's period of a
        tracking (or set-point holding) law."""
        if self.at_sample_rate or every_sample:
            return params.sample_period_s
        return (mpc_design or DEFAULT_DESIGN).period_of(tracking)


CONTROLLERS: Registry[ControllerEntry] = Registry("controller")


def design_params(scenario: Scenario, params: HeliParams | None = None) -> HeliParams:
    """The design model of the controllers for ``scenario`` (default the paper's; the ADS
    installed when the scenario runs it)."""
    params = params or HeliParams.profile("paper")  # the design model is the paper's
    if scenario.ads is not None:
        # the rig as installed: the ADS mass at mid-travel raises T_g (and V_op, the travel
        # coupling) by ~2.2x; a law designed without it is unstable in travel at Ts = 0.5 s
        params = params.replace(ads_installed=True)
    return params


#: the reference previews of the tracking laws (controllers.mpc.PREVIEWS)
PREVIEWS = ("window", "ramp")
R_DIFF = 0.25  #: MPCDesign.r_diff's default [1/V^2]
HOLD_TS = 0.25  #: MPCDesign.hold_ts_s's default [s]


@dataclass(frozen=True)
class MPCDesign:
    """The design choices of the MPC laws (``empc`` and ``mpc``)."""

    terminal_cost: str = "lqr"  #: "lqr" (Riccati of the error system) or "q" (the paper's P = Q)
    offset_free: bool = True  #: disturbance model, Kalman filter and target calculation
    lag: bool = True  #: the thrust lag in the design model when the rig has one
    #: exact-penalty slack on the state bounds, so the law has a region at every theta of its box;
    #: None: on for the regulation laws and the stops-only tracking laws (a soft tracking law with
    #: the paper's rate bounds passes 12 000 regions); the paper's design says False
    soft_states: bool | None = None
    compensate: bool = True  #: the thrust-projection map of heli_twin.compensation at every sample
    ts_s: float = weights.TS  #: sampling time of the tracking laws [s] (the paper's Ts = 0.5 s)
    #: sampling time [s] of the laws that hold a set point (regulation, ADS, interference); None:
    #: ``ts_s``. At 0.5 s these laws swing on rigs whose motors are faster than the design's 0.1 s
    #: lag (0.05 s and K_f +5 %: elevation +-3.7 deg in a two-sample limit cycle, travel 107 deg
    #: off); at 0.25 s the spread's four lag and K_f corners stay within 0.4 deg, and 300 of 300
    #: realistic runs passed on each of seeds 0, 11, 13 and 14 (docs/offset_free.md). ``--ts`` sets
    #: both.
    hold_ts_s: float | None = HOLD_TS
    horizon: int | None = None  #: prediction horizon N; None: the paper's (1 regulation, 2 tracking)
    #: instants inside the applied hold where the pitch bound holds too (offset-free laws; 0: only
    #: at the samples, as the paper, with the pitch bound tightened instead); see
    #: heli_twin.mpc_problems
    intersample: int = 0
    #: the weight [1/V^2] on the difference voltage U_f - U_b (which pitches the arm) in the laws
    #: that hold a set point (regulation, ADS, interference; offset-free laws), the sum keeping
    #: the paper's 0.05 (heli_twin.weights.input_weight; the tracking laws keep the paper's R on
    #: Delta u). With the paper's 0.05, two of 100 realistic lab rigs of seed 0 (K_f 2.5 % and
    #: 4.5 % above nominal) swung pitch into the stops after the push, the inputs alternating from
    #: one hold to the next; 0.25 holds them within 23.6 deg (docs/campaigns.md)
    r_diff: float = R_DIFF
    #: bound the voltage the motors get (V_op + u, with the compensation's correction) by +-v_max,
    #: not u by +-24 V (offset-free laws)
    motor_volts: bool = True
    #: the paper's bounds on all six states; off (offset-free laws): elevation and pitch only, the
    #: rig's stops (travel's 360 deg and the rates' 45 deg/s stay as the law's parameter box).
    #: None: the regulation laws keep the paper's (without the rate bounds a push swings pitch
    #: into the stops), the tracking laws on a rig with pitch stops bound the stops only (soft, the
    #: law then covers its box)
    paper_state_bounds: bool | None = None
    #: reference preview of the tracking laws (the regulation laws have none): "window" (the set
    #: points of the coming stages: the references are known ahead), "ramp" (their least-squares
    #: line: 4 parameters whatever the horizon), None (the set point held over the horizon, as
    #: the paper), or "auto": the window for the offset-free laws, none for the others (see
    #: :meth:`preview_of`, controllers.mpc.offset_free).  On 100 realistic lab rigs the window
    #: passed 98 tracking runs against 88 held (seed 11) and 96 against 94 (seed 12), at 1 091
    #: regions against 1 084 (docs/preview.md)
    preview: str | None = "auto"
    #: move blocking: stages each move is held over, summing to the horizon (None: one per stage);
    #: with horizon None the horizon is their sum
    blocks: tuple[int, ...] | None = None
    #: the constraint horizon N_c: the input and state bounds hold over the first N_c stages of the
    #: horizon only (None: over all of them; a law of a shorter horizon, as regulation's default
    #: N = 1 in ``all``, bounds all its stages); see controllers.mpc.MPCSpec.constraint_horizon
    constraint_horizon: int | None = None
    #: the blocks hold each move's offset from the LQR feedback instead of the move (offset
    #: blocking; the first block must be one stage): where no bound is active the law is the LQR
    #: law, as today's; see controllers.mpc.MPCSpec.block_offsets
    block_offsets: bool = False
    #: where the scenario runs the ADS, the observer models its swing: an oscillator at the ADS's
    #: frequency (which the lab sets) in the elevation disturbance, so the estimate follows the
    #: sinusoid without lag (offset-free laws; see heli_twin.mpc_problems.observer)
    ads_model: bool = True

    def __post_init__(self) -> None:
        for name in ("ts_s", "hold_ts_s"):
            ts = getattr(self, name)
            if name == "hold_ts_s" and ts is None:
                continue
            if isinstance(ts, bool) or not (isinstance(ts, (int, float)) and 0 < ts < 60):
                raise InvalidInputError(f"MPCDesign.{name} must be a sampling time in seconds (0, 60), got "
                                        f"{ts!r}")
        if self.horizon is not None and (not isinstance(self.horizon, int) or self.horizon < 1):
            raise InvalidInputError(f"MPCDesign.horizon must be a whole number >= 1, got {self.horizon!r}")
        w = self.r_diff
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not 0 < w < 1e6:
            raise InvalidInputError(f"MPCDesign.r_diff must be a weight > 0 [1/V^2] (the paper's 0.05), "
                                    f"got {w!r}")
        if w != R_DIFF and not (self.offset_free or self.lag):
            raise InvalidInputError("MPCDesign.r_diff is an option of the offset-free laws (offset_free or "
                                    "lag); the paper's design keeps the paper's R = 0.05 I")
        count = self.intersample
        if isinstance(count, bool) or not isinstance(count, int) or count < 0:
            raise InvalidInputError(f"MPCDesign.intersample must be a whole number of instants >= 0, got "
                                    f"{self.intersample!r}")
        if self.preview not in (*PREVIEWS, None, "auto"):
            raise InvalidInputError(f"MPCDesign.preview must be one of {PREVIEWS}, 'auto' or None, got "
                                    f"{self.preview!r}")
        if self.preview in PREVIEWS and not self.offset_free:
            raise InvalidInputError("a reference preview is an option of the offset-free laws; the paper's "
                                    "design holds the set point over the horizon")
        if self.blocks is not None:
            from controllers.mpc import check_blocks  # here: importing the module stays light

            blocks = tuple(self.blocks) if isinstance(self.blocks, (tuple, list)) else self.blocks
            object.__setattr__(self, "blocks", check_blocks(blocks, self.horizon))
        if self.block_offsets and (self.blocks is None or self.blocks[0] != 1):
            raise InvalidInputError(f"MPCDesign.block_offsets needs blocks whose first is one stage (the "
                                    f"move the law applies), got blocks {self.blocks}")
        nc = self.constraint_horizon
        if nc is not None and (isinstance(nc, bool) or not isinstance(nc, int) or nc < 1):
            raise InvalidInputError(f"MPCDesign.constraint_horizon must be a whole number of stages >= 1 or "
                                    f"None, got {nc!r}")
        fixed = self.horizon if self.horizon is not None else (sum(self.blocks) if self.blocks else None)
        if nc is not None and fixed is not None and nc > fixed:
            raise InvalidInputError(f"MPCDesign.constraint_horizon {nc} is longer than the horizon "
                                    f"N = {fixed}: the bounds can hold over N stages at most")

    def preview_of(self, tracking: bool) -> str | None:
        """The reference preview of the tracking (or regulation) law of this design."""
        if not tracking:
            return None
        if self.preview == "auto":
            return "window" if self.offset_free else None
        return self.preview

    def horizon_of(self, tracking: bool) -> int:
        """The prediction horizon N of the tracking or regulation law of this design."""
        if self.horizon is not None:
            return self.horizon
        if self.blocks is not None:
            return sum(self.blocks)
        return 2 if tracking else 1

    def period_of(self, tracking: bool) -> float:
        """The sampling time [s] of the tracking (or set-point holding) law of this design: the
        period the loop holds it for, and the one its model is discretized at."""
        if tracking or self.hold_ts_s is None:
            return float(self.ts_s)
        return float(self.hold_ts_s)

    @classmethod
    def paper(cls) -> MPCDesign:
        """The paper's laws as printed: P = Q for tracking, no observer, no lag, hard bounds."""
        return cls(terminal_cost="q", offset_free=False, lag=False, compensate=False, intersample=0,
                   motor_volts=False, paper_state_bounds=True, soft_states=False, ads_model=False,
                   hold_ts_s=None)

    @classmethod
    def sampled(cls) -> MPCDesign:
        """The offset-free laws with the paper's bounds at the samples only, hard (the default
        before the rig's own bounds): for comparisons."""
        return cls(intersample=0, motor_volts=False, paper_state_bounds=True, soft_states=False, preview=None,
                   hold_ts_s=None)


DEFAULT_DESIGN = MPCDesign()


def make(name: str, scenario: Scenario, *, params: HeliParams | None = None, every_sample: bool = False,
         design: MPCDesign | None = None):
    """The controller ``name`` for ``scenario``, designed on ``params`` (default: paper), called at
    its registered period (or at every sample); the object's ``period_s`` says which, its
    ``v_op`` the quiescent voltage of the design model that the loop adds to its output."""
    entry = CONTROLLERS.get(name)
    params = design_params(scenario, params)
    design = design or DEFAULT_DESIGN
    period = entry.period_s(params, every_sample, design, tracking=scenario.tracking)
    return equip(entry.build(scenario, params, period, design), params, design, mpc=entry.mpc)


def equip(ctrl, params: HeliParams, design: MPCDesign, *, mpc: bool):
    """``ctrl`` with what the loop reads of it: ``v_op``, the quiescent voltage of its design model
    ``params``, and, for an MPC law designed to compensate, the thrust map as ``input_map``."""
    ctrl.v_op = params.v_op
    if mpc and design.compensate:
        from heli_twin.compensation import ThrustCompensation

        ctrl.input_map = ThrustCompensation(params.v_op)
    return ctrl


def mpc_spec(scenario: Scenario, params: HeliParams, design: MPCDesign = DEFAULT_DESIGN):
    """The MPC problem ``scenario`` needs (tracking or regulation), designed on ``params``."""
    from heli_twin.mpc_problems import regulation_spec, tracking_spec

    lag = design.lag and params.motor_tau_s > 0
    # the defaults (None): a tracking law on a rig with pitch stops bounds the stops only, soft (its
    # box covered); on a rig without (the paper's) the stops-only law lets pitch swing to 60 deg and
    # the tracking run diverges, so it keeps the paper's bounds, hard; regulation laws keep the
    # paper's bounds, soft
    stops_only = scenario.tracking and params.pitch_limit_rad is not None
    paper = design.paper_state_bounds if design.paper_state_bounds is not None else not stops_only
    soft = design.soft_states if design.soft_states is not None else (not scenario.tracking or not paper)
    opts: dict[str, Any] = dict(offset_free=design.offset_free, lag=lag, soft_states=soft,
                                ts=design.period_of(scenario.tracking))
    rig_law = design.offset_free or lag  # the rig's own bounds and r_diff are options of these laws
    if rig_law:
        opts.update(intersample=design.intersample, motor_volts=design.motor_volts,
                    compensate=design.compensate, paper_state_bounds=paper)
    opts["horizon"] = design.horizon_of(scenario.tracking)
    opts["blocks"] = design.blocks
    nc = design.constraint_horizon
    opts["constraint_horizon"] = None if nc is None else min(nc, opts["horizon"])
    opts["block_offsets"] = design.block_offsets
    if scenario.tracking:
        return tracking_spec(params, terminal_cost=design.terminal_cost, preview=design.preview_of(True),
                             **opts)
    if rig_law:
        opts["r_diff"] = design.r_diff
    return regulation_spec(params, terminal_cost="lqr", **opts)  # its set point never moves: no preview


def law_parts(scenario: Scenario, params: HeliParams, period_s: float, design: MPCDesign):
    """(spec, reference, observer) of the MPC laws."""
    from heli_twin.mpc_problems import TRACKED, observer

    spec = mpc_spec(scenario, params, design)
    sizes = dict(spec.layout)
    obs = None
    if "d" in sizes:
        block = params.samples_per_period(period_s, "the law's period")
        ads_hz = scenario.ads.freq_hz if design.ads_model and scenario.ads is not None else None
        obs = observer(params, lag=sizes["x"] > 6, block=block, periodic_hz=ads_hz)
    ref = None
    if "ref" in sizes or "preview" in sizes or "ramp" in sizes:
        ref = scenario.reference
        if sizes.get("ref", len(TRACKED)) == len(TRACKED):  # the offset-free laws' eps and lambda
            ref = lambda t, r=scenario.reference: r(t)[list(TRACKED)]  # noqa: E731
    return spec, ref, obs


def _empc(scenario: Scenario, params: HeliParams, period_s: float, design: MPCDesign):
    from controllers.explicit import ExplicitMPC

    spec, ref, obs = law_parts(scenario, params, period_s, design)
    return ExplicitMPC(spec, ref, cache_dir=cache_dir(), period_s=period_s, observer=obs)


def _mpc(scenario: Scenario, params: HeliParams, period_s: float, design: MPCDesign):
    from controllers.online import OnlineMPC

    spec, ref, obs = law_parts(scenario, params, period_s, design)
    return OnlineMPC(spec, ref, period_s=period_s, observer=obs)


def _pid(scenario: Scenario, params: HeliParams, period_s: float, design: MPCDesign):
    from controllers.pid import CascadePID, Gains

    g = {loop: Gains(*gains) for loop, gains in PID_GAINS.items()}
    return CascadePID(g["elevation"], g["travel"], g["pitch"], dt=period_s,
                      reference=scenario.reference, c_pos=0, c_rate=3, o_pos=2, o_rate=5, i_pos=1, i_rate=4,
                      ref_c=0, ref_o=2, inner_limit=PITCH_SETPOINT_LIMIT)


def _lqr(scenario: Scenario, params: HeliParams, period_s: float, design: MPCDesign):
    from controllers.lqr import LQRI
    from heli_twin.linear import continuous

    a_c, b_c, _ = continuous(params)
    return LQRI(a_c, b_c, LQR_Q, LQR_R, integrate=(0, 2), dt=period_s, reference=scenario.reference,
                ref_index=(0, 1, 2))


CONTROLLERS.add("empc", ControllerEntry(
    "empc", "explicit MPC (mpQP law, search tree), at the design periods (tracking / set point)", _empc,
    in_all=True, mpc=True))
CONTROLLERS.add("pid", ControllerEntry(
    "pid", "Quanser-style cascade PID, at the sample rate", _pid, at_sample_rate=True, in_all=True))
CONTROLLERS.add("lqr", ControllerEntry(
    "lqr", "Quanser's LQR with integral action, at the sample rate", _lqr, at_sample_rate=True))
CONTROLLERS.add("mpc", ControllerEntry(
    "mpc", "the same MPC solved online by proxsuite, at the design periods", _mpc, mpc=True))
