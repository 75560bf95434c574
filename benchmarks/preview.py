"""``preview``: reference preview and move blocking on the twin, both profiles, beside today's laws
(the same run): region counts, offline solve times, the RMS tracking errors and the claims rows;
then a blocked 3 s law on every claims row, and its closed-loop cost on ``regulation`` beside the
online MPC with the full unblocked horizon of the same length.

The laws are cached by digest; on a cold cache the large ones spend most of their time in the
search tree's build (minutes), not in the solve the table reports.
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from heli_twin import baselines, claims, loop
from heli_twin.baselines import MPCDesign
from heli_twin.design_cli import for_scenario
from heli_twin.params import HeliParams
from heli_twin.scenarios import SCENARIOS
from heli_twin.weights import Q, R

#: (label, design) of the tracking laws compared
TRACKING = (("today (N 2)", MPCDesign()),
            ("preview window, N 2", MPCDesign(preview="window")),
            ("preview window, N 4 in blocks 1+3", MPCDesign(horizon=4, blocks=(1, 3), preview="window")))
#: the blocked law that sees 3 s ahead (N = 6 at Ts 0.5): three blocks (1, 2, 3) of offsets from the
#: LQR feedback, the bounds over the first two stages, the ramp preview (tracking)
BLOCKED = MPCDesign(horizon=6, blocks=(1, 2, 3), block_offsets=True, constraint_horizon=2, preview="ramp")


def _run(name: str, prof: HeliParams, design: MPCDesign, controller: str = "empc"):
    sc = SCENARIOS.get(name)
    design = for_scenario(design, sc.tracking)
    t0 = time.perf_counter()
    ctrl = baselines.make(controller, sc, params=prof, design=design)
    build_s = time.perf_counter() - t0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        traj = loop.run(sc, ctrl, plant="twin", profile=prof, controller_name=controller)
    return traj, ctrl, build_s


def _law(ctrl) -> str:
    sol = getattr(ctrl, "solution", None)
    if sol is None:
        return "online"
    return f"{len(sol):6d} regions, solved in {sol.info.get('solve_time_s', float('nan')):6.1f} s"


def closed_loop_cost(traj, ts_s: float) -> float:
    """sum over the law's samples of x'Qx + u'Ru (regulation to the origin; x the six states, u
    the input relative to V_op) [rad^2, V^2]."""
    every = int(round(ts_s / float(traj.t[1] - traj.t[0])))
    x, u = traj.x[::every, :6], traj.u[::every]
    return float(np.einsum("ki,ij,kj->", x, Q, x) + np.einsum("ki,ij,kj->", u, R, u))


def main() -> None:
    for profile in ("paper", "lab"):
        prof = HeliParams.profile(profile)
        print(f"-- tracking on the {profile} twin (RMS error over the 60 s run)")
        base = None
        for label, design in TRACKING:
            traj, ctrl, _ = _run("tracking", prof, design)
            m = traj.metrics()
            rms = (m["axes"]["elevation"]["rms_error_deg"], m["axes"]["travel"]["rms_error_deg"])
            base = base or rms
            rows = {v["measure"]: v["values"]["empc"] for v in claims.verdicts([m], profile)}
            cells = "; ".join(f"{k.split(':')[1].strip()[:28]} {_fmt(v)}" for k, (v, _) in rows.items())
            change = [100 * (rms[i] / base[i] - 1) for i in range(2)]
            print(f"  {label:36s} {_law(ctrl)}  RMS eps {rms[0]:5.2f} deg ({change[0]:+4.0f} %)  RMS lambda "
                  f"{rms[1]:5.2f} deg ({change[1]:+4.0f} %)  {cells}", flush=True)
        print(f"-- the blocked law N = 6 (3 s), offsets in blocks 1+2+3, N_c 2, ramp preview, on the "
              f"{profile} twin, beside today's (claims rows)")
        blocked, today = [], []
        for name in ("regulation", "tracking", "ads"):
            for design, out in ((MPCDesign(), today), (BLOCKED, blocked)):
                traj, ctrl, _ = _run(name, prof, design)
                out.extend(claims.verdicts([traj.metrics()], profile))
                if design is BLOCKED:
                    print(f"  {name:12s} {_law(ctrl)}", flush=True)
        for a, b in zip(today, blocked):
            (va, _), (vb, ok) = a["values"]["empc"], b["values"]["empc"]
            print(f"  {a['measure']:62s} today {_fmt(va)}  blocked {_fmt(vb)} "
                  f"{'ok' if ok else 'MISSED'} (target {a['target']:g}), {_versus(va, vb)}")
        ts = BLOCKED.period_of(tracking=False)  # the regulation law's period
        traj_b, _, _ = _run("regulation", prof, BLOCKED)
        traj_o, _, _ = _run("regulation", prof, MPCDesign(horizon=BLOCKED.horizon), controller="mpc")
        jb, jo = closed_loop_cost(traj_b, ts), closed_loop_cost(traj_o, ts)
        print(f"  regulation closed-loop cost: blocked EMPC {jb:.4f}, online MPC N = 6 unblocked {jo:.4f}: "
              f"ratio {jb / jo:.3f} (same run)", flush=True)


def _versus(today, blocked) -> str:
    """How the blocked law's figure compares with today's (every claims figure: lower is better)."""
    if blocked is None or today is None:
        return "no figure"
    if blocked <= today:
        return "no worse than today"
    if blocked - today <= 1e-3 * abs(today):  # round-off of two runs, printed as it is
        return f"equal to today within 0.1 % (+{blocked - today:.1e})"
    return f"worse than today by {blocked - today:.2f} ({100 * (blocked / today - 1):.1f} %)"


def _fmt(v) -> str:
    return "never" if v is None else f"{v:5.2f}"
